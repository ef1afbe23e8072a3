//! GPU against CPU for the combinations the first GPU path lacked: the volume
//! law, neo-Hookean and Mooney-Rivlin (each with both strain measures), the
//! extra volume term `k/2 (J−1)²` on Hooke, and dual-quaternion blending of
//! rigid frames with every law. For each: forces, stiffness products, a
//! 20-step implicit Euler trajectory (state kept on the GPU, read back once by
//! `sync`), and the GPU patch test. Grid 13×7×5 (455 voxels: 8 workgroups of
//! 64 in voxels mode; 9 integration points otherwise), 4 frames.
//!
//! Tolerances (why):
//! - forces and `K v`: 1e-4 of the largest component, at a random state of
//!   DOF perturbations 0.01 (strains up to ~0.1 at voxels beside a frame,
//!   where ∇w is large; at 0.02 a few of those near-inverted voxels push the
//!   Green-Lagrange Mooney-Rivlin force difference to 1.4e-4 on llvmpipe). The GPU works in f32;
//!   strains of ~1e-2 come from `FᵀF − I` or `RᵀF − I` (2 of 7 digits lost)
//!   and the invariant laws add `Ī1 − 3`, `J − 1` and `C⁻¹` of near-identity
//!   matrices (another digit), summed over a few hundred slots.
//! - energies: 1e-3 relative (the invariant energies `C10 (Ī1 − 3)` cancel to
//!   the strain squared, ~1e-4 of the terms, so f32 keeps ~3 digits).
//! - trajectory: 1e-3 of the largest frame displacement after 20 steps: the
//!   GPU CG stops at a 1e-5 relative residual (f32 floor) against 1e-8 on the
//!   CPU, so each step's Δv differs by ~1e-5 relative, accumulated over 20 steps.
//! - patch: F equals the imposed map to 1e-5 (f32 of O(1) entries through a
//!   sum of 4 weighted blends); the net force, and every force of a rigid
//!   motion, vanish to 1e-5 of the force scale (a 1% stretch's forces).

mod common;
mod frames_util;
use frames_util::*;
use glam::{DMat3, DQuat, DVec3};
use voxframe::frames::{Blending, FrameModel, FrameParams, FrameType, IntegrationCount};
use voxframe::gpu::Exec;
use voxframe::material::{Law, StrainMeasure};
use voxframe::voxel::Material;

const FRAMES: [[f64; 3]; 4] = [
    [0.01, 0.01, 0.01],
    [0.11, 0.02, 0.03],
    [0.03, 0.06, 0.02],
    [0.1, 0.05, 0.04],
];

/// A law with its extra volume factor.
#[derive(Clone, Copy, Debug)]
struct Case {
    ty: FrameType,
    bl: Blending,
    st: StrainMeasure,
    law: Law,
    volume_factor: f64,
}

fn new_cases() -> Vec<Case> {
    let mut v = Vec::new();
    for st in [StrainMeasure::GreenLagrange, StrainMeasure::Corotational] {
        for (law, vf) in [
            (Law::Volume, 0.0),
            (Law::NeoHookean, 0.0),
            (Law::MooneyRivlin, 0.0),
            (Law::Hooke, 0.5),
            (Law::MooneyRivlin, 0.5),
        ] {
            for (ty, bl) in [
                (FrameType::Rigid, Blending::Linear),
                (FrameType::Affine, Blending::Linear),
                (FrameType::Quadratic, Blending::Linear),
                (FrameType::Rigid, Blending::DualQuaternion),
            ] {
                v.push(Case {
                    ty,
                    bl,
                    st,
                    law,
                    volume_factor: vf,
                });
            }
        }
        // Dual quaternions with the plain Hooke law are new on the GPU too.
        v.push(Case {
            ty: FrameType::Rigid,
            bl: Blending::DualQuaternion,
            st,
            law: Law::Hooke,
            volume_factor: 0.0,
        });
    }
    v
}

fn params(c: Case, ip: IntegrationCount) -> FrameParams {
    FrameParams {
        frame_type: c.ty,
        blending: c.bl,
        strain: c.st,
        law: c.law,
        volume_factor: c.volume_factor,
        integration_points: ip,
        ..Default::default()
    }
}

