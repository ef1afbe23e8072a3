//! Neo-Hookean on fine voxels (CPU, f64), the frames' law itself
//! ([`crate::material::law`], `Ψ = μ/2 (Ī1 − 3) + κ/2 (J − 1)²`,
//! `κ = λ + 2μ/3`, on the Green-Lagrange measure) at the 8 Gauss points:
//! `P = F S`, `dP = dF S + F dS(sym(Fᵀ dF))`. Evaluating the very same
//! functions as the frame model makes both minimise one energy, so fine
//! hexfem is a reference for the frames' large deformation (issue #13 item 3).
//! No GPU kernel: [`super::HexModel::build`] refuses it on the GPU.

use super::gather::{per_element, sum_elements};
use super::hex::{self, M3};
use super::model::HexModel;
use super::stvk::{gradient, nodal, scatter};
use crate::material::{piola_delta, point_stress, Law, LawParams, PointStress, StrainMeasure};
use glam::{DMat3, DQuat};

/// Row-major `M3` to glam's column-major matrix and back.
fn to_d(m: &M3) -> DMat3 {
    DMat3::from_cols_array(m).transpose()
}
fn from_d(m: DMat3) -> M3 {
    m.transpose().to_cols_array()
}

/// The frames' parameters from the voxel's Lamé constants (as `LawParams::from_young`).
fn law_params(model: &HexModel, e: usize) -> LawParams {
    let v = model.topology().elements[e].voxels[0] as usize;
    let (lambda, mu) = (model.material.lambda[v], model.material.mu[v]);
    LawParams {
        lambda,
        mu,
        kappa: lambda + 2.0 * mu / 3.0,
        mr_fraction: 0.3,
        extra_kappa: 0.0,
    }
}

fn point(p: &LawParams, f: &M3) -> PointStress {
    point_stress(
        StrainMeasure::GreenLagrange,
        Law::NeoHookean,
        p,
        to_d(f),
        DQuat::IDENTITY,
    )
}

/// Adds the elastic force at `u` into `f`.
pub fn force(model: &HexModel, u: &[f64], f: &mut [f64]) {
    let h = model.size;
    let local = per_element(model.element_count(), 3, |e, out| {
        let p = law_params(model, e);
        let x = nodal(model, e, u);
        for gp in hex::gauss_points() {
            let g = hex::gradients(gp);
            let ps = point(&p, &gradient(&x, &g, h, true));
            scatter(&from_d(ps.piola), &g, 0.125 * h * h, out);
        }
    });
    model.gather.add_into(&local, 3, f);
}

/// Elastic energy `Σ_g w_g h³ Ψ(F_g)` at `u` (the potential of [`force`]).
pub fn energy(model: &HexModel, u: &[f64]) -> f64 {
    let h = model.size;
    sum_elements(model.element_count(), |e| {
        let p = law_params(model, e);
        let x = nodal(model, e, u);
        hex::gauss_points()
            .iter()
            .map(|&gp| {
                let fm = gradient(&x, &hex::gradients(gp), h, true);
                0.125 * h * h * h * point(&p, &fm).energy
            })
            .sum()
    })
}

/// Adds `(∂f/∂u)(u) · dv` into `out`.
pub fn df(model: &HexModel, u: &[f64], dv: &[f64], out: &mut [f64]) {
    let h = model.size;
    let local = per_element(model.element_count(), 3, |e, lo| {
        let p = law_params(model, e);
        let x = nodal(model, e, u);
        let dx = nodal(model, e, dv);
        for gp in hex::gauss_points() {
            let g = hex::gradients(gp);
            let ps = point(&p, &gradient(&x, &g, h, true));
            let dfm = to_d(&gradient(&dx, &g, h, false));
            let dp = piola_delta(Law::NeoHookean, &p, &ps, dfm, true);
            scatter(&from_d(dp), &g, 0.125 * h * h, lo);
        }
    });
    model.gather.add_into(&local, 3, out);
}

