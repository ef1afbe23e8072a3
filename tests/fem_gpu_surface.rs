//! The hexfem surface kernel (`shaders/fem/embed.wgsl`) against its CPU twin
//! (`fem::gpu_surface::deform`), and a GPU hexfem session exposing the
//! deformed surface as buffers that match `deform` after `sync`.
//! Tolerance: 1e-5 of the largest displacement plus 4 f32 ulps of the largest
//! coordinate (the kernel adds f32 displacements to f32 rest positions).

mod common;

use voxframe::fem::gpu_surface::{deform, Attachment};
use voxframe::fem::{HexModel, HexParams, Region};
use voxframe::gpu::{buffer, Exec};
use voxframe::scene::Scene;
use voxframe::view::session::Session;
use voxframe::voxel::{Material, VoxelGrid};

fn grid(d: [usize; 3]) -> VoxelGrid {
    let mut g = VoxelGrid::empty(d, 0.01, [0.0; 3]);
    for i in 0..g.len() {
        // A hole makes virtual nodes appear on level 1.
        let c = g.coords(i);
        if c[0] == 4 && c[2] >= 2 {
            continue;
        }
        let m = Material {
            density: 1000.0,
            young: 1e5,
            poisson: 0.3,
        };
        g.set(i, m, 1);
    }
    g
}

fn tolerance(u: &[f64], pts: &[[f32; 3]]) -> f32 {
    let umax = u.iter().fold(0.0f64, |m, x| m.max(x.abs())) as f32;
    let xmax = pts.iter().flatten().fold(0.0f32, |m, x| m.max(x.abs()));
    1e-5 * umax + 4.0 * f32::EPSILON * xmax
}

/// Largest coordinate difference between GPU vertices (vec4) and the twin.
fn max_diff(gpu: &[[f32; 4]], cpu: &[[f32; 3]]) -> f32 {
    assert_eq!(gpu.len(), cpu.len());
    gpu.iter()
        .zip(cpu)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0, f32::max)
}

fn check(level: u32) {
    let Some(g) = common::gpu() else { return };
    let p = HexParams {
        levels: level,
        fixed: vec![Region::Box {
            min: [-1.0; 3],
            max: [0.0, 1.0, 1.0],
        }],
        ..Default::default()
    };
    let grid = grid([9, 3, 5]);
    let mut m = HexModel::build(&Exec::Gpu(g.gpu.clone()), &grid, &p).unwrap();
    // 53 points (not a power of two) spread through the box, the last one
    // far outside: it stays unattached and keeps its rest position.
    let mut rest: Vec<[f32; 3]> = (0..52)
        .map(|i| {
            let t = i as f32 / 52.0;
            [0.09 * t, 0.03 * (7.0 * t).fract(), 0.05 * (3.0 * t).fract()]
        })
        .collect();
    rest.push([1.0, 1.0, 1.0]);
    let attach: Vec<Attachment> = rest
        .iter()
        .map(|p| m.locate_near(p.map(|x| x as f64)))
        .collect();
    assert!(attach[..52].iter().all(|a| a.is_some()));
    assert!(attach[52].is_none());
    m.attach_gpu_surface(&rest, &attach).unwrap();
    // A smooth bending-and-twisting field of the lattice coordinates (f32
    // values, so the GPU state holds it exactly); virtual nodes sharing a
    // lattice point get a small offset of their own.
    let u: Vec<f64> = m
        .topology()
        .node_lattice
        .iter()
        .enumerate()
        .flat_map(|(k, l)| {
            let [a, b, c] = l.map(|x| x as f64);
            let e = 1e-5 * (k % 3) as f64;
            [1e-4 * a * b + e, 2e-4 * a * a, -1.5e-4 * a * c - e]
        })
        .map(|v| v as f32 as f64)
        .collect();
    m.set_state_and_linearise(&u).unwrap();
    let out: Vec<[f32; 4]> = buffer::read(&g.gpu, m.gpu_surface().unwrap(), rest.len()).unwrap();
    let cpu = deform(m.topology(), &rest, &attach, &u);
    let tol = tolerance(&u, &rest);
    let d = max_diff(&out, &cpu);
    assert!(
        d <= tol,
        "level {level}: GPU surface off by {d:e} (tol {tol:e})"
    );
    // The check can fail: the field moves the surface well past the tolerance.
    let moved = max_diff(&out, &rest);
    assert!(moved > 100.0 * tol, "level {level}: moved only {moved:e}");
    assert_eq!(
        &out[52][..3],
        &rest[52][..],
        "unattached keeps its rest position"
    );
    // A cut rebuilds the elements and the GPU state: the old surface is
    // dropped (no stale binding), and attached again it follows the new state.
    let removed: Vec<usize> = (0..grid.len())
        .filter(|&i| grid.coords(i)[0] == 8)
        .collect();
    m.remove_voxels(&removed).unwrap();
    assert!(m.gpu_surface().is_none(), "a cut drops the GPU surface");
    let attach: Vec<Attachment> = rest
        .iter()
        .map(|p| m.locate_near(p.map(|x| x as f64)))
        .collect();
    m.attach_gpu_surface(&rest, &attach).unwrap();
    m.sync().unwrap();
    let out: Vec<[f32; 4]> = buffer::read(&g.gpu, m.gpu_surface().unwrap(), rest.len()).unwrap();
    let cpu = deform(m.topology(), &rest, &attach, &m.u);
    let d = max_diff(&out, &cpu);
    assert!(
        d <= tol,
        "level {level}, after a cut: off by {d:e} (tol {tol:e})"
    );
    let moved = max_diff(&out, &rest);
    assert!(
        moved > 100.0 * tol,
        "level {level}, after a cut: moved only {moved:e}"
    );
}

