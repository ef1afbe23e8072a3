//! Preconditioned conjugate gradient on the GPU (`shaders/solve/pcg.wgsl`).
//!
//! All scalars stay in a GPU buffer, so an iteration is a fixed list of
//! dispatches without readback; the host reads the residual only every
//! [`CgParams::check_every`] iterations. The operator is supplied by the model
//! through [`GpuOperator`] and always maps the solver's own buffers
//! [`GpuPcg::apply_input`] → [`GpuPcg::apply_output`], so a model binds them
//! once when it builds its bind groups.
//!
//! ```no_run
//! # use voxframe::solve::{GpuPcg, GpuOperator, CgParams};
//! # fn f(gpu: std::sync::Arc<voxframe::gpu::Gpu>, op: &dyn GpuOperator, minv: &[f32], b: &[f32]) -> voxframe::Result<()> {
//! let solver = GpuPcg::new(&gpu, op.dim(), 3)?;          // 3x3 block-Jacobi
//! // ... the model builds its bind groups on solver.apply_input()/apply_output() ...
//! solver.set_preconditioner(minv)?;
//! voxframe::gpu::buffer::write(&gpu, solver.rhs(), b);
//! let res = solver.solve(op, &CgParams::default(), false)?;  // x0 = 0
//! let x = solver.read_solution()?;
//! # Ok(()) }
//! ```

use super::cg::{CgParams, CgResult};
use crate::error::{Error, Result};
use crate::gpu::{buffer, kernel, Gpu};
use std::sync::Arc;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("solve", "pcg");
const WG: u32 = 256;

/// A symmetric positive definite operator on GPU vectors of `dim()` f32.
///
/// `encode_apply` records `y = A x`. The solver always passes the same two
/// buffers (its [`GpuPcg::apply_input`] and [`GpuPcg::apply_output`]), so the
/// model may bind them once and ignore the arguments' identity; it must write
/// every entry of `y` (fixed DOFs included: there, `y = x` keeps A SPD).
pub trait GpuOperator {
    fn dim(&self) -> u32;
    fn encode_apply(&self, enc: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer);
}

/// The scalar slots of the GPU solver (mirrors the WGSL constants).
mod slot {
    pub const RR: usize = 3;
    pub const BB: usize = 4;
    pub const ITER: usize = 5;
    pub const CONV: usize = 6;
    pub const COUNT: usize = 8;
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    nb: u32,
    bs: u32,
    ngroups: u32,
    tol2: f32,
    max_it: f32,
    _p: [u32; 2],
}

/// The GPU PCG solver for one system size; reused across solves and steps.
pub struct GpuPcg {
    gpu: Arc<Gpu>,
    n: u32,
    block: u32,
    ngroups: u32,
    uni: wgpu::Buffer,
    scalars: wgpu::Buffer,
    x: wgpu::Buffer,
    p: wgpu::Buffer,
    q: wgpu::Buffer,
    minv: wgpu::Buffer,
    b: wgpu::Buffer,
    passes: Passes,
    /// f64 bits of `‖b‖` at the last gated start (atomic: keeps the solver `Sync`).
    last_rhs_norm: std::sync::atomic::AtomicU64,
    _keep: Vec<wgpu::Buffer>,
}

struct Passes {
    init: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
    pq: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
    update: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
    fin_init: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
    fin_alpha: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
    fin_beta: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
    update_p: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
}

