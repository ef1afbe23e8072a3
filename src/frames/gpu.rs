//! GPU twin of the per-step hot loop. Kernels (one concept each):
//! - `dq_map.wgsl` — dual-quaternion mapping: `F` and `∂F/∂q` per sample
//!   (CPU twin [`super::dual_quat::deformation`]);
//! - `point_force.wgsl` — F → strain → law → P → per-slot force (CPU twin
//!   [`FrameModel::forces`]);
//! - `point_kv.wgsl` — per-slot stiffness product (CPU twin
//!   [`FrameModel::stiffness_product`]);
//! - `enhanced.wgsl` — enhanced assumed strain, condensed per group of
//!   samples between the two kernels above and the gather (host
//!   [`super::gpu_enhanced`], CPU twin [`super::enhanced`]);
//! - `gather.wgsl` — one thread per frame component sums its slots (no float
//!   atomics);
//! - `frame_ops.wgsl` — lift / combine of the PCG operator `(cm M + ck K_s) x`;
//! - `euler.wgsl` — rotated rigid mass + block-Jacobi inverse, the implicit
//!   Euler right-hand side, nonlinear-iteration residual and the integration;
//!   its host, the GPU step and `sync`, is [`super::gpu_euler`] (CPU twins
//!   [`FrameModel::euler_system`] and the CPU step).
//!
//! Every frame type, both blendings (dual quaternions for rigid frames), both
//! strain measures and every law (Hooke, volume, neo-Hookean, Mooney-Rivlin,
//! plus the extra volume term) run on the GPU, with or without the geometric
//! stiffness, and enhanced strain with corotational Hooke. Not on the GPU, with a clear error:
//! enhanced strain on the Green-Lagrange measure (hyperelastic large deformation), dual-quaternion models with
//! more than 8 influences per sample (or per point load). Point loads of
//! dual-quaternion models, whose `Jᵀf` depends on the state, are evaluated
//! each step by `dq_map.wgsl::dq_loads`. The external force is re-uploaded
//! when the number of point loads changes (edit loads by adding them).
//!
//! A step ([`FrameModel::step`] on a GPU model) is one submission before the
//! solve (mapping, forces, `K v`, rigid mass/preconditioner, right-hand side)
//! then the shared GPU PCG ([`crate::solve::GpuPcg`], scalars on the GPU, the
//! host reads its residual every 8 iterations), then one submission for the
//! integration and the skinning of attached meshes. The state stays on the
//! GPU: call [`FrameModel::sync`] to read it back. `newton_steps > 1` re-
//! linearises that many times in all (a fixed count: the CPU also stops
//! early on a small residual); for affine / quadratic frames with the line
//! search, as position-space Newton with each direction searched on the
//! device ([`super::gpu_linesearch`]), otherwise at `q0 + h v` with full
//! steps. Other differences from the CPU
//! step: the block-Jacobi preconditioner uses the rest-state stiffness blocks
//! (constant) with the current mass blocks, and the per-sample polar rotations
//! keep their trial-state warm start.

use super::model::FrameModel;
use super::{Blending, FrameType};
use crate::error::{Error, Result};
use crate::gpu::buffer::{read, storage, storage_zeroed, uniform, write};
use crate::gpu::kernel::{bind, bind_at, dispatch, grid_1d, KernelSource};
use crate::gpu::Gpu;
use crate::material::StrainMeasure;
use glam::{DMat3, DVec3};
use std::sync::Arc;

/// `shaders/frames/point_force.wgsl`.
pub const POINT_FORCE: KernelSource = crate::kernel_source!("frames", "point_force");
/// `shaders/frames/point_kv.wgsl`.
pub const POINT_KV: KernelSource = crate::kernel_source!("frames", "point_kv");
/// `shaders/frames/gather.wgsl`.
pub const GATHER: KernelSource = crate::kernel_source!("frames", "gather");
/// `shaders/frames/frame_ops.wgsl`.
pub const FRAME_OPS: KernelSource = crate::kernel_source!("frames", "frame_ops");
/// `shaders/frames/dq_map.wgsl`.
pub const DQ_MAP: KernelSource = crate::kernel_source!("frames", "dq_map");
/// `shaders/frames/euler.wgsl`.
pub const EULER: KernelSource = crate::kernel_source!("frames", "euler");

