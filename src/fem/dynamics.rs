//! Implicit Euler steps and static solves of a [`HexModel`], on the CPU (shared
//! f64 solvers) or the GPU (same equations, f32 kernels, scalars on the GPU).

use super::gpu::Params;
use super::model::HexModel;
use crate::error::{Error, Result};
use crate::solve::{self, CgParams, CgResult};

/// f32 floor of the GPU path: CG stops at no less than this relative residual.
/// (The static solve's Newton residual is evaluated in f64 on the host, so its
/// tolerance is the caller's.)
pub const GPU_CG_FLOOR: f64 = 1e-5;

/// Tolerance 0 is a fixed budget (exactly `max_iterations`, as SOFA's
/// benchmarks run) and stays 0.
fn gpu_cg(p: &CgParams) -> CgParams {
    CgParams {
        tolerance: if p.tolerance == 0.0 {
            0.0
        } else {
            p.tolerance.max(GPU_CG_FLOOR)
        },
        ..p.clone()
    }
}

/// The kernels' parameters of a step's first linearisation (eq. 5.5 with
/// Rayleigh damping `a M + b K`, time step `h`).
fn first_linearisation(base: Params, h: f64, a: f64, b: f64) -> Params {
    Params {
        mode: 0,
        s_f: h as f32,
        c_m: (h * a) as f32,
        c_k: (h * (b + h)) as f32,
        mc: (1.0 + h * a) as f32,
        kc: (h * (b + h)) as f32,
        load: 1.0,
        h: h as f32,
        c_d: 0.0,
        ..base
    }
}

/// Diagnostics of one dynamic step.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct HexStepReport {
    /// CG iterations summed over the step's Newton iterations.
    pub cg: CgResult,
    /// Linear solves done this step.
    pub newton_iterations: usize,
    /// Last backward-Euler residual measured, relative to the first.
    pub newton_residual: f64,
    pub seconds: f64,
}

/// Diagnostics of a static solve.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct HexStaticReport {
    pub newton_iterations: usize,
    pub cg_iterations: usize,
    /// Final `‖f‖ / ‖f_ext‖` on free DOFs (f64, also on the GPU path).
    pub residual: f64,
    pub seconds: f64,
    /// Whether the corrections came from a sparse factorisation ([`super::direct`]).
    pub direct: bool,
    /// Load increments solved (the requested `load_steps`, plus one per cut
    /// that converged later; direct path only).
    pub sub_steps: usize,
    /// Load increments halved after a stalled or diverging Newton (direct path).
    pub load_cuts: usize,
}

impl HexModel {
    /// The CG tolerance a dynamic step uses: `euler.cg.tolerance / sqrt(contrast)`,
    /// at least 1e-13 (see [`Self::step`]; the GPU floors it at [`GPU_CG_FLOOR`]).
    /// A tolerance of 0 is a fixed CG budget and stays 0.
    pub fn step_cg_tolerance(&self) -> f64 {
        let t = self.params.euler.cg.tolerance;
        if t == 0.0 {
            return 0.0;
        }
        (t / self.contrast.sqrt()).max(1e-13)
    }

    /// Records one linearised implicit Euler step into the application's
    /// encoder, with no submission and no readback (see
    /// [`crate::frames::FrameModel::encode_step`] for the rules): it needs the
    /// GPU path, a fixed CG budget (`cg.tolerance = 0`), one linearisation
    /// per step (`newton_iterations = 1`: later iterations test their
    /// residual on the host) and no contact. SofaCUDA's benchmark step is
    /// such a step.
    pub fn encode_step(&mut self, enc: &mut wgpu::CommandEncoder) -> Result<()> {
        let p = &self.params.euler;
        let why = if self.gpu.is_none() {
            Some("this model runs on the CPU".to_string())
        } else if p.cg.tolerance != 0.0 {
            Some(format!(
                "it needs a fixed CG budget (cg tolerance 0, got {:e})",
                p.cg.tolerance
            ))
        } else if p.newton_iterations > 1 {
            Some(format!(
                "it needs one linearisation per step (newton_iterations = 1, got {})",
                p.newton_iterations
            ))
        } else if !self.contact.is_empty() {
            Some("contact detection reads the state back; use step".to_string())
        } else {
            None
        };
        if let Some(w) = why {
            return Err(Error::Model(format!("hexfem: cannot record a step: {w}")));
        }
        solve::implicit::euler_check(3 * self.node_count(), &self.u, &self.v, p)?;
        let g = self.gpu.as_ref().expect("checked");
        g.set_params(&first_linearisation(
            g.base,
            p.dt,
            p.rayleigh_mass,
            p.rayleigh_stiffness,
        ));
        g.solver
            .record(enc, &g.op, &gpu_cg(&p.cg), false, |e| g.encode_linearise(e))?;
        g.encode_integrate(enc);
        Ok(())
    }

