//! GPU marching cubes and Taubin smoothing against their CPU twins, on sizes that
//! are not powers of two and span many workgroups.

mod common;

use voxframe::gpu::Exec;
use voxframe::mesh::marching_cubes::{marching_cubes_cpu, marching_cubes_gpu};
use voxframe::mesh::smooth::{taubin, TaubinParams};
use voxframe::mesh::volume::McVolume;
use voxframe::mesh::TriMesh;

fn sphere_sdf(n: [usize; 3], r: f64) -> McVolume {
    let h = 1.0 / n[0] as f64;
    let mut v = Vec::new();
    for z in 0..n[2] {
        for y in 0..n[1] {
            for x in 0..n[0] {
                let p = [x, y, z].map(|c| (c as f64 + 0.5) * h);
                let d = [p[0] - 0.5, p[1] - 0.45, p[2] - 0.4];
                v.push((r - (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()) as f32);
            }
        }
    }
    McVolume::scalar(n, h, [0.1, -0.2, 0.3], v, None, 0.0).unwrap()
}

fn noisy_labels(dims: [usize; 3], seed: u64) -> McVolume {
    let mut rng = common::Rng(seed);
    let n = dims.iter().product::<usize>();
    let values: Vec<f32> = (0..n).map(|_| rng.next_f64() as f32).collect();
    let labels: Vec<u32> = (0..n).map(|i| (i % 5) as u32).collect();
    McVolume::scalar(dims, 0.01, [0.0; 3], values, Some(labels), 0.45).unwrap()
}

/// Same triangle set up to vertex and triangle order, positions within `tol`:
/// each vertex of `a` is matched to the vertex of `b` within `tol` (a hash grid
/// of cell `4 tol`, searching the 27 neighbour cells), then the triangles, as
/// index triples rotated to start at their smallest index (orientation kept),
/// must form equal sorted lists.
fn assert_same_set(a: &TriMesh, b: &TriMesh, tol: f32) {
    use std::collections::HashMap;
    assert_eq!(a.positions.len(), b.positions.len(), "vertex count");
    assert_eq!(a.triangles.len(), b.triangles.len(), "triangle count");
    let cell = 4.0 * tol;
    let key = |p: &[f32; 3]| p.map(|x| (x / cell).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, p) in b.positions.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i as u32);
    }
    let map: Vec<u32> = a
        .positions
        .iter()
        .map(|p| {
            let k = key(p);
            let mut found = Vec::new();
            for d in 0..27i64 {
                let q = [k[0] + d % 3 - 1, k[1] + (d / 3) % 3 - 1, k[2] + d / 9 - 1];
                for &j in grid.get(&q).into_iter().flatten() {
                    let r = b.positions[j as usize];
                    if (0..3).all(|c| (r[c] - p[c]).abs() <= tol) {
                        found.push(j);
                    }
                }
            }
            assert_eq!(
                found.len(),
                1,
                "vertex {p:?}: {} matches within {tol}",
                found.len()
            );
            found[0]
        })
        .collect();
    let canon = |t: [u32; 3]| {
        let r = (0..3).min_by_key(|&k| t[k]).unwrap();
        [t[r], t[(r + 1) % 3], t[(r + 2) % 3]]
    };
    let mut ta: Vec<[u32; 3]> = a
        .triangles
        .iter()
        .map(|t| canon(t.map(|i| map[i as usize])))
        .collect();
    let mut tb: Vec<[u32; 3]> = b.triangles.iter().map(|&t| canon(t)).collect();
    ta.sort_unstable();
    tb.sort_unstable();
    assert!(ta == tb, "triangle sets differ");
}

