//! The axis of straight elongated parts with a flat or a wide section
//! (plates, beams of rectangular section, thick beams), where medial
//! placement puts their sampled frames.
//!
//! Why: the depth ridge of [`super::medial`] is a curve in a beam of square
//! section, and frames snapped to it lie on the beam's axis. In a flat part
//! the ridge is a sheet (a plate two voxels thick is all ridge), and the
//! compliance-space CVT spreads frames across it: on the bench's graded plate
//! (0.2 × 0.1 × 0.02 m, E from 1e6 down to 1e5 Pa) six of eight frames went to
//! the soft end, side by side across the width. Their hats then vary across
//! the plate and affine frames lock in traction (10 % L2 off fine hexfem at
//! 8 frames). Frames on the principal line instead give cell borders that are
//! cross-sections, where the border weights are constant. A wide square
//! section does the same once frames are closer than its width: on a
//! 0.5 × 0.1² m cantilever ten voxels across, 16 frames went in pairs
//! two and a half voxels off the axis and the beam was 22 % stiff (0.6 % on
//! the axis). Five voxels across are enough once the end frames sit at the
//! axis's ends (`place`): the bench's 0.8 × 0.1² m cantilever at 2 cm
//! (ν = 0, against Timoshenko) went from −8.2 / −12.0 % (mid / tip) at 9
//! frames on its ridge to +0.9 / +0.6 % on the axis. A section four voxels
//! across keeps its ridge, which holds its frames on the axis already (the
//! 0.4 × 0.08² m beam at 2 cm: +1.5 / −0.4 % at 9 frames on the ridge,
//! +3.5 / +2.5 % on an axis, where only 10 fit).
//!
//! A part takes an axis when its principal extents satisfy `e₁ ≥ 1.8 e₂`
//! (elongated) and `e₂ ≥ 1.5 e₃` or `e₃ ≥ 5 h` (a flat or a wide section),
//! and its principal line through the centroid stays in the material
//! over 95 % of its length (straight), at least half of it through voxels
//! that are neither near-rigid nor held. Its axis voxels are those whose centre
//! lies within `0.75 h` of the line (one voxel where the line runs through
//! centres, four where it runs along their edges), near-rigid and held voxels
//! excepted; a frame on one sits at the centre's projection on the line.

use crate::voxel::VoxelGrid;

/// Principal extents ratios that make a part elongated and its section flat.
const ELONGATED: f64 = 1.8;
const FLAT: f64 = 1.5;
/// Voxels across that make a square section wide (see the module doc).
const WIDE: f64 = 5.0;
/// Least distance between frames on an axis, in voxels (see `place`).
pub const SPACING: f64 = 2.0;
/// Share of the principal line's voxel stations that must hold a free axis
/// voxel (not near-rigid, not held).
const FREE: f64 = 0.5;
/// Share of the principal line that must lie in the part's material.
const STRAIGHT: f64 = 0.95;

/// One part's line `c + t e`, `t ∈ [t0, t1]` (its voxel centres' projections).
#[derive(Clone, Debug)]
pub struct Axis {
    pub centre: [f64; 3],
    pub direction: [f64; 3],
    pub t0: f64,
    pub t1: f64,
}

