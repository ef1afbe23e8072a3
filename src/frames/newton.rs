//! Newton on the incremental potential of one backward Euler step (CPU,
//! A-form DOFs), in position space: the unknown is the end state `x`
//! (A-form), the step's velocity is the chord `v = (x − x₀)/h`, and a
//! backtracking line search keeps the potential falling, so the step does
//! not add energy. Trial points follow the rotating update
//! ([`super::state::FrameState::apply_rotating`]) as a curved search path
//! (a retraction: its derivative at the iterate is the Newton direction), so
//! a near-rigid part turns without the O(θ²) stretch of a straight step; the
//! potential and its gradient stay those of the linear relation
//! `x = x₀ + h v`. A factorisation is reused for as long as it keeps the
//! residual falling fast (modified Newton), refactorising at the exact
//! tangent of the current iterate when it does not.

use super::direct::Factor;
use super::linalg::{dot, CgReport};
use super::model::FrameModel;
use super::state::FrameState;
use crate::error::Result;

/// Reuse a factorisation while each iteration cuts the residual by at least
/// this factor (and takes the full step); otherwise refactorise.
const REUSE_RATE: f64 = 0.25;

/// The incremental potential of one backward Euler step from `(x₀, v₀)` as a
/// function of the end state `x`, with `v = (x − x₀)/h`:
/// `Ψ(x) = ½(v−v₀)ᵀM(v−v₀) + W(x) − h f_extᵀv + ½hα vᵀMv + ½hβ vᵀK₀v`,
/// `K₀ = K_s(x₀)` (`h²`× the usual position-space form). `−∇_v Ψ` is the
/// backward Euler residual, so its minimiser is the step; and from rest
/// (`v₀ = 0`) `Ψ(x₁) ≤ Ψ(x₀)` reads `E₁ + ½v₁ᵀMv₁ ≤ E₀` (`E` elastic plus
/// gravity): a line search on `Ψ` cannot add energy.
pub(super) struct IncrementalPotential {
    q0: FrameState,
    mv0: Vec<f64>,
    v0: Vec<f64>,
    fext: Vec<f64>,
    cache0: Vec<crate::material::PointStress>,
    /// `‖f_int‖` over free DOFs at the last evaluation.
    f_norm: f64,
}

impl IncrementalPotential {
    /// At the start state, with the forces (tangent cache) fresh.
    fn new(m: &FrameModel, q0: &FrameState, v0: &[f64]) -> Self {
        IncrementalPotential {
            q0: q0.clone(),
            mv0: m.mass_product(v0),
            v0: v0.to_vec(),
            fext: m.external_forces(1.0),
            cache0: m.cache.clone(),
            f_norm: 0.0,
        }
    }

    /// The chord velocity `(x − x₀)/h` of an end state.
    fn velocity(&self, x: &FrameState, h: f64) -> Vec<f64> {
        x.a.iter()
            .zip(&self.q0.a)
            .map(|(a, b)| (a - b) / h)
            .collect()
    }

