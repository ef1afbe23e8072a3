//! Border-distance kernels ([`super::Kind::Border`]): weights that vary along
//! the path between neighbouring frames, not radially around each frame.
//!
//! Why: the Voronoi kernels of [`super::voronoi`] interpolate by the distances
//! to the frames themselves, so across a thick section (frames on the axis of
//! a beam) a weight falls off with the radius as well as along the axis. Affine
//! frames blended by such weights cannot bend without spurious shear and
//! stretch, and lock: a 25 × 5 × 5-voxel cantilever with 9 frames on its axis
//! and per-voxel integration deflected 42 % too little.
//!
//! Here the kernel of a pair of *adjacent* cells `f | g` (cells that share a
//! voxel face) is built from the compliance distance to their common border
//! only: for a voxel `p` of cell `f`, `t_g = b_g(p) / L_fg`, with `b_g` the
//! distance to the border of cell `g` (the isosurface-level field of
//! [`super::voronoi`], level 1) and `L_fg` the frame-to-border distance of the
//! pair (the mean of `b_g` at frame `f` and `b_f` at frame `g`). Kernels:
//! own frame `0.5 + 0.5·min(1, min_g t_g)`, each adjacent frame
//! `0.5·max(0, 1 − t_g)`, any other frame 0; then normalised. Between two
//! frames this is the 1-D hat of eq. 4.3, linear in compliance distance, and
//! across a beam whose cell borders are cross-sections it is constant over
//! each cross-section. Support: a frame's cell and the adjacent cells up to
//! their frames (the thesis's cut-off beyond the neighbour frame).
//!
//! CPU only: the GPU path computes these weights on the host too (they are an
//! input both paths share, uploaded once).

use crate::distance::graph::{edge_cost, Lattice};
use crate::distance::{DistanceField, Source, NONE};
use crate::voxel::VoxelGrid;
use std::collections::HashMap;

/// Dijkstra sources of `frames` that do not depend on which voxel holds a
/// point: every material voxel whose centre lies within `√3/2·h` of the frame
/// (the voxels around it: one at a voxel centre, up to eight at a corner),
/// at its exact distance. With the frame voxel alone, a frame on a voxel
/// corner (the axis of a beam an even number of voxels thick) measures from
/// half a voxel off, and two frames rounded to different sides tilt their
/// cell border.
pub fn point_sources(grid: &VoxelGrid, compliance: &[f32], frames: &[[f64; 3]]) -> Vec<Source> {
    let h = grid.spacing;
    let lat = Lattice::new(grid.dims);
    let mut out = Vec::new();
    for (f, p) in frames.iter().enumerate() {
        let Some(v) = grid.voxel_at(*p) else { continue };
        let c0 = lat.coords(v);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(i) = lat.offset(c0, [dx, dy, dz]) else {
                        continue;
                    };
                    let c = grid.centre(i);
                    let d = ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2))
                        .sqrt();
                    if compliance[i] > 0.0 && (i == v || d <= 0.8661 * h) {
                        out.push(Source {
                            voxel: i as u32,
                            label: f as u32,
                            dist: (compliance[i] as f64 * d) as f32,
                        });
                    }
                }
            }
        }
    }
    out
}

/// Seeds of the cell-border distance field: a voxel-slot of frame `f` whose
/// `δ = d_f − d_other` changes sign towards a 26-neighbour gets the distance
/// along that edge to the interpolated crossing, `|δ_i|/(|δ_i| + |δ_j|)·w_ij`,
/// the least over such neighbours. Why not [`super::iso_seed::seeds_cpu`]'s
/// `|δ|/2`: off the axis of a beam the lattice distance from a frame grows
/// with x by less than 1 per unit (`√2 − 1` where the transverse offset
/// dominates), so `|δ|/2` put the border too close to the rim voxels; their
/// weights then differed from the core's by ~0.06 across each section, which
/// locks affine frames in bending (docs/bench/frames_accuracy.md). The
/// crossing is exact for a border between two frames mirrored across it.
/// CPU only (the border kernels are computed on the host on both paths).
pub fn crossing_seeds(grid: &VoxelGrid, compliance: &[f32], f0: &DistanceField) -> Vec<Source> {
    let lat = Lattice::new(grid.dims);
    let mut out = Vec::new();
    for i in 0..compliance.len() {
        crossing_seeds_at(&lat, grid.spacing, compliance, f0, i, &mut out);
    }
    out
}

