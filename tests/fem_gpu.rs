//! GPU against CPU for the hexahedral model (corotational): forces, K·v, a few
//! implicit Euler steps and a static solve, on the fine level and on level 1.

mod common;

use voxframe::fem::{CoarseElement, HexModel, HexParams, Law, Region};
use voxframe::gpu::Exec;
use voxframe::voxel::{Material, VoxelGrid};

fn grid(d: [usize; 3]) -> VoxelGrid {
    let mut g = VoxelGrid::empty(d, 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let c = g.coords(i);
        // A hole makes virtual nodes appear on level 1; materials vary per voxel.
        if c[0] == 4 && c[2] >= 2 {
            continue;
        }
        g.set(
            i,
            Material {
                density: 1000.0,
                young: 1e5 * (1.0 + (i % 4) as f64),
                poisson: 0.3,
            },
            1,
        );
    }
    g
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let s = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / s
}

fn check(level: u32, d: [usize; 3], law: Law) {
    check_coarse(level, d, law, CoarseElement::Trilinear);
}

fn check_coarse(level: u32, d: [usize; 3], law: Law, coarse: CoarseElement) {
    let Some(gpu) = common::gpu() else { return };
    let g = grid(d);
    let p = HexParams {
        levels: level,
        law,
        coarse,
        fixed: vec![Region::Box {
            min: [-1.0; 3],
            max: [0.0, 1.0, 1.0],
        }],
        // The static part compares the GPU's own Newton, not the host direct solve.
        direct_max_dofs: 0,
        ..Default::default()
    };
    let mut c = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let mut q = HexModel::build(&Exec::Gpu(gpu.gpu.clone()), &g, &p).unwrap();
    let n = 3 * c.node_count();
    eprintln!(
        "level {level} {law:?} {coarse:?}: {} elements, {} nodes",
        c.element_count(),
        c.node_count()
    );
    // A 25° rigid rotation about z plus a small random field: rotations matter.
    let mut rng = common::Rng(11);
    let (s, co) = (25f64.to_radians().sin(), 25f64.to_radians().cos());
    let mut u = vec![0.0; n];
    for (k, x) in c.rest.iter().enumerate() {
        u[3 * k] = co * x[0] - s * x[1] - x[0] + 1e-3 * (rng.next_f64() - 0.5);
        u[3 * k + 1] = s * x[0] + co * x[1] - x[1] + 1e-3 * (rng.next_f64() - 0.5);
        u[3 * k + 2] = 1e-3 * (rng.next_f64() - 0.5);
    }
    let (fc, fg) = (
        c.set_state_and_linearise(&u).unwrap(),
        q.set_state_and_linearise(&u).unwrap(),
    );
    let ef = rel(&fg, &fc);
    let v: Vec<f64> = (0..n).map(|_| rng.next_f64() - 0.5).collect();
    let (kc, kg) = (
        c.stiffness_product(&v).unwrap(),
        q.stiffness_product(&v).unwrap(),
    );
    let ek = rel(&kg, &kc);
    eprintln!("  force max diff / max |f| = {ef:.2e}; K·v: {ek:.2e}");
    // f32 kernels: ~1e-7 rounding times sums of ~200 terms with cancellation.
    assert!(ef < 1e-4 && ek < 1e-4, "force {ef}, K·v {ek}");

    // Implicit Euler from rest under gravity, 3 steps on both.
    let mut c = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let mut q = HexModel::build(&Exec::Gpu(gpu.gpu.clone()), &g, &p).unwrap();
    for s in 0..3 {
        let rc = c.step().unwrap();
        let rg = q.step().unwrap();
        eprintln!(
            "  step {s}: cpu {} its res {:.1e}; gpu {} its res {:.1e}",
            rc.cg.iterations, rc.cg.residual, rg.cg.iterations, rg.cg.residual
        );
        assert!(rg.cg.converged);
    }
    q.sync().unwrap();
    let (eu, ev) = (rel(&q.u, &c.u), rel(&q.v, &c.v));
    eprintln!("  after 3 steps: u diff {eu:.2e}, v diff {ev:.2e} (relative to max)");
    // CG stops at 1e-5 (GPU) / 1e-6 (CPU) relative residual: allow 1e-3.
    assert!(eu < 1e-3 && ev < 1e-3);
    assert!(c.u.iter().any(|x| x.abs() > 1e-6), "nothing moved");

    // Static under gravity.
    let mut c = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let mut q = HexModel::build(&Exec::Gpu(gpu.gpu.clone()), &g, &p).unwrap();
    let rc = c.solve_static().unwrap();
    let rg = q.solve_static().unwrap();
    let es = rel(&q.u, &c.u);
    eprintln!(
        "  static: cpu {} Newton/{} CG, gpu {} Newton/{} CG (res {:.1e}); u diff {es:.2e}",
        rc.newton_iterations, rc.cg_iterations, rg.newton_iterations, rg.cg_iterations, rg.residual
    );
    assert!(es < 2e-3, "static mismatch {es}");
}

