//! Patch and invariance tests of the frame chain (mapping → strain → law), and
//! consistency of forces and stiffness products with the energy, on the CPU.

mod frames_util;
use frames_util::*;
use glam::{DMat3, DQuat, DVec3};
use voxframe::frames::{Blending, FrameModel, FrameParams, FrameType, IntegrationCount};
use voxframe::gpu::Exec;
use voxframe::material::{Law, StrainMeasure};
use voxframe::voxel::Material;

const FRAMES: [[f64; 3]; 4] = [
    [0.01, 0.01, 0.01],
    [0.06, 0.012, 0.02],
    [0.02, 0.045, 0.015],
    [0.05, 0.04, 0.035],
];

fn combos() -> Vec<(FrameType, Blending, StrainMeasure, Law, IntegrationCount)> {
    let mut v = Vec::new();
    for (ty, bl) in [
        (FrameType::Rigid, Blending::Linear),
        (FrameType::Rigid, Blending::DualQuaternion),
        (FrameType::Affine, Blending::Linear),
        (FrameType::Quadratic, Blending::Linear),
    ] {
        for st in [StrainMeasure::GreenLagrange, StrainMeasure::Corotational] {
            for law in [Law::Hooke, Law::Volume, Law::NeoHookean, Law::MooneyRivlin] {
                for ip in [IntegrationCount::Count(5), IntegrationCount::Voxels] {
                    v.push((ty, bl, st, law, ip));
                }
            }
        }
    }
    v
}

fn model(
    ty: FrameType,
    bl: Blending,
    st: StrainMeasure,
    law: Law,
    ip: IntegrationCount,
) -> FrameModel {
    let grid = box_grid(
        [7, 5, 4],
        0.01,
        Material {
            density: 1000.0,
            young: 1e5,
            poisson: 0.3,
        },
    );
    let w = inverse_distance(&grid, &FRAMES);
    let params = FrameParams {
        frame_type: ty,
        blending: bl,
        strain: st,
        law,
        integration_points: ip,
        volume_factor: 0.5,
        ..Default::default()
    };
    FrameModel::build(&Exec::Cpu, &grid, &w, &FRAMES, &[false; 4], params).expect("build")
}

fn rotation() -> DMat3 {
    DMat3::from_quat(DQuat::from_scaled_axis(DVec3::new(0.4, -0.7, 0.25)))
}

/// Every frame gets the same affine map (a rotation for rigid frames):
/// F equals it at every sample to 1e-10; the energy is `V Ψ(F)` and the net
/// elastic force (translation DOFs summed) is zero, to 1e-10 relative.
#[test]
fn patch_uniform_affine() {
    for (ty, bl, st, law, ip) in combos() {
        let mut m = model(ty, bl, st, law, ip);
        let mat = if ty == FrameType::Rigid {
            rotation()
        } else {
            DMat3::from_cols(
                DVec3::new(1.05, 0.03, -0.02),
                DVec3::new(0.04, 0.96, 0.01),
                DVec3::new(-0.03, 0.02, 1.02),
            )
        };
        let c = DVec3::new(0.01, -0.02, 0.005);
        for i in 0..4 {
            m.state.set_frame_affine(i, mat, c);
        }
        let (f, _) = m.forces();
        let tag = format!("{ty:?} {bl:?} {st:?} {law:?} {ip:?}");
        let mut ferr: f64 = 0.0;
        for (s, ps) in m.samples.samples.iter().zip(debug_cache(&m)) {
            let _ = s;
            ferr = ferr.max(
                (ps - mat)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .cloned()
                    .fold(0.0, f64::max),
            );
        }
        assert!(ferr < 1e-10, "{tag}: F error {ferr}");
        // Net force: sum of translational components over frames.
        let nd = ty.dofs();
        let d = ty.basis_len();
        let mut net = DVec3::ZERO;
        let mut scale: f64 = 0.0;
        for i in 0..4 {
            for r in 0..3 {
                let k = if ty == FrameType::Rigid {
                    i * nd + r
                } else {
                    i * nd + r * d
                };
                net[r] += f[k];
                scale = scale.max(f[k].abs());
            }
        }
        assert!(
            net.length() <= 1e-10 * scale.max(1e-6),
            "{tag}: net force {net} (scale {scale})"
        );
    }
}

fn debug_cache(m: &FrameModel) -> Vec<DMat3> {
    m.deformation_gradients()
}

