//! GPU eikonal distance (`shaders/distance/eikonal.wgsl`), the parallel
//! counterpart of [`super::fmm`]: the same per-label problem on the same fixed
//! supports (see the definition in [`super::fmm`]), solved by Jacobi passes
//! `T ← U(T)` (replace) to the fixed point instead of a heap. The support comes
//! from the graph relaxation ([`super::relax`]) with `support_slots(k)` slots,
//! exactly as the CPU takes it from Dijkstra. Ping-pong passes with a change
//! counter read once per `check_every` passes; a voxel recomputes only if it or
//! an axis neighbour within the stencil changed in the previous pass (per-voxel
//! flags, [`super::relax::iterate_buffers`]), so the long tail of a slowly
//! settling label costs its own region, not the whole map.
//!
//! Pass counts (lavapipe): 176–256 passes on 27×21×17 with 6 frames (support
//! relaxation included); on one 25×23×19 map with 9 frames and k = 4 (support
//! 5) the eikonal needed 2048 passes against 80 with k = 2: a slowly settling
//! label at the edge of its support; the result still matched the CPU.
//! Measured CPU cost (dev profile, shared 2-core box): the support Dijkstra plus
//! the heap plus the second-order polish make fast marching ~8× the graph
//! distance at 7M voxels (110 s vs 14 s).

use super::fmm::support_slots;
use super::relax::{encode_slabs, initial_state, iterate_buffers, unpack, GridParams};
use super::{DistanceField, DistanceParams, Source};
use crate::error::Result;
use crate::gpu::kernel::Slot;
use crate::gpu::{buffer, kernel, Gpu};
use crate::voxel::VoxelGrid;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("distance", "eikonal");

/// Frozen-source flag on a slot's label.
pub const FROZEN: u32 = 0x8000_0000;

/// Diagnostics of [`eikonal_buffers`] / [`frame_field_buffers`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Passes {
    /// Graph relaxation passes of the support (0 when the support was given).
    pub support: u32,
    /// Eikonal Jacobi passes.
    pub eikonal: u32,
    pub converged: bool,
}

/// Per-label eikonal field on the GPU: `support` (labels of `uni.k` slots per
/// voxel), `seeds` (source state with as many slots: (value, label) of the
/// frozen sources) -> sorted field of `k_out` slots, unreached labels dropped.
pub fn eikonal_buffers(
    gpu: &Gpu,
    uni: &GridParams,
    compliance: &wgpu::Buffer,
    support: &wgpu::Buffer,
    seeds: &wgpu::Buffer,
    k_out: usize,
    params: &DistanceParams,
) -> Result<(wgpu::Buffer, u32, bool)> {
    let n = uni.n as usize;
    let ks = uni.k as usize;
    // The support state is the widest per-voxel buffer (`ks` ≥ `k_out` slots).
    let stride = ks as u64 * 8;
    let slabs = gpu.slabs(uni.dims(), stride, "the eikonal state")?;
    let init = buffer::storage_zeroed(gpu, "eikonal-init", (n * ks * 8).max(16));
    let ps = gpu.pipeline(&SOURCE, "support")?;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    encode_slabs(
        gpu,
        &mut enc,
        &ps,
        uni,
        &slabs,
        &[
            (2, Slot::Voxels(support, stride)),
            (3, Slot::Voxels(&init, stride)),
            (7, Slot::Voxels(seeds, stride)),
        ],
    );
    gpu.queue.submit([enc.finish()]);
    let (state, passes, converged) = iterate_buffers(gpu, &SOURCE, uni, compliance, &init, params)?;
    drop(init);
    let mut u = *uni;
    u.a = k_out as u32;
    let out = buffer::storage_zeroed(gpu, "eikonal-out", (n * k_out * 8).max(16));
    let pt = gpu.pipeline(&SOURCE, "truncate")?;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    encode_slabs(
        gpu,
        &mut enc,
        &pt,
        &u,
        &slabs,
        &[
            (2, Slot::Voxels(&state, stride)),
            (3, Slot::Voxels(&out, k_out as u64 * 8)),
        ],
    );
    gpu.queue.submit([enc.finish()]);
    Ok((out, passes, converged))
}

