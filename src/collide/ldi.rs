//! Layered depth images of one pair of closed surfaces: the CPU twin of
//! `shaders/collide/ldi.wgsl` ([`super::ldi_gpu`]).
//!
//! 1. **Raster.** Along each axis, every triangle of either body whose projection
//!    covers a pixel centre ([`super::grid::covers`]) appends a fragment (depth,
//!    body, triangle, barycentrics, entry or exit) to that pixel's `slots`. A
//!    pixel that receives more is dropped whole (its count goes to `overflow`):
//!    a partial list would pair entries and exits wrongly.
//! 2. **Sort** each pixel's fragments by depth (ties by body then triangle).
//! 3. **Walk.** Winding counters of both bodies along the ray give the length
//!    where both are inside; the pixel adds length × its area to the axis' volume.
//! 4. **Gradient.** A fragment where the overlap starts adds `−a·b_i`, one where
//!    it ends `+a·b_i` (`a` the pixel area), to the axis component of `dV/dx` at its triangle's
//!    vertices (`b_i` its barycentrics): the depth of a crossing moves with its
//!    vertices' axis coordinates exactly so at a fixed ray.
//!
//! The pair's volume is the **maximum over the three axes**, as SOFA's
//! `LDIDetection` does (each axis alone misses volume at slanted surfaces;
//! the maximum is the least biased). The gradient takes its `k` component from
//! axis `k`'s image, so each component is the derivative of one image's volume.

use super::grid::{barycentric, Coverage, PairGrid};
use super::Aabb;
use crate::mesh::TriMesh;

/// Parameters of the narrow phase.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LdiParams {
    /// Pixels along the longest side of the pair's intersection box (SOFA: 64;
    /// 32–64 "the best trade-off", 128–256 "very precise").
    pub resolution: u32,
    /// Fragment slots per pixel (SOFA: 8–30 layers).
    pub slots: u32,
}

impl Default for LdiParams {
    fn default() -> Self {
        LdiParams {
            resolution: 64,
            slots: 32,
        }
    }
}

/// What the narrow phase found for one pair.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairContact {
    /// Intersection volume (m³): the maximum of `axis_volume`.
    pub volume: f64,
    /// The volume each axis' image measures.
    pub axis_volume: [f64; 3],
    /// `dV/dx` at each body's vertices (m²), component `k` from axis `k`.
    pub gradient: [Vec<[f64; 3]>; 2],
    /// Fragments written, and fragments dropped with their pixels (slot overflow).
    pub fragments: u64,
    pub overflow: u64,
    /// The images' grid; `None` when the boxes do not overlap.
    pub grid: Option<PairGrid>,
}

/// One surface crossing of a ray.
#[derive(Clone, Copy, Debug, Default)]
struct Fragment {
    depth: f64,
    body: u8,
    /// +1 entering (normal against the ray), −1 leaving.
    delta: i8,
    tri: u32,
    bary: [f64; 3],
}

/// Bounds of a mesh (f64), `None` when empty.
pub fn mesh_aabb(m: &TriMesh) -> Option<Aabb> {
    Aabb::of_points(m.positions.iter())
}

/// Volume and gradient of the intersection of two closed surfaces (CPU twin).
///
/// ```
/// use voxframe::collide::{ldi, Shape};
/// let a = Shape::cuboid([0.0; 3], [1.0; 3]).unwrap().surface();
/// let b = Shape::cuboid([0.5, 0.0, 0.0], [1.5, 1.0, 1.0]).unwrap().surface();
/// let c = ldi::pair_cpu(&a, &b, &Default::default());
/// assert!((c.volume - 0.5).abs() < 1e-6);
/// assert!(c.gradient[0].iter().map(|g| g[0]).sum::<f64>() > 0.99); // moving a along +x adds volume
/// ```
pub fn pair_cpu(a: &TriMesh, b: &TriMesh, p: &LdiParams) -> PairContact {
    match pair_grid(a, b, p.resolution) {
        Some(grid) => pair_cpu_on(a, b, &grid, p),
        None => PairContact {
            gradient: [
                vec![[0.0; 3]; a.positions.len()],
                vec![[0.0; 3]; b.positions.len()],
            ],
            ..Default::default()
        },
    }
}

