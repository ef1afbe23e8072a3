//! Static validation: cantilever under gravity against Timoshenko beam
//! theory (thesis fig. 6.1) and a three-material bar under end traction
//! against the exact 1-D solution (thesis §4.2.2).

mod frames_util;
use frames_util::*;
use voxframe::frames::{FrameModel, FrameParams, FrameType, IntegrationCount};
use voxframe::gpu::Exec;
use voxframe::voxel::{Material, VoxelGrid};

const L: f64 = 0.8;
const E: f64 = 5e7;
const NU: f64 = 0.3;
const RHO: f64 = 1000.0;

/// Timoshenko tip deflection under self-weight with bending modulus `eb`.
fn timoshenko_tip_with(eb: f64, nu: f64) -> f64 {
    let (b, h, g) = (0.1, 0.1, 9.81);
    let a = b * h;
    let i = b * h * h * h / 12.0;
    let q = RHO * g * a;
    let gm = E / (2.0 * (1.0 + nu));
    q * L.powi(4) / (8.0 * eb * i) + q * L * L / (2.0 * (5.0 / 6.0) * gm * a)
}

fn timoshenko_tip() -> f64 {
    timoshenko_tip_with(E, NU)
}

fn cantilever_with(nframes: usize, ip: IntegrationCount, ty: FrameType, nu: f64) -> f64 {
    cantilever_eas(nframes, ip, ty, nu, false)
}

fn cantilever_eas(
    nframes: usize,
    ip: IntegrationCount,
    ty: FrameType,
    nu: f64,
    enhanced_strain: bool,
) -> f64 {
    let h = 0.02;
    let mut grid = VoxelGrid::empty([40, 5, 5], h, [0.0, -0.05, -0.05]);
    for i in 0..grid.len() {
        grid.set(
            i,
            Material {
                density: RHO,
                young: E,
                poisson: nu,
            },
            1,
        );
    }
    let xs: Vec<f64> = (0..nframes)
        .map(|j| L * j as f64 / (nframes - 1) as f64)
        .collect();
    let frames: Vec<[f64; 3]> = xs.iter().map(|&x| [x, 0.0, 0.0]).collect();
    let w = hats_along_x(&grid, &xs, |_| 1.0);
    let mut fixed = vec![false; nframes];
    fixed[0] = true;
    let params = FrameParams {
        frame_type: ty,
        integration_points: ip,
        static_tolerance: 1e-7,
        cg_tolerance: 1e-10,
        enhanced_strain,
        ..Default::default()
    };
    let mut m = FrameModel::build(&Exec::Cpu, &grid, &w, &frames, &fixed, params).unwrap();
    let rep = m.solve_static().unwrap();
    assert!(
        rep.converged,
        "{nframes} frames: static solve not converged: {rep:?}"
    );
    let tip = m.probe([L, 0.0, 0.0]).unwrap();
    eprintln!("{nframes} {ty:?} frames {ip:?} nu {nu} eas {enhanced_strain}: tip dz = {:.6e} (newton {}, cg {}, rel res {:.1e})", tip[2], rep.newton_iterations, rep.cg_iterations, rep.relative_residual);
    -tip[2]
}

/// Affine frames 2 → 3 → 5 → 9, voxel integration: the tip deflection
/// converges monotonically. With ν = 0 it ends within 10% of Timoshenko.
/// With ν = 0.3 it converges to the *Poisson-locked* beam: blend weights
/// that vary only along the axis keep every cross-section affine, so the
/// lateral strains cannot vary linearly over the section and the bending
/// modulus becomes λ + 2μ = E(1−ν)/((1+ν)(1−2ν)) (1.35 E); the test checks
/// that limit within 10%, and that quadratic frames (whose basis has the
/// yz, y², z² terms of anticlastic bending) reach Timoshenko within 10%.
#[test]
fn cantilever_converges_to_timoshenko() {
    for nu in [0.0, NU] {
        let want = timoshenko_tip_with(E, nu);
        let d: Vec<f64> = [2, 3, 5, 9]
            .iter()
            .map(|&n| cantilever_with(n, IntegrationCount::Voxels, FrameType::Affine, nu))
            .collect();
        eprintln!("nu {nu}: Timoshenko {want:.6e}; affine frames 2,3,5,9: {d:?}");
        for k in 1..d.len() {
            assert!(d[k] > d[k - 1], "not monotone: {d:?}");
        }
        let target = if nu == 0.0 {
            want
        } else {
            let lambda = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
            let mu = E / (2.0 * (1.0 + nu));
            timoshenko_tip_with(lambda + 2.0 * mu, nu)
        };
        let err = (d[3] - target).abs() / target;
        eprintln!(
            "nu {nu}: 9 affine frames {:.4e} vs target {target:.4e} ({:.1}%)",
            d[3],
            err * 100.0
        );
        assert!(
            err < 0.10,
            "nu {nu}: 9 frames {:.4e} vs {target:.4e} ({:.1}%)",
            d[3],
            err * 100.0
        );
    }
    let want = timoshenko_tip();
    let q = cantilever_with(5, IntegrationCount::Voxels, FrameType::Quadratic, NU);
    let err = (q - want).abs() / want;
    eprintln!(
        "5 quadratic frames, nu 0.3: {q:.4e} vs Timoshenko {want:.4e} ({:.1}%)",
        err * 100.0
    );
    assert!(
        err < 0.10,
        "quadratic: {q:.4e} vs {want:.4e} ({:.1}%)",
        err * 100.0
    );
}