impl GpuPcg {
    /// A solver for `n` unknowns with a `block×block` block-Jacobi preconditioner
    /// (identity until [`Self::set_preconditioner`]). `n` must be a multiple of `block`.
    pub fn new(gpu: &Arc<Gpu>, n: u32, block: u32) -> Result<Self> {
        if n == 0 || block == 0 || n % block != 0 || block > 64 {
            return Err(Error::Model(format!(
                "gpu cg: {n} unknowns do not split into blocks of {block}"
            )));
        }
        let nb = n / block;
        let ngroups = nb.div_ceil(WG);
        let uni = buffer::uniform(
            gpu,
            "pcg-params",
            &Params {
                n,
                nb,
                bs: block,
                ngroups,
                tol2: 1e-12,
                max_it: 1000.0,
                _p: [0; 2],
            },
        );
        let vec = |l: &str| buffer::storage_zeroed(gpu, l, n as usize * 4);
        let scalars = buffer::storage_zeroed(gpu, "pcg-scalars", slot::COUNT * 4);
        let part = buffer::storage_zeroed(gpu, "pcg-partials", ngroups as usize * 16);
        let (x, r, z, p, q, b) = (
            vec("pcg-x"),
            vec("pcg-r"),
            vec("pcg-z"),
            vec("pcg-p"),
            vec("pcg-q"),
            vec("pcg-b"),
        );
        let mut ident = vec![0.0f32; (nb * block * block) as usize];
        for k in 0..nb as usize {
            for i in 0..block as usize {
                ident[k * (block * block) as usize + i * block as usize + i] = 1.0;
            }
        }
        let minv = buffer::storage(gpu, "pcg-minv", &ident);
        let mk = |entry: &str, list: &[(u32, &wgpu::Buffer)]| -> Result<_> {
            let pl = gpu.pipeline(&SOURCE, entry)?;
            let bg = kernel::bind_at(gpu, &pl, 0, list);
            Ok((pl, bg))
        };
        let passes = Passes {
            init: mk(
                "init",
                &[
                    (0, &uni),
                    (2, &part),
                    (4, &r),
                    (5, &z),
                    (7, &q),
                    (8, &minv),
                    (9, &b),
                ],
            )?,
            pq: mk("pq_partial", &[(0, &uni), (2, &part), (6, &p), (7, &q)])?,
            update: mk(
                "update",
                &[
                    (0, &uni),
                    (1, &scalars),
                    (2, &part),
                    (3, &x),
                    (4, &r),
                    (5, &z),
                    (6, &p),
                    (7, &q),
                    (8, &minv),
                ],
            )?,
            fin_init: mk("finalize_init", &[(0, &uni), (1, &scalars), (2, &part)])?,
            fin_alpha: mk("finalize_alpha", &[(0, &uni), (1, &scalars), (2, &part)])?,
            fin_beta: mk("finalize_beta", &[(0, &uni), (1, &scalars), (2, &part)])?,
            update_p: mk("update_p", &[(0, &uni), (1, &scalars), (5, &z), (6, &p)])?,
        };
        Ok(GpuPcg {
            gpu: gpu.clone(),
            n,
            block,
            ngroups,
            uni,
            scalars,
            x,
            p,
            q,
            minv,
            b,
            passes,
            last_rhs_norm: Default::default(),
            _keep: vec![part, r, z],
        })
    }

    pub fn dim(&self) -> u32 {
        self.n
    }
    pub fn block(&self) -> u32 {
        self.block
    }
    /// The operator's input buffer (CG's search direction `p`).
    pub fn apply_input(&self) -> &wgpu::Buffer {
        &self.p
    }
    /// The operator's output buffer (`q = A p`).
    pub fn apply_output(&self) -> &wgpu::Buffer {
        &self.q
    }
    /// The right-hand side `b` (write it, or fill it with a kernel, before solving).
    pub fn rhs(&self) -> &wgpu::Buffer {
        &self.b
    }
    /// The solution `x` (also the warm start when `solve(.., warm = true)`).
    pub fn solution(&self) -> &wgpu::Buffer {
        &self.x
    }
    /// The block inverses (row-major `block×block` each), for a model that
    /// computes its preconditioner on the GPU.
    pub fn preconditioner(&self) -> &wgpu::Buffer {
        &self.minv
    }
    /// The scalar buffer (f32 slots: rho, alpha, beta, r·r, b·b, iterations, converged, p·q).
    pub fn scalars(&self) -> &wgpu::Buffer {
        &self.scalars
    }

    /// Uploads block inverses (`n·block` values).
    pub fn set_preconditioner(&self, inv: &[f32]) -> Result<()> {
        if inv.len() != (self.n * self.block) as usize {
            return Err(Error::Model(format!(
                "gpu cg: preconditioner has {} values, expected {}",
                inv.len(),
                self.n * self.block
            )));
        }
        buffer::write(&self.gpu, &self.minv, inv);
        Ok(())
    }