fn grid() -> voxframe::voxel::VoxelGrid {
    box_grid(
        [13, 7, 5],
        0.01,
        Material {
            density: 1000.0,
            young: 1e5,
            poisson: 0.3,
        },
    )
}

fn build(exec: &Exec, p: FrameParams) -> FrameModel {
    let g = grid();
    let w = inverse_distance(&g, &FRAMES);
    FrameModel::build(exec, &g, &w, &FRAMES, &[true, false, false, false], p).unwrap()
}

fn pair(exec: &Exec, c: Case, ip: IntegrationCount) -> (FrameModel, FrameModel) {
    (build(&Exec::Cpu, params(c, ip)), build(exec, params(c, ip)))
}

fn maxabs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, b| a.max(b.abs()))
}

fn maxdiff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

fn tag(c: Case) -> String {
    format!(
        "{:?} {:?} {:?} {:?} vf {}",
        c.ty, c.bl, c.st, c.law, c.volume_factor
    )
}

#[test]
fn forces_and_stiffness_products_match_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    let (mut worst_f, mut worst_k, mut worst_e, mut worst_df) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (i, c) in new_cases().into_iter().enumerate() {
        // Voxels mode (455 samples, several workgroups) for every other case.
        let ip = if i % 2 == 0 {
            IntegrationCount::Voxels
        } else {
            IntegrationCount::Count(9)
        };
        let (mut cm, mut gm) = pair(&exec, c, ip);
        let n = cm.ndof();
        let mut rng = Rng(11 + i as u64);
        let dq: Vec<f64> = (0..n).map(|_| 0.01 * rng.sym()).collect();
        cm.state.apply(&dq, 1.0);
        gm.state.apply(&dq, 1.0);
        let (fc, ec) = cm.forces();
        // The GPU's corotational rotation is warm-started (8 iterations a
        // pass, as in stepping): a few passes converge it to the CPU's.
        for _ in 0..3 {
            gm.forces_gpu().unwrap();
        }
        let (fg, eg) = gm.forces_gpu().unwrap();
        let t = format!("{} {ip:?}", tag(c));
        // The mapping alone: F per sample.
        let (dfc, dfg) = (
            cm.deformation_gradients(),
            gm.deformation_gradients_gpu().unwrap(),
        );
        let ferr = dfc.iter().zip(&dfg).fold(0.0f64, |m, (a, b)| {
            m.max(
                (*a - *b)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .cloned()
                    .fold(0.0, f64::max),
            )
        });
        assert!(ferr < 1e-5, "{t}: F error {ferr:.2e}");
        let err = maxdiff(&fc, &fg) / maxabs(&fc);
        assert!(err < 1e-4, "{t}: force error {err:.2e}");
        let eerr = (ec - eg).abs() / ec.abs();
        assert!(eerr < 1e-3, "{t}: energy {ec} vs {eg}");
        let v: Vec<f64> = (0..n).map(|_| rng.sym()).collect();
        let kc = cm.stiffness_product(&v);
        let kg = gm.stiffness_product_gpu(&v).unwrap();
        let kerr = maxdiff(&kc, &kg) / maxabs(&kc);
        assert!(kerr < 1e-4, "{t}: K v error {kerr:.2e}");
        eprintln!(
            "{t}: {} samples, F err {ferr:.1e}, force err {err:.1e}, energy err {eerr:.1e}, Kv err {kerr:.1e}",
            cm.samples.samples.len()
        );
        worst_f = worst_f.max(err);
        worst_k = worst_k.max(kerr);
        worst_e = worst_e.max(eerr);
        worst_df = worst_df.max(ferr);
    }
    eprintln!(
        "worst: F {worst_df:.1e}, force {worst_f:.1e}, energy {worst_e:.1e}, Kv {worst_k:.1e}"
    );
}

