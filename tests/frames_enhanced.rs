//! The enhanced assumed strain option (`FrameParams::enhanced_strain`):
//! patch test, no zero-energy modes, forces and stiffness consistent with the
//! condensed energy. (Its effect, Poisson locking removed, is checked on the
//! cantilever in frames_static.rs.)

mod frames_util;
use frames_util::*;
use glam::{DMat3, DVec3};
use voxframe::frames::{FrameModel, FrameParams, FrameType, IntegrationCount};
use voxframe::gpu::Exec;
use voxframe::voxel::Material;

fn model(frames: &[[f64; 3]], fixed: &[bool], ip: usize, eas: bool) -> FrameModel {
    let grid = box_grid(
        [11, 3, 3],
        0.01,
        Material {
            density: 1000.0,
            young: 1e5,
            poisson: 0.3,
        },
    );
    let w = inverse_distance(&grid, frames);
    let params = FrameParams {
        integration_points: IntegrationCount::Count(ip),
        enhanced_strain: eas,
        gravity: [0.0; 3],
        ..Default::default()
    };
    FrameModel::build(&Exec::Cpu, &grid, &w, frames, fixed, params).unwrap()
}

const TWO: [[f64; 3]; 2] = [[0.005, 0.015, 0.015], [0.105, 0.015, 0.015]];
const THREE: [[f64; 3]; 3] = [
    [0.005, 0.015, 0.015],
    [0.055, 0.005, 0.025],
    [0.105, 0.015, 0.015],
];

/// Every frame given the same affine map: F is that map at every sample, the
/// enhancement is inactive (constant strain: α = 0), so the forces equal the
/// plain model's to 1e-10 of their scale and their net sum vanishes.
#[test]
fn enhanced_patch_test() {
    for (frames, ip) in [(&TWO[..], 3), (&THREE[..], 7)] {
        let fixed = vec![false; frames.len()];
        let mat = DMat3::from_cols(
            DVec3::new(1.05, 0.03, -0.02),
            DVec3::new(0.04, 0.96, 0.01),
            DVec3::new(-0.03, 0.02, 1.02),
        );
        let mut out = Vec::new();
        for eas in [true, false] {
            let mut m = model(frames, &fixed, ip, eas);
            for i in 0..frames.len() {
                m.state
                    .set_frame_affine(i, mat, DVec3::new(0.01, -0.02, 0.005));
            }
            let (f, e) = m.forces();
            let ferr = m
                .deformation_gradients()
                .iter()
                .map(|g| {
                    (*g - mat)
                        .abs()
                        .to_cols_array()
                        .iter()
                        .cloned()
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            assert!(ferr < 1e-10, "F error {ferr}");
            out.push((f, e));
        }
        let scale = out[1].0.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let diff = out[0]
            .0
            .iter()
            .zip(&out[1].0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let net: f64 = (0..3)
            .map(|r| {
                (0..frames.len())
                    .map(|i| out[0].0[i * 12 + r * 4])
                    .sum::<f64>()
                    .abs()
            })
            .fold(0.0, f64::max);
        eprintln!("{} frames, {ip} points: |f_eas - f| {diff:.1e}, net {net:.1e} (scale {scale:.1e}), energy {:.6e} vs {:.6e}", frames.len(), out[0].1, out[1].1);
        assert!(diff < 1e-10 * scale, "forces differ by {diff}");
        assert!(net < 1e-10 * scale, "net force {net}");
        assert!((out[0].1 - out[1].1).abs() < 1e-12 * out[1].1, "energy");
    }
}

fn cholesky_min_pivot(a: &[f64], n: usize) -> f64 {
    let mut l = vec![0.0; n * n];
    let mut min = f64::INFINITY;
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        min = min.min(d);
        if d <= 0.0 {
            return d;
        }
        let dj = d.sqrt();
        l[j * n + j] = dj;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + i.min(j)] = s / dj;
        }
    }
    min
}

