//! GPU graph distance: Jacobi Bellman-Ford sweeps (`shaders/distance/relax.wgsl`).
//!
//! Each pass, every voxel gathers its 26 neighbours' k-nearest lists from the
//! previous pass and keeps the k best (ping-pong buffers: a thread only reads the
//! other buffer, so no torn (distance, label) pairs and a deterministic result).
//! The fixed point is the k-nearest graph distance that Dijkstra computes; the
//! number of passes is the largest hop count of a shortest path, plus one.
//! A workgroup that changed something bumps a counter; the host clears it before
//! the last pass of each batch of `check_every` passes and reads it once per
//! batch, so convergence costs one 4-byte readback per batch, not per pass.
//!
//! Why this and not an active list: the gather pass has no atomics on the data
//! and no torn pairs, reads are coalesced along x, and the pass count is the hop
//! diameter of the shortest-path forest, not the number of distinct distances.
//! Measured (`tests/shape_gpu.rs`, llvmpipe/lavapipe on the shared 2-core CI box):
//! 37×31×23 heterogeneous map (1e6 contrast), 6 frames: 81–96 passes (the
//! counter is read every 16), 2.4 s (k = 1) and 3.4 s (k = 3) on Vulkan against
//! 0.10 s for the CPU Dijkstra; 47×43×37 with 60 frames: 64 passes. The pass count
//! scales with the cell radius in hops, so more frames make it cheaper, and frame
//! insertion warm-starts from the previous field (only the new cell's region
//! changes). On a software adapter a pass costs what a CPU sweep costs, so the
//! heap wins there; the GPU path is for hardware adapters (not measured here: no
//! device was available to this task). An active list would save work only while
//! the front is thin, at the price of a compaction (scan) per pass; a Gauss-Seidel
//! in-place variant converges in fewer passes but reads torn (distance, label)
//! pairs without 64-bit atomics.
//! [`relax_cpu`] is the kernel's CPU twin (f32, pass by pass, same merge rule).
//!
//! **Tiled nearest distance (k = 1).** The `tiled` entry point gives each
//! workgroup an 8×8×4 tile ([`TILE`]) plus a 1-voxel halo in workgroup memory
//! and repeats min-plus sweeps inside it (halo fixed, barriers between sweeps)
//! until the tile settles, then writes the interior back; a global pass then
//! only carries fronts across tile borders. The update is monotone and every
//! value is a real path length, so the fixed point is the Jacobi one (tested
//! against `main`). Measured on lavapipe (shared 2-core box): 43×41×33, 60
//! frames: 64 passes 3.7 s -> 12 passes 0.8 s; 101×103×97, 150 frames: 112
//! passes 72 s -> 28 passes 31 s (llvmpipe GL: 326 s -> 140 s, cold shader
//! cache). k > 1 keeps the global
//! kernel: k lists of a 600-voxel halo tile outgrow 16 KiB of workgroup memory
//! from k = 3 on.

use super::{insert, DistanceField, DistanceParams, Source, NONE};
use crate::error::Result;
use crate::gpu::{buffer, kernel, Gpu};
use crate::voxel::VoxelGrid;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("distance", "relax");

/// Largest slot count the kernels take.
pub const MAX_K: usize = 8;

/// Uniform shared by the distance and shape kernels (48 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GridParams {
    pub nx: u32,
    pub ny: u32,
    pub nz: u32,
    pub k: u32,
    pub n: u32,
    pub order: u32,
    pub a: u32,
    pub b: u32,
    pub h: f32,
    pub f0: f32,
    pub f1: f32,
    pub f2: f32,
}

impl GridParams {
    pub fn new(grid: &VoxelGrid, k: usize) -> Self {
        GridParams {
            nx: grid.dims[0] as u32,
            ny: grid.dims[1] as u32,
            nz: grid.dims[2] as u32,
            k: k as u32,
            n: grid.len() as u32,
            h: grid.spacing as f32,
            ..Default::default()
        }
    }
}

/// Initial packed state: `init` (warm start) or empty, with `sources` merged in.
pub fn initial_state(
    n: usize,
    k: usize,
    init: Option<&DistanceField>,
    sources: &[Source],
) -> Vec<[u32; 2]> {
    let mut d = vec![f32::INFINITY; n * k];
    let mut l = vec![NONE; n * k];
    if let Some(f) = init {
        d.copy_from_slice(&f.distance);
        l.copy_from_slice(&f.cell);
    }
    for s in sources {
        let v = s.voxel as usize;
        insert(
            &mut d[v * k..(v + 1) * k],
            &mut l[v * k..(v + 1) * k],
            s.dist,
            s.label,
        );
    }
    pack(&d, &l)
}

