//! Weight gradients by central differences on the voxel grid (CPU twin of the
//! `gradient` entry of `shaders/shape/weights.wgsl`): `(w(i+e) − w(i−e))/2h`,
//! one-sided `(w(i+e) − w(i))/h` where a neighbour is empty or outside, 0 when
//! both are. A frame absent from a neighbour's slots has weight 0 there.

use super::Weights;
use crate::distance::graph::Lattice;

/// Weight of `frame` at voxel `j`.
#[inline]
pub fn weight_of(w: &Weights, j: usize, frame: u32) -> f32 {
    (j * w.k..(j + 1) * w.k)
        .find(|&s| w.frame[s] == frame)
        .map(|s| w.weight[s])
        .unwrap_or(0.0)
}

/// Fills `w.gradient` from `w.weight`; `material[i]` says whether voxel i is material.
pub fn gradient_cpu(dims: [usize; 3], h: f64, material: &[bool], w: &mut Weights) {
    let lat = Lattice::new(dims);
    let k = w.k;
    let n = material.len();
    let mut g = vec![[0.0f32; 3]; n * k];
    for i in 0..n {
        gradient_at(&lat, h, material, w, i, &mut g[i * k..(i + 1) * k]);
    }
    w.gradient = g;
}

/// The gradients of voxel `i`'s slots into `g` (its `k` slots; zero where
/// the voxel is empty or the slot unused): from the weights of `i` and its
/// six face neighbours only.
pub fn gradient_at(
    lat: &Lattice,
    h: f64,
    material: &[bool],
    w: &Weights,
    i: usize,
    g: &mut [[f32; 3]],
) {
    g.fill([0.0; 3]);
    if !material[i] {
        return;
    }
    let k = w.k;
    let c = lat.coords(i);
    for (t, s) in (i * k..(i + 1) * k).enumerate() {
        let f = w.frame[s];
        if f == Weights::NONE {
            break;
        }
        let wi = w.weight[s] as f64;
        for a in 0..3 {
            let mut o = [0i64; 3];
            o[a] = 1;
            let p = lat.offset(c, o).filter(|&j| material[j]);
            o[a] = -1;
            let m = lat.offset(c, o).filter(|&j| material[j]);
            let d = match (p, m) {
                (Some(p), Some(m)) => {
                    (weight_of(w, p, f) as f64 - weight_of(w, m, f) as f64) / (2.0 * h)
                }
                (Some(p), None) => (weight_of(w, p, f) as f64 - wi) / h,
                (None, Some(m)) => (wi - weight_of(w, m, f) as f64) / h,
                (None, None) => 0.0,
            };
            g[t][a] = d as f32;
        }
    }
}
