//! The hexfem cantilever of `fem_static` and `fem_coarse`: 0.8×0.1×0.1 m,
//! E = 5e7 Pa, ν = 0.3, under its own weight, clamped on the face x = 0.

use voxframe::fem::{CoarseElement, HexModel, HexParams, HexStaticReport, Law, Region};
use voxframe::gpu::Exec;
use voxframe::voxel::{Material, VoxelGrid};

/// A full block of voxels of side `h`, Young's modulus `e`, ν = 0.3.
pub fn block(dims: [usize; 3], h: f64, e: f64) -> VoxelGrid {
    let mut g = VoxelGrid::empty(dims, h, [0.0; 3]);
    for i in 0..g.len() {
        g.set(
            i,
            Material {
                density: 1000.0,
                young: e,
                poisson: 0.3,
            },
            1,
        );
    }
    g
}

/// Tip deflection of the `8n×n×n`-voxel cantilever (static, CPU).
pub fn cantilever(
    n: usize,
    levels: u32,
    law: Law,
    coarse: CoarseElement,
) -> (f64, HexStaticReport) {
    let h = 0.1 / n as f64;
    let g = block([8 * n, n, n], h, 5e7);
    let p = HexParams {
        levels,
        law,
        coarse,
        gravity: [0.0, 0.0, -9.81],
        fixed: vec![Region::Box {
            min: [-1.0, -1.0, -1.0],
            max: [0.0, 1.0, 1.0],
        }],
        ..Default::default()
    };
    let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let r = m.solve_static().unwrap();
    (-m.probe([0.8, 0.05, 0.05]).unwrap()[2], r)
}

/// Timoshenko's tip deflection (shear coefficient of a square section).
pub fn timoshenko() -> f64 {
    let (l, b, e, nu, rho) = (0.8f64, 0.1f64, 5e7f64, 0.3f64, 1000.0f64);
    let q = rho * 9.81 * b * b;
    let i = b.powi(4) / 12.0;
    let g = e / (2.0 * (1.0 + nu));
    let kappa = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu);
    q * l.powi(4) / (8.0 * e * i) + q * l * l / (2.0 * kappa * g * b * b)
}
