//! Rotation part of a deformation gradient, robust near and through inversion.
//!
//! Iterative method of Müller et al. 2016 ("A robust method to extract the
//! rotational part of deformations"): it maximises `tr(RᵀF)` over rotations by
//! quaternion updates, so it always returns a proper rotation, needs no SVD,
//! equals the polar rotation when `det F > 0`, and degrades gracefully when an
//! element is flat or inverted (where the polar decomposition is undefined). The
//! same iteration runs in WGSL, warm-started from the previous step's rotation;
//! the CPU takes exact Newton steps near the optimum ([`rotation`]), which
//! reach the same fixed point in fewer iterations.

use glam::{DMat3, DQuat, DVec3};

/// Maximum iterations on the CPU (converges in a few from a warm start).
pub const MAX_ITER: usize = 60;

/// Müller steps longer than this (radians) are taken as they are: the
/// Newton step's quadratic model is only trusted near the optimum.
const NEWTON_RADIUS: f64 = 0.25;

/// The rotation `R` maximising `tr(RᵀF)`, starting from `guess`.
///
/// Müller's step `ω = Σ rᵢ×fᵢ / tr(B)` (`B = F Rᵀ`) takes the Hessian of
/// `tr(RᵀF)` in a world rotation, `H = tr(B) I − sym(B)`, as `tr(B) I`: near
/// `F = I` it cuts the error only 3× per iteration (22 iterations per call
/// on the demo steak, 40% of a frame step). Near the optimum, where `H` is
/// positive definite, the exact Newton step `H⁻¹ Σ rᵢ×fᵢ` converges
/// quadratically to the same maximiser (3–4 iterations); elsewhere (far,
/// flat or inverted) Müller's step is kept, as robust as before.
pub fn rotation(f: DMat3, guess: DQuat) -> DQuat {
    let mut q = guess.normalize();
    if !q.is_finite() {
        q = DQuat::IDENTITY;
    }
    let tiny = 1e-12
        * (1.0 + f.x_axis.length_squared() + f.y_axis.length_squared() + f.z_axis.length_squared());
    for _ in 0..MAX_ITER {
        let r = DMat3::from_quat(q);
        let num: DVec3 =
            r.x_axis.cross(f.x_axis) + r.y_axis.cross(f.y_axis) + r.z_axis.cross(f.z_axis);
        let tr = r.x_axis.dot(f.x_axis) + r.y_axis.dot(f.y_axis) + r.z_axis.dot(f.z_axis);
        let mut omega = num / (tr.abs() + tiny);
        if omega.length() < NEWTON_RADIUS {
            if let Some(step) = newton_step(f * r.transpose(), tr, num) {
                omega = step;
            }
        }
        let w = omega.length();
        if w < 1e-15 {
            break;
        }
        q = (DQuat::from_axis_angle(omega / w, w) * q).normalize();
    }
    q
}

/// `H⁻¹ g` with `H = tr(B) I − sym(B)` when `H` is well inside the positive
/// definite cone (every leading minor above `1e-3` of its scale), else `None`.
fn newton_step(b: DMat3, tr: f64, g: DVec3) -> Option<DVec3> {
    let s = (b + b.transpose()) * 0.5;
    let h = DMat3::IDENTITY * tr - s;
    let scale = tr.abs().max(f64::MIN_POSITIVE);
    let (m1, m2) = (
        h.x_axis.x,
        h.x_axis.x * h.y_axis.y - h.x_axis.y * h.y_axis.x,
    );
    let m3 = h.determinant();
    let ok = m1 > 1e-3 * scale && m2 > 1e-3 * scale * scale && m3 > 1e-3 * scale * scale * scale;
    ok.then(|| h.inverse() * g).filter(|x| x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn recovers_rotation_of_stretched_rotation() {
        let r = DQuat::from_scaled_axis(DVec3::new(0.3, -1.2, 0.7));
        let u = DMat3::from_cols(
            DVec3::new(1.2, 0.1, 0.0),
            DVec3::new(0.1, 0.9, 0.05),
            DVec3::new(0.0, 0.05, 1.1),
        );
        let f = DMat3::from_quat(r) * u;
        let q = rotation(f, DQuat::IDENTITY);
        let d = DMat3::from_quat(q) - DMat3::from_quat(r);
        assert!(d.abs().to_cols_array().iter().all(|v| *v < 1e-10));
    }
    #[test]
    fn inverted_gives_a_rotation() {
        let f = DMat3::from_diagonal(DVec3::new(1.0, 1.0, -0.2));
        let q = rotation(f, DQuat::IDENTITY);
        assert!((DMat3::from_quat(q).determinant() - 1.0).abs() < 1e-12);
        let flat = DMat3::from_diagonal(DVec3::new(1.0, 1.0, 0.0));
        assert!(rotation(flat, DQuat::IDENTITY).is_finite());
    }
    /// Müller's plain iteration, run to its fixed point: the reference the
    /// Newton-accelerated one must reproduce.
    fn muller(f: DMat3, mut q: DQuat) -> DQuat {
        for _ in 0..2000 {
            let r = DMat3::from_quat(q);
            let num =
                r.x_axis.cross(f.x_axis) + r.y_axis.cross(f.y_axis) + r.z_axis.cross(f.z_axis);
            let den = (r.x_axis.dot(f.x_axis) + r.y_axis.dot(f.y_axis) + r.z_axis.dot(f.z_axis))
                .abs()
                + 1e-12;
            let om = num / den;
            if om.length() < 1e-15 {
                break;
            }
            q = (DQuat::from_axis_angle(om / om.length(), om.length()) * q).normalize();
        }
        q
    }
    #[test]
    fn same_maximiser_as_mullers_iteration() {
        let r = DMat3::from_quat(DQuat::from_scaled_axis(DVec3::new(0.4, 0.9, -0.3)));
        let cases = [
            DMat3::IDENTITY,
            DMat3::from_cols(
                DVec3::new(1.01, 0.003, 0.0),
                DVec3::new(-0.002, 0.99, 0.01),
                DVec3::new(0.0, 0.004, 1.02),
            ),
            DMat3::from_diagonal(DVec3::new(3.0, 0.2, 0.05)),
            DMat3::from_diagonal(DVec3::new(1.0, 1.0, -0.2)),
            DMat3::from_diagonal(DVec3::new(1.0, 0.7, 1e-9)),
        ];
        for u in cases {
            let f = r * u;
            for g in [
                DQuat::IDENTITY,
                DQuat::from_scaled_axis(DVec3::new(0.38, 0.92, -0.31)),
            ] {
                let (a, b) = (rotation(f, g), muller(f, g));
                let d = DMat3::from_quat(a) - DMat3::from_quat(b);
                let err = d
                    .abs()
                    .to_cols_array()
                    .iter()
                    .fold(0.0f64, |x, v| x.max(*v));
                assert!(err < 1e-9, "F = {f:?}, guess {g:?}: {err:e}");
            }
        }
    }
}
