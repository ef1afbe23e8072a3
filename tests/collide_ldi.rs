//! LDI volumes and gradients (CPU twin) against analytic and polyhedral answers.

use voxframe::collide::grid::PairGrid;
use voxframe::collide::ldi::{pair_cpu, pair_cpu_on, pair_grid, LdiParams};
use voxframe::collide::Shape;
use voxframe::mesh::TriMesh;

fn params(resolution: u32) -> LdiParams {
    LdiParams {
        resolution,
        ..Default::default()
    }
}

fn cube(min: [f64; 3], max: [f64; 3]) -> TriMesh {
    Shape::cuboid(min, max).unwrap().surface()
}

fn rotate_z(m: &mut TriMesh, deg: f64, c: [f64; 2]) {
    let (s, co) = deg.to_radians().sin_cos();
    for p in &mut m.positions {
        let (x, y) = (p[0] as f64 - c[0], p[1] as f64 - c[1]);
        p[0] = (c[0] + co * x - s * y) as f32;
        p[1] = (c[1] + s * x + co * y) as f32;
    }
}

fn translate(m: &TriMesh, d: [f64; 3]) -> TriMesh {
    let mut m = m.clone();
    for p in &mut m.positions {
        *p = [0, 1, 2].map(|a| (p[a] as f64 + d[a]) as f32);
    }
    m
}

#[test]
fn cubes_overlapping_by_half() {
    let a = cube([0.0; 3], [1.0; 3]);
    let b = cube([0.5, 0.0, 0.0], [1.5, 1.0, 1.0]);
    let c = pair_cpu(&a, &b, &params(64));
    for k in 0..3 {
        assert!(
            (c.axis_volume[k] / 0.5 - 1.0).abs() < 0.01,
            "axis {k}: {:?}",
            c.axis_volume
        );
    }
    assert_eq!(c.overflow, 0);
    // Faces coincide with the box (y, z): coincident crossings must pair up, not
    // double or vanish. Translation derivative of V along x: +1 m² for a, −1 for b.
    let sum = |g: &[[f64; 3]], k: usize| g.iter().map(|v| v[k]).sum::<f64>();
    assert!(
        (sum(&c.gradient[0], 0) - 1.0).abs() < 0.01,
        "{}",
        sum(&c.gradient[0], 0)
    );
    assert!((sum(&c.gradient[1], 0) + 1.0).abs() < 0.01);
    // Disjoint: nothing.
    let far = cube([2.0, 0.0, 0.0], [3.0, 1.0, 1.0]);
    let d = pair_cpu(&a, &far, &params(64));
    assert!(d.volume == 0.0 && d.grid.is_none());
}

/// Lens of two spheres of radius r at centre distance d.
fn lens(r: f64, d: f64) -> f64 {
    std::f64::consts::PI * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0
}

#[test]
fn sphere_lens_volume_converges() {
    let (r, d) = (0.05, 0.06);
    // 6 subdivisions: the inscribed icosphere's volume is 0.014 % low, far below
    // the tolerances, and the lens' faces are ~ 1/8 pixel at 256.
    let a = Shape::sphere([0.0; 3], r, 6).unwrap().surface();
    let b = Shape::sphere([d, 0.0, 0.0], r, 6).unwrap().surface();
    let exact = lens(r, d);
    for (res, tol) in [(64, 0.02), (256, 0.005)] {
        let c = pair_cpu(&a, &b, &params(res));
        let err = c.volume / exact - 1.0;
        eprintln!(
            "lens at {res}: V {:.4e} exact {exact:.4e} err {err:+.4} axes {:?}",
            c.volume, c.axis_volume
        );
        assert!(err.abs() < tol, "res {res}: {err}");
        assert_eq!(c.overflow, 0);
    }
}

/// Area of a convex polygon clipped by the half-planes `n·x >= c`.
fn clipped_area(mut poly: Vec<[f64; 2]>, planes: &[([f64; 2], f64)]) -> f64 {
    for &(n, c) in planes {
        let f = |p: [f64; 2]| n[0] * p[0] + n[1] * p[1] - c;
        let mut out = Vec::new();
        for i in 0..poly.len() {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            if f(p) >= 0.0 {
                out.push(p);
            }
            if (f(p) >= 0.0) != (f(q) >= 0.0) {
                let t = f(p) / (f(p) - f(q));
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        poly = out;
    }
    let n = poly.len();
    (0..n)
        .map(|i| poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1])
        .sum::<f64>()
        / 2.0
}

#[test]
fn rotated_cube_against_a_box() {
    // Unit cube about the origin turned 30° about z; the box takes x >= 0.2,
    // y >= -0.3, z >= -0.25: a prism over the clipped square, 0.75 high.
    let mut a = cube([-0.5; 3], [0.5; 3]);
    rotate_z(&mut a, 30.0, [0.0, 0.0]);
    let b = cube([0.2, -0.3, -0.25], [2.0, 2.0, 2.0]);
    let (s, c) = 30f64.to_radians().sin_cos();
    let square: Vec<[f64; 2]> = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]
        .iter()
        .map(|p| [c * p[0] - s * p[1], s * p[0] + c * p[1]])
        .collect();
    let exact = 0.75 * clipped_area(square, &[([1.0, 0.0], 0.2), ([0.0, 1.0], -0.3)]);
    let r = pair_cpu(&a, &b, &params(64));
    eprintln!("rotated: exact {exact:.5} axes {:?}", r.axis_volume);
    // Midpoint sampling of a polygon with slanted edges at 64 px: ~ 0.2 % here;
    // 1 % leaves room for the edge pixels.
    for k in 0..3 {
        assert!(
            (r.axis_volume[k] / exact - 1.0).abs() < 0.01,
            "axis {k}: {:?} vs {exact}",
            r.axis_volume
        );
    }
}