/// The grid of a pair: its intersection box at `resolution`; `None` when disjoint.
pub fn pair_grid(a: &TriMesh, b: &TriMesh, resolution: u32) -> Option<PairGrid> {
    let bounds = mesh_aabb(a)?.intersection(&mesh_aabb(b)?)?;
    Some(PairGrid::new(bounds, resolution))
}

/// [`pair_cpu`] on a given grid (fixed while the bodies move, e.g. for finite
/// differences; it must cover the overlap across the image planes).
///
/// The three axes run as parallel rayon tasks. Each axis writes only its own
/// gradient component, in pixel order, so the result is bit-identical for any
/// thread count.
pub fn pair_cpu_on(a: &TriMesh, b: &TriMesh, grid: &PairGrid, p: &LdiParams) -> PairContact {
    use rayon::prelude::*;
    let grid = *grid;
    let codes = bodies_codes(&grid, [a, b]);
    let slots = p.slots.max(1) as usize;
    let bodies = [a, b];
    let axes: Vec<AxisImage> = (0..3)
        .into_par_iter()
        .map(|k| axis_image(&grid, k, bodies, &codes, slots))
        .collect();
    let mut out = PairContact {
        gradient: [
            vec![[0.0; 3]; a.positions.len()],
            vec![[0.0; 3]; b.positions.len()],
        ],
        ..Default::default()
    };
    for (k, img) in axes.into_iter().enumerate() {
        out.axis_volume[k] = img.volume;
        out.fragments += img.fragments;
        out.overflow += img.overflow;
        for (bi, g) in img.gradient.iter().enumerate() {
            for (o, &x) in out.gradient[bi].iter_mut().zip(g) {
                o[k] = x;
            }
        }
    }
    out.volume = out.axis_volume.iter().cloned().fold(0.0, f64::max);
    out.grid = Some(grid);
    out
}

/// What one axis' image measures: its volume, the `k` component of `dV/dx`
/// per body, and its fragment counts.
struct AxisImage {
    volume: f64,
    gradient: [Vec<f64>; 2],
    fragments: u64,
    overflow: u64,
}

/// Raster, sort, walk and gradient of axis `k`. Fragments go to one flat list
/// (pixel, fragment), bucketed by pixel with a counting sort (offsets), so no
/// `pixels × slots` array is allocated and filled.
fn axis_image(
    grid: &PairGrid,
    k: usize,
    bodies: [&TriMesh; 2],
    codes: &[Vec<u8>; 2],
    slots: usize,
) -> AxisImage {
    let area = grid.pixel_area(k);
    let npix = grid.pixels(k);
    let mut hits: Vec<(u32, Fragment)> = Vec::new();
    for (bi, m) in bodies.iter().enumerate() {
        let r = Raster {
            grid,
            k,
            codes: &codes[bi],
            body: bi as u8,
        };
        r.run(m, &mut hits);
    }
    // Counting sort by pixel: start[px]..start[px + 1] holds pixel px's list.
    let mut start = vec![0u32; npix + 1];
    for &(px, _) in &hits {
        start[px as usize + 1] += 1;
    }
    for i in 0..npix {
        start[i + 1] += start[i];
    }
    let mut next = start.clone();
    let mut frags = vec![Fragment::default(); hits.len()];
    for &(px, f) in &hits {
        let n = &mut next[px as usize];
        frags[*n as usize] = f;
        *n += 1;
    }
    drop(hits);
    let mut img = AxisImage {
        volume: 0.0,
        gradient: bodies.map(|m| vec![0.0; m.positions.len()]),
        fragments: 0,
        overflow: 0,
    };
    let mut sum = 0.0;
    for px in 0..npix {
        let (s, e) = (start[px] as usize, start[px + 1] as usize);
        let n = e - s;
        img.fragments += n.min(slots) as u64;
        if n > slots {
            img.overflow += (n - slots) as u64;
            continue;
        }
        let list = &mut frags[s..e];
        sort(list);
        sum += walk(list, |f, w| {
            let t = bodies[f.body as usize].triangles[f.tri as usize];
            let g = &mut img.gradient[f.body as usize];
            for (i, &vi) in t.iter().enumerate() {
                g[vi as usize] += w * area * f.bary[i];
            }
        });
    }
    img.volume = sum * area;
    img
}

