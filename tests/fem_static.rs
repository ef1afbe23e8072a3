//! Hexahedral FEM statics (CPU, f64): patch test on fine and coarse levels,
//! cantilever convergence towards Timoshenko, coarse levels towards the fine one.

mod common;

use voxframe::fem::{hex, HexModel, HexParams, Law};
use voxframe::gpu::Exec;
use voxframe::solve::Mechanical;

use common::beam::{block, timoshenko};

fn patch(level: u32, law: Law) {
    // 13×10×9 voxels: not aligned with coarse cells, so coarse boundary elements are partial.
    // Homogeneous: with per-voxel materials, interfaces carry interior forces.
    let g = block([13, 10, 9], 0.01, 1e6);
    let p = HexParams {
        levels: level,
        law,
        gravity: [0.0; 3],
        ..Default::default()
    };
    let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let a = [
        [2e-3, 1e-3, -5e-4],
        [3e-4, -1e-3, 7e-4],
        [-2e-4, 6e-4, 1.5e-3],
    ];
    let t = [1e-3, -2e-3, 5e-4];
    let n = m.node_count();
    let mut u = vec![0.0; 3 * n];
    for (k, x) in m.rest.iter().enumerate() {
        for r in 0..3 {
            u[3 * k + r] = t[r] + (0..3).map(|c| a[r][c] * x[c]).sum::<f64>();
        }
    }
    let mut f = vec![0.0; 3 * n];
    m.force(&u, 0.0, &mut f);
    // Interior nodes: all 8 surrounding elements are full cells.
    let full = 1usize << (3 * level);
    let mut count = vec![0usize; n];
    for el in &m.topology().elements {
        if el.voxels.len() == full {
            for &k in &el.nodes {
                count[k as usize] += 1;
            }
        }
    }
    let scale = f.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    let (mut interior, mut worst) = (0, 0.0f64);
    for k in 0..n {
        if count[k] == 8 {
            interior += 1;
            for a in 0..3 {
                worst = worst.max(f[3 * k + a].abs());
            }
        }
    }
    let net: Vec<f64> = (0..3)
        .map(|a| (0..n).map(|k| f[3 * k + a]).sum::<f64>())
        .collect();
    eprintln!("patch level {level} {law:?}: {interior} interior nodes, max |f| {worst:.2e} (boundary scale {scale:.2e}), net {net:?}");
    assert!(interior > 0 && scale > 0.0);
    assert!(worst <= 1e-9 * scale, "interior force {worst} vs {scale}");
    assert!(net.iter().all(|v| v.abs() <= 1e-9 * scale));
    // Constant strain: every element's centre gradient is I + A (rotation part aside for corot: F itself).
    for (e, el) in m.topology().elements.iter().enumerate() {
        let mut x = [[0.0; 3]; 8];
        for k in 0..8 {
            let c = hex::corner(k);
            let nd = el.nodes[k] as usize;
            for r in 0..3 {
                x[k][r] = c[r] * m.size + u[3 * nd + r];
            }
        }
        let fm = hex::centre_gradient(&x, m.size);
        for r in 0..3 {
            for c in 0..3 {
                let want = a[r][c] + if r == c { 1.0 } else { 0.0 };
                assert!(
                    (fm[3 * r + c] - want).abs() < 1e-12,
                    "element {e} F mismatch"
                );
            }
        }
    }
    // Probes reproduce the affine field anywhere in the material (trilinear mapping).
    m.u = u;
    let mut rng = common::Rng(5);
    for _ in 0..50 {
        let p = [
            0.13 * rng.next_f64(),
            0.1 * rng.next_f64(),
            0.09 * rng.next_f64(),
        ];
        let d = m.probe(p).unwrap();
        for r in 0..3 {
            let want = t[r] + (0..3).map(|c| a[r][c] * p[c]).sum::<f64>();
            assert!((d[r] - want).abs() < 1e-12);
        }
    }
}

#[test]
fn patch_test_fine_and_coarse() {
    patch(0, Law::Corotational);
    patch(0, Law::StVenantKirchhoff);
    patch(1, Law::Corotational);
    patch(2, Law::Corotational);
}

