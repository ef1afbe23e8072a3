//! Time stepping and static equilibrium (§5.3.1).
//!
//! Implicit Euler, eq. 5.5, with Rayleigh damping `C = αM + βK_s`
//! (`K_s = −K ≥ 0`):
//! `((1 + hα) M + (hβ + h²) K_s) Δv = h (f + f_ext − (h + β) K_s v − α M v)`,
//! then `v += Δv`, `q += h v` (rigid orientations by eq. 5.6, renormalised).
//! Small systems are solved by a dense factorisation of the assembled
//! stiffness ([`super::direct`]), large ones by block-Jacobi preconditioned CG
//! with the matrix-free stiffness product; held frames are Dirichlet DOFs.
//! With `newton_steps > 1` the CPU iterates to the backward Euler step
//! ([`FrameModel::step`]); on the demo steak (200 steps, CPU) the largest
//! energy rise fell from 0.72 J (linearised step) to 0.06 J (Newton, 20
//! iterations at most, line search), the total falling to −2.15 J; Newton
//! in position space with chord velocities made it (and the combined hard
//! case) dissipative (docs/bench/frames_accuracy.md).
//!
//! Static mode: Newton on `f(q) + s·f_ext = 0` with the same CG
//! (`K_s Δq = f + s f_ext`), backtracking when the residual grows, over
//! `load_steps` load increments `s = 1/L … 1`, until
//! `‖f + f_ext‖ ≤ static_tolerance · ‖f_ext‖` on free DOFs.

use super::linalg::{dot, invert, CgReport};
use super::model::{FrameModel, StaticReport, StepReport};
use crate::error::{Error, Result};
use crate::solve::{pcg, BlockJacobi, CgParams, LinearOperator};

/// `(cm M + ck K_s)` on free DOFs, identity on held ones (keeps it SPD).
struct SystemOp<'a> {
    m: &'a FrameModel,
    cm: f64,
    ck: f64,
    mask: &'a [bool],
}

impl LinearOperator for SystemOp<'_> {
    fn dim(&self) -> usize {
        self.mask.len()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let xm: Vec<f64> = x
            .iter()
            .zip(self.mask)
            .map(|(v, &f)| if f { *v } else { 0.0 })
            .collect();
        let r = self.m.system_product(self.cm, self.ck, &xm);
        for k in 0..y.len() {
            y[k] = if self.mask[k] { r[k] } else { x[k] };
        }
    }
}

impl FrameModel {
    /// Solves `(cm M + ck K_s) x = rhs` on free DOFs with the shared PCG
    /// ([`crate::solve::pcg`]) and the block-Jacobi inverses `inv`.
    pub(crate) fn cg_solve(
        &self,
        cm: f64,
        ck: f64,
        inv: &[Vec<f64>],
        rhs: &[f64],
    ) -> Result<(Vec<f64>, CgReport)> {
        let mask = self.free_mask();
        let op = SystemOp {
            m: self,
            cm,
            ck,
            mask: &mask,
        };
        let nd = self.params.frame_type.dofs();
        let pre = BlockJacobi::from_inverses(nd, inv.concat())?;
        let b: Vec<f64> = rhs
            .iter()
            .zip(&mask)
            .map(|(v, &f)| if f { *v } else { 0.0 })
            .collect();
        let mut x = vec![0.0; b.len()];
        let params = CgParams {
            max_iterations: self.params.cg_max_iterations,
            tolerance: self.params.cg_tolerance,
            check_every: 16,
            require_convergence: false,
        };
        let r = pcg(&op, &pre, &b, &mut x, &params)?;
        Ok((
            x,
            CgReport {
                iterations: r.iterations,
                relative_residual: r.residual,
                converged: r.converged,
                ..Default::default()
            },
        ))
    }

    fn block_preconditioner(&self, cm: f64, ck: f64) -> Vec<Vec<f64>> {
        let nd = self.params.frame_type.dofs();
        let kb = self.stiffness_blocks();
        let mb = self.mass_blocks();
        (0..self.state.len())
            .map(|i| {
                let mut b: Vec<f64> = (0..nd * nd)
                    .map(|k| cm * mb[i][k] + ck * kb[i][k])
                    .collect();
                let tr: f64 = (0..nd).map(|k| b[k * nd + k].abs()).sum::<f64>() / nd as f64;
                for k in 0..nd {
                    b[k * nd + k] += 1e-12 * tr.max(1e-300);
                }
                if self.fixed[i] {
                    let mut id = vec![0.0; nd * nd];
                    (0..nd).for_each(|k| id[k * nd + k] = 1.0);
                    return id;
                }
                invert(&b, nd).unwrap_or_else(|| {
                    let mut id = vec![0.0; nd * nd];
                    (0..nd).for_each(|k| id[k * nd + k] = 1.0 / tr.max(1e-300));
                    id
                })
            })
            .collect()
    }

