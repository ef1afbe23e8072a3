//! Host of `shaders/frames/euler.wgsl`: the implicit Euler step of a GPU
//! frame model (eq. 5.5) with the state kept on the device, its nonlinear
//! iterations, the point loads of dual-quaternion models
//! (`dq_map.wgsl::dq_loads`), and [`FrameModel::sync`]. CPU twins:
//! [`FrameModel::euler_system`] and the CPU branch of [`FrameModel::step`].

use super::gpu::{
    v4, DqLoads, EulerParams, GatherParams, GpuFrames, OpsParams, Pass, DQ_MAP, DQ_MAX_INFLUENCES,
    GATHER,
};
use super::model::{FrameModel, StepReport};
use super::{Blending, FrameType};
use crate::error::{Error, Result};
use crate::gpu::buffer::{read, storage, storage_zeroed, uniform, write};
use crate::gpu::kernel::{bind, bind_at};
use glam::{DQuat, DVec3};

impl FrameModel {
    /// A-form external force (gravity `∫ρ w g y*ᵀ` and point loads `w f y*ᵀ`,
    /// eq. 5.21): constant for linear blending, and the gravity of rigid
    /// frames for dual quaternions (same lumped mass as on the CPU).
    fn external_a(&self) -> Result<Vec<f32>> {
        let d = self.state.d();
        let na = 3 * d;
        let g = DVec3::from_array(self.params.gravity);
        let mut out = vec![0.0f64; self.state.len() * na];
        for i in 0..self.state.len() {
            let a = &mut out[i * na..(i + 1) * na];
            for r in 0..3 {
                if self.params.frame_type == FrameType::Rigid {
                    a[r * 4] = self.mass.mass[i] * g[r];
                    for k in 0..3 {
                        a[r * 4 + 1 + k] = g[r] * self.mass.first[i][k];
                    }
                } else {
                    for c in 0..d {
                        a[r * d + c] = g[r] * self.mass.moments[i][c * d];
                    }
                }
            }
        }
        if self.params.blending == Blending::DualQuaternion {
            // Their loads go through `dq_loads` at the current state.
            return Ok(out.iter().map(|v| *v as f32).collect());
        }
        for l in &self.loads {
            let blocks = super::mapping::point_force_a(&self.state, l.x, &l.influences, l.force);
            for (b, &(fr, _)) in blocks.iter().zip(&l.influences) {
                for c in 0..na {
                    out[fr as usize * na + c] += b[c];
                }
            }
        }
        Ok(out.iter().map(|v| *v as f32).collect())
    }