/// The seeds [`crossing_seeds`] gives voxel `i` (from the field at `i` and
/// its 26 neighbours only, for local updates).
pub fn crossing_seeds_at(
    lat: &Lattice,
    h: f64,
    compliance: &[f32],
    f0: &DistanceField,
    i: usize,
    out: &mut Vec<Source>,
) {
    let k = f0.k;
    let delta = |i: usize, f: u32| -> Option<f64> {
        let s = (0..k).find(|&s| f0.cell[i * k + s] == f)?;
        let d_f = f0.distance[i * k + s] as f64;
        let d_g = (0..k)
            .find(|&t| f0.cell[i * k + t] != NONE && f0.cell[i * k + t] != f)
            .map(|t| f0.distance[i * k + t] as f64)?;
        (d_f.is_finite() && d_g.is_finite()).then_some(d_f - d_g)
    };
    if !(compliance[i] > 0.0) {
        return;
    }
    for s in 0..k {
        let f = f0.cell[i * k + s];
        if f == NONE {
            break;
        }
        let Some(di) = delta(i, f) else { continue };
        let mut best = f64::INFINITY;
        lat.for_26(i, |j, l2| {
            if !(compliance[j] > 0.0) {
                return;
            }
            if let Some(dj) = delta(j, f) {
                if (di < 0.0) != (dj < 0.0) {
                    let w = edge_cost(h, compliance[i] as f64, compliance[j] as f64, l2);
                    best = best.min(di.abs() / (di.abs() + dj.abs()) * w);
                }
            }
        });
        if best.is_finite() {
            out.push(Source {
                voxel: i as u32,
                label: f,
                dist: best as f32,
            });
        }
    }
}

/// Adjacent cell pairs `(min, max)` of slot 0 of `f0` over material face neighbours.
pub fn adjacency(dims: [usize; 3], f0: &DistanceField) -> std::collections::HashSet<(u32, u32)> {
    let k = f0.k;
    let mut adj = std::collections::HashSet::new();
    let idx = |x: usize, y: usize, z: usize| x + dims[0] * (y + dims[1] * z);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let a = f0.cell[idx(x, y, z) * k];
                if a == NONE {
                    continue;
                }
                let mut see = |j: usize| {
                    let b = f0.cell[j * k];
                    if b != NONE && b != a {
                        adj.insert((a.min(b), a.max(b)));
                    }
                };
                if x + 1 < dims[0] {
                    see(idx(x + 1, y, z));
                }
                if y + 1 < dims[1] {
                    see(idx(x, y + 1, z));
                }
                if z + 1 < dims[2] {
                    see(idx(x, y, z + 1));
                }
            }
        }
    }
    adj
}

/// Unnormalised border-distance kernels per slot of `f0` (layout of
/// [`super::voronoi::kernels_cpu`]); `level` is the cell-border distance field
/// and `frame_voxel[f]` the voxel holding frame `f`.
pub fn kernels_cpu(
    dims: [usize; 3],
    f0: &DistanceField,
    level: &DistanceField,
    frame_voxel: &[usize],
) -> Vec<f32> {
    let k = f0.k;
    let n = f0.distance.len() / k;
    let span = spans(dims, f0, level, |f| frame_voxel.get(f as usize).copied());
    let mut out = vec![0.0f32; n * k];
    for i in 0..n {
        kernel_at(f0, level, &span, i, &mut out[i * k..(i + 1) * k]);
    }
    out
}

/// Frame-to-border distance `L_fg` of each adjacent cell pair `(min, max)`;
/// `frame_voxel(f)` is the voxel holding frame `f`.
pub fn spans(
    dims: [usize; 3],
    f0: &DistanceField,
    level: &DistanceField,
    frame_voxel: impl Fn(u32) -> Option<usize>,
) -> HashMap<(u32, u32), f64> {
    let mut span: HashMap<(u32, u32), f64> = HashMap::new();
    for (a, b) in adjacency(dims, f0) {
        let (Some(va), Some(vb)) = (frame_voxel(a), frame_voxel(b)) else {
            continue;
        };
        let ab = level.of(va, b).map(|x| x as f64);
        let ba = level.of(vb, a).map(|x| x as f64);
        let half = f0.of(va, b).map(|d| 0.5 * d as f64);
        let l = match (ab, ba) {
            (Some(x), Some(y)) => 0.5 * (x + y),
            (Some(x), None) | (None, Some(x)) => x,
            (None, None) => match half {
                Some(h) => h,
                None => continue,
            },
        };
        if l > 0.0 && l.is_finite() {
            span.insert((a, b), l);
        }
    }
    span
}

