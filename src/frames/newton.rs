//! Newton on the incremental potential of one backward Euler step (CPU,
//! A-form DOFs): a backtracking line search keeps the potential falling, so
//! the step does not add energy, and a factorisation is reused for as long
//! as it keeps the residual falling fast (modified Newton), refactorising
//! at the exact tangent of the current iterate when it does not.

use super::direct::Factor;
use super::linalg::{dot, CgReport};
use super::model::FrameModel;
use crate::error::Result;

/// Reuse a factorisation while each iteration cuts the residual by at least
/// this factor (and takes the full step); otherwise refactorise.
const REUSE_RATE: f64 = 0.25;

/// The incremental potential of one backward Euler step from `(q0, v0)`,
/// `Ψ(v) = ½(v−v0)ᵀM(v−v0) + W(q(v)) − h f_extᵀv + ½hα vᵀMv + ½hβ vᵀK₀v`
/// with `q(v)` the step's update ([`FrameModel::advance`]) and `K₀ = K_s(q0)`:
/// `−∇Ψ` is the backward Euler residual, so its minimiser is the step.
pub(super) struct IncrementalPotential {
    q0: super::state::FrameState,
    mv0: Vec<f64>,
    v0: Vec<f64>,
    fext: Vec<f64>,
    cache0: Vec<crate::material::PointStress>,
}

impl IncrementalPotential {
    /// At the start state, with the forces (tangent cache) fresh.
    fn new(m: &FrameModel, q0: &super::state::FrameState, v0: &[f64]) -> Self {
        IncrementalPotential {
            q0: q0.clone(),
            mv0: m.mass_product(v0),
            v0: v0.to_vec(),
            fext: m.external_forces(1.0),
            cache0: m.cache.clone(),
        }
    }

    /// `(Ψ(v), −∇Ψ(v))`; leaves the model at `q(v)` with its forces fresh.
    fn eval(&mut self, m: &mut FrameModel, v: &[f64]) -> (f64, Vec<f64>) {
        let h = m.params.dt;
        let (a, b) = (m.params.rayleigh_mass, m.params.rayleigh_stiffness);
        m.state = self.q0.clone();
        m.advance(v, h);
        let (f, w) = m.forces();
        std::mem::swap(&mut m.cache, &mut self.cache0);
        let k0v = m.stiffness_product(v);
        std::mem::swap(&mut m.cache, &mut self.cache0);
        let mv = m.mass_product(v);
        let dvm: Vec<f64> = (0..v.len()).map(|k| mv[k] - self.mv0[k]).collect();
        let dv: Vec<f64> = (0..v.len()).map(|k| v[k] - self.v0[k]).collect();
        // K₀ = ∂f/∂q is negative: K_s v = −k0v.
        let psi = 0.5 * dot(&dv, &dvm) + w - h * dot(&self.fext, v) + 0.5 * h * a * dot(v, &mv)
            - 0.5 * h * b * dot(v, &k0v);
        let g = (0..v.len())
            .map(|k| -(dvm[k] - h * (f[k] + self.fext[k] - a * mv[k] + b * k0v[k])))
            .collect();
        (psi, g)
    }
}

/// `‖g‖` over the free DOFs (`mask`).
pub(super) fn free_norm(mask: &[bool], g: &[f64]) -> f64 {
    g.iter()
        .zip(mask)
        .filter(|x| *x.1)
        .map(|x| x.0 * x.0)
        .sum::<f64>()
        .sqrt()
}

impl FrameModel {
    /// `(cm, ck) = (1 + hα, hβ + h²)`: the implicit Euler system's mass and
    /// stiffness coefficients.
    pub(crate) fn euler_coefficients(&self) -> (f64, f64) {
        let (h, a, b) = (
            self.params.dt,
            self.params.rayleigh_mass,
            self.params.rayleigh_stiffness,
        );
        (1.0 + h * a, h * b + h * h)
    }

    /// Minimises the step's incremental potential from the linearised step
    /// `v` (the better of it and the coasting guess `v0`), until the free
    /// residual falls below `newton_tolerance · r0` or `newton_steps − 1`
    /// iterations. `factor` is the linearised step's factorisation (direct
    /// solves, possibly an earlier step's), reused first: at dt = 0.01 s the
    /// start tangent still cuts the residual of the demo steak by orders of
    /// magnitude per iteration. Returns the factorisation in use at the end
    /// (`None` after a slow last iteration), for the next step.
    pub(crate) fn newton_line_search(
        &mut self,
        q0: &super::state::FrameState,
        v0: &[f64],
        v: &mut Vec<f64>,
        cg: &mut CgReport,
        factor: Option<Factor>,
        r0: f64,
    ) -> Result<Option<Factor>> {
        let (cm, ck) = self.euler_coefficients();
        let mask = self.free_mask();
        let free_norm = |g: &[f64]| free_norm(&mask, g);
        let mut ip = IncrementalPotential::new(self, q0, v0);
        // Start from the better of the linearised step and the coasting
        // guess v0: after a large linearised step (a stiff part stretched
        // by the linear update) Newton from v0 is far closer.
        let (p0, g0) = ip.eval(self, v0);
        let (mut psi, mut g) = ip.eval(self, v);
        use std::cmp::Ordering::{Equal, Less};
        if !matches!(psi.partial_cmp(&p0), Some(Less | Equal)) {
            (*v, psi, g) = (v0.to_vec(), p0, g0);
            ip.eval(self, v);
        }
        let mut reuse = factor;
        let mut gn = free_norm(&g);
        for _ in 1..self.params.newton_steps {
            if gn <= self.params.newton_tolerance * r0 {
                break;
            }
            let reused = reuse.is_some();
            cg.newton_iterations += 1;
            let d = match &reuse {
                Some(f) => f.solve(&g, &mask)?,
                None => {
                    let (d, c2, f) = self.linear_solve_keep(cm, ck, &g, true)?;
                    cg.iterations += c2.iterations;
                    cg.factorizations += c2.factorizations;
                    cg.relative_residual = c2.relative_residual;
                    cg.converged &= c2.converged;
                    reuse = f;
                    d
                }
            };
            let slope = dot(&g, &d);
            let mut alpha = 1.0;
            let mut ok = false;
            if slope > 0.0 {
                loop {
                    let vt: Vec<f64> = (0..v.len())
                        .map(|k| if mask[k] { v[k] + alpha * d[k] } else { 0.0 })
                        .collect();
                    let (pt, gt) = ip.eval(self, &vt);
                    ok = pt <= psi - 1e-4 * alpha * slope;
                    if ok {
                        (*v, psi, g) = (vt, pt, gt);
                    }
                    if ok || alpha < 1.0 / 64.0 {
                        break;
                    }
                    alpha *= 0.5;
                }
            }
            if !ok {
                // A stale factorisation may give a poor direction: retry
                // with a fresh exact one; a fresh one failing ends the step.
                if reused {
                    // The exact tangent is taken at `q(v)`.
                    reuse = None;
                    ip.eval(self, v);
                    continue;
                }
                break;
            }
            let gn2 = free_norm(&g);
            if alpha < 1.0 || gn2 > REUSE_RATE * gn {
                reuse = None;
            }
            gn = gn2;
        }
        Ok(reuse)
    }
}
