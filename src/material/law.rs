//! Constitutive laws `Ψ(ε)` with stress `σ = ∂Ψ/∂ε` and its directional
//! derivative (§5.5.2-5.5.4).
//!
//! - [`Law::Hooke`]: `Ψ = μ ε:ε + λ/2 (tr ε)²` — St Venant-Kirchhoff on
//!   Green-Lagrange strain, linear corotational on corotational strain.
//! - [`Law::Volume`]: `Ψ = κ/2 (J − 1)²` alone (§5.5.4).
//! - [`Law::NeoHookean`]: `C10 (Ī1 − 3) + κ/2 (J − 1)²`, `C10 = μ/2`.
//! - [`Law::MooneyRivlin`]: `C10 (Ī1 − 3) + C01 (Ī2 − 3) + κ/2 (J − 1)²` with the
//!   isochoric invariants of eq. 5.20, `C01 = f μ/2`, `C10 = (1 − f) μ/2`.
//!
//! Invariant laws work on the Cauchy-Green tensor the strain measure implies
//! ([`StrainEval::cauchy_green`]), so they combine with either measure. Any law
//! may add an extra volume term `extra_kappa/2 (J − 1)²`.

use super::strain::StrainEval;
use super::{ddot, sym};
use glam::DMat3;

/// Constitutive law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    #[default]
    Hooke,
    Volume,
    NeoHookean,
    MooneyRivlin,
}

/// Per-point material parameters (Pa).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawParams {
    pub lambda: f64,
    pub mu: f64,
    /// Bulk modulus κ of the volume term.
    pub kappa: f64,
    /// Mooney-Rivlin share `f` of μ carried by the Ī2 term.
    pub mr_fraction: f64,
    /// Extra volume-term stiffness added to any law.
    pub extra_kappa: f64,
}

impl LawParams {
    /// From Young's modulus and Poisson's ratio; κ = λ + 2μ/3, f = 0.3.
    pub fn from_young(e: f64, nu: f64) -> Self {
        let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let mu = e / (2.0 * (1.0 + nu));
        LawParams {
            lambda,
            mu,
            kappa: lambda + 2.0 * mu / 3.0,
            mr_fraction: 0.3,
            extra_kappa: 0.0,
        }
    }
}

struct Inv {
    c: DMat3,
    ci: DMat3,
    i1: f64,
    i2: f64,
    j: f64,
    s23: f64, // |J|^(-2/3)
}

fn invariants(se: &StrainEval) -> Inv {
    let c = se.cauchy_green();
    let det = c.determinant();
    let ci = if det.abs() > 1e-30 {
        c.inverse()
    } else {
        DMat3::IDENTITY
    };
    let i1 = c.x_axis.x + c.y_axis.y + c.z_axis.z;
    let i2 = 0.5 * (i1 * i1 - ddot(c, c));
    let ja = se.j.abs().max(1e-12);
    Inv {
        c,
        ci,
        i1,
        i2,
        j: se.j,
        s23: ja.powf(-2.0 / 3.0),
    }
}

fn c10_c01(law: Law, p: &LawParams) -> (f64, f64) {
    match law {
        Law::NeoHookean => (0.5 * p.mu, 0.0),
        Law::MooneyRivlin => (
            (1.0 - p.mr_fraction) * 0.5 * p.mu,
            p.mr_fraction * 0.5 * p.mu,
        ),
        _ => (0.0, 0.0),
    }
}

fn kappa(law: Law, p: &LawParams) -> f64 {
    let base = match law {
        Law::Hooke => 0.0,
        _ => p.kappa,
    };
    base + p.extra_kappa
}

/// The law as coefficients `[λ, μ, C10, C01, κ]`: `Ψ = μ ε:ε + λ/2 (tr ε)²
/// + C10 (Ī1 − 3) + C01 (Ī2 − 3) + κ/2 (J − 1)²` (absent terms are 0; κ
/// includes `extra_kappa`). The GPU kernels evaluate this form.
pub fn coefficients(law: Law, p: &LawParams) -> [f64; 5] {
    let (lambda, mu) = if law == Law::Hooke {
        (p.lambda, p.mu)
    } else {
        (0.0, 0.0)
    };
    let (c10, c01) = c10_c01(law, p);
    [lambda, mu, c10, c01, kappa(law, p)]
}

