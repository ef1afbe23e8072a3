//! GPU vs CPU for the voxel-map -> Lamé/compliance kernel.

mod common;
use common::{gpu, Rng};
use voxframe::voxel::{lame, Material, VoxelGrid};

#[test]
fn lame_matches_cpu() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(3);
    let mut g = VoxelGrid::empty([37, 29, 23], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        if rng.next_f64() < 0.8 {
            let m = Material {
                density: 500.0 + 1000.0 * rng.next_f64(),
                young: 10f64.powf(3.0 + 7.0 * rng.next_f64()),
                poisson: -0.5 + 0.99 * rng.next_f64(),
            };
            g.set(i, m, 1);
        }
    }
    let c = lame::compute_cpu(&g);
    let r = lame::compute_gpu(&gpu, &g).unwrap();
    assert_eq!(r.e_ref, c.e_ref, "E_ref is a min: exact");
    // f32 arithmetic on the GPU vs f64 rounded to f32: a few ulps; 1e-5 relative
    // covers ν near 0.49 where 1-2ν loses two digits.
    for i in 0..g.len() {
        for (a, b, what) in [
            (r.lambda[i], c.lambda[i], "lambda"),
            (r.mu[i], c.mu[i], "mu"),
            (r.compliance[i], c.compliance[i], "c"),
        ] {
            let tol = 1e-5 * b.abs().max(1e-30);
            assert!((a - b).abs() <= tol, "voxel {i} {what}: gpu {a} cpu {b}");
        }
    }
}

#[test]
fn lame_matches_analytic() {
    let (l, m) = lame::lame(1e6, 0.25);
    assert!((l - 4e5).abs() < 1e-6 && (m - 4e5).abs() < 1e-6);
}