#[test]
fn gpu_matches_cpu_fine_level() {
    check(0, [9, 7, 5], Law::Corotational);
}

#[test]
fn gpu_matches_cpu_level_1() {
    check(1, [17, 11, 7], Law::Corotational);
}

/// The GPU consumes the condensed 24×24 matrices, incompatible modes included.
#[test]
fn gpu_matches_cpu_level_2_plane_hats() {
    check_coarse(2, [17, 11, 7], Law::Corotational, CoarseElement::PlaneHats);
}

#[test]
fn gpu_matches_cpu_stvk_fine_level() {
    check(0, [9, 6, 4], Law::StVenantKirchhoff);
}

#[test]
fn gpu_removal_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let g = grid([13, 7, 5]);
    let p = HexParams {
        levels: 1,
        fixed: vec![Region::Box {
            min: [-1.0; 3],
            max: [0.0, 1.0, 1.0],
        }],
        ..Default::default()
    };
    let mut c = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let mut q = HexModel::build(&Exec::Gpu(gpu.gpu.clone()), &g, &p).unwrap();
    for _ in 0..2 {
        c.step().unwrap();
        q.step().unwrap();
    }
    // Cut a slot through the middle: state carries over, both paths agree after.
    let cut: Vec<usize> = (0..g.len())
        .filter(|&i| {
            let k = g.coords(i);
            k[0] == 7 && k[2] >= 1
        })
        .collect();
    let rc = c.remove_voxels(&cut).unwrap();
    let rq = q.remove_voxels(&cut).unwrap();
    assert_eq!(rc, rq);
    for _ in 0..2 {
        c.step().unwrap();
        q.step().unwrap();
    }
    q.sync().unwrap();
    let e = rel(&q.u, &c.u);
    eprintln!(
        "removal {} voxels: elements {} -> {}; u diff after 2+2 steps {e:.2e}",
        rc.removed_voxels, rc.elements_before, rc.elements_after
    );
    assert!(e < 1e-3);
}

/// The GPU static solve (f32 Newton corrections, f64 host residual) reaches the
/// caller's force tolerance and the CPU solution, on the fine and coarse levels
/// of the 40×5×5 cantilever. Before the mixed-precision residual the fine level
/// stalled at 3e-2 (f32 force floor) and the coarse levels, whose clamp was a
/// hinge, "converged" on blown-up states.
#[test]
fn gpu_static_matches_cpu_static() {
    let Some(gpu) = common::gpu() else { return };
    let mut g = VoxelGrid::empty([42, 7, 7], 0.02, [-0.02; 3]);
    for i in 0..g.len() {
        let c = g.coords(i);
        if (1..=40).contains(&c[0]) && (1..=5).contains(&c[1]) && (1..=5).contains(&c[2]) {
            g.set(
                i,
                Material {
                    density: 1000.0,
                    young: 5e7,
                    poisson: 0.3,
                },
                1,
            );
        }
    }
    let clamp: Vec<usize> = (0..g.len()).filter(|&i| g.coords(i)[0] == 1).collect();
    for level in [0, 2, 3] {
        let p = HexParams {
            levels: level,
            gravity: [0.0, -9.81, 0.0],
            fixed: vec![Region::Voxels(clamp.clone())],
            // The GPU's own mixed-precision Newton, not the host direct solve.
            direct_max_dofs: 0,
            ..Default::default()
        };
        let mut c = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
        let rc = c.solve_static().unwrap();
        let mut m = HexModel::build(&Exec::Gpu(gpu.gpu.clone()), &g, &p).unwrap();
        let r = m
            .solve_static()
            .unwrap_or_else(|e| panic!("level {level}: {e}"));
        assert!(r.residual <= p.statics.tolerance, "level {level}: {r:?}");
        let tip = m.probe([0.79, 0.05, 0.05]).unwrap();
        let tc = c.probe([0.79, 0.05, 0.05]).unwrap();
        let e = (tip[1] - tc[1]).abs() / tc[1].abs();
        eprintln!(
            "level {level}: tip gpu {:.5e} cpu {:.5e} m (rel diff {e:.1e}); gpu {} Newton / {} CG, residual {:.1e}; cpu {} Newton",
            tip[1], tc[1], r.newton_iterations, r.cg_iterations, r.residual, rc.newton_iterations
        );
        // Both meet the same f64 force tolerance (1e-6): their tips agree to far
        // better than 1e-4 (the CG floors differ: f32 1e-5, f64 1e-8).
        assert!(tip[1] < 0.0 && e < 1e-4, "level {level}");
    }
}
