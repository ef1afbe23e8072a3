//! St Venant-Kirchhoff on fine voxels (CPU, f64): `E = (FᵀF − I)/2`,
//! `S = λ tr(E) I + 2μ E`, `P = F S`, `f_k = −Σ_g w_g h³ P ∇N_k(g)`, and its
//! directional derivative `dP = dF S + F dS`, `dS = λ tr(dE) I + 2μ dE`,
//! `dE = sym(Fᵀ dF)`. Each link is its own function.

use super::gather::{per_element, sum_elements};
use super::hex::{self, M3};
use super::model::HexModel;

/// `F = I + Σ u_k ⊗ ∇N_k` (or `dF` without the identity).
pub(super) fn gradient(x: &[[f64; 3]; 8], g: &[[f64; 3]; 8], h: f64, identity: bool) -> M3 {
    let mut f = if identity {
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    } else {
        [0.0; 9]
    };
    for k in 0..8 {
        for a in 0..3 {
            for b in 0..3 {
                f[a * 3 + b] += x[k][a] * g[k][b] / h;
            }
        }
    }
    f
}

fn transpose(a: &M3) -> M3 {
    [a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]]
}

/// Green-Lagrange strain.
pub fn green_strain(f: &M3) -> M3 {
    let mut e = hex::mul(&transpose(f), f);
    for i in 0..3 {
        e[i * 4] -= 1.0;
    }
    e.map(|v| 0.5 * v)
}

/// Second Piola-Kirchhoff stress of St Venant-Kirchhoff.
pub fn stress(e: &M3, lambda: f64, mu: f64) -> M3 {
    let tr = e[0] + e[4] + e[8];
    let mut s = e.map(|v| 2.0 * mu * v);
    for i in 0..3 {
        s[i * 4] += lambda * tr;
    }
    s
}

pub(super) fn nodal(model: &HexModel, e: usize, w: &[f64]) -> [[f64; 3]; 8] {
    let el = &model.topology().elements[e];
    let mut x = [[0.0; 3]; 8];
    for k in 0..8 {
        let n = el.nodes[k] as usize;
        x[k] = [w[3 * n], w[3 * n + 1], w[3 * n + 2]];
    }
    x
}

/// Subtracts `scale · P ∇N_k` from the element's corner values `out` (24).
pub(super) fn scatter(p: &M3, g: &[[f64; 3]; 8], scale: f64, out: &mut [f64]) {
    for k in 0..8 {
        for a in 0..3 {
            let v: f64 = (0..3).map(|b| p[a * 3 + b] * g[k][b]).sum();
            out[3 * k + a] -= scale * v;
        }
    }
}

/// Adds the elastic force at `u` into `f`.
pub fn force(model: &HexModel, u: &[f64], f: &mut [f64]) {
    let h = model.size;
    let local = per_element(model.element_count(), 3, |e, out| {
        let v = model.topology().elements[e].voxels[0] as usize;
        let (l, m) = (model.material.lambda[v], model.material.mu[v]);
        let x = nodal(model, e, u);
        for gp in hex::gauss_points() {
            let g = hex::gradients(gp);
            let fm = gradient(&x, &g, h, true);
            let s = stress(&green_strain(&fm), l, m);
            let p = hex::mul(&fm, &s);
            scatter(&p, &g, 0.125 * h * h, out);
        }
    });
    model.gather.add_into(&local, 3, f);
}

/// Elastic energy `Σ_g w_g h³ (μ E:E + λ/2 tr(E)²)` at `u` (the potential of [`force`]).
pub fn energy(model: &HexModel, u: &[f64]) -> f64 {
    let h = model.size;
    sum_elements(model.element_count(), |e| {
        let mut w = 0.0;
        let v = model.topology().elements[e].voxels[0] as usize;
        let (l, m) = (model.material.lambda[v], model.material.mu[v]);
        let x = nodal(model, e, u);
        for gp in hex::gauss_points() {
            let fm = gradient(&x, &hex::gradients(gp), h, true);
            let g = green_strain(&fm);
            let tr = g[0] + g[4] + g[8];
            let ee: f64 = g.iter().map(|a| a * a).sum();
            w += 0.125 * h * h * h * (m * ee + 0.5 * l * tr * tr);
        }
        w
    })
}

/// Adds `(∂f/∂u)(u) · dv` into `out`.
pub fn df(model: &HexModel, u: &[f64], dv: &[f64], out: &mut [f64]) {
    let h = model.size;
    let local = per_element(model.element_count(), 3, |e, lo| {
        let v = model.topology().elements[e].voxels[0] as usize;
        let (l, m) = (model.material.lambda[v], model.material.mu[v]);
        let x = nodal(model, e, u);
        let dx = nodal(model, e, dv);
        for gp in hex::gauss_points() {
            let g = hex::gradients(gp);
            let fm = gradient(&x, &g, h, true);
            let dfm = gradient(&dx, &g, h, false);
            let s = stress(&green_strain(&fm), l, m);
            let ftdf = hex::mul(&transpose(&fm), &dfm);
            let de: M3 = std::array::from_fn(|i| 0.5 * (ftdf[i] + ftdf[(i % 3) * 3 + i / 3]));
            let ds = stress(&de, l, m);
            let a = hex::mul(&dfm, &s);
            let b = hex::mul(&fm, &ds);
            let dp: M3 = std::array::from_fn(|i| a[i] + b[i]);
            scatter(&dp, &g, 0.125 * h * h, lo);
        }
    });
    model.gather.add_into(&local, 3, out);
}

/// Element `e`'s tangent `K̂_e = −∂f_e/∂u_e` at `u` (24×24, row-major), column
/// by column from the same `dP` as [`df`], for the direct static solve.
pub(crate) fn element_tangent(model: &HexModel, e: usize, u: &[f64], out: &mut [f64; 576]) {
    let h = model.size;
    let v = model.topology().elements[e].voxels[0] as usize;
    let (l, m) = (model.material.lambda[v], model.material.mu[v]);
    let x = nodal(model, e, u);
    out.iter_mut().for_each(|o| *o = 0.0);
    for gp in hex::gauss_points() {
        let g = hex::gradients(gp);
        let fm = gradient(&x, &g, h, true);
        let s = stress(&green_strain(&fm), l, m);
        for col in 0..24 {
            let (j, b) = (col / 3, col % 3);
            let mut dfm = [0.0; 9];
            for c in 0..3 {
                dfm[b * 3 + c] = g[j][c] / h;
            }
            let ftdf = hex::mul(&transpose(&fm), &dfm);
            let de: M3 = std::array::from_fn(|i| 0.5 * (ftdf[i] + ftdf[(i % 3) * 3 + i / 3]));
            let ds = stress(&de, l, m);
            let a = hex::mul(&dfm, &s);
            let bb = hex::mul(&fm, &ds);
            for k in 0..8 {
                for r in 0..3 {
                    let val: f64 = (0..3)
                        .map(|c| (a[r * 3 + c] + bb[r * 3 + c]) * g[k][c])
                        .sum();
                    out[(3 * k + r) * 24 + col] += 0.125 * h * h * val;
                }
            }
        }
    }
}
