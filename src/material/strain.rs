//! Strain measures and their derivatives (§5.5.1).
//!
//! - Green-Lagrange `E = (FᵀF − I)/2`: `δE = sym(FᵀδF)`, `P = Fσ`,
//!   geometric term `δF σ`.
//! - Corotational `ε = sym(RᵀF) − I`, `R` from [`super::polar`]: `δε = sym(RᵀδF)`,
//!   `P = Rσ`. For isotropic laws `P = Rσ` is the exact gradient of the energy
//!   (`σU` is symmetric). The tangent by default keeps `R` fixed, as the thesis
//!   does (§6.1.2); with the geometric term it is exact: `δR = R[ω]×` with
//!   `ω = 2 (tr U·I − U)⁻¹ axial(skew(RᵀδF))`, `δU = sym(RᵀδF) − sym([ω]×U)`,
//!   `δP = R[ω]×σ + R δσ(δU)`.
//!
//! Invariant-based laws need the right Cauchy-Green tensor the strain implies:
//! `C = I + 2E` (Green-Lagrange) and `C = U² = (I + ε)²` (corotational), with
//! `J = det F` resp. `det U` (signed, so inversion is penalised).

use super::{ddot, sym};
use glam::{DMat3, DQuat, DVec3};

/// Strain measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainMeasure {
    /// Green-Lagrange `(FᵀF − I)/2`.
    GreenLagrange,
    /// Corotational `sym(RᵀF) − I`.
    #[default]
    Corotational,
}

/// A strain measure evaluated at one `F`.
#[derive(Clone, Copy, Debug)]
pub struct StrainEval {
    pub measure: StrainMeasure,
    pub f: DMat3,
    /// Rotation (identity for Green-Lagrange).
    pub rot: DQuat,
    r: DMat3,
    /// The strain tensor ε (symmetric).
    pub eps: DMat3,
    /// Signed volume ratio.
    pub j: f64,
}

impl StrainEval {
    pub fn new(measure: StrainMeasure, f: DMat3, rot_guess: DQuat) -> Self {
        match measure {
            StrainMeasure::GreenLagrange => StrainEval {
                measure,
                f,
                rot: DQuat::IDENTITY,
                r: DMat3::IDENTITY,
                eps: (f.transpose() * f - DMat3::IDENTITY) * 0.5,
                j: f.determinant(),
            },
            StrainMeasure::Corotational => {
                let rot = super::polar::rotation(f, rot_guess);
                let r = DMat3::from_quat(rot);
                let u = sym(r.transpose() * f);
                StrainEval {
                    measure,
                    f,
                    rot,
                    r,
                    eps: u - DMat3::IDENTITY,
                    j: u.determinant(),
                }
            }
        }
    }
    /// A Green-Lagrange evaluation whose strain is `E(F) + e` (an enhanced
    /// assumed strain, `frames::enhanced`), with the volume ratio the strain
    /// implies, `J = sign(det F) √det(I + 2(E + e))` (`det F` when `e = 0`);
    /// `push`, `pull` and `geometric` keep using `F`, the compatible part.
    pub fn enhanced(&self, e: DMat3) -> StrainEval {
        let eps = self.eps + e;
        let c = DMat3::IDENTITY + eps * 2.0;
        let j = c.determinant().max(0.0).sqrt() * self.j.signum();
        StrainEval { eps, j, ..*self }
    }
    /// Rotation matrix (identity for Green-Lagrange).
    pub fn r(&self) -> DMat3 {
        self.r
    }
    /// `δε = (∂ε/∂F) δF`.
    pub fn push(&self, df: DMat3) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => sym(self.f.transpose() * df),
            StrainMeasure::Corotational => sym(self.r.transpose() * df),
        }
    }
    /// Rotation rate `ω` of the polar rotation for a change `δF` (corotational).
    pub fn rotation_rate(&self, df: DMat3) -> DVec3 {
        let u = DMat3::IDENTITY + self.eps;
        let w = self.r.transpose() * df;
        let sk = (w - w.transpose()) * 0.5;
        let ax = DVec3::new(sk.y_axis.z, sk.z_axis.x, sk.x_axis.y);
        let tr = u.x_axis.x + u.y_axis.y + u.z_axis.z;
        let a = DMat3::IDENTITY * tr - u;
        if a.determinant().abs() < 1e-12 {
            return DVec3::ZERO;
        }
        a.inverse() * ax * 2.0
    }
    /// Exact `δε` including the change of rotation (corotational); equals
    /// [`Self::push`] for Green-Lagrange.
    pub fn push_exact(&self, df: DMat3) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => self.push(df),
            StrainMeasure::Corotational => {
                let u = DMat3::IDENTITY + self.eps;
                let wx = crate::frames::mass::skew(self.rotation_rate(df));
                sym(self.r.transpose() * df) - sym(wx * u)
            }
        }
    }
    /// `P = (∂ε/∂F)ᵀ σ` for symmetric σ.
    pub fn pull(&self, sigma: DMat3) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => self.f * sigma,
            StrainMeasure::Corotational => self.r * sigma,
        }
    }
    /// `δ(∂ε/∂F)ᵀ σ`: the change of direction — `δF σ` (Green-Lagrange),
    /// `R[ω]×σ` (corotational, change of rotation).
    pub fn geometric(&self, df: DMat3, sigma: DMat3) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => df * sigma,
            StrainMeasure::Corotational => {
                self.r * crate::frames::mass::skew(self.rotation_rate(df)) * sigma
            }
        }
    }
    /// Right Cauchy-Green tensor implied by the strain.
    pub fn cauchy_green(&self) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => DMat3::IDENTITY + self.eps * 2.0,
            StrainMeasure::Corotational => {
                let u = DMat3::IDENTITY + self.eps;
                u * u
            }
        }
    }
    /// `δC` for a strain change `δε`.
    pub fn cauchy_green_delta(&self, de: DMat3) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => de * 2.0,
            StrainMeasure::Corotational => {
                let u = DMat3::IDENTITY + self.eps;
                de * u + u * de
            }
        }
    }
    /// `σ = (∂C/∂ε)ᵀ X` for `X = ∂Ψ/∂C` (symmetric).
    pub fn from_cauchy_green(&self, x: DMat3) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => x * 2.0,
            StrainMeasure::Corotational => {
                let u = DMat3::IDENTITY + self.eps;
                x * u + u * x
            }
        }
    }
    /// Curvature of `C(ε)`: `δ[(∂C/∂ε)ᵀ] X` for fixed X.
    pub fn from_cauchy_green_curvature(&self, x: DMat3, de: DMat3) -> DMat3 {
        match self.measure {
            StrainMeasure::GreenLagrange => DMat3::ZERO,
            StrainMeasure::Corotational => x * de + de * x,
        }
    }
    /// Squared norm of the strain (diagnostic).
    pub fn norm2(&self) -> f64 {
        ddot(self.eps, self.eps)
    }
}
