//! The benchmarks' synthetic inputs, written once: `benches/*.rs` and the
//! device matrix ([`super::device`]) measure the same workloads.

use crate::error::Result;
use crate::gpu::Exec;
use crate::mesh::volume::McVolume;
use crate::mesh::TriMesh;
use crate::voxel::{Material, VoxelGrid};

/// A box of `d` voxels of size `h`, all of one soft material (E = 1 MPa,
/// ν = 0.3): the hexfem benches' block and the SofaCUDA beam.
pub fn block(d: [usize; 3], h: f64) -> VoxelGrid {
    let mut g = VoxelGrid::empty(d, h, [0.0; 3]);
    let m = Material {
        density: 1000.0,
        young: 1e6,
        poisson: 0.3,
    };
    (0..g.len()).for_each(|i| g.set(i, m, 1));
    g
}

/// The shape bench's dragon stand-in: an ellipsoid filling ~52% of its box,
/// 1 mm voxels, soft flesh graded along x with a stiff core (contrast 1e4).
pub fn blob(dims: [usize; 3]) -> VoxelGrid {
    let mut g = VoxelGrid::empty(dims, 0.001, [0.0; 3]);
    let c = dims.map(|d| d as f64 / 2.0);
    for i in 0..g.len() {
        let p = g.coords(i);
        let r: f64 = (0..3)
            .map(|a| ((p[a] as f64 + 0.5 - c[a]) / c[a]).powi(2))
            .sum();
        if r < 1.0 {
            let young = if r < 0.05 {
                1e9
            } else {
                1e5 * (1.0 + 9.0 * p[0] as f64 / dims[0] as f64)
            };
            let m = Material {
                density: 1000.0,
                young,
                poisson: 0.3,
            };
            g.set(i, m, 1);
        }
    }
    g
}

/// An `n³` scalar field on the unit cube for marching cubes: a sphere of
/// radius 0.4 (signed distance), or a gyroid of four periods (dense surface,
/// most cells active).
pub fn mc_field(n: usize, gyroid: bool) -> Result<McVolume> {
    let h = 1.0 / n as f64;
    let mut v = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|c| (c as f64 + 0.5) * h);
                let f = if gyroid {
                    let q = p.map(|c| c * 2.0 * std::f64::consts::PI * 4.0);
                    q[0].sin() * q[1].cos() + q[1].sin() * q[2].cos() + q[2].sin() * q[0].cos()
                } else {
                    let d = p.map(|c| c - 0.5);
                    0.4 - (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
                };
                v.push(f as f32);
            }
        }
    }
    McVolume::scalar([n; 3], h, [0.0; 3], v, None, 0.0)
}

/// A UV sphere of radius `r` at `c`, `n` rings and `2n` segments (about
/// `4 n²` triangles), outward-facing.
pub fn uv_sphere(c: [f64; 3], r: f64, n: usize) -> TriMesh {
    let (rings, segs) = (n, 2 * n);
    let mut m = TriMesh::default();
    let pt = |p: [f64; 3]| [0, 1, 2].map(|a| (c[a] + r * p[a]) as f32);
    m.positions.push(pt([0.0, 0.0, 1.0]));
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            m.positions
                .push(pt([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]));
        }
    }
    m.positions.push(pt([0.0, 0.0, -1.0]));
    let last = m.positions.len() as u32 - 1;
    let at = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
    for j in 0..segs {
        m.triangles.push([0, at(1, j), at(1, j + 1)]);
        m.triangles
            .push([last, at(rings - 1, j + 1), at(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            let (a, b, c2, d) = (at(i, j), at(i, j + 1), at(i + 1, j), at(i + 1, j + 1));
            m.triangles.push([a, c2, d]);
            m.triangles.push([a, d, b]);
        }
    }
    m
}

/// The LDI benches' pair: two spheres of 5 cm overlapping by 2 cm, about
/// `triangles` in all.
pub fn sphere_pair(triangles: usize) -> (TriMesh, TriMesh) {
    let n = ((triangles / 8) as f64).sqrt().round().max(3.0) as usize;
    (
        uv_sphere([0.0; 3], 0.05, n),
        uv_sphere([0.08, 0.004, 0.003], 0.05, n),
    )
}

/// The demo steak (`assets/steak.toml`) with `frames` and
/// `integration_points` set: the thesis's table 6.1 configurations.
pub fn steak_scene(frames: usize, points: usize) -> Result<crate::scene::Scene> {
    let text = include_str!("../../assets/steak.toml")
        .replace("frames = 12", &format!("frames = {frames}"))
        .replace(
            "integration_points = 60",
            &format!("integration_points = {points}"),
        );
    crate::scene::Scene::from_str(&text, "steak.toml")
}

/// The scene's frame model through the real pipeline (placement, shape
/// functions, integration), with `edit` applied to its parameters.
pub fn frame_model(
    s: &crate::scene::Scene,
    exec: &Exec,
    edit: impl FnOnce(&mut crate::frames::FrameParams),
) -> Result<crate::frames::FrameModel> {
    let mut p = crate::app::init(s, exec)?;
    let sh = crate::app::frames::shapes(s, exec, &p.grid, &p.lame.compliance, &mut p.stages)?;
    let mut params = crate::app::frames::params(s);
    edit(&mut params);
    let pl = &sh.placement;
    crate::frames::FrameModel::build(
        exec,
        &p.grid,
        &sh.shape.weights,
        &pl.frames,
        &pl.fixed,
        params,
    )
}

/// The thesis's fig. 6.2b plate as `tests/fem_plate.rs` builds it: 48×12×2
/// millimetre voxels at the origin, soft (1e5 Pa) with the middle third
/// `[16, 32)` mm `contrast` times stiffer (label 2), ν = 0.3.
pub fn contrast_plate(contrast: f64) -> VoxelGrid {
    let mut g = VoxelGrid::empty([48, 12, 2], 1e-3, [0.0; 3]);
    for i in 0..g.len() {
        let stiff = (16..32).contains(&g.coords(i)[0]);
        let m = Material {
            density: 1000.0,
            young: if stiff { 1e5 * contrast } else { 1e5 },
            poisson: 0.3,
        };
        g.set(i, m, 1 + stiff as u32);
    }
    g
}