/// The k-slot fast-marching frame field on the GPU from `sources`: graph
/// support by relaxation (`support_slots(k)` slots), then [`eikonal_buffers`].
pub fn frame_field_buffers(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &wgpu::Buffer,
    sources: &[Source],
    k: usize,
    order: u32,
    params: &DistanceParams,
) -> Result<(wgpu::Buffer, Passes)> {
    let ks = support_slots(k);
    let uni = GridParams::new(grid, ks);
    let init = buffer::storage(
        gpu,
        "support-init",
        &initial_state(grid.len(), ks, None, sources),
    );
    let (support, sp, sc) =
        iterate_buffers(gpu, &super::relax::SOURCE, &uni, compliance, &init, params)?;
    let mut ue = uni;
    ue.order = order.clamp(1, 2);
    let (out, ep, ec) = eikonal_buffers(gpu, &ue, compliance, &support, &init, k, params)?;
    Ok((
        out,
        Passes {
            support: sp,
            eikonal: ep,
            converged: sc && ec,
        },
    ))
}

/// GPU k-nearest fast-marching distance of upwind `order` (1 or 2); equals
/// [`super::fmm::fmm_cpu`] up to f32 rounding. `passes` counts the support
/// relaxation and the eikonal passes together.
pub fn eikonal_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    order: u32,
    params: &DistanceParams,
) -> Result<DistanceField> {
    let t0 = std::time::Instant::now();
    let cb = buffer::storage(gpu, "compliance", compliance);
    let (out, p) = frame_field_buffers(gpu, grid, &cb, sources, k, order, params)?;
    let mut f = unpack(&buffer::read(gpu, &out, grid.len() * k)?, k);
    f.passes = p.support + p.eikonal;
    f.iterations = f.passes as u64;
    f.converged = p.converged;
    f.seconds = t0.elapsed().as_secs_f64();
    Ok(f)
}

/// GPU per-label eikonal on the labels of a host `support` field from host
/// `sources` (CPU twin: [`super::fmm::fmm_support_cpu`]).
pub fn eikonal_support_gpu(
    gpu: &Gpu,
    grid: &VoxelGrid,
    compliance: &[f32],
    support: &DistanceField,
    sources: &[Source],
    order: u32,
    params: &DistanceParams,
) -> Result<DistanceField> {
    let k = support.k;
    let cb = buffer::storage(gpu, "compliance", compliance);
    let sb = buffer::storage(
        gpu,
        "support",
        &super::relax::pack(&support.distance, &support.cell),
    );
    let seeds = buffer::storage(gpu, "seeds", &initial_state(grid.len(), k, None, sources));
    let mut uni = GridParams::new(grid, k);
    uni.order = order.clamp(1, 2);
    let (out, passes, converged) = eikonal_buffers(gpu, &uni, &cb, &sb, &seeds, k, params)?;
    let mut f = unpack(&buffer::read(gpu, &out, grid.len() * k)?, k);
    f.passes = passes;
    f.iterations = passes as u64;
    f.converged = converged;
    Ok(f)
}

const BIG: f32 = 3.0e38;

/// A pass may raise a value (the update is replaced, not min'ed, because the
/// second-order stencil is not monotone) only by more than this, relative
/// (~16 ulp of f32): increases at rounding level are dropped, since in f32 they
/// feed back through near-equal neighbours (stiff blocks, where the values are
/// nearly constant) and sustain limit cycles that the f64 iteration does not have.
pub const SETTLED: f32 = 1e-6;