/// The axes of a voxel map's parts, with each voxel's part axis.
#[derive(Clone, Debug, Default)]
pub struct Axes {
    pub axes: Vec<Axis>,
    /// Per voxel: the index of its part's axis, or `u32::MAX`.
    of: Vec<u32>,
    /// Per voxel: an axis voxel that may carry a frame.
    on: Vec<bool>,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Axis {
    /// The part's axis, when it is straight and elongated, with a flat or a
    /// wide section.
    pub fn of_part(grid: &VoxelGrid, part: &[u32]) -> Option<Axis> {
        if part.len() < 8 {
            return None;
        }
        let n = part.len() as f64;
        let mut c = [0.0; 3];
        for &v in part {
            let x = grid.centre(v as usize);
            (0..3).for_each(|a| c[a] += x[a] / n);
        }
        let mut m = glam::DMat3::ZERO;
        for &v in part {
            let x = grid.centre(v as usize);
            let d = glam::DVec3::new(x[0] - c[0], x[1] - c[1], x[2] - c[2]);
            m += glam::DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        }
        let (_, vecs) = crate::frames::linalg::sym_eigen(m);
        let dirs = [0, 1, 2].map(|k| vecs.col(k).to_array());
        let h = grid.spacing;
        let range = |e: [f64; 3]| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in part {
                let x = grid.centre(v as usize);
                let t = dot([x[0] - c[0], x[1] - c[1], x[2] - c[2]], e);
                lo = lo.min(t);
                hi = hi.max(t);
            }
            (lo, hi)
        };
        let mut ext: Vec<(f64, usize)> = (0..3)
            .map(|k| {
                let (lo, hi) = range(dirs[k]);
                (hi - lo + h, k)
            })
            .collect();
        ext.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let flat = ext[1].0 >= FLAT * ext[2].0;
        let wide = ext[2].0 >= WIDE * h;
        if ext[0].0 < ELONGATED * ext[1].0 || !(flat || wide) {
            return None;
        }
        let e = dirs[ext[0].1];
        let (t0, t1) = range(e);
        let set: std::collections::HashSet<u32> = part.iter().copied().collect();
        let samples = ((t1 - t0) / (0.5 * h)).ceil().max(1.0) as usize;
        let inside = (0..=samples)
            .filter(|&s| {
                let t = t0 + (t1 - t0) * s as f64 / samples as f64;
                let p = [0, 1, 2].map(|a| c[a] + t * e[a]);
                grid.voxel_at(p).is_some_and(|v| set.contains(&(v as u32)))
            })
            .count();
        (inside as f64 >= STRAIGHT * (samples + 1) as f64).then_some(Axis {
            centre: c,
            direction: e,
            t0,
            t1,
        })
    }

    /// Abscissa of `p` along the axis.
    pub fn t(&self, p: [f64; 3]) -> f64 {
        dot([0, 1, 2].map(|a| p[a] - self.centre[a]), self.direction)
    }

    /// The projection of `p` on the line.
    pub fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let t = self.t(p);
        [0, 1, 2].map(|a| self.centre[a] + t * self.direction[a])
    }

    fn distance(&self, p: [f64; 3]) -> f64 {
        let q = self.project(p);
        (0..3).map(|a| (p[a] - q[a]).powi(2)).sum::<f64>().sqrt()
    }
}

impl Axes {
    /// The axes of `parts` (the material's connected components); voxels in
    /// `excluded` (near-rigid, held) never carry an axis frame.
    pub fn find(grid: &VoxelGrid, parts: &[Vec<u32>], excluded: &[bool]) -> Axes {
        let n = grid.len();
        let mut out = Axes {
            axes: Vec::new(),
            of: vec![u32::MAX; n],
            on: vec![false; n],
        };
        for part in parts {
            let Some(axis) = Axis::of_part(grid, part) else {
                continue;
            };
            let h = grid.spacing;
            let on: Vec<u32> = part
                .iter()
                .copied()
                .filter(|&v| {
                    let i = v as usize;
                    !excluded[i] && axis.distance(grid.centre(i)) <= 0.75 * h
                })
                .collect();
            // Mostly held or near-rigid along its line (a knee's bones): no
            // beam to sample, and an axis would take only a frame or two.
            let mut stations: Vec<i64> = on
                .iter()
                .map(|&v| (axis.t(grid.centre(v as usize)) / h).round() as i64)
                .collect();
            stations.sort_unstable();
            stations.dedup();
            if (stations.len() as f64) < FREE * ((axis.t1 - axis.t0) / h + 1.0) {
                continue;
            }
            let k = out.axes.len() as u32;
            for &v in part {
                out.of[v as usize] = k;
            }
            for &v in &on {
                out.on[v as usize] = true;
            }
            out.axes.push(axis);
        }
        out
    }

    /// The axis of voxel `i`'s part.
    pub fn of(&self, i: usize) -> Option<&Axis> {
        self.axes.get(*self.of.get(i)? as usize)
    }

    /// Whether a frame may sit on voxel `i`'s axis point.
    pub fn on_axis(&self, i: usize) -> bool {
        self.on.get(i).copied().unwrap_or(false)
    }