#[test]
fn trajectory_20_steps_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    let mut worst = 0.0f64;
    for c in new_cases() {
        // The volume law alone has no shear stiffness: the frames then shear
        // freely under gravity (metres in 20 steps on the CPU too), an
        // ill-posed motion whose f32/f64 paths part ways. Its forces, K v and
        // patch test are above; here the volume term rides on Hooke and
        // Mooney-Rivlin.
        if c.law == Law::Volume {
            continue;
        }
        // Time budget: every law on affine frames; rigid linear and quadratic
        // frames with one law per strain measure, dual quaternions with three
        // (their kernels differ from the affine ones only in the mapping,
        // which the force test covers for every law).
        let one_law = match c.st {
            StrainMeasure::GreenLagrange => c.law == Law::NeoHookean,
            StrainMeasure::Corotational => c.law == Law::MooneyRivlin && c.volume_factor > 0.0,
        };
        if c.bl == Blending::Linear && c.ty != FrameType::Affine && !one_law {
            continue;
        }
        // Dual quaternions: neo-Hookean, Mooney-Rivlin + volume term, Hooke.
        if c.bl == Blending::DualQuaternion
            && !(c.law == Law::NeoHookean
                || (c.law == Law::MooneyRivlin && c.volume_factor > 0.0)
                || (c.law == Law::Hooke && c.volume_factor == 0.0))
        {
            continue;
        }
        let (mut cm, mut gm) = pair(&exec, c, IntegrationCount::Count(9));
        let mut cg_gpu = 0;
        for _ in 0..20 {
            cm.step().unwrap();
            let r = gm.step().unwrap();
            cg_gpu += r.cg.iterations;
        }
        assert!(gm.gpu_state_ahead());
        gm.sync().unwrap();
        assert!(!gm.gpu_state_ahead());
        let rest = FrameModel::build_rest_a(&cm);
        let disp: Vec<f64> = cm.state.a.iter().zip(&rest).map(|(a, b)| a - b).collect();
        let diff = maxdiff(&cm.state.a, &gm.state.a);
        let err = diff / maxabs(&disp);
        let verr = maxdiff(&cm.velocity, &gm.velocity) / maxabs(&cm.velocity);
        let (ec, eg) = (cm.elastic_energy(), gm.elastic_energy());
        eprintln!(
            "{}: max frame displacement {:.3e}, CPU-GPU {diff:.2e} ({err:.1e}), velocity {verr:.1e}, energy {ec:.3e} vs {eg:.3e}, GPU CG {cg_gpu} its",
            tag(c),
            maxabs(&disp)
        );
        assert!(cg_gpu > 0, "{}: the GPU CG never iterated", tag(c));
        assert!(
            maxabs(&disp) > 1e-3,
            "{}: nothing moved, the test is void",
            tag(c)
        );
        assert!(err < 1e-3, "{}: trajectory differs by {err:.2e}", tag(c));
        assert!(verr < 1e-2, "{}: velocity differs by {verr:.2e}", tag(c));
        assert!(
            (ec - eg).abs() < 1e-2 * ec.abs(),
            "{}: energy {ec} vs {eg}",
            tag(c)
        );
        worst = worst.max(err);
    }
    eprintln!("worst trajectory difference {worst:.1e} of the displacement");
}

