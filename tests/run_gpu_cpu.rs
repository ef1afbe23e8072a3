//! Whole runs through `app::run`, GPU against CPU, for every model in dynamic
//! and static mode. A per-kernel test cannot catch a state bug: the hexfem
//! energy query once wrote `(u, 0)` into the GPU state, so every GPU dynamic run
//! restarted from rest after each step while each kernel still matched its twin.

mod common;

use voxframe::app::{run, RunOptions};
use voxframe::gpu::Exec;
use voxframe::report::Report;
use voxframe::scene::Scene;

/// A 0.2 m cantilever, 10 × 3 × 3 voxels of 2 cm, clamped at x = 0, under gravity.
fn beam(model: &str, mode: &str) -> Scene {
    beam_sized(model, mode, [0.2, 0.06, 0.06], 0.02)
}

/// [`beam`] with another section (`size[1] × size[2]`, probes on its axis)
/// and voxel size.
fn beam_sized(model: &str, mode: &str, size: [f64; 3], voxel: f64) -> Scene {
    let (y, z) = (0.5 * size[1], 0.5 * size[2]);
    let text = format!(
        r#"
name = "beam"
[volume]
shape = "box"
size = [{}, {}, {}]
voxel = {voxel}
[material]
young = 2e5
poisson = 0.3
density = 1000.0
[model]
{model}
[solver]
mode = "{mode}"
dt = 0.01
steps = 50
gravity = [0.0, -9.81, 0.0]
rayleigh_mass = 0.05
rayleigh_stiffness = 0.0
[[fixed]]
box = [[-0.01, -0.01, -0.01], [0.02, 0.07, 0.07]]
[[probe]]
name = "tip"
point = [0.19, {y}, {z}]
[[probe]]
name = "mid"
point = [0.11, {y}, {z}]
"#,
        size[0], size[1], size[2]
    );
    Scene::from_str(&text, "<beam>").unwrap()
}

fn trajectory(r: &Report, probe: &str) -> Vec<[f64; 3]> {
    serde_json::from_value(r.extra["probe_trajectory"][probe].clone()).unwrap()
}

/// Runs `scene` on both paths; returns the largest probe difference over the
/// trajectory relative to the motion's scale (largest displacement seen).
fn compare(scene: &Scene, tag: &str) -> f64 {
    let Some(gpu) = common::gpu() else {
        return 0.0;
    };
    let base = std::env::temp_dir().join(format!("voxframe-run-gpu-cpu-{tag}"));
    let opts = RunOptions::default();
    let rc = run(scene, &base.join("cpu"), &Exec::Cpu, &opts).unwrap();
    let rg = run(scene, &base.join("gpu"), &Exec::Gpu(gpu.gpu.clone()), &opts).unwrap();
    let (mut diff, mut scale) = (0.0f64, 0.0f64);
    for probe in ["tip", "mid"] {
        let (tc, tg) = (trajectory(&rc, probe), trajectory(&rg, probe));
        assert_eq!(tc.len(), tg.len());
        for (c, g) in tc.iter().zip(&tg) {
            for a in 0..3 {
                scale = scale.max(c[a].abs());
                diff = diff.max((c[a] - g[a]).abs());
            }
        }
    }
    assert!(scale > 1e-4, "{tag}: nothing moved (scale {scale:.2e} m)");
    let e = diff / scale;
    eprintln!(
        "{tag}: {} steps, motion scale {scale:.3e} m, max probe diff {diff:.3e} m ({e:.2e}); energy cpu {:.4e} gpu {:.4e}",
        rc.energy.len(),
        rc.energy.last().unwrap(),
        rg.energy.last().unwrap()
    );
    e
}

/// A dynamic run must oscillate: the tip passes its static deflection and comes
/// back (a run that loses its velocity every step only creeps down).
fn assert_oscillates(scene: &Scene, tag: &str) {
    let r = run(
        scene,
        &std::env::temp_dir().join(format!("voxframe-run-osc-{tag}")),
        &Exec::Cpu,
        &RunOptions::default(),
    )
    .unwrap();
    let y: Vec<f64> = trajectory(&r, "tip").iter().map(|d| d[1]).collect();
    let min = y.iter().cloned().fold(f64::INFINITY, f64::min);
    let rebound = y
        .iter()
        .skip_while(|&&v| v > min)
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        rebound - min > 0.2 * min.abs(),
        "{tag}: no rebound ({min:.3e} -> {rebound:.3e})"
    );
}

