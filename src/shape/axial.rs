//! Axial weights of straight parts with an axis: every voxel of a part that has an
//! axis ([`crate::sampling::axis`]) takes the weights of the axis voxel at its
//! abscissa, so the weights are constant over each cross-section, like the
//! 1-D shape functions of a beam (the thesis's 0.8 % at 9 frames used
//! analytic 1-D weights on the axis).
//!
//! Why: medial placement puts such a part's frames on its axis, but their
//! compliance distances still grow radially from each frame point, while a
//! near-rigid part or a clamp is a source over its whole section. Their cell
//! borders then curve along the part's edges. On the bench plate with a rigid
//! middle third, the rigid frame's cell reached along both edges of the soft
//! end, which moved nearly rigidly: 56 % L2 off fine hexfem at 8 frames.
//!
//! The copied weights are then replaced by 1-D hats linear in compliance
//! along the axis ([`write_hats`]), where the part's frames order along it.
//!
//! A part whose pins do not cover whole sections (a clamp over part of the
//! width) keeps its own weights: copying would spread the pin over the section.
//! Gradients are recomputed by the caller from the written weights.

use super::Weights;
use crate::distance::NONE;
use crate::sampling::axis::Axis;
use crate::sampling::rigid;
use crate::voxel::VoxelGrid;

/// Each voxel's representative on its part's axis (itself where not in an
/// axial part), or `None` when no part has an axis.
pub fn representatives(grid: &VoxelGrid, pins: &[u32]) -> Option<Vec<u32>> {
    let n = grid.len();
    let material: Vec<bool> = (0..n).map(|i| grid.is_material(i)).collect();
    let mut rep: Vec<u32> = (0..n as u32).collect();
    let mut any = false;
    for part in rigid::components(grid.dims, &material) {
        let Some(axis) = Axis::of_part(grid, &part) else {
            continue;
        };
        // Axis voxels sorted by abscissa, then distance to the line, then index.
        let h = grid.spacing;
        let mut line: Vec<(f64, f64, u32)> = part
            .iter()
            .filter_map(|&v| {
                let c = grid.centre(v as usize);
                let q = axis.project(c);
                let d = (0..3).map(|a| (c[a] - q[a]).powi(2)).sum::<f64>().sqrt();
                (d <= 0.75 * h).then_some((axis.t(c), d, v))
            })
            .collect();
        line.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(a.1.total_cmp(&b.1))
                .then(a.2.cmp(&b.2))
        });
        if line.is_empty() {
            continue;
        }
        let nearest = |t: f64| {
            let i = line.partition_point(|e| e.0 < t);
            let mut best = (f64::INFINITY, f64::INFINITY, u32::MAX);
            for e in &line[i.saturating_sub(4)..(i + 4).min(line.len())] {
                let key = ((e.0 - t).abs(), e.1, e.2);
                if (key.0, key.1, key.2) < best {
                    best = key;
                }
            }
            best.2
        };
        let local: Vec<(u32, u32)> = part
            .iter()
            .map(|&v| (v, nearest(axis.t(grid.centre(v as usize)))))
            .collect();
        if local
            .iter()
            .any(|&(v, r)| pins[v as usize] != pins[r as usize])
        {
            continue;
        }
        for (v, r) in local {
            rep[v as usize] = r;
        }
        any = true;
    }
    any.then_some(rep)
}

/// Copies each voxel's weights from its representative; returns how many
/// voxels changed. Gradients are left to the caller.
pub fn project(rep: &[u32], w: &mut Weights) -> usize {
    let k = w.k;
    let mut changed = 0;
    for (v, &r) in rep.iter().enumerate() {
        let r = r as usize;
        if r == v || w.frame[r * k] == NONE {
            continue;
        }
        for s in 0..k {
            w.frame[v * k + s] = w.frame[r * k + s];
            w.weight[v * k + s] = w.weight[r * k + s];
        }
        changed += 1;
    }
    changed
}