/// Every frame gets the same map — affine for affine/quadratic frames, a
/// rotation + translation for rigid ones (linear or dual quaternions): F is
/// that map at every sample, the net force vanishes, and a rigid motion gives
/// no force at all, for every new law and strain.
#[test]
fn gpu_patch_test() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    let stretch = DMat3::from_cols(
        DVec3::new(1.05, 0.03, -0.02),
        DVec3::new(0.04, 0.96, 0.01),
        DVec3::new(-0.03, 0.02, 1.02),
    );
    let rot = DMat3::from_quat(DQuat::from_scaled_axis(DVec3::new(0.3, -0.5, 0.2)));
    let shift = DVec3::new(0.1, 0.0, -0.05);
    let (mut worst_f, mut worst_net, mut worst_rigid) = (0.0f64, 0.0f64, 0.0f64);
    for c in new_cases() {
        let t = tag(c);
        // Force scale: a 1% uniform stretch of affine frames with this law.
        let mut a = build(
            &exec,
            params(
                Case {
                    ty: FrameType::Affine,
                    bl: Blending::Linear,
                    ..c
                },
                IntegrationCount::Voxels,
            ),
        );
        for i in 0..4 {
            a.state
                .set_frame_affine(i, DMat3::from_diagonal(DVec3::splat(1.01)), DVec3::ZERO);
        }
        let scale = maxabs(&a.forces_gpu().unwrap().0);
        let mut g = build(&exec, params(c, IntegrationCount::Voxels));
        let maps: &[DMat3] = if c.ty == FrameType::Rigid {
            &[rot]
        } else {
            &[stretch, rot]
        };
        for &map in maps {
            for i in 0..4 {
                g.state.set_frame_affine(i, map, shift);
            }
            // Corotational warm start needs a few passes to reach the rotation.
            let mut f = g.forces_gpu().unwrap().0;
            for _ in 0..4 {
                f = g.forces_gpu().unwrap().0;
            }
            let ferr = g
                .deformation_gradients_gpu()
                .unwrap()
                .iter()
                .map(|fm| {
                    (*fm - map)
                        .abs()
                        .to_cols_array()
                        .iter()
                        .cloned()
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            assert!(ferr < 1e-5, "{t}: F error {ferr:.2e}");
            let nd = c.ty.dofs();
            let d = c.ty.basis_len();
            let mut net = DVec3::ZERO;
            for i in 0..4 {
                for r in 0..3 {
                    net[r] += f[if c.ty == FrameType::Rigid {
                        i * nd + r
                    } else {
                        i * nd + r * d
                    }];
                }
            }
            let nerr = net.length() / scale;
            assert!(nerr < 1e-5, "{t}: net force {net} (scale {scale:.3e})");
            worst_f = worst_f.max(ferr);
            worst_net = worst_net.max(nerr);
            if map == rot {
                let rerr = maxabs(&f) / scale;
                assert!(rerr < 1e-5, "{t}: rigid-motion force {rerr:.2e} of scale");
                worst_rigid = worst_rigid.max(rerr);
            }
        }
    }
    eprintln!("patch: worst F error {worst_f:.1e}, net force {worst_net:.1e}, rigid-motion force {worst_rigid:.1e} (of a 1% stretch)");
}

/// What the GPU path cannot do is a one-line error, not a panic: the
/// dual-quaternion mapping holds at most 8 influences per sample.
#[test]
fn unsupported_is_an_error() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    let g = grid();
    let frames: Vec<[f64; 3]> = (0..9)
        .map(|i| [0.01 + 0.014 * i as f64, 0.01 + 0.005 * (i % 3) as f64, 0.02])
        .collect();
    let w = inverse_distance(&g, &frames);
    let p = FrameParams {
        frame_type: FrameType::Rigid,
        blending: Blending::DualQuaternion,
        integration_points: IntegrationCount::Count(12),
        ..Default::default()
    };
    let mut fixed = vec![false; 9];
    fixed[0] = true;
    let e = FrameModel::build(&exec, &g, &w, &frames, &fixed, p.clone())
        .err()
        .expect("9 influences exceed the GPU DQ mapping");
    assert!(!e.to_string().contains('\n'), "{e}");
    // The CPU takes it.
    assert!(FrameModel::build(&Exec::Cpu, &g, &w, &frames, &fixed, p).is_ok());
}

