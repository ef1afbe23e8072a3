//! Implicit Euler steps and static solves of a [`HexModel`], on the CPU (shared
//! f64 solvers) or the GPU (same equations, f32 kernels, scalars on the GPU).

use super::gpu::Params;
use super::model::HexModel;
use crate::error::{Error, Result};
use crate::solve::{self, CgParams, CgResult};

/// f32 floors of the GPU path: CG stops at no less than this relative residual,
/// Newton at no less than [`GPU_NEWTON_FLOOR`] relative force residual (f32
/// rounding of the gathered forces sits around 1e-6 of their scale).
pub const GPU_CG_FLOOR: f64 = 1e-5;
pub const GPU_NEWTON_FLOOR: f64 = 1e-4;
/// GPU Newton also stops when `‖Δu‖ ≤ GPU_INCREMENT_FLOOR · ‖u‖` at the last load step.
pub const GPU_INCREMENT_FLOOR: f64 = 1e-5;
/// Largest relative force residual accepted when Newton stops on a small
/// increment (the f32 floor of the GPU forces is ~1e-4 on the test cases).
pub const GPU_STALL_RESIDUAL: f64 = 1e-2;

fn gpu_cg(p: &CgParams) -> CgParams {
    CgParams {
        tolerance: p.tolerance.max(GPU_CG_FLOOR),
        ..p.clone()
    }
}

/// Diagnostics of one dynamic step.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct HexStepReport {
    pub cg: CgResult,
    pub seconds: f64,
}

/// Diagnostics of a static solve.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct HexStaticReport {
    pub newton_iterations: usize,
    pub cg_iterations: usize,
    /// Final `‖f‖ / ‖f_ext‖` on free DOFs.
    pub residual: f64,
    pub seconds: f64,
}