pub(crate) fn pack(d: &[f32], l: &[u32]) -> Vec<[u32; 2]> {
    d.iter()
        .zip(l)
        .map(|(&d, &l)| {
            [
                if l == NONE {
                    f32::MAX.to_bits()
                } else {
                    d.to_bits()
                },
                l,
            ]
        })
        .collect()
}

pub(crate) fn unpack(state: &[[u32; 2]], k: usize) -> DistanceField {
    let mut f = DistanceField::unreached(state.len() / k, k);
    for (s, e) in state.iter().enumerate() {
        if e[1] != NONE {
            f.distance[s] = f32::from_bits(e[0]);
            f.cell[s] = e[1] & 0x7fff_ffff;
        }
    }
    f
}

/// Runs ping-pong passes of `src`'s `main` (bindings: params, compliance, src,
/// dst, counter) from the packed state in `init` until no workgroup changes;
/// returns (final state buffer, passes, converged). Stays on the GPU.
/// The nearest-only (k = 1) graph relaxation runs the tile-local `tiled` entry
/// point instead (same fixed point, far fewer passes), on GL only from
/// [`GL_TILE_MIN_VOXELS`].
pub fn iterate_buffers(
    gpu: &Gpu,
    src: &kernel::KernelSource,
    uni: &GridParams,
    compliance: &wgpu::Buffer,
    init: &wgpu::Buffer,
    params: &DistanceParams,
) -> Result<(wgpu::Buffer, u32, bool)> {
    // On GL only for big maps: llvmpipe's GL compiler needs ~18 s (cold Mesa
    // shader cache) for the tiled entry, more than the Jacobi passes cost on
    // small maps (43×41×33: 64 passes, 12 s).
    let big = uni.n as usize >= GL_TILE_MIN_VOXELS;
    let tiled =
        src.name == SOURCE.name && uni.k == 1 && (gpu.info.backend != wgpu::Backend::Gl || big);
    iterate_entry(gpu, src, uni, compliance, init, params, tiled)
}

fn iterate_entry(
    gpu: &Gpu,
    src: &kernel::KernelSource,
    uni: &GridParams,
    compliance: &wgpu::Buffer,
    init: &wgpu::Buffer,
    params: &DistanceParams,
    tiled: bool,
) -> Result<(wgpu::Buffer, u32, bool)> {
    let p = gpu.pipeline(src, if tiled { "tiled" } else { "main" })?;
    let ub = buffer::uniform(gpu, "distance-params", uni);
    let bytes = (uni.n as usize * uni.k as usize * 8).max(16);
    let a = buffer::storage_zeroed(gpu, "state-a", bytes);
    let b = buffer::storage_zeroed(gpu, "state-b", bytes);
    let counter = buffer::storage_zeroed(gpu, "changed", 4);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(init, 0, &a, 0, bytes as u64);
    enc.copy_buffer_to_buffer(init, 0, &b, 0, bytes as u64);
    gpu.queue.submit([enc.finish()]);
    let bg = [
        kernel::bind(gpu, &p, 0, &[&ub, compliance, &a, &b, &counter]),
        kernel::bind(gpu, &p, 0, &[&ub, compliance, &b, &a, &counter]),
    ];
    let grid = if tiled {
        kernel::grid_1d(tile_count(uni) * 256, 256)
    } else {
        kernel::grid_1d(uni.n, 256)
    };
    // A tiled pass moves fronts a whole tile, so convergence comes in few
    // passes: check at least every 4 so the batch does not dominate.
    let batch = if tiled {
        params.check_every.clamp(1, 4)
    } else {
        params.check_every.max(1)
    };
    let (mut passes, mut cur, mut converged) = (0u32, 0usize, false);
    while passes < params.max_passes {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        for j in 0..batch {
            if j + 1 == batch {
                enc.clear_buffer(&counter, 0, None);
            }
            kernel::dispatch(&mut enc, &p, &[&bg[cur]], grid, None);
            cur ^= 1;
            passes += 1;
        }
        gpu.queue.submit([enc.finish()]);
        if buffer::read::<u32>(gpu, &counter, 1)?[0] == 0 {
            converged = true;
            break;
        }
    }
    Ok((if cur == 0 { a } else { b }, passes, converged))
}

/// Tile shape of the `tiled` entry point (voxels; plus a 1-voxel halo).
pub const TILE: [u32; 3] = [8, 8, 4];

/// Smallest map (voxels) for which the GL backend uses the tiled kernel.
pub const GL_TILE_MIN_VOXELS: usize = 250_000;

/// Number of tiles (workgroups) of one `tiled` pass.
pub fn tile_count(uni: &GridParams) -> u32 {
    uni.nx.div_ceil(TILE[0]) * uni.ny.div_ceil(TILE[1]) * uni.nz.div_ceil(TILE[2])
}