/// The geometric stiffness (exact tangent: `δF σ` for Green-Lagrange; the
/// rotation rate's terms for corotational) on the GPU against the CPU, for
/// `K v` (tolerance 1e-4 as above) for 3 laws × 3 mappings × 2 strains, and
/// 20-step trajectories (1e-3) for neo-Hookean on affine and DQ frames.
#[test]
fn geometric_stiffness_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    let mut worst = (0.0f64, 0.0f64);
    for st in [StrainMeasure::GreenLagrange, StrainMeasure::Corotational] {
        for (law, vf) in [
            (Law::Hooke, 0.0),
            (Law::NeoHookean, 0.0),
            (Law::MooneyRivlin, 0.5),
        ] {
            for (ty, bl) in [
                (FrameType::Affine, Blending::Linear),
                (FrameType::Quadratic, Blending::Linear),
                (FrameType::Rigid, Blending::DualQuaternion),
            ] {
                let c = Case {
                    ty,
                    bl,
                    st,
                    law,
                    volume_factor: vf,
                };
                let p = FrameParams {
                    geometric_stiffness: true,
                    ..params(c, IntegrationCount::Count(9))
                };
                let (mut cm, mut gm) = (build(&Exec::Cpu, p.clone()), build(&exec, p));
                let n = cm.ndof();
                let mut rng = Rng(3);
                let dq: Vec<f64> = (0..n).map(|_| 0.01 * rng.sym()).collect();
                cm.state.apply(&dq, 1.0);
                gm.state.apply(&dq, 1.0);
                cm.forces();
                for _ in 0..4 {
                    gm.forces_gpu().unwrap();
                }
                let v: Vec<f64> = (0..n).map(|_| rng.sym()).collect();
                let kc = cm.stiffness_product(&v);
                let kg = gm.stiffness_product_gpu(&v).unwrap();
                let kerr = maxdiff(&kc, &kg) / maxabs(&kc);
                assert!(kerr < 1e-4, "{} geometric: K v error {kerr:.2e}", tag(c));
                let mut traj = f64::NAN; // NaN: no trajectory for this case
                                         // Trajectories (time budget): neo-Hookean, affine and DQ frames.
                if law == Law::NeoHookean && ty != FrameType::Quadratic {
                    let p = FrameParams {
                        geometric_stiffness: true,
                        ..params(c, IntegrationCount::Count(9))
                    };
                    let (mut cm, mut gm) = (build(&Exec::Cpu, p.clone()), build(&exec, p));
                    for _ in 0..20 {
                        cm.step().unwrap();
                        gm.step().unwrap();
                    }
                    gm.sync().unwrap();
                    let rest = FrameModel::build_rest_a(&cm);
                    let disp: Vec<f64> = cm.state.a.iter().zip(&rest).map(|(a, b)| a - b).collect();
                    traj = maxdiff(&cm.state.a, &gm.state.a) / maxabs(&disp);
                    assert!(traj < 1e-3, "{} geometric: trajectory {traj:.2e}", tag(c));
                    worst.1 = worst.1.max(traj);
                }
                eprintln!(
                    "{} geometric: Kv err {kerr:.1e}, trajectory {traj:.1e}",
                    tag(c)
                );
                worst.0 = worst.0.max(kerr);
            }
        }
    }
    eprintln!(
        "geometric stiffness: worst Kv {:.1e}, trajectory {:.1e}",
        worst.0, worst.1
    );
}

/// Point loads reach the frames through `Jᵀ` (eq. 5.21): constant A-form
/// forces for linear blending, the dual-quaternion Jacobian at the current
/// state (`dq_loads` pass, every step) otherwise. 20 steps with a tip load
/// and no gravity, GPU against CPU (tolerance as for the trajectories).
#[test]
fn point_load_trajectory_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    for (ty, bl) in [
        (FrameType::Affine, Blending::Linear),
        (FrameType::Rigid, Blending::Linear),
        (FrameType::Rigid, Blending::DualQuaternion),
    ] {
        let p = FrameParams {
            frame_type: ty,
            blending: bl,
            law: Law::NeoHookean,
            gravity: [0.0; 3],
            integration_points: IntegrationCount::Count(9),
            ..Default::default()
        };
        let mut cm = build(&Exec::Cpu, p.clone());
        let mut gm = build(&exec, p);
        for m in [&mut cm, &mut gm] {
            m.add_load([0.125, 0.035, 0.045], [0.0, 0.3, -1.0]).unwrap();
            m.add_load([0.095, 0.005, 0.005], [0.5, 0.0, 0.0]).unwrap();
        }
        for _ in 0..20 {
            cm.step().unwrap();
            gm.step().unwrap();
        }
        gm.sync().unwrap();
        let rest = FrameModel::build_rest_a(&cm);
        let disp: Vec<f64> = cm.state.a.iter().zip(&rest).map(|(a, b)| a - b).collect();
        let err = maxdiff(&cm.state.a, &gm.state.a) / maxabs(&disp);
        eprintln!(
            "{ty:?} {bl:?} point loads: max frame displacement {:.3e}, CPU-GPU {err:.1e} of it",
            maxabs(&disp)
        );
        assert!(
            maxabs(&disp) > 1e-4,
            "{ty:?} {bl:?}: the loads moved nothing"
        );
        assert!(
            err < 1e-3,
            "{ty:?} {bl:?}: loaded trajectory differs by {err:.2e}"
        );
    }
}

