//! GPU eikonal distance: Jacobi upwind updates (`shaders/distance/eikonal.wgsl`)
//! to convergence, the parallel counterpart of [`super::fmm`]. The first-order
//! fixed point is the fast-marching solution; at second order the ordering of
//! fast marching is not reproduced exactly (see the tolerance in
//! `tests/shape_fmm.rs`). Ping-pong passes with a change counter read once per
//! `check_every` passes, as in [`super::relax`].

use super::relax::{iterate, pack, unpack, GridParams};
use super::{insert, DistanceField, DistanceParams, Source, NONE};
use crate::error::Result;
use crate::gpu::{kernel, Gpu};
use crate::voxel::VoxelGrid;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("distance", "eikonal");

/// Frozen-source flag on a slot's label.
pub const FROZEN: u32 = 0x8000_0000;

/// GPU k-nearest fast-marching-equivalent distance of upwind `order` (1 or 2).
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
    let n = grid.len();
    let mut d = vec![f32::INFINITY; n * k];
    let mut l = vec![NONE; n * k];
    for s in sources {
        let v = s.voxel as usize;
        insert(
            &mut d[v * k..(v + 1) * k],
            &mut l[v * k..(v + 1) * k],
            s.dist,
            s.label,
        );
    }
    for x in l.iter_mut() {
        if *x != NONE {
            *x |= FROZEN;
        }
    }
    let state = pack(&d, &l);
    let mut uni = GridParams::new(grid, k);
    uni.order = order.clamp(1, 2);
    let (out, passes, converged) = iterate(gpu, &SOURCE, &uni, compliance, &state, params)?;
    let mut f = unpack(&out, k);
    f.passes = passes;
    f.iterations = passes as u64;
    f.converged = converged;
    f.seconds = t0.elapsed().as_secs_f64();
    Ok(f)
}
