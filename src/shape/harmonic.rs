//! Harmonic weights (thesis §4.2.1) by Jacobi smoothing to convergence
//! (`shaders/shape/harmonic.wgsl`), started from the Voronoi weights. Each
//! material voxel takes the mean of its material 6-neighbours (zero flux through
//! the material border, the thesis's "dissipative" borders); frame voxels and
//! pinned voxels are Dirichlet (1 on their frame, 0 on the others). The result
//! sums to 1 (Jacobi preserves a partition of unity); the `max_influences`
//! largest are kept and renormalised. Needs one dense field per frame.
//! The CPU twin runs the same f32 Jacobi passes.

use super::{gradient, ShapeParams, Weights};
use crate::distance::relax::{encode_slabs, slab_uniforms, GridParams};
use crate::distance::{frame_voxel, graph::Lattice, NONE};
use crate::error::Result;
use crate::gpu::kernel::Slot;
use crate::gpu::{buffer, kernel, Exec, Gpu};
use crate::voxel::VoxelGrid;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("shape", "harmonic");

/// Dirichlet frame per voxel: pins, then frame voxels.
fn dirichlet(grid: &VoxelGrid, frames: &[[f64; 3]], pins: &[u32]) -> Result<Vec<u32>> {
    let mut d = pins.to_vec();
    for (f, p) in frames.iter().enumerate() {
        let v = frame_voxel(grid, f, *p)?;
        d[v] = f as u32;
    }
    Ok(d)
}

fn dense(init: &Weights, n: usize, frames: usize) -> Vec<f32> {
    let mut x = vec![0.0f32; n * frames];
    for i in 0..n {
        for (f, w, _) in init.of(i) {
            x[i * frames + f as usize] = w;
        }
    }
    x
}

/// Keeps the k largest weights per voxel, renormalised (CPU twin of `select_top`).
pub fn select_cpu(x: &[f32], n: usize, frames: usize, k: usize, material: &[bool]) -> Weights {
    let mut w = Weights {
        k,
        frame: vec![NONE; n * k],
        weight: vec![0.0; n * k],
        gradient: vec![[0.0; 3]; n * k],
    };
    for i in 0..n {
        if !material[i] {
            continue;
        }
        let mut v: Vec<(f32, u32)> = (0..frames)
            .map(|f| (x[i * frames + f], f as u32))
            .filter(|e| e.0 > 0.0)
            .collect();
        v.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        v.truncate(k);
        let s: f32 = v.iter().map(|e| e.0).sum();
        for (t, e) in v.iter().enumerate() {
            w.frame[i * k + t] = e.1;
            w.weight[i * k + t] = e.0 / s;
        }
    }
    w
}

/// One Jacobi pass (CPU twin of `jacobi`); returns whether a value moved by > tol.
pub fn smooth_pass_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    dir: &[u32],
    frames: usize,
    tol: f32,
    src: &[f32],
    dst: &mut [f32],
) -> bool {
    let lat = Lattice::new(grid.dims);
    let mut changed = false;
    for i in 0..grid.len() {
        let r = i * frames..(i + 1) * frames;
        if !(compliance[i] > 0.0) {
            dst[r].fill(0.0);
            continue;
        }
        if dir[i] != NONE {
            for f in 0..frames {
                dst[i * frames + f] = if f as u32 == dir[i] { 1.0 } else { 0.0 };
            }
            continue;
        }
        let c = lat.coords(i);
        let mut nb = [0usize; 6];
        let mut cnt = 0;
        for a in 0..6 {
            let mut o = [0i64; 3];
            o[a / 2] = if a % 2 == 1 { 1 } else { -1 };
            if let Some(j) = lat.offset(c, o) {
                if compliance[j] > 0.0 {
                    nb[cnt] = j;
                    cnt += 1;
                }
            }
        }
        for f in 0..frames {
            let old = src[i * frames + f];
            let v = if cnt > 0 {
                let mut s = 0.0f32;
                for &j in &nb[..cnt] {
                    s += src[j * frames + f];
                }
                s / cnt as f32
            } else {
                old
            };
            dst[i * frames + f] = v;
            changed |= (v - old).abs() > tol;
        }
    }
    changed
}