    /// One implicit Euler step (eq. 5.5) with `params.euler`, with up to
    /// `euler.newton_iterations` Newton iterations (see
    /// [`crate::solve::EulerParams`]). On the GPU the state stays on the device;
    /// the Newton test costs one small readback per extra iteration; call
    /// [`Self::sync`] to read the state back.
    pub fn step(&mut self) -> Result<HexStepReport> {
        let t0 = std::time::Instant::now();
        let mut p = self.params.euler.clone();
        // An inexact solve leaves an energy-norm error that grows like the square
        // root of the system's conditioning, which the stiffness contrast drives:
        // at contrast 1e9 a 1e-6 relative residual injected energy every step
        // (0 -> 2.3 J over 60 steps of the stability bar), 3e-11 does not. So the
        // caller's tolerance is divided by sqrt(contrast) (floored at 1e-13). The
        // GPU's f32 floor (GPU_CG_FLOOR) still applies there.
        p.cg.tolerance = self.step_cg_tolerance();
        let mut rep = HexStepReport::default();
        // The step's penalty terms go to the device once (a few kB).
        if let Some(g) = self.gpu.as_mut() {
            g.upload_contact(&self.contact, &self.fixed)?;
        }
        if let Some(g) = &self.gpu {
            solve::implicit::euler_check(3 * self.node_count(), &self.u, &self.v, &p)?;
            let (h, a, b) = (p.dt, p.rayleigh_mass, p.rayleigh_stiffness);
            let cgp = gpu_cg(&p.cg);
            // Contact (CPU twin: `WithContact` in the CPU branch): the force
            // `h (−K V g)` and `−c_k K g (g·v)` join the right-hand side, `kc K g gᵀ`
            // the operator.
            let contact = g.contact.as_ref().filter(|c| !c.is_empty());
            let with = contact.map(|c| solve::WithContactOp {
                inner: &g.op,
                contact: c,
            });
            let op: &dyn solve::GpuOperator = match &with {
                Some(w) => w,
                None => &g.op,
            };
            if let Some(c) = contact {
                c.set_coefficients(h, h * (b + h), h * (b + h));
            }
            let mut prm = first_linearisation(g.base, h, a, b);
            g.set_params(&prm);
            let r = g.solver.solve_with(op, &cgp, false, |enc| {
                g.encode_linearise(enc);
                g.encode_contact(enc);
            })?;
            let first = g.solver.last_rhs_norm().max(f64::MIN_POSITIVE);
            let mut enc = g.gpu.device.create_command_encoder(&Default::default());
            g.encode_integrate(&mut enc);
            g.gpu.queue.submit([enc.finish()]);
            rep.cg = r;
            rep.newton_iterations = 1;
            // Later iterations: rhs = −G(v) = h (f − αMv − βK̂v) − M (v − vₙ).
            prm.mode = 2;
            prm.c_k = (h * b) as f32;
            prm.c_d = 1.0;
            if let Some(c) = contact {
                c.set_coefficients(h, h * b, h * (b + h));
            }
            for _ in 1..p.newton_iterations {
                g.set_params(&prm);
                let tol = p.newton_tolerance * first;
                let mut res = 0.0;
                let r = g.solver.solve_gated(
                    op,
                    &cgp,
                    false,
                    |enc| {
                        g.encode_linearise(enc);
                        g.encode_contact(enc);
                    },
                    |bn| {
                        res = bn;
                        bn > tol
                    },
                )?;
                rep.newton_residual = res / first;
                if !rep.newton_residual.is_finite() {
                    return Err(Error::Model(
                        "euler (gpu): Newton diverged (non-finite residual)".into(),
                    ));
                }
                let Some(r) = r else { break };
                let mut enc = g.gpu.device.create_command_encoder(&Default::default());
                g.encode_integrate(&mut enc);
                g.gpu.queue.submit([enc.finish()]);
                rep.cg.iterations += r.iterations;
                rep.cg.residual = r.residual;
                rep.cg.converged &= r.converged;
                rep.newton_iterations += 1;
            }
        } else {
            let (mut u, mut v) = (std::mem::take(&mut self.u), std::mem::take(&mut self.v));
            let terms = std::mem::take(&mut self.contact);
            let r = solve::implicit_euler_step(
                &mut solve::WithContact::new(self, &terms),
                &mut u,
                &mut v,
                &p,
            );
            self.contact = terms;
            self.u = u;
            self.v = v;
            let r = r?;
            rep.cg = r.cg;
            rep.newton_iterations = r.newton_iterations;
            rep.newton_residual = r.newton_residual;
        }
        rep.seconds = t0.elapsed().as_secs_f64();
        Ok(rep)
    }

