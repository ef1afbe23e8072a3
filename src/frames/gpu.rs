//! GPU twin of the per-step hot loop: `shaders/frames/point_force.wgsl`
//! (F → strain → stress → per-slot force), `point_kv.wgsl` (per-slot
//! stiffness product) and `gather.wgsl` (one thread per frame component sums
//! its slots; no float atomics). The CPU twins are
//! [`FrameModel::forces`] and [`FrameModel::stiffness_product`].
//!
//! Supported on the GPU: linear blending of rigid, affine and quadratic
//! frames, Green-Lagrange or corotational strain, Hooke law (St Venant-
//! Kirchhoff / linear corotational). Other combinations are CPU-only and
//! `build` refuses them on `Exec::Gpu` with a clear error.
//!
//! The implicit Euler system is solved by the shared GPU PCG
//! ([`crate::solve::GpuPcg`], scalars on the GPU, no readback inside an
//! iteration); its operator `(cm M + ck K_s) x` is `frame_ops.wgsl::lift` →
//! `point_kv` → `gather` → `frame_ops.wgsl::combine`. Per step the host reads
//! back the elastic forces and `K v` once each (for the right-hand side) and
//! the solution. The block-Jacobi preconditioner uses the rest-state
//! stiffness blocks (constant) plus the current mass blocks.

use super::model::{FrameModel, StepReport};
use super::{Blending, FrameParams};
use crate::error::{Error, Result};
use crate::gpu::buffer::{read, storage, storage_zeroed, uniform, write};
use crate::gpu::kernel::{bind, bind_at, dispatch, grid_1d, KernelSource};
use crate::gpu::Gpu;
use crate::material::{Law, StrainMeasure};
use std::sync::Arc;

/// `shaders/frames/point_force.wgsl`.
pub const POINT_FORCE: KernelSource = crate::kernel_source!("frames", "point_force");
/// `shaders/frames/point_kv.wgsl`.
pub const POINT_KV: KernelSource = crate::kernel_source!("frames", "point_kv");
/// `shaders/frames/gather.wgsl`.
pub const GATHER: KernelSource = crate::kernel_source!("frames", "gather");
/// `shaders/frames/frame_ops.wgsl`.
pub const FRAME_OPS: KernelSource = crate::kernel_source!("frames", "frame_ops");

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct OpsParams {
    nf: u32,
    nd: u32,
    na: u32,
    rigid: u32,
    cm: f32,
    ck: f32,
    pad0: u32,
    pad1: u32,
}