/// Harmonic weights from the Voronoi weights `init`; returns (weights, passes).
pub fn harmonic(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    pins: &[u32],
    init: &Weights,
    params: &ShapeParams,
) -> Result<(Weights, u32)> {
    let dir = dirichlet(grid, frames, pins)?;
    let n = grid.len();
    let nf = frames.len();
    let x0 = dense(init, n, nf);
    let material: Vec<bool> = compliance.iter().map(|&c| c > 0.0).collect();
    match exec {
        Exec::Cpu => {
            let (mut a, mut b) = (x0.clone(), x0);
            let mut passes = 0;
            while passes < params.harmonic_max_passes {
                passes += 1;
                let ch = smooth_pass_cpu(
                    grid,
                    compliance,
                    &dir,
                    nf,
                    params.harmonic_tolerance,
                    &a,
                    &mut b,
                );
                std::mem::swap(&mut a, &mut b);
                if !ch {
                    break;
                }
            }
            let mut w = select_cpu(&a, n, nf, params.max_influences, &material);
            gradient::gradient_cpu(grid.dims, grid.spacing, &material, &mut w);
            Ok((w, passes))
        }
        Exec::Gpu(g) => harmonic_gpu(g, grid, compliance, &dir, &x0, nf, &material, params),
    }
}

#[allow(clippy::too_many_arguments)]
fn harmonic_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    dir: &[u32],
    x0: &[f32],
    nf: usize,
    _material: &[bool],
    params: &ShapeParams,
) -> Result<(Weights, u32)> {
    let n = grid.len();
    let k = params.max_influences;
    let mut u = GridParams::new(grid, k);
    u.order = nf as u32;
    u.f0 = params.harmonic_tolerance;
    // The dense per-frame fields (4 bytes per frame and voxel) are sliced.
    let stride = (nf as u64 * 4).max(k as u64 * 8);
    let slabs = gpu.slabs(grid.dims, stride, "the harmonic weights")?;
    let ubs = slab_uniforms(gpu, &u, &slabs);
    let cb = buffer::storage(gpu, "compliance", compliance);
    let db = buffer::storage(gpu, "dirichlet", dir);
    let a = buffer::storage(gpu, "harm-a", x0);
    let b = buffer::storage(gpu, "harm-b", x0);
    let counter = buffer::storage_zeroed(gpu, "changed", 4);
    let out = buffer::storage_zeroed(gpu, "harm-weights", n * k * 8);
    let ps = gpu.pipeline(&SOURCE, "jacobi")?;
    let fs = nf as u64 * 4;
    let bind = |s: usize, from: &wgpu::Buffer, to: &wgpu::Buffer| {
        kernel::bind_slab(
            gpu,
            &ps,
            0,
            &[
                (0, Slot::Whole(&ubs[s])),
                (1, Slot::Whole(&cb)),
                (2, Slot::Whole(&db)),
                (3, Slot::Voxels(from, fs)),
                (4, Slot::Voxels(to, fs)),
                (5, Slot::Whole(&counter)),
            ],
            &slabs[s],
        )
    };
    let bg: [Vec<wgpu::BindGroup>; 2] = [
        (0..slabs.len()).map(|s| bind(s, &a, &b)).collect(),
        (0..slabs.len()).map(|s| bind(s, &b, &a)).collect(),
    ];
    let grids: Vec<[u32; 3]> = slabs
        .iter()
        .map(|s| kernel::grid_1d(s.voxels(u.dims()), 256))
        .collect();
    let batch = params.distance.check_every.max(1) * 4;
    let (mut passes, mut cur) = (0u32, 0usize);
    while passes < params.harmonic_max_passes {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        for j in 0..batch {
            if j + 1 == batch {
                enc.clear_buffer(&counter, 0, None);
            }
            for (g, grid) in bg[cur].iter().zip(&grids) {
                kernel::dispatch(&mut enc, &ps, &[g], *grid, None);
            }
            cur ^= 1;
            passes += 1;
        }
        gpu.queue.submit([enc.finish()]);
        if buffer::read::<u32>(gpu, &counter, 1)?[0] == 0 {
            break;
        }
    }
    let fin = if cur == 0 { &a } else { &b };
    let psel = gpu.pipeline(&SOURCE, "select_top")?;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    encode_slabs(
        gpu,
        &mut enc,
        &psel,
        &u,
        &slabs,
        &[
            (1, Slot::Whole(&cb)),
            (3, Slot::Voxels(fin, fs)),
            (6, Slot::Voxels(&out, k as u64 * 8)),
        ],
    );
    gpu.queue.submit([enc.finish()]);
    let wv: Vec<[u32; 2]> = buffer::read(gpu, &out, n * k)?;
    let mut w = Weights {
        k,
        frame: wv.iter().map(|e| e[0]).collect(),
        weight: wv.iter().map(|e| f32::from_bits(e[1])).collect(),
        gradient: vec![[0.0; 3]; n * k],
    };
    super::weights::gradient_gpu(gpu, grid, compliance, &mut w)?;
    Ok((w, passes))
}
