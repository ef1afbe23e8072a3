//! Test weights for the frame-model tests (the shape-function stage provides
//! the real ones): analytic, normalised, with exact gradients.
#![allow(dead_code)]

use voxframe::shape::Weights;
use voxframe::voxel::{Material, VoxelGrid};

/// A box of one material.
pub fn box_grid(dims: [usize; 3], h: f64, m: Material) -> VoxelGrid {
    let mut g = VoxelGrid::empty(dims, h, [0.0; 3]);
    for i in 0..g.len() {
        g.set(i, m, 1);
    }
    g
}

/// Normalised inverse-squared-distance weights of every frame, exact gradients.
pub fn inverse_distance(grid: &VoxelGrid, frames: &[[f64; 3]]) -> Weights {
    let k = frames.len();
    let n = grid.len();
    let mut w = Weights {
        k,
        frame: vec![Weights::NONE; n * k],
        weight: vec![0.0; n * k],
        gradient: vec![[0.0; 3]; n * k],
    };
    for i in 0..n {
        if grid.density[i] <= 0.0 {
            continue;
        }
        let x = grid.centre(i);
        let mut phi = vec![0.0; k];
        let mut dphi = vec![[0.0; 3]; k];
        for (j, f) in frames.iter().enumerate() {
            let d = [x[0] - f[0], x[1] - f[1], x[2] - f[2]];
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + 1e-4;
            phi[j] = 1.0 / r2;
            for a in 0..3 {
                dphi[j][a] = -2.0 * d[a] / (r2 * r2);
            }
        }
        let s: f64 = phi.iter().sum();
        let ds: [f64; 3] = [0, 1, 2].map(|a| dphi.iter().map(|g| g[a]).sum());
        for j in 0..k {
            w.frame[i * k + j] = j as u32;
            w.weight[i * k + j] = (phi[j] / s) as f32;
            w.gradient[i * k + j] =
                [0, 1, 2].map(|a| ((dphi[j][a] * s - phi[j] * ds[a]) / (s * s)) as f32);
        }
    }
    w
}

/// Piecewise-linear weights along x in the coordinate `s(x)`, a per-voxel
/// cumulative of `rate` along x (rate 1: Euclidean hats; rate = compliance:
/// the exact 1-D law of thesis §4.2.2). Frames must be sorted by x.
pub fn hats_along_x(grid: &VoxelGrid, frames_x: &[f64], rate: impl Fn(usize) -> f64) -> Weights {
    let k = 2;
    let n = grid.len();
    let [nx, ny, nz] = grid.dims;
    let h = grid.spacing;
    let mut w = Weights {
        k,
        frame: vec![Weights::NONE; n * k],
        weight: vec![0.0; n * k],
        gradient: vec![[0.0; 3]; n * k],
    };
    for z in 0..nz {
        for y in 0..ny {
            // cumulative s at voxel centres and at faces
            let mut face = vec![0.0; nx + 1];
            for x in 0..nx {
                face[x + 1] = face[x] + rate(grid.index(x, y, z)) * h;
            }
            let s_at = |px: f64| -> f64 {
                let u = ((px - grid.origin[0]) / h).clamp(0.0, nx as f64);
                let i = (u.floor() as usize).min(nx - 1);
                face[i] + (face[i + 1] - face[i]) * (u - i as f64)
            };
            let sf: Vec<f64> = frames_x.iter().map(|&fx| s_at(fx)).collect();
            for x in 0..nx {
                let i = grid.index(x, y, z);
                if grid.density[i] <= 0.0 {
                    continue;
                }
                let c = grid.centre(i)[0];
                let s = s_at(c);
                let rate_i = rate(i);
                let j = (0..frames_x.len() - 1)
                    .find(|&j| s <= sf[j + 1])
                    .unwrap_or(frames_x.len() - 2);
                let span = sf[j + 1] - sf[j];
                let (w1, g1) = if s <= sf[j] && j == 0 {
                    (0.0, 0.0)
                } else if s >= sf[j + 1] {
                    (1.0, 0.0)
                } else {
                    ((s - sf[j]) / span, rate_i / span)
                };
                w.frame[i * k] = j as u32;
                w.weight[i * k] = (1.0 - w1) as f32;
                w.gradient[i * k] = [-g1 as f32, 0.0, 0.0];
                w.frame[i * k + 1] = (j + 1) as u32;
                w.weight[i * k + 1] = w1 as f32;
                w.gradient[i * k + 1] = [g1 as f32, 0.0, 0.0];
            }
        }
    }
    w
}

/// Deterministic pseudo-random numbers in [0, 1).
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}