/// Dual-quaternion skinning (`skin.wgsl::skin_dq`) against the CPU blend:
/// 1001 random points at a perturbed state, then a mesh attached to a GPU
/// model, skinned from the GPU frames after 10 steps with no sync. 1e-5 m:
/// f32 of ~0.1 m coordinates through a normalised blend.
#[test]
fn dq_skinning_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    let c = Case {
        ty: FrameType::Rigid,
        bl: Blending::DualQuaternion,
        st: StrainMeasure::Corotational,
        law: Law::Hooke,
        volume_factor: 0.0,
    };
    let (mut cm, mut gm) = pair(&exec, c, IntegrationCount::Count(9));
    let mut rng = Rng(5);
    let pts: Vec<[f32; 3]> = (0..1001)
        .map(|_| {
            [
                (0.13 * rng.next()) as f32,
                (0.07 * rng.next()) as f32,
                (0.05 * rng.next()) as f32,
            ]
        })
        .collect();
    let mut probe = build(&Exec::Cpu, params(c, IntegrationCount::Count(9)));
    let dq: Vec<f64> = (0..probe.ndof()).map(|_| 0.3 * rng.sym()).collect();
    probe.state.apply(&dq, 1.0);
    let sw = probe.skin_weights(&pts).unwrap();
    let a = voxframe::frames::skin::skin(&Exec::Cpu, &probe, &sw).unwrap();
    let b = voxframe::frames::skin::skin(&exec, &probe, &sw).unwrap();
    let dist = |a: &[[f32; 3]], b: &[[f32; 3]]| {
        a.iter().zip(b).fold(0f32, |m, (p, q)| {
            m.max((0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f32::max))
        })
    };
    let moved = dist(&a, &pts);
    let err = dist(&a, &b);
    eprintln!("DQ skin: 1001 points moved up to {moved:.3} m, GPU-CPU {err:.1e} m");
    assert!(moved > 1e-2, "the perturbation moved nothing");
    assert!(err < 1e-5, "DQ skin error {err}");
    let verts: Vec<[f32; 3]> = pts[..77].to_vec();
    let mc = cm.attach_mesh(&verts).unwrap();
    let mg = gm.attach_mesh(&verts).unwrap();
    for _ in 0..10 {
        cm.step().unwrap();
        gm.step().unwrap();
    }
    let (pc, pg) = (
        cm.mesh_positions(mc).unwrap(),
        gm.mesh_positions(mg).unwrap(),
    );
    let merr = dist(&pc, &pg);
    eprintln!(
        "DQ attached mesh after 10 GPU steps (no sync): moved {:.3} m, GPU-CPU {merr:.1e} m",
        dist(&pc, &verts)
    );
    assert!(gm.gpu_state_ahead());
    assert!(merr < 1e-4, "attached DQ mesh differs by {merr} m");
}

