//! Host of the line-search passes of `shaders/frames/euler.wgsl`
//! (`ls_reset`, `ls_begin`, `ls_trial`, `ls_accept`, `ls_finish`): the GPU
//! twin of the CPU's position-space Newton (`frames/newton.rs`) for affine /
//! quadratic frames with linear blending. Each Newton iteration tries the
//! fixed steps [`STEPS`] along its direction (rotating update) and keeps the
//! trial of least incremental potential whose total energy stays within
//! the step's start energy (the energy safeguard), a comparison made on the
//! device:
//! no scalar is read back, so steps still record into one encoder. The
//! potential leaves out the CPU's `½hβ vᵀK₀v` (the GPU residual's β term is
//! at the iterate), so with stiffness damping it is the undamped potential
//! plus mass damping that the search keeps falling.

use super::gpu::{GpuFrames, Pass, EULER};
use crate::error::Result;
use crate::gpu::buffer::{storage_zeroed, uniform, write};
use crate::gpu::kernel::{bind_at, dispatch};

/// Step fractions tried per Newton iteration (one force pass each).
pub const STEPS: [f32; 4] = [1.0, 0.5, 0.25, 0.125];

#[repr(C)]
#[derive(Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
struct LsParams {
    step: f32,
    pad: [f32; 3],
}

/// Buffers and passes of the device-side line search.
pub struct GpuLineSearch {
    reset: Pass,
    begin: Pass,
    trial: Vec<Pass>,
    accept: Pass,
    finish: Pass,
    /// One uniform per entry of [`STEPS`]: `step = STEPS[j] · h`.
    steps: Vec<wgpu::Buffer>,
    /// The `h` the step uniforms hold.
    pub(super) h: Option<f32>,
    /// `[Ψ(xbest), first, Ψ(last trial), accepted, H₀]`.
    pub scalars: wgpu::Buffer,
}

/// The buffers of the frame model the passes bind.
pub(super) struct LsBuffers<'a> {
    pub euler_params: &'a wgpu::Buffer,
    pub frames: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub fixed: &'a wgpu::Buffer,
    pub fx: &'a wgpu::Buffer,
    pub vtrial: &'a wgpu::Buffer,
    pub mass: &'a wgpu::Buffer,
    pub dv: &'a wgpu::Buffer,
    pub frames0: &'a wgpu::Buffer,
    pub energy: &'a wgpu::Buffer,
}

impl GpuLineSearch {
    pub(super) fn new(gpu: &crate::gpu::Gpu, nf: usize, na: usize, b: LsBuffers) -> Result<Self> {
        let xk = storage_zeroed(gpu, "frames line-search iterate", nf * na * 4);
        let xbest = storage_zeroed(gpu, "frames line-search best", nf * na * 4);
        let scalars = storage_zeroed(gpu, "frames line-search scalars", 32);
        let mk = |entry: &str, list: &[(u32, &wgpu::Buffer)]| -> Result<Pass> {
            let p = gpu.pipeline(&EULER, entry)?;
            let bg = bind_at(gpu, &p, 0, list);
            Ok((p, bg))
        };
        let p = b.euler_params;
        let reset = mk(
            "ls_reset",
            &[
                (0, p),
                (14, b.frames0),
                (16, &xk),
                (17, &xbest),
                (18, &scalars),
            ],
        )?;
        let begin = mk(
            "ls_begin",
            &[
                (0, p),
                (1, b.frames),
                (4, b.fixed),
                (7, b.vtrial),
                (14, b.frames0),
                (16, &xk),
                (17, &xbest),
                (18, &scalars),
            ],
        )?;
        let steps: Vec<wgpu::Buffer> = STEPS
            .iter()
            .map(|_| {
                uniform(
                    gpu,
                    "frames line-search step",
                    &LsParams {
                        step: 0.0,
                        pad: [0.0; 3],
                    },
                )
            })
            .collect();
        let trial = steps
            .iter()
            .map(|s| {
                mk(
                    "ls_trial",
                    &[
                        (0, p),
                        (1, b.frames),
                        (3, b.vel),
                        (4, b.fixed),
                        (13, b.dv),
                        (16, &xk),
                        (18, &scalars),
                        (20, s),
                    ],
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let accept = mk(
            "ls_accept",
            &[
                (0, p),
                (1, b.frames),
                (3, b.vel),
                (4, b.fixed),
                (6, b.fx),
                (8, b.mass),
                (14, b.frames0),
                (17, &xbest),
                (18, &scalars),
                (19, b.energy),
            ],
        )?;
        let finish = mk(
            "ls_finish",
            &[
                (0, p),
                (1, b.frames),
                (3, b.vel),
                (4, b.fixed),
                (14, b.frames0),
                (17, &xbest),
            ],
        )?;
        Ok(GpuLineSearch {
            reset,
            begin,
            trial,
            accept,
            finish,
            steps,
            h: None,
            scalars,
        })
    }

    /// Writes the step uniforms for time step `h` (when it changed).
    pub(super) fn set_h(&mut self, gpu: &crate::gpu::Gpu, h: f32) {
        if self.h == Some(h) {
            return;
        }
        for (s, buf) in STEPS.iter().zip(&self.steps) {
            write(
                gpu,
                buf,
                &[LsParams {
                    step: s * h,
                    pad: [0.0; 3],
                }],
            );
        }
        self.h = Some(h);
    }

    /// At the step's start, after the force pass at `x₀`: `xbest = x₀` with
    /// its potential.
    pub(super) fn encode_reset(&self, g: &GpuFrames, enc: &mut wgpu::CommandEncoder) {
        GpuFrames::pass(enc, &self.reset, g.nf);
        self.encode_accept(enc);
    }

    fn encode_accept(&self, enc: &mut wgpu::CommandEncoder) {
        dispatch(enc, &self.accept.0, &[&self.accept.1], [1, 1, 1], None);
    }

    /// The trials along the last solve's direction, each kept if it lowers
    /// the potential.
    pub(super) fn encode_search(&self, g: &GpuFrames, enc: &mut wgpu::CommandEncoder) {
        for t in &self.trial {
            GpuFrames::pass(enc, t, g.nf);
            g.encode_forces(enc);
            self.encode_accept(enc);
        }
    }

    /// The next iteration starts from the best state (`frames`, `v_trial`).
    pub(super) fn encode_begin(&self, g: &GpuFrames, enc: &mut wgpu::CommandEncoder) {
        GpuFrames::pass(enc, &self.begin, g.nf);
    }

    /// The step ends at the best state, moving with its chord velocity.
    pub(super) fn encode_finish(&self, g: &GpuFrames, enc: &mut wgpu::CommandEncoder) {
        GpuFrames::pass(enc, &self.finish, g.nf);
    }
}
