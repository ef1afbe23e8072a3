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
//!    where both are inside; the pixel adds length × `h²` to the axis' volume.
//! 4. **Gradient.** A fragment where the overlap starts adds `−h²·b_i`, one where
//!    it ends `+h²·b_i`, to the axis component of `dV/dx` at its triangle's
//!    vertices (`b_i` its barycentrics): the depth of a crossing moves with its
//!    vertices' axis coordinates exactly so at a fixed ray.
//!
//! The pair's volume is the **maximum over the three axes**, as SOFA's
//! `LDIDetection` does (each axis alone misses volume at slanted surfaces;
//! the maximum is the least biased). The gradient takes its `k` component from
//! axis `k`'s image, so each component is the derivative of one image's volume.

use super::grid::{barycentric, covers, PairGrid};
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
pub fn pair_cpu_on(a: &TriMesh, b: &TriMesh, grid: &PairGrid, p: &LdiParams) -> PairContact {
    let mut out = PairContact {
        gradient: [
            vec![[0.0; 3]; a.positions.len()],
            vec![[0.0; 3]; b.positions.len()],
        ],
        ..Default::default()
    };
    let grid = *grid;
    let area = grid.h * grid.h;
    let slots = p.slots.max(1) as usize;
    let bodies = [a, b];
    for k in 0..3 {
        let npix = grid.pixels(k);
        let mut count = vec![0u32; npix];
        let mut frags = vec![Fragment::default(); npix * slots];
        for (bi, m) in bodies.iter().enumerate() {
            raster(&grid, k, m, bi as u8, slots, &mut count, &mut frags);
        }
        let mut sum = 0.0;
        for (px, &n) in count.iter().enumerate() {
            let n = n as usize;
            out.fragments += n.min(slots) as u64;
            if n > slots {
                out.overflow += (n - slots) as u64;
                continue;
            }
            let list = &mut frags[px * slots..px * slots + n];
            sort(list);
            sum += walk(list, |f, w| {
                let t = bodies[f.body as usize].triangles[f.tri as usize];
                for (i, &vi) in t.iter().enumerate() {
                    out.gradient[f.body as usize][vi as usize][k] += w * area * f.bary[i];
                }
            });
        }
        out.axis_volume[k] = sum * area;
    }
    out.volume = out.axis_volume.iter().cloned().fold(0.0, f64::max);
    out.grid = Some(grid);
    out
}

/// Appends body `body`'s fragments along axis `k` to the pixels' slots.
fn raster(
    grid: &PairGrid,
    k: usize,
    m: &TriMesh,
    body: u8,
    slots: usize,
    count: &mut [u32],
    frags: &mut [Fragment],
) {
    let [nu, nv] = grid.dims[k];
    for (ti, t) in m.triangles.iter().enumerate() {
        let pos = t.map(|i| m.positions[i as usize]);
        let q = pos.map(|x| grid.project(k, x));
        let lo = |a: usize| q[0][a].min(q[1][a]).min(q[2][a]).ceil().max(0.0);
        let hi = |a: usize, n: u32| {
            q[0][a]
                .max(q[1][a])
                .max(q[2][a])
                .floor()
                .min(n as f32 - 1.0)
        };
        let (i0, i1, j0, j1) = (lo(0), hi(0, nu), lo(1), hi(1, nv));
        if i0 > i1 || j0 > j1 {
            continue;
        }
        // Normal's k component in projection: negative when the ray (+k) enters.
        let nk =
            (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0]);
        let delta = if nk < 0.0 { 1 } else { -1 };
        for j in j0 as u32..=j1 as u32 {
            for i in i0 as u32..=i1 as u32 {
                let c = [i as f32, j as f32];
                if !covers(q, c) {
                    continue;
                }
                let bary = barycentric(q, c);
                let depth = (0..3).map(|v| bary[v] * pos[v][k] as f64).sum();
                let px = (i + nu * j) as usize;
                let n = count[px] as usize;
                if n < slots {
                    frags[px * slots + n] = Fragment {
                        depth,
                        body,
                        delta,
                        tri: ti as u32,
                        bary,
                    };
                }
                count[px] += 1;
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