/// Largest influence count per sample of the GPU dual-quaternion mapping.
pub const DQ_MAX_INFLUENCES: usize = 8;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct OpsParams {
    pub(super) nf: u32,
    pub(super) nd: u32,
    pub(super) na: u32,
    pub(super) rigid: u32,
    pub(super) cm: f32,
    pub(super) ck: f32,
    pub(super) pad0: u32,
    pub(super) pad1: u32,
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
    dq: u32,
    /// 1: enhanced strain (the kernels stop at ε / δε, see `enhanced.wgsl`).
    eas: u32,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct GatherParams {
    pub(super) nf: u32,
    pub(super) nd: u32,
    pub(super) pad0: u32,
    pub(super) pad1: u32,
}

#[repr(C)]
#[derive(Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct EulerParams {
    pub(super) nf: u32,
    pub(super) nd: u32,
    pub(super) na: u32,
    pub(super) kind: u32,
    pub(super) h: f32,
    pub(super) alpha: f32,
    pub(super) beta: f32,
    pub(super) cm: f32,
    pub(super) ck: f32,
    /// 1: rotating update of affine/quadratic frames (`FrameParams::rotating_update`).
    pub(super) rotating: u32,
    pub(super) pad1: u32,
    pub(super) pad2: u32,
}

pub(super) type Pass = (Arc<wgpu::ComputePipeline>, wgpu::BindGroup);

/// Per-step point-load passes of a dual-quaternion model.
pub(super) struct DqLoads {
    pub(super) n: usize,
    pub(super) jt_f: Pass,
    pub(super) gather: Pass,
}

/// Constant buffers of the dual-quaternion mapping reused by the load passes.
pub(super) struct DqShared {
    pub(super) frame_rest: wgpu::Buffer,
}

/// Device buffers and bind groups of one model.
pub struct GpuFrames {
    pub gpu: Arc<Gpu>,
    pub(super) n: usize,
    pub(super) nf: usize,
    /// A-form values per frame (`3d`).
    pub(super) nd: usize,
    pub(super) ndof: usize,
    pub(super) kind: u32,
    pub(crate) frames: wgpu::Buffer,
    pub(crate) tq: wgpu::Buffer,
    pub(super) vel: wgpu::Buffer,
    pub(super) da: wgpu::Buffer,
    pub(super) energy: wgpu::Buffer,
    pub(super) pstate: wgpu::Buffer,
    pub(super) out: wgpu::Buffer,
    /// Elastic force then `K v` of the step's start (gathered), `nf·nd` each.
    pub(super) fk: wgpu::Buffer,
    /// External force: A-form gravity/loads, then (dual quaternions) the
    /// DOF-form point-load force of the current state, `nf·nd` each.
    pub(super) fx: wgpu::Buffer,
    /// Dual quaternions: DOF-form point-load force of the current state.
    pub(super) fload: wgpu::Buffer,
    pub(super) dq_loads: Option<DqLoads>,
    /// Buffers the load passes bind (dual quaternions).
    pub(super) dq_shared: Option<DqShared>,
    pub(super) mass: wgpu::Buffer,
    pub(super) dq_pass: Option<Pass>,
    pub(super) force: Pass,
    pub(super) kv: Pass,
    /// Enhanced-strain passes (`FrameParams::enhanced_strain`).
    pub(super) eas: Option<super::gpu_enhanced::GpuEnhanced>,
    pub(super) gather: Pass,
    pub(super) lift: Pass,
    pub(super) lift_vel: Pass,
    /// Nonlinear iterations: trial velocity, start-of-step state and passes.
    pub(super) vtrial: wgpu::Buffer,
    pub(super) frames0: wgpu::Buffer,
    pub(super) tq0: wgpu::Buffer,
    pub(super) lift_trial: Pass,
    pub(super) residual: Pass,
    pub(super) accumulate: Pass,
    pub(super) trial: Pass,
    pub(super) combine: Pass,
    pub(super) precondition: Option<Pass>,
    pub(super) rhs: Pass,
    pub(super) integrate: Pass,
    pub(super) euler_params: wgpu::Buffer,
    /// Last uploaded Euler coefficients (re-uploaded when dt or damping change).
    pub(super) euler_last: Option<EulerParams>,
    /// Number of point loads in the uploaded external force.
    pub(super) loads_uploaded: Option<usize>,
    /// Rest-state block-Jacobi blocks of `K_s` (GPU preconditioner).
    pub(crate) rest_blocks: Vec<Vec<f64>>,
    pub(crate) solver: crate::solve::GpuPcg,
    pub(super) ops_params: wgpu::Buffer,
    pub(super) ops_template: OpsParams,
    /// The step's penalty terms (built at the first contact; targets: the
    /// force pass at the start velocity, then at the trial velocity).
    pub(super) contact: Option<crate::solve::GpuContact>,
    /// Position-space Newton's line search (affine / quadratic frames).
    pub(super) ls: Option<super::gpu_linesearch::GpuLineSearch>,
}