    /// `(cm M + ck K_s) x`.
    pub fn system_product(&self, cm: f64, ck: f64, x: &[f64]) -> Vec<f64> {
        let mx = self.mass_product(x);
        let kx = self.stiffness_product(x);
        mx.iter().zip(&kx).map(|(m, k)| cm * m - ck * k).collect()
    }

    /// Right-hand side and coefficients of the implicit Euler system at the
    /// current state (forces must be fresh): `(cm, ck, rhs)`.
    pub fn euler_system(&mut self) -> (f64, f64, Vec<f64>, f64) {
        let h = self.params.dt;
        let (a, b) = (self.params.rayleigh_mass, self.params.rayleigh_stiffness);
        let (fint, energy) = self.forces();
        let fext = self.external_forces(1.0);
        let ksv: Vec<f64> = self
            .stiffness_product(&self.velocity)
            .iter()
            .map(|v| -v)
            .collect();
        let mv = self.mass_product(&self.velocity);
        let rhs: Vec<f64> = (0..self.ndof())
            .map(|k| h * (fint[k] + fext[k] - (h + b) * ksv[k] - a * mv[k]))
            .collect();
        (1.0 + h * a, h * b + h * h, rhs, energy)
    }

    /// Solves `(cm M + ck K_s) x = rhs` on free DOFs at the current
    /// linearisation: a dense factorisation for small systems
    /// ([`Self::uses_direct`]), block-Jacobi PCG otherwise. `exact` asks the
    /// direct path for the exact (geometric) tangent, falling back to the
    /// parameters' tangent when that one is not positive definite.
    pub(crate) fn linear_solve(
        &self,
        cm: f64,
        ck: f64,
        rhs: &[f64],
        exact: bool,
    ) -> Result<(Vec<f64>, CgReport)> {
        self.linear_solve_keep(cm, ck, rhs, exact)
            .map(|(x, r, _)| (x, r))
    }

    /// [`Self::linear_solve`], also handing back the factorisation of a
    /// direct solve for reuse.
    pub(crate) fn linear_solve_keep(
        &self,
        cm: f64,
        ck: f64,
        rhs: &[f64],
        exact: bool,
    ) -> Result<(Vec<f64>, CgReport, Option<super::direct::Factor>)> {
        if self.uses_direct() {
            let mut f = self.factorise(cm, ck, exact)?;
            let mut n = 1;
            if f.is_none() {
                f = self.factorise(cm, ck, false)?;
                n += 1;
            }
            let f = f.ok_or_else(|| Error::Model("frame system not solvable".into()))?;
            let x = f.solve(rhs, &self.free_mask())?;
            let rep = CgReport {
                converged: true,
                factorizations: n,
                ..Default::default()
            };
            return Ok((x, rep, Some(f)));
        }
        let inv = self.block_preconditioner(cm, ck);
        self.cg_solve(cm, ck, &inv, rhs).map(|(x, r)| (x, r, None))
    }