/// The whole scene run (`app::run`) with a new combination on the GPU: the
/// step keeps its state on the GPU and the runner's per-step `sync` reads it
/// back for the energy. Against the same scene on the CPU: per-step energies
/// and the probe's displacement to 2e-2 relative — looser than above because
/// the GPU run also computes its shape functions and samples on the GPU (f32
/// weights), so the two models differ slightly, not only the stepping.
#[test]
fn scene_run_on_gpu_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    let scene = voxframe::scene::Scene::from_str(
        "[volume]\nshape = \"box\"\nsize = [0.13, 0.05, 0.05]\nvoxel = 0.01\n\
         [material]\nyoung = 1e5\n\
         [model]\nkind = \"frames\"\nframe_type = \"rigid\"\nblending = \"dual_quaternion\"\nframes = 4\n\
         integration_points = 9\nstrain = \"corotational\"\nlaw = \"neo_hookean\"\nvolume_stiffness = 2e4\n\
         [solver]\nmode = \"dynamic\"\nsteps = 10\n\
         [[fixed]]\nbox = [[0.0, 0.0, 0.0], [0.01, 0.05, 0.05]]\n\
         [[probe]]\npoint = [0.125, 0.025, 0.025]\n",
        "gpu_scene.toml",
    )
    .unwrap();
    let base = std::env::temp_dir().join(format!("vf-frames-gpu-{}", std::process::id()));
    let rc =
        voxframe::app::run(&scene, &base.join("cpu"), &Exec::Cpu, &Default::default()).unwrap();
    let rg = voxframe::app::run(&scene, &base.join("gpu"), &exec, &Default::default()).unwrap();
    let _ = std::fs::remove_dir_all(&base);
    assert_eq!(rc.energy.len(), 10);
    assert_eq!(rg.energy.len(), 10);
    let escale = rc.energy.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let eerr = rc
        .energy
        .iter()
        .zip(&rg.energy)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
        / escale;
    let (dc, dg) = (rc.probes[0].displacement, rg.probes[0].displacement);
    let dn = (0..3).map(|a| dc[a] * dc[a]).sum::<f64>().sqrt();
    let derr = (0..3).map(|a| (dc[a] - dg[a]).powi(2)).sum::<f64>().sqrt() / dn;
    eprintln!(
        "scene run, DQ neo-Hookean + volume term: energy {:.3e} vs {:.3e} (worst step {eerr:.1e}), probe {dn:.3e} m (differs {derr:.1e})",
        rc.energy[9], rg.energy[9]
    );
    assert!(dn > 1e-4, "the probe did not move");
    assert!(eerr < 2e-2, "energies differ by {eerr:.2e}");
    assert!(derr < 2e-2, "probe differs by {derr:.2e}");
}

/// `newton_steps = 3` (re-linearisation at `q0 + h v` inside a step) on the
/// GPU against the CPU over 10 steps (tolerance 1e-3 of the displacement, as
/// above). To show the iterations do something, the 1-iteration GPU run must
/// differ from the 3-iteration one by more than 10× the CPU-GPU difference.
#[test]
fn newton_steps_trajectory_matches_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    for c in [
        Case {
            ty: FrameType::Affine,
            bl: Blending::Linear,
            st: StrainMeasure::Corotational,
            law: Law::Hooke,
            volume_factor: 0.0,
        },
        Case {
            ty: FrameType::Rigid,
            bl: Blending::Linear,
            st: StrainMeasure::Corotational,
            law: Law::NeoHookean,
            volume_factor: 0.0,
        },
        Case {
            ty: FrameType::Rigid,
            bl: Blending::DualQuaternion,
            st: StrainMeasure::GreenLagrange,
            law: Law::MooneyRivlin,
            volume_factor: 0.5,
        },
    ] {
        let run = |exec: &Exec, newton: usize| {
            // The GPU's iteration (full steps, no line search) and its CPU twin.
            let p = FrameParams {
                newton_steps: newton,
                newton_line_search: false,
                ..params(c, IntegrationCount::Count(9))
            };
            let mut m = build(exec, p);
            for _ in 0..10 {
                m.step().unwrap();
            }
            m.sync().unwrap();
            m.state.a.clone()
        };
        let cpu = run(&Exec::Cpu, 3);
        let gpu3 = run(&exec, 3);
        let gpu1 = run(&exec, 1);
        let rest = build(&Exec::Cpu, params(c, IntegrationCount::Count(9))).build_rest_a();
        let disp: Vec<f64> = cpu.iter().zip(&rest).map(|(a, b)| a - b).collect();
        let err = maxdiff(&cpu, &gpu3) / maxabs(&disp);
        let effect = maxdiff(&gpu1, &gpu3) / maxabs(&disp);
        eprintln!(
            "{} newton_steps 3: CPU-GPU {err:.1e} of the displacement; 1 vs 3 iterations on the GPU {effect:.1e}",
            tag(c)
        );
        assert!(err < 1e-3, "{}: differs by {err:.2e}", tag(c));
        assert!(
            effect > 10.0 * err,
            "{}: iterations had no visible effect ({effect:.1e})",
            tag(c)
        );
    }
}
