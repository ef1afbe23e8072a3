//! Integration points (§5.3.2): region partition, LSQ splitting, moments,
//! compliance-averaged material (§6.1.3).

mod frames_util;
use frames_util::*;
use glam::DVec3;
use voxframe::frames::integration;
use voxframe::frames::{FrameType, IntegrationCount, WeightGradients};
use voxframe::voxel::{Material, VoxelGrid};

fn two_material_bar() -> VoxelGrid {
    let mut g = VoxelGrid::empty([23, 3, 4], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let e = if g.coords(i)[0] < 9 { 1e5 } else { 4e6 };
        g.set(
            i,
            Material {
                density: 1000.0,
                young: e,
                poisson: 0.25,
            },
            1,
        );
    }
    g
}

/// One region per frame set, then splits up to the requested count; volumes
/// sum to the material volume, moments match the voxels, weights at samples
/// sum to one, and the fitted weights of hat functions are near exact.
#[test]
fn regions_split_to_count_with_exact_moments() {
    let g = two_material_bar();
    let xs = [0.0, 0.08, 0.23];
    let w = hats_along_x(&g, &xs, |_| 1.0);
    for n in [1usize, 2, 5, 11] {
        let s = integration::build(
            &g,
            &w,
            3,
            FrameType::Affine,
            IntegrationCount::Count(n),
            WeightGradients::Given,
            1,
        )
        .unwrap();
        // Hats give two frame sets ({0,1} and {1,2}): at least 2 points.
        assert_eq!(s.points.len(), n.max(2), "requested {n}");
        let vol: f64 = s.points.iter().map(|p| p.volume).sum();
        let want = g.material_count() as f64 * 1e-6;
        assert!((vol - want).abs() < 1e-12, "volume {vol} vs {want}");
        assert_eq!(s.samples.len(), 6 * s.points.len());
        for p in &s.points {
            // The 6 samples reproduce the point's centroid and second moment.
            let smp: Vec<_> = s
                .samples
                .iter()
                .filter(|x| x.owner as usize == s.points.iter().position(|q| q == p).unwrap())
                .collect();
            let c: DVec3 = smp.iter().map(|x| x.x * x.volume).sum::<DVec3>() / p.volume;
            assert!((c - p.centroid).length() < 1e-12);
            for a in 0..3 {
                for b in 0..3 {
                    let m: f64 = smp
                        .iter()
                        .map(|x| (x.x - c)[a] * (x.x - c)[b] * x.volume)
                        .sum::<f64>()
                        / p.volume;
                    assert!(
                        (m - p.second_moment.col(b)[a]).abs() < 1e-12,
                        "moment {a}{b}"
                    );
                }
            }
            for x in &smp {
                let sw: f64 = x.influences.iter().map(|i| i.1).sum();
                let sg: DVec3 = x.influences.iter().map(|i| i.2).sum();
                assert!((sw - 1.0).abs() < 1e-12 && sg.length() < 1e-9);
            }
        }
        // Piecewise-linear weights: the regions follow the frame sets, so the fit is exact.
        assert!(
            s.mean_fit_residual < 1e-6,
            "fit residual {}",
            s.mean_fit_residual
        );
    }
}

/// A point's Young's modulus is the compliance (not stiffness) average:
/// E = 1 / ⟨1/E⟩, thesis §6.1.3.
#[test]
fn material_is_compliance_averaged() {
    let g = two_material_bar();
    let w = hats_along_x(&g, &[0.0, 0.23], |_| 1.0);
    let s = integration::build(
        &g,
        &w,
        2,
        FrameType::Affine,
        IntegrationCount::Count(1),
        WeightGradients::Given,
        1,
    )
    .unwrap();
    assert_eq!(s.points.len(), 1);
    let n_soft = 9.0 * 12.0;
    let n_hard = 14.0 * 12.0;
    let harmonic = (n_soft + n_hard) / (n_soft / 1e5 + n_hard / 4e6);
    let p = &s.points[0];
    assert!(
        (p.young - harmonic).abs() < 1e-6 * harmonic,
        "E {} vs harmonic {harmonic}",
        p.young
    );
    let arithmetic = (n_soft * 1e5 + n_hard * 4e6) / (n_soft + n_hard);
    assert!(p.young < 0.2 * arithmetic);
}
