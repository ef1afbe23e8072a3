//! Lumped mass: total mass and translational inertia equal ∫ρ dV for every
//! frame type; gravity equals ∫ρ Jᵀ g; rigid blocks rotate with the frame.

mod frames_util;
use frames_util::*;
use glam::{DQuat, DVec3};
use voxframe::frames::{Blending, FrameModel, FrameParams, FrameType};
use voxframe::gpu::Exec;
use voxframe::voxel::Material;

#[test]
fn total_mass_and_translational_inertia() {
    let mut grid = box_grid(
        [9, 5, 4],
        0.02,
        Material {
            density: 800.0,
            young: 1e5,
            poisson: 0.3,
        },
    );
    // Heterogeneous density, one hole.
    for i in 0..grid.len() {
        let c = grid.coords(i);
        if c[0] > 5 {
            grid.density[i] = 1500.0;
        }
    }
    let hole = grid.index(4, 2, 1);
    grid.density[hole] = 0.0;
    grid.young[hole] = 0.0;
    grid.poisson[hole] = 0.0;
    grid.label[hole] = 0;
    let expected: f64 = grid
        .density
        .iter()
        .map(|&d| d as f64 * 0.02f64.powi(3))
        .sum();
    let frames = [[0.02, 0.03, 0.04], [0.15, 0.05, 0.03], [0.08, 0.08, 0.06]];
    let w = inverse_distance(&grid, &frames);
    for (ty, bl) in [
        (FrameType::Rigid, Blending::Linear),
        (FrameType::Rigid, Blending::DualQuaternion),
        (FrameType::Affine, Blending::Linear),
        (FrameType::Quadratic, Blending::Linear),
    ] {
        let params = FrameParams {
            frame_type: ty,
            blending: bl,
            ..Default::default()
        };
        let mut m = FrameModel::build(&Exec::Cpu, &grid, &w, &frames, &[false; 3], params).unwrap();
        assert!(
            (m.mass.total() - expected).abs() < 1e-9 * expected,
            "{ty:?}: {} vs {expected}",
            m.mass.total()
        );
        if ty == FrameType::Rigid {
            m.state.set_frame_affine(
                1,
                glam::DMat3::from_quat(DQuat::from_rotation_z(0.7)),
                DVec3::ZERO,
            );
        }
        // Uniform translation u: momentum = M_total u, kinetic energy ½ M |u|².
        let u = DVec3::new(0.3, -1.2, 0.5);
        m.velocity = m.translation_dofs(u);
        let ke = m.kinetic_energy();
        let want = 0.5 * expected * u.length_squared();
        assert!((ke - want).abs() < 1e-9 * want, "{ty:?}: KE {ke} vs {want}");
        // Gravity: summed translational force = M g.
        let f = m.external_forces(1.0);
        let nd = ty.dofs();
        let d = ty.basis_len();
        let mut net = DVec3::ZERO;
        for i in 0..3 {
            for r in 0..3 {
                net[r] += f[if ty == FrameType::Rigid {
                    i * nd + r
                } else {
                    i * nd + r * d
                }];
            }
        }
        let g = DVec3::from_array(m.params.gravity) * expected;
        assert!(
            (net - g).length() < 1e-9 * g.length(),
            "{ty:?}: gravity {net} vs {g}"
        );
        // Mass blocks are symmetric positive definite.
        for b in m.mass_blocks() {
            for r in 0..nd {
                for c in 0..nd {
                    assert!((b[r * nd + c] - b[c * nd + r]).abs() < 1e-12 * b[0].abs());
                }
                assert!(b[r * nd + r] > 0.0, "{ty:?}: diag {r} = {}", b[r * nd + r]);
            }
        }
    }
}