fn tr(a: DMat3) -> f64 {
    a.x_axis.x + a.y_axis.y + a.z_axis.z
}

/// Strain-energy density Ψ.
pub fn energy(law: Law, p: &LawParams, se: &StrainEval) -> f64 {
    let e = se.eps;
    let mut w = 0.0;
    if law == Law::Hooke {
        w += p.mu * ddot(e, e) + 0.5 * p.lambda * tr(e).powi(2);
    }
    let (c10, c01) = c10_c01(law, p);
    let k = kappa(law, p);
    if c10 != 0.0 || c01 != 0.0 || k != 0.0 {
        let v = invariants(se);
        w += c10 * (v.s23 * v.i1 - 3.0) + c01 * (v.s23 * v.s23 * v.i2 - 3.0);
        w += 0.5 * k * (v.j - 1.0).powi(2);
    }
    w
}

/// `X = ∂Ψ/∂C` of the invariant part.
fn dpsi_dc(v: &Inv, c10: f64, c01: f64, k: f64) -> DMat3 {
    let i = DMat3::IDENTITY;
    let a = (i - v.ci * (v.i1 / 3.0)) * v.s23;
    let b = (i * v.i1 - v.c - v.ci * (2.0 / 3.0 * v.i2)) * (v.s23 * v.s23);
    let cc = v.ci * (0.5 * v.j);
    a * c10 + b * c01 + cc * (k * (v.j - 1.0))
}

fn dpsi_dc_delta(v: &Inv, c10: f64, c01: f64, k: f64, dc: DMat3) -> DMat3 {
    let i = DMat3::IDENTITY;
    let g = ddot(v.ci, dc);
    let dci = -(v.ci * dc * v.ci);
    let di1 = tr(dc);
    let di2 = v.i1 * di1 - ddot(v.c, dc);
    let dj = 0.5 * v.j * g;
    let a = (i - v.ci * (v.i1 / 3.0)) * v.s23;
    let b = (i * v.i1 - v.c - v.ci * (2.0 / 3.0 * v.i2)) * (v.s23 * v.s23);
    let cc = v.ci * (0.5 * v.j);
    let da = a * (-g / 3.0) + (v.ci * (-di1 / 3.0) + dci * (-v.i1 / 3.0)) * v.s23;
    let db = b * (-2.0 * g / 3.0)
        + (i * di1 - dc - v.ci * (2.0 / 3.0 * di2) - dci * (2.0 / 3.0 * v.i2)) * (v.s23 * v.s23);
    let dcc = v.ci * (0.5 * dj) + dci * (0.5 * v.j);
    da * c10 + db * c01 + dcc * (k * (v.j - 1.0)) + cc * (k * dj)
}

/// Stress `σ = ∂Ψ/∂ε` (symmetric).
pub fn stress(law: Law, p: &LawParams, se: &StrainEval) -> DMat3 {
    let e = se.eps;
    let mut s = DMat3::ZERO;
    if law == Law::Hooke {
        s += e * (2.0 * p.mu) + DMat3::IDENTITY * (p.lambda * tr(e));
    }
    let (c10, c01) = c10_c01(law, p);
    let k = kappa(law, p);
    if c10 != 0.0 || c01 != 0.0 || k != 0.0 {
        let v = invariants(se);
        s += se.from_cauchy_green(sym(dpsi_dc(&v, c10, c01, k)));
    }
    s
}

