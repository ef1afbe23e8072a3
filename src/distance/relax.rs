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
//! Why Jacobi sweeps with tiles rather than a compacted active list: the
//! gather pass has no atomics on the data and no torn pairs, reads are
//! coalesced along x, and the pass count is the hop diameter of the
//! shortest-path forest (divided by the tile width below), not the number of
//! distinct distances. A compacted list would cost a scan per pass; the tile
//! and voxel flags below skip settled regions without one. A Gauss-Seidel
//! in-place variant reads torn (distance, label) pairs without 64-bit atomics.
//! The first global kernel's figures (llvmpipe/lavapipe, 2-core box):
//! 37×31×23 map (1e6 contrast), 6 frames: 81–96 passes, 2.4 s (k = 1) and
//! 3.4 s (k = 3) against 0.10 s for the CPU Dijkstra. On a software adapter a
//! pass costs what a CPU sweep costs, so the heap wins there; the GPU path is
//! for hardware adapters.
//! [`relax_cpu`] is the kernel's CPU twin (f32, pass by pass, same merge rule).
//!
//! **Tiled passes with active tiles (k ≤ 4, the default path).** A workgroup
//! owns a tile plus a 1-voxel halo in workgroup memory and repeats the same
//! merge inside it (halo fixed, barriers between sweeps, up to 8 sweeps) until
//! the tile settles, then writes the interior back; a global pass only carries
//! fronts across tile borders. Entry `tiled1` (k = 1): 8×8×4 tiles of one
//! (distance, label) each; entry `tiled` (2 ≤ k ≤ 4): 8×4×4 tiles whose halo
//! holds k lists (11.5 KiB; WebGPU guarantees 16 KiB). The update is monotone
//! and every value is a real path length, so the fixed point is the Jacobi one
//! (tested against `main` for k = 1 and 4).
//!
//! On top of that, an active list at tile granularity (FIM-style, without
//! compaction): per tile and per voxel a flag says "changed in the previous
//! pass". A tile whose 27-tile neighbourhood did not change returns at once
//! (both ping-pong buffers already hold its values); inside `tiled`, a voxel
//! merges only if a neighbour changed in the previous sweep. The global
//! kernel (`main`: k > 4, and small maps on GL) keeps the per-voxel flags: a
//! voxel whose 27-neighbourhood did not change skips the pass. A warm start
//! (frame insertion, [`relax_gpu`] with `init`) flags only the new sources
//! and their tiles, so it costs the region that changes.
//!
//! Measured on lavapipe (2-core box; software timings, not GPU performance),
//! `VOXFRAME_BENCH_CPU=0 VOXFRAME_BENCH_DIMS=61,53,47 cargo bench --profile dev
//! --bench shape`, before (k = 1 tiles only, no active flags) → now:
//! nearest distance 0.71 → 0.52 s; second-order fast marching 8.9 → 4.8 s
//! (its graph support now tiles: 144 → 96 passes, and the eikonal passes skip
//! settled voxels); k = 4 weights 12.0 → 10.2 s;
//! placement (20 frames, 25 propagations) 6.9 → 4.7 s. On a 61×59×57 map with
//! 1e6 contrast in 7×6×5-voxel blocks (30 frames), k = 4 took 104 Jacobi
//! passes (24.8 s) against 32 tiled passes (31.6 s): on a software adapter a
//! pass costs its arithmetic, and the tiles' inner sweeps redo it where fronts
//! keep improving (long detours around stiff blocks); with 21×18×15 blocks,
//! 132 passes (32.2 s) against 36 (25.1 s). On a hardware GPU a global pass
//! costs a launch and a round trip through memory, so fewer passes should
//! matter more (not measured: no device was lent). k > 4 keeps the global kernel.
//!
//! **Maps larger than one storage binding** (the dragon at k = 4: 226 MiB of
//! state against lavapipe's 128 MiB) run each pass as one dispatch per z-slab
//! ([`crate::gpu::slab`]), binding a sub-range of the state with a 2-plane
//! halo; slab borders fall on tile borders, so the result is bit-identical.
//!
//! GL compiles the tiled entries slowly on a cold llvmpipe shader cache
//! (~20 s for `tiled1`, ~65 s for `tiled`), so GL tiles only from
//! [`GL_TILE_MIN_VOXELS`].

