//! The direct solve of small frame systems (assembled stiffness, faer
//! Cholesky) against the matrix-free products and CG, the exact potential of
//! the external forces, and backward Euler with Newton not adding energy.

mod frames_util;
use frames_util::*;
use voxframe::frames::{FrameModel, FrameParams, FrameType, IntegrationCount, LinearSolver};
use voxframe::gpu::Exec;
use voxframe::shape::Weights;
use voxframe::voxel::{Material, VoxelGrid};

/// A 13 × 3 × 4 bar (not powers of two), soft | stiff | soft along x, three
/// frames with hat weights, the first held.
fn bar(ty: FrameType, solver: LinearSolver, newton: usize) -> (VoxelGrid, Weights, FrameModel) {
    let h = 0.01;
    let mut grid = VoxelGrid::empty([13, 3, 4], h, [0.0; 3]);
    for i in 0..grid.len() {
        let c = grid.coords(i);
        let young = if (5..8).contains(&c[0]) {
            1e8
        } else {
            2e4 + 1e3 * c[2] as f64
        };
        grid.set(
            i,
            Material {
                density: 1000.0 + 100.0 * c[1] as f64,
                young,
                poisson: 0.45,
            },
            1,
        );
    }
    let xs = [0.015, 0.065, 0.115];
    let frames: Vec<[f64; 3]> = xs.iter().map(|&x| [x, 0.015, 0.02]).collect();
    let g2 = grid.clone();
    let w = hats_along_x(&grid, &xs, |i| 2e4 / g2.young[i] as f64);
    let params = FrameParams {
        frame_type: ty,
        integration_points: IntegrationCount::Voxels,
        dt: 0.01,
        rayleigh_mass: 0.0,
        rayleigh_stiffness: 0.0,
        gravity: [0.0, -9.81, 0.0],
        cg_tolerance: 1e-12,
        cg_max_iterations: 2000,
        linear_solver: solver,
        newton_steps: newton,
        newton_tolerance: 1e-9,
        ..Default::default()
    };
    let m = FrameModel::build(
        &Exec::Cpu,
        &grid,
        &w,
        &frames,
        &[true, false, false],
        params,
    )
    .unwrap();
    (grid, w, m)
}

/// A deformed, rotated state (the tangent is then not the rest one).
fn deform(m: &mut FrameModel) {
    let n = m.ndof();
    let dq: Vec<f64> = (0..n)
        .map(|k| 0.02 * ((k * 7 % 11) as f64 / 11.0 - 0.5))
        .collect();
    let mut v = dq;
    m.fixed.iter().enumerate().for_each(|(i, &f)| {
        if f {
            let nd = m.params.frame_type.dofs();
            v[i * nd..(i + 1) * nd].fill(0.0);
        }
    });
    m.state.apply(&v, 1.0);
    m.forces();
}

#[test]
fn assembled_stiffness_matches_matrix_free_products() {
    for ty in [FrameType::Affine, FrameType::Rigid, FrameType::Quadratic] {
        let (_, _, mut m) = bar(ty, LinearSolver::Direct, 1);
        deform(&mut m);
        let cols = m.assemble_stiffness();
        let ks = m.assemble_positive_stiffness(false);
        let scale = cols.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let err = cols
            .iter()
            .zip(&ks)
            .fold(0.0f64, |a, (c, k)| a.max((c + k).abs()));
        eprintln!("{ty:?}: max |K_s + K| = {err:.2e} of {scale:.2e}");
        assert!(err <= 1e-10 * scale, "{ty:?}: {err:.2e} of {scale:.2e}");
    }
}

#[test]
fn direct_step_matches_cg_step() {
    for ty in [FrameType::Affine, FrameType::Rigid] {
        let (_, _, mut a) = bar(ty, LinearSolver::Direct, 1);
        let (_, _, mut b) = bar(ty, LinearSolver::Cg, 1);
        let mut fac = 0;
        for _ in 0..5 {
            fac += a.step().unwrap().cg.factorizations;
            let r = b.step().unwrap();
            assert_eq!(r.cg.factorizations, 0);
        }
        assert_eq!(fac, 5, "{ty:?}: one factorisation per linearised step");
        let scale = b.velocity.iter().fold(0.0f64, |x, v| x.max(v.abs()));
        let err = a
            .velocity
            .iter()
            .zip(&b.velocity)
            .fold(0.0f64, |x, (p, q)| x.max((p - q).abs()));
        eprintln!("{ty:?}: direct vs CG velocity {err:.2e} of {scale:.2e}");
        assert!(
            scale > 0.0 && err <= 1e-7 * scale,
            "{ty:?}: {err:.2e} of {scale:.2e}"
        );
    }
}

#[test]
fn potential_energy_is_that_of_the_applied_forces() {
    // −∫ρ g·u over the voxels, the skinned displacement weighted by the same
    // weights the lumped mass uses: the work the generalised gravity does.
    for ty in [FrameType::Affine, FrameType::Rigid] {
        let (grid, w, mut m) = bar(ty, LinearSolver::Direct, 1);
        deform(&mut m);
        let g = glam::DVec3::new(0.0, -9.81, 0.0);
        let vol = grid.spacing.powi(3);
        let mut want = 0.0;
        for i in 0..grid.len() {
            if grid.density[i] <= 0.0 {
                continue;
            }
            let x = glam::DVec3::from_array(grid.centre(i));
            let infl: Vec<(u32, f64)> = voxframe::frames::integration::voxel_influences(&w, i)
                .into_iter()
                .map(|(f, wt, _)| (f, wt))
                .collect();
            let u = m.position(x, &infl) - x;
            want -= grid.density[i] as f64 * vol * g.dot(u);
        }
        let got = m.potential_energy();
        eprintln!("{ty:?}: potential {got:.6e} J, voxel sum {want:.6e} J");
        assert!(want.abs() > 1e-6, "the state must move the mass");
        assert!(
            (got - want).abs() <= 1e-9 * want.abs(),
            "{ty:?}: {got} vs {want}"
        );
    }
}

#[test]
fn undamped_backward_euler_with_newton_never_adds_energy() {
    // Released from rest under gravity, no damping: backward Euler with a
    // converged Newton dissipates, so K + W + P falls at every step.
    for solver in [LinearSolver::Direct, LinearSolver::Cg] {
        let (_, _, mut m) = bar(FrameType::Affine, solver, 20);
        let energy = |m: &FrameModel| m.kinetic_energy() + m.strain_energy() + m.potential_energy();
        let mut e = vec![energy(&m)];
        for _ in 0..60 {
            m.step().unwrap();
            e.push(energy(&m));
        }
        let scale = e.iter().fold(0.0f64, |a, v| a.max((v - e[0]).abs()));
        let rise = e.windows(2).fold(0.0f64, |a, p| a.max(p[1] - p[0]));
        eprintln!("{solver:?}: largest rise per step {rise:.2e} of scale {scale:.2e} J");
        assert!(scale > 1e-6, "the bar must move");
        assert!(
            rise <= 1e-9 * scale,
            "{solver:?}: energy rose {rise:.2e} of {scale:.2e}"
        );
    }
}
