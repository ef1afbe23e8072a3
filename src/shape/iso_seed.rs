//! Seeds of the Voronoi kernels' isosurface levels (`shaders/shape/iso_seed.wgsl`)
//! and their CPU twin, see [`super::voronoi`].

use super::voronoi::bracket;
use crate::distance::graph::Lattice;
use crate::distance::relax::{encode_slabs, GridParams};
use crate::distance::{DistanceField, Source, NONE};
use crate::error::Result;
use crate::gpu::kernel::Slot;
use crate::gpu::{buffer, kernel, Gpu};

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("shape", "iso_seed");

/// Seeds of the next level's isosurfaces (CPU twin of `shaders/shape/iso_seed.wgsl`):
/// a voxel-slot whose bracket difference `d_hi − d_lo` changes sign towards a
/// 26-neighbour with the same label and bracket gets `|d_hi − d_lo|/2`.
/// (Tried: the interpolated crossing `min_j |δ_i|/(|δ_i| + |δ_j|)·w_ij`, to
/// make the seeds continuous in the distances. At exact ties both δ are f32
/// noise and their ratio amplifies it: GPU-vs-CPU weights on 1M voxels had
/// 24 889 slots off by more than 1e-3 instead of 3055. Reverted.)
pub fn seeds_cpu(
    dims: [usize; 3],
    compliance: &[f32],
    f0: &DistanceField,
    levels: &[DistanceField],
) -> Vec<Source> {
    let lat = Lattice::new(dims);
    let k = f0.k;
    let n = compliance.len();
    // Per slot: (delta, bracket id), NaN where none.
    let mut delta = vec![(f64::NAN, 0u32); n * k];
    for i in 0..n {
        for s in 0..k {
            delta[i * k + s] = delta_at(compliance, f0, levels, i, s);
        }
    }
    let mut out = Vec::new();
    for i in 0..n {
        seeds_of(&lat, f0, |j, t| delta[j * k + t], i, &mut out);
    }
    out
}

/// The seeds [`seeds_cpu`] gives voxel `i` (the same arithmetic, computed
/// from the fields at `i` and its 26 neighbours only): a local update
/// re-derives the seeds of the voxels whose neighbourhood changed.
pub fn seeds_at(
    lat: &Lattice,
    compliance: &[f32],
    f0: &DistanceField,
    levels: &[DistanceField],
    i: usize,
    out: &mut Vec<Source>,
) {
    seeds_of(
        lat,
        f0,
        |j, t| delta_at(compliance, f0, levels, j, t),
        i,
        out,
    );
}

/// `(d_hi − d_lo, bracket id)` of slot `s` at voxel `i`, NaN where the voxel
/// is empty, the slot unused or a bracket distance infinite.
#[inline]
fn delta_at(
    compliance: &[f32],
    f0: &DistanceField,
    levels: &[DistanceField],
    i: usize,
    s: usize,
) -> (f64, u32) {
    let k = f0.k;
    if !(compliance[i] > 0.0) || (0..=s).any(|t| f0.cell[i * k + t] == NONE) {
        return (f64::NAN, 0);
    }
    let b = bracket(f0, levels, i, s);
    if b.d_lo.is_finite() && b.d_hi.is_finite() {
        (b.d_hi - b.d_lo, b.id)
    } else {
        (f64::NAN, 0)
    }
}

fn seeds_of(
    lat: &Lattice,
    f0: &DistanceField,
    delta: impl Fn(usize, usize) -> (f64, u32),
    i: usize,
    out: &mut Vec<Source>,
) {
    let k = f0.k;
    for s in 0..k {
        let (di, id) = delta(i, s);
        if di.is_nan() {
            continue;
        }
        let f = f0.cell[i * k + s];
        let mut hit = false;
        lat.for_26(i, |j, _| {
            if hit {
                return;
            }
            for t in 0..k {
                if f0.cell[j * k + t] == f {
                    let (dj, jd) = delta(j, t);
                    if jd == id && !dj.is_nan() && ((di < 0.0) != (dj < 0.0)) {
                        hit = true;
                    }
                }
            }
        });
        if hit {
            out.push(Source {
                voxel: i as u32,
                label: f,
                dist: (0.5 * di.abs()) as f32,
            });
        }
    }
}

/// GPU seeds of level `levels.len() + 1` as a packed k-slot state (frozen
/// labels when `frozen`, for the eikonal propagation). `levels` ≤ 3 buffers.
pub fn seeds_gpu(
    gpu: &Gpu,
    uni: &GridParams,
    compliance: &wgpu::Buffer,
    f0: &wgpu::Buffer,
    levels: &[&wgpu::Buffer],
    frozen: bool,
) -> Result<wgpu::Buffer> {
    let p = gpu.pipeline(&SOURCE, "main")?;
    let mut u = *uni;
    u.order = levels.len() as u32;
    u.a = frozen as u32;
    let stride = uni.k as u64 * 8;
    let slabs = gpu.slabs(uni.dims(), stride, "the isosurface seeds")?;
    let out = buffer::storage_zeroed(gpu, "seeds", uni.n as usize * uni.k as usize * 8);
    let l = |j: usize| levels.get(j).copied().unwrap_or(f0);
    let v = |b| Slot::Voxels(b, stride);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    encode_slabs(
        gpu,
        &mut enc,
        &p,
        &u,
        &slabs,
        &[
            (1, Slot::Whole(compliance)),
            (2, v(f0)),
            (3, v(l(0))),
            (4, v(l(1))),
            (5, v(l(2))),
            (6, v(&out)),
        ],
    );
    gpu.queue.submit([enc.finish()]);
    Ok(out)
}