use super::{insert, DistanceField, DistanceParams, Source, NONE};
use crate::error::Result;
use crate::gpu::kernel::Slot;
use crate::gpu::slab::Slab;
use crate::gpu::{buffer, kernel, Gpu};
use crate::voxel::VoxelGrid;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("distance", "relax");

/// Largest slot count the kernels take.
pub const MAX_K: usize = 8;

/// Uniform shared by the distance and shape kernels (64 bytes); the last row
/// is the dispatch's z-slab ([`crate::gpu::slab`]): owned planes `[z0, z1)`,
/// sliced bindings starting at voxel `base`.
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
    pub base: u32,
    pub z0: u32,
    pub z1: u32,
    pub _pad: u32,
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
            z1: grid.dims[2] as u32,
            ..Default::default()
        }
    }

    /// Grid dims (for the slab planner and slab dispatch sizes).
    pub fn dims(&self) -> [usize; 3] {
        [self.nx as usize, self.ny as usize, self.nz as usize]
    }

    /// This uniform for one slab's dispatches.
    pub fn for_slab(&self, s: &Slab) -> Self {
        GridParams {
            base: s.base,
            z0: s.z0,
            z1: s.z1,
            ..*self
        }
    }
}

/// Records a per-voxel entry `p` once per slab of `slabs`: binding 0 is `uni`
/// for that slab, the rest are `slots` (sliced ones bound to the slab's range).
pub fn encode_slabs(
    gpu: &Gpu,
    enc: &mut wgpu::CommandEncoder,
    p: &wgpu::ComputePipeline,
    uni: &GridParams,
    slabs: &[Slab],
    slots: &[(u32, Slot)],
) {
    let ubs = slab_uniforms(gpu, uni, slabs);
    for (s, ub) in slabs.iter().zip(&ubs) {
        let mut all = vec![(0, Slot::Whole(ub))];
        all.extend_from_slice(slots);
        let bg = kernel::bind_slab(gpu, p, 0, &all, s);
        kernel::dispatch(
            enc,
            p,
            &[&bg],
            kernel::grid_1d(s.voxels(uni.dims()), 256),
            None,
        );
    }
}