    fn set_params(&self, params: &CgParams) {
        let p = Params {
            n: self.n,
            nb: self.n / self.block,
            bs: self.block,
            ngroups: self.ngroups,
            tol2: (params.tolerance * params.tolerance) as f32,
            max_it: params.max_iterations as f32,
            _p: [0; 2],
        };
        self.gpu
            .queue
            .write_buffer(&self.uni, 0, bytemuck::bytes_of(&p));
    }

    fn pass(
        enc: &mut wgpu::CommandEncoder,
        pb: &(Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
        grid: [u32; 3],
    ) {
        kernel::dispatch(enc, &pb.0, &[&pb.1], grid, None);
    }

    /// Records the start of a solve: `r = b − A x0`, `z = M⁻¹ r`, `p = z`,
    /// scalars reset. `warm = false` zeroes `x` first.
    pub fn encode_start(&self, enc: &mut wgpu::CommandEncoder, op: &dyn GpuOperator, warm: bool) {
        let bytes = self.n as u64 * 4;
        if !warm {
            enc.clear_buffer(&self.x, 0, None);
        }
        enc.copy_buffer_to_buffer(&self.x, 0, &self.p, 0, bytes);
        op.encode_apply(enc, &self.p, &self.q);
        let g = kernel::grid_1d(self.ngroups, 1);
        Self::pass(enc, &self.passes.init, g);
        Self::pass(enc, &self.passes.fin_init, [1, 1, 1]);
        Self::pass(enc, &self.passes.update_p, kernel::grid_1d(self.n, WG));
    }

    /// Records `count` CG iterations (no readback; converged states stay put).
    pub fn encode_iterations(
        &self,
        enc: &mut wgpu::CommandEncoder,
        op: &dyn GpuOperator,
        count: usize,
    ) {
        let g = kernel::grid_1d(self.ngroups, 1);
        let gn = kernel::grid_1d(self.n, WG);
        for _ in 0..count {
            op.encode_apply(enc, &self.p, &self.q);
            Self::pass(enc, &self.passes.pq, g);
            Self::pass(enc, &self.passes.fin_alpha, [1, 1, 1]);
            Self::pass(enc, &self.passes.update, g);
            Self::pass(enc, &self.passes.fin_beta, [1, 1, 1]);
            Self::pass(enc, &self.passes.update_p, gn);
        }
    }

    /// Reads the diagnostics of the current solve state (one small readback).
    pub fn read_result(&self) -> Result<CgResult> {
        Ok(self.read_state()?.0)
    }

    /// The result and whether CG broke down (operator not SPD along p).
    fn read_state(&self) -> Result<(CgResult, bool)> {
        let s: Vec<f32> = buffer::read(&self.gpu, &self.scalars, slot::COUNT)?;
        let (rr, bb) = (s[slot::RR] as f64, s[slot::BB] as f64);
        self.last_rhs_norm.store(
            bb.max(0.0).sqrt().to_bits(),
            std::sync::atomic::Ordering::Relaxed,
        );
        let residual = if bb > 0.0 {
            (rr / bb).sqrt()
        } else {
            rr.sqrt()
        };
        Ok((
            CgResult {
                iterations: s[slot::ITER] as usize,
                residual,
                converged: s[slot::CONV] == 1.0,
            },
            s[slot::CONV] < 0.0,
        ))
    }

    /// Solves `A x = b` (the `rhs()` buffer): submits `check_every` iterations at
    /// a time and reads the scalars between batches. `warm` keeps `x` as the start.
    pub fn solve(&self, op: &dyn GpuOperator, params: &CgParams, warm: bool) -> Result<CgResult> {
        self.solve_with(op, params, warm, |_| {})
    }

    /// As [`Self::solve`], with `pre(enc)` recorded first in the same submission
    /// (e.g. the model's kernels that fill `rhs()` and the preconditioner).
    pub fn solve_with(
        &self,
        op: &dyn GpuOperator,
        params: &CgParams,
        warm: bool,
        pre: impl FnOnce(&mut wgpu::CommandEncoder),
    ) -> Result<CgResult> {
        self.check_dim(op)?;
        self.set_params(params);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        pre(&mut enc);
        self.encode_start(&mut enc, op, warm);
        self.iterate(op, params, enc)
    }

    /// Records a fixed-budget solve into the caller's encoder: `pre(enc)`,
    /// the start and exactly `params.max_iterations` iterations, with no
    /// submission and no readback (converged states stay put). The
    /// parameters are written on the queue, so they reach the device with the
    /// caller's next submission; every solve recorded before it must share
    /// them.
    pub fn record(
        &self,
        enc: &mut wgpu::CommandEncoder,
        op: &dyn GpuOperator,
        params: &CgParams,
        warm: bool,
        pre: impl FnOnce(&mut wgpu::CommandEncoder),
    ) -> Result<()> {
        self.check_dim(op)?;
        self.set_params(params);
        pre(enc);
        self.encode_start(enc, op, warm);
        self.encode_iterations(enc, op, params.max_iterations);
        Ok(())
    }

    fn check_dim(&self, op: &dyn GpuOperator) -> Result<()> {
        if op.dim() != self.n {
            return Err(Error::Model(format!(
                "gpu cg: operator has {} unknowns, solver {}",
                op.dim(),
                self.n
            )));
        }
        Ok(())
    }

    /// Records `check_every` iterations at a time into `enc` (which may already
    /// hold the start), submits, reads the scalars, until done.
    fn iterate(
        &self,
        op: &dyn GpuOperator,
        params: &CgParams,
        mut enc: wgpu::CommandEncoder,
    ) -> Result<CgResult> {
        let k = params.check_every.max(1);
        let mut done = 0;
        loop {
            let batch = k.min(params.max_iterations - done);
            self.encode_iterations(&mut enc, op, batch);
            self.gpu.queue.submit([enc.finish()]);
            done += batch;
            let (res, broke) = self.read_state()?;
            if res.converged || broke || done >= params.max_iterations || !res.residual.is_finite()
            {
                return res.check(params, "gpu pcg");
            }
            enc = self.gpu.device.create_command_encoder(&Default::default());
        }
    }

    /// As [`Self::solve_with`], but after `pre` and the start are submitted, reads
    /// `‖b‖` (one small readback) and solves only if `gate(‖b‖)`; `None` when the
    /// gate declined (`x` then holds the warm start or zero). Newton loops use it
    /// to stop on their residual without a separate reduction.
    pub fn solve_gated(
        &self,
        op: &dyn GpuOperator,
        params: &CgParams,
        warm: bool,
        pre: impl FnOnce(&mut wgpu::CommandEncoder),
        gate: impl FnOnce(f64) -> bool,
    ) -> Result<Option<CgResult>> {
        self.check_dim(op)?;
        self.set_params(params);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        pre(&mut enc);
        self.encode_start(&mut enc, op, warm);
        self.gpu.queue.submit([enc.finish()]);
        let s: Vec<f32> = buffer::read(&self.gpu, &self.scalars, slot::COUNT)?;
        let bnorm = (s[slot::BB] as f64).max(0.0).sqrt();
        self.last_rhs_norm
            .store(bnorm.to_bits(), std::sync::atomic::Ordering::Relaxed);
        if !gate(bnorm) {
            return Ok(None);
        }
        let enc = self.gpu.device.create_command_encoder(&Default::default());
        self.iterate(op, params, enc).map(Some)
    }

    /// `‖b‖` of the last solve (read with its scalars, or at a gated start).
    pub fn last_rhs_norm(&self) -> f64 {
        f64::from_bits(
            self.last_rhs_norm
                .load(std::sync::atomic::Ordering::Relaxed),
        )
    }

    /// Reads `x` back.
    pub fn read_solution(&self) -> Result<Vec<f32>> {
        buffer::read(&self.gpu, &self.x, self.n as usize)
    }
}
