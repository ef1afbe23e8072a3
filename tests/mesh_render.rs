//! Offscreen renders: the object's pixels lie where its projected bounding box
//! says, against the background, on every fixed view; the colour bar is drawn.

mod common;

use voxframe::mesh::marching_cubes::marching_cubes_cpu;
use voxframe::mesh::volume::McVolume;
use voxframe::render::mesh::{
    bar_width, project, render_rgb, view_projection, ColorBy, RenderOptions, View,
};
use voxframe::voxel::{Material, VoxelGrid};

fn box_mesh() -> voxframe::mesh::TriMesh {
    // A voxel box, off-centre in its grid, with two labels.
    let mut g = VoxelGrid::empty([23, 19, 17], 0.02, [-0.1, 0.05, 0.0]);
    for z in 3..12 {
        for y in 2..16 {
            for x in 4..20 {
                let i = g.index(x, y, z);
                g.set(i, Material::default(), if x < 12 { 1 } else { 2 });
            }
        }
    }
    marching_cubes_cpu(&McVolume::occupancy(&g, false).unwrap())
        .unwrap()
        .mesh
}

#[test]
fn render_puts_the_object_inside_its_projected_bounds() {
    let Some(gpu) = common::gpu() else { return };
    let mesh = box_mesh();
    let bounds = mesh.bounds().unwrap();
    let (w, h) = (150u32, 110u32);
    for view in View::ALL {
        for color in [
            ColorBy::ByLabel,
            ColorBy::ByScalar((0..mesh.positions.len()).map(|i| i as f32).collect()),
        ] {
            let scalar = matches!(color, ColorBy::ByScalar(_));
            let o = RenderOptions {
                view,
                width: w,
                height: h,
                color,
                ..Default::default()
            };
            let (rgb, info) = render_rgb(&gpu, &mesh, &o).unwrap();
            let vw = info.viewport_width;
            assert_eq!(vw, if scalar { w - bar_width(w) } else { w });
            // Projected bounding box of the 8 corners.
            let m = view_projection(bounds, view, vw as f32 / h as f32);
            let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
            for k in 0..8 {
                let p = [0, 1, 2].map(|a| {
                    if k >> a & 1 == 1 {
                        bounds.1[a]
                    } else {
                        bounds.0[a]
                    }
                });
                let q = project(&m, p, vw, h);
                x0 = x0.min(q[0]);
                x1 = x1.max(q[0]);
                y0 = y0.min(q[1]);
                y1 = y1.max(q[1]);
            }
            // Object pixels = not background, inside the mesh viewport.
            let bg = o.background;
            let (mut px0, mut px1, mut py0, mut py1, mut count) =
                (u32::MAX, 0, u32::MAX, 0, 0usize);
            for y in 0..h {
                for x in 0..vw {
                    let c = &rgb[((y * w + x) * 3) as usize..][..3];
                    if c != bg {
                        px0 = px0.min(x);
                        px1 = px1.max(x);
                        py0 = py0.min(y);
                        py1 = py1.max(y);
                        count += 1;
                    }
                }
            }
            eprintln!(
                "{view:?} scalar={scalar}: pixels x {px0}..{px1} y {py0}..{py1}, projected x {x0:.1}..{x1:.1} y {y0:.1}..{y1:.1}"
            );
            // The box's silhouette is the hull of its projected corners, so the
            // pixel extents equal the projected box to within a pixel of rasterisation.
            // In the iso view the extremes are box corners, which the midpoint
            // surface chamfers by half a voxel per axis: allow one voxel diagonal.
            let c = [0, 1, 2].map(|a| 0.5 * (bounds.0[a] + bounds.1[a]));
            let (pa, pb) = (
                project(&m, c, vw, h),
                project(&m, c.map(|x| x + 0.02), vw, h),
            );
            let vox = ((pa[0] - pb[0]).powi(2) + (pa[1] - pb[1]).powi(2)).sqrt();
            let tol = if view == View::Iso { 1.5 + vox } else { 1.5 };
            assert!(
                (px0 as f32 - x0).abs() <= tol && (px1 as f32 + 1.0 - x1).abs() <= tol,
                "{view:?}: x"
            );
            assert!(
                (py0 as f32 - y0).abs() <= tol && (py1 as f32 + 1.0 - y1).abs() <= tol,
                "{view:?}: y"
            );
            // The framing fills the image along one axis (5 % margin each side).
            let fill = ((x1 - x0) / vw as f32).max((y1 - y0) / h as f32);
            assert!(fill > 0.9 && fill < 0.96, "{view:?}: fill {fill}");
            // Pixels inside the projected box are mostly object (>= its area for
            // axis views, the hexagon's share of the box for the iso view).
            let area = (x1 - x0) * (y1 - y0);
            let min_share = if view == View::Iso { 0.6 } else { 0.97 };
            assert!(
                count as f32 > min_share * area,
                "{view:?}: {count} px vs box {area}"
            );
            // Background outside it.
            assert_eq!(&rgb[0..3], &bg);
            if scalar {
                // The colour bar: coloured pixels in the strip, low end at the bottom.
                let x = w - bar_width(w) / 2;
                let top = &rgb[(((h / 5) * w + x) * 3) as usize..][..3];
                let bot = &rgb[((((4 * h) / 5) * w + x) * 3) as usize..][..3];
                assert_ne!(top, &bg);
                assert_ne!(bot, &bg);
                assert!(
                    top[0] as u32 + top[1] as u32 > bot[0] as u32 + bot[1] as u32,
                    "bar direction"
                );
            } else if view == View::Front {
                // Two labels, two palette hues, left (-x) and right (+x) halves.
                let row = (h / 2) as usize;
                let left = &rgb[(row * w as usize + (x0 + 0.25 * (x1 - x0)) as usize) * 3..][..3];
                let right = &rgb[(row * w as usize + (x0 + 0.75 * (x1 - x0)) as usize) * 3..][..3];
                assert_ne!(left, right);
            }
        }
    }
}

#[test]
fn render_png_writes_a_file_and_refuses_bad_input() {
    let Some(gpu) = common::gpu() else { return };
    let mesh = box_mesh();
    let dir = std::env::temp_dir().join(format!("voxframe-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("box.png");
    voxframe::render::mesh::render_png(
        &gpu,
        &mesh,
        &RenderOptions {
            width: 64,
            height: 48,
            ..Default::default()
        },
        &p,
    )
    .unwrap();
    assert!(std::fs::metadata(&p).unwrap().len() > 100);
    let bad = RenderOptions {
        color: ColorBy::ByScalar(vec![0.0; 3]),
        ..Default::default()
    };
    assert!(render_rgb(&gpu, &mesh, &bad).is_err());
    assert!(render_rgb(
        &gpu,
        &voxframe::mesh::TriMesh::default(),
        &RenderOptions::default()
    )
    .is_err());
    std::fs::remove_dir_all(&dir).ok();
}
