//! Voxel map -> per-voxel Lamé parameters (λ, μ) and compliance `c = E_ref/E`
//! (`shaders/voxel/lame.wgsl`). `E_ref` is the smallest Young's modulus in the
//! map, found by the min-positive reduction and kept on the GPU.

use super::VoxelGrid;
use crate::error::Result;
use crate::gpu::{buffer, kernel, Exec, Gpu};
use crate::prim::{reduce, Params4};

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("voxel", "lame");

/// Per-voxel material fields derived from the map (zeros at empty voxels).
#[derive(Clone, Debug, PartialEq)]
pub struct LameField {
    pub lambda: Vec<f32>,
    pub mu: Vec<f32>,
    pub compliance: Vec<f32>,
    /// The reference (smallest) Young's modulus.
    pub e_ref: f32,
}

/// λ and μ from E and ν.
pub fn lame(e: f64, nu: f64) -> (f64, f64) {
    (
        e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
        e / (2.0 * (1.0 + nu)),
    )
}

/// CPU twin (f64 arithmetic, f32 storage).
pub fn compute_cpu(g: &VoxelGrid) -> LameField {
    let e_ref = g.min_young().unwrap_or(f32::INFINITY);
    let n = g.len();
    let (mut lambda, mut mu, mut compliance) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        if g.is_material(i) {
            let (l, m) = lame(g.young[i] as f64, g.poisson[i] as f64);
            lambda[i] = l as f32;
            mu[i] = m as f32;
            compliance[i] = (e_ref as f64 / g.young[i] as f64) as f32;
        }
    }
    LameField {
        lambda,
        mu,
        compliance,
        e_ref,
    }
}

/// GPU path: uploads the map, reduces E_ref, runs the kernel, reads back.
pub fn compute_gpu(gpu: &Gpu, g: &VoxelGrid) -> Result<LameField> {
    let n = g.len() as u32;
    let density = buffer::storage(gpu, "density", &g.density);
    let young = buffer::storage(gpu, "young", &g.young);
    let poisson = buffer::storage(gpu, "poisson", &g.poisson);
    let out = buffer::storage_zeroed(gpu, "lame", g.len() * 16);
    let eref = reduce::Reduce::new(gpu, &young, n, reduce::Op::MinPositive)?;
    let uni = buffer::uniform(
        gpu,
        "lame-params",
        &Params4 {
            n,
            ..Default::default()
        },
    );
    let p = gpu.pipeline(&SOURCE, "main")?;
    let bg = kernel::bind(
        gpu,
        &p,
        0,
        &[&uni, &density, &young, &poisson, eref.output(), &out],
    );
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    eref.encode(&mut enc);
    kernel::dispatch(&mut enc, &p, &[&bg], kernel::grid_1d(n, 256), None);
    gpu.queue.submit([enc.finish()]);
    let v: Vec<[f32; 4]> = buffer::read(gpu, &out, g.len())?;
    let e_ref = buffer::read::<f32>(gpu, eref.output(), 1)?[0];
    Ok(LameField {
        lambda: v.iter().map(|x| x[0]).collect(),
        mu: v.iter().map(|x| x[1]).collect(),
        compliance: v.iter().map(|x| x[2]).collect(),
        e_ref,
    })
}

/// Runs on whichever path `exec` names.
pub fn compute(exec: &Exec, g: &VoxelGrid) -> Result<LameField> {
    match exec {
        Exec::Cpu => Ok(compute_cpu(g)),
        Exec::Gpu(gpu) => compute_gpu(gpu, g),
    }
}