fn compare(vol: &McVolume, what: &str, set_check: bool) {
    let Some(gpu) = common::gpu() else { return };
    let c = marching_cubes_cpu(vol).unwrap();
    let t = std::time::Instant::now();
    let g = marching_cubes_gpu(&gpu, vol).unwrap();
    eprintln!(
        "{what}: {} cells, {} active, {} tris; gpu {:.1} ms (wall {:.1} ms), cpu {:.1} ms",
        g.stats.cells,
        g.stats.active_cells,
        g.stats.triangles,
        g.stats.ms,
        t.elapsed().as_secs_f64() * 1e3,
        c.stats.ms
    );
    assert_eq!(g.stats.triangles, c.stats.triangles);
    assert_eq!(g.stats.vertices, c.stats.vertices);
    assert_eq!(g.stats.active_cells, c.stats.active_cells);
    // The pipelines order their output identically (cell order, table order).
    assert_eq!(g.mesh.triangles, c.mesh.triangles);
    assert_eq!(g.vertex_edge, c.vertex_edge);
    assert_eq!(g.triangle_cell, c.triangle_cell);
    assert_eq!(g.mesh.labels, c.mesh.labels);
    // Positions: GPU interpolates in f32, CPU in f64 then rounds; the difference
    // is a few f32 ulps of the coordinates (|x| <= ~1.5): 1e-5 is ~100 ulps.
    let tol = 1e-5;
    let worst = g
        .mesh
        .positions
        .iter()
        .zip(&c.mesh.positions)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0f32, f32::max);
    assert!(worst <= tol, "{what}: worst position difference {worst}");
    // Order-free check too (noise has distinct vertices closer than tol, where
    // matching by position is ambiguous: there the ordered check above suffices).
    if set_check {
        assert_same_set(&g.mesh, &c.mesh, tol);
    }
    assert!(g.mesh.closure().watertight());
}

#[test]
fn mc_gpu_matches_cpu_on_a_sphere() {
    compare(&sphere_sdf([45, 39, 41], 0.33), "sphere 45x39x41", true);
}

#[test]
fn mc_gpu_matches_cpu_on_noise_with_labels() {
    // Noise: nearly every cell active, all cases, ambiguous faces everywhere.
    compare(&noisy_labels([37, 29, 23], 7), "noise 37x29x23", false);
}

#[test]
fn mc_gpu_handles_empty_and_full_volumes() {
    let Some(gpu) = common::gpu() else { return };
    let empty = McVolume::scalar([5, 6, 7], 1.0, [0.0; 3], vec![0.0; 210], None, 0.5).unwrap();
    let g = marching_cubes_gpu(&gpu, &empty).unwrap();
    assert_eq!((g.mesh.positions.len(), g.mesh.triangles.len()), (0, 0));
    let full = McVolume::scalar([5, 6, 7], 1.0, [0.0; 3], vec![1.0; 210], None, 0.5).unwrap();
    let g = marching_cubes_gpu(&gpu, &full).unwrap();
    let c = marching_cubes_cpu(&full).unwrap();
    assert_eq!(g.mesh.triangles, c.mesh.triangles);
    assert_eq!(g.mesh.closure().euler, 2);
}