/// Per vertex, bit `2a` when below the grid along world axis `a` and bit
/// `2a + 1` when past it: a triangle whose three vertices share a bit of an
/// image's `(u, v)` axes covers no pixel centre of that image.
fn bodies_codes(grid: &PairGrid, bodies: [&TriMesh; 2]) -> [Vec<u8>; 2] {
    let (lo, hi) = (grid.bounds.min, grid.bounds.max);
    bodies.map(|m| {
        m.positions
            .iter()
            .map(|p| {
                (0..3).fold(0u8, |c, a| {
                    let x = p[a] as f64;
                    c | ((x < lo[a]) as u8) << (2 * a) | ((x > hi[a]) as u8) << (2 * a + 1)
                })
            })
            .collect()
    })
}

/// One body's rasterisation along one axis.
struct Raster<'a> {
    grid: &'a PairGrid,
    k: usize,
    codes: &'a [u8],
    body: u8,
}

impl Raster<'_> {
    /// Appends the body's fragments, with their pixels, to `hits`.
    fn run(&self, m: &TriMesh, hits: &mut Vec<(u32, Fragment)>) {
        let (grid, k) = (self.grid, self.k);
        let [nu, nv] = grid.dims[k];
        let (u, v) = super::grid::plane_axes(k);
        let mask = (3u8 << (2 * u)) | (3u8 << (2 * v));
        // Projected once per vertex (the same f32 values as per triangle), with
        // its ceil and floor: ceil of a minimum is the minimum of the ceils, so
        // a triangle's pixel range takes no rounding calls.
        let proj: Vec<[f32; 2]> = m.positions.iter().map(|&x| grid.project(k, x)).collect();
        let round: Vec<[[f32; 2]; 2]> = proj
            .iter()
            .map(|q| [q.map(f32::ceil), q.map(f32::floor)])
            .collect();
        for (ti, t) in m.triangles.iter().enumerate() {
            let c = t.iter().fold(mask, |c, &i| c & self.codes[i as usize]);
            if c != 0 {
                continue;
            }
            let r = t.map(|i| round[i as usize]);
            let lo = |a: usize| r[0][0][a].min(r[1][0][a]).min(r[2][0][a]).max(0.0);
            let hi = |a: usize, n: u32| {
                r[0][1][a]
                    .max(r[1][1][a])
                    .max(r[2][1][a])
                    .min(n as f32 - 1.0)
            };
            let (i0, i1, j0, j1) = (lo(0), hi(0, nu), lo(1), hi(1, nv));
            if i0 > i1 || j0 > j1 {
                continue;
            }
            // Normal's k component in projection: negative when the ray (+k) enters.
            let q = t.map(|i| proj[i as usize]);
            let nk = (q[1][0] - q[0][0]) * (q[2][1] - q[0][1])
                - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0]);
            if nk == 0.0 {
                continue; // seen edge-on
            }
            let delta = if nk < 0.0 { 1 } else { -1 };
            let pos = t.map(|i| m.positions[i as usize]);
            let cov = Coverage::new(q);
            for j in j0 as u32..=j1 as u32 {
                for i in i0 as u32..=i1 as u32 {
                    let c = [i as f32, j as f32];
                    if !cov.covers(c) {
                        continue;
                    }
                    let bary = barycentric(q, c);
                    let depth = (0..3).map(|v| bary[v] * pos[v][k] as f64).sum();
                    let f = Fragment {
                        depth,
                        body: self.body,
                        delta,
                        tri: ti as u32,
                        bary,
                    };
                    hits.push((i + nu * j, f));
                }
            }
        }
    }
}

/// Orders a pixel's fragments by depth, then body, then triangle.
fn sort(list: &mut [Fragment]) {
    list.sort_unstable_by(|x, y| {
        x.depth
            .total_cmp(&y.depth)
            .then(x.body.cmp(&y.body))
            .then(x.tri.cmp(&y.tri))
    });
}

/// Overlap length along one sorted ray; calls `grad(fragment, ±1)` for each
/// fragment that starts (−1) or ends (+1) an overlap.
fn walk(list: &[Fragment], mut grad: impl FnMut(&Fragment, f64)) -> f64 {
    let mut wind = [0i32; 2];
    let mut len = 0.0;
    let mut prev = 0.0;
    for f in list {
        let before = wind[0] > 0 && wind[1] > 0;
        if before {
            len += f.depth - prev;
        }
        wind[f.body as usize] += f.delta as i32;
        let after = wind[0] > 0 && wind[1] > 0;
        if before != after {
            grad(f, if before { 1.0 } else { -1.0 });
        }
        prev = f.depth;
    }
    len
}