/// The 1-D compliance hats of the axial parts, written over each voxel of a
/// part (after [`representatives`] accepted it: `rep[v] != v`); returns how
/// many voxels were written. The other parts, and one whose frames do not
/// order along its axis, keep their copied weights.
///
/// Each frame of the part is a knot on the compliance coordinate
/// `C(t) = ∫ c dt` along the axis (`c` the section's mean compliance on the
/// axis voxels): a point at its own abscissa, or the interval its pinned
/// voxels span (a clamp, a near-rigid part). Between two knots the weights
/// are linear in `C`, beyond the end knots the end frame weighs 1.
///
/// Why: 1-D weights linear in compliance hold the exact solution of a bar in
/// traction (`u′ ∝ 1/E`). The copied Voronoi weights do not: on the bench
/// plate with a rigid middle third, the rigid frame weighed 0.07–0.28 over
/// the soft third's sections, the frames weighed 0.67–0.94 at their own
/// voxels, and the plate was 3.4 % stiff at ν = 0.
pub fn write_hats(
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    pins: &[u32],
    rep: &[u32],
    w: &mut Weights,
) -> usize {
    if w.k < 2 {
        return 0;
    }
    let n = grid.len();
    let material: Vec<bool> = (0..n).map(|i| grid.is_material(i)).collect();
    let mut written = 0;
    for part in rigid::components(grid.dims, &material) {
        if part.iter().all(|&v| rep[v as usize] == v) {
            continue;
        }
        let Some(axis) = Axis::of_part(grid, &part) else {
            continue;
        };
        if let Some(hats) = Hats::of_part(grid, compliance, frames, pins, &part, &axis) {
            for &v in &part {
                let v = v as usize;
                let t = axis.t(grid.centre(v));
                hats.write(
                    hats.c(t),
                    pins[v],
                    &mut w.frame[v * w.k..(v + 1) * w.k],
                    &mut w.weight[v * w.k..(v + 1) * w.k],
                );
            }
            written += part.len();
        }
    }
    written
}

/// A part's compliance coordinate and its frames' knots on it.
struct Hats {
    /// Distinct abscissae of the axis voxels and `C` there.
    t: Vec<f64>,
    c: Vec<f64>,
    /// `(C low, C high, frame)`, sorted and disjoint.
    knots: Vec<(f64, f64, u32)>,
}

impl Hats {
    fn of_part(
        grid: &VoxelGrid,
        compliance: &[f32],
        frames: &[[f64; 3]],
        pins: &[u32],
        part: &[u32],
        axis: &Axis,
    ) -> Option<Hats> {
        let h = grid.spacing;
        let mut line: Vec<(f64, f64)> = part
            .iter()
            .filter_map(|&v| {
                let x = grid.centre(v as usize);
                let q = axis.project(x);
                let d = (0..3).map(|a| (x[a] - q[a]).powi(2)).sum::<f64>().sqrt();
                (d <= 0.75 * h).then_some((axis.t(x), compliance[v as usize] as f64))
            })
            .collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        // Sections: the axis voxels at one abscissa, their mean compliance.
        let mut sec: Vec<(f64, f64, usize)> = Vec::new();
        for (t, c) in line {
            match sec.last_mut() {
                Some(l) if t - l.0 < 1e-6 * h => {
                    l.1 += c;
                    l.2 += 1;
                }
                _ => sec.push((t, c, 1)),
            }
        }
        let mut hats = Hats {
            t: Vec::with_capacity(sec.len()),
            c: Vec::with_capacity(sec.len()),
            knots: Vec::new(),
        };
        let mut acc = 0.0;
        for (k, &(t, c, m)) in sec.iter().enumerate() {
            let c = c / m as f64;
            if k > 0 {
                let (tp, cp, mp) = sec[k - 1];
                acc += (t - tp) * 0.5 * (c + cp / mp as f64);
            }
            hats.t.push(t);
            hats.c.push(acc);
        }
        let mut in_part = vec![false; grid.len()];
        part.iter().for_each(|&v| in_part[v as usize] = true);
        for (f, x) in frames.iter().enumerate() {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in part {
                if pins[v as usize] == f as u32 {
                    let c = hats.c(axis.t(grid.centre(v as usize)));
                    lo = lo.min(c);
                    hi = hi.max(c);
                }
            }
            if lo.is_finite() {
                hats.knots.push((lo, hi, f as u32));
            } else if grid.voxel_at(*x).is_some_and(|v| in_part[v]) {
                let c = hats.c(axis.t(*x));
                hats.knots.push((c, c, f as u32));
            }
        }
        hats.knots.sort_by(|a, b| a.0.total_cmp(&b.0));
        let ordered = hats.knots.windows(2).all(|p| p[0].1 < p[1].0);
        (!hats.knots.is_empty() && ordered).then_some(hats)
    }

    /// `C` at abscissa `t`, linear between sections, constant beyond the ends.
    fn c(&self, t: f64) -> f64 {
        let i = self.t.partition_point(|&x| x < t);
        if i == 0 {
            return self.c[0];
        }
        if i == self.t.len() {
            return self.c[i - 1];
        }
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        self.c[i - 1] + s * (self.c[i] - self.c[i - 1])
    }