    /// One implicit Euler step. The first solve is the linearly implicit
    /// eq. 5.5 at the start state; with `newton_steps > 1` (CPU) Newton then
    /// minimises the step's incremental potential over the end state with a
    /// backtracking, energy-safeguarded line search along the rotating
    /// update, the step's velocity being the chord `(x₁ − x₀)/h`, until the
    /// residual falls below `newton_tolerance` of its scale
    /// (`frames/newton.rs`). Direct solves keep their
    /// factorisation across iterations and steps while it converges fast:
    /// the demo steak's Newton takes 0.17 factorisations per step (was 2). Its minimiser is the backward Euler step, which does
    /// not add energy; undamped full Newton steps near the stiff bone of the
    /// steak did not converge (residual ~1 after 12 iterations) and gained
    /// up to 1.4 J. On a GPU model: `newton_steps` fixed linearisations, the
    /// state staying on the GPU until [`Self::sync`].
    pub fn step(&mut self) -> Result<StepReport> {
        if self.gpu.is_some() {
            return self.step_gpu();
        }
        let t0 = std::time::Instant::now();
        let (cm, ck, rhs, energy) = self.euler_system();
        let mask = self.free_mask();
        // The incremental potential is that of A-form DOFs (affine / quadratic
        // frames, linear blending); rigid frames' [v, ω] velocities and
        // quaternion update keep the plain iteration.
        let potential_form = self.params.newton_line_search
            && self.params.frame_type != super::FrameType::Rigid
            && self.params.blending == super::Blending::Linear;
        // With contact terms the step keeps the plain iteration, as the GPU
        // does (its line search has no penalty energy): the two paths then
        // take the same steps (collide_gpu_response), at the cost of the
        // energy safeguard in contact steps.
        let newton = self.params.newton_steps > 1 && potential_form && self.contact.is_empty();
        // Newton converges to the backward Euler step from any SPD start
        // matrix: the last step's factorisation serves while it converges
        // fast (no assembly at all on most demo steps).
        let kept = self.kept_factor.take().filter(|_| newton);
        let (dv, mut cg, factor) = match kept {
            Some(f) => (
                f.solve(&rhs, &mask)?,
                CgReport {
                    converged: true,
                    ..Default::default()
                },
                Some(f),
            ),
            None => self.linear_solve_keep(cm, ck, &rhs, false)?,
        };
        let (q0, v0, rot0) = (self.state.clone(), self.velocity.clone(), self.rot.clone());
        let mut v: Vec<f64> = (0..self.ndof())
            .map(|k| if mask[k] { v0[k] + dv[k] } else { 0.0 })
            .collect();
        if newton {
            // Position-space Newton: the model ends at the step's end state,
            // moving with its chord velocity (no rate turned after it).
            let r0 = super::newton::free_norm(&mask, &rhs);
            let (v1, kept) = self.newton_line_search(&q0, &v0, &v, &mut cg, factor, r0)?;
            self.kept_factor = kept;
            self.velocity = v1;
            if self.velocity.iter().any(|v| !v.is_finite()) {
                return Err(Error::Model("frame velocities became non-finite".into()));
            }
            self.skin_attached();
            return Ok(StepReport {
                cg,
                elastic_energy: energy,
                kinetic_energy: self.kinetic_energy(),
                seconds: t0.elapsed().as_secs_f64(),
            });
        }
        if self.params.newton_steps > 1 {
            self.plain_newton(&q0, &v0, &mut v, &mut cg)?;
        }
        self.state = q0;
        self.rot = rot0;
        self.velocity = v0;
        let dv: Vec<f64> = self.velocity.iter().zip(&v).map(|(a, b)| b - a).collect();
        self.finish_step(&dv)?;
        Ok(StepReport {
            cg,
            elastic_energy: energy,
            kinetic_energy: self.kinetic_energy(),
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// Full Newton steps on the backward Euler residual with the
    /// parameters' tangent and no line search: the GPU's iteration
    /// (`newton_line_search = false`), kept as its CPU twin.
    fn plain_newton(
        &mut self,
        q0: &super::state::FrameState,
        v0: &[f64],
        v: &mut [f64],
        cg: &mut CgReport,
    ) -> Result<()> {
        let (cm, ck) = self.euler_coefficients();
        let mask = self.free_mask();
        let h = self.params.dt;
        let (a, b) = (self.params.rayleigh_mass, self.params.rayleigh_stiffness);
        for _ in 1..self.params.newton_steps {
            // Residual g(v) = M(v − v0) − h (f(q0 + h v) + f_ext − αMv − βK_s v),
            // rigid mass and gravity at the trial orientation (as the GPU).
            self.state = q0.clone();
            self.advance(v, h);
            let (f, _) = self.forces();
            let fext = self.external_forces(1.0);
            let mv0 = self.mass_product(v0);
            let mv = self.mass_product(v);
            let kv = self.stiffness_product(v);
            let g: Vec<f64> = (0..v.len())
                .map(|k| -(mv[k] - mv0[k] - h * (f[k] + fext[k] - a * mv[k] + b * kv[k])))
                .collect();
            let (d, c2) = self.linear_solve(cm, ck, &g, false)?;
            cg.newton_iterations += 1;
            cg.iterations += c2.iterations;
            cg.factorizations += c2.factorizations;
            cg.relative_residual = c2.relative_residual;
            cg.converged &= c2.converged;
            for k in 0..v.len() {
                if mask[k] {
                    v[k] += d[k];
                }
            }
            if dot(&d, &d).sqrt() <= 1e-9 * dot(v, v).sqrt() {
                break;
            }
        }
        Ok(())
    }

    /// `v += Δv` (held DOFs zero), `q += h v`.
    pub(crate) fn finish_step(&mut self, dv: &[f64]) -> Result<()> {
        let mask = self.free_mask();
        for k in 0..self.ndof() {
            self.velocity[k] = if mask[k] {
                self.velocity[k] + dv[k]
            } else {
                0.0
            };
        }
        if self.velocity.iter().any(|v| !v.is_finite()) {
            return Err(Error::Model("frame velocities became non-finite".into()));
        }
        let v = self.velocity.clone();
        let turns = self.advance(&v, self.params.dt);
        // A spinning affine / quadratic frame keeps spinning: its rate turns
        // with it (world rows of the non-translation columns).
        let nd = self.params.frame_type.dofs();
        let d = self.state.d();
        if self.params.rotating_update && self.params.frame_type != super::FrameType::Rigid {
            for (i, r) in turns.iter().enumerate() {
                let vi = &mut self.velocity[i * nd..(i + 1) * nd];
                for c in 1..d {
                    let x = *r * glam::DVec3::new(vi[c], vi[d + c], vi[2 * d + c]);
                    for row in 0..3 {
                        vi[row * d + c] = x[row];
                    }
                }
            }
        }
        self.skin_attached();
        Ok(())
    }

    /// `q ← q + h v` for a time step: [`super::state::FrameState::apply_rotating`]
    /// when `rotating_update` is set, the plain linear update otherwise.
    pub(crate) fn advance(&mut self, v: &[f64], h: f64) -> Vec<glam::DMat3> {
        if self.params.rotating_update {
            self.state.apply_rotating(v, h)
        } else {
            self.state.apply(v, h);
            vec![glam::DMat3::IDENTITY; self.state.len()]
        }
    }

    /// Solves the implicit Euler system of the current state directly (dense
    /// LU, faer) — the reference the CG is checked against.
    pub fn euler_direct(&mut self) -> Vec<f64> {
        let (cm, ck, rhs, _) = self.euler_system();
        let n = self.ndof();
        let mask = self.free_mask();
        let k = self.assemble_stiffness();
        let a = self.shifted_dense(cm, &mask, |r, c| -ck * k[r * n + c]);
        let b = faer::Mat::<f64>::from_fn(n, 1, |r, _| if mask[r] { rhs[r] } else { 0.0 });
        use faer::linalg::solvers::Solve;
        let x = a.partial_piv_lu().solve(&b);
        (0..n).map(|r| x[(r, 0)]).collect()
    }

    /// Newton solve for static equilibrium under gravity and loads.
    pub fn solve_static(&mut self) -> Result<StaticReport> {
        self.sync()?;
        let mask = self.free_mask();
        let norm = |v: &[f64]| {
            v.iter()
                .zip(&mask)
                .filter(|x| *x.1)
                .map(|x| x.0 * x.0)
                .sum::<f64>()
                .sqrt()
        };
        let steps = self.params.load_steps.max(1);
        let mut rep = StaticReport {
            load_steps: steps,
            ..Default::default()
        };
        for ls in 1..=steps {
            let s = ls as f64 / steps as f64;
            let fext = self.external_forces(s);
            let fnorm = norm(&fext).max(1e-300);
            let (fint, mut energy) = self.forces();
            let mut r: Vec<f64> = fint.iter().zip(&fext).map(|(a, b)| a + b).collect();
            let mut rn = norm(&r);
            for _ in 0..self.params.newton_iterations {
                if rn <= self.params.static_tolerance * fnorm {
                    break;
                }
                rep.newton_iterations += 1;
                let (dq, cg): (Vec<f64>, CgReport) = self.linear_solve(0.0, 1.0, &r, false)?;
                rep.cg_iterations += cg.iterations;
                let saved = (self.state.clone(), self.rot.clone());
                let mut alpha = 1.0;
                loop {
                    self.state = saved.0.clone();
                    self.rot = saved.1.clone();
                    self.state.apply(&dq, alpha);
                    let fext = self.external_forces(s);
                    let (fint, e) = self.forces();
                    let r2: Vec<f64> = fint.iter().zip(&fext).map(|(a, b)| a + b).collect();
                    let rn2 = norm(&r2);
                    if (rn2 < rn && rn2.is_finite()) || alpha < 1.0 / 64.0 {
                        r = r2;
                        rn = rn2;
                        energy = e;
                        break;
                    }
                    alpha *= 0.5;
                }
                let _ = dot(&r, &r);
            }
            rep.residual = rn;
            rep.relative_residual = rn / fnorm;
            rep.elastic_energy = energy;
            rep.converged = rn <= self.params.static_tolerance * fnorm;
            if !rn.is_finite() {
                return Err(Error::Model(
                    "static solve diverged (non-finite residual)".into(),
                ));
            }
        }
        self.velocity.fill(0.0);
        Ok(rep)
    }
}
