//! GPU path of the Voronoi shape functions (`shaders/shape/weights.wgsl`:
//! entries `kernel`, `normalize`, `gradient`; CPU twins in
//! [`super::voronoi::kernels_cpu`], [`super::normalize::normalize_cpu`],
//! [`super::gradient::gradient_cpu`]). All fields stay on the GPU between
//! stages; the frame field, weights and gradients are read back once at the end.

use super::{iso_seed, ShapeParams, ShapeResult, Weights};
use crate::distance::relax::{encode_slabs, initial_state, iterate_buffers, unpack, GridParams};
use crate::distance::{self, eikonal, relax, Method};
use crate::error::Result;
use crate::gpu::kernel::Slot;
use crate::gpu::slab::Slab;
use crate::gpu::{buffer, kernel, Gpu};
use crate::voxel::VoxelGrid;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("shape", "weights");

/// Frame field, isosurface levels, kernels, normalised weights and gradients on the GPU.
pub fn voronoi_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    pins: &[u32],
    params: &ShapeParams,
) -> Result<ShapeResult> {
    let k = params.max_influences;
    let n = grid.len();
    let t0 = std::time::Instant::now();
    let src = distance::sources(grid, compliance, frames, &params.distance)?;
    let cb = buffer::storage(gpu, "compliance", compliance);
    let mut uni = GridParams::new(grid, k);
    let fmm_order = match params.distance.method {
        Method::Dijkstra => None,
        Method::FastMarching { order } => Some(order.clamp(1, 2)),
    };
    let (f0, passes, converged) = match fmm_order {
        None => {
            let init = buffer::storage(gpu, "f0-init", &initial_state(n, k, None, &src));
            iterate_buffers(gpu, &relax::SOURCE, &uni, &cb, &init, &params.distance)?
        }
        Some(order) => {
            uni.order = order;
            let (f, p) =
                eikonal::frame_field_buffers(gpu, grid, &cb, &src, k, order, &params.distance)?;
            (f, p.support + p.eikonal, p.converged)
        }
    };
    gpu.wait()?;
    let t1 = std::time::Instant::now();
    let mut levels: Vec<wgpu::Buffer> = Vec::new();
    let mut iters = Vec::new();
    for _ in 0..params.subdivisions {
        let refs: Vec<&wgpu::Buffer> = levels.iter().collect();
        let seeds = iso_seed::seeds_gpu(gpu, &uni, &cb, &f0, &refs, false)?;
        // Fast marching: each frame's isosurface distance on the supports of f0.
        let (f, p, _) = match fmm_order {
            None => iterate_buffers(gpu, &relax::SOURCE, &uni, &cb, &seeds, &params.distance)?,
            Some(_) => eikonal::eikonal_buffers(gpu, &uni, &cb, &f0, &seeds, k, &params.distance)?,
        };
        iters.push(p as u64);
        levels.push(f);
    }
    gpu.wait()?;
    let t2 = std::time::Instant::now();
    let mut u = uni;
    u.order = params.subdivisions;
    let kern = buffer::storage_zeroed(gpu, "kernel", n * k * 4);
    let pb = buffer::storage(gpu, "pins", pins);
    let wb = buffer::storage_zeroed(gpu, "weights", n * k * 8);
    let gb = buffer::storage_zeroed(gpu, "gradient", n * k * 16);
    let lv = |j: usize| levels.get(j).unwrap_or(&f0);
    let slabs = gpu.slabs(grid.dims, k as u64 * 16, "the weight gradients")?;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    let lvs = [lv(0), lv(1), lv(2), lv(3)];
    encode_kernel_normalize(gpu, &mut enc, &u, &slabs, &f0, lvs, &pb, &kern, &wb)?;
    encode_gradient(gpu, &mut enc, &u, &slabs, &cb, &wb, &gb)?;
    gpu.queue.submit([enc.finish()]);
    let wv: Vec<[u32; 2]> = buffer::read(gpu, &wb, n * k)?;
    let gv: Vec<[f32; 4]> = buffer::read(gpu, &gb, n * k)?;
    let fv: Vec<[u32; 2]> = buffer::read(gpu, &f0, n * k)?;
    let t3 = std::time::Instant::now();
    let mut field = unpack(&fv, k);
    field.passes = passes;
    field.iterations = passes as u64;
    field.converged = converged;
    field.seconds = (t1 - t0).as_secs_f64();
    let weights = Weights {
        k,
        frame: wv.iter().map(|e| e[0]).collect(),
        weight: wv.iter().map(|e| f32::from_bits(e[1])).collect(),
        gradient: gv.iter().map(|g| [g[0], g[1], g[2]]).collect(),
    };
    Ok(ShapeResult {
        weights,
        distance: field,
        level_iterations: iters,
        seconds: [
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
        ],
        ..Default::default()
    })
}