/// Two frames (one held) and three points, three frames and seven: the
/// stiffness `−K` on free DOFs stays positive definite with the enhancement
/// (Cholesky pivots > 1e-9 of the largest diagonal), and the enhancement only
/// relaxes: the energy of a random displacement is ≤ the plain one.
#[test]
fn enhanced_has_no_zero_energy_modes() {
    for (frames, ip) in [(&TWO[..], 3), (&THREE[..], 7), (&THREE[..], 3)] {
        let mut fixed = vec![false; frames.len()];
        fixed[0] = true;
        let m = model(frames, &fixed, ip, true);
        let n = m.ndof();
        let k = m.assemble_stiffness();
        let free: Vec<usize> = (0..n).filter(|&i| !fixed[i / 12]).collect();
        let nf = free.len();
        let a: Vec<f64> = free
            .iter()
            .flat_map(|&r| free.iter().map(move |&c| (r, c)))
            .map(|(r, c)| -0.5 * (k[r * n + c] + k[c * n + r]))
            .collect();
        let diag = (0..nf).map(|i| a[i * nf + i]).fold(0.0, f64::max);
        let piv = cholesky_min_pivot(&a, nf);
        let asym = (0..n * n)
            .map(|i| (k[i] - k[(i % n) * n + i / n]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{} frames, {ip} points: min Cholesky pivot {:.2e} of max diagonal, asymmetry {:.1e}",
            frames.len(),
            piv / diag,
            asym / diag
        );
        assert!(
            piv > 1e-9 * diag,
            "not positive definite: pivot {piv:.3e}, diag {diag:.3e}"
        );
        assert!(asym < 1e-8 * diag, "K not symmetric: {asym:.3e}");
        // Relaxation: energy with EAS ≤ without, for a random displacement.
        let mut rng = Rng(7);
        let dq: Vec<f64> = (0..n)
            .map(|i| if fixed[i / 12] { 0.0 } else { 1e-3 * rng.sym() })
            .collect();
        let mut e = [0.0; 2];
        for (j, eas) in [true, false].into_iter().enumerate() {
            let mut mm = model(frames, &fixed, ip, eas);
            mm.state.apply(&dq, 1.0);
            e[j] = mm.forces().1;
        }
        eprintln!("  energy with EAS {:.4e}, without {:.4e}", e[0], e[1]);
        assert!(e[0] <= e[1] * (1.0 + 1e-12) && e[0] > 0.0, "{e:?}");
    }
}

/// Forces are −∂W/∂q of the condensed energy at a deformed state (central
/// differences, 1e-5), and the product is ∂f/∂q at rest (1e-5; away from rest
/// the corotational tangent omits the rotation's change, as without EAS).
#[test]
fn enhanced_forces_and_stiffness_are_derivatives() {
    let fixed = [false, false, false];
    let mut m = model(&THREE, &fixed, 7, true);
    let n = m.ndof();
    let mut rng = Rng(11);
    let dq: Vec<f64> = (0..n).map(|_| 2e-3 * rng.sym()).collect();
    m.state.apply(&dq, 1.0);
    let (f0, _) = m.forces();
    let dir: Vec<f64> = (0..n).map(|_| rng.sym()).collect();
    let eps = 1e-6;
    let s0 = m.state.clone();
    let at = |s: f64, m: &mut FrameModel| {
        m.state = s0.clone();
        m.state.apply(&dir, s);
        m.forces()
    };
    let (fp, ep) = at(eps, &mut m);
    let (fm, em) = at(-eps, &mut m);
    let dw = (ep - em) / (2.0 * eps);
    let fdir: f64 = f0.iter().zip(&dir).map(|(a, b)| a * b).sum();
    let _ = (fp, fm);
    let mut r = model(&THREE, &fixed, 7, true);
    let kv = r.stiffness_product(&dir);
    let r0 = r.state.clone();
    r.state.apply(&dir, eps);
    let (fp, _) = r.forces();
    r.state = r0;
    r.state.apply(&dir, -eps);
    let (fm, _) = r.forces();
    let kfd: Vec<f64> = fp
        .iter()
        .zip(&fm)
        .map(|(a, b)| (a - b) / (2.0 * eps))
        .collect();
    let num = kfd
        .iter()
        .zip(&kv)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let den = kfd.iter().map(|a| a * a).sum::<f64>().sqrt();
    eprintln!(
        "-dW/ds {:.6e} vs f·dir {fdir:.6e}; |Kv - FD| / |FD| = {:.2e}",
        -dw,
        num / den
    );
    assert!(
        (fdir + dw).abs() <= 1e-5 * dw.abs().max(1e-30),
        "force {fdir} vs -dW {}",
        -dw
    );
    assert!(num <= 1e-5 * den, "stiffness {:.3e}", num / den);
}

/// Settings the enhancement does not support are refused with an error
/// (a hyperelastic law on the corotational strain, the volume law alone,
/// Green-Lagrange Hooke with a volume term); per-voxel integration and the
/// enhanced Green-Lagrange strain (`tests/frames_large.rs`) are supported.
#[test]
fn enhanced_refuses_unsupported_accepts_voxels() {
    use voxframe::material::{Law, StrainMeasure};
    let grid = box_grid([5, 3, 3], 0.01, Material::default());
    let w = inverse_distance(&grid, &TWO);
    let params = FrameParams {
        integration_points: IntegrationCount::Voxels,
        enhanced_strain: true,
        ..Default::default()
    };
    let with = |strain, law, volume_factor| FrameParams {
        strain,
        law,
        volume_factor,
        ..params.clone()
    };
    let build = |p: FrameParams| FrameModel::build(&Exec::Cpu, &grid, &w, &TWO, &[true, false], p);
    for (s, l, v) in [
        (StrainMeasure::Corotational, Law::NeoHookean, 0.0),
        (StrainMeasure::GreenLagrange, Law::Volume, 0.0),
        (StrainMeasure::GreenLagrange, Law::Hooke, 0.5),
    ] {
        assert!(build(with(s, l, v)).is_err(), "{s:?} {l:?} {v}");
    }
    for (s, l) in [
        (StrainMeasure::Corotational, Law::Hooke),
        (StrainMeasure::GreenLagrange, Law::Hooke),
        (StrainMeasure::GreenLagrange, Law::NeoHookean),
    ] {
        let r = build(with(s, l, 0.0));
        assert!(r.is_ok(), "{s:?} {l:?}: {:?}", r.err());
    }
    let _ = FrameType::Affine;
}

/// The dense stiffness of the direct solve with enhanced strain per voxel
/// group (plain per-sample assembly plus the condensed correction per group)
/// equals the columns of the matrix-free product at a deformed, rotated state,
/// for affine and quadratic frames: the faster assembly changes nothing.
#[test]
fn enhanced_assembly_matches_products() {
    for ty in [FrameType::Affine, FrameType::Quadratic] {
        let grid = box_grid(
            [13, 3, 4],
            0.01,
            Material {
                density: 1000.0,
                young: 1e5,
                poisson: 0.3,
            },
        );
        let xs = [0.015, 0.065, 0.115];
        let frames: Vec<[f64; 3]> = xs.iter().map(|&x| [x, 0.015, 0.02]).collect();
        let w = hats_along_x(&grid, &xs, |_| 1.0);
        let fixed = [true, false, false];
        let build = |eas: bool| {
            let params = FrameParams {
                frame_type: ty,
                integration_points: IntegrationCount::Voxels,
                enhanced_strain: eas,
                gravity: [0.0; 3],
                ..Default::default()
            };
            let mut m = FrameModel::build(&Exec::Cpu, &grid, &w, &frames, &fixed, params).unwrap();
            let n = m.ndof();
            let nd = ty.dofs();
            let v: Vec<f64> = (0..n)
                .map(|k| {
                    if k < nd {
                        0.0
                    } else {
                        0.02 * ((k * 7 % 11) as f64 / 11.0 - 0.5)
                    }
                })
                .collect();
            m.state.apply(&v, 1.0);
            m.forces();
            m
        };
        let m = build(true);
        let cols = m.assemble_stiffness();
        let scale = cols.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let plain = build(false).assemble_positive_stiffness(false);
        let change = cols
            .iter()
            .zip(&plain)
            .fold(0.0f64, |a, (c, k)| a.max((c + k).abs()));
        eprintln!("{ty:?}: the enhancement changes K by {change:.2e} of {scale:.2e}");
        assert!(
            change > 1e-6 * scale,
            "{ty:?}: the enhancement changes nothing ({change:.2e})"
        );
        for geometric in [false, true] {
            let ks = m.assemble_positive_stiffness(geometric);
            let err = cols
                .iter()
                .zip(&ks)
                .fold(0.0f64, |a, (c, k)| a.max((c + k).abs()));
            eprintln!("{ty:?} geometric {geometric}: max |K_s + K| = {err:.2e} of {scale:.2e}");
            assert!(err <= 1e-10 * scale, "{ty:?}: {err:.2e} of {scale:.2e}");
        }
    }
}