/// Rotation iterations per force pass on the GPU (warm-started).
pub const POLAR_ITERS: u32 = 8;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct PassParams {
    n: u32,
    k: u32,
    d: u32,
    strain: u32,
    iters: u32,
    geometric: u32,
    pad0: u32,
    pad1: u32,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GatherParams {
    nf: u32,
    nd: u32,
    pad0: u32,
    pad1: u32,
}

/// Device buffers and bind groups of one model.
pub struct GpuFrames {
    pub gpu: Arc<Gpu>,
    n: usize,
    nf: usize,
    nd: usize,
    frames: wgpu::Buffer,
    da: wgpu::Buffer,
    energy: wgpu::Buffer,
    out: wgpu::Buffer,
    force_pipe: Arc<wgpu::ComputePipeline>,
    kv_pipe: Arc<wgpu::ComputePipeline>,
    gather_pipe: Arc<wgpu::ComputePipeline>,
    force_bg: wgpu::BindGroup,
    kv_bg: wgpu::BindGroup,
    gather_bg: wgpu::BindGroup,
    /// Rest-state block-Jacobi blocks of `K_s` (GPU preconditioner).
    pub(crate) rest_blocks: Vec<Vec<f64>>,
    pub(crate) solver: crate::solve::GpuPcg,
    ops_params: wgpu::Buffer,
    ops_template: OpsParams,
    mass: wgpu::Buffer,
    lift_pipe: Arc<wgpu::ComputePipeline>,
    combine_pipe: Arc<wgpu::ComputePipeline>,
    lift_bg: wgpu::BindGroup,
    combine_bg: wgpu::BindGroup,
}

impl crate::solve::GpuOperator for GpuFrames {
    fn dim(&self) -> u32 {
        self.solver.dim()
    }
    /// Always maps the solver's `apply_input` to `apply_output` (bound once).
    fn encode_apply(&self, enc: &mut wgpu::CommandEncoder, _x: &wgpu::Buffer, _y: &wgpu::Buffer) {
        let nf = self.nf as u32;
        dispatch(
            enc,
            &self.lift_pipe,
            &[&self.lift_bg],
            grid_1d(nf, 64),
            None,
        );
        dispatch(
            enc,
            &self.kv_pipe,
            &[&self.kv_bg],
            grid_1d(self.n as u32, 64),
            None,
        );
        dispatch(
            enc,
            &self.gather_pipe,
            &[&self.gather_bg],
            grid_1d((self.nf * self.nd) as u32, 64),
            None,
        );
        dispatch(
            enc,
            &self.combine_pipe,
            &[&self.combine_bg],
            grid_1d(nf, 64),
            None,
        );
    }
}

/// Whether the GPU path supports these parameters.
pub fn supported(p: &FrameParams) -> Result<()> {
    if p.geometric_stiffness && p.strain == StrainMeasure::Corotational {
        return Err(Error::Model(
            "the GPU frame path has no corotational geometric (rotation-rate) stiffness; use the CPU or turn geometric_stiffness off".into(),
        ));
    }
    if p.blending != Blending::Linear || p.law != Law::Hooke || p.volume_factor != 0.0 {
        return Err(Error::Model(format!(
            "the GPU frame path supports linear blending with the Hooke law and no volume term (got {:?}, {:?}, volume_factor {}); use the CPU",
            p.blending, p.law, p.volume_factor
        )));
    }
    Ok(())
}

impl GpuFrames {
    /// Uploads the model's constant per-sample data.
    pub fn new(gpu: Arc<Gpu>, m: &FrameModel) -> Result<Self> {
        supported(&m.params)?;
        let d = m.state.d();
        let nd = 3 * d;
        let k = m.samples.max_influences.max(1);
        let n = m.samples.samples.len();
        let nf = m.state.len();
        let mut slots = vec![u32::MAX; n * k];
        let mut gmat = vec![0f32; n * k * nd];
        let mut mat = vec![[0f32; 4]; n];
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nf];
        for (s, smp) in m.samples.samples.iter().enumerate() {
            mat[s] = [
                smp.volume as f32,
                smp.law.lambda as f32,
                smp.law.mu as f32,
                0.0,
            ];
            for (j, &(fr, _, _)) in smp.influences.iter().enumerate() {
                slots[s * k + j] = fr;
                lists[fr as usize].push((s * k + j) as u32);
                for (c, v) in m.g[s][j].iter().enumerate() {
                    gmat[(s * k + j) * nd + c] = *v as f32;
                }
            }
        }
        let mut offsets = vec![0u32; nf + 1];
        for f in 0..nf {
            offsets[f + 1] = offsets[f] + lists[f].len() as u32;
        }
        let list: Vec<u32> = lists.concat();
        let pp = PassParams {
            n: n as u32,
            k: k as u32,
            d: d as u32,
            strain: match m.params.strain {
                StrainMeasure::GreenLagrange => 0,
                StrainMeasure::Corotational => 1,
            },
            iters: POLAR_ITERS,
            geometric: m.params.geometric_stiffness as u32,
            pad0: 0,
            pad1: 0,
        };
        let params = uniform(&gpu, "frames params", &pp);
        let gparams = uniform(
            &gpu,
            "gather params",
            &GatherParams {
                nf: nf as u32,
                nd: nd as u32,
                pad0: 0,
                pad1: 0,
            },
        );
        let frames = storage_zeroed(&gpu, "frames A", nf * nd * 4);
        let da = storage_zeroed(&gpu, "frames dA", nf * nd * 4);
        let mat_b = storage(&gpu, "sample material", &mat);
        let slots_b = storage(&gpu, "sample slots", &slots);
        let gmat_b = storage(&gpu, "sample G", &gmat);
        let rot: Vec<[f32; 4]> = m
            .rot
            .iter()
            .map(|q| [q.x as f32, q.y as f32, q.z as f32, q.w as f32])
            .collect();
        let rot_b = storage(&gpu, "sample rotation", &rot);
        let pstate = storage_zeroed(&gpu, "sample state", n * 27 * 4);
        let contrib = storage_zeroed(&gpu, "slot contributions", n * k * nd * 4);
        let energy = storage_zeroed(&gpu, "sample energy", n * 4);
        let offsets_b = storage(&gpu, "gather offsets", &offsets);
        let list_b = storage(&gpu, "gather list", &list);
        let out = storage_zeroed(&gpu, "frame forces", nf * nd * 4);
        let force_pipe = gpu.pipeline(&POINT_FORCE, "forces")?;
        let kv_pipe = gpu.pipeline(&POINT_KV, "kv")?;
        let gather_pipe = gpu.pipeline(&GATHER, "gather")?;
        let force_bg = bind(
            &gpu,
            &force_pipe,
            0,
            &[
                &params, &frames, &mat_b, &slots_b, &gmat_b, &rot_b, &pstate, &contrib, &energy,
            ],
        );
        let kv_bg = bind(
            &gpu,
            &kv_pipe,
            0,
            &[&params, &da, &mat_b, &slots_b, &gmat_b, &pstate, &contrib],
        );
        let gather_bg = bind(
            &gpu,
            &gather_pipe,
            0,
            &[&gparams, &offsets_b, &list_b, &contrib, &out],
        );
        let ndof = m.params.frame_type.dofs();
        let solver = crate::solve::GpuPcg::new(&gpu, (nf * ndof) as u32, ndof as u32)?;
        let ops_template = OpsParams {
            nf: nf as u32,
            nd: ndof as u32,
            na: nd as u32,
            rigid: (m.params.frame_type == super::FrameType::Rigid) as u32,
            cm: 1.0,
            ck: 0.0,
            pad0: 0,
            pad1: 0,
        };
        let ops_params = uniform(&gpu, "frame ops params", &ops_template);
        let fixed: Vec<u32> = m.fixed.iter().map(|&f| f as u32).collect();
        let fixed_b = storage(&gpu, "frame fixed", &fixed);
        let mass = storage_zeroed(&gpu, "frame mass blocks", nf * ndof * ndof * 4);
        let lift_pipe = gpu.pipeline(&FRAME_OPS, "lift")?;
        let combine_pipe = gpu.pipeline(&FRAME_OPS, "combine")?;
        let lift_bg = bind_at(
            &gpu,
            &lift_pipe,
            0,
            &[
                (0, &ops_params),
                (1, solver.apply_input()),
                (2, &frames),
                (3, &fixed_b),
                (4, &da),
            ],
        );
        let combine_bg = bind_at(
            &gpu,
            &combine_pipe,
            0,
            &[
                (0, &ops_params),
                (1, solver.apply_input()),
                (2, &frames),
                (3, &fixed_b),
                (5, &out),
                (6, &mass),
                (7, solver.apply_output()),
            ],
        );
        Ok(GpuFrames {
            solver,
            ops_params,
            ops_template,
            mass,
            lift_pipe,
            combine_pipe,
            lift_bg,
            combine_bg,
            rest_blocks: m.stiffness_blocks(),
            gpu,
            n,
            nf,
            nd,
            frames,
            da,
            energy,
            out,
            force_pipe,
            kv_pipe,
            gather_pipe,
            force_bg,
            kv_bg,
            gather_bg,
        })
    }

    fn run(&self, first: (&wgpu::ComputePipeline, &wgpu::BindGroup)) -> Result<Vec<f32>> {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        dispatch(
            &mut enc,
            first.0,
            &[first.1],
            grid_1d(self.n as u32, 64),
            None,
        );
        dispatch(
            &mut enc,
            &self.gather_pipe,
            &[&self.gather_bg],
            grid_1d((self.nf * self.nd) as u32, 64),
            None,
        );
        self.gpu.queue.submit([enc.finish()]);
        read::<f32>(&self.gpu, &self.out, self.nf * self.nd)
    }

    /// A-form elastic forces (per frame `3d`) and energy for frame matrices `a`.
    pub fn forces(&self, a: &[f64]) -> Result<(Vec<f32>, f64)> {
        let a32: Vec<f32> = a.iter().map(|v| *v as f32).collect();
        write(&self.gpu, &self.frames, &a32);
        let out = self.run((&self.force_pipe, &self.force_bg))?;
        let e = read::<f32>(&self.gpu, &self.energy, self.n)?;
        Ok((out, e.iter().map(|v| *v as f64).sum()))
    }

    /// A-form stiffness product for an A-form direction `da`.
    pub fn kv(&self, da: &[f64]) -> Result<Vec<f32>> {
        let d32: Vec<f32> = da.iter().map(|v| *v as f32).collect();
        write(&self.gpu, &self.da, &d32);
        self.run((&self.kv_pipe, &self.kv_bg))
    }
}

