//! Broad phase and the per-step detection of all pairs: a bounding box per
//! body, the pairs whose boxes overlap, and the narrow phase ([`super::ldi`])
//! on each pair, on the CPU or the GPU.

use super::ldi::{mesh_aabb, pair_cpu, LdiParams, PairContact};
use super::Aabb;
use crate::error::Result;
use crate::gpu::Gpu;
use crate::mesh::TriMesh;

/// Pairs `(i, j)`, `i < j`, whose boxes overlap; `skip(i, j)` drops pairs that
/// cannot interact (two obstacles, or one body with itself).
pub fn overlapping_pairs(
    boxes: &[Option<Aabb>],
    skip: impl Fn(usize, usize) -> bool,
) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            let hit = match (&boxes[i], &boxes[j]) {
                (Some(a), Some(b)) => a.intersection(b).is_some(),
                _ => false,
            };
            if hit && !skip(i, j) {
                out.push((i, j));
            }
        }
    }
    out
}

/// Every pair's contact of one step.
#[derive(Clone, Debug, Default)]
pub struct Contacts {
    /// `(i, j, contact)` for each pair whose boxes overlap (volume may be 0).
    pub pairs: Vec<(usize, usize, PairContact)>,
    /// Summed intersection volume (m³).
    pub volume: f64,
    /// Fragments dropped with their pixels, over all pairs.
    pub overflow: u64,
}

/// Detects contacts between `bodies` (closed surfaces); `gpu` runs the narrow
/// phase in WGSL, `None` on the CPU twin.
///
/// ```
/// use voxframe::collide::{broad, Shape};
/// let a = Shape::cuboid([0.0; 3], [1.0; 3]).unwrap().surface();
/// let b = Shape::cuboid([0.9, 0.0, 0.0], [2.0, 1.0, 1.0]).unwrap().surface();
/// let c = Shape::cuboid([5.0; 3], [6.0; 3]).unwrap().surface();
/// let r = broad::detect(None, &[&a, &b, &c], &Default::default(), |_, _| false).unwrap();
/// assert_eq!(r.pairs.len(), 1);
/// assert!((r.volume - 0.1).abs() < 1e-4);
/// ```
pub fn detect(
    gpu: Option<&Gpu>,
    bodies: &[&TriMesh],
    p: &LdiParams,
    skip: impl Fn(usize, usize) -> bool,
) -> Result<Contacts> {
    let boxes: Vec<Option<Aabb>> = bodies.iter().map(|m| mesh_aabb(m)).collect();
    let mut out = Contacts::default();
    for (i, j) in overlapping_pairs(&boxes, skip) {
        let c = match gpu {
            Some(g) => super::ldi_gpu::pair_gpu(g, bodies[i], bodies[j], p)?,
            None => pair_cpu(bodies[i], bodies[j], p),
        };
        out.volume += c.volume;
        out.overflow += c.overflow;
        out.pairs.push((i, j, c));
    }
    Ok(out)
}