/// `δσ` for a strain change `δε`.
pub fn stress_delta(law: Law, p: &LawParams, se: &StrainEval, de: DMat3) -> DMat3 {
    let mut s = DMat3::ZERO;
    if law == Law::Hooke {
        s += de * (2.0 * p.mu) + DMat3::IDENTITY * (p.lambda * tr(de));
    }
    let (c10, c01) = c10_c01(law, p);
    let k = kappa(law, p);
    if c10 != 0.0 || c01 != 0.0 || k != 0.0 {
        let v = invariants(se);
        let dc = se.cauchy_green_delta(de);
        let x = sym(dpsi_dc(&v, c10, c01, k));
        let dx = sym(dpsi_dc_delta(&v, c10, c01, k, dc));
        s += se.from_cauchy_green(dx) + se.from_cauchy_green_curvature(x, de);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{piola_delta, point_stress, StrainMeasure};
    use glam::{DQuat, DVec3};

    fn f0() -> DMat3 {
        DMat3::from_cols(
            DVec3::new(1.05, 0.02, -0.03),
            DVec3::new(0.01, 0.97, 0.04),
            DVec3::new(0.02, -0.01, 1.03),
        )
    }

    /// P is the gradient of Ψ and δP the derivative of P, for every combination
    /// (central differences, relative error 1e-6).
    #[test]
    fn piola_and_tangent_match_finite_differences() {
        let p = LawParams {
            extra_kappa: 1e5,
            ..LawParams::from_young(1e6, 0.3)
        };
        for m in [StrainMeasure::GreenLagrange, StrainMeasure::Corotational] {
            for law in [Law::Hooke, Law::Volume, Law::NeoHookean, Law::MooneyRivlin] {
                let f = f0();
                let ps = point_stress(m, law, &p, f, DQuat::IDENTITY);
                let df = DMat3::from_cols(
                    DVec3::new(0.3, -0.2, 0.1),
                    DVec3::new(0.05, 0.4, -0.3),
                    DVec3::new(-0.1, 0.2, 0.25),
                );
                let h = 1e-6;
                let ep = point_stress(m, law, &p, f + df * h, ps.strain.rot);
                let em = point_stress(m, law, &p, f - df * h, ps.strain.rot);
                let fd_e = (ep.energy - em.energy) / (2.0 * h);
                let an_e = ddot(ps.piola, df);
                assert!(
                    (fd_e - an_e).abs() <= 1e-6 * an_e.abs().max(1.0),
                    "{m:?} {law:?} {fd_e} {an_e}"
                );
                let fd_p = (ep.piola - em.piola) * (0.5 / h);
                let an_p = piola_delta(law, &p, &ps, df, true);
                let err = (fd_p - an_p)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .cloned()
                    .fold(0.0, f64::max);
                let scale = an_p
                    .abs()
                    .to_cols_array()
                    .iter()
                    .cloned()
                    .fold(1.0, f64::max);
                assert!(err <= 1e-5 * scale, "{m:?} {law:?} err {err} scale {scale}");
            }
        }
    }

    /// Corotational tangent at a pure stretch (R = I, dR = 0 to first order for
    /// symmetric δF) matches finite differences.
    #[test]
    fn corotational_tangent_symmetric_direction() {
        let p = LawParams::from_young(1e6, 0.3);
        let f = DMat3::from_diagonal(DVec3::new(1.04, 0.98, 1.01));
        let df = DMat3::from_diagonal(DVec3::new(0.2, -0.1, 0.3));
        for law in [Law::Hooke, Law::Volume, Law::NeoHookean, Law::MooneyRivlin] {
            let ps = point_stress(StrainMeasure::Corotational, law, &p, f, DQuat::IDENTITY);
            let h = 1e-6;
            let ep = point_stress(
                StrainMeasure::Corotational,
                law,
                &p,
                f + df * h,
                DQuat::IDENTITY,
            );
            let em = point_stress(
                StrainMeasure::Corotational,
                law,
                &p,
                f - df * h,
                DQuat::IDENTITY,
            );
            let fd = (ep.piola - em.piola) * (0.5 / h);
            let an = piola_delta(law, &p, &ps, df, false);
            let err = (fd - an)
                .abs()
                .to_cols_array()
                .iter()
                .cloned()
                .fold(0.0, f64::max);
            assert!(
                err < 1e-5 * an.abs().to_cols_array().iter().cloned().fold(1.0, f64::max),
                "{law:?}"
            );
        }
    }
}
