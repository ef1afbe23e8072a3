//! Axial weights of straight flat parts: every voxel of a part that has an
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
//! A part whose pins do not cover whole sections (a clamp over part of the
//! width) keeps its own weights: copying would spread the pin over the section.
//! Gradients are recomputed by the caller from the copied weights.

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

    #[test]
    fn a_square_beam_keeps_its_weights() {
        assert!(representatives(&plate([20, 4, 4]), &vec![NONE; 320]).is_none());
    }
}
