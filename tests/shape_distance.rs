//! Compliance distance on the CPU: k-nearest exactness, the 1-D integral, the
//! metrication error of graph vs fast marching on a homogeneous cube, bad input.

mod common;
use common::Rng;
use voxframe::distance::{self, dijkstra, DistanceParams, Method};
use voxframe::gpu::Exec;
use voxframe::voxel::{lame, Material, VoxelGrid};

fn mat(e: f64) -> Material {
    Material {
        density: 1000.0,
        young: e,
        poisson: 0.3,
    }
}

/// The k-nearest multi-source run equals k single-source runs (the exactness
/// argument in the module docs), on a heterogeneous map with holes.
#[test]
fn k_nearest_equals_single_source_runs() {
    let mut rng = Rng(21);
    let mut g = VoxelGrid::empty([19, 17, 11], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        if rng.next_f64() < 0.85 {
            g.set(i, mat(10f64.powf(3.0 + 6.0 * rng.next_f64())), 1);
        }
    }
    let c = lame::compute_cpu(&g).compliance;
    let mut frames = Vec::new();
    while frames.len() < 6 {
        let i = (rng.next_f64() * g.len() as f64) as usize;
        if g.is_material(i) {
            frames.push(g.centre(i));
        }
    }
    let p = DistanceParams::default();
    let src = distance::sources(&g, &c, &frames, &p).unwrap();
    let k = 3;
    let multi = dijkstra::dijkstra_cpu(&g, &c, &src, k);
    let single: Vec<Vec<f32>> = (0..frames.len())
        .map(|f| dijkstra::dijkstra_cpu(&g, &c, &src[f..f + 1], 1).nearest())
        .collect();
    for i in 0..g.len() {
        let mut all: Vec<(f32, u32)> = (0..frames.len())
            .map(|f| (single[f][i], f as u32))
            .filter(|x| x.0.is_finite())
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for s in 0..k {
            let got = (multi.distance[i * k + s], multi.cell[i * k + s]);
            match all.get(s) {
                Some(&(d, l)) => {
                    assert_eq!(got.1, l, "voxel {i} slot {s}");
                    assert_eq!(got.0, d, "voxel {i} slot {s}");
                }
                None => assert!(got.0.is_infinite() && got.1 == distance::NONE),
            }
        }
    }
}

/// Along a bar the graph distance is the trapezoid integral of c (eq. 4.3).
#[test]
fn bar_distance_is_integral_of_compliance() {
    let mut g = VoxelGrid::empty([40, 1, 1], 0.5, [0.0; 3]);
    for x in 0..40 {
        g.set(
            x,
            mat(if x < 13 {
                1e5
            } else if x < 27 {
                1e11
            } else {
                3e5
            }),
            1,
        );
    }
    let c = lame::compute_cpu(&g).compliance;
    for m in [
        Method::Dijkstra,
        Method::FastMarching { order: 1 },
        Method::FastMarching { order: 2 },
    ] {
        let p = DistanceParams {
            method: m,
            init_radius: 0.0,
            ..Default::default()
        };
        let d = distance::compute(&Exec::Cpu, &g, &c, &[g.centre(0)], 1, &p)
            .unwrap()
            .nearest();
        let mut want = 0.0f64;
        for x in 1..40 {
            // Trapezoid rule on both (FMM uses the mean slowness with its upwind voxel).
            want += 0.25 * (c[x - 1] as f64 + c[x] as f64);
            assert!(
                (d[x] as f64 - want).abs() <= 1e-6 * want,
                "{m:?} x={x}: {} vs {want}",
                d[x]
            );
        }
    }
}

/// Error against the exact Euclidean distance on a homogeneous cube, frame at
/// the centre, voxels more than 3 voxels away (the numbers in the distance docs).
#[test]
fn fast_marching_beats_graph_metric() {
    let n = 41;
    let mut g = VoxelGrid::empty([n, n, n], 1.0, [0.0; 3]);
    for i in 0..g.len() {
        g.set(i, mat(1e6), 1);
    }
    let c = lame::compute_cpu(&g).compliance;
    let centre = g.centre(g.index(n / 2, n / 2, n / 2));
    let mut table = Vec::new();
    for m in [
        Method::Dijkstra,
        Method::FastMarching { order: 1 },
        Method::FastMarching { order: 2 },
    ] {
        let p = DistanceParams {
            method: m,
            ..Default::default()
        };
        let d = distance::compute(&Exec::Cpu, &g, &c, &[centre], 1, &p)
            .unwrap()
            .nearest();
        let (mut mean, mut max, mut cnt) = (0.0f64, 0.0f64, 0usize);
        for i in 0..g.len() {
            let q = g.centre(i);
            let e = ((q[0] - centre[0]).powi(2)
                + (q[1] - centre[1]).powi(2)
                + (q[2] - centre[2]).powi(2))
            .sqrt();
            if e <= 3.0 {
                continue;
            }
            let r = (d[i] as f64 - e).abs() / e;
            mean += r;
            max = max.max(r);
            cnt += 1;
        }
        mean /= cnt as f64;
        eprintln!(
            "metrication {m:?}: mean {:.2}% max {:.2}%",
            100.0 * mean,
            100.0 * max
        );
        table.push((mean, max));
    }
    let (graph, fmm2) = (table[0], table[2]);
    assert!(
        fmm2.0 < graph.0 && fmm2.1 < graph.1,
        "second-order FMM {fmm2:?} vs graph {graph:?}"
    );
    assert!(
        table[1].0 < graph.0,
        "first-order FMM mean {:?} vs graph {graph:?}",
        table[1]
    );
}

#[test]
fn bad_input_is_an_error() {
    let mut g = VoxelGrid::empty([5, 4, 3], 0.1, [0.0; 3]);
    g.set(0, mat(1e6), 1);
    let c = lame::compute_cpu(&g).compliance;
    let p = DistanceParams::default();
    let e = distance::compute(&Exec::Cpu, &g, &c, &[[0.45, 0.35, 0.25]], 1, &p).unwrap_err();
    assert!(e.to_string().contains("empty voxel"), "{e}");
    let e = distance::compute(&Exec::Cpu, &g, &c, &[[5.0, 0.0, 0.0]], 1, &p).unwrap_err();
    assert!(e.to_string().contains("outside"), "{e}");
    assert!(distance::compute(&Exec::Cpu, &g, &c, &[[0.05, 0.05, 0.05]], 9, &p).is_err());
}
