//! Small dense linear algebra for frame blocks (the CG itself is
//! [`crate::solve::pcg`] / [`crate::solve::GpuPcg`]). The frame model has few DOFs (tens to
//! hundreds), so blocks are dense `n×n` row-major `Vec<f64>`.

use glam::{DMat3, DVec3};

/// Inverse of a dense `n×n` block (the shared Gauss-Jordan of
/// [`crate::solve::invert_dense`]); `None` if singular.
pub fn invert(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut inv = vec![0.0; n * n];
    crate::solve::invert_dense(n, a, &mut inv)?;
    Some(inv)
}

/// `y = A x` for a dense `n×n` block.
pub fn matvec(a: &[f64], x: &[f64], y: &mut [f64]) {
    let n = x.len();
    for r in 0..n {
        y[r] = (0..n).map(|c| a[r * n + c] * x[c]).sum();
    }
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Eigen-decomposition of a symmetric 3×3 matrix (cyclic Jacobi):
/// eigenvalues and unit eigenvectors (columns).
pub fn sym_eigen(a: DMat3) -> (DVec3, DMat3) {
    let mut m = a.to_cols_array_2d(); // m[col][row], symmetric
    let mut v = DMat3::IDENTITY.to_cols_array_2d();
    for _ in 0..50 {
        let off = m[1][0].powi(2) + m[2][0].powi(2) + m[2][1].powi(2);
        if off < 1e-30 * (m[0][0].powi(2) + m[1][1].powi(2) + m[2][2].powi(2)).max(1e-300) {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = m[q][p];
            if apq.abs() < 1e-300 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let mkp = m[p][k];
                let mkq = m[q][k];
                m[p][k] = c * mkp - s * mkq;
                m[q][k] = s * mkp + c * mkq;
            }
            for k in 0..3 {
                let mpk = m[k][p];
                let mqk = m[k][q];
                m[k][p] = c * mpk - s * mqk;
                m[k][q] = s * mpk + c * mqk;
            }
            for k in 0..3 {
                let vkp = v[p][k];
                let vkq = v[q][k];
                v[p][k] = c * vkp - s * vkq;
                v[q][k] = s * vkp + c * vkq;
            }
        }
    }
    (
        DVec3::new(m[0][0], m[1][1], m[2][2]),
        DMat3::from_cols_array_2d(&v),
    )
}

/// Outcome of a CG solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CgReport {
    pub iterations: usize,
    /// Final ‖r‖ / ‖b‖ (0 when b = 0).
    pub relative_residual: f64,
    pub converged: bool,
    /// Dense factorisations done instead of CG ([`super::direct`]).
    pub factorizations: usize,
    /// Newton iterations after the linearised step (each one linear solve).
    pub newton_iterations: usize,
}