/// Integration points (4 per frame interval) against the voxel reference,
/// 9 affine frames, ν = 0: within 10% of Timoshenko too.
#[test]
fn cantilever_with_integration_points() {
    let want = timoshenko_tip_with(E, 0.0);
    let d = cantilever_with(9, IntegrationCount::Count(32), FrameType::Affine, 0.0);
    let err = (d - want).abs() / want;
    assert!(
        err < 0.10,
        "9 frames, 32 points: {d:.4e} vs {want:.4e} ({:.1}%)",
        err * 100.0
    );
}

/// Three materials in series, two affine frames with compliance-distance
/// weights, end traction: the displacement profile is the exact 1-D one.
#[test]
fn bar_three_materials_exact_profile() {
    let h = 0.01;
    let nx = 60;
    let mut grid = VoxelGrid::empty([nx, 3, 3], h, [0.0, -0.015, -0.015]);
    let young = |x: usize| {
        if x < 20 {
            1e5
        } else if x < 40 {
            1e6
        } else {
            2e5
        }
    };
    for i in 0..grid.len() {
        let e = young(grid.coords(i)[0]);
        grid.set(
            i,
            Material {
                density: 1000.0,
                young: e,
                poisson: 0.0,
            },
            1,
        );
    }
    let len = nx as f64 * h;
    let xs = [0.0, len];
    let frames = [[0.0, 0.0, 0.0], [len, 0.0, 0.0]];
    let g2 = grid.clone();
    let w = hats_along_x(&grid, &xs, |i| 1e5 / g2.young[i] as f64);
    let area = 9.0 * h * h;
    let force = 0.09; // 100 Pa
    for ip in [IntegrationCount::Voxels, IntegrationCount::Count(3)] {
        let params = FrameParams {
            gravity: [0.0; 3],
            integration_points: ip,
            static_tolerance: 1e-9,
            cg_tolerance: 1e-12,
            ..Default::default()
        };
        let mut m =
            FrameModel::build(&Exec::Cpu, &grid, &w, &frames, &[true, false], params).unwrap();
        for y in 0..3 {
            for z in 0..3 {
                m.add_load(
                    [len, -0.01 + 0.01 * y as f64, -0.01 + 0.01 * z as f64],
                    [force / 9.0, 0.0, 0.0],
                )
                .unwrap();
            }
        }
        let rep = m.solve_static().unwrap();
        assert!(rep.converged, "{rep:?}");
        let exact = |x: f64| {
            let mut u = 0.0;
            let mut s = 0.0;
            while s < x - 1e-12 {
                let step = (x - s).min(h);
                u += force / area / young(((s + 0.5 * step) / h) as usize) * step;
                s += step;
            }
            u
        };
        let uend = exact(len);
        let mut worst: f64 = 0.0;
        for k in 0..nx {
            let x = (k as f64 + 0.5) * h;
            let p = m.probe([x, 0.0, 0.0]).unwrap();
            worst = worst.max((p[0] - x - exact(x)).abs() / uend);
        }
        eprintln!(
            "bar {ip:?}: u_end exact {uend:.5e}, worst profile error {:.3}% (newton {})",
            worst * 100.0,
            rep.newton_iterations
        );
        if ip == IntegrationCount::Voxels {
            assert!(worst < 0.02, "profile error {:.2}%", worst * 100.0);
        } else {
            assert!(
                worst < 0.10,
                "3 points: profile error {:.2}%",
                worst * 100.0
            );
        }
    }
}

/// Poisson locking (ν = 0.3): affine frames with the enhanced assumed strain
/// per integration point (transverse normal strains varying across the
/// section, condensed per point) converge monotonically 2 → 3 → 5 → 9 and
/// end within 10% of Timoshenko; without it the same points stay near the
/// locked λ + 2μ beam (> 15% short), so the test can fail.
#[test]
fn cantilever_poisson_unlocked_by_enhanced_strain() {
    let want = timoshenko_tip();
    let ip = |n: usize| IntegrationCount::Count(4 * (n - 1));
    let d: Vec<f64> = [2, 3, 5, 9]
        .iter()
        .map(|&n| cantilever_eas(n, ip(n), FrameType::Affine, NU, true))
        .collect();
    let locked = cantilever_eas(9, ip(9), FrameType::Affine, NU, false);
    eprintln!(
        "nu 0.3, Timoshenko {want:.4e}: EAS 2,3,5,9 frames {d:?}; 9 frames without EAS {locked:.4e}"
    );
    for k in 1..d.len() {
        assert!(d[k] > d[k - 1], "not monotone: {d:?}");
    }
    let err = (d[3] - want).abs() / want;
    assert!(
        err < 0.10,
        "EAS 9 frames {:.4e} vs {want:.4e} ({:.1}%)",
        d[3],
        err * 100.0
    );
    assert!(
        locked < 0.85 * want,
        "locking gone without EAS? {locked:.4e}"
    );
}