    /// Reads the GPU state into `u`, `v` (no-op on the CPU path).
    pub fn sync(&mut self) -> Result<()> {
        if let Some(g) = &self.gpu {
            let (u, v) = g.read_state()?;
            self.u = u;
            self.v = v;
        }
        Ok(())
    }

    /// Static equilibrium under gravity and loads (load-stepped Newton with the
    /// corotational tangent `R K Rᵀ`), from the current displacement.
    pub fn solve_static(&mut self) -> Result<HexStaticReport> {
        let t0 = std::time::Instant::now();
        let p = self.params.statics.clone();
        if self.free_dofs() <= self.params.direct_max_dofs {
            let r = self.solve_static_direct(&p);
            // The GPU state follows the host one, also after a failure (partial state).
            self.sync_from_host()?;
            let mut rep = r?;
            rep.seconds = t0.elapsed().as_secs_f64();
            return Ok(rep);
        }
        if self.gpu.is_none() {
            let mut u = std::mem::take(&mut self.u);
            let r = solve::solve_static(self, &mut u, &p);
            self.u = u;
            let r = r?;
            return Ok(HexStaticReport {
                newton_iterations: r.newton_iterations,
                cg_iterations: r.cg_iterations,
                residual: r.residual,
                seconds: t0.elapsed().as_secs_f64(),
                ..Default::default()
            });
        }
        // Mixed precision: the force residual is evaluated in f64 on the host
        // (the model's CPU twin, at the f64 displacement accumulated here) and
        // only the Newton correction is solved on the GPU in f32. f32 forces
        // alone have a residual floor of about eps32·E/(ρ g h) of the load
        // (1.5e-2 on the 40×5×5 cantilever), which no f32 Newton gets below.
        let g = self.gpu.take().unwrap();
        let r = self.solve_static_gpu(&g, &p);
        self.gpu = Some(g);
        let mut rep = r?;
        self.sync_from_host()?;
        rep.seconds = t0.elapsed().as_secs_f64();
        Ok(rep)
    }

    fn solve_static_gpu(
        &mut self,
        g: &super::gpu::GpuHex,
        p: &solve::StaticParams,
    ) -> Result<HexStaticReport> {
        let n = 3 * self.node_count();
        let free_norm = solve::implicit::free_norm;
        let fext = free_norm(&self.fext, &self.fixed).max(f64::MIN_POSITIVE);
        let mut rep = HexStaticReport::default();
        let mut u = self.u.clone();
        let zero = vec![0.0; n];
        let steps = p.load_steps.max(1);
        for s in 1..=steps {
            let load = s as f64 / steps as f64;
            let mut it = 0;
            loop {
                let mut f = vec![0.0; n];
                solve::Mechanical::force(self, &u, load, &mut f);
                for i in 0..n {
                    if self.fixed[i] {
                        f[i] = 0.0;
                    }
                }
                let res = free_norm(&f, &self.fixed) / fext;
                rep.residual = res;
                if res <= p.tolerance {
                    break;
                }
                if it >= p.max_newton || !res.is_finite() {
                    self.u = u;
                    return Err(Error::Model(format!(
                        "static (gpu): Newton not converged at load step {s}/{steps} after {it} iterations (residual {res:.3e})"
                    )));
                }
                // Linearise on the GPU at u (rotations, preconditioner), then
                // replace its f32 right-hand side by the f64 residual.
                g.write_state(&u, &zero);
                g.set_params(&Params {
                    mode: 1,
                    s_f: 1.0,
                    c_m: 0.0,
                    c_k: 0.0,
                    mc: 0.0,
                    kc: 1.0,
                    load: load as f32,
                    h: 0.0,
                    ..g.base
                });
                let mut enc = g.gpu.device.create_command_encoder(&Default::default());
                g.encode_linearise(&mut enc);
                g.gpu.queue.submit([enc.finish()]);
                let rhs: Vec<f32> = f.iter().map(|&x| x as f32).collect();
                crate::gpu::buffer::write(&g.gpu, g.solver.rhs(), &rhs);
                let r = g.solver.solve(&g.op, &gpu_cg(&p.cg), false)?;
                rep.cg_iterations += r.iterations;
                let du: Vec<f32> = crate::gpu::buffer::read(&g.gpu, g.solver.solution(), n)?;
                for (x, d) in u.iter_mut().zip(&du) {
                    *x += *d as f64;
                }
                it += 1;
                rep.newton_iterations += 1;
            }
        }
        self.u = u;
        Ok(rep)
    }

