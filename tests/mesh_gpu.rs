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

/// Same triangle set: sorted sets of sorted corner triples, within `tol`.
fn assert_same_set(a: &TriMesh, b: &TriMesh, tol: f32) {
    let (ca, cb) = (a.canonical_triangles(), b.canonical_triangles());
    assert_eq!(ca.len(), cb.len());
    let mut worst = 0.0f32;
    for (x, y) in ca.iter().zip(&cb) {
        for k in 0..3 {
            for c in 0..3 {
                worst = worst.max((x[k][c] - y[k][c]).abs());
            }
        }
    }
    assert!(worst <= tol, "worst corner difference {worst} > {tol}");
}

fn compare(vol: &McVolume, what: &str) {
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
    assert_same_set(&g.mesh, &c.mesh, tol);
    assert!(g.mesh.closure().watertight());
}

#[test]
fn mc_gpu_matches_cpu_on_a_sphere() {
    compare(&sphere_sdf([45, 39, 41], 0.33), "sphere 45x39x41");
}

#[test]
fn mc_gpu_matches_cpu_on_noise_with_labels() {
    // Noise: nearly every cell active, all cases, ambiguous faces everywhere.
    compare(&noisy_labels([37, 29, 23], 7), "noise 37x29x23");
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
    eprintln!("taubin {} vertices: worst |gpu - cpu| = {worst:.2e}", m.positions.len());
    assert!(worst < 1e-5, "{worst}");
    // Roughness: spread of distances to the centre falls; the volume is kept
    // within 1 % (Taubin does not shrink like plain Laplacian smoothing).
    let centre = [0.1 + 0.5, -0.2 + 0.45, 0.3 + 0.4];
    let spread = |pos: &[[f32; 3]]| {
        let d: Vec<f64> = pos
            .iter()
            .map(|p| (0..3).map(|k| (p[k] as f64 - centre[k]).powi(2)).sum::<f64>().sqrt())
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt()
    };
    let (s0, s1) = (spread(&m.positions), spread(&c));
    let smoothed = TriMesh { positions: c.clone(), ..m.clone() };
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