#[test]
fn embed_kernel_matches_the_cpu_twin_on_the_fine_level() {
    check(0);
}

#[test]
fn embed_kernel_matches_the_cpu_twin_on_level_1() {
    check(1);
}

/// A 0.2 m hexfem bar of 2 cm voxels clamped at x = 0, sagging under gravity.
const BAR: &str = r#"
name = "bar"
[volume]
shape = "box"
size = [0.2, 0.06, 0.06]
voxel = 0.02
[material]
young = 2e4
poisson = 0.3
density = 1000.0
[model]
kind = "hexfem"
strain = "corotational"
[solver]
dt = 0.01
steps = 3
rayleigh_mass = 1.0
[[fixed]]
box = [[-0.01, -0.01, -0.01], [0.02, 0.07, 0.07]]
"#;

#[test]
fn a_gpu_hexfem_session_draws_from_buffers_that_match_deform() {
    let Some(g) = common::gpu() else { return };
    let scene = Scene::from_str(BAR, "<bar>").unwrap();
    let mut s = Session::open(&scene, &Exec::Gpu(g.gpu.clone())).unwrap();
    let nv = s.rest.positions.len();
    let tris = s.rest.triangles.len();
    let (Some(v), Some(i)) = (s.sim.surface_vertices(), s.sim.surface_indices()) else {
        panic!("a GPU hexfem model exposes its surface buffers");
    };
    assert!(v.usage().contains(wgpu::BufferUsages::VERTEX));
    assert!(i.usage().contains(wgpu::BufferUsages::INDEX));
    let idx: Vec<u32> = buffer::read(&g.gpu, i, 3 * tris).unwrap();
    let flat: Vec<u32> = s.rest.triangles.iter().flatten().copied().collect();
    assert_eq!(idx, flat);
    for _ in 0..3 {
        s.step_once().unwrap();
    }
    s.sim.sync().unwrap();
    let cpu = s.sim.deform(&s.rest.positions);
    let out: Vec<[f32; 4]> = buffer::read(&g.gpu, s.sim.surface_vertices().unwrap(), nv).unwrap();
    let u: Vec<f64> = s
        .rest
        .positions
        .iter()
        .zip(&cpu)
        .flat_map(|(a, b)| (0..3).map(move |k| (b[k] - a[k]) as f64))
        .collect();
    let tol = tolerance(&u, &s.rest.positions);
    let d = max_diff(&out, &cpu);
    assert!(d <= tol, "GPU surface off by {d:e} (tol {tol:e})");
    let moved = max_diff(&out, &s.rest.positions);
    assert!(moved > 100.0 * tol, "the bar sagged only {moved:e}");
}