    /// `(Ψ(x), −∇_v Ψ(x), H(x))` with `H = W + ½vᵀMv − h f_extᵀv` the total
    /// energy (gravity relative to `x₀`); leaves the model at `x` with its
    /// forces fresh.
    fn eval(&mut self, m: &mut FrameModel, x: &FrameState) -> (f64, Vec<f64>, f64) {
        let h = m.params.dt;
        let (a, b) = (m.params.rayleigh_mass, m.params.rayleigh_stiffness);
        m.state = x.clone();
        let v = self.velocity(x, h);
        let (f, w) = m.forces();
        self.f_norm = free_norm(&m.free_mask(), &f);
        std::mem::swap(&mut m.cache, &mut self.cache0);
        let k0v = m.stiffness_product(&v);
        std::mem::swap(&mut m.cache, &mut self.cache0);
        let mv = m.mass_product(&v);
        let dvm: Vec<f64> = (0..v.len()).map(|k| mv[k] - self.mv0[k]).collect();
        let dv: Vec<f64> = (0..v.len()).map(|k| v[k] - self.v0[k]).collect();
        // K₀ = ∂f/∂q is negative: K_s v = −k0v.
        let work = h * dot(&self.fext, &v);
        let psi = 0.5 * dot(&dv, &dvm) + w - work + 0.5 * h * a * dot(&v, &mv)
            - 0.5 * h * b * dot(&v, &k0v);
        let g = (0..v.len())
            .map(|k| -(dvm[k] - h * (f[k] + self.fext[k] - a * mv[k] + b * k0v[k])))
            .collect();
        (psi, g, w + 0.5 * dot(&v, &mv) - work)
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

/// `x` moved by the velocity change `d` over `s` seconds along the rotating
/// update (held DOFs: `d` is zero there).
fn retract(x: &FrameState, d: &[f64], s: f64) -> FrameState {
    let mut y = x.clone();
    y.apply_rotating(d, s);
    y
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

    /// Minimises the step's incremental potential from the best of four
    /// starts (`x₀`, the coasting guess `v0` along the rotating update and
    /// along `x₀ + h v0`, the linearised step `v`), until the free residual
    /// falls below `newton_tolerance` of its scale (below) or
    /// `newton_steps − 1` iterations.
    /// Leaves the model at the end state and returns its chord velocity.
    /// `factor` is the linearised step's factorisation (direct solves,
    /// possibly an earlier step's), reused first: at dt = 0.01 s the start
    /// tangent still cuts the residual of the demo steak by orders of
    /// magnitude per iteration. Also returns the factorisation in use at the
    /// end (`None` after a slow last iteration), for the next step.
    pub(crate) fn newton_line_search(
        &mut self,
        q0: &FrameState,
        v0: &[f64],
        v: &[f64],
        cg: &mut CgReport,
        factor: Option<Factor>,
        rhs_norm: f64,
    ) -> Result<(Vec<f64>, Option<Factor>)> {
        let (cm, ck) = self.euler_coefficients();
        let h = self.params.dt;
        let mask = self.free_mask();
        let free_norm = |g: &[f64]| free_norm(&mask, g);
        let mut ip = IncrementalPotential::new(self, q0, v0);
        // After a large linearised step (a stiff part stretched by the
        // linear update) Newton from the coasting guess is far closer.
        let mut coast = q0.clone();
        coast.apply(v0, h);
        let mut best: Option<(FrameState, f64, Vec<f64>)> = None;
        let mut at_best = false;
        // Staying at `x₀` bounds the end: `Ψ(x₁) ≤ Ψ(x₀) = ½v₀ᵀMv₀ + W₀ = H₀`,
        // the step's start energy. The energy safeguard keeps every iterate
        // at `H ≤ H₀` (`x₀` has `H = W₀`): a converged step lies well inside
        // (it dissipates), an unconverged one cannot end above its start.
        let mut h0 = f64::INFINITY;
        let mut r0 = 1e-300;
        for x in [q0.clone(), retract(q0, v0, h), coast, retract(q0, v, h)] {
            let (p, g, e) = ip.eval(self, &x);
            if h0 == f64::INFINITY {
                h0 = p;
                // The residual's scale: the linearised right-hand side
                // `rhs_norm`, capped by the step's impulse `h(‖f_ext‖ +
                // ‖f_int(x₀)‖)`: with a near-rigid part the former holds
                // `h² K_s v₀`, 1e11 at a contrast of 1e13, and a tolerance
                // on it accepted a step that put 57 J into the stiff third.
                r0 = rhs_norm
                    .min(h * (free_norm(&ip.fext) + ip.f_norm))
                    .max(1e-300);
            }
            at_best = p.is_finite() && e <= h0 && best.as_ref().is_none_or(|b| p < b.1);
            if at_best {
                best = Some((x, p, g));
            }
        }
        let (mut x, mut psi, mut g) =
            best.ok_or_else(|| crate::error::Error::Model("frame step: no finite start".into()))?;
        if !at_best {
            ip.eval(self, &x);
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
            let d: Vec<f64> = d
                .iter()
                .zip(&mask)
                .map(|(v, &f)| if f { *v } else { 0.0 })
                .collect();
            let slope = dot(&g, &d);
            let mut alpha = 1.0;
            let mut ok = false;
            if slope > 0.0 {
                loop {
                    let xt = retract(&x, &d, alpha * h);
                    let (pt, gt, et) = ip.eval(self, &xt);
                    ok = pt <= psi - 1e-4 * alpha * slope && et <= h0;
                    if ok {
                        (x, psi, g) = (xt, pt, gt);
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
                ip.eval(self, &x);
                if reused {
                    reuse = None;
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
        let v = ip.velocity(&x, h);
        Ok((v, reuse))
    }
}
