//! Time stepping and statics on top of [`pcg`]: implicit Euler (thesis eq. 5.5)
//! and a load-stepped Newton solver, for any model implementing [`Mechanical`].
//!
//! Sign conventions. `f(u)` is the total force (elastic + external) at nodal
//! displacement `u`. `K = ∂f/∂u` is the stiffness operator *of the force*: it is
//! negative semi-definite, and models expose it through [`Mechanical::df_du`].
//! CG works with the positive `K̂ = −K`. Rayleigh damping is
//! `f_d = −(α M + β K̂) v`, i.e. `C = ∂f/∂v = −(α M + β K̂)`: the brief's
//! `C = αM + βK` with `K` the positive stiffness. The implicit Euler system
//! `(M − hC − h²K) Δv = h (f + h K v)` then reads
//!
//! `((1 + hα) M + (hβ + h²) K̂) Δv = h (f − (α M + β K̂) v − h K̂ v)`,
//!
//! SPD for α, β ≥ 0. Fixed DOFs (Dirichlet, zero displacement) are projected:
//! the operator is `P A P + (I − P)` and the right-hand side is zero there.

use super::cg::{pcg, BlockJacobi, CgParams, CgResult, LinearOperator};
use crate::error::{Error, Result};

/// A mechanical model seen by the solvers (CPU path, f64).
pub trait Mechanical {
    /// Number of unknowns (3 per node for FEM).
    fn dim(&self) -> usize;
    /// Total force at displacement `u` with external loads (gravity, applied
    /// forces) scaled by `load`; also re-linearises the model at `u` (element
    /// rotations, …) for the following [`Self::df_du`] calls.
    fn force(&mut self, u: &[f64], load: f64, f: &mut [f64]);
    /// `out = (∂f/∂u) v` at the last linearisation point (negative semi-definite).
    fn df_du(&self, v: &[f64], out: &mut [f64]);
    /// Lumped mass per unknown.
    fn mass(&self) -> &[f64];
    /// True for unknowns held at zero displacement.
    fn fixed(&self) -> &[bool];
    /// Size of the preconditioner blocks (3 for nodes with x, y, z).
    fn block(&self) -> usize {
        3
    }
    /// Diagonal `b×b` blocks of `K̂ = −∂f/∂u` (row-major), for block-Jacobi.
    /// `None` falls back to the mass diagonal alone.
    fn stiffness_blocks(&self) -> Option<Vec<f64>> {
        None
    }
}

/// `A = m_coef M + k_coef K̂`, projected on the free DOFs.
struct Shifted<'a, S: Mechanical + ?Sized> {
    sys: &'a S,
    m_coef: f64,
    k_coef: f64,
    tmp: std::cell::RefCell<(Vec<f64>, Vec<f64>)>,
}

impl<S: Mechanical + ?Sized> LinearOperator for Shifted<'_, S> {
    fn dim(&self) -> usize {
        self.sys.dim()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let fixed = self.sys.fixed();
        let m = self.sys.mass();
        let mut t = self.tmp.borrow_mut();
        let (xp, kx) = &mut *t;
        for i in 0..x.len() {
            xp[i] = if fixed[i] { 0.0 } else { x[i] };
        }
        if self.k_coef != 0.0 {
            self.sys.df_du(xp, kx);
        } else {
            kx.iter_mut().for_each(|v| *v = 0.0);
        }
        for i in 0..x.len() {
            y[i] = if fixed[i] {
                x[i]
            } else {
                self.m_coef * m[i] * x[i] - self.k_coef * kx[i]
            };
        }
    }
}

fn shifted<S: Mechanical + ?Sized>(sys: &S, m_coef: f64, k_coef: f64) -> Shifted<'_, S> {
    let n = sys.dim();
    Shifted {
        sys,
        m_coef,
        k_coef,
        tmp: std::cell::RefCell::new((vec![0.0; n], vec![0.0; n])),
    }
}

/// Block-Jacobi of `m_coef M + k_coef K̂` (identity rows at fixed DOFs).
fn preconditioner<S: Mechanical + ?Sized>(
    sys: &S,
    m_coef: f64,
    k_coef: f64,
) -> Result<BlockJacobi> {
    let n = sys.dim();
    let b = sys.block();
    if b == 0 || n % b != 0 {
        return Err(Error::Model(format!("{n} unknowns are not blocks of {b}")));
    }
    let mut blocks = match sys.stiffness_blocks() {
        Some(k) if k.len() == n * b => k.iter().map(|v| v * k_coef).collect(),
        _ => vec![0.0; n * b],
    };
    let (m, fixed) = (sys.mass(), sys.fixed());
    for i in 0..n {
        let (k, r) = (i / b, i % b);
        let row = k * b * b + r * b;
        if fixed[i] {
            for j in 0..b {
                blocks[row + j] = 0.0;
                blocks[k * b * b + j * b + r] = 0.0;
            }
            blocks[row + r] = 1.0;
        } else {
            blocks[row + r] += m_coef * m[i];
        }
    }
    // A node with neither mass nor stiffness: fall back to identity for it.
    for blk in blocks.chunks_mut(b * b) {
        if blk.iter().all(|v| *v == 0.0) {
            for r in 0..b {
                blk[r * b + r] = 1.0;
            }
        }
    }
    BlockJacobi::from_blocks(b, &blocks)
}