/// Tip deflection of the 0.8×0.1×0.1 m cantilever under its own weight.
fn cantilever(n: usize, levels: u32, law: Law) -> (f64, voxframe::fem::HexStaticReport) {
    common::beam::cantilever(n, levels, law, voxframe::fem::CoarseElement::Trilinear)
}

#[test]
fn cantilever_converges_to_timoshenko_and_coarse_to_fine() {
    let t = timoshenko();
    let mut errs = Vec::new();
    let mut fine4 = 0.0;
    for n in [2, 3, 4, 5] {
        let (d, r) = cantilever(n, 0, Law::Corotational);
        let e = (d - t) / t;
        eprintln!(
            "cantilever {}x{}x{} voxels: tip {d:.5e} m vs Timoshenko {t:.5e} m, error {:+.2}% ({} Newton, {} CG its, residual {:.1e})",
            8 * n, n, n, 100.0 * e, r.newton_iterations, r.cg_iterations, r.residual
        );
        errs.push(e.abs());
        if n == 4 {
            fine4 = d;
        }
    }
    // Full-integration trilinear hexes lock in bending (too stiff): the error is
    // negative and shrinks monotonically with refinement.
    for w in errs.windows(2) {
        assert!(w[1] < w[0], "no convergence: {errs:?}");
    }
    assert!(*errs.last().unwrap() < 0.15, "finest error {errs:?}");
    // Coarse levels on the 32×4×4 grid: stiffer, and closer to fine at lower levels.
    let (d1, _) = cantilever(4, 1, Law::Corotational);
    let (d2, _) = cantilever(4, 2, Law::Corotational);
    let (e1, e2) = ((d1 - fine4).abs() / fine4, (d2 - fine4).abs() / fine4);
    eprintln!(
        "coarse levels (32x4x4): level1 {d1:.4e} ({:+.1}% vs fine), level2 {d2:.4e} ({:+.1}%)",
        100.0 * (d1 - fine4) / fine4,
        100.0 * (d2 - fine4) / fine4
    );
    assert!(
        e1 < e2 && d2 < d1 && d1 < fine4,
        "levels do not converge to the fine level"
    );
    // St Venant-Kirchhoff agrees with corotational at this small strain (~1.5% deflection/length).
    let (ds, _) = cantilever(3, 0, Law::StVenantKirchhoff);
    let (dc, _) = cantilever(3, 0, Law::Corotational);
    eprintln!("StVK vs corotational (24x3x3): {ds:.5e} vs {dc:.5e}");
    assert!((ds - dc).abs() < 0.02 * dc);
}

/// Coarse clamps hold (regression): the three-material bar is 3 voxels thick,
/// so the coarse nodes at y, z = 4 voxels lie outside every clamped voxel's box.
/// Holding only the nodes on those boxes made the clamp a hinge: Newton diverged
/// at levels 2-3 (residual 1e17) and level 1 was 88 % off. Now every level
/// converges and the error against the analytic solution grows with the level
/// (coarse trilinear cells cannot bend at the material interfaces inside them;
/// the default plane hats are within 5 % at every level, `tests/fem_coarse.rs`).
#[test]
fn coarse_levels_clamp_the_three_material_bar() {
    use voxframe::bench::{measure, scenes};
    let v = scenes::three_material_bar(0.01, 0.005).unwrap();
    let analytic = v.analytic.clone().unwrap();
    let mut errs = Vec::new();
    for level in 0..4 {
        let mut s = v.scene.clone();
        s.model.levels = level;
        s.model.coarse = voxframe::fem::CoarseElement::Trilinear;
        let m = measure::measure(
            &s,
            &Exec::Cpu,
            measure::Timing {
                settle: 0,
                measure: 1,
            },
            0,
        )
        .unwrap();
        assert!(
            m.solve_error.is_none(),
            "level {level}: {:?}",
            m.solve_error
        );
        let (e, _) = measure::errors(&m.probes, &analytic);
        eprintln!("three-material bar, level {level}: error {e:.3e} vs analytic");
        errs.push(e);
    }
    assert!(errs[0] < 1e-3 && errs[1] < 0.1, "{errs:?}");
    assert!(errs.windows(2).all(|w| w[1] > w[0]), "{errs:?}");
}
