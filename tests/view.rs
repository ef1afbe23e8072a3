//! The viewer without a window: one frame rendered offscreen through its
//! render path (coverage, label colours), mouse gestures from synthetic events
//! (orbit, pick, drag), and the embedding example's frame loop reading no
//! vertices back.

mod common;
#[allow(dead_code)]
#[path = "../examples/embed.rs"]
mod embed;

use glam::{DVec3, Vec3};
use voxframe::gpu::{counters, Exec};
use voxframe::render::mesh::PALETTE;
use voxframe::render::target::COLOR_FORMAT;
use voxframe::scene::Scene;
use voxframe::view::camera::Camera;
use voxframe::view::draw::{Frame, Renderer, Shading, BACKGROUND};
use voxframe::view::input::{Button, Controls, Gesture, Input};
use voxframe::view::session::Session;

/// A 0.2 m bar of 2 cm voxels, clamped at x = 0, the far half label 2; no
/// gravity unless asked, so only the drag moves it.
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
[[material.label]]
value = 2
young = 2e4
poisson = 0.3
density = 1000.0
[[material.region]]
box = [[0.1, 0.0, 0.0], [0.2, 0.06, 0.06]]
label = 2
[model]
kind = "frames"
frames = 4
frame_type = "affine"
integration_points = 24
strain = "corotational"
[solver]
dt = 0.01
steps = 10
gravity = [0.0, 0.0, 0.0]
rayleigh_mass = 1.0
[[fixed]]
box = [[-0.01, -0.01, -0.01], [0.02, 0.07, 0.07]]
"#;

fn bar() -> Scene {
    Scene::from_str(BAR, "<bar>").unwrap()
}

#[test]
fn one_viewer_frame_shows_the_body_in_its_label_colours() {
    let Some(g) = common::gpu() else { return };
    let s = Session::open(&bar(), &Exec::Gpu(g.gpu.clone())).unwrap();
    let r = Renderer::new(&g, COLOR_FORMAT, &s.rest).unwrap();
    let cam = Camera::framing(s.rest.bounds().unwrap());
    let frame = Frame::new(&cam, Shading::Colours);
    let (v, i) = (s.sim.surface_vertices(), s.sim.surface_indices());
    assert!(
        v.is_some() && i.is_some(),
        "a GPU frames model exposes its buffers"
    );
    let (w, h) = (160u32, 120u32);
    let rgb = r.render_offscreen(&g, &frame, v, i, [w, h]).unwrap();
    let bg = BACKGROUND.map(|c| (c * 255.0).round() as i32);
    let px: Vec<[i32; 3]> = rgb
        .chunks(3)
        .map(|p| [p[0], p[1], p[2]].map(|c| c as i32))
        .collect();
    let covered: Vec<&[i32; 3]> = px
        .iter()
        .filter(|p| (0..3).any(|k| (p[k] - bg[k]).abs() > 3))
        .collect();
    let share = covered.len() as f64 / px.len() as f64;
    assert!(
        (0.1..0.9).contains(&share),
        "the bar covers {share:.2} of the frame"
    );
    // Each covered pixel is a shaded palette colour (a multiple of it): find
    // the label whose direction in RGB is nearest.
    let labels = [1usize, 2];
    let mut seen = [0usize; 2];
    let mut off = 0;
    for p in &covered {
        let c = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32).normalize_or_zero();
        let (best, cos) = labels
            .iter()
            .map(|&l| {
                let q = PALETTE[l % 8].map(|v| v as f32);
                (l, c.dot(Vec3::from(q).normalize()))
            })
            .fold((0, -1.0), |a, b| if b.1 > a.1 { b } else { a });
        if cos > 0.995 {
            seen[best - 1] += 1;
        } else {
            off += 1;
        }
    }
    assert!(
        off * 20 < covered.len(),
        "{off} of {} pixels in no label's colour",
        covered.len()
    );
    assert!(
        seen.iter().all(|&n| n * 10 > covered.len()),
        "both labels visible: {seen:?}"
    );
}