/// GPU gradients of given weights (the `gradient` entry alone).
pub fn gradient_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    w: &mut Weights,
) -> Result<()> {
    let n = grid.len();
    let k = w.k;
    let uni = GridParams::new(grid, k);
    let packed: Vec<[u32; 2]> = w
        .frame
        .iter()
        .zip(&w.weight)
        .map(|(&f, &x)| [f, x.to_bits()])
        .collect();
    let wb = buffer::storage(gpu, "weights", &packed);
    let cb = buffer::storage(gpu, "compliance", compliance);
    let gb = buffer::storage_zeroed(gpu, "gradient", n * k * 16);
    let slabs = gpu.slabs(grid.dims, k as u64 * 16, "the weight gradients")?;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    encode_gradient(gpu, &mut enc, &uni, &slabs, &cb, &wb, &gb)?;
    gpu.queue.submit([enc.finish()]);
    let gv: Vec<[f32; 4]> = buffer::read(gpu, &gb, n * k)?;
    w.gradient = gv.iter().map(|g| [g[0], g[1], g[2]]).collect();
    Ok(())
}

/// GPU kernel evaluation + normalisation from host fields (for equivalence tests
/// of the kernels alone): `levels` are the isosurface fields.
pub fn weights_from_fields_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    f0: &distance::DistanceField,
    levels: &[distance::DistanceField],
    pins: &[u32],
) -> Result<Weights> {
    let n = grid.len();
    let k = f0.k;
    let mut u = GridParams::new(grid, k);
    u.order = levels.len() as u32;
    let pack = |f: &distance::DistanceField| {
        buffer::storage(gpu, "field", &relax::pack(&f.distance, &f.cell))
    };
    let fb = pack(f0);
    let lbs: Vec<wgpu::Buffer> = levels.iter().map(pack).collect();
    let lv = |j: usize| lbs.get(j).unwrap_or(&fb);
    let kern = buffer::storage_zeroed(gpu, "kernel", n * k * 4);
    let pb = buffer::storage(gpu, "pins", pins);
    let wb = buffer::storage_zeroed(gpu, "weights", n * k * 8);
    let slabs = gpu.slabs(grid.dims, k as u64 * 8, "the weights")?;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    let lvs = [lv(0), lv(1), lv(2), lv(3)];
    encode_kernel_normalize(gpu, &mut enc, &u, &slabs, &fb, lvs, &pb, &kern, &wb)?;
    gpu.queue.submit([enc.finish()]);
    let wv: Vec<[u32; 2]> = buffer::read(gpu, &wb, n * k)?;
    Ok(Weights {
        k,
        frame: wv.iter().map(|e| e[0]).collect(),
        weight: wv.iter().map(|e| f32::from_bits(e[1])).collect(),
        gradient: vec![[0.0; 3]; n * k],
    })
}

/// Records the kernel-evaluation and normalisation passes, once per slab: the
/// one place both the pipeline and the host-field entry point bind them.
#[allow(clippy::too_many_arguments)]
fn encode_kernel_normalize(
    gpu: &Gpu,
    enc: &mut wgpu::CommandEncoder,
    uni: &GridParams,
    slabs: &[Slab],
    f0: &wgpu::Buffer,
    levels: [&wgpu::Buffer; 4],
    pins: &wgpu::Buffer,
    kern: &wgpu::Buffer,
    weights: &wgpu::Buffer,
) -> Result<()> {
    let pk = gpu.pipeline(&SOURCE, "kernel")?;
    let pn = gpu.pipeline(&SOURCE, "normalize")?;
    let st = uni.k as u64 * 8;
    let v = |b| Slot::Voxels(b, st);
    let slots = [
        (1, v(f0)),
        (2, v(levels[0])),
        (3, v(levels[1])),
        (4, v(levels[2])),
        (5, v(levels[3])),
        (6, Slot::Voxels(kern, uni.k as u64 * 4)),
    ];
    encode_slabs(gpu, enc, &pk, uni, slabs, &slots);
    let slots = [
        (1, v(f0)),
        (6, Slot::Voxels(kern, uni.k as u64 * 4)),
        (7, Slot::Whole(pins)),
        (8, v(weights)),
    ];
    encode_slabs(gpu, enc, &pn, uni, slabs, &slots);
    Ok(())
}

/// Records the central-difference gradients of `weights` into `grad`, once per slab.
fn encode_gradient(
    gpu: &Gpu,
    enc: &mut wgpu::CommandEncoder,
    uni: &GridParams,
    slabs: &[Slab],
    compliance: &wgpu::Buffer,
    weights: &wgpu::Buffer,
    grad: &wgpu::Buffer,
) -> Result<()> {
    let pg = gpu.pipeline(&SOURCE, "gradient")?;
    let slots = [
        (8, Slot::Voxels(weights, uni.k as u64 * 8)),
        (9, Slot::Voxels(grad, uni.k as u64 * 16)),
        (10, Slot::Whole(compliance)),
    ];
    encode_slabs(gpu, enc, &pg, uni, slabs, &slots);
    Ok(())
}