impl HexModel {
    /// One implicit Euler step (eq. 5.5) with `params.euler`. On the GPU the state
    /// stays on the device; call [`Self::sync`] to read it back.
    pub fn step(&mut self) -> Result<HexStepReport> {
        let t0 = std::time::Instant::now();
        let p = self.params.euler.clone();
        let cg = if let Some(g) = &self.gpu {
            let (h, a, b) = (p.dt, p.rayleigh_mass, p.rayleigh_stiffness);
            if !(h > 0.0) || a < 0.0 || b < 0.0 {
                return Err(Error::Model(
                    "euler: dt must be > 0 and Rayleigh coefficients >= 0".into(),
                ));
            }
            let prm = Params {
                mode: 0,
                s_f: h as f32,
                c_m: (h * a) as f32,
                c_k: (h * (b + h)) as f32,
                mc: (1.0 + h * a) as f32,
                kc: (h * (b + h)) as f32,
                load: 1.0,
                h: h as f32,
                ..g.base
            };
            g.set_params(&prm);
            let r = g
                .solver
                .solve_with(&g.op, &gpu_cg(&p.cg), false, |enc| g.encode_linearise(enc))?;
            let mut enc = g.gpu.device.create_command_encoder(&Default::default());
            g.encode_integrate(&mut enc);
            g.gpu.queue.submit([enc.finish()]);
            r
        } else {
            let (mut u, mut v) = (std::mem::take(&mut self.u), std::mem::take(&mut self.v));
            let r = solve::implicit_euler_step(self, &mut u, &mut v, &p);
            self.u = u;
            self.v = v;
            r?.cg
        };
        Ok(HexStepReport {
            cg,
            seconds: t0.elapsed().as_secs_f64(),
        })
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
            });
        }
        let g = self.gpu.as_ref().unwrap();
        let fext = self
            .fext
            .iter()
            .zip(&self.fixed)
            .filter(|(_, &f)| !f)
            .map(|(v, _)| v * v)
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE);
        let mut rep = HexStaticReport::default();
        let mut u_host = self.u.clone();
        for s in 1..=p.load_steps.max(1) {
            let load = s as f64 / p.load_steps.max(1) as f64;
            let prm = Params {
                mode: 1,
                s_f: 1.0,
                c_m: 0.0,
                c_k: 0.0,
                mc: 0.0,
                kc: 1.0,
                load: load as f32,
                h: 0.0,
                ..g.base
            };
            g.set_params(&prm);
            let mut it = 0;
            loop {
                let mut enc = g.gpu.device.create_command_encoder(&Default::default());
                g.encode_linearise(&mut enc);
                g.gpu.queue.submit([enc.finish()]);
                let f: Vec<f32> =
                    crate::gpu::buffer::read(&g.gpu, g.solver.rhs(), 3 * g.nn as usize)?;
                let res = f.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt() / fext;
                rep.residual = res;
                if res <= p.tolerance.max(GPU_NEWTON_FLOOR) {
                    break;
                }
                if it >= p.max_newton || !res.is_finite() {
                    return Err(Error::Model(format!(
                        "static (gpu): Newton not converged at load step {s} after {it} iterations (residual {res:.3e})"
                    )));
                }
                let r = g.solver.solve(&g.op, &gpu_cg(&p.cg), false)?;
                rep.cg_iterations += r.iterations;
                let mut enc = g.gpu.device.create_command_encoder(&Default::default());
                g.encode_integrate(&mut enc);
                g.gpu.queue.submit([enc.finish()]);
                it += 1;
                rep.newton_iterations += 1;
                // f32 forces have a residual floor that depends on conditioning:
                // also stop once the Newton increment is below f32 resolution.
                let du: Vec<f32> =
                    crate::gpu::buffer::read(&g.gpu, g.solver.solution(), u_host.len())?;
                let mut dn = 0.0;
                for (x, d) in u_host.iter_mut().zip(&du) {
                    *x += *d as f64;
                    dn += (*d as f64).powi(2);
                }
                let un = u_host.iter().map(|x| x * x).sum::<f64>();
                if !(un.is_finite() && dn.is_finite()) {
                    return Err(Error::Model(format!(
                        "static (gpu): Newton diverged at load step {s} after {it} iterations"
                    )));
                }
                if dn.sqrt() <= GPU_INCREMENT_FLOOR * un.sqrt() && s == p.load_steps.max(1) {
                    // A small increment is only success if the force residual is
                    // small too: a blown-up u also makes the ratio small.
                    let mut enc = g.gpu.device.create_command_encoder(&Default::default());
                    g.encode_linearise(&mut enc);
                    g.gpu.queue.submit([enc.finish()]);
                    let f: Vec<f32> =
                        crate::gpu::buffer::read(&g.gpu, g.solver.rhs(), 3 * g.nn as usize)?;
                    let res = f.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt() / fext;
                    rep.residual = res;
                    if !(res <= GPU_STALL_RESIDUAL) {
                        return Err(Error::Model(format!(
                            "static (gpu): Newton stalled at load step {s} after {it} iterations (residual {res:.3e} > {GPU_STALL_RESIDUAL:.0e})"
                        )));
                    }
                    break;
                }
            }
        }
        self.sync()?;
        rep.seconds = t0.elapsed().as_secs_f64();
        Ok(rep)
    }
}

impl HexModel {
    /// Total force (elastic + gravity + loads) at displacement `u`, zero at fixed
    /// DOFs; re-linearises (rotations). GPU path: the `rhs` kernel in static mode.
    pub fn force_at(&mut self, u: &[f64]) -> Result<Vec<f64>> {
        let n = 3 * self.node_count();
        if u.len() != n {
            return Err(Error::Model(format!(
                "hexfem: displacement has {} values, expected {n}",
                u.len()
            )));
        }
        if let Some(g) = &self.gpu {
            g.write_state(u, &vec![0.0; n]);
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

    /// `K̂ v = −(∂f/∂u) v` at the last linearisation ([`Self::force_at`]), zero at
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