/// The bar as fine hexfem (same voxels, material and clamp).
fn hex_bar() -> Scene {
    let model = BAR.find("[model]").unwrap();
    let solver = BAR.find("[solver]").unwrap();
    let text = format!(
        "{}[model]\nkind = \"hexfem\"\n{}",
        &BAR[..model],
        &BAR[solver..]
    );
    Scene::from_str(&text, "<hex bar>").unwrap()
}

/// Orbits off the body, then picks the bar's far end, moves the cursor 60 px
/// right, steps 8 times and lets go. Returns the held point's displacement and
/// the pull (target − held rest point), after checking the point moved
/// mostly along the pull.
fn orbit_then_drag(scene: &Scene, exec: &Exec) -> (DVec3, DVec3) {
    let mut s = Session::open(scene, exec).unwrap();
    let size = [320u32, 240u32];
    let mut c = Controls::new(Camera::framing(s.rest.bounds().unwrap()), size);
    // A press in a corner misses the body: it orbits.
    let yaw = c.camera.yaw;
    c.handle(Input::Press(Button::Left, [2.0, 2.0]), &mut s)
        .unwrap();
    assert_eq!(c.gesture, Some(Gesture::Orbit));
    c.handle(Input::Move([30.0, 2.0]), &mut s).unwrap();
    c.handle(Input::Release(Button::Left), &mut s).unwrap();
    assert!(c.camera.yaw != yaw && s.drag.is_none());
    // A press on the far end of the bar picks it; the cursor moves 60 px right.
    c = Controls::new(Camera::framing(s.rest.bounds().unwrap()), size);
    let tip = c
        .camera
        .view_proj(320.0 / 240.0)
        .project_point3(Vec3::new(0.17, 0.03, 0.06));
    let at = [(tip.x + 1.0) * 160.0, (1.0 - tip.y) * 120.0];
    c.handle(Input::Press(Button::Left, at), &mut s).unwrap();
    assert_eq!(c.gesture, Some(Gesture::Pull));
    c.handle(Input::Move([at[0] + 60.0, at[1]]), &mut s)
        .unwrap();
    let d = s.drag.unwrap();
    let start = d.rest;
    let pull = d.target.as_dvec3() - start;
    assert!(
        pull.length() > 0.01,
        "the target moved with the cursor: {pull}"
    );
    for _ in 0..8 {
        s.step_once().unwrap();
    }
    s.sim.sync().unwrap();
    let moved = DVec3::from_array(s.sim.displacement(start.to_array()).unwrap());
    let along = moved.dot(pull.normalize());
    assert!(along > 0.1 * pull.length(), "moved {moved} toward {pull}");
    assert!(
        along > 2.0 * (moved - along * pull.normalize()).length(),
        "mostly along the pull: {moved}"
    );
    // Letting go removes the force.
    c.handle(Input::Release(Button::Left), &mut s).unwrap();
    assert!(s.drag.is_none() && c.gesture.is_none());
    (moved, pull)
}

#[test]
fn orbit_off_the_body_and_a_drag_pulls_the_picked_point_toward_the_cursor() {
    orbit_then_drag(&bar(), &Exec::Cpu);
}

/// Hexfem takes the drag through `f_ext` (the `[[load]]` path): the same
/// gesture pulls the fine hexfem bar, and the GPU run follows the CPU run
/// within 1e-3 of the motion (the drag force feeds back through the held
/// point's position, so a GPU that ignored it would not move at all).
#[test]
fn a_drag_pulls_the_hexfem_bar_the_same_on_cpu_and_gpu() {
    let (cpu, _) = orbit_then_drag(&hex_bar(), &Exec::Cpu);
    let Some(g) = common::gpu() else { return };
    let (gpu, _) = orbit_then_drag(&hex_bar(), &Exec::Gpu(g.gpu.clone()));
    let gap = (gpu - cpu).length() / cpu.length();
    eprintln!("hexfem drag: cpu {cpu}, gpu {gpu}, gap {gap:.2e} of the motion");
    assert!(gap < 1e-3, "GPU {gpu} against CPU {cpu}: {gap:.2e}");
}

