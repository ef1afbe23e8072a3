//! Marching cubes on the CPU twin: the generated table (every case closes, with
//! the right topology and orientation), watertightness on random fields, sphere
//! convergence, labels, export.

mod common;

use voxframe::mesh::marching_cubes::marching_cubes_cpu;
use voxframe::mesh::tables::{self, generate, pack, TRI_TABLE};
use voxframe::mesh::volume::McVolume;
use voxframe::voxel::{Material, VoxelGrid};

fn sphere_sdf(n: usize, r: f64) -> McVolume {
    let h = 1.0 / n as f64;
    let mut v = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|c| (c as f64 + 0.5) * h - 0.5);
                v.push((r - (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()) as f32);
            }
        }
    }
    McVolume::scalar([n; 3], h, [0.0; 3], v, None, 0.0).unwrap()
}

fn sphere_grid(n: usize, r: f64) -> VoxelGrid {
    let h = 1.0 / n as f64;
    let mut g = VoxelGrid::empty([n; 3], h, [0.0; 3]);
    for i in 0..g.len() {
        let c = g.centre(i);
        if (0..3).map(|a| (c[a] - 0.5).powi(2)).sum::<f64>() < r * r {
            g.set(i, Material::default(), 1);
        }
    }
    g
}

#[test]
fn const_tables_match_the_generator() {
    let t = generate().expect("rule closes every case");
    for (k, c) in t.iter().enumerate() {
        let w = pack(c);
        assert_eq!(
            TRI_TABLE[2 * k] as u64 | (TRI_TABLE[2 * k + 1] as u64) << 32,
            w,
            "case {k}"
        );
    }
    assert_eq!(t[0].count, 0);
    assert_eq!(t[255].count, 0);
    assert!(t[1..255].iter().all(|c| c.count > 0));
    assert!(tables::MAX_TRIS >= t.iter().map(|c| c.count as usize).max().unwrap());
}

/// 6-connected components of the inside corners of a 2x2x2 block.
fn components6(case: usize) -> usize {
    let mut seen = 0usize;
    let mut n = 0;
    for s in 0..8 {
        if case >> s & 1 == 0 || seen >> s & 1 == 1 {
            continue;
        }
        n += 1;
        let mut stack = vec![s];
        seen |= 1 << s;
        while let Some(k) = stack.pop() {
            for a in 0..3 {
                let q = k ^ (1 << a);
                if case >> q & 1 == 1 && seen >> q & 1 == 0 {
                    seen |= 1 << q;
                    stack.push(q);
                }
            }
        }
    }
    n
}

#[test]
fn every_case_alone_is_closed_with_its_components_and_positive_volume() {
    for case in 1..256usize {
        let mut v = vec![0.0f32; 8];
        for k in 0..8 {
            if case >> k & 1 == 1 {
                v[k] = 1.0;
            }
        }
        let vol = McVolume::scalar([2; 3], 1.0, [0.0; 3], v, None, 0.5).unwrap();
        let m = marching_cubes_cpu(&vol).unwrap();
        let cl = m.mesh.closure();
        assert!(cl.watertight(), "case {case}: {cl:?}");
        assert_eq!(
            cl.euler,
            2 * components6(case) as i64,
            "case {case}: {cl:?}"
        );
        assert!(
            m.mesh.enclosed_volume() > 0.0,
            "case {case}: inward normals"
        );
        assert_eq!(m.mesh.duplicate_vertices(), 0);
    }
}

#[test]
fn random_fields_give_watertight_consistently_oriented_meshes() {
    let mut rng = common::Rng(0x9e3779b97f4a7c15);
    for trial in 0..16 {
        let dims = [13, 11, 9];
        let n = dims.iter().product::<usize>();
        // Alternate binary noise (many ambiguous faces) and continuous noise.
        let v: Vec<f32> = (0..n)
            .map(|_| {
                let r = rng.next_f64() as f32;
                if trial % 2 == 0 {
                    (r > 0.5) as u8 as f32
                } else {
                    r
                }
            })
            .collect();
        let vol = McVolume::scalar(dims, 0.1, [0.0; 3], v, None, 0.5).unwrap();
        let m = marching_cubes_cpu(&vol).unwrap();
        let cl = m.mesh.closure();
        assert!(cl.watertight(), "trial {trial}: {cl:?}");
        assert_eq!(cl.unused_vertices, 0);
        assert_eq!(m.mesh.duplicate_vertices(), 0, "trial {trial}");
        // Material volume bounds: between the inside voxels' corners' hull sizes.
        assert!(m.mesh.enclosed_volume() > 0.0);
    }
}

