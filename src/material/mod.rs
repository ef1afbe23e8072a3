//! Constitutive chain of the frame model (thesis §5.5): deformation gradient
//! `F` → strain measure `ε` → stress `σ = ∂Ψ/∂ε` → first Piola stress
//! `P = ∂Ψ/∂F`, each link with its own directional derivative, so any strain
//! measure combines with any law (eq. 5.18-5.19).
//!
//! ```
//! use glam::DMat3;
//! use voxframe::material::{point_stress, Law, LawParams, StrainMeasure};
//! let p = LawParams::from_young(1e6, 0.3);
//! let f = DMat3::from_diagonal(glam::DVec3::new(1.01, 1.0, 1.0));
//! let s = point_stress(StrainMeasure::GreenLagrange, Law::Hooke, &p, f, glam::DQuat::IDENTITY);
//! assert!(s.energy > 0.0);
//! ```

pub mod law;
pub mod polar;
pub mod strain;

pub use law::{Law, LawParams};
pub use strain::{StrainEval, StrainMeasure};

use glam::{DMat3, DQuat};

/// Result of the chain at one point.
#[derive(Clone, Copy, Debug)]
pub struct PointStress {
    /// Strain-energy density Ψ (J/m³).
    pub energy: f64,
    /// First Piola-Kirchhoff stress `P = ∂Ψ/∂F`.
    pub piola: DMat3,
    /// Stress conjugate to the strain measure, `σ = ∂Ψ/∂ε`.
    pub sigma: DMat3,
    /// The strain evaluation (holds the rotation for corotational strain).
    pub strain: StrainEval,
}

/// Runs `F → ε → σ → P` at one point. `rot_guess` warm-starts the polar
/// rotation of the corotational measure (ignored otherwise).
pub fn point_stress(
    measure: StrainMeasure,
    law: Law,
    params: &LawParams,
    f: DMat3,
    rot_guess: DQuat,
) -> PointStress {
    let strain = StrainEval::new(measure, f, rot_guess);
    let sigma = law::stress(law, params, &strain);
    PointStress {
        energy: law::energy(law, params, &strain),
        piola: strain.pull(sigma),
        sigma,
        strain,
    }
}

/// Directional derivative `δP` of the first Piola stress for a change `δF`.
/// `geometric` adds the change of direction `δ(∂ε/∂F)ᵀσ` (eq. 5.19, second
/// term; for corotational strain also the rotation's effect on δε), making the
/// tangent exact; it can be indefinite under compression, so it is off by
/// default in the solvers.
pub fn piola_delta(
    law: Law,
    params: &LawParams,
    ps: &PointStress,
    df: DMat3,
    geometric: bool,
) -> DMat3 {
    let de = if geometric {
        ps.strain.push_exact(df)
    } else {
        ps.strain.push(df)
    };
    let ds = law::stress_delta(law, params, &ps.strain, de);
    let mut dp = ps.strain.pull(ds);
    if geometric {
        dp += ps.strain.geometric(df, ps.sigma);
    }
    dp
}

/// Frobenius product `A : B`.
#[inline]
pub fn ddot(a: DMat3, b: DMat3) -> f64 {
    a.x_axis.dot(b.x_axis) + a.y_axis.dot(b.y_axis) + a.z_axis.dot(b.z_axis)
}

/// Symmetric part `(A + Aᵀ)/2`.
#[inline]
pub fn sym(a: DMat3) -> DMat3 {
    (a + a.transpose()) * 0.5
}