/// One uniform buffer per slab: `uni` with each slab's range.
pub fn slab_uniforms(gpu: &Gpu, uni: &GridParams, slabs: &[Slab]) -> Vec<wgpu::Buffer> {
    slabs
        .iter()
        .map(|s| buffer::uniform(gpu, "slab-params", &uni.for_slab(s)))
        .collect()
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
/// The graph relaxation with k ≤ [`TILE_MAX_K`] runs the tile-local entries
/// instead (same fixed point, far fewer passes), on GL only from
/// [`GL_TILE_MIN_VOXELS`].
pub fn iterate_buffers(
    gpu: &Gpu,
    src: &kernel::KernelSource,
    uni: &GridParams,
    compliance: &wgpu::Buffer,
    init: &wgpu::Buffer,
    params: &DistanceParams,
) -> Result<(wgpu::Buffer, u32, bool)> {
    let tiled = use_tiles(gpu, src, uni);
    iterate_entry(gpu, src, uni, compliance, init, params, tiled, None)
}

/// Whether `src`'s passes on `uni` run the tile-local entries: graph
/// relaxation with k ≤ [`TILE_MAX_K`]; on GL only for big maps (llvmpipe's GL
/// compiler needs ~20–65 s on a cold Mesa shader cache for the tiled entries,
/// more than the Jacobi passes cost on small maps: 43×41×33, 64 passes, 12 s).
fn use_tiles(gpu: &Gpu, src: &kernel::KernelSource, uni: &GridParams) -> bool {
    src.name == SOURCE.name
        && uni.k as usize <= TILE_MAX_K
        && (gpu.info.backend != wgpu::Backend::Gl || uni.n as usize >= GL_TILE_MIN_VOXELS)
}

#[allow(clippy::too_many_arguments)]
fn iterate_entry(
    gpu: &Gpu,
    src: &kernel::KernelSource,
    uni: &GridParams,
    compliance: &wgpu::Buffer,
    init: &wgpu::Buffer,
    params: &DistanceParams,
    tiled: bool,
    active: Option<&[u32]>,
) -> Result<(wgpu::Buffer, u32, bool)> {
    let entry = match (tiled, uni.k) {
        (false, _) => "main",
        (true, 1) => "tiled1",
        (true, _) => "tiled",
    };
    let p = gpu.pipeline(src, entry)?;
    // Slab borders on tile borders: a tile never straddles two slabs.
    debug_assert_eq!(tile_shape(uni.k)[2], crate::gpu::slab::PLANES);
    let stride = uni.k as u64 * 8;
    let slabs = gpu.slabs(uni.dims(), stride, "the distance field")?;
    let ubs = slab_uniforms(gpu, uni, &slabs);
    let bytes = (uni.n as usize * uni.k as usize * 8).max(16);
    let a = buffer::storage_zeroed(gpu, "state-a", bytes);
    let b = buffer::storage_zeroed(gpu, "state-b", bytes);
    let counter = buffer::storage_zeroed(gpu, "changed", 4);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(init, 0, &a, 0, bytes as u64);
    enc.copy_buffer_to_buffer(init, 0, &b, 0, bytes as u64);
    gpu.queue.submit([enc.finish()]);
    // Active tiles and voxels: one flag per tile (tiled entries only), then
    // one per voxel. Pass `cur` reads `flags[cur]` (what the previous pass
    // changed; all set before the first, or only the new sources on a seeded
    // warm start) and sets `flags[cur ^ 1]`, cleared just before.
    let ntiles = if tiled { tile_count(uni) as usize } else { 0 };
    let nflags = ntiles + uni.n as usize;
    let first = match active {
        None => vec![1u32; nflags],
        Some(voxels) => {
            let mut f = vec![0u32; nflags];
            for &v in voxels {
                f[ntiles + v as usize] = 1;
                if tiled {
                    f[tile_of(uni, v) as usize] = 1;
                }
            }
            f
        }
    };
    let flags = [
        buffer::storage(gpu, "relax-flags-a", &first),
        buffer::storage_zeroed(gpu, "relax-flags-b", nflags * 4),
    ];
    // Per slab, the two ping-pong directions.
    let bind = |s: usize, from: &wgpu::Buffer, to: &wgpu::Buffer, fp: usize| {
        kernel::bind_slab(
            gpu,
            &p,
            0,
            &[
                (0, Slot::Whole(&ubs[s])),
                (1, Slot::Whole(compliance)),
                (2, Slot::Voxels(from, stride)),
                (3, Slot::Voxels(to, stride)),
                (4, Slot::Whole(&counter)),
                (5, Slot::Whole(&flags[fp])),
                (6, Slot::Whole(&flags[fp ^ 1])),
            ],
            &slabs[s],
        )
    };
    let bg: [Vec<wgpu::BindGroup>; 2] = [
        (0..slabs.len()).map(|s| bind(s, &a, &b, 0)).collect(),
        (0..slabs.len()).map(|s| bind(s, &b, &a, 1)).collect(),
    ];
    let grids: Vec<[u32; 3]> = slabs
        .iter()
        .map(|s| {
            if tiled {
                kernel::grid_1d(s.tiles(tiles_per_plane(uni)), 1)
            } else {
                kernel::grid_1d(s.voxels(uni.dims()), 256)
            }
        })
        .collect();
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
            enc.clear_buffer(&flags[cur ^ 1], 0, None);
            for (g, grid) in bg[cur].iter().zip(&grids) {
                kernel::dispatch(&mut enc, &p, &[g], *grid, None);
            }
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

/// Tile shape (voxels; plus a 1-voxel halo) of the `tiled1` entry (k = 1)
/// and of the `tiled` entry (2 ≤ k ≤ 4, whose halo holds k lists).
pub fn tile_shape(k: u32) -> [u32; 3] {
    if k == 1 {
        [8, 8, 4]
    } else {
        [8, 4, 4]
    }
}

/// Largest k the `tiled` entry takes (its halo lists fill 11.5 KiB of
/// workgroup memory at k = 4; WebGPU guarantees 16 KiB).
pub const TILE_MAX_K: usize = 4;

/// Smallest map (voxels) for which the GL backend uses the tiled kernel.
pub const GL_TILE_MIN_VOXELS: usize = 250_000;

/// Tile (workgroup) index of voxel `v` in a `tiled` pass.
pub fn tile_of(uni: &GridParams, v: u32) -> u32 {
    let t = tile_shape(uni.k);
    let (x, y, z) = (v % uni.nx, (v / uni.nx) % uni.ny, v / (uni.nx * uni.ny));
    let (ntx, nty) = (uni.nx.div_ceil(t[0]), uni.ny.div_ceil(t[1]));
    x / t[0] + ntx * (y / t[1] + nty * (z / t[2]))
}

/// Tiles per plane of tiles (a slab's dispatch covers whole tile planes).
pub fn tiles_per_plane(uni: &GridParams) -> u32 {
    let t = tile_shape(uni.k);
    uni.nx.div_ceil(t[0]) * uni.ny.div_ceil(t[1])
}

/// Number of tiles (workgroups) of one `tiled` pass.
pub fn tile_count(uni: &GridParams) -> u32 {
    tiles_per_plane(uni) * uni.nz.div_ceil(tile_shape(uni.k)[2])
}

/// [`relax_gpu`] forced onto the tile-local kernel (`tiled`, k ≤
/// [`TILE_MAX_K`]), on any backend.
pub fn relax_gpu_tiled(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    params: &DistanceParams,
) -> Result<DistanceField> {
    if k > TILE_MAX_K {
        return Err(crate::error::Error::Model(format!(
            "tiled relaxation takes k <= {TILE_MAX_K}, got {k}"
        )));
    }
    run(gpu, grid, compliance, sources, k, params, None, Some(true))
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
    run(gpu, grid, compliance, sources, k, params, None, Some(false))
}

/// GPU k-nearest graph distance; `init` warm-starts from a previous *converged*
/// field (frame insertion: only the region the new source improves changes,
/// and the tiled kernel only visits the tiles around it).
pub fn relax_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    params: &DistanceParams,
    init: Option<&DistanceField>,
) -> Result<DistanceField> {
    run(gpu, grid, compliance, sources, k, params, init, None)
}

/// Host wrapper of the passes: state from `init` and `sources`, passes on the
/// tiled (`Some(true)`), global (`Some(false)`) or automatic (`None`) entry,
/// field and diagnostics read back.
#[allow(clippy::too_many_arguments)]
fn run(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    params: &DistanceParams,
    init: Option<&DistanceField>,
    tiled: Option<bool>,
) -> Result<DistanceField> {
    let t0 = std::time::Instant::now();
    let state = initial_state(grid.len(), k, init, sources);
    let uni = GridParams::new(grid, k);
    let cb = buffer::storage(gpu, "compliance", compliance);
    let ib = buffer::storage(gpu, "state-init", &state);
    // A warm start is converged except at the new sources.
    let seeds: Vec<u32> = sources.iter().map(|s| s.voxel).collect();
    let active = init.map(|_| seeds.as_slice());
    let tiled = tiled.unwrap_or_else(|| use_tiles(gpu, &SOURCE, &uni));
    let (out, passes, converged) =
        iterate_entry(gpu, &SOURCE, &uni, &cb, &ib, params, tiled, active)?;
    let mut f = unpack(&buffer::read(gpu, &out, state.len())?, k);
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