#[test]
fn sphere_area_and_volume_converge_and_mesh_is_a_closed_sphere() {
    let r = 0.4;
    let (a0, v0) = (
        4.0 * std::f64::consts::PI * r * r,
        4.0 / 3.0 * std::f64::consts::PI * r * r * r,
    );
    let mut prev = (f64::INFINITY, f64::INFINITY);
    eprintln!("   N  field      tris   area err   vol err   euler");
    for n in [64usize, 128, 256] {
        let t0 = std::time::Instant::now();
        let m = marching_cubes_cpu(&sphere_sdf(n, r)).unwrap();
        let cl = m.mesh.closure();
        let (ea, ev) = (
            (m.mesh.area() - a0).abs() / a0,
            (m.mesh.enclosed_volume() - v0).abs() / v0,
        );
        // Occupancy of the same sphere (raw voxels): volume converges, area does not
        // (staircase normals), so only its volume and closure are checked.
        let occ =
            marching_cubes_cpu(&McVolume::occupancy(&sphere_grid(n, r), false).unwrap()).unwrap();
        let clo = occ.mesh.closure();
        let evo = (occ.mesh.enclosed_volume() - v0).abs() / v0;
        let eao = (occ.mesh.area() - a0) / a0;
        eprintln!(
            "{n:4}  sdf  {:9}  {ea:.3e}  {ev:.3e}  {}   ({:.0} ms)",
            cl.faces,
            cl.euler,
            t0.elapsed().as_secs_f64() * 1e3
        );
        eprintln!(
            "{n:4}  occ  {:9}  {eao:+.3e}  {evo:.3e}  {}",
            clo.faces, clo.euler
        );
        for c in [cl, clo] {
            assert!(c.watertight(), "N={n}: {c:?}");
            assert_eq!(c.euler, 2, "N={n}: {c:?}");
            assert_eq!(c.unused_vertices, 0);
        }
        assert!(
            ea < prev.0 * 0.5 && ev < prev.1 * 0.5,
            "N={n}: sdf errors {ea} {ev} vs {prev:?}"
        );
        // Raw voxels: the volume error is O(h) with voxelisation noise, not monotone.
        assert!(evo < 2e-3, "N={n}: occupancy volume error {evo}");
        assert!(ea < 2e-3 && ev < 2e-3, "N={n}: {ea} {ev}");
        prev = (ea, ev);
        // Outward normals: every triangle faces away from the centre.
        let inward = m
            .mesh
            .triangles
            .iter()
            .filter(|t| {
                let p = t.map(|i| m.mesh.positions[i as usize].map(|x| x as f64 - 0.5));
                let u = [0, 1, 2].map(|k| p[1][k] - p[0][k]);
                let w = [0, 1, 2].map(|k| p[2][k] - p[0][k]);
                let nrm = [
                    u[1] * w[2] - u[2] * w[1],
                    u[2] * w[0] - u[0] * w[2],
                    u[0] * w[1] - u[1] * w[0],
                ];
                (0..3)
                    .map(|k| nrm[k] * (p[0][k] + p[1][k] + p[2][k]))
                    .sum::<f64>()
                    < 0.0
            })
            .count();
        assert_eq!(inward, 0, "N={n}");
    }
}

#[test]
fn material_at_the_grid_border_is_closed() {
    // A full grid: every face of the block touches the border.
    let mut g = VoxelGrid::empty([7, 5, 6], 0.5, [1.0, -2.0, 0.0]);
    for i in 0..g.len() {
        g.set(i, Material::default(), 3);
    }
    let m = marching_cubes_cpu(&McVolume::occupancy(&g, false).unwrap()).unwrap();
    let cl = m.mesh.closure();
    assert!(cl.watertight() && cl.euler == 2, "{cl:?}");
    // Box of voxel centres, grown by half a spacing on each side: 3.5 x 2.5 x 3,
    // minus the chamfered edges and corners of the midpoint surface.
    let (lo, hi) = m.mesh.bounds().unwrap();
    assert!(
        (lo[0] - 1.0).abs() < 1e-6 && (hi[0] - 4.5).abs() < 1e-6,
        "{lo:?} {hi:?}"
    );
    assert!(
        (lo[1] + 2.0).abs() < 1e-6 && (hi[2] - 3.0).abs() < 1e-6,
        "{lo:?} {hi:?}"
    );
}

#[test]
fn labels_are_those_of_the_nearest_material_voxel() {
    let dims = [17, 14, 11];
    let mut g = VoxelGrid::empty(dims, 0.01, [0.0; 3]);
    for z in 2..9 {
        for y in 2..12 {
            for x in 1..16 {
                let l = if x < 8 { 4 } else { 9 };
                let i = g.index(x, y, z);
                g.set(i, Material::default(), l);
            }
        }
    }
    let m = marching_cubes_cpu(&McVolume::occupancy(&g, false).unwrap()).unwrap();
    assert!(!m.mesh.positions.is_empty());
    let mut seen = [0usize; 10];
    for (v, p) in m.mesh.positions.iter().enumerate() {
        // Nearest material voxel centre by brute force.
        let mut best = (f64::INFINITY, 0);
        for i in 0..g.len() {
            if g.is_material(i) {
                let c = g.centre(i);
                let d: f64 = (0..3).map(|a| (c[a] - p[a] as f64).powi(2)).sum();
                if d < best.0 - 1e-12 {
                    best = (d, g.label[i]);
                }
            }
        }
        assert_eq!(m.mesh.labels[v], best.1, "vertex {v} at {p:?}");
        seen[best.1 as usize] += 1;
    }
    assert!(seen[4] > 0 && seen[9] > 0);
}