impl crate::solve::GpuOperator for GpuFrames {
    fn dim(&self) -> u32 {
        self.solver.dim()
    }
    /// Always maps the solver's `apply_input` to `apply_output` (bound once).
    fn encode_apply(&self, enc: &mut wgpu::CommandEncoder, _x: &wgpu::Buffer, _y: &wgpu::Buffer) {
        self.encode_product(enc, &self.lift);
        let nf = self.nf as u32;
        dispatch(
            enc,
            &self.combine.0,
            &[&self.combine.1],
            grid_1d(nf, 64),
            None,
        );
    }
}

/// Whether the GPU path supports these parameters.
pub fn supported(m: &FrameModel) -> Result<()> {
    let p = &m.params;
    if m.enhanced.is_some()
        && (p.strain != crate::material::StrainMeasure::Corotational
            || p.law != crate::material::Law::Hooke)
    {
        return Err(Error::Model(
            "enhanced strain on the GPU is corotational Hooke only; Green-Lagrange or hyperelastic laws with enhanced_strain run with backend = \"cpu\"".into(),
        ));
    }
    if p.blending == Blending::DualQuaternion && m.samples.max_influences > DQ_MAX_INFLUENCES {
        return Err(Error::Model(format!(
            "the GPU dual-quaternion mapping takes at most {DQ_MAX_INFLUENCES} influences per sample, the model has {}; use the CPU or linear blending",
            m.samples.max_influences
        )));
    }
    Ok(())
}

/// The rest A-form as the device holds it (f32) and each sample's
/// `F̄ − I`, `F̄ = Σ_j Ā_j G_j` summed in f64 from it (column-major; zero for
/// dual quaternions, whose kernel maps `F` itself): `point_force.wgsl` sums
/// `H = F − I = (F̄ − I) + Σ_j (A_j − Ā_j) G_j`, so f32 rounds the
/// displacement's terms only, and takes the strain from `H`.
fn rest_mapping(m: &FrameModel, k: usize, nd: usize) -> (Vec<f32>, Vec<f32>) {
    let rest: Vec<f32> = m.build_rest_a().iter().map(|v| *v as f32).collect();
    let d = nd / 3;
    let n = m.samples.samples.len();
    let mut fbar = vec![0f32; 9 * n.max(1)];
    for (s, smp) in m.samples.samples.iter().enumerate() {
        let mut f = [0f64; 9];
        if m.params.blending == Blending::DualQuaternion || m.g.is_empty() {
            f = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        } else {
            for (j, &(fr, _, _)) in smp.influences.iter().enumerate().take(k) {
                let g = &m.g[s][j];
                for col in 0..3 {
                    for r in 0..3 {
                        for c in 0..d {
                            f[col * 3 + r] +=
                                rest[fr as usize * nd + r * d + c] as f64 * g[c * 3 + col];
                        }
                    }
                }
            }
        }
        for (k, (dst, v)) in fbar[9 * s..9 * s + 9].iter_mut().zip(f).enumerate() {
            *dst = (v - if k % 4 == 0 { 1.0 } else { 0.0 }) as f32;
        }
    }
    (rest, fbar)
}