    /// Per axis, its frame-carrying voxels of least and greatest abscissa:
    /// where the end frames of its part go (see `place`).
    pub fn ends(&self, grid: &VoxelGrid) -> Vec<[u32; 2]> {
        let mut best: Vec<Option<[(f64, u32); 2]>> = vec![None; self.axes.len()];
        for i in (0..self.on.len()).filter(|&i| self.on[i]) {
            let k = self.of[i] as usize;
            let t = self.axes[k].t(grid.centre(i));
            let e = best[k].get_or_insert([(t, i as u32); 2]);
            if t < e[0].0 {
                e[0] = (t, i as u32);
            }
            if t > e[1].0 {
                e[1] = (t, i as u32);
            }
        }
        best.into_iter()
            .flatten()
            .map(|e| [e[0].1, e[1].1])
            .collect()
    }

    /// Lloyd's move on an axis: the axis voxel of `cell` whose projection is
    /// nearest the projection of the cell's `weight`-weighted centroid.
    pub fn lloyd(
        &self,
        grid: &VoxelGrid,
        cell: &[u32],
        weight: impl Fn(usize) -> f64,
    ) -> Option<u32> {
        let axis = self.of(*cell.first()? as usize)?;
        let (mut c, mut w) = ([0.0; 3], 0.0);
        for &v in cell {
            let (x, k) = (grid.centre(v as usize), weight(v as usize));
            (0..3).for_each(|a| c[a] += k * x[a]);
            w += k;
        }
        if !(w > 0.0) {
            return None;
        }
        let t = axis.t(c.map(|x| x / w));
        cell.iter()
            .copied()
            .filter(|&v| self.on_axis(v as usize))
            .min_by(|&a, &b| {
                let da = (axis.t(grid.centre(a as usize)) - t).abs();
                let db = (axis.t(grid.centre(b as usize)) - t).abs();
                da.total_cmp(&db).then(a.cmp(&b))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::voxel::{Material, VoxelGrid};

    fn block(dims: [usize; 3]) -> (VoxelGrid, Vec<u32>) {
        let mut g = VoxelGrid::empty(dims, 0.01, [0.0; 3]);
        for i in 0..g.len() {
            g.set(i, Material::default(), 1);
        }
        let all = (0..g.len() as u32).collect();
        (g, all)
    }

    #[test]
    fn a_plate_and_a_wide_beam_have_their_long_line_a_narrow_beam_none() {
        let (g, all) = block([20, 10, 2]);
        let a = Axis::of_part(&g, &all).expect("a plate is flat and elongated");
        assert!(a.direction[0].abs() > 1.0 - 1e-9);
        assert!((a.centre[1] - 0.05).abs() < 1e-12 && (a.centre[2] - 0.01).abs() < 1e-12);
        let axes = Axes::find(&g, std::slice::from_ref(&all), &vec![false; g.len()]);
        // The line runs along voxel edges: four voxels per abscissa.
        assert_eq!((0..g.len()).filter(|&i| axes.on_axis(i)).count(), 20 * 4);
        let (g, all) = block([20, 4, 4]);
        assert!(
            Axis::of_part(&g, &all).is_none(),
            "a narrow square section keeps its ridge"
        );
        let (g, all) = block([20, 6, 6]);
        let a = Axis::of_part(&g, &all).expect("a wide square section has an axis");
        assert!(a.direction[0].abs() > 1.0 - 1e-9);
        let (g, all) = block([10, 6, 6]);
        assert!(
            Axis::of_part(&g, &all).is_none(),
            "a wide block is not elongated"
        );
        let (g, all) = block([12, 10, 2]);
        assert!(Axis::of_part(&g, &all).is_none(), "not elongated");
    }

    #[test]
    fn a_bent_part_has_no_axis() {
        // A flat arc (a C of 30 x 12 x 2 voxels, 3 voxels wide): elongated and
        // flat, but its principal line runs through the hole.
        let (mut g, _) = block([30, 12, 2]);
        let mut part = Vec::new();
        for i in 0..g.len() {
            let [x, y, _] = g.coords(i);
            if x < 3 || x >= 27 || y < 3 {
                part.push(i as u32);
            } else {
                g.clear(i);
            }
        }
        assert!(Axis::of_part(&g, &part).is_none());
    }
}