/// The border kernels of voxel `i` into `out` (its `k` slots).
pub fn kernel_at(
    f0: &DistanceField,
    level: &DistanceField,
    span: &HashMap<(u32, u32), f64>,
    i: usize,
    out: &mut [f32],
) {
    let k = f0.k;
    out.fill(0.0);
    let f = f0.cell[i * k];
    if f == NONE {
        return;
    }
    let mut tmin = 1.0f64;
    for s in 1..k {
        let g = f0.cell[i * k + s];
        if g == NONE {
            break;
        }
        let Some(&l) = span.get(&(f.min(g), f.max(g))) else {
            continue;
        };
        let t = level
            .of(i, g)
            .map(|b| b as f64 / l)
            .unwrap_or(f64::INFINITY);
        tmin = tmin.min(t);
        out[s] = (0.5 * (1.0 - t)).max(0.0) as f32;
    }
    out[0] = (0.5 + 0.5 * tmin.max(0.0)) as f32;
}

#[cfg(test)]
mod tests {
    use crate::gpu::Exec;
    use crate::shape::{self, Kind, ShapeParams};
    use crate::voxel::{lame, Material, VoxelGrid};

    fn beam(nx: usize, ny: usize) -> VoxelGrid {
        let mut g = VoxelGrid::empty([nx, ny, ny], 1.0, [0.0; 3]);
        for i in 0..g.len() {
            g.set(i, Material::default(), 1);
        }
        g
    }

    fn weights(g: &VoxelGrid, frames: &[[f64; 3]], kind: Kind) -> shape::Weights {
        let lf = lame::compute_cpu(g);
        let p = ShapeParams {
            kind,
            ..Default::default()
        };
        shape::compute(&Exec::Cpu, g, &lf.compliance, frames, &p)
            .unwrap()
            .weights
    }

    /// One voxel across: the 1-D hats of eq. 4.3 (linear between adjacent
    /// frames, zero beyond the neighbour frame), summing to 1.
    #[test]
    fn one_d_hats() {
        let g = beam(17, 1);
        let fr = [[0.5, 0.5, 0.5], [8.5, 0.5, 0.5], [16.5, 0.5, 0.5]];
        let w = weights(&g, &fr, Kind::Border);
        let d1 = w.dense(1);
        for x in 0..17 {
            let exact = 1.0 - ((x as f64 - 8.0).abs() / 8.0);
            assert!(
                (d1[x] as f64 - exact).abs() < 0.02,
                "x {x}: {} vs {exact}",
                d1[x]
            );
            let s: f32 = w.of(x).map(|s| s.1).sum();
            assert!((s - 1.0).abs() < 1e-5);
        }
        assert_eq!(w.dense(0)[12], 0.0, "frame 0 reaches past frame 1");
    }

    /// Across a thick beam with frames on its axis the weights are constant
    /// over each cross-section (within 2%); the Voronoi kernels vary across it
    /// by more than 10% (what locks affine frames).
    #[test]
    fn constant_over_cross_sections() {
        let g = beam(25, 5);
        let fr: Vec<[f64; 3]> = (0..5).map(|k| [0.5 + 6.0 * k as f64, 2.5, 2.5]).collect();
        let spread = |kind: Kind| {
            let w = weights(&g, &fr, kind);
            let mut worst = 0.0f32;
            for f in 0..fr.len() as u32 {
                let d = w.dense(f);
                for x in 0..25 {
                    let col: Vec<f32> = (0..25).map(|yz| d[x + 25 * yz]).collect();
                    let (lo, hi) = col
                        .iter()
                        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
                    worst = worst.max(hi - lo);
                }
            }
            worst
        };
        let (b, v) = (spread(Kind::Border), spread(Kind::Voronoi));
        assert!(b < 0.02, "border weights vary by {b} over a section");
        assert!(
            v > 0.1,
            "voronoi spread {v}: the comparison no longer shows the problem"
        );
    }
}