    /// The weights at compliance coordinate `c` into one voxel's slots (a
    /// pinned voxel keeps weight 1 on its pin).
    fn write(&self, c: f64, pin: u32, frame: &mut [u32], weight: &mut [f32]) {
        frame.fill(NONE);
        weight.fill(0.0);
        let j = self.knots.partition_point(|k| k.1 < c);
        let one = if pin != NONE {
            Some(pin)
        } else if j == self.knots.len() {
            Some(self.knots[j - 1].2)
        } else if j == 0 || self.knots[j].0 <= c {
            Some(self.knots[j].2)
        } else {
            None
        };
        match one {
            Some(f) => {
                frame[0] = f;
                weight[0] = 1.0;
            }
            None => {
                let (a, b) = (self.knots[j - 1], self.knots[j]);
                let s = (c - a.1) / (b.0 - a.1);
                frame[0] = a.2;
                weight[0] = (1.0 - s) as f32;
                frame[1] = b.2;
                weight[1] = s as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::voxel::{Material, VoxelGrid};

    fn plate(dims: [usize; 3]) -> VoxelGrid {
        let mut g = VoxelGrid::empty(dims, 0.01, [0.0; 3]);
        for i in 0..g.len() {
            g.set(i, Material::default(), 1);
        }
        g
    }

    #[test]
    fn a_plate_voxel_takes_the_weights_of_its_section_on_the_axis() {
        let g = plate([20, 10, 2]);
        let rep = representatives(&g, &vec![NONE; g.len()]).expect("the plate has an axis");
        for i in 0..g.len() {
            let r = rep[i] as usize;
            let (a, b) = (g.coords(i), g.coords(r));
            assert_eq!(a[0], b[0], "same section");
            assert!((4..=5).contains(&b[1]) && b[2] <= 1, "on the axis: {b:?}");
        }
        // A pin over part of the width keeps the plate's own weights.
        let mut pins = vec![NONE; g.len()];
        pins[g.index(0, 0, 0)] = 0;
        assert!(representatives(&g, &pins).is_none());
        // A pin over whole sections does not.
        for i in 0..g.len() {
            if g.coords(i)[0] == 0 {
                pins[i] = 0;
            }
        }
        assert!(representatives(&g, &pins).is_some());
    }

    /// A bar of two materials with a held end and two free frames: the
    /// weights are 1 over the pins and at each frame, linear in compliance
    /// between knots, constant over each section, and sum to 1.
    #[test]
    fn hats_are_linear_in_compliance_between_knots() {
        let mut g = plate([20, 6, 2]);
        let soft = Material {
            young: 2.5e5,
            ..Material::default()
        };
        for i in 0..g.len() {
            if g.coords(i)[0] >= 10 {
                g.set(i, soft, 1);
            }
        }
        let compliance: Vec<f32> = (0..g.len()).map(|i| 1e6 / g.young[i]).collect();
        let mut pins = vec![NONE; g.len()];
        for i in 0..g.len() {
            if g.coords(i)[0] == 0 {
                pins[i] = 0;
            }
        }
        let frames = [
            [0.005, 0.03, 0.01],
            [0.075, 0.03, 0.01],
            [0.155, 0.03, 0.01],
        ];
        let rep = representatives(&g, &pins).expect("an axis part");
        let mut w = Weights {
            k: 4,
            frame: vec![NONE; 4 * g.len()],
            weight: vec![0.0; 4 * g.len()],
            gradient: vec![[0.0; 3]; 4 * g.len()],
        };
        assert_eq!(
            write_hats(&g, &compliance, &frames, &pins, &rep, &mut w),
            g.len()
        );
        let c = |x: usize| -> f64 {
            // C at column x's centre: stiff columns 0..10 count 1, soft ones 4.
            (0..x)
                .map(|j| 0.5 * (compliance_of(j) + compliance_of(j + 1)))
                .sum()
        };
        fn compliance_of(x: usize) -> f64 {
            if x >= 10 {
                4.0
            } else {
                1.0
            }
        }
        for i in 0..g.len() {
            let x = g.coords(i)[0];
            let at = |f: u32| weight_of(&w, i, f) as f64;
            let sum: f64 = (0..3).map(at).sum();
            assert!((sum - 1.0).abs() < 1e-6, "voxel {i}: Σw = {sum}");
            let expect = if x <= 7 {
                let s = (c(x) - c(0)) / (c(7) - c(0));
                [1.0 - s, s, 0.0]
            } else {
                let s = (c(x) - c(7)) / (c(15) - c(7));
                [0.0, 1.0 - s, s].map(|v: f64| v.clamp(0.0, 1.0))
            };
            let expect = if x >= 15 { [0.0, 0.0, 1.0] } else { expect };
            for f in 0..3 {
                assert!(
                    (at(f) - expect[f as usize]).abs() < 1e-6,
                    "column {x}, frame {f}: {} against {}",
                    at(f),
                    expect[f as usize]
                );
            }
        }
    }

    fn weight_of(w: &Weights, i: usize, f: u32) -> f32 {
        crate::shape::gradient::weight_of(w, i, f)
    }

    #[test]
    fn a_square_beam_keeps_its_weights() {
        assert!(representatives(&plate([20, 4, 4]), &vec![NONE; 320]).is_none());
    }
}
