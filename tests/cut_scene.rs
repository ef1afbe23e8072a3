//! `[[tool]]` through `voxframe run`'s loop: a clamped bar cut in two by a
//! keyframed blade (report.json's `cut` object and `counts.voxels_final`), the
//! same path with a pusher (never cuts), and one-line errors for bad tools.

use voxframe::app::{run, RunOptions};
use voxframe::gpu::Exec;
use voxframe::scene::Scene;

/// The bar of cut_bar.rs (20 × 4 × 4 voxels of 1 cm, clamped at x = 0) and a
/// 1.4 cm blade through mid-span (column centres at x = 0.105) descending at
/// 0.4 m/s from 6 mm above the bar.
fn scene(model: &str, tool: &str) -> String {
    format!(
        r#"
name = "cut_scene"
[volume]
shape = "box"
size = [0.2, 0.04, 0.04]
voxel = 0.01
[material]
young = 1e6
poisson = 0.3
density = 1000.0
[model]
{model}
[solver]
mode = "dynamic"
dt = 0.01
steps = 20
gravity = [0.0, -9.81, 0.0]
rayleigh_mass = 0.5
[collision]
stiffness = 1e12
[[fixed]]
box = [[-1.0, -1.0, -1.0], [0.005, 1.0, 1.0]]
[[probe]]
name = "tip"
point = [0.195, 0.02, 0.02]
[[tool]]
{tool}
shape = "box"
box = [[0.098, 0.046, -0.02], [0.112, 0.146, 0.06]]
[[tool.key]]
time = 0.0
[[tool.key]]
time = 0.2
translate = [0.0, -0.08, 0.0]
"#
    )
}

fn run_scene(text: &str, tag: &str) -> serde_json::Value {
    let sc = Scene::from_str(text, "cut_scene.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("voxframe-cut-scene-{tag}"));
    let opts = RunOptions {
        every: Some(5),
        ..Default::default()
    };
    run(&sc, &dir, &Exec::Cpu, &opts).unwrap();
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    // Surfaces keep being written every N steps through the cut.
    assert!(dir.join("surface_00015.obj").is_file());
    r
}

#[test]
fn a_blade_tool_cuts_the_bar_and_a_pusher_does_not() {
    let hex = "kind = \"hexfem\"\nlevels = 1";
    let r = run_scene(&scene(hex, "kind = \"blade\"\nthreshold = 0.0"), "blade");
    let c = &r["cut"];
    eprintln!("cut: {}", serde_json::to_string(&c["events"]).unwrap());
    assert_eq!(c["removed_voxels"], 16);
    assert_eq!(c["components"], 2);
    let (m0, mr, mf) = (
        c["mass_initial"].as_f64().unwrap(),
        c["mass_removed"].as_f64().unwrap(),
        c["mass_final"].as_f64().unwrap(),
    );
    assert!(((m0 - mf - mr) / m0).abs() < 1e-9);
    assert_eq!(r["counts"]["voxels"], 320);
    assert_eq!(r["counts"]["voxels_final"], 304);
    let events = c["events"].as_array().unwrap();
    assert!(!events.is_empty());
    let total: u64 = events
        .iter()
        .map(|e| e["removed"].as_u64().unwrap() + e["debris"].as_u64().unwrap())
        .sum();
    assert_eq!(total, 16);
    assert!(r["energy"]
        .as_array()
        .unwrap()
        .iter()
        .all(|e| e.as_f64().unwrap().is_finite()));

    let r = run_scene(&scene(hex, "kind = \"pusher\""), "pusher");
    assert_eq!(r["cut"]["removed_voxels"], 0);
    assert_eq!(r["counts"]["voxels_final"], 320);
    let pmax = r["cut"]["pressure"][0]
        .as_array()
        .unwrap()
        .iter()
        .fold(0.0f64, |a, p| a.max(p.as_f64().unwrap()));
    assert!(pmax > 0.0, "the pusher met the bar");
}

#[test]
fn bad_tools_give_one_line_errors() {
    let hex = "kind = \"hexfem\"";
    for (tool, key) in [
        ("kind = \"blade\"", "tool[0].threshold"),
        ("kind = \"pusher\"\nthreshold = 1.0", "tool[0].threshold"),
        ("kind = \"blade\"\nthreshold = -1.0", "tool[0].threshold"),
        ("kind = \"saw\"", "tool[0]"),
    ] {
        let e = Scene::from_str(&scene(hex, tool), "t.toml")
            .unwrap_err()
            .to_string();
        eprintln!("{e}");
        assert!(e.contains(key) && !e.contains('\n'), "{e}");
    }
}