impl FrameModel {
    fn project_all(&self, fa: &[f32]) -> Vec<f64> {
        let nd = self.params.frame_type.dofs();
        let na = 3 * self.state.d();
        let mut out = vec![0.0; self.ndof()];
        let mut buf = vec![0.0; na];
        for i in 0..self.state.len() {
            for c in 0..na {
                buf[c] = fa[i * na + c] as f64;
            }
            self.state.project(i, &buf, &mut out[i * nd..(i + 1) * nd]);
        }
        out
    }

    fn lift_flat(&self, v: &[f64]) -> Vec<f64> {
        let nd = self.params.frame_type.dofs();
        let na = 3 * self.state.d();
        let mut out = vec![0.0; self.state.len() * na];
        for i in 0..self.state.len() {
            self.state
                .lift(i, &v[i * nd..(i + 1) * nd], &mut out[i * na..(i + 1) * na]);
        }
        out
    }

    /// Elastic forces and energy computed on the GPU (error on `Exec::Cpu`).
    pub fn forces_gpu(&mut self) -> Result<(Vec<f64>, f64)> {
        let g = self
            .gpu
            .as_ref()
            .ok_or_else(|| Error::Model("model was built without a GPU".into()))?;
        let (fa, e) = g.forces(&self.state.a)?;
        Ok((self.project_all(&fa), e))
    }

