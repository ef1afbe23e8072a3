//! Kernels -> normalised sparse weights with pins (CPU twin of the `normalize`
//! entry of `shaders/shape/weights.wgsl`).
//!
//! Slot `s` of voxel `i` keeps frame `f0.cell[i*k+s]` (the `max_influences`
//! nearest frames in compliance distance) with weight `v_s / Σ v`. A pinned voxel
//! (pin frame `p`) gets the single weight 1 on `p`. Voxels no frame reaches keep
//! no slots (their weights are all 0; placement reports them).

use super::Weights;
use crate::distance::{DistanceField, NONE};

/// Normalised weights (gradients zero: see [`super::gradient`]).
pub fn normalize_cpu(f0: &DistanceField, kernel: &[f32], pins: &[u32]) -> Weights {
    let k = f0.k;
    let n = f0.distance.len() / k;
    let mut w = Weights {
        k,
        frame: vec![NONE; n * k],
        weight: vec![0.0; n * k],
        gradient: vec![[0.0; 3]; n * k],
    };
    for i in 0..n {
        normalize_at(f0, &kernel[i * k..(i + 1) * k], pins[i], i, &mut w);
    }
    w
}

/// Writes voxel `i`'s normalised slots into `w` (its slots must be unused on
/// entry) from its kernels `kernel` and pin frame `pin`.
pub fn normalize_at(f0: &DistanceField, kernel: &[f32], pin: u32, i: usize, w: &mut Weights) {
    let k = f0.k;
    if pin != NONE {
        w.frame[i * k] = pin;
        w.weight[i * k] = 1.0;
        return;
    }
    let sum: f64 = kernel.iter().map(|&v| v as f64).sum();
    if !(sum > 0.0) {
        return;
    }
    let mut t = 0;
    for s in 0..k {
        let v = kernel[s];
        if f0.cell[i * k + s] != NONE && v > 0.0 {
            w.frame[i * k + t] = f0.cell[i * k + s];
            w.weight[i * k + t] = (v as f64 / sum) as f32;
            t += 1;
        }
    }
}