fn solve_sorted32(tb: &[f32; 3], tw: &[f32; 3], rhs: f32) -> f32 {
    let b0 = tb[0];
    let mut t = BIG;
    let (mut sa, mut sb, mut ss) = (0.0f32, 0.0f32, 0.0f32);
    for q in 0..3 {
        if tb[q] >= BIG {
            break;
        }
        let bm = tb[q] - b0;
        if bm >= t {
            break;
        }
        let w = tw[q] * tw[q];
        let mut pair = 0.0f32;
        for r in 0..q {
            let d = bm - (tb[r] - b0);
            pair += tw[r] * tw[r] * d * d;
        }
        let (a2, b2, s2) = (sa + w, sb + w * bm, ss + w * pair);
        let disc = a2 * rhs * rhs - s2;
        if disc < 0.0 {
            break;
        }
        t = (b2 + disc.sqrt()) / a2;
        (sa, sb, ss) = (a2, b2, s2);
    }
    t
}

/// The shader's `solve` (f32): label `l` at voxel `i` from `value(j)`.
fn solve32(
    lat: &super::graph::Lattice,
    comp: &[f32],
    h: f32,
    order: u32,
    i: usize,
    value: impl Fn(usize) -> f32,
) -> f32 {
    let c = comp[i];
    let p = lat.coords(i);
    let mut cb = [[BIG; 2]; 3];
    let mut cw = [[0.0f32; 2]; 3];
    let mut cn = [0usize; 3];
    for a in 0..3 {
        for sg in [-1i64, 1] {
            let mut o = [0i64; 3];
            o[a] = sg;
            let Some(j) = lat.offset(p, o) else { continue };
            let a1 = value(j);
            if a1 >= BIG {
                continue;
            }
            let (mut b, mut al) = (a1, 1.0f32);
            let cbar = 0.5 * (c + comp[j]);
            if order >= 2 {
                o[a] = 2 * sg;
                if let Some(j2) = lat.offset(p, o) {
                    if super::fmm::smooth3(c, comp[j], comp[j2]) {
                        let a2 = value(j2);
                        if a2 < BIG {
                            let th =
                                ((a1 - a2) / (super::fmm::RAMP as f32 * cbar * h)).clamp(0.0, 1.0);
                            if th > 0.0 {
                                al = 1.0 + 0.5 * th;
                                b = ((1.0 + th) * a1 - 0.5 * th * a2) / al;
                            }
                        }
                    }
                }
            }
            let w = al / cbar;
            if cn[a] == 1 {
                if cb[a][0] <= b && cw[a][0] >= w {
                    continue;
                }
                if b <= cb[a][0] && w >= cw[a][0] {
                    cb[a][0] = b;
                    cw[a][0] = w;
                    continue;
                }
            }
            cb[a][cn[a]] = b;
            cw[a][cn[a]] = w;
            cn[a] += 1;
        }
    }
    let mut best = BIG;
    for i0 in 0..cn[0].max(1) {
        for i1 in 0..cn[1].max(1) {
            for i2 in 0..cn[2].max(1) {
                let mut tb = [cb[0][i0], cb[1][i1], cb[2][i2]];
                let mut tw = [cw[0][i0], cw[1][i1], cw[2][i2]];
                for q in 0..2 {
                    for r in 0..2 - q {
                        if tb[r] > tb[r + 1] {
                            tb.swap(r, r + 1);
                            tw.swap(r, r + 1);
                        }
                    }
                }
                if tb[0] < BIG {
                    best = best.min(tb[0] + solve_sorted32(&tb, &tw, h));
                }
            }
        }
    }
    best
}

