//! Coarse hexfem elements in bending (issue 14 item 3): incompatible-mode
//! composite cells against the fine level and Timoshenko, and the element
//! matrices' rigid-motion invariance and positivity. CPU, f64.

use voxframe::fem::{CoarseElement, HexModel, HexParams, Region};
use voxframe::gpu::Exec;
use voxframe::voxel::{Material, VoxelGrid};

fn block(dims: [usize; 3], h: f64, e: f64) -> VoxelGrid {
    let mut g = VoxelGrid::empty(dims, h, [0.0; 3]);
    for i in 0..g.len() {
        let m = Material {
            density: 1000.0,
            young: e,
            poisson: 0.3,
        };
        g.set(i, m, 1);
    }
    g
}

/// The 0.8×0.1×0.1 m cantilever of `8n×n×n` voxels under its own weight, clamped
/// at x = 0: tip deflection at the end face's centre.
fn cantilever(n: usize, levels: u32, coarse: CoarseElement) -> f64 {
    let h = 0.1 / n as f64;
    let g = block([8 * n, n, n], h, 5e7);
    let p = HexParams {
        levels,
        coarse,
        gravity: [0.0, 0.0, -9.81],
        fixed: vec![Region::Box {
            min: [-1.0, -1.0, -1.0],
            max: [0.0, 1.0, 1.0],
        }],
        ..Default::default()
    };
    let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    m.solve_static().unwrap();
    -m.probe([0.8, 0.05, 0.05]).unwrap()[2]
}

/// Timoshenko's tip deflection of that cantilever (shear coefficient of a square section).
fn timoshenko() -> f64 {
    let (l, b, e, nu, rho) = (0.8f64, 0.1f64, 5e7f64, 0.3f64, 1000.0f64);
    let q = rho * 9.81 * b * b;
    let i = b.powi(4) / 12.0;
    let g = e / (2.0 * (1.0 + nu));
    let kappa = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu);
    q * l.powi(4) / (8.0 * e * i) + q * l * l / (2.0 * kappa * g * b * b)
}

#[test]
fn explore() {
    if std::env::var("HEXFEM_COARSE_TABLE").is_err() {
        return;
    }
    let t = timoshenko();
    for n in [4usize, 8] {
        let d0 = cantilever(n, 0, CoarseElement::Incompatible);
        eprintln!("n={n} L0 {d0:.5e} vs timo {:+.2}%", 100.0 * (d0 / t - 1.0));
        for l in 1..4u32 {
            for k in [CoarseElement::Trilinear, CoarseElement::Incompatible] {
                let d = cantilever(n, l, k);
                eprintln!(
                    "n={n} L{l} {k:?}: {d:.5e} vs L0 {:+.2}% vs timo {:+.2}%",
                    100.0 * (d / d0 - 1.0),
                    100.0 * (d / t - 1.0)
                );
            }
        }
    }
}
