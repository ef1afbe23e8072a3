//! Shape functions against physics: the 1-D law (eq. 4.3), partition of unity,
//! and the steak (a rigid bone decouples the flesh on its two sides).

mod common;
use common::Rng;
use voxframe::distance::{DistanceParams, Method};
use voxframe::gpu::Exec;
use voxframe::sampling::{self, SamplingParams};
use voxframe::shape::{self, ShapeParams};
use voxframe::voxel::{lame, Material, VoxelGrid};

fn mat(e: f64) -> Material {
    Material {
        density: 1000.0,
        young: e,
        poisson: 0.3,
    }
}

/// Thin bar, 3 materials: the first frame's weight along the axis is
/// ∫_x^{x1} c / ∫_{x0}^{x1} c within 1% of its range, for every kernel variant.
#[test]
fn one_d_law() {
    let (nx, h) = (61usize, 0.01);
    let mut g = VoxelGrid::empty([nx, 3, 3], h, [0.0; 3]);
    for i in 0..g.len() {
        let x = g.coords(i)[0];
        let e = if x < 20 {
            1e5
        } else if x < 40 {
            1e6
        } else {
            2e5
        };
        g.set(i, mat(e), 1);
    }
    let c = lame::compute_cpu(&g).compliance;
    let axis = |x: usize| g.index(x, 1, 1);
    let frames = [g.centre(axis(0)), g.centre(axis(nx - 1))];
    // Exact: c is constant per voxel, so ∫ c between voxel centres is the trapezoid sum.
    let mut cum = vec![0.0f64; nx];
    for x in 1..nx {
        cum[x] = cum[x - 1] + 0.5 * h * (c[axis(x - 1)] as f64 + c[axis(x)] as f64);
    }
    let total = cum[nx - 1];
    for (method, sub) in [
        (Method::Dijkstra, 0),
        (Method::Dijkstra, 1),
        (Method::Dijkstra, 2),
        (Method::FastMarching { order: 2 }, 1),
    ] {
        let p = ShapeParams {
            subdivisions: sub,
            distance: DistanceParams {
                method,
                ..Default::default()
            },
            ..Default::default()
        };
        let s = shape::compute(&Exec::Cpu, &g, &c, &frames, &p).unwrap();
        let w0 = s.weights.dense(0);
        let mut worst = 0.0f64;
        for x in 0..nx {
            let want = (total - cum[x]) / total;
            worst = worst.max((w0[axis(x)] as f64 - want).abs());
        }
        eprintln!("1-D law {method:?} subdivisions {sub}: max |w0 - eq4.3| = {worst:.2e}");
        assert!(worst < 0.01, "{method:?}/{sub}: max error {worst}");
    }
}

fn random_map(dims: [usize; 3], seed: u64) -> VoxelGrid {
    let mut rng = Rng(seed);
    let mut g = VoxelGrid::empty(dims, 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let [x, y, z] = g.coords(i);
        // A hole through the middle and random stiffness blobs by slab.
        let hole =
            (x as i64 - dims[0] as i64 / 2).abs() < 3 && (y as i64 - dims[1] as i64 / 2).abs() < 3;
        if !hole {
            let e = 10f64.powf(
                3.0 + 3.0 * (((x / 5 + y / 7 + z / 3) % 4) as f64 / 3.0) + 0.3 * rng.next_f64(),
            );
            g.set(i, mat(e), 1 + (x > dims[0] / 2) as u32);
        }
    }
    g
}

#[test]
fn partition_of_unity_and_range() {
    let g = random_map([23, 19, 13], 5);
    let c = lame::compute_cpu(&g).compliance;
    let frames: Vec<[f64; 3]> = [
        [2, 2, 2],
        [20, 3, 6],
        [11, 16, 10],
        [4, 15, 3],
        [18, 15, 11],
        [11, 4, 12],
    ]
    .iter()
    .map(|v| g.centre(g.index(v[0], v[1], v[2])))
    .collect();
    for sub in [0, 1, 2, 3] {
        for kind in [shape::Kind::Voronoi, shape::Kind::Harmonic] {
            if kind == shape::Kind::Harmonic && sub != 1 {
                continue;
            }
            let p = ShapeParams {
                subdivisions: sub,
                kind,
                ..Default::default()
            };
            let s = shape::compute(&Exec::Cpu, &g, &c, &frames, &p).unwrap();
            assert_eq!(s.unreached, 0);
            let mut worst = 0.0f64;
            for i in 0..g.len() {
                if !g.is_material(i) {
                    assert_eq!(s.weights.of(i).count(), 0);
                    continue;
                }
                let sum: f64 = s.weights.of(i).map(|x| x.1 as f64).sum();
                worst = worst.max((sum - 1.0).abs());
                for (_, w, _) in s.weights.of(i) {
                    assert!((0.0..=1.0).contains(&w), "weight {w} at {i}");
                }
            }
            eprintln!("{kind:?} subdivisions {sub}: max |Σw − 1| = {worst:.1e}");
            assert!(worst <= 1e-6, "Σw off by {worst}");
            // Each frame has weight 1 at its own voxel.
            for (f, p) in frames.iter().enumerate() {
                let v = g.voxel_at(*p).unwrap();
                let w: f32 = s
                    .weights
                    .of(v)
                    .filter(|x| x.0 == f as u32)
                    .map(|x| x.1)
                    .sum();
                assert!(w > 0.999, "frame {f} weight at its voxel {w}");
            }
        }
    }
}

