//! Depth below the surface and the pull of placed frames towards the medial
//! axis (ridge of the depth) of elongated parts.
//!
//! Why: Lloyd moves a frame to the voxel nearest its cell's centroid; in a thick
//! beam cut into slabs that voxel lies on the axis, but insertion starts frames
//! at the farthest voxels (corners), and with few Lloyd moves or even sections
//! frames stayed off the axis (a 20 × 4 × 4-voxel cantilever: frames up to a
//! voxel and a half off it, two at the same abscissa), so the cells' borders
//! ran along the beam instead of across it and the blend weights varied across
//! the section. Choosing, in each cell, the voxel that maximises
//! `pull · depth(v) − |x_v − centroid|` keeps the centroid where the depth is
//! flat (along the axis, `pull < 1`) and climbs to the ridge across it.

use crate::distance::{self, DistanceParams, Method, Source};
use crate::error::Result;
use crate::gpu::Exec;
use crate::voxel::VoxelGrid;

/// Graph distance (metres, 26-neighbour Dijkstra, homogeneous metric) from each
/// material voxel to the surface of the material: half a voxel in voxels with an
/// empty or outside face neighbour; +inf outside material.
pub fn depth(grid: &VoxelGrid) -> Result<Vec<f64>> {
    let n = grid.len();
    let [nx, ny, nz] = grid.dims;
    let ones: Vec<f32> = (0..n)
        .map(|i| if grid.is_material(i) { 1.0 } else { 0.0 })
        .collect();
    let idx = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
    let mut src = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let i = idx(x, y, z);
                if !grid.is_material(i) {
                    continue;
                }
                let empty = |c: [i64; 3]| {
                    c.iter()
                        .zip(&grid.dims)
                        .any(|(&a, &d)| a < 0 || a >= d as i64)
                        || !grid.is_material(idx(c[0] as usize, c[1] as usize, c[2] as usize))
                };
                let (x, y, z) = (x as i64, y as i64, z as i64);
                let surf = [
                    [x - 1, y, z],
                    [x + 1, y, z],
                    [x, y - 1, z],
                    [x, y + 1, z],
                    [x, y, z - 1],
                    [x, y, z + 1],
                ]
                .into_iter()
                .any(empty);
                if surf {
                    src.push(Source {
                        voxel: i as u32,
                        label: 0,
                        dist: (0.5 * grid.spacing) as f32,
                    });
                }
            }
        }
    }
    if src.is_empty() {
        return Ok(vec![f64::INFINITY; n]);
    }
    let dp = DistanceParams {
        method: Method::Dijkstra,
        ..Default::default()
    };
    let f = distance::from_sources(&Exec::Cpu, grid, &ones, &src, 1, &dp)?;
    Ok(f.nearest().iter().map(|&d| d as f64).collect())
}

/// The voxel of `region` maximising `pull · depth − |x − c|` (ties: smallest
/// index); `c` the `weight`-weighted centroid of the region's voxel centres
/// (the plain centroid when no voxel has weight). None for an empty region.
pub fn pulled_voxel(
    grid: &VoxelGrid,
    region: &[u32],
    weight: impl Fn(usize) -> f64,
    depth: &[f64],
    pull: f64,
) -> Option<u32> {
    let mut c = [0.0f64; 3];
    let mut wsum = 0.0;
    for &v in region {
        let w = weight(v as usize);
        let p = grid.centre(v as usize);
        for a in 0..3 {
            c[a] += w * p[a];
        }
        wsum += w;
    }
    if !(wsum > 0.0) {
        c = [0.0; 3];
        for &v in region {
            let p = grid.centre(v as usize);
            for a in 0..3 {
                c[a] += p[a] / region.len() as f64;
            }
        }
    } else {
        c = c.map(|x| x / wsum);
    }
    region
        .iter()
        .map(|&v| {
            let p = grid.centre(v as usize);
            let r = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            let d = depth[v as usize];
            (pull * if d.is_finite() { d } else { 0.0 } - r, v)
        })
        .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
        .map(|x| x.1)
}

/// Ridge voxels of `depth`: material voxels no 26-neighbour of which is deeper
/// by more than a quarter voxel (plateaus count). In a beam: the axis away from
/// its ends (both voxels of an even section); in a plate: its mid-surface; in
/// a ball: its centre.
pub fn ridge(grid: &VoxelGrid, depth: &[f64]) -> Vec<bool> {
    let lat = crate::distance::graph::Lattice::new(grid.dims);
    let tol = 0.25 * grid.spacing;
    (0..grid.len())
        .map(|i| {
            if !grid.is_material(i) || !depth[i].is_finite() {
                return false;
            }
            let mut top = true;
            lat.for_26(i, |j, _| {
                if grid.is_material(j) && depth[j] > depth[i] + tol {
                    top = false;
                }
            });
            top
        })
        .collect()
}

/// Position of a frame on ridge voxel `v`: the mean centre of `v` and its
/// 26-neighbours on the ridge at the same depth (within a quarter voxel), so
/// that a frame sits on the axis of an even section (between its two or four
/// central voxel rows) instead of on one of them, alternately.
pub fn snap(grid: &VoxelGrid, depth: &[f64], on_ridge: &[bool], v: usize) -> [f64; 3] {
    let lat = crate::distance::graph::Lattice::new(grid.dims);
    let tol = 0.25 * grid.spacing;
    let mut c = grid.centre(v);
    let mut n = 1.0;
    lat.for_26(v, |j, _| {
        if on_ridge[j] && (depth[j] - depth[v]).abs() <= tol {
            let p = grid.centre(j);
            for a in 0..3 {
                c[a] += p[a];
            }
            n += 1.0;
        }
    });
    let c = c.map(|x| x / n);
    match grid.voxel_at(c) {
        Some(u) if grid.is_material(u) => c,
        _ => grid.centre(v),
    }
}