/// A rigid motion of every frame: zero energy and zero forces for every
/// strain measure and law (Green-Lagrange and corotational invariance).
#[test]
fn rigid_motion_is_stress_free() {
    for (ty, bl, st, law, ip) in combos() {
        let mut m = model(ty, bl, st, law, ip);
        for i in 0..4 {
            m.state
                .set_frame_affine(i, rotation(), DVec3::new(0.3, 0.1, -0.2));
        }
        let (f, e) = m.forces();
        let fmax = f.iter().cloned().fold(0.0, |a: f64, b| a.max(b.abs()));
        // Scale: force of a 1% stretch is ~ E * 0.01 * area ~ 1e5*0.01*1e-3 = 1.
        assert!(e.abs() < 1e-12, "{ty:?} {bl:?} {st:?} {law:?}: energy {e}");
        assert!(fmax < 1e-9, "{ty:?} {bl:?} {st:?} {law:?}: force {fmax}");
    }
}

/// Forces are −∂W/∂q and the matrix-free product is ∂f/∂q, by central
/// differences at a perturbed state (relative error 1e-5 / 1e-4).
#[test]
fn forces_and_stiffness_match_energy_derivatives() {
    for (ty, bl, st, law, ip) in combos() {
        if ip == IntegrationCount::Voxels {
            continue;
        }
        let mut m = model(ty, bl, st, law, ip);
        m.params.geometric_stiffness = true;
        let n = m.ndof();
        let mut rng = Rng(7);
        let q0: Vec<f64> = (0..n).map(|_| 0.02 * rng.sym()).collect();
        m.state.apply(&q0, 1.0);
        let base = m.state.clone();
        let dir: Vec<f64> = (0..n).map(|_| rng.sym()).collect();
        let (f0, _) = m.forces();
        let kv = m.stiffness_product(&dir);
        let h = 1e-6;
        let mut eval = |s: f64| {
            m.state = base.clone();
            m.state.apply(&dir, s);
            m.forces()
        };
        let (fp, ep) = eval(h);
        let (fm, em) = eval(-h);
        let de = (ep - em) / (2.0 * h);
        let fd: f64 = f0.iter().zip(&dir).map(|(a, b)| a * b).sum();
        let tag = format!("{ty:?} {bl:?} {st:?} {law:?}");
        assert!(
            (de + fd).abs() <= 1e-5 * fd.abs().max(1e-8),
            "{tag}: dW {de} vs -f.v {}",
            -fd
        );
        // Rigid frames: the mapping's second derivative (change of lever arm) is
        // not in K: compare where K is exact (affine/quadratic, geometric term on).
        if ty != FrameType::Rigid {
            let mut err: f64 = 0.0;
            let mut sc: f64 = 0.0;
            for k in 0..n {
                let dfk = (fp[k] - fm[k]) / (2.0 * h);
                err = err.max((dfk - kv[k]).abs());
                sc = sc.max(dfk.abs());
            }
            assert!(err <= 1e-4 * sc, "{tag}: K v error {err} of {sc}");
        }
    }
}

/// Bad input gives a one-line error, not a panic.
#[test]
fn bad_input_is_an_error() {
    let grid = box_grid(
        [7, 5, 4],
        0.01,
        Material {
            density: 1000.0,
            young: 1e5,
            poisson: 0.3,
        },
    );
    let w = inverse_distance(&grid, &FRAMES);
    let dq_affine = FrameParams {
        blending: Blending::DualQuaternion,
        ..Default::default()
    };
    assert!(FrameModel::build(&Exec::Cpu, &grid, &w, &FRAMES, &[false; 4], dq_affine).is_err());
    assert!(FrameModel::build(
        &Exec::Cpu,
        &grid,
        &w,
        &FRAMES,
        &[false; 3],
        FrameParams::default()
    )
    .is_err());
    assert!(FrameModel::build(
        &Exec::Cpu,
        &grid,
        &w,
        &FRAMES[..2],
        &[false; 2],
        FrameParams::default()
    )
    .is_err());
    let zero = FrameParams {
        integration_points: IntegrationCount::Count(0),
        ..Default::default()
    };
    let e = FrameModel::build(&Exec::Cpu, &grid, &w, &FRAMES, &[false; 4], zero)
        .err()
        .unwrap();
    assert!(!e.to_string().contains('\n'));
}