/// Element `e`'s tangent `K̂_e = −∂f_e/∂u_e` at `u` (24×24, row-major), column
/// by column from the same `dP` as [`df`], for the direct static solve.
pub(crate) fn element_tangent(model: &HexModel, e: usize, u: &[f64], out: &mut [f64; 576]) {
    let h = model.size;
    let p = law_params(model, e);
    let x = nodal(model, e, u);
    out.iter_mut().for_each(|o| *o = 0.0);
    for gp in hex::gauss_points() {
        let g = hex::gradients(gp);
        let ps = point(&p, &gradient(&x, &g, h, true));
        for col in 0..24 {
            let (j, b) = (col / 3, col % 3);
            let mut dfm = [0.0; 9];
            for c in 0..3 {
                dfm[b * 3 + c] = g[j][c] / h;
            }
            let dp = from_d(piola_delta(Law::NeoHookean, &p, &ps, to_d(&dfm), true));
            let mut lo = [0.0; 24];
            scatter(&dp, &g, -0.125 * h * h, &mut lo);
            for (r, v) in lo.iter().enumerate() {
                out[r * 24 + col] += v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::fem::{HexModel, HexParams, Law, Region};
    use crate::gpu::Exec;
    use crate::solve::Mechanical;
    use crate::voxel::{Material, VoxelGrid};

    /// A 5 × 3 × 2 block (E = 1e6, ν = 0.3) clamped at x = 0, bent and
    /// stretched well past small strain.
    fn model() -> (HexModel, Vec<f64>) {
        let mut g = VoxelGrid::empty([5, 3, 2], 0.1, [0.0; 3]);
        for i in 0..g.len() {
            let m = Material {
                density: 1000.0,
                young: 1e6,
                poisson: 0.3,
            };
            g.set(i, m, 1);
        }
        let p = HexParams {
            law: Law::NeoHookean,
            fixed: vec![Region::Box {
                min: [-1.0; 3],
                max: [1e-3, 1.0, 1.0],
            }],
            ..Default::default()
        };
        let m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
        let u: Vec<f64> = (0..3 * m.node_count())
            .map(|i| {
                let x = m.rest[i / 3];
                let s = (i as f64 * 0.37).sin();
                match i % 3 {
                    0 => 0.2 * x[0] * x[1] + 0.02 * s,
                    1 => -0.6 * x[0] * x[0] + 0.02 * s,
                    _ => 0.1 * x[2] * x[0] + 0.02 * s,
                }
            })
            .collect();
        (m, u)
    }

    /// The force is minus the energy's gradient and `K v` the force's
    /// derivative (central differences, relative 1e-6), and the element
    /// tangents assemble to the same `−K v`.
    #[test]
    fn force_and_tangent_match_finite_differences() {
        let (mut m, u) = model();
        let n = u.len();
        let v: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos() * 1e-2).collect();
        let eps = 1e-6;
        let at = |k: f64| -> Vec<f64> { (0..n).map(|i| u[i] + k * v[i]).collect() };
        let mut f = vec![0.0; n];
        super::force(&m, &u, &mut f);
        let de = (super::energy(&m, &at(eps)) - super::energy(&m, &at(-eps))) / (2.0 * eps);
        let fv: f64 = (0..n).map(|i| f[i] * v[i]).sum();
        assert!((de + fv).abs() <= 1e-6 * fv.abs(), "{de} {fv}");
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        super::force(&m, &at(eps), &mut fp);
        super::force(&m, &at(-eps), &mut fm);
        let mut kv = vec![0.0; n];
        super::df(&m, &u, &v, &mut kv);
        let scale = kv.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        assert!(scale > 0.0);
        for i in 0..n {
            let fd = (fp[i] - fm[i]) / (2.0 * eps);
            assert!((fd - kv[i]).abs() <= 1e-6 * scale, "{i}: {fd} {}", kv[i]);
        }
        let mut ke = [0.0; 576];
        let mut kv2 = vec![0.0; n];
        for e in 0..m.element_count() {
            super::element_tangent(&m, e, &u, &mut ke);
            let nodes = m.topology().elements[e].nodes;
            for r in 0..24 {
                for c in 0..24 {
                    let (nr, nc) = (nodes[r / 3] as usize, nodes[c / 3] as usize);
                    kv2[3 * nr + r % 3] -= ke[r * 24 + c] * v[3 * nc + c % 3];
                }
            }
        }
        for i in 0..n {
            assert!((kv2[i] - kv[i]).abs() <= 1e-9 * scale, "{i}");
        }
        // Through the model's own dispatch.
        let mut f2 = vec![0.0; n];
        m.force(&u, 0.0, &mut f2);
        assert!((0..n).all(|i| (f2[i] - f[i]).abs() <= 1e-12 * scale.max(1.0)));
    }

    /// Small strain: the law's tangent at rest is Hooke's (same stiffness as
    /// St Venant-Kirchhoff at u = 0).
    #[test]
    fn rest_tangent_is_linear_elasticity() {
        let (m, u) = model();
        let n = u.len();
        let zero = vec![0.0; n];
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        super::df(&m, &zero, &u, &mut a);
        crate::fem::stvk::df(&m, &zero, &u, &mut b);
        let scale = b.iter().fold(0.0f64, |s, x| s.max(x.abs()));
        assert!((0..n).all(|i| (a[i] - b[i]).abs() <= 1e-9 * scale));
    }
}