#[test]
fn taubin_gpu_matches_cpu_and_reduces_roughness_without_shrinking() {
    let Some(gpu) = common::gpu() else { return };
    let vol = sphere_sdf([41, 41, 41], 0.35);
    // Raw occupancy-like staircase: contour a binarised copy.
    let mut bin = vol.clone();
    for v in bin.values.iter_mut() {
        *v = if *v > 0.0 { 1.0 } else { 0.0 };
    }
    bin.level = 0.5;
    bin.outside = 0.0;
    let m = marching_cubes_cpu(&bin).unwrap().mesh;
    let p = TaubinParams::default();
    let c = taubin(&Exec::Cpu, &m, None, &p).unwrap();
    let g = taubin(&Exec::Gpu(gpu.gpu.clone()), &m, None, &p).unwrap();
    // Same f32 operations in the same order; only FMA contraction may differ:
    // 20 steps of ~1 ulp each on coordinates of size ~1 stay well below 1e-5.
    let worst = c
        .iter()
        .zip(&g)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0f32, f32::max);
    eprintln!(
        "taubin {} vertices: worst |gpu - cpu| = {worst:.2e}",
        m.positions.len()
    );
    assert!(worst < 1e-5, "{worst}");
    // Roughness: spread of distances to the centre falls; the volume is kept
    // within 1 % (Taubin does not shrink like plain Laplacian smoothing).
    let centre = [0.1 + 0.5, -0.2 + 0.45, 0.3 + 0.4];
    let spread = |pos: &[[f32; 3]]| {
        let d: Vec<f64> = pos
            .iter()
            .map(|p| {
                (0..3)
                    .map(|k| (p[k] as f64 - centre[k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt()
    };
    let (s0, s1) = (spread(&m.positions), spread(&c));
    let smoothed = TriMesh {
        positions: c.clone(),
        ..m.clone()
    };
    let (v0, v1) = (m.enclosed_volume(), smoothed.enclosed_volume());
    eprintln!("radial spread {s0:.3e} -> {s1:.3e}, volume {v0:.5} -> {v1:.5}");
    assert!(s1 < 0.6 * s0, "{s0} -> {s1}");
    assert!(((v1 - v0) / v0).abs() < 0.01, "{v0} -> {v1}");
    // Fixed vertices stay put.
    let fixed: Vec<bool> = (0..m.positions.len()).map(|i| i % 3 == 0).collect();
    let f = taubin(&Exec::Gpu(gpu.gpu.clone()), &m, Some(&fixed), &p).unwrap();
    for i in (0..m.positions.len()).step_by(3) {
        assert_eq!(f[i], m.positions[i]);
    }
}

#[test]
fn surface_built_on_gpu_equals_cpu_and_remeshes_locally() {
    use voxframe::mesh::topology::{SurfaceMesh, SurfaceParams};
    use voxframe::voxel::{Material, VoxelGrid};
    let Some(gpu) = common::gpu() else { return };
    let mut g = VoxelGrid::empty([27, 22, 19], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let [x, y, z] = g.coords(i).map(|c| c as f64);
        if ((x - 13.0) / 11.0).powi(2) + ((y - 11.0) / 9.0).powi(2) + ((z - 9.0) / 8.0).powi(2)
            < 1.0
        {
            g.set(i, Material::default(), 1 + (x > 13.0) as u32);
        }
    }
    let p = SurfaceParams::default();
    let c = SurfaceMesh::build(&Exec::Cpu, &g, p).unwrap();
    let mut s = SurfaceMesh::build(&Exec::Gpu(gpu.gpu.clone()), &g, p).unwrap();
    assert_eq!(s.rest.triangles, c.rest.triangles);
    assert_eq!(s.vertex_edge, c.vertex_edge);
    // Visual: GPU Taubin on GPU positions vs CPU on CPU positions (both f32);
    // inputs differ by ~1 ulp, 10 iterations keep it below 1e-5 (see above).
    let worst = s
        .visual
        .iter()
        .zip(&c.visual)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "{worst}");
    let cut: Vec<usize> = (0..g.len()).filter(|&i| g.coords(i)[2] >= 12).collect();
    for &i in &cut {
        g.clear(i);
    }
    s.remove_voxels(&cut).unwrap();
    let fresh = marching_cubes_cpu(&McVolume::occupancy(&g, false).unwrap()).unwrap();
    assert_same_set(&s.rest, &fresh.mesh, 1e-5);
    let cl = s.rest.closure();
    assert!(
        cl.watertight() && cl.euler == 2 && cl.unused_vertices == 0,
        "{cl:?}"
    );
}

#[test]
fn gpu_sphere_converges_and_is_closed() {
    let Some(gpu) = common::gpu() else { return };
    let r = 0.4;
    let a0 = 4.0 * std::f64::consts::PI * r * r;
    let v0 = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let mut prev = (f64::INFINITY, f64::INFINITY);
    for n in [64usize, 96] {
        let h = 1.0 / n as f64;
        let mut v = Vec::new();
        for z in 0..n {
            for y in 0..n {
                for x in 0..n {
                    let p = [x, y, z].map(|c| (c as f64 + 0.5) * h - 0.5);
                    v.push((r - (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()) as f32);
                }
            }
        }
        let vol = McVolume::scalar([n; 3], h, [0.0; 3], v, None, 0.0).unwrap();
        let m = marching_cubes_gpu(&gpu, &vol).unwrap().mesh;
        let cl = m.closure();
        let ea = (m.area() - a0).abs() / a0;
        let ev = (m.enclosed_volume() - v0).abs() / v0;
        eprintln!(
            "gpu sphere N={n}: {} tris, area err {ea:.3e}, volume err {ev:.3e}, euler {}",
            cl.faces, cl.euler
        );
        assert!(
            cl.watertight() && cl.euler == 2 && cl.unused_vertices == 0,
            "{cl:?}"
        );
        // Second order: (64/96)^2 = 0.44; allow 0.6.
        assert!(
            ea < 0.6 * prev.0 && ev < 0.6 * prev.1,
            "N={n}: {ea} {ev} vs {prev:?}"
        );
        prev = (ea, ev);
    }
}