/// Implicit Euler parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct EulerParams {
    pub dt: f64,
    /// Rayleigh mass coefficient α (1/s).
    pub rayleigh_mass: f64,
    /// Rayleigh stiffness coefficient β (s).
    pub rayleigh_stiffness: f64,
    pub cg: CgParams,
    /// Newton iterations per step at most. 1 is the linearly implicit step
    /// (one linearisation, the thesis's eq. 5.5); more iterations solve the
    /// nonlinear backward-Euler equations, which stiff parts that rotate need:
    /// a linearised step moves them along their tangent, stretching them by
    /// O(θ²), and at a stiffness contrast of 1e3 and more that injects energy.
    pub newton_iterations: usize,
    /// A step's Newton loop stops once the backward-Euler residual
    /// `‖M(v − vₙ) − h f(v)‖` falls below this fraction of its first value.
    pub newton_tolerance: f64,
}

impl Default for EulerParams {
    fn default() -> Self {
        EulerParams {
            dt: 0.01,
            rayleigh_mass: 0.1,
            rayleigh_stiffness: 0.01,
            cg: CgParams::default(),
            newton_iterations: 4,
            newton_tolerance: 1e-3,
        }
    }
}

/// Diagnostics of one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StepResult {
    /// CG iterations summed over the Newton iterations; residual and
    /// convergence of the last solve (converged: every solve converged).
    pub cg: CgResult,
    /// Linear solves done (1 for a linearly implicit step).
    pub newton_iterations: usize,
    /// Last backward-Euler residual measured, relative to the first (0 when
    /// only one iteration ran).
    pub newton_residual: f64,
}

pub(crate) fn euler_check(n: usize, u: &[f64], v: &[f64], p: &EulerParams) -> Result<()> {
    if u.len() != n || v.len() != n {
        return Err(Error::Model(format!(
            "euler: state sizes {} {} != {n}",
            u.len(),
            v.len()
        )));
    }
    if !(p.dt > 0.0) || p.rayleigh_mass < 0.0 || p.rayleigh_stiffness < 0.0 {
        return Err(Error::Model(
            "euler: dt must be > 0 and Rayleigh coefficients >= 0".into(),
        ));
    }
    if p.newton_iterations == 0 || !(p.newton_tolerance >= 0.0) {
        return Err(Error::Model(
            "euler: newton_iterations must be >= 1 and newton_tolerance >= 0".into(),
        ));
    }
    Ok(())
}

/// One implicit Euler step: updates `u` and `v` in place. The first iteration
/// is the linearly implicit step at `uₙ`; further Newton iterations (up to
/// `p.newton_iterations`) re-linearise at the new state and correct `v` until the
/// backward-Euler residual `G(v) = M(v − vₙ) − h (f(uₙ + h v) − αMv − βK̂v)`
/// drops below `p.newton_tolerance` of its first value.
pub fn implicit_euler_step<S: Mechanical + ?Sized>(
    sys: &mut S,
    u: &mut [f64],
    v: &mut [f64],
    p: &EulerParams,
) -> Result<StepResult> {
    let n = sys.dim();
    euler_check(n, u, v, p)?;
    let h = p.dt;
    let (mc, kc) = (1.0 + h * p.rayleigh_mass, h * p.rayleigh_stiffness + h * h);
    let v0 = v.to_vec();
    let mut f = vec![0.0; n];
    let mut kv = vec![0.0; n];
    let mut out = StepResult::default();
    out.cg.converged = true;
    let mut first = 0.0;
    for k in 0..p.newton_iterations {
        sys.force(u, 1.0, &mut f);
        sys.df_du(v, &mut kv); // K v (negative semi-definite K)
        let m = sys.mass();
        let fixed = sys.fixed();
        // k = 0: rhs = h (f − α M v − β K̂ v − h K̂ v) with K̂ = −K (f at uₙ + h vₙ
        // linearised). k > 0: rhs = −G(v) at the current iterate.
        let rhs: Vec<f64> = (0..n)
            .map(|i| {
                if fixed[i] {
                    0.0
                } else if k == 0 {
                    h * (f[i] - p.rayleigh_mass * m[i] * v[i] + (p.rayleigh_stiffness + h) * kv[i])
                } else {
                    h * (f[i] - p.rayleigh_mass * m[i] * v[i] + p.rayleigh_stiffness * kv[i])
                        - m[i] * (v[i] - v0[i])
                }
            })
            .collect();
        let norm = rhs.iter().map(|x| x * x).sum::<f64>().sqrt();
        if k == 0 {
            first = norm.max(f64::MIN_POSITIVE);
        } else {
            out.newton_residual = norm / first;
            if !out.newton_residual.is_finite() {
                return Err(Error::Model(
                    "euler: Newton diverged (non-finite residual)".into(),
                ));
            }
            if out.newton_residual <= p.newton_tolerance {
                break;
            }
        }
        let pre = preconditioner(&*sys, mc, kc)?;
        let a = shifted(&*sys, mc, kc);
        let mut dv = vec![0.0; n];
        let cg = pcg(&a, &pre, &rhs, &mut dv, &p.cg)?;
        out.cg.iterations += cg.iterations;
        out.cg.residual = cg.residual;
        out.cg.converged &= cg.converged;
        out.newton_iterations += 1;
        let fixed = sys.fixed();
        for i in 0..n {
            if fixed[i] {
                v[i] = 0.0;
                u[i] = 0.0;
            } else if k == 0 {
                v[i] += dv[i];
                u[i] += h * v[i];
            } else {
                v[i] += dv[i];
                u[i] += h * dv[i];
            }
        }
    }
    Ok(out)
}