#[test]
fn obj_and_ply_round_trip_counts() {
    let m = marching_cubes_cpu(&sphere_sdf(11, 0.3)).unwrap().mesh;
    let dir = std::env::temp_dir().join(format!("voxframe-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj = dir.join("s.obj");
    voxframe::mesh::export::write_obj(&obj, &m).unwrap();
    let s = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(
        s.lines().filter(|l| l.starts_with("v ")).count(),
        m.positions.len()
    );
    assert_eq!(
        s.lines().filter(|l| l.starts_with("f ")).count(),
        m.triangles.len()
    );
    let first_f: Vec<u32> = s.lines().find(|l| l.starts_with("f ")).unwrap()[2..]
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(first_f, m.triangles[0].map(|i| i + 1).to_vec());
    let ply = dir.join("s.ply");
    let sc: Vec<f32> = (0..m.positions.len()).map(|i| i as f32).collect();
    voxframe::mesh::export::write_ply(&ply, &m, Some(&sc)).unwrap();
    let s = std::fs::read_to_string(&ply).unwrap();
    assert!(s.contains(&format!("element vertex {}", m.positions.len())));
    assert!(s.contains("property uint label") && s.contains("property float scalar"));
    let body: Vec<&str> = s.split("end_header\n").nth(1).unwrap().lines().collect();
    assert_eq!(body.len(), m.positions.len() + m.triangles.len());
    assert!(body[m.positions.len()].starts_with("3 "));
    // Bad input is an error, not a panic.
    assert!(voxframe::mesh::export::write_ply(&ply, &m, Some(&sc[1..])).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn trilinear_attachment_reproduces_rest_positions() {
    let g = sphere_grid(19, 0.35);
    let m = marching_cubes_cpu(&McVolume::occupancy(&g, false).unwrap())
        .unwrap()
        .mesh;
    let t = voxframe::mesh::attach::trilinear(&g, &m);
    assert_eq!(t.len(), m.positions.len());
    for (p, a) in m.positions.iter().zip(&t) {
        let w = a.weights();
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        // Interpolating the 8 voxel centres gives back the vertex (linear precision).
        let mut q = [0.0f64; 3];
        for (k, wk) in w.iter().enumerate() {
            for ax in 0..3 {
                let idx = a.base[ax] + (k >> ax & 1) as i64;
                q[ax] += *wk as f64 * (g.origin[ax] + (idx as f64 + 0.5) * g.spacing);
            }
        }
        for ax in 0..3 {
            assert!((q[ax] - p[ax] as f64).abs() < 1e-6, "{p:?} vs {q:?}");
        }
    }
}

#[test]
fn closure_detects_holes_flips_and_pinched_vertices() {
    use voxframe::mesh::TriMesh;
    // A tetrahedron, outward.
    let tet = |o: [f32; 3], base: u32| {
        let p = vec![
            o,
            [o[0] + 1.0, o[1], o[2]],
            [o[0], o[1] + 1.0, o[2]],
            [o[0], o[1], o[2] + 1.0],
        ];
        let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
            .into_iter()
            .map(|t: [u32; 3]| t.map(|i| i + base))
            .collect::<Vec<_>>();
        (p, t)
    };
    let (p, t) = tet([0.0; 3], 0);
    let m = TriMesh {
        positions: p.clone(),
        triangles: t.clone(),
        labels: vec![],
    };
    let c = m.closure();
    assert!(c.watertight() && c.euler == 2, "{c:?}");
    assert!(m.enclosed_volume() > 0.0);
    let mut holed = m.clone();
    holed.triangles.pop();
    assert_eq!(holed.closure().bad_edges, 3);
    let mut flipped = m.clone();
    flipped.triangles[0].swap(1, 2);
    assert_eq!(flipped.closure().misoriented_edges, 3);
    // Two tetrahedra sharing vertex 0: every edge fine, vertex 0 pinched.
    let (p2, mut t2) = tet([-1.0, -1.0, -1.0], 3);
    // Reuse vertex 0 of the first as the far corner (index 3 + 0 -> 0).
    let mut pos = p;
    pos.extend(p2);
    for tr in t2.iter_mut() {
        for v in tr.iter_mut() {
            if *v == 3 {
                *v = 0;
            }
        }
    }
    let mut tris = t;
    tris.extend(t2);
    let pinched = TriMesh {
        positions: pos,
        triangles: tris,
        labels: vec![],
    }
    .closure();
    assert_eq!(
        (pinched.bad_edges, pinched.nonmanifold_vertices),
        (0, 1),
        "{pinched:?}"
    );
    assert!(!pinched.watertight());
}