pub(super) fn v4(v: DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

impl GpuFrames {
    /// Uploads the model's constant per-sample data.
    pub fn new(gpu: Arc<Gpu>, m: &FrameModel) -> Result<Self> {
        supported(m)?;
        let dq = m.params.blending == Blending::DualQuaternion;
        let d = m.state.d();
        let nd = 3 * d;
        let k = m.samples.max_influences.max(1);
        let n = m.samples.samples.len();
        let nf = m.state.len();
        let ndof = m.params.frame_type.dofs();
        let kind = match (m.params.frame_type, dq) {
            (FrameType::Rigid, true) => 2u32,
            (FrameType::Rigid, false) => 1,
            _ => 0,
        };
        let mut slots = vec![u32::MAX; n * k];
        let mut gmat = vec![0f32; if dq { 0 } else { n * k * nd }];
        let mut wgrad = vec![[0f32; 4]; if dq { n * k } else { 0 }];
        let mut mat = vec![[0f32; 4]; 2 * n];
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nf];
        for (s, smp) in m.samples.samples.iter().enumerate() {
            let c = crate::material::law::coefficients(m.params.law, &smp.law);
            mat[2 * s] = [smp.volume as f32, c[0] as f32, c[1] as f32, 0.0];
            mat[2 * s + 1] = [c[2] as f32, c[3] as f32, c[4] as f32, 0.0];
            for (j, &(fr, w, gr)) in smp.influences.iter().enumerate() {
                slots[s * k + j] = fr;
                lists[fr as usize].push((s * k + j) as u32);
                if dq {
                    wgrad[s * k + j] = [w as f32, gr.x as f32, gr.y as f32, gr.z as f32];
                } else {
                    for (c, v) in m.g[s][j].iter().enumerate() {
                        gmat[(s * k + j) * nd + c] = *v as f32;
                    }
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
            dq: dq as u32,
            eas: m.enhanced.is_some() as u32,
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
        let tq = storage_zeroed(&gpu, "frames t q", nf * 32);
        let vel = storage_zeroed(&gpu, "frames velocity", nf * ndof * 4);
        let da = storage_zeroed(&gpu, "frames dA", nf * nd * 4);
        let mat_b = storage(&gpu, "sample material", &mat);
        let slots_b = storage(&gpu, "sample slots", &slots);
        // Linear: the blend matrices G; DQ: dF/dq written by dq_map each pass.
        let gmat_b = if dq {
            storage_zeroed(&gpu, "sample dF/dq", n * k * 54 * 4)
        } else {
            storage(&gpu, "sample G", &gmat)
        };
        let rot: Vec<[f32; 4]> = m
            .rot
            .iter()
            .map(|q| [q.x as f32, q.y as f32, q.z as f32, q.w as f32])
            .collect();
        let rot_b = storage(&gpu, "sample rotation", &rot);
        let pstate = storage_zeroed(&gpu, "sample state", n * 27 * 4);
        let contrib = storage_zeroed(&gpu, "slot contributions", n * k * nd * 4);
        let energy = storage_zeroed(&gpu, "sample energy", n * 4);
        let eas_eps = storage_zeroed(
            &gpu,
            "sample enhanced-strain input",
            if m.enhanced.is_some() { n * 36 } else { 16 },
        );
        let offsets_b = storage(&gpu, "gather offsets", &offsets);
        let list_b = storage(&gpu, "gather list", &list);
        let out = storage_zeroed(&gpu, "frame forces", nf * nd * 4);
        let fk = storage_zeroed(&gpu, "frame elastic forces and K v", 2 * nf * nd * 4);
        let fx = storage_zeroed(&gpu, "frame external forces", 2 * nf * nd * 4);
        let vtrial = storage_zeroed(&gpu, "frames trial velocity", nf * ndof * 4);
        let frames0 = storage_zeroed(&gpu, "frames A at step start", nf * nd * 4);
        let tq0 = storage_zeroed(&gpu, "frames t q at step start", nf * 32);
        let fload = storage_zeroed(&gpu, "frame dq load forces", nf * nd * 4);
        let mut dq_shared = None;
        let mk = |src: &KernelSource, entry: &str, list: &[(u32, &wgpu::Buffer)]| -> Result<Pass> {
            let p = gpu.pipeline(src, entry)?;
            let bg = bind_at(&gpu, &p, 0, list);
            Ok((p, bg))
        };
        let dq_pass = if dq {
            let dqp = uniform(
                &gpu,
                "dq params",
                &GatherParams {
                    nf: n as u32,
                    nd: k as u32,
                    pad0: 0,
                    pad1: 0,
                },
            );
            let frest: Vec<[f32; 4]> = m.state.rest.iter().map(|p| v4(*p, 0.0)).collect();
            let xs: Vec<[f32; 4]> = m.samples.samples.iter().map(|s| v4(s.x, 0.0)).collect();
            let frest_b = storage(&gpu, "dq frame rest", &frest);
            let xs_b = storage(&gpu, "dq sample x", &xs);
            let wg_b = storage(&gpu, "dq weights", &wgrad);
            let p = gpu.pipeline(&DQ_MAP, "dq_map")?;
            let bg = bind(
                &gpu,
                &p,
                0,
                &[
                    &dqp, &tq, &frest_b, &xs_b, &slots_b, &wg_b, &pstate, &gmat_b,
                ],
            );
            dq_shared = Some(DqShared {
                frame_rest: frest_b,
            });
            Some((p, bg))
        } else {
            None
        };
        let force = {
            let (frest, fbar) = rest_mapping(m, k, nd);
            let frest_b = storage(&gpu, "frames rest A", &frest);
            let fbar_b = storage(&gpu, "sample rest F", &fbar);
            let p = gpu.pipeline(&POINT_FORCE, "forces")?;
            let bg = bind(
                &gpu,
                &p,
                0,
                &[
                    &params, &frames, &mat_b, &slots_b, &gmat_b, &rot_b, &pstate, &contrib,
                    &energy, &eas_eps, &frest_b, &fbar_b,
                ],
            );
            (p, bg)
        };
        let kv = {
            let p = gpu.pipeline(&POINT_KV, "kv")?;
            let bg = bind(
                &gpu,
                &p,
                0,
                &[
                    &params, &da, &mat_b, &slots_b, &gmat_b, &pstate, &contrib, &eas_eps,
                ],
            );
            (p, bg)
        };
        let eas = match &m.enhanced {
            Some(en) => Some(super::gpu_enhanced::GpuEnhanced::new(
                &gpu,
                en,
                n,
                k,
                d,
                super::gpu_enhanced::Shared {
                    mat: &mat_b,
                    slots: &slots_b,
                    gmat: &gmat_b,
                    pstate: &pstate,
                    eps: &eas_eps,
                    contrib: &contrib,
                    energy: &energy,
                },
            )?),
            None => None,
        };
        let gather = {
            let p = gpu.pipeline(&GATHER, "gather")?;
            let bg = bind(
                &gpu,
                &p,
                0,
                &[&gparams, &offsets_b, &list_b, &contrib, &out],
            );
            (p, bg)
        };
        let solver = crate::solve::GpuPcg::new(&gpu, (nf * ndof) as u32, ndof as u32)?;
        let ops_template = OpsParams {
            nf: nf as u32,
            nd: ndof as u32,
            na: nd as u32,
            rigid: kind,
            cm: 1.0,
            ck: 0.0,
            pad0: 0,
            pad1: 0,
        };
        let ops_params = uniform(&gpu, "frame ops params", &ops_template);
        let fixed: Vec<u32> = m.fixed.iter().map(|&f| f as u32).collect();
        let fixed_b = storage(&gpu, "frame fixed", &fixed);
        let mass = storage_zeroed(&gpu, "frame mass blocks", nf * ndof * ndof * 4);
        let lift = mk(
            &FRAME_OPS,
            "lift",
            &[
                (0, &ops_params),
                (1, solver.apply_input()),
                (2, &frames),
                (3, &fixed_b),
                (4, &da),
            ],
        )?;
        let lift_vel = mk(
            &FRAME_OPS,
            "lift",
            &[
                (0, &ops_params),
                (1, &vel),
                (2, &frames),
                (3, &fixed_b),
                (4, &da),
            ],
        )?;
        let combine = mk(
            &FRAME_OPS,
            "combine",
            &[
                (0, &ops_params),
                (1, solver.apply_input()),
                (2, &frames),
                (3, &fixed_b),
                (5, &out),
                (6, &mass),
                (7, solver.apply_output()),
            ],
        )?;
        let ep = EulerParams {
            nf: nf as u32,
            nd: ndof as u32,
            na: nd as u32,
            kind,
            h: 0.0,
            alpha: 0.0,
            beta: 0.0,
            cm: 1.0,
            ck: 0.0,
            rotating: 0,
            pad1: 0,
            pad2: 0,
        };
        let euler_params = uniform(&gpu, "frame euler params", &ep);
        let rest_blocks = m.stiffness_blocks();
        let precondition = if kind != 0 {
            let mut rm = Vec::with_capacity(4 * nf);
            for i in 0..nf {
                let s = m.mass.first[i];
                rm.push([m.mass.mass[i] as f32, s.x as f32, s.y as f32, s.z as f32]);
                let ii = m.mass.inertia[i];
                for r in 0..3 {
                    rm.push(v4(ii.row(r), 0.0));
                }
            }
            let rm_b = storage(&gpu, "rigid mass", &rm);
            let kr: Vec<f32> = rest_blocks.iter().flatten().map(|v| *v as f32).collect();
            let kr_b = storage(&gpu, "rest stiffness blocks", &kr);
            Some(mk(
                &EULER,
                "precondition",
                &[
                    (0, &euler_params),
                    (1, &frames),
                    (4, &fixed_b),
                    (8, &mass),
                    (10, &rm_b),
                    (11, &kr_b),
                    (12, solver.preconditioner()),
                ],
            )?)
        } else {
            None
        };
        let rhs = mk(
            &EULER,
            "rhs",
            &[
                (0, &euler_params),
                (1, &frames),
                (3, &vel),
                (4, &fixed_b),
                (5, &fk),
                (6, &fx),
                (8, &mass),
                (9, solver.rhs()),
            ],
        )?;
        let residual = mk(
            &EULER,
            "residual",
            &[
                (0, &euler_params),
                (1, &frames),
                (3, &vel),
                (4, &fixed_b),
                (5, &fk),
                (6, &fx),
                (7, &vtrial),
                (8, &mass),
                (9, solver.rhs()),
            ],
        )?;
        let accumulate = mk(
            &EULER,
            "accumulate",
            &[
                (0, &euler_params),
                (4, &fixed_b),
                (7, &vtrial),
                (13, solver.solution()),
            ],
        )?;
        let trial = mk(
            &EULER,
            "trial",
            &[
                (0, &euler_params),
                (1, &frames),
                (2, &tq),
                (4, &fixed_b),
                (7, &vtrial),
                (14, &frames0),
                (15, &tq0),
            ],
        )?;
        let lift_trial = mk(
            &FRAME_OPS,
            "lift",
            &[
                (0, &ops_params),
                (1, &vtrial),
                (2, &frames),
                (3, &fixed_b),
                (4, &da),
            ],
        )?;
        let integrate = mk(
            &EULER,
            "integrate",
            &[
                (0, &euler_params),
                (1, &frames),
                (2, &tq),
                (3, &vel),
                (4, &fixed_b),
                (13, solver.solution()),
            ],
        )?;
        let ls = if kind == 0 {
            Some(super::gpu_linesearch::GpuLineSearch::new(
                &gpu,
                nf,
                nd,
                super::gpu_linesearch::LsBuffers {
                    euler_params: &euler_params,
                    frames: &frames,
                    vel: &vel,
                    fixed: &fixed_b,
                    fx: &fx,
                    vtrial: &vtrial,
                    mass: &mass,
                    dv: solver.solution(),
                    frames0: &frames0,
                    energy: &energy,
                },
            )?)
        } else {
            None
        };
        Ok(GpuFrames {
            ls,
            gpu,
            n,
            nf,
            nd,
            ndof,
            kind,
            frames,
            tq,
            vel,
            da,
            energy,
            pstate,
            out,
            fk,
            fx,
            fload,
            vtrial,
            frames0,
            tq0,
            lift_trial,
            residual,
            accumulate,
            trial,
            dq_loads: None,
            dq_shared,
            mass,
            dq_pass,
            force,
            kv,
            eas,
            gather,
            lift,
            lift_vel,
            combine,
            precondition,
            rhs,
            integrate,
            euler_params,
            euler_last: None,
            loads_uploaded: None,
            rest_blocks,
            solver,
            ops_params,
            ops_template,
            contact: None,
        })
    }

    pub(super) fn pass(enc: &mut wgpu::CommandEncoder, p: &Pass, items: usize) {
        dispatch(enc, &p.0, &[&p.1], grid_1d(items as u32, 64), None);
    }

    /// Records mapping + forces + gather (A-form forces in `out`, DOF-form in
    /// the first 6 of 12 for dual quaternions).
    pub(super) fn encode_forces(&self, enc: &mut wgpu::CommandEncoder) {
        if let Some(p) = &self.dq_pass {
            Self::pass(enc, p, self.n);
        }
        Self::pass(enc, &self.force, self.n);
        if let Some(e) = &self.eas {
            e.encode_force(enc);
        }
        Self::pass(enc, &self.gather, self.nf * self.nd);
    }

    /// Records kv (+ enhanced strain) + gather into `out`, for the direction in `da`.
    fn encode_kv(&self, enc: &mut wgpu::CommandEncoder) {
        Self::pass(enc, &self.kv, self.n);
        if let Some(e) = &self.eas {
            e.encode_kv(enc);
        }
        Self::pass(enc, &self.gather, self.nf * self.nd);
    }

    /// Records `lift` (with the given bind group) + kv + gather into `out`.
    pub(super) fn encode_product(&self, enc: &mut wgpu::CommandEncoder, lift: &Pass) {
        Self::pass(enc, lift, self.nf);
        self.encode_kv(enc);
    }

    /// Uploads frame transforms (A-form; rigid: also `t`, quaternion) and velocities.
    pub(crate) fn upload_state(&self, m: &FrameModel) {
        let a32: Vec<f32> = m.state.a.iter().map(|v| *v as f32).collect();
        write(&self.gpu, &self.frames, &a32);
        let mut tq = Vec::with_capacity(2 * self.nf);
        for i in 0..self.nf {
            let q = m.state.rot[i];
            tq.push(v4(m.state.t[i], 0.0));
            tq.push([q.x as f32, q.y as f32, q.z as f32, q.w as f32]);
        }
        write(&self.gpu, &self.tq, &tq);
        let v32: Vec<f32> = m.velocity.iter().map(|v| *v as f32).collect();
        write(&self.gpu, &self.vel, &v32);
    }

    /// Elastic forces (A-form per frame `3d`; DOF-form in the first 6 of 12
    /// for dual quaternions) and energy at the uploaded state.
    pub fn forces(&self) -> Result<(Vec<f32>, f64)> {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.encode_forces(&mut enc);
        self.gpu.queue.submit([enc.finish()]);
        let out = read::<f32>(&self.gpu, &self.out, self.nf * self.nd)?;
        Ok((out, self.energy()?))
    }

    /// Sum of the per-sample energies of the last force pass.
    pub(super) fn energy(&self) -> Result<f64> {
        let e = read::<f32>(&self.gpu, &self.energy, self.n)?;
        Ok(e.iter().map(|v| *v as f64).sum())
    }

    /// Stiffness product for a direction `da` in the kernels' form (A-form;
    /// dual quaternions: DOFs in the first 6 of 12), at the last force pass.
    pub fn kv(&self, da: &[f64]) -> Result<Vec<f32>> {
        let d32: Vec<f32> = da.iter().map(|v| *v as f32).collect();
        write(&self.gpu, &self.da, &d32);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.encode_kv(&mut enc);
        self.gpu.queue.submit([enc.finish()]);
        read::<f32>(&self.gpu, &self.out, self.nf * self.nd)
    }

    /// Deformation gradients of the last force pass.
    pub fn deformation_gradients(&self) -> Result<Vec<DMat3>> {
        let p = read::<f32>(&self.gpu, &self.pstate, self.n * 27)?;
        Ok((0..self.n)
            .map(|s| {
                let c: [f64; 9] = std::array::from_fn(|k| p[s * 27 + k] as f64);
                DMat3::from_cols_array(&c)
            })
            .collect())
    }
}

impl FrameModel {
    pub(super) fn gpu_ref(&self) -> Result<&GpuFrames> {
        self.gpu
            .as_ref()
            .ok_or_else(|| Error::Model("model was built without a GPU".into()))
    }

    /// Uploads the host state unless the GPU's is newer (steps since the
    /// last [`Self::sync`]).
    pub(crate) fn push_state(&mut self) -> Result<()> {
        if !self.gpu_ahead {
            self.gpu_ref()?.upload_state(self);
        }
        Ok(())
    }

    fn project_all(&self, fa: &[f32]) -> Vec<f64> {
        let nd = self.params.frame_type.dofs();
        let na = 3 * self.state.d();
        let dq = self.params.blending == Blending::DualQuaternion;
        let mut out = vec![0.0; self.ndof()];
        let mut buf = vec![0.0; na];
        for i in 0..self.state.len() {
            if dq {
                for c in 0..nd {
                    out[i * nd + c] = fa[i * na + c] as f64;
                }
                continue;
            }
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
        let dq = self.params.blending == Blending::DualQuaternion;
        let mut out = vec![0.0; self.state.len() * na];
        for i in 0..self.state.len() {
            if dq {
                out[i * na..i * na + nd].copy_from_slice(&v[i * nd..(i + 1) * nd]);
                continue;
            }
            self.state
                .lift(i, &v[i * nd..(i + 1) * nd], &mut out[i * na..(i + 1) * na]);
        }
        out
    }

    /// Elastic forces and energy computed on the GPU at the current state
    /// (after GPU steps it is first read back by [`Self::sync`], so the host
    /// projection of rigid forces uses the same rotations); error on
    /// `Exec::Cpu`.
    pub fn forces_gpu(&mut self) -> Result<(Vec<f64>, f64)> {
        self.sync()?;
        self.push_state()?;
        let (fa, e) = self.gpu_ref()?.forces()?;
        Ok((self.project_all(&fa), e))
    }

    /// `K v` on the GPU at the state of the last [`Self::forces_gpu`].
    pub fn stiffness_product_gpu(&self, v: &[f64]) -> Result<Vec<f64>> {
        let out = self.gpu_ref()?.kv(&self.lift_flat(v))?;
        Ok(self.project_all(&out))
    }

    /// Deformation gradient of every sample at the last GPU force pass.
    pub fn deformation_gradients_gpu(&self) -> Result<Vec<DMat3>> {
        self.gpu_ref()?.deformation_gradients()
    }
}
