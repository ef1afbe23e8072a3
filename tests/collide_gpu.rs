//! GPU layered depth images against the CPU twin, at resolutions that are not
//! powers of two, on whichever backend WGPU_BACKEND picks (vulkan and gl in CI).

mod common;
use common::gpu;
use voxframe::collide::ldi::{pair_cpu, LdiParams, PairContact};
use voxframe::collide::{ldi_gpu, Shape};
use voxframe::mesh::TriMesh;

fn rotated_cube() -> TriMesh {
    let mut a = Shape::cuboid([-0.5; 3], [0.5; 3]).unwrap().surface();
    let (s, c) = 30f64.to_radians().sin_cos();
    for p in &mut a.positions {
        let (x, y) = (p[0] as f64, p[1] as f64);
        p[0] = (c * x - s * y) as f32;
        p[1] = (s * x + c * y + 0.05) as f32;
    }
    a
}

fn compare(name: &str, c: &PairContact, g: &PairContact) {
    let h2 = c.grid.unwrap().h.powi(2);
    eprintln!(
        "{name}: cpu {:?} frags {} ovf {} | gpu {:?} frags {} ovf {}",
        c.axis_volume, c.fragments, c.overflow, g.axis_volume, g.fragments, g.overflow
    );
    // Volumes: f32 depths and f32 workgroup sums against f64, ~1e-6 relative; 1e-4.
    for k in 0..3 {
        let (x, y) = (c.axis_volume[k], g.axis_volume[k]);
        assert!(
            (x - y).abs() <= 1e-4 * x.abs().max(1e-30),
            "{name} axis {k}: cpu {x} gpu {y}"
        );
    }
    assert_eq!(c.overflow, g.overflow, "{name}: overflow");
    // Fragment counts agree but for pixel centres within rounding of an edge.
    let df = c.fragments.abs_diff(g.fragments);
    assert!(
        df * 10_000 <= c.fragments,
        "{name}: fragments cpu {} gpu {}",
        c.fragments,
        g.fragments
    );
    // Gradient: fixed point rounds by <= 2^-13 a per fragment (<= 4e-4 of a vertex's
    // sum), f32 barycentrics ~1e-6; 1e-3 of the largest entry plus 2 pixel areas
    // for centres that round to the other side of an edge.
    for b in 0..2 {
        let max = c.gradient[b]
            .iter()
            .flatten()
            .fold(0f64, |m, v| m.max(v.abs()));
        for (v, (x, y)) in c.gradient[b].iter().zip(&g.gradient[b]).enumerate() {
            for k in 0..3 {
                let d = (x[k] - y[k]).abs();
                assert!(
                    d <= 1e-3 * max + 2.0 * h2,
                    "{name} body {b} vertex {v} axis {k}: cpu {} gpu {}",
                    x[k],
                    y[k]
                );
            }
        }
    }
    eprintln!(
        "{name}: V cpu {:.6e} gpu {:.6e}, {} fragments",
        c.volume, g.volume, g.fragments
    );
}

#[test]
fn ldi_gpu_matches_cpu() {
    let Some(gpu) = gpu() else { return };
    let s = |c: [f64; 3], r: f64, n: u32| Shape::sphere(c, r, n).unwrap().surface();
    let cases: Vec<(&str, TriMesh, TriMesh, LdiParams)> = vec![
        (
            "spheres",
            s([0.0; 3], 0.05, 3),
            s([0.06, 0.013, -0.007], 0.045, 4),
            LdiParams {
                resolution: 50,
                slots: 16,
            },
        ),
        (
            "rotated cube",
            rotated_cube(),
            Shape::cuboid([0.2, -0.3, -0.25], [2.0, 2.0, 2.0])
                .unwrap()
                .surface(),
            LdiParams {
                resolution: 37,
                slots: 8,
            },
        ),
        (
            "overflow",
            Shape::cuboid([0.0; 3], [1.0; 3]).unwrap().surface(),
            Shape::cuboid([0.5, 0.0, 0.0], [1.5, 1.0, 1.0])
                .unwrap()
                .surface(),
            LdiParams {
                resolution: 45,
                slots: 3,
            },
        ),
    ];
    for (name, a, b, p) in cases {
        let c = pair_cpu(&a, &b, &p);
        let g = ldi_gpu::pair_gpu(&gpu, &a, &b, &p).unwrap();
        compare(name, &c, &g);
        if name == "overflow" {
            assert!(g.overflow > 0 && g.volume == 0.0);
        } else {
            assert!(c.volume > 0.0 && c.overflow == 0);
        }
    }
    let bad = LdiParams {
        resolution: 8,
        slots: 65,
    };
    let e = ldi_gpu::pair_gpu(&gpu, &rotated_cube(), &rotated_cube(), &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("slots") && !e.contains('\n'), "{e}");
}
