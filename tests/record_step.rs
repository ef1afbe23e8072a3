//! Steps recorded into the application's command encoder
//! (`Simulation::encode_step`, issue #17 item 1): with a fixed CG budget the
//! whole step goes into the caller's encoder with no readback, and the state
//! it reaches is the one `step` reaches, for hexfem and for frames (with and
//! without extra Newton iterations). What cannot be recorded is refused in
//! one line.

mod common;

use voxframe::gpu::{counters, Exec};
use voxframe::scene::{Scene, SolverMode};
use voxframe::view::session::Session;

/// A 10×3×3-voxel cantilever under gravity, fixed CG budget of 9 iterations.
fn beam(model: &str, newton: u32, tolerance: &str) -> Scene {
    Scene::from_str(&beam_text(model, newton, tolerance), "<recorded>").unwrap()
}

fn beam_text(model: &str, newton: u32, tolerance: &str) -> String {
    format!(
        r#"
name = "recorded"
[volume]
shape = "box"
size = [0.2, 0.06, 0.06]
voxel = 0.02
[material]
young = 2e5
poisson = 0.3
density = 1000.0
[model]
{model}
[solver]
dt = 0.01
gravity = [0.0, -9.81, 0.0]
rayleigh_mass = 0.05
cg_iterations = 9
cg_tolerance = {tolerance}
step_newton_iterations = {newton}
[[fixed]]
box = [[-0.01, -0.01, -0.01], [0.02, 0.07, 0.07]]
"#
    )
}

const HEX: &str = r#"kind = "hexfem""#;
const FRAMES: &str =
    "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"\nintegration_points = 24\nstrain = \"corotational\"";

const PROBES: [[f64; 3]; 2] = [[0.19, 0.03, 0.03], [0.11, 0.03, 0.03]];

fn displacements(s: &mut Session) -> Vec<[f64; 3]> {
    s.sim.sync().unwrap();
    PROBES
        .iter()
        .map(|&p| s.sim.displacement(p).unwrap())
        .collect()
}

#[test]
fn recorded_steps_reach_the_submitted_state_without_readbacks() {
    let Some(g) = common::gpu() else { return };
    let exec = Exec::Gpu(g.gpu.clone());
    for (tag, model, newton) in [
        ("hexfem", HEX, 1),
        ("frames", FRAMES, 1),
        ("frames newton 3", FRAMES, 3),
    ] {
        let scene = beam(model, newton, "0");
        let mut a = Session::open(&scene, &exec).unwrap();
        let mut b = Session::open(&scene, &exec).unwrap();
        for _ in 0..6 {
            a.sim.step(SolverMode::Dynamic).unwrap();
        }
        let before = counters::snapshot();
        let mut enc = g.gpu.device.create_command_encoder(&Default::default());
        for _ in 0..6 {
            b.sim.encode_step(&mut enc).unwrap();
        }
        let spent = counters::snapshot().since(&before);
        g.gpu.queue.submit([enc.finish()]);
        assert_eq!(spent.readbacks, 0, "{tag}: a recorded step read back");
        assert!(spent.dispatches > 6, "{tag}: nothing recorded");
        let (ua, ub) = (displacements(&mut a), displacements(&mut b));
        let scale = ua.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = ua
            .iter()
            .flatten()
            .zip(ub.iter().flatten())
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        eprintln!(
            "{tag}: tip {:?} submitted, {:?} recorded; diff {diff:.2e} of {scale:.2e}",
            ua[0], ub[0]
        );
        assert!(scale > 1e-5, "{tag}: the beam did not move ({scale:.2e} m)");
        assert!(
            diff <= 1e-6 * scale,
            "{tag}: recorded steps differ by {diff:.2e} m of {scale:.2e}"
        );
    }
}

#[test]
fn what_cannot_be_recorded_is_refused_in_one_line() {
    let Some(g) = common::gpu() else { return };
    let gpu = Exec::Gpu(g.gpu.clone());
    let cases = [
        (beam(FRAMES, 1, "1e-6"), &gpu, "fixed CG budget"),
        (beam(HEX, 1, "1e-6"), &gpu, "fixed CG budget"),
        (beam(HEX, 2, "0"), &gpu, "one linearisation"),
        (beam(HEX, 1, "0"), &Exec::Cpu, "CPU"),
        (beam(FRAMES, 1, "0"), &Exec::Cpu, "CPU"),
    ];
    for (scene, exec, says) in cases {
        let mut s = Session::open(&scene, exec).unwrap();
        let mut enc = g.gpu.device.create_command_encoder(&Default::default());
        let e = s.sim.encode_step(&mut enc).unwrap_err().to_string();
        assert!(e.contains(says) && !e.contains('\n'), "{e}");
    }
}

/// `cg_tolerance = 0` is a valid scene value (the fixed budget).
#[test]
fn a_scene_may_ask_for_a_fixed_cg_budget() {
    assert_eq!(beam(HEX, 1, "0").solver.cg_tolerance, 0.0);
    let e = Scene::from_str(&beam_text(HEX, 1, "-1"), "<bad>").unwrap_err();
    assert!(e.to_string().contains("cg_tolerance"), "{e}");
}