/// Bone (E = 1.5e10) between soft (5e3) and stiffer (2e4) tissue: the stiffer
/// side is longer so both sides are about as long in compliance distance.
const BONE: (usize, usize) = (13, 18);
fn steak() -> VoxelGrid {
    let mut g = VoxelGrid::empty([61, 13, 5], 0.005, [0.0; 3]);
    for i in 0..g.len() {
        let x = g.coords(i)[0];
        let (e, l) = if (BONE.0..=BONE.1).contains(&x) {
            (1.5e10, 2)
        } else if x < BONE.0 {
            (5e3, 1)
        } else {
            (2e4, 3)
        };
        g.set(i, mat(e), l);
    }
    g
}

#[test]
fn steak_bone_is_rigid_and_decouples_flesh() {
    let g = steak();
    let c = lame::compute_cpu(&g).compliance;
    let sp = SamplingParams {
        frames: 5,
        lloyd_iterations: 5,
        ..Default::default()
    };
    let pl = sampling::place(&Exec::Cpu, &g, &c, &sp).unwrap();
    assert_eq!(
        pl.origin[0],
        sampling::FrameOrigin::Rigid,
        "the bone gets the first frame"
    );
    let bone_frame = 0u32;
    for sub in [1, 2] {
        let p = ShapeParams {
            subdivisions: sub,
            ..Default::default()
        };
        let s = shape::compute(&Exec::Cpu, &g, &c, &pl.frames, &p).unwrap();
        // Frames of the flesh on each side.
        let side = |f: usize| g.coords(pl.voxel[f] as usize)[0];
        let left: Vec<u32> = (0..pl.frames.len())
            .filter(|&f| side(f) < BONE.0)
            .map(|f| f as u32)
            .collect();
        let right: Vec<u32> = (0..pl.frames.len())
            .filter(|&f| side(f) > BONE.1)
            .map(|f| f as u32)
            .collect();
        assert!(
            !left.is_empty() && !right.is_empty(),
            "frames on both sides: {:?}",
            pl.frames
        );
        let mut min_dominant = 1.0f32;
        for i in 0..g.len() {
            let x = g.coords(i)[0];
            let ws: Vec<(u32, f32)> = s.weights.of(i).map(|x| (x.0, x.1)).collect();
            if (BONE.0..=BONE.1).contains(&x) {
                let top = ws.iter().map(|x| x.1).fold(0.0, f32::max);
                min_dominant = min_dominant.min(top);
                assert!(ws.iter().any(|w| w.0 == bone_frame && w.1 > 0.99));
            } else {
                let other = if x < BONE.0 { &right } else { &left };
                for (f, w) in &ws {
                    assert!(
                        !(other.contains(f) && *w > 0.0),
                        "voxel {i} (x={x}) has weight {w} of frame {f} across the bone"
                    );
                }
            }
        }
        eprintln!("steak subdivisions {sub}: smallest dominant bone weight {min_dominant}");
        assert!(min_dominant > 0.99);
    }
}

#[test]
fn inspection_files() {
    let g = steak();
    let c = lame::compute_cpu(&g).compliance;
    let frames = [
        g.centre(g.index(2, 6, 2)),
        g.centre(g.index(15, 6, 2)),
        g.centre(g.index(50, 6, 2)),
    ];
    let s = shape::compute(&Exec::Cpu, &g, &c, &frames, &ShapeParams::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("voxframe-shape-inspect-{}", std::process::id()));
    shape::write_inspection(&dir, &g, &s.distance, &s.weights, &frames).unwrap();
    for stem in [
        "distance",
        "cells",
        "weight_0",
        "weight_1",
        "weight_2",
        "weight_gradient_norm",
    ] {
        let hdr = std::fs::read_to_string(dir.join(format!("{stem}.mhd"))).unwrap();
        assert!(hdr.contains("MET_FLOAT"), "{stem}");
        let raw = std::fs::metadata(dir.join(format!("{stem}.raw")))
            .unwrap()
            .len();
        assert_eq!(raw as usize, 4 * g.len(), "{stem}.raw size");
        assert!(dir.join(format!("{stem}_z.png")).exists(), "{stem} slice");
    }
    // weight_0 holds frame 0's weight: 1 at its voxel.
    let raw = std::fs::read(dir.join("weight_0.raw")).unwrap();
    let w: Vec<f32> = raw
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert!((w[g.index(2, 6, 2)] - 1.0).abs() < 1e-6);
    let _ = std::fs::remove_dir_all(&dir);
}
