//! Polynomial bases of linear blend skinning (eq. 5.1) in frame-local
//! coordinates `y = p̄ − x̄_i`: `[1, x, y, z]` (rigid, affine) and
//! `[1, x, y, z, x², y², z², xy, yz, zx]` (quadratic).

use glam::DVec3;

/// Basis values `y*` (first `d` entries used).
pub fn values(d: usize, y: DVec3) -> [f64; 10] {
    let mut b = [0.0; 10];
    b[0] = 1.0;
    b[1] = y.x;
    b[2] = y.y;
    b[3] = y.z;
    if d == 10 {
        b[4] = y.x * y.x;
        b[5] = y.y * y.y;
        b[6] = y.z * y.z;
        b[7] = y.x * y.y;
        b[8] = y.y * y.z;
        b[9] = y.z * y.x;
    }
    b
}

/// Basis gradients `∂y*_c/∂p̄` (first `d` rows used).
pub fn gradients(d: usize, y: DVec3) -> [DVec3; 10] {
    let mut g = [DVec3::ZERO; 10];
    g[1] = DVec3::X;
    g[2] = DVec3::Y;
    g[3] = DVec3::Z;
    if d == 10 {
        g[4] = DVec3::new(2.0 * y.x, 0.0, 0.0);
        g[5] = DVec3::new(0.0, 2.0 * y.y, 0.0);
        g[6] = DVec3::new(0.0, 0.0, 2.0 * y.z);
        g[7] = DVec3::new(y.y, y.x, 0.0);
        g[8] = DVec3::new(0.0, y.z, y.y);
        g[9] = DVec3::new(y.z, 0.0, y.x);
    }
    g
}

/// The constant per-sample matrix `G_i = y* ∇w_iᵀ + w_i ∂y*/∂p̄` (d rows of 3)
/// such that `F = Σ_i A_i G_i` (linear blending): rows flattened `[c*3 + k]`.
pub fn blend_matrix(d: usize, y: DVec3, w: f64, grad: DVec3) -> Vec<f64> {
    let v = values(d, y);
    let g = gradients(d, y);
    let mut out = vec![0.0; 3 * d];
    for c in 0..d {
        let row = grad * v[c] + g[c] * w;
        out[c * 3] = row.x;
        out[c * 3 + 1] = row.y;
        out[c * 3 + 2] = row.z;
    }
    out
}