    /// Builds the point-load passes of a dual-quaternion model (after loads
    /// were added): `Jᵀf` per load slot, gathered per frame into `fload`.
    fn dq_load_passes(&self) -> Result<DqLoads> {
        let g = self.gpu_ref()?;
        let shared = g
            .dq_shared
            .as_ref()
            .ok_or_else(|| Error::Model("not a dual-quaternion model".into()))?;
        let nl = self.loads.len();
        let kl = self
            .loads
            .iter()
            .map(|l| l.influences.len())
            .max()
            .unwrap_or(1)
            .max(1);
        if kl > DQ_MAX_INFLUENCES {
            return Err(Error::Model(format!(
                "a point load has {kl} influences, the GPU dual-quaternion path takes at most {DQ_MAX_INFLUENCES}"
            )));
        }
        let mut slots = vec![u32::MAX; nl * kl];
        let mut wgrad = vec![[0f32; 4]; nl * kl];
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); g.nf];
        for (l, ld) in self.loads.iter().enumerate() {
            for (j, &(fr, w)) in ld.influences.iter().enumerate() {
                slots[l * kl + j] = fr;
                wgrad[l * kl + j] = [w as f32, 0.0, 0.0, 0.0];
                lists[fr as usize].push((l * kl + j) as u32);
            }
        }
        let mut offsets = vec![0u32; g.nf + 1];
        for f in 0..g.nf {
            offsets[f + 1] = offsets[f] + lists[f].len() as u32;
        }
        let list: Vec<u32> = lists.concat();
        let gpu = &g.gpu;
        let lx: Vec<[f32; 4]> = self.loads.iter().map(|l| v4(l.x, 0.0)).collect();
        let lf: Vec<[f32; 4]> = self.loads.iter().map(|l| v4(l.force, 0.0)).collect();
        let prm = uniform(
            gpu,
            "dq load params",
            &GatherParams {
                nf: nl as u32,
                nd: kl as u32,
                pad0: 0,
                pad1: 0,
            },
        );
        let slots_b = storage(gpu, "dq load slots", &slots);
        let wg_b = storage(gpu, "dq load weights", &wgrad);
        let lx_b = storage(gpu, "dq load x", &lx);
        let lf_b = storage(gpu, "dq load force", &lf);
        let contrib = storage_zeroed(gpu, "dq load contributions", nl * kl * g.nd * 4);
        let p = gpu.pipeline(&DQ_MAP, "dq_loads")?;
        let bg = bind_at(
            gpu,
            &p,
            0,
            &[
                (0, &prm),
                (1, &g.tq),
                (2, &shared.frame_rest),
                (4, &slots_b),
                (5, &wg_b),
                (8, &lx_b),
                (9, &lf_b),
                (10, &contrib),
            ],
        );
        let gprm = uniform(
            gpu,
            "dq load gather params",
            &GatherParams {
                nf: g.nf as u32,
                nd: g.nd as u32,
                pad0: 0,
                pad1: 0,
            },
        );
        let off_b = storage(gpu, "dq load offsets", &offsets);
        let list_b = storage(gpu, "dq load list", &list);
        let gp = gpu.pipeline(&GATHER, "gather")?;
        let gbg = bind(gpu, &gp, 0, &[&gprm, &off_b, &list_b, &contrib, &g.fload]);
        Ok(DqLoads {
            n: nl,
            jt_f: (p, bg),
            gather: (gp, gbg),
        })
    }

    /// Host-side inputs of a GPU step that change rarely: the Euler
    /// coefficients, the affine/quadratic mass and preconditioner (constant
    /// blocks), and the external force (when loads were added).
    fn refresh_gpu_constants(&mut self) -> Result<(f64, f64)> {
        let h = self.params.dt;
        let (a, b) = (self.params.rayleigh_mass, self.params.rayleigh_stiffness);
        if !(h > 0.0 && h.is_finite()) || a < 0.0 || b < 0.0 {
            return Err(Error::Model(
                "euler: dt must be > 0 and Rayleigh coefficients >= 0".into(),
            ));
        }
        let (cm, ck) = (1.0 + h * a, h * b + h * h);
        let fext_now = if self.gpu_ref()?.loads_uploaded != Some(self.loads.len()) {
            Some(self.external_a()?)
        } else {
            None
        };
        let nd = self.params.frame_type.dofs();
        let mb = if self.params.frame_type != FrameType::Rigid {
            Some(self.mass_blocks())
        } else {
            None
        };
        let fixed = self.fixed.clone();
        let nloads = self.loads.len();
        let dq_loads =
            if fext_now.is_some() && self.params.blending == Blending::DualQuaternion && nloads > 0
            {
                Some(self.dq_load_passes()?)
            } else {
                None
            };
        let g = self.gpu.as_mut().expect("checked");
        if let Some(mut f) = fext_now {
            // The second half (DQ point loads) is filled per step when used.
            f.resize(2 * g.nf * g.nd, 0.0);
            write(&g.gpu, &g.fx, &f);
            g.loads_uploaded = Some(nloads);
            g.dq_loads = dq_loads;
        }
        let ep = EulerParams {
            nf: g.nf as u32,
            nd: g.ndof as u32,
            na: g.nd as u32,
            kind: g.kind,
            h: h as f32,
            alpha: a as f32,
            beta: b as f32,
            cm: cm as f32,
            ck: ck as f32,
            rotating: (self.params.rotating_update && g.kind == 0) as u32,
            pad1: 0,
            pad2: 0,
        };
        if let Some(ls) = g.ls.as_mut() {
            ls.set_h(&g.gpu, h as f32);
        }
        if g.euler_last != Some(ep) {
            write(&g.gpu, &g.euler_params, &[ep]);
            write(
                &g.gpu,
                &g.ops_params,
                &[OpsParams {
                    cm: cm as f32,
                    ck: ck as f32,
                    ..g.ops_template
                }],
            );
            if let Some(mb) = mb {
                let mut inv = Vec::with_capacity(g.nf * nd * nd);
                for i in 0..g.nf {
                    let blk: Vec<f64> = (0..nd * nd)
                        .map(|k| cm * mb[i][k] + ck * g.rest_blocks[i][k])
                        .collect();
                    let bi = if fixed[i] {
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
                g.solver.set_preconditioner(&inv)?;
            }
            g.euler_last = Some(ep);
        }
        Ok((cm, ck))
    }

    /// Uploads the step's contact terms ([`crate::solve::gpu_contact`]): they
    /// read the A-form state and the (start or trial) velocity and add to the
    /// gathered force and `K v` (`fk`); `ck` scales their CG product.
    fn upload_contact(&mut self, ck: f64) -> Result<()> {
        let ndof = self.params.frame_type.dofs();
        let held: Vec<bool> = self
            .fixed
            .iter()
            .flat_map(|&f| std::iter::repeat_n(f, ndof))
            .collect();
        let g = self.gpu.as_mut().expect("checked");
        if self.contact.is_empty() && g.contact.as_ref().is_none_or(|c| c.is_empty()) {
            return Ok(());
        }
        if g.kind != 0 || g.nd != g.ndof {
            return Err(Error::Model(
                "collision: frames contact needs affine or quadratic frames with linear blending"
                    .into(),
            ));
        }
        if g.contact.is_none() {
            use crate::solve::gpu_contact::{ForceTarget, Offsets};
            let at = |v: &wgpu::Buffer| ForceTarget {
                u: g.frames.clone(),
                v: v.clone(),
                out: g.fk.clone(),
            };
            let off = Offsets {
                kv: (g.nf * g.nd) as u32,
                ..Default::default()
            };
            g.contact = Some(crate::solve::GpuContact::new(
                &g.gpu,
                g.nf * g.ndof,
                vec![at(&g.vel), at(&g.vtrial)],
                off,
                g.solver.apply_input(),
                g.solver.apply_output(),
            )?);
        }
        let c = g.contact.as_mut().expect("built");
        c.upload(&self.contact, &held)?;
        c.set_coefficients(1.0, 1.0, ck);
        Ok(())
    }

    /// One implicit Euler step on the GPU (eq. 5.5): forces, `K v`, the
    /// right-hand side, the PCG and the integration all run on the device;
    /// nothing of the state is read back (see [`Self::sync`]). The report's
    /// energies are NaN: they need a readback, done by [`Self::sync`]
    /// ([`Self::elastic_energy`], [`Self::kinetic_energy`]).
    pub(crate) fn step_gpu(&mut self) -> Result<StepReport> {
        self.run_step_gpu(None)
    }

    /// Records one implicit Euler step into the application's encoder, with
    /// no submission and no readback: the step becomes part of the
    /// application's command stream, in its order. It needs a fixed CG budget
    /// (`cg_tolerance = 0`, exactly `cg_max_iterations` per solve: a converging
    /// solve reads residuals back) and no contact (detection reads the state).
    /// Host-side changes since the last step (loads, state edits, the time
    /// step) are written on the queue and reach the device with the next
    /// submission, so record steps in a row only between such changes.
    ///
    /// ```no_run
    /// # fn f(m: &mut voxframe::frames::FrameModel, gpu: &voxframe::gpu::Gpu) -> voxframe::Result<()> {
    /// let mut enc = gpu.device.create_command_encoder(&Default::default());
    /// for _ in 0..4 {
    ///     m.encode_step(&mut enc)?; // needs cg_tolerance = 0
    /// }
    /// // ... the application's own passes, reading m's buffers ...
    /// gpu.queue.submit([enc.finish()]);
    /// # Ok(()) }
    /// ```
    pub fn encode_step(&mut self, enc: &mut wgpu::CommandEncoder) -> Result<()> {
        if self.gpu.is_none() {
            return Err(Error::Model(
                "frames: encode_step records GPU work; this model runs on the CPU".into(),
            ));
        }
        if self.params.cg_tolerance != 0.0 {
            return Err(Error::Model(format!(
                "frames: a recorded step needs a fixed CG budget (cg_tolerance = 0, got {:e}): a converging solve reads its residual back",
                self.params.cg_tolerance
            )));
        }
        if self
            .gpu_ref()?
            .contact
            .as_ref()
            .is_some_and(|c| !c.is_empty())
        {
            return Err(Error::Model(
                "frames: a recorded step cannot carry contact (its detection reads the state back); use step".into(),
            ));
        }
        self.run_step_gpu(Some(enc)).map(|_| ())
    }

    /// The GPU step: submitted solve by solve (`rec = None`), or recorded
    /// whole into `rec` with fixed-budget solves.
    fn run_step_gpu(&mut self, mut rec: Option<&mut wgpu::CommandEncoder>) -> Result<StepReport> {
        let t0 = std::time::Instant::now();
        self.push_state()?;
        let (_, ck) = self.refresh_gpu_constants()?;
        self.upload_contact(ck)?;
        let g = self.gpu_ref()?;
        // Contact (CPU twin: the contact terms of `forces` and
        // `stiffness_product`): `−K V g` and `−K g (g·v)` join `fk`, `ck K g gᵀ`
        // the operator.
        let contact = g.contact.as_ref().filter(|c| !c.is_empty());
        let with = contact.map(|c| crate::solve::WithContactOp {
            inner: g,
            contact: c,
        });
        let op: &dyn crate::solve::GpuOperator = match &with {
            Some(w) => w,
            None => g,
        };
        let params = crate::solve::CgParams {
            max_iterations: self.params.cg_max_iterations,
            // f32 floor; 0 is a fixed budget (exactly cg_max_iterations).
            tolerance: match self.params.cg_tolerance {
                0.0 => 0.0,
                t => t.max(1e-5),
            },
            check_every: 8,
            require_convergence: false,
        };
        let bytes = (g.nf * g.nd * 4) as u64;
        // Forces, K v_lift (into fk), DQ loads, rigid mass + preconditioner:
        // the linearisation at the frames' current (start or trial) state.
        let linearise = |enc: &mut wgpu::CommandEncoder, lift: &Pass, trial: bool| {
            g.encode_forces(enc);
            enc.copy_buffer_to_buffer(&g.out, 0, &g.fk, 0, bytes);
            g.encode_product(enc, lift);
            enc.copy_buffer_to_buffer(&g.out, 0, &g.fk, bytes, bytes);
            if let Some(c) = contact {
                c.encode_force(enc, trial as usize);
            }
            if let Some(l) = &g.dq_loads {
                GpuFrames::pass(enc, &l.jt_f, l.n);
                GpuFrames::pass(enc, &l.gather, g.nf * g.nd);
                enc.copy_buffer_to_buffer(&g.fload, 0, &g.fx, bytes, bytes);
            }
            if let Some(p) = &g.precondition {
                GpuFrames::pass(enc, p, g.nf);
            }
        };
        let newton = self.params.newton_steps.max(1);
        let solve = |rec: &mut Option<&mut wgpu::CommandEncoder>,
                     pre: &mut dyn FnMut(&mut wgpu::CommandEncoder)|
         -> Result<crate::solve::CgResult> {
            match rec {
                None => g.solver.solve_with(op, &params, false, |e| pre(e)),
                Some(enc) => {
                    g.solver.record(enc, op, &params, false, |e| pre(e))?;
                    Ok(crate::solve::CgResult {
                        iterations: params.max_iterations,
                        residual: f64::NAN,
                        converged: false,
                    })
                }
            }
        };
        // Affine / quadratic frames with the line search: position-space
        // Newton (the CPU's `frames/newton.rs`), each solve's direction
        // searched on the device (`gpu_linesearch`).
        let ls =
            g.ls.as_ref()
                .filter(|_| newton > 1 && self.params.newton_line_search && contact.is_none());
        let mut r = solve(&mut rec, &mut |enc| {
            if newton > 1 {
                enc.copy_buffer_to_buffer(&g.frames, 0, &g.frames0, 0, bytes);
                enc.copy_buffer_to_buffer(&g.tq, 0, &g.tq0, 0, (g.nf * 32) as u64);
            }
            linearise(enc, &g.lift_vel, false);
            GpuFrames::pass(enc, &g.rhs, g.nf);
            if let Some(ls) = ls {
                ls.encode_reset(g, enc);
            }
        })?;
        // Further iterations re-linearise at q0 + h v (Newton on the backward
        // Euler residual, as the CPU's `newton_steps`; a fixed count here, the
        // CPU also stops early on a small increment).
        let mut iterations = r.iterations;
        for it in 1..newton {
            if let Some(ls) = ls {
                r = solve(&mut rec, &mut |enc| {
                    ls.encode_search(g, enc);
                    ls.encode_begin(g, enc);
                    linearise(enc, &g.lift_trial, true);
                    GpuFrames::pass(enc, &g.residual, g.nf);
                })?;
                iterations += r.iterations;
                continue;
            }
            r = solve(&mut rec, &mut |enc| {
                if it == 1 {
                    let vb = (g.nf * g.ndof * 4) as u64;
                    enc.copy_buffer_to_buffer(&g.vel, 0, &g.vtrial, 0, vb);
                }
                GpuFrames::pass(enc, &g.accumulate, g.nf);
                GpuFrames::pass(enc, &g.trial, g.nf);
                linearise(enc, &g.lift_trial, true);
                GpuFrames::pass(enc, &g.residual, g.nf);
            })?;
            iterations += r.iterations;
        }
        let mut own = None;
        let enc = match rec {
            Some(e) => e,
            None => own.insert(g.gpu.device.create_command_encoder(&Default::default())),
        };
        if let Some(ls) = ls {
            ls.encode_search(g, enc);
            ls.encode_finish(g, enc);
        } else if newton > 1 {
            // v = v_trial + dv; back to q0; integrate with a zero increment.
            GpuFrames::pass(enc, &g.accumulate, g.nf);
            enc.copy_buffer_to_buffer(&g.frames0, 0, &g.frames, 0, bytes);
            enc.copy_buffer_to_buffer(&g.tq0, 0, &g.tq, 0, (g.nf * 32) as u64);
            let vb = (g.nf * g.ndof * 4) as u64;
            enc.copy_buffer_to_buffer(&g.vtrial, 0, &g.vel, 0, vb);
            enc.clear_buffer(g.solver.solution(), 0, None);
        }
        if ls.is_none() {
            GpuFrames::pass(enc, &g.integrate, g.nf);
        }
        for (_, gs) in &self.meshes {
            if let Some(s) = gs {
                s.encode(self, enc);
            }
        }
        if let Some(e) = own {
            g.gpu.queue.submit([e.finish()]);
        }
        self.gpu_ahead = true;
        r.iterations = iterations;
        let cg = super::linalg::CgReport {
            iterations: r.iterations,
            relative_residual: r.residual,
            converged: r.converged,
            ..Default::default()
        };
        Ok(StepReport {
            cg,
            elastic_energy: f64::NAN,
            kinetic_energy: f64::NAN,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// Whether GPU steps ran since the last [`Self::sync`] (host state stale).
    pub fn gpu_state_ahead(&self) -> bool {
        self.gpu_ahead
    }

    /// Reads the GPU state (frame transforms, velocities, and the elastic
    /// energy of the last force pass) back into [`Self::state`],
    /// [`Self::velocity`] and [`Self::elastic_energy`]; a no-op on the CPU
    /// path or when nothing ran on the GPU since the last sync. After it the
    /// host state may be read or edited (it is uploaded before the next GPU
    /// pass); between GPU steps the host state is stale and edits are lost. Per-sample host diagnostics (`max_strain`,
    /// `deformation_gradients`) stay those of the last CPU force evaluation.
    pub fn sync(&mut self) -> Result<()> {
        if self.gpu.is_none() || !self.gpu_ahead {
            return Ok(());
        }
        let g = self.gpu_ref()?;
        let a = read::<f32>(&g.gpu, &g.frames, g.nf * g.nd)?;
        let v = read::<f32>(&g.gpu, &g.vel, g.nf * g.ndof)?;
        let rigid = self.params.frame_type == FrameType::Rigid;
        let tq = if rigid {
            read::<[f32; 4]>(&g.gpu, &g.tq, 2 * g.nf)?
        } else {
            Vec::new()
        };
        let e = g.energy()?;
        if v.iter().chain(&a).any(|x| !x.is_finite()) {
            return Err(Error::Model("frame velocities became non-finite".into()));
        }
        for (dst, src) in self.state.a.iter_mut().zip(&a) {
            *dst = *src as f64;
        }
        for (dst, src) in self.velocity.iter_mut().zip(&v) {
            *dst = *src as f64;
        }
        if rigid {
            for i in 0..self.state.len() {
                let (t, q) = (tq[2 * i], tq[2 * i + 1]);
                self.state.t[i] = DVec3::new(t[0] as f64, t[1] as f64, t[2] as f64);
                self.state.rot[i] =
                    DQuat::from_xyzw(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64)
                        .normalize();
            }
        }
        self.last_energy = e;
        self.gpu_ahead = false;
        Ok(())
    }
}
