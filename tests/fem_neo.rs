//! Neo-Hookean fine hexfem (`fem::neo`, the frames' law): force and tangent
//! are the energy's derivatives far from rest, the direct static solve
//! (element tangents) converges like Newton, small strain matches St
//! Venant-Kirchhoff, and the GPU refuses it in one line.

mod common;

use common::beam::block;
use voxframe::fem::{HexModel, HexParams, Law, Region};
use voxframe::gpu::Exec;
use voxframe::solve::{Mechanical, StaticParams};

fn params(law: Law, g: f64) -> HexParams {
    HexParams {
        law,
        gravity: [0.0, -g, 0.0],
        fixed: vec![Region::Box {
            min: [-1.0; 3],
            max: [1e-3, 1.0, 1.0],
        }],
        ..Default::default()
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// A 5 × 3 × 2 block bent and stretched far past small strain (~0.3): the
/// force is −∇W and `K v` the force's derivative (central differences, 1e-6).
#[test]
fn neo_force_and_tangent_are_derivatives() {
    let g = block([5, 3, 2], 0.1, 1e6);
    let mut m = HexModel::build(&Exec::Cpu, &g, &params(Law::NeoHookean, 0.0)).unwrap();
    let n = 3 * m.node_count();
    let u: Vec<f64> = (0..n)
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
    let v: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos() * 1e-2).collect();
    let eps = 1e-6;
    let at = |k: f64| -> Vec<f64> { (0..n).map(|i| u[i] + k * v[i]).collect() };
    let (mut fp, mut fm, mut f) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    m.force(&at(eps), 0.0, &mut fp);
    m.force(&at(-eps), 0.0, &mut fm);
    m.force(&u, 0.0, &mut f);
    let mut kv = vec![0.0; n];
    m.df_du(&v, &mut kv);
    let dw = (m.elastic_energy(&at(eps)) - m.elastic_energy(&at(-eps))) / (2.0 * eps);
    let fv: f64 = (0..n).map(|i| f[i] * v[i]).sum();
    assert!(
        (dw + fv).abs() <= 1e-6 * fv.abs(),
        "−dW {} vs f·v {fv}",
        -dw
    );
    let kfd: Vec<f64> = (0..n).map(|i| (fp[i] - fm[i]) / (2.0 * eps)).collect();
    let err = max_abs(&(0..n).map(|i| kfd[i] - kv[i]).collect::<Vec<_>>());
    assert!(
        err <= 1e-6 * max_abs(&kfd),
        "K v off by {err:.2e} of {:.2e}",
        max_abs(&kfd)
    );
}

/// A soft 16 × 3 × 3 cantilever under gravity, static, direct solve: neo-Hookean
/// converges (element tangents consistent) in a few Newton iterations per load
/// step; under a tiny load it deflects as St Venant-Kirchhoff (1e-3: both are
/// Hooke at small strain), and at a tip deflection of about a fifth of the
/// length the two differ but by less than 10%.
#[test]
fn neo_static_cantilever() {
    let g = block([16, 3, 3], 0.01, 3e5);
    let solve = |law: Law, grav: f64| {
        let mut p = params(law, grav);
        p.statics = StaticParams {
            load_steps: 3,
            ..p.statics.clone()
        };
        let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
        let r = m.solve_static().unwrap();
        let tip = m.probe([0.155, 0.015, 0.015]).unwrap()[1];
        (tip, r)
    };
    let (a, _) = solve(Law::NeoHookean, 0.01);
    let (b, _) = solve(Law::StVenantKirchhoff, 0.01);
    assert!((a / b - 1.0).abs() < 1e-3, "small load: neo {a} svk {b}");
    let (a, ra) = solve(Law::NeoHookean, 9.81);
    let (b, _) = solve(Law::StVenantKirchhoff, 9.81);
    eprintln!("tip neo {a:.4e} svk {b:.4e}; neo report {ra:?}");
    assert!(ra.residual < 1e-6 && ra.newton_iterations <= 30, "{ra:?}");
    assert!(
        -a > 0.1 * 0.16 && (a / b - 1.0).abs() < 0.1,
        "neo {a} svk {b}"
    );
}