    /// Writes the host `u` (and zero velocity) to the GPU state.
    fn sync_from_host(&mut self) -> Result<()> {
        self.v.iter_mut().for_each(|x| *x = 0.0);
        if let Some(g) = &self.gpu {
            g.write_state(&self.u, &self.v);
        }
        Ok(())
    }
}

impl HexModel {
    /// Changes the simulation: sets the state to displacement `u` at rest
    /// (`v = 0`, host and GPU alike), re-linearises there (rotations) and returns
    /// the total force (elastic + gravity + loads), zero at fixed DOFs. GPU path:
    /// the `rhs` kernel in static mode. For the energy of the current state,
    /// a query, see [`HexModel::energy`].
    pub fn set_state_and_linearise(&mut self, u: &[f64]) -> Result<Vec<f64>> {
        let n = 3 * self.node_count();
        if u.len() != n {
            return Err(Error::Model(format!(
                "hexfem: displacement has {} values, expected {n}",
                u.len()
            )));
        }
        self.u.copy_from_slice(u);
        self.v.iter_mut().for_each(|x| *x = 0.0);
        if let Some(g) = &self.gpu {
            g.write_state(u, &self.v);
            g.set_params(&Params {
                mode: 1,
                s_f: 1.0,
                kc: 1.0,
                load: 1.0,
                ..g.base
            });
            let mut enc = g.gpu.device.create_command_encoder(&Default::default());
            g.encode_linearise(&mut enc);
            g.gpu.queue.submit([enc.finish()]);
            let f: Vec<f32> = crate::gpu::buffer::read(&g.gpu, g.solver.rhs(), n)?;
            return Ok(f.iter().map(|&v| v as f64).collect());
        }
        let mut f = vec![0.0; n];
        solve::Mechanical::force(self, u, 1.0, &mut f);
        for i in 0..n {
            if self.fixed[i] {
                f[i] = 0.0;
            }
        }
        Ok(f)
    }

    /// `K̂ v = −(∂f/∂u) v` at the last linearisation ([`Self::set_state_and_linearise`]), zero at
    /// fixed DOFs (and `v` taken as zero there). GPU path: the `apply` kernel.
    pub fn stiffness_product(&mut self, v: &[f64]) -> Result<Vec<f64>> {
        let n = 3 * self.node_count();
        if v.len() != n {
            return Err(Error::Model(format!(
                "hexfem: vector has {} values, expected {n}",
                v.len()
            )));
        }
        let vf: Vec<f64> = (0..n)
            .map(|i| if self.fixed[i] { 0.0 } else { v[i] })
            .collect();
        if let Some(g) = &self.gpu {
            let x: Vec<f32> = vf.iter().map(|&a| a as f32).collect();
            crate::gpu::buffer::write(&g.gpu, g.solver.apply_input(), &x);
            g.set_params(&Params {
                mode: 1,
                s_f: 1.0,
                kc: 1.0,
                load: 1.0,
                ..g.base
            });
            let mut enc = g.gpu.device.create_command_encoder(&Default::default());
            crate::solve::GpuOperator::encode_apply(
                &g.op,
                &mut enc,
                g.solver.apply_input(),
                g.solver.apply_output(),
            );
            g.gpu.queue.submit([enc.finish()]);
            let y: Vec<f32> = crate::gpu::buffer::read(&g.gpu, g.solver.apply_output(), n)?;
            return Ok(y.iter().map(|&a| a as f64).collect());
        }
        let mut y = vec![0.0; n];
        solve::Mechanical::df_du(self, &vf, &mut y);
        Ok((0..n)
            .map(|i| if self.fixed[i] { 0.0 } else { -y[i] })
            .collect())
    }
}
