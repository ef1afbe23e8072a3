//! Obstacle shapes and keyframed paths: closed surfaces of the right volume, an
//! inside test that agrees with the surface, and rigid placement along a path.

use voxframe::collide::{Key, Obstacle, Path, Shape};

/// Generalised winding number of a mesh at `q`: 1 inside, 0 outside.
fn winding(m: &voxframe::mesh::TriMesh, q: [f64; 3]) -> f64 {
    let mut w = 0.0;
    for t in &m.triangles {
        let v = t.map(|i| {
            let p = m.positions[i as usize];
            [0, 1, 2].map(|a| p[a] as f64 - q[a])
        });
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let l = v.map(|x| dot(x, x).sqrt());
        let num = dot(v[0], cross(v[1], v[2]));
        let den = l[0] * l[1] * l[2]
            + dot(v[0], v[1]) * l[2]
            + dot(v[1], v[2]) * l[0]
            + dot(v[2], v[0]) * l[1];
        w += 2.0 * num.atan2(den);
    }
    w / (4.0 * std::f64::consts::PI)
}

fn shapes() -> Vec<(Shape, f64)> {
    let pi = std::f64::consts::PI;
    vec![
        (
            Shape::cuboid([0.1, -0.2, 0.0], [0.4, 0.3, 0.2]).unwrap(),
            0.3 * 0.5 * 0.2,
        ),
        (
            Shape::sphere([0.1, 0.2, 0.3], 0.25, 4).unwrap(),
            4.0 / 3.0 * pi * 0.25f64.powi(3),
        ),
        (
            Shape::plane([0.0, 0.1, 0.0], [0.0, 2.0, 0.0], 0.5).unwrap(),
            1.0 * 1.0 * 0.5,
        ),
        (
            Shape::plane([0.1, 0.0, 0.2], [1.0, 1.0, -0.5], 0.3).unwrap(),
            0.6 * 0.6 * 0.3,
        ),
    ]
}

#[test]
fn surfaces_are_closed_with_the_shapes_volume() {
    for (s, v) in shapes() {
        let m = s.surface();
        assert!(m.closure().watertight(), "{s:?} not closed");
        let e = m.enclosed_volume();
        // Polyhedra are exact; the icosphere at 4 subdivisions is inscribed, so
        // below the sphere by the documented 0.216 %.
        let deficit = match s {
            Shape::Sphere { .. } => 2.16e-3,
            _ => 0.0,
        };
        assert!(
            (e / v - (1.0 - deficit)).abs() < 1e-5,
            "{s:?}: volume {e} vs {v}"
        );
    }
    let mesh = Shape::mesh(Shape::sphere([0.0; 3], 1.0, 1).unwrap().surface(), "m").unwrap();
    assert!(mesh.surface().enclosed_volume() > 0.0);
    let mut open = Shape::cuboid([0.0; 3], [1.0; 3]).unwrap().surface();
    open.triangles.pop();
    let e = Shape::mesh(open, "open.obj").unwrap_err().to_string();
    assert!(e.contains("open.obj") && !e.contains('\n'), "{e}");
}

#[test]
fn contains_agrees_with_the_surface() {
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut list = shapes();
    let m = Shape::sphere([0.0; 3], 0.3, 2).unwrap().surface();
    list.push((Shape::mesh(m, "m").unwrap(), 0.0));
    for (s, _) in list {
        let b = s.aabb().inflated(0.05);
        let (mut inside, mut n) = (0, 0);
        for _ in 0..400 {
            let p = [0, 1, 2].map(|a| b.min[a] + rnd() * (b.max[a] - b.min[a]));
            let w = winding(&s.surface(), p);
            if (w - 0.5).abs() < 0.45 {
                continue; // on the surface, within rounding
            }
            assert_eq!(s.contains(p), w > 0.5, "{s:?} at {p:?}: winding {w}");
            inside += (w > 0.5) as u32;
            n += 1;
        }
        assert!(inside > 20 && inside < n, "{s:?}: {inside} of {n} inside");
    }
}

#[test]
fn paths_place_the_shape_rigidly() {
    let s = Shape::cuboid([0.0; 3], [0.2, 0.1, 0.1]).unwrap();
    let key = |time, translate, rotate| Key {
        time,
        translate,
        rotate,
    };
    let path = Path::new(vec![
        key(0.5, [0.0; 3], [0.0; 3]),
        key(1.5, [1.0, 0.0, 0.0], [0.0, 0.0, 90.0]),
    ])
    .unwrap();
    let o = Obstacle::new(s, path);
    // Held before the first key and after the last.
    assert_eq!(o.surface_at(0.0), o.surface_at(0.5));
    assert_eq!(o.surface_at(2.0), o.surface_at(9.0));
    // At the end: 90° about z around the centre (0.1, 0.05, 0.05), then +1 m in x.
    let b = o.aabb_at(1.5);
    let want_min = [1.05, 0.05 - 0.1, 0.0];
    let want_max = [1.15, 0.05 + 0.1, 0.1];
    for a in 0..3 {
        assert!(
            (b.min[a] - want_min[a]).abs() < 1e-6 && (b.max[a] - want_max[a]).abs() < 1e-6,
            "{b:?}"
        );
    }
    assert!(o.contains_at([1.1, 0.13, 0.05], 1.5) && !o.contains_at([1.1, 0.13, 0.05], 0.5));
    // Rigid: distances between vertices are kept, the volume too.
    let (r, m) = (o.rest_surface(), o.surface_at(1.0));
    let d = |m: &voxframe::mesh::TriMesh, i: usize, j: usize| {
        (0..3)
            .map(|a| (m.positions[i][a] - m.positions[j][a]).powi(2))
            .sum::<f32>()
            .sqrt()
    };
    for (i, j) in [(0, 7), (1, 2), (3, 6)] {
        assert!((d(r, i, j) - d(&m, i, j)).abs() < 1e-6);
    }
    // Velocity halfway: translation 1 m/s plus the spin (π/2 rad/s) about the moving centre.
    let c = [0.6, 0.05, 0.05];
    let v = o.velocity_at([c[0], c[1] + 0.1, c[2]], 1.0);
    let w = std::f64::consts::FRAC_PI_2;
    assert!(
        (v[0] - (1.0 - w * 0.1)).abs() < 1e-6 && v[1].abs() < 1e-6,
        "{v:?}"
    );
    let bad = Path::new(vec![
        key(1.0, [0.0; 3], [0.0; 3]),
        key(1.0, [0.0; 3], [0.0; 3]),
    ]);
    assert!(bad
        .unwrap_err()
        .to_string()
        .contains("after the previous key"));
}
