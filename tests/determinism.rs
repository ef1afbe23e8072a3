//! The same scene run twice gives the same results: on the CPU path, report.json
//! byte for byte once timings are removed, and the surfaces byte for byte; on
//! one GPU adapter, identical probes.

mod common;

use serde_json::Value;
use voxframe::app::{run, RunOptions};
use voxframe::gpu::Exec;
use voxframe::scene::Scene;

fn scene(model: &str) -> Scene {
    let text = format!(
        r#"
name = "det"
[volume]
shape = "box"
size = [0.14, 0.06, 0.04]
voxel = 0.02
[material]
young = 1e5
poisson = 0.35
density = 1000.0
[[material.region]]
box = [[0.06, 0.0, 0.0], [0.08, 0.06, 0.04]]
young = 1e8
[model]
{model}
[solver]
mode = "dynamic"
dt = 0.01
steps = 12
gravity = [0.0, -9.81, 0.0]
rayleigh_mass = 0.1
every = 4
[[fixed]]
box = [[-0.01, -0.01, -0.01], [0.02, 0.07, 0.05]]
[[probe]]
name = "tip"
point = [0.13, 0.03, 0.02]
"#
    );
    Scene::from_str(&text, "<det>").unwrap()
}

/// Drops wall-clock fields (any key naming a time) and the process's memory
/// peak (it grows with whatever the process ran before) so the rest can be
/// compared.
fn strip_times(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|k, _| {
                !(k.contains("timing")
                    || k.contains("seconds")
                    || k.ends_with("_ms")
                    || k == "memory")
            });
            m.values_mut().for_each(strip_times);
        }
        Value::Array(a) => a.iter_mut().for_each(strip_times),
        _ => {}
    }
}

fn read(dir: &std::path::Path, f: &str) -> Vec<u8> {
    std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
}

fn cpu_twice(model: &str, tag: &str) {
    let base = std::env::temp_dir().join(format!("voxframe-det-{tag}"));
    let s = scene(model);
    let (a, b) = (base.join("a"), base.join("b"));
    for d in [&a, &b] {
        run(&s, d, &Exec::Cpu, &RunOptions::default()).unwrap();
    }
    let mut ra: Value = serde_json::from_slice(&read(&a, "report.json")).unwrap();
    let mut rb: Value = serde_json::from_slice(&read(&b, "report.json")).unwrap();
    strip_times(&mut ra);
    strip_times(&mut rb);
    assert_eq!(
        serde_json::to_string(&ra).unwrap(),
        serde_json::to_string(&rb).unwrap(),
        "{tag}: report.json differs between two CPU runs"
    );
    for f in [
        "surface_rest.obj",
        "surface_final.obj",
        "surface_final.ply",
        "surface_00004.obj",
        "surface_00008.obj",
    ] {
        assert!(read(&a, f) == read(&b, f), "{tag}: {f} differs");
    }
}

#[test]
fn cpu_frames_runs_are_identical() {
    cpu_twice(
        "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"\nintegration_points = 20",
        "frames",
    );
}

#[test]
fn cpu_hexfem_runs_are_identical() {
    cpu_twice("kind = \"hexfem\"", "hexfem");
}

#[test]
fn gpu_runs_give_identical_probes() {
    let Some(gpu) = common::gpu() else { return };
    let base = std::env::temp_dir().join("voxframe-det-gpu");
    for (tag, model) in [
        (
            "frames",
            "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"\nintegration_points = 20",
        ),
        ("hexfem", "kind = \"hexfem\""),
    ] {
        let s = scene(model);
        let exec = Exec::Gpu(gpu.gpu.clone());
        let ra = run(&s, &base.join(tag).join("a"), &exec, &RunOptions::default()).unwrap();
        let rb = run(&s, &base.join(tag).join("b"), &exec, &RunOptions::default()).unwrap();
        assert_eq!(
            ra.extra["probe_trajectory"], rb.extra["probe_trajectory"],
            "{tag}: GPU probe trajectories differ between two runs"
        );
        assert_eq!(ra.energy, rb.energy, "{tag}: GPU energies differ");
    }
}