/// CPU twin of one `main` pass of `shaders/distance/eikonal.wgsl` (f32, same
/// operations): `src` -> `dst` packed states of `k` slots; true if a value changed.
pub fn eikonal_pass_cpu(
    grid: &VoxelGrid,
    comp: &[f32],
    k: usize,
    order: u32,
    src: &[[u32; 2]],
    dst: &mut [[u32; 2]],
) -> bool {
    let lat = super::graph::Lattice::new(grid.dims);
    let h = grid.spacing as f32;
    let value = |j: usize, l: u32| -> f32 {
        if !(comp[j] > 0.0) {
            return BIG;
        }
        (j * k..(j + 1) * k)
            .find(|&s| src[s][1] != super::NONE && src[s][1] & !FROZEN == l)
            .map(|s| f32::from_bits(src[s][0]))
            .unwrap_or(BIG)
    };
    let mut changed = false;
    for i in 0..grid.len() {
        let ci = comp[i];
        for s in i * k..(i + 1) * k {
            let mut e = src[s];
            if e[1] != super::NONE && e[1] & FROZEN == 0 && ci > 0.0 {
                let l = e[1];
                let t = solve32(&lat, comp, h, order, i, |j| value(j, l)).min(BIG);
                let old = f32::from_bits(e[0]);
                // Decreases always; increases only beyond rounding (see SETTLED).
                if t < old || t - old > SETTLED * old {
                    changed = true;
                    e[0] = t.to_bits();
                }
            }
            dst[s] = e;
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::{dijkstra, fmm, relax, NONE};
    use crate::voxel::{lame, Material};

    /// CPU twin of the `support` entry: the support's labels, frozen at the
    /// sources' values where a source holds that label, unknown elsewhere.
    fn support_state(support: &DistanceField, sources: &[Source]) -> Vec<[u32; 2]> {
        let k = support.k;
        let seeds = relax::initial_state(support.cell.len() / k, k, None, sources);
        (0..support.cell.len())
            .map(|s| {
                let l = support.cell[s];
                match (0..k)
                    .map(|t| seeds[s / k * k + t])
                    .find(|q| q[1] == l && l != NONE)
                {
                    Some(q) => [q[0], l | FROZEN],
                    None => [BIG.to_bits(), l],
                }
            })
            .collect()
    }

    /// The f32 twin of the GPU pass, iterated to convergence, equals the f64
    /// heap on the same supports to f32 rounding (1e-4 relative; measured
    /// 5e-7 first order, 2e-6 second order), on a 1e6-contrast block map with
    /// holes. Fails with the textbook discriminant (limit cycles) or with
    /// label competition.
    #[test]
    fn jacobi_twin_converges_to_fmm() {
        // Blocks of 5x4x3 voxels with E in 1e3..1e9 (smooth inside a block, so
        // second order applies there), some voxels empty.
        let mut g = VoxelGrid::empty([23, 19, 13], 0.01, [0.0; 3]);
        let mut r = 7u64;
        let mut rnd = || {
            r = r
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (r >> 11) as f64 / (1u64 << 53) as f64
        };
        let blocks: Vec<f64> = (0..200).map(|_| 10f64.powf(3.0 + 6.0 * rnd())).collect();
        for i in 0..g.len() {
            let [x, y, z] = g.coords(i);
            if rnd() < 0.03 {
                continue;
            }
            let e = blocks[x / 5 + 5 * (y / 4) + 25 * (z / 3)];
            g.set(
                i,
                Material {
                    density: 1.0,
                    young: e,
                    poisson: 0.3,
                },
                1,
            );
        }
        let c = lame::compute_cpu(&g).compliance;
        let frames: Vec<[f64; 3]> = [5usize, 700, 1200, 3000, 4500]
            .iter()
            .filter(|&&i| g.is_material(i))
            .map(|&i| g.centre(i))
            .collect();
        for order in [1, 2] {
            let p = crate::distance::DistanceParams {
                method: crate::distance::Method::FastMarching { order },
                ..Default::default()
            };
            let src = crate::distance::sources(&g, &c, &frames, &p).unwrap();
            let ks = 3;
            let sup = dijkstra::dijkstra_cpu(&g, &c, &src, ks);
            let want = fmm::fmm_support_cpu(&g, &c, &sup, &src, order);
            let mut a = support_state(&sup, &src);
            let mut b = a.clone();
            let mut passes = 0;
            while eikonal_pass_cpu(&g, &c, ks, order, &a, &mut b) {
                std::mem::swap(&mut a, &mut b);
                passes += 1;
                assert!(passes < 2000, "order {order}: no convergence");
            }
            let mut worst = 0.0f64;
            for s in 0..a.len() {
                let l = a[s][1];
                if l == NONE {
                    continue;
                }
                let v = f32::from_bits(a[s][0]);
                let w = want.of(s / ks, l & !FROZEN);
                match w {
                    Some(w) => {
                        worst = worst.max((v as f64 - w as f64).abs() / (w as f64).max(1e-30))
                    }
                    None => assert!(v >= BIG, "slot {s}: {v} unreached on the cpu"),
                }
            }
            eprintln!("order {order}: {passes} passes, max rel {worst:.2e}");
            assert!(worst < 1e-4);
        }
    }

    /// The same for an isosurface level (frozen seeds on both sides of the cell
    /// borders, on the frame field's supports): the case that exposed the hard
    /// second-order switch (1.5e-3 before [`super::super::fmm::RAMP`]).
    #[test]
    fn jacobi_twin_levels_converge() {
        let mut g = VoxelGrid::empty([25, 23, 19], 0.002, [0.0; 3]);
        let mut r = 13u64;
        let mut rnd = || {
            r = r
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (r >> 11) as f64 / (1u64 << 53) as f64
        };
        let blocks: Vec<f64> = (0..512).map(|_| 10f64.powf(3.0 + 6.0 * rnd())).collect();
        for i in 0..g.len() {
            let [x, y, z] = g.coords(i);
            let e = blocks[(x / 7 % 8) + 8 * (y / 6 % 8) + 64 * (z / 5 % 8)];
            g.set(
                i,
                Material {
                    density: 1.0,
                    young: e,
                    poisson: 0.3,
                },
                1,
            );
        }
        let c = lame::compute_cpu(&g).compliance;
        let frames: Vec<[f64; 3]> = (0..9)
            .map(|_| g.centre((rnd() * g.len() as f64) as usize))
            .collect();
        for order in [1, 2] {
            let p = crate::distance::DistanceParams {
                method: crate::distance::Method::FastMarching { order },
                ..Default::default()
            };
            let src = crate::distance::sources(&g, &c, &frames, &p).unwrap();
            let k = 4;
            let f0 = fmm::fmm_cpu(&g, &c, &src, k, order);
            let seeds = crate::shape::iso_seed::seeds_cpu(g.dims, &c, &f0, &[]);
            let want = fmm::fmm_support_cpu(&g, &c, &f0, &seeds, order);
            let mut a = support_state(&f0, &seeds);
            let mut b = a.clone();
            let mut passes = 0;
            let mut conv = true;
            while eikonal_pass_cpu(&g, &c, k, order, &a, &mut b) {
                std::mem::swap(&mut a, &mut b);
                passes += 1;
                if passes > 1500 {
                    let ch: Vec<(usize, f32, f32)> = (0..a.len())
                        .filter(|&s| a[s][0] != b[s][0])
                        .map(|s| (s, f32::from_bits(a[s][0]), f32::from_bits(b[s][0])))
                        .collect();
                    eprintln!("{} changing, {:?}", ch.len(), &ch[..ch.len().min(4)]);
                    conv = false;
                    break;
                }
            }
            let mut worst = 0.0f64;
            for s in 0..a.len() {
                let l = a[s][1];
                if l == NONE {
                    continue;
                }
                let v = f32::from_bits(a[s][0]);
                if let Some(w) = want.of(s / k, l & !FROZEN) {
                    let e = (v as f64 - w as f64).abs() / (w as f64).max(1e-30);
                    worst = worst.max(e);
                }
            }
            eprintln!("levels order {order}: {passes} passes conv {conv}, max rel {worst:.2e}");
            assert!(conv && worst < 1e-4, "levels order {order}: {worst}");
        }
    }
}
