//! Rotation part of a deformation gradient, robust near and through inversion.
//!
//! Iterative method of Müller et al. 2016 ("A robust method to extract the
//! rotational part of deformations"): it maximises `tr(RᵀF)` over rotations by
//! quaternion updates, so it always returns a proper rotation, needs no SVD,
//! equals the polar rotation when `det F > 0`, and degrades gracefully when an
//! element is flat or inverted (where the polar decomposition is undefined). The
//! same iteration runs in WGSL, warm-started from the previous step's rotation.

use glam::{DMat3, DQuat, DVec3};

/// Maximum iterations on the CPU (converges in a few from a warm start).
pub const MAX_ITER: usize = 60;

/// The rotation `R` maximising `tr(RᵀF)`, starting from `guess`.
pub fn rotation(f: DMat3, guess: DQuat) -> DQuat {
    let mut q = guess.normalize();
    if !q.is_finite() {
        q = DQuat::IDENTITY;
    }
    for _ in 0..MAX_ITER {
        let r = DMat3::from_quat(q);
        let num: DVec3 =
            r.x_axis.cross(f.x_axis) + r.y_axis.cross(f.y_axis) + r.z_axis.cross(f.z_axis);
        let den = (r.x_axis.dot(f.x_axis) + r.y_axis.dot(f.y_axis) + r.z_axis.dot(f.z_axis)).abs()
            + 1e-12
                * (1.0
                    + f.x_axis.length_squared()
                    + f.y_axis.length_squared()
                    + f.z_axis.length_squared());
        let omega = num / den;
        let w = omega.length();
        if w < 1e-15 {
            break;
        }
        q = (DQuat::from_axis_angle(omega / w, w) * q).normalize();
    }
    q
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
}