/// Central difference of one image's volume moving body 0's vertex `v` (all
/// vertices when `None`) along `k`, on a grid that stays put.
fn fd(a: &TriMesh, b: &TriMesh, v: Option<usize>, k: usize, eps: f64, grid: &PairGrid) -> f64 {
    let moved = |s: f64| {
        let mut m = a.clone();
        for (i, p) in m.positions.iter_mut().enumerate() {
            if v.is_none_or(|v| v == i) {
                p[k] = (p[k] as f64 + s) as f32;
            }
        }
        pair_cpu_on(&m, b, grid, &params(0)).axis_volume[k]
    };
    (moved(eps) - moved(-eps)) / (2.0 * eps)
}

/// The pair's grid at `res`, its box grown by `margin` so that moved bodies stay covered.
fn fixed_grid(a: &TriMesh, b: &TriMesh, res: u32, margin: f64) -> PairGrid {
    let g = pair_grid(a, b, res).unwrap();
    PairGrid::new(g.bounds.inflated(margin), res)
}

#[test]
fn gradient_matches_finite_differences() {
    let res = 128;
    // Spheres: translation derivative against FD of the same image's volume.
    let (r, d) = (0.05, 0.06);
    let a = Shape::sphere([0.0; 3], r, 4).unwrap().surface();
    let b = Shape::sphere([d, 0.01, 0.0], r, 4).unwrap().surface();
    let grid = fixed_grid(&a, &b, res, 1e-3);
    let c = pair_cpu_on(&a, &b, &grid, &params(res));
    for k in 0..3 {
        let g: f64 = c.gradient[0].iter().map(|v| v[k]).sum();
        let f = fd(&a, &b, None, k, 2e-4, &grid);
        eprintln!("sphere translate {k}: grad {g:.5e} fd {f:.5e}");
        // z is a symmetry axis (both are ~0): compare to the volume's scale there.
        assert!(
            (g - f).abs() < 0.02 * f.abs().max(1e-4 * c.volume / r),
            "axis {k}: {g} vs {f}"
        );
    }
    // Single vertices of a coarse, slanted mesh: a rotated cube in a box.
    let mut a = cube([-0.5; 3], [0.5; 3]);
    rotate_z(&mut a, 20.0, [0.0, 0.0]);
    let a = translate(&a, [0.0, 0.0, 0.1]);
    let b = cube([0.1, -0.2, -0.3], [2.0, 2.0, 2.0]);
    let grid = fixed_grid(&a, &b, res, 0.01);
    let c = pair_cpu_on(&a, &b, &grid, &params(res));
    let mut checked = 0;
    for v in 0..a.positions.len() {
        for k in 0..3 {
            let g = c.gradient[0][v][k];
            if g.abs() < 1e-3 {
                continue;
            }
            let f = fd(&a, &b, Some(v), k, 1e-3, &grid);
            eprintln!("vertex {v} axis {k}: grad {g:.5} fd {f:.5}");
            assert!(
                (g - f).abs() < 0.02 * g.abs(),
                "vertex {v} axis {k}: {g} vs fd {f}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 6, "only {checked} gradient entries checked");
}

#[test]
fn overflow_is_counted() {
    let a = cube([0.0; 3], [1.0; 3]);
    let b = cube([0.5, 0.0, 0.0], [1.5, 1.0, 1.0]);
    let c = pair_cpu(
        &a,
        &b,
        &LdiParams {
            resolution: 16,
            slots: 3,
        },
    );
    // Every ray carries 4 crossings (2 per cube): every pixel overflows by one.
    let pixels: u64 = (0..3).map(|k| c.grid.unwrap().pixels(k) as u64).sum();
    assert_eq!(c.overflow, pixels);
    assert_eq!(c.volume, 0.0);
}