    /// `K v` on the GPU at the state of the last [`Self::forces_gpu`].
    pub fn stiffness_product_gpu(&self, v: &[f64]) -> Result<Vec<f64>> {
        let g = self
            .gpu
            .as_ref()
            .ok_or_else(|| Error::Model("model was built without a GPU".into()))?;
        let out = g.kv(&self.lift_flat(v))?;
        Ok(self.project_all(&out))
    }

    /// One implicit Euler step: GPU forces, GPU `K v` for the right-hand side,
    /// and the shared GPU PCG on the matrix-free system (eq. 5.5).
    pub(crate) fn step_gpu(&mut self) -> Result<StepReport> {
        let t0 = std::time::Instant::now();
        let h = self.params.dt;
        let (a, b) = (self.params.rayleigh_mass, self.params.rayleigh_stiffness);
        let (fint, energy) = self.forces_gpu()?;
        let fext = self.external_forces(1.0);
        let ksv: Vec<f64> = self
            .stiffness_product_gpu(&self.velocity)?
            .iter()
            .map(|v| -v)
            .collect();
        let mv = self.mass_product(&self.velocity);
        let n = self.ndof();
        let mask = self.free_mask();
        let rhs: Vec<f32> = (0..n)
            .map(|k| {
                if mask[k] {
                    (h * (fint[k] + fext[k] - (h + b) * ksv[k] - a * mv[k])) as f32
                } else {
                    0.0
                }
            })
            .collect();
        let (cm, ck) = (1.0 + h * a, h * b + h * h);
        let nd = self.params.frame_type.dofs();
        let mb = self.mass_blocks();
        let g = self
            .gpu
            .as_ref()
            .ok_or_else(|| Error::Model("model was built without a GPU".into()))?;
        let mut inv = Vec::with_capacity(n * nd);
        for i in 0..self.state.len() {
            let blk: Vec<f64> = (0..nd * nd)
                .map(|k| cm * mb[i][k] + ck * g.rest_blocks[i][k])
                .collect();
            let bi = if self.fixed[i] {
                None
            } else {
                super::linalg::invert(&blk, nd)
            };
            let bi = bi.unwrap_or_else(|| {
                let mut id = vec![0.0; nd * nd];
                (0..nd).for_each(|k| id[k * nd + k] = 1.0);
                id
            });
            inv.extend(bi.iter().map(|v| *v as f32));
        }
        let mass32: Vec<f32> = mb.iter().flatten().map(|v| *v as f32).collect();
        write(&g.gpu, &g.mass, &mass32);
        write(
            &g.gpu,
            &g.ops_params,
            &[OpsParams {
                cm: cm as f32,
                ck: ck as f32,
                ..g.ops_template
            }],
        );
        g.solver.set_preconditioner(&inv)?;
        write(&g.gpu, g.solver.rhs(), &rhs);
        let params = crate::solve::CgParams {
            max_iterations: self.params.cg_max_iterations,
            tolerance: self.params.cg_tolerance.max(1e-5),
            check_every: 8,
            require_convergence: false,
        };
        let r = g.solver.solve(g, &params, false)?;
        let dv: Vec<f64> = g
            .solver
            .read_solution()?
            .iter()
            .map(|v| *v as f64)
            .collect();
        self.finish_step(&dv)?;
        let cg = super::linalg::CgReport {
            iterations: r.iterations,
            relative_residual: r.residual,
            converged: r.converged,
        };
        Ok(StepReport {
            cg,
            elastic_energy: energy,
            kinetic_energy: self.kinetic_energy(),
            seconds: t0.elapsed().as_secs_f64(),
        })
    }
}
