//! Linear blend skinning (eq. 5.1) in A-form: `p = Σ w_i A_i y_i*`,
//! `F = dp/dp̄ = Σ A_i G_i` with the constant `G_i` of
//! [`super::basis::blend_matrix`], hence `∂F/∂A_i = (·) G_i` exactly and the
//! elastic force on frame i is `−v P G_iᵀ` (eq. 5.18).

use super::basis;
use super::state::FrameState;
use glam::{DMat3, DVec3};

/// `A (3×d) · G (d×3)`: each row of `F` is `Σ_c A[r][c] G[c]`, summed in
/// `c` order (row vectors, no per-entry branch: the hot loop of every force
/// and stiffness pass).
pub fn a_times_g(a: &[f64], g: &[f64], d: usize) -> DMat3 {
    let (a, g) = (&a[..3 * d], &g[..3 * d]);
    let row = |r: usize| {
        let ar = &a[r * d..r * d + d];
        let mut x = DVec3::ZERO;
        for (c, &arc) in ar.iter().enumerate() {
            x += DVec3::new(g[c * 3], g[c * 3 + 1], g[c * 3 + 2]) * arc;
        }
        x
    };
    DMat3::from_cols(row(0), row(1), row(2)).transpose()
}

/// `out += s · P Gᵀ` (3×d, row-major).
pub fn add_p_gt(p: DMat3, g: &[f64], d: usize, s: f64, out: &mut [f64]) {
    for r in 0..3 {
        let row = p.row(r);
        for c in 0..d {
            out[r * d + c] += s * (row.x * g[c * 3] + row.y * g[c * 3 + 1] + row.z * g[c * 3 + 2]);
        }
    }
}

/// Skinned position of rest point `x` with influences `(frame, w)`.
pub fn position(state: &FrameState, x: DVec3, infl: &[(u32, f64)]) -> DVec3 {
    let d = state.d();
    let mut p = DVec3::ZERO;
    for &(f, w) in infl {
        let b = basis::values(d, x - state.rest[f as usize]);
        let a = state.a_of(f as usize);
        for r in 0..3 {
            let mut s = 0.0;
            for c in 0..d {
                s += a[r * d + c] * b[c];
            }
            p[r] += w * s;
        }
    }
    p
}

/// `out_i += w_i f y_i*ᵀ`: an A-form force for a point force `f` at rest point
/// `x` (eq. 5.21, `Jᵀ f`), one `3*d` block per influence, in `infl` order.
pub fn point_force_a(state: &FrameState, x: DVec3, infl: &[(u32, f64)], f: DVec3) -> Vec<Vec<f64>> {
    let d = state.d();
    infl.iter()
        .map(|&(fr, w)| {
            let b = basis::values(d, x - state.rest[fr as usize]);
            let mut out = vec![0.0; 3 * d];
            for r in 0..3 {
                for c in 0..d {
                    out[r * d + c] = w * f[r] * b[c];
                }
            }
            out
        })
        .collect()
}