/// [`iterate_buffers`] from and to host memory.
pub(crate) fn iterate(
    gpu: &Gpu,
    src: &kernel::KernelSource,
    uni: &GridParams,
    compliance: &[f32],
    state: &[[u32; 2]],
    params: &DistanceParams,
) -> Result<(Vec<[u32; 2]>, u32, bool)> {
    let cb = buffer::storage(gpu, "compliance", compliance);
    let ib = buffer::storage(gpu, "state-init", state);
    let (out, passes, conv) = iterate_buffers(gpu, src, uni, &cb, &ib, params)?;
    Ok((buffer::read(gpu, &out, state.len())?, passes, conv))
}

/// [`relax_gpu`] with k = 1 forced onto the tile-local kernel (`tiled`), on
/// any backend.
pub fn relax_gpu_tiled(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    params: &DistanceParams,
) -> Result<DistanceField> {
    run_entry(gpu, grid, compliance, sources, 1, params, true)
}

/// [`relax_gpu`] forced onto the global Jacobi kernel (`main`), the reference
/// the tiled kernel is tested against.
pub fn relax_gpu_jacobi(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    params: &DistanceParams,
) -> Result<DistanceField> {
    run_entry(gpu, grid, compliance, sources, k, params, false)
}

fn run_entry(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    params: &DistanceParams,
    tiled: bool,
) -> Result<DistanceField> {
    let t0 = std::time::Instant::now();
    let state = initial_state(grid.len(), k, None, sources);
    let uni = GridParams::new(grid, k);
    let cb = buffer::storage(gpu, "compliance", compliance);
    let ib = buffer::storage(gpu, "state-init", &state);
    let (out, passes, converged) = iterate_entry(gpu, &SOURCE, &uni, &cb, &ib, params, tiled)?;
    let mut f = unpack(&buffer::read(gpu, &out, state.len())?, k);
    f.passes = passes;
    f.iterations = passes as u64;
    f.converged = converged;
    f.seconds = t0.elapsed().as_secs_f64();
    Ok(f)
}

/// GPU k-nearest graph distance; `init` warm-starts from a previous field (frame
/// insertion: only the region the new source improves changes).
pub fn relax_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    params: &DistanceParams,
    init: Option<&DistanceField>,
) -> Result<DistanceField> {
    let t0 = std::time::Instant::now();
    let state = initial_state(grid.len(), k, init, sources);
    let uni = GridParams::new(grid, k);
    let (out, passes, converged) = iterate(gpu, &SOURCE, &uni, compliance, &state, params)?;
    let mut f = unpack(&out, k);
    f.passes = passes;
    f.iterations = passes as u64;
    f.converged = converged;
    f.seconds = t0.elapsed().as_secs_f64();
    Ok(f)
}

/// CPU twin of one kernel pass (f32, same merge rule); returns whether it changed.
pub fn relax_pass_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    k: usize,
    src: &DistanceField,
    dst: &mut DistanceField,
) -> bool {
    let lat = super::graph::Lattice::new(grid.dims);
    let h = grid.spacing as f32;
    let mut changed = false;
    for i in 0..grid.len() {
        let r = i * k..(i + 1) * k;
        let (mut d, mut l) = (
            src.distance[r.clone()].to_vec(),
            src.cell[r.clone()].to_vec(),
        );
        let ci = compliance[i];
        if ci > 0.0 {
            lat.for_26(i, |j, l2| {
                let cj = compliance[j];
                if !(cj > 0.0) {
                    return;
                }
                let len = [0.0, 1.0, std::f32::consts::SQRT_2, 1.732_050_8][l2 as usize];
                let w = h * len * (0.5 * (ci + cj));
                for s in j * k..(j + 1) * k {
                    if src.cell[s] == NONE {
                        break;
                    }
                    changed |= insert(&mut d, &mut l, src.distance[s] + w, src.cell[s]);
                }
            });
        }
        dst.distance[r.clone()].copy_from_slice(&d);
        dst.cell[r].copy_from_slice(&l);
    }
    changed
}

/// CPU twin of [`relax_gpu`]: Jacobi passes in f32 until nothing changes.
pub fn relax_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    max_passes: u32,
) -> DistanceField {
    let t0 = std::time::Instant::now();
    let mut a = unpack(&initial_state(grid.len(), k, None, sources), k);
    let mut b = a.clone();
    let mut passes = 0;
    let mut converged = false;
    while passes < max_passes {
        passes += 1;
        let ch = relax_pass_cpu(grid, compliance, k, &a, &mut b);
        std::mem::swap(&mut a, &mut b);
        if !ch {
            converged = true;
            break;
        }
    }
    a.passes = passes;
    a.iterations = passes as u64;
    a.converged = converged;
    a.seconds = t0.elapsed().as_secs_f64();
    a
}