/// Static (Newton) parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticParams {
    /// The load is applied in this many equal increments.
    pub load_steps: usize,
    /// Newton iterations per load step at most.
    pub max_newton: usize,
    /// Stop when `‖f‖ ≤ tolerance · ‖f_ext‖` (force residual, free DOFs).
    pub tolerance: f64,
    pub cg: CgParams,
}

impl Default for StaticParams {
    fn default() -> Self {
        StaticParams {
            load_steps: 1,
            max_newton: 20,
            tolerance: 1e-6,
            cg: CgParams {
                tolerance: 1e-8,
                max_iterations: 5000,
                ..CgParams::default()
            },
        }
    }
}

/// Diagnostics of a static solve.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct StaticResult {
    /// Newton iterations summed over load steps.
    pub newton_iterations: usize,
    pub cg_iterations: usize,
    /// Final `‖f‖ / ‖f_ext‖` on free DOFs.
    pub residual: f64,
    pub converged: bool,
}

pub(crate) fn free_norm(f: &[f64], fixed: &[bool]) -> f64 {
    f.iter()
        .zip(fixed)
        .filter(|(_, &x)| !x)
        .map(|(v, _)| v * v)
        .sum::<f64>()
        .sqrt()
}

/// Load-stepped Newton: finds `u` with `f(u) = 0` on free DOFs, starting from
/// the given `u`. Not converging within `max_newton` per step is an error.
pub fn solve_static<S: Mechanical + ?Sized>(
    sys: &mut S,
    u: &mut [f64],
    p: &StaticParams,
) -> Result<StaticResult> {
    let n = sys.dim();
    if u.len() != n || p.load_steps == 0 {
        return Err(Error::Model(
            "static: bad state size or zero load steps".into(),
        ));
    }
    // Scale of the external load: force at u = 0 minus nothing (elastic force is zero at rest).
    let mut f = vec![0.0; n];
    let zero = vec![0.0; n];
    sys.force(&zero, 1.0, &mut f);
    let fext = free_norm(&f, sys.fixed()).max(f64::MIN_POSITIVE);
    let mut out = StaticResult::default();
    for s in 1..=p.load_steps {
        let load = s as f64 / p.load_steps as f64;
        let mut it = 0;
        loop {
            sys.force(u, load, &mut f);
            let res = free_norm(&f, sys.fixed()) / fext;
            out.residual = res;
            if res <= p.tolerance {
                break;
            }
            if it >= p.max_newton || !res.is_finite() {
                return Err(Error::Model(format!(
                    "static: Newton not converged at load step {s}/{} after {it} iterations (residual {res:.3e})",
                    p.load_steps
                )));
            }
            let fixed = sys.fixed();
            let rhs: Vec<f64> = (0..n).map(|i| if fixed[i] { 0.0 } else { f[i] }).collect();
            let pre = preconditioner(&*sys, 0.0, 1.0)?;
            let a = shifted(&*sys, 0.0, 1.0);
            let mut du = vec![0.0; n];
            let cg = pcg(&a, &pre, &rhs, &mut du, &p.cg)?;
            out.cg_iterations += cg.iterations;
            for i in 0..n {
                u[i] += du[i];
            }
            it += 1;
            out.newton_iterations += 1;
        }
    }
    out.converged = true;
    Ok(out)
}