#[test]
fn the_embed_frame_loop_reads_no_vertices_back() {
    let Some(_g) = common::gpu() else { return };
    let dir = std::env::temp_dir().join("voxframe-view-embed");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bar.toml");
    std::fs::write(&path, BAR).unwrap();
    let desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
    let inst = wgpu::Instance::new(desc);
    let (gpu, _, mut s) = embed::open(&inst, None, path.to_str().unwrap()).unwrap();
    let t = voxframe::render::target::Offscreen::new(&gpu, 64, 64).unwrap();
    let p = embed::Painter::new(&gpu, COLOR_FORMAT, &s, 1.0);
    let vertex_bytes = 16 * s.rest.positions.len() as u64;
    let frames = 4;
    let before = counters::snapshot();
    for _ in 0..frames {
        embed::frame(&gpu, &mut s, &p, &t.color, &t.depth).unwrap();
    }
    let c = counters::snapshot().since(&before);
    assert!(
        c.bytes_read / frames < vertex_bytes,
        "{} bytes read a frame, the vertices are {vertex_bytes}",
        c.bytes_read / frames
    );
    // The frame drew something: not all background.
    let rgb = t.read_rgb(&gpu).unwrap();
    assert!(rgb.chunks(3).any(|p| p != [255, 255, 255]));
}

/// A 0.22 × 0.06 × 0.06 m bar (ν = 0) clamped at x = 0 and pulled by 3.6 N on
/// its far face, solved statically: uniaxial stress F / A = 1 kPa.
fn tension_bar(model: &str) -> Scene {
    let text = format!(
        r#"
name = "tension"
[volume]
shape = "box"
size = [0.22, 0.06, 0.06]
voxel = 0.02
[material]
young = 1e6
poisson = 0.0
density = 1000.0
[model]
{model}
[solver]
mode = "static"
gravity = [0.0, 0.0, 0.0]
[[fixed]]
box = [[-0.001, -1.0, -1.0], [0.001, 1.0, 1.0]]
[[load]]
box = [[0.219, -1.0, -1.0], [0.221, 1.0, 1.0]]
force = [3.6, 0.0, 0.0]
"#
    );
    Scene::from_str(&text, "<tension bar>").unwrap()
}

/// "Colour by stress" reads the analytic uniaxial stress on the bar's middle
/// third, on fine hexfem and on level-1 cells (both exact on this linear
/// field). Frames are left out: their held clamp frame cannot stretch, so a
/// few frames do not carry a uniform stretch (4 frames: 0.79–1.18 kPa on the
/// middle third), and the picture shows their field as it is.
#[test]
fn the_stress_picture_of_a_bar_in_tension_is_f_over_a() {
    let models = [
        ("hexfem L0", "kind = \"hexfem\"", 0.02),
        ("hexfem L1", "kind = \"hexfem\"\nlevels = 1", 0.02),
    ];
    for (name, model, tol) in models {
        let mut s = Session::open(&tension_bar(model), &Exec::Cpu).unwrap();
        s.step_once().unwrap();
        let vm = s.sync_stress().unwrap();
        let mid: Vec<f32> = s
            .rest
            .positions
            .iter()
            .zip(&vm)
            .filter(|(p, _)| (0.075..0.145).contains(&p[0]))
            .map(|(_, &v)| v)
            .collect();
        let (lo, hi) = mid
            .iter()
            .fold((f32::INFINITY, 0f32), |(a, b), &v| (a.min(v), b.max(v)));
        eprintln!(
            "{name}: {} middle vertices, von Mises {lo:.1}..{hi:.1} Pa (F/A = 1000)",
            mid.len()
        );
        assert!(!mid.is_empty());
        assert!(
            (lo - 1000.0).abs() < tol * 1000.0 && (hi - 1000.0).abs() < tol * 1000.0,
            "{name}: {lo}..{hi} Pa against 1000 Pa"
        );
    }
}