/// Whether a frame of `frames` lies closer than a voxel to `p` (frames on
/// voxel centres are at least a voxel apart; closer ones, e.g. snapped on the
/// depth plateau of a plate two voxels thick, made singular systems).
pub fn taken<'a>(
    grid: &VoxelGrid,
    frames: impl IntoIterator<Item = &'a [f64; 3]>,
    p: [f64; 3],
) -> bool {
    taken_within(grid, frames, p, 1.0)
}

/// Whether a frame of `frames` lies closer than `voxels` voxels to `p`.
pub fn taken_within<'a>(
    grid: &VoxelGrid,
    frames: impl IntoIterator<Item = &'a [f64; 3]>,
    p: [f64; 3],
    voxels: f64,
) -> bool {
    let r2 = ((voxels - 0.01) * grid.spacing).powi(2);
    frames
        .into_iter()
        .any(|f| (0..3).map(|a| (f[a] - p[a]).powi(2)).sum::<f64>() < r2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{place, SamplingParams};
    use crate::voxel::{lame, Material};

    fn beam(nx: usize, ny: usize) -> VoxelGrid {
        let mut g = VoxelGrid::empty([nx, ny, ny], 1.0, [0.0; 3]);
        for i in 0..g.len() {
            g.set(i, Material::default(), 1);
        }
        g
    }

    /// The ridge of a 21 × 5 × 5 beam is its axis (away from the ends).
    #[test]
    fn ridge_of_a_beam_is_its_axis() {
        let g = beam(21, 5);
        let d = depth(&g).unwrap();
        let r = ridge(&g, &d);
        for i in 0..g.len() {
            let c = g.centre(i);
            let on_axis = c[1] == 2.5 && c[2] == 2.5;
            if r[i] {
                assert!(on_axis, "ridge voxel off the axis at {c:?}");
            }
        }
        assert!(
            r[10 + 21 * (2 + 5 * 2)],
            "the middle of the axis is not on the ridge"
        );
    }

    /// Medial placement keeps frames a voxel apart: on a 25 × 5 × 5 beam with 16
    /// frames, seven of them used to snap to one point of the depth plateau
    /// near an end (a singular frame system). (That beam now has an axis,
    /// `super::super::axis`; its 25 × 4 × 4 neighbour keeps the ridge.)
    #[test]
    fn medial_frames_are_distinct() {
        let g = beam(25, 4);
        let lf = lame::compute_cpu(&g);
        let p = SamplingParams {
            frames: 16,
            medial_pull: SamplingParams::MEDIAL_PULL,
            ridge_ratio: SamplingParams::RIDGE_RATIO,
            ..Default::default()
        };
        let pl = place(&Exec::Cpu, &g, &lf.compliance, &p).unwrap();
        assert_eq!(pl.frames.len(), 16);
        for (i, a) in pl.frames.iter().enumerate() {
            for b in &pl.frames[..i] {
                let d = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
                assert!(d >= 0.99, "frames at {a:?} and {b:?}: {d} voxels apart");
            }
        }
    }

    /// On a straight beam with an axis (30 × 6 × 6 voxels), the frames whose
    /// cells hold the axis's ends sit at its end voxels, not half a cell short
    /// (a tail behind the last frame locks, `super::super::place`); a lone
    /// frame stays at the centre.
    #[test]
    fn axis_end_frames_sit_at_the_ends() {
        let g = beam(30, 6);
        let lf = lame::compute_cpu(&g);
        let p = |frames: usize| SamplingParams {
            frames,
            medial_pull: SamplingParams::MEDIAL_PULL,
            ridge_ratio: SamplingParams::RIDGE_RATIO,
            ..Default::default()
        };
        let pl = place(&Exec::Cpu, &g, &lf.compliance, &p(6)).unwrap();
        let xs: Vec<f64> = pl.frames.iter().map(|f| f[0]).collect();
        let (lo, hi) = xs
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(
            lo == 0.5 && hi == 29.5,
            "end frames at {lo} and {hi}: {xs:?}"
        );
        for f in &pl.frames {
            assert!(
                (f[1] - 3.0).abs() < 1e-9 && (f[2] - 3.0).abs() < 1e-9,
                "{f:?}"
            );
        }
        let one = place(&Exec::Cpu, &g, &lf.compliance, &p(1)).unwrap();
        assert!((one.frames[0][0] - 15.0).abs() <= 1.0, "{:?}", one.frames);
    }

    /// Medial placement puts every frame of a thick beam on its axis, also
    /// with an even section (between the four central rows); plain CVT
    /// placement does not.
    #[test]
    fn medial_placement_on_axis() {
        for ny in [4usize, 5] {
            let g = beam(30, ny);
            let lf = lame::compute_cpu(&g);
            let off = |p: &SamplingParams| {
                let pl = place(&Exec::Cpu, &g, &lf.compliance, p).unwrap();
                let a = 0.5 * ny as f64;
                pl.frames
                    .iter()
                    .map(|f| ((f[1] - a).powi(2) + (f[2] - a).powi(2)).sqrt())
                    .fold(0.0, f64::max)
            };
            let base = SamplingParams {
                frames: 9,
                ..Default::default()
            };
            let medial = SamplingParams {
                medial_pull: SamplingParams::MEDIAL_PULL,
                ridge_ratio: SamplingParams::RIDGE_RATIO,
                ..base.clone()
            };
            let (m, c) = (off(&medial), off(&base));
            assert!(
                m < 1e-9,
                "section {ny}: medial frames {m} voxels off the axis"
            );
            assert!(
                c > 0.4,
                "section {ny}: cvt frames only {c} off: the test shows nothing"
            );
        }
    }
}
