//! Dynamics: the CG solve of the implicit Euler system against a dense
//! direct solve (faer), and the steak stability scenario (thesis fig. 4.1).

mod frames_util;
use frames_util::*;
use voxframe::frames::{FrameModel, FrameParams, FrameType, IntegrationCount};
use voxframe::gpu::Exec;
use voxframe::voxel::{Material, VoxelGrid};

/// Tissue | bone | tissue along x; 3 affine frames at the segment centres with
/// compliance-distance hat weights (the bone is a point in compliance space).
fn steak(ip: IntegrationCount, ty: FrameType) -> (VoxelGrid, FrameModel) {
    let h = 0.01;
    let mut grid = VoxelGrid::empty([24, 4, 6], h, [0.0; 3]);
    for i in 0..grid.len() {
        let c = grid.coords(i);
        let m = if c[0] < 8 {
            Material {
                density: 1000.0,
                young: 5e3 + 1e3 * c[2] as f64,
                poisson: 0.3,
            }
        } else if c[0] < 14 {
            Material {
                density: 1900.0,
                young: 1.5e10,
                poisson: 0.3,
            }
        } else {
            Material {
                density: 1000.0,
                young: 2e4 - 1e3 * c[2] as f64,
                poisson: 0.3,
            }
        };
        grid.set(i, m, 1);
    }
    let xs = [0.04, 0.11, 0.19];
    let frames: Vec<[f64; 3]> = xs.iter().map(|&x| [x, 0.02, 0.03]).collect();
    let g2 = grid.clone();
    let w = hats_along_x(&grid, &xs, |i| 5e3 / g2.young[i] as f64);
    let params = FrameParams {
        frame_type: ty,
        integration_points: ip,
        dt: 1.0 / 60.0,
        rayleigh_mass: 0.5,
        rayleigh_stiffness: 0.01,
        cg_tolerance: 1e-9,
        cg_max_iterations: 400,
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
    (grid, m)
}

/// CG (block-Jacobi, matrix-free) and a dense LU of the same implicit Euler
/// system agree to 1e-6 relative, at a deformed, moving state.
#[test]
fn cg_matches_direct_solve() {
    for ty in [FrameType::Rigid, FrameType::Affine, FrameType::Quadratic] {
        let (_, mut m) = steak(IntegrationCount::Count(10), ty);
        m.params.rayleigh_mass = 0.1;
        for _ in 0..5 {
            m.step().unwrap();
        }
        let n = m.ndof();
        let mut rng = Rng(3);
        let mask = m.free_mask();
        for k in 0..n {
            if mask[k] {
                m.velocity[k] += 0.01 * rng.sym();
            }
        }
        let direct = m.euler_direct();
        let v0 = m.velocity.clone();
        // Compare the solve alone: the rotating update also turns the rate.
        m.params.rotating_update = false;
        let state0 = m.state.clone();
        m.params.cg_tolerance = 1e-12;
        let rep = m.step().unwrap();
        let dv: Vec<f64> = m.velocity.iter().zip(&v0).map(|(a, b)| a - b).collect();
        let num: f64 = dv
            .iter()
            .zip(&direct)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        let den: f64 = direct.iter().map(|a| a * a).sum::<f64>().sqrt();
        eprintln!(
            "{ty:?}: CG {} iterations, |dv_cg - dv_lu| / |dv_lu| = {:.2e}",
            rep.cg.iterations,
            num / den
        );
        assert!(num <= 1e-6 * den, "{ty:?}: CG vs LU {:.3e}", num / den);
        let _ = state0;
    }
}

/// Bone 1.5e10 Pa between 5e3-2e4 Pa tissue, dt = 1/60, 1000 steps, left side
/// held; gravity for 500 steps then removed. No NaN, energy bounded by the
/// gravitational scale M g L, bone strain < 1e-3, and it comes to rest
/// (kinetic energy down by 1e5 from its peak, tip back within 1 mm).
/// Rigid frames (3 Newton iterations per step).
#[test]
fn steak_is_stable_and_comes_to_rest() {
    steak_run(FrameType::Rigid, 3);
}

/// The same with affine frames and the thesis's single linearisation per
/// step. The bone frame swings at ~6 rad/s: moved by the linear update
/// `A + hV` it was stretched by ≈ (hω)²/2 per step (bone strain 1.8e-2,
/// energy 250× M g L); with the rotating update (the default) it stays below
/// 1e-6. Turning it off must break the bone-strain criterion (so the test can
/// fail).
#[test]
fn steak_affine_is_stable_and_comes_to_rest() {
    steak_run(FrameType::Affine, 1);
    let (_, mut m) = steak(IntegrationCount::Count(10), FrameType::Affine);
    m.params.rotating_update = false;
    let mut bone: f64 = 0.0;
    for _ in 0..20 {
        m.step().unwrap();
        bone = bone.max(m.max_strain(1e9));
    }
    eprintln!("affine steak, linear update: bone strain {bone:.2e} after 20 steps");
    assert!(
        bone > 1e-3,
        "linear update no longer stretches the bone: {bone}"
    );
}

fn steak_run(ty: FrameType, newton_steps: usize) {
    let (grid, mut m) = steak(IntegrationCount::Count(10), ty);
    m.params.newton_steps = newton_steps;
    let mass = m.mass.total();
    let scale = mass * 9.81 * grid.dims[0] as f64 * grid.spacing;
    let mut peak_ke: f64 = 0.0;
    let mut peak_e: f64 = 0.0;
    let mut bone: f64 = 0.0;
    let mut iters = 0;
    let mut last_ke = 0.0;
    for step in 0..1000 {
        if step == 500 {
            m.params.gravity = [0.0; 3];
        }
        let r = m.step().unwrap();
        assert!(
            r.kinetic_energy.is_finite() && r.elastic_energy.is_finite(),
            "NaN at step {step}"
        );
        peak_ke = peak_ke.max(r.kinetic_energy);
        peak_e = peak_e.max(r.kinetic_energy + r.elastic_energy);
        bone = bone.max(m.max_strain(1e9));
        iters += r.cg.iterations;
        last_ke = r.kinetic_energy;
    }
    let tip = m.probe([0.235, 0.02, 0.03]).unwrap();
    eprintln!(
        "steak {ty:?}: peak KE {peak_ke:.3e} J, peak KE+W {peak_e:.3e} J (scale {scale:.3e}), bone strain {bone:.2e}, final KE {last_ke:.3e}, mean CG {:.1}, tip {tip:?}",
        iters as f64 / 1000.0
    );
    assert!(peak_e < scale, "energy {peak_e} exceeds M g L = {scale}");
    assert!(bone < 1e-3, "bone strain {bone}");
    assert!(peak_ke > 0.0, "nothing moved");
    assert!(
        last_ke < 1e-5 * peak_ke,
        "not at rest: KE {last_ke} vs peak {peak_ke}"
    );
    assert!(
        (tip[2] - 0.03).abs() < 1e-3,
        "did not spring back: tip z {}",
        tip[2]
    );
}