// Tolerance: the GPU solves in f32 (CG floor 1e-5 relative), the CPU in f64;
// over 50 steps the trajectories agree to ~1e-5–1e-4 of the motion. 1e-3 is
// the issue's bound and far below the 100 % a lost velocity causes.
const TOL: f64 = 1e-3;

#[test]
fn hexfem_dynamic_level0_matches() {
    let s = beam(r#"kind = "hexfem""#, "dynamic");
    assert_oscillates(&s, "hex0");
    let e = compare(&s, "hex0-dyn");
    assert!(e < TOL, "hexfem level 0 dynamic: {e:.2e}");
}

#[test]
fn hexfem_dynamic_level1_matches() {
    let s = beam(
        "kind = \"hexfem\"\nlevels = 1\nstrain = \"corotational\"",
        "dynamic",
    );
    let e = compare(&s, "hex1-dyn");
    assert!(e < TOL, "hexfem level 1 dynamic: {e:.2e}");
}

#[test]
fn hexfem_static_matches() {
    let s = beam(r#"kind = "hexfem""#, "static");
    let e = compare(&s, "hex0-static");
    assert!(e < TOL, "hexfem static: {e:.2e}");
}

#[test]
fn frames_dynamic_matches() {
    let s = beam(
        "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"\nintegration_points = 24\nstrain = \"corotational\"",
        "dynamic",
    );
    assert_oscillates(&s, "frames");
    let e = compare(&s, "frames-dyn");
    assert!(e < TOL, "frames dynamic: {e:.2e}");
}

#[test]
fn frames_static_matches() {
    let s = beam(
        "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"\nintegration_points = 24\nstrain = \"corotational\"",
        "static",
    );
    let e = compare(&s, "frames-static");
    assert!(e < TOL, "frames static: {e:.2e}");
}

/// A flat bar (20 × 4 × 2 voxels of 1 cm) has an axis: its frames sit on the line
/// and its voxels take the line's weights over each section
/// (`sampling::axis`, `shape::axial`, run on the host for both paths). The
/// scene defaults otherwise.
#[test]
fn frames_flat_bar_dynamic_matches() {
    let s = beam_sized(
        "kind = \"frames\"\nframes = 4",
        "dynamic",
        [0.2, 0.04, 0.02],
        0.01,
    );
    assert_oscillates(&s, "frames-flat");
    let r = run(
        &s,
        &std::env::temp_dir().join("voxframe-run-flat-axis"),
        &Exec::Cpu,
        &RunOptions::default(),
    )
    .unwrap();
    // Each of the 20 sections takes the weights of one of its 8 voxels.
    assert_eq!(
        r.extra["model"]["axial_voxels"], 140,
        "{}",
        r.extra["model"]
    );
    let e = compare(&s, "frames-flat-dyn");
    assert!(e < TOL, "frames flat bar dynamic: {e:.2e}");
}

/// The frame defaults (per-voxel integration, corotational Hooke, enhanced
/// strain) on both paths: the GPU runs the same condensed model as the CPU.
#[test]
fn frames_enhanced_dynamic_matches() {
    let s = beam(
        "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"\nenhanced_strain = true",
        "dynamic",
    );
    assert_eq!(
        s.model.integration_points,
        voxframe::scene::IntegrationPoints::Voxels
    );
    assert!(s.model.enhanced_or_default());
    let e = compare(&s, "frames-eas-dyn");
    assert!(e < TOL, "frames enhanced dynamic: {e:.2e}");
    // The bound means something: without the enhancement the run moves
    // differently by far more than TOL (a GPU path that ignored it would fail).
    let mut plain = s.clone();
    plain.model.enhanced_strain = Some(false);
    let dir = std::env::temp_dir().join("voxframe-run-eas-effect");
    let opts = RunOptions::default();
    let (a, b) = (
        run(&s, &dir.join("on"), &Exec::Cpu, &opts).unwrap(),
        run(&plain, &dir.join("off"), &Exec::Cpu, &opts).unwrap(),
    );
    let (ta, tb) = (trajectory(&a, "tip"), trajectory(&b, "tip"));
    let scale = ta.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = ta
        .iter()
        .zip(&tb)
        .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
        .fold(0.0f64, f64::max);
    eprintln!(
        "enhancement's effect on the tip: {:.2e} of the motion",
        diff / scale
    );
    assert!(
        diff > 10.0 * TOL * scale,
        "the enhancement changed little: {diff:.2e} m"
    );
}

/// A fixed CG budget is a valid setting (SOFA's benchmarks run exactly 25 CG
/// iterations per step): `cg_tolerance = 0` with `cg_iterations = N` runs N
/// iterations per step on both paths, and a step that stops at its budget is a
/// warning in report.json, never a failed run.
#[test]
fn fixed_cg_budget_runs_exactly_n_iterations() {
    let text = |model: &str| {
        let s = beam(model, "dynamic");
        let mut s = s;
        s.solver.steps = 5;
        s.solver.cg_iterations = 7;
        s.solver.cg_tolerance = 0.0;
        // One linear solve per step, as SOFA's benchmark (hexfem defaults to
        // up to 4 Newton iterations, each with its own budget).
        s.solver.step_newton_iterations = 1;
        s
    };
    let hex = text(r#"kind = "hexfem""#);
    let frames = text("kind = \"frames\"\nframes = 4\nframe_type = \"affine\"\nintegration_points = 24\nstrain = \"corotational\"");
    let gpu = common::gpu();
    let mut execs = vec![("cpu", Exec::Cpu)];
    if let Some(g) = &gpu {
        execs.push(("gpu", Exec::Gpu(g.gpu.clone())));
    }
    for (tag, scene) in [("hex", &hex), ("frames", &frames)] {
        for (b, exec) in &execs {
            let dir = std::env::temp_dir().join(format!("voxframe-budget-{tag}-{b}"));
            let r = run(scene, &dir, exec, &RunOptions::default()).unwrap();
            let cg: Vec<usize> =
                serde_json::from_value(r.extra["solver"]["cg_iterations"].clone()).unwrap();
            eprintln!("{tag} on {b}: cg iterations per step {cg:?}");
            assert_eq!(cg.len(), 5);
            assert!(cg.iter().all(|&n| n == 7), "{tag} on {b}: {cg:?}");
            let w = r.extra["solver"]["warnings"].as_array().unwrap();
            assert_eq!(w.len(), 1, "{tag} on {b}: {w:?}");
            assert!(w[0].as_str().unwrap().contains("CG budget"));
        }
    }
}

/// report.json counts what the GPU path costs per step; the CPU path records no
/// GPU work at all, and a GPU step dispatches kernels and reads back the state.
#[test]
fn report_counts_gpu_work_per_step() {
    let s = beam(r#"kind = "hexfem""#, "dynamic");
    let mut s = s;
    s.solver.steps = 4;
    let dir = std::env::temp_dir().join("voxframe-counters");
    let rc = run(&s, &dir.join("cpu"), &Exec::Cpu, &RunOptions::default()).unwrap();
    let g = &rc.extra["gpu"];
    assert_eq!(g["dispatches_per_step"].as_f64(), Some(0.0), "{g}");
    assert_eq!(g["readbacks_per_step"].as_f64(), Some(0.0), "{g}");
    assert!(rc.extra["memory"]["peak_resident_bytes"].as_u64().unwrap() > 1 << 20);
    let Some(gpu) = common::gpu() else { return };
    let rg = run(
        &s,
        &dir.join("gpu"),
        &Exec::Gpu(gpu.gpu.clone()),
        &RunOptions::default(),
    )
    .unwrap();
    let g = &rg.extra["gpu"];
    eprintln!("hexfem gpu counters: {g}");
    assert!(g["dispatches_per_step"].as_f64().unwrap() >= 3.0, "{g}");
    // At least the state readback the run loop asks for each step.
    assert!(g["readbacks_per_step"].as_f64().unwrap() >= 1.0, "{g}");
    assert!(g["bytes_read_per_step"].as_f64().unwrap() > 0.0, "{g}");
    assert!(g["buffer_bytes_allocated"].as_u64().unwrap() > 0, "{g}");
}

/// A step that fails mid-run ends it with one line and a partial report, and
/// leaves the report.json of an earlier run as it was. A lost GPU device is such
/// a failure (forced here with `Device::destroy`), never a hang; so is a static
/// solve that cannot converge.
#[test]
fn a_failed_step_writes_a_partial_report() {
    let dir = std::env::temp_dir().join("voxframe-partial");
    let _ = std::fs::remove_dir_all(&dir);
    let ok = beam(r#"kind = "hexfem""#, "static");
    run(&ok, &dir, &Exec::Cpu, &RunOptions::default()).unwrap();
    let before = std::fs::read(dir.join("report.json")).unwrap();
    let mut bad = ok.clone();
    bad.solver.newton_iterations = 1;
    bad.solver.residual_tolerance = 1e-15;
    let e = run(&bad, &dir, &Exec::Cpu, &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(!e.contains('\n') && e.contains("partial report"), "{e}");
    let partial: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("report.partial.json")).unwrap()).unwrap();
    assert_eq!(partial["steps_completed"], 0);
    assert!(
        partial["error"].as_str().unwrap().contains("Newton"),
        "{partial}"
    );
    assert_eq!(std::fs::read(dir.join("report.json")).unwrap(), before);

    let Some(gpu) = common::gpu() else { return };
    // A device of our own to destroy (not the shared test device).
    let lost = std::sync::Arc::new(voxframe::gpu::Gpu::new().unwrap());
    drop(gpu);
    let scene = beam(r#"kind = "hexfem""#, "dynamic");
    let exec = Exec::Gpu(lost.clone());
    let mut p = voxframe::app::init(&scene, &exec).unwrap();
    let rest = p.surface.visual.positions.clone();
    let mut sim = voxframe::app::build_model(&scene, &exec, &mut p, &rest).unwrap();
    sim.step(scene.solver.mode).unwrap();
    lost.device.destroy();
    let r = sim.step(scene.solver.mode).and_then(|_| sim.sync());
    let e = r
        .err()
        .expect("a step on a destroyed device fails")
        .to_string();
    assert!(!e.contains('\n'), "{e}");
}

/// A scene whose GPU buffers exceed what the adapter binds is refused with one
/// line before any step runs (here: a device that binds at most 4 KiB).
#[test]
fn buffers_past_the_adapters_limits_are_one_line() {
    let Some(gpu) = common::gpu() else { return };
    let small = common::limited(&gpu, 4096);
    let scene = beam(r#"kind = "hexfem""#, "dynamic");
    let dir = std::env::temp_dir().join("voxframe-limits");
    let e = run(&scene, &dir, &Exec::Gpu(small), &RunOptions::default())
        .unwrap_err()
        .to_string();
    eprintln!("{e}");
    assert!(e.starts_with("gpu: ") && !e.contains('\n'), "{e}");
}

/// A device lost in the middle of `app::run` (destroyed from another thread
/// while the run steps) ends the run with one line and a partial report.
#[test]
fn device_lost_mid_run_is_one_line_and_a_partial_report() {
    let Some(gpu) = common::gpu() else { return };
    let lost = std::sync::Arc::new(voxframe::gpu::Gpu::new().unwrap());
    drop(gpu);
    let mut scene = beam(r#"kind = "hexfem""#, "dynamic");
    scene.solver.steps = 1_000_000;
    scene.solver.every = 1;
    let dir = std::env::temp_dir().join("voxframe-lost-mid-run");
    let _ = std::fs::remove_dir_all(&dir);
    let killer = {
        let (g, d) = (lost.clone(), dir.clone());
        std::thread::spawn(move || {
            let t = std::time::Instant::now();
            while !d.join("surface_00003.obj").exists() && t.elapsed().as_secs() < 120 {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            g.device.destroy();
        })
    };
    let r = run(
        &scene,
        &dir,
        &Exec::Gpu(lost.clone()),
        &RunOptions::default(),
    );
    killer.join().unwrap();
    let e = r
        .err()
        .expect("the run fails once the device is gone")
        .to_string();
    eprintln!("{e}");
    assert!(e.starts_with("gpu: ") && !e.contains('\n'), "{e}");
    let partial: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("report.partial.json")).unwrap()).unwrap();
    assert!(
        partial["steps_completed"].as_u64().unwrap() >= 3,
        "{partial}"
    );
}
