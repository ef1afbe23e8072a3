//! `[[tool]]` through `voxframe run`'s loop: a clamped bar cut in two by a
//! keyframed blade (report.json's `cut` object and `counts.voxels_final`), the
//! same path with a pusher (never cuts), and one-line errors for bad tools.

mod common;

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

/// [`scene`] with the contact response on: the tool pushes before it cuts.
fn scene_pushing(model: &str, tool: &str) -> String {
    // 30 steps: the blade holds at its last key (0.2 s) while a high
    // threshold finishes the cut.
    scene(model, tool)
        .replace("[collision]\n", "[collision]\nenabled = true\n")
        .replace("steps = 20", "steps = 30")
}

fn max_of(v: &serde_json::Value) -> f64 {
    v.as_array()
        .unwrap()
        .iter()
        .fold(0.0f64, |a, p| a.max(p.as_f64().unwrap()))
}

/// The tip probe's final vertical displacement.
fn tip_y(r: &serde_json::Value) -> f64 {
    r["probes"][0]["displacement"][1].as_f64().unwrap()
}

fn run_scene(text: &str, tag: &str) -> serde_json::Value {
    run_scene_on(text, tag, &Exec::Cpu)
}

fn run_scene_on(text: &str, tag: &str, exec: &Exec) -> serde_json::Value {
    let sc = Scene::from_str(text, "cut_scene.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("voxframe-cut-scene-{tag}"));
    let opts = RunOptions {
        every: Some(5),
        ..Default::default()
    };
    run(&sc, &dir, exec, &opts).unwrap();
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

/// With `[collision] enabled` a blade pushes before it cuts: above its
/// threshold it only pushes (the bar is pressed down, nothing removed); at a
/// reachable threshold it cuts, later than at 0, and the contact bodies follow
/// the cut (two components, two bodies), with hexfem and with frames.
#[test]
fn a_blade_pushes_before_it_cuts_and_the_bodies_follow() {
    let hex = "kind = \"hexfem\"\nlevels = 1";
    let pusher = scene_pushing(hex, "kind = \"pusher\"");
    let free = run_scene(pusher.split("[[tool]]").next().unwrap(), "free");
    let never = run_scene(
        &scene_pushing(hex, "kind = \"blade\"\nthreshold = 1e15"),
        "never",
    );
    let low = run_scene(
        &scene_pushing(hex, "kind = \"blade\"\nthreshold = 0.0"),
        "low",
    );
    let mid = run_scene(
        &scene_pushing(hex, "kind = \"blade\"\nthreshold = 1e5"),
        "mid",
    );
    let first = |r: &serde_json::Value| {
        r["cut"]["events"]
            .as_array()
            .unwrap()
            .first()
            .map(|e| e["step"].as_u64().unwrap())
    };
    eprintln!(
        "tip y: free {:.4e}, pushed {:.4e}; contact volume max {:.3e} m3; first cut at 0 Pa {:?}, 1e5 Pa {:?}; bodies {} / {}",
        tip_y(&free), tip_y(&never), max_of(&never["collision"]["volume"]), first(&low), first(&mid),
        low["collision"]["bodies"], never["collision"]["bodies"]
    );
    eprintln!(
        "removed / components: low {} / {}, mid {} / {}; max pressure {:.3e} Pa",
        low["cut"]["removed_voxels"],
        low["cut"]["components"],
        mid["cut"]["removed_voxels"],
        mid["cut"]["components"],
        max_of(&never["cut"]["pressure"][0])
    );
    // Above the threshold: nothing removed, but the blade is in contact and
    // the bar is pushed down, well past its sag under gravity.
    assert_eq!(never["cut"]["removed_voxels"], 0);
    assert!(max_of(&never["collision"]["volume"]) > 0.0);
    assert!(max_of(&never["cut"]["pressure"][0]) > 0.0);
    assert!(
        tip_y(&never) < tip_y(&free) - 0.01,
        "the blade pushed the bar down"
    );
    // Reachable thresholds cut, the higher one later.
    let (a, b) = (
        first(&low).expect("threshold 0 cuts"),
        first(&mid).expect("1e5 Pa cuts"),
    );
    assert!(a < b, "a lower threshold cuts earlier: {a} vs {b}");
    for r in [&low, &mid] {
        assert_eq!(r["cut"]["components"], 2);
        assert_eq!(
            r["collision"]["bodies"], 2,
            "the contact bodies follow the cut"
        );
    }
    assert_eq!(never["collision"]["bodies"], 1);

    // The same push then cut with frames: the free part falls away.
    let frames = "kind = \"frames\"\nframes = 6\nframe_type = \"affine\"\nintegration_points = 24\nstrain = \"corotational\"";
    let f = run_scene(
        &scene_pushing(frames, "kind = \"blade\"\nthreshold = 0.0"),
        "frames-low",
    );
    eprintln!(
        "frames: removed {}, components {}, bodies {}, tip y {:.4e}",
        f["cut"]["removed_voxels"],
        f["cut"]["components"],
        f["collision"]["bodies"],
        tip_y(&f)
    );
    assert_eq!(f["cut"]["components"], 2);
    assert_eq!(f["collision"]["bodies"], 2);
    assert!(tip_y(&f) < 10.0 * tip_y(&free), "the cut part falls");
}

/// The push then cut on the GPU path (contact response and model on the
/// device, the removal rule on the host from the synced state): the same
/// events (steps and voxel counts) as the CPU, and the same motion to 1e-3
/// of the tip's fall.
#[test]
fn push_then_cut_on_the_gpu_follows_the_cpu() {
    let Some(g) = common::gpu() else { return };
    let text = scene_pushing(
        "kind = \"hexfem\"\nlevels = 1",
        "kind = \"blade\"\nthreshold = 0.0",
    );
    let cpu = run_scene(&text, "gpu-ref");
    let gpu = run_scene_on(&text, "gpu", &Exec::Gpu(g.gpu.clone()));
    eprintln!(
        "events cpu {} gpu {}; tip y cpu {:.6e} gpu {:.6e}",
        cpu["cut"]["events"],
        gpu["cut"]["events"],
        tip_y(&cpu),
        tip_y(&gpu)
    );
    assert!(!cpu["cut"]["events"].as_array().unwrap().is_empty());
    assert_eq!(cpu["cut"]["events"], gpu["cut"]["events"]);
    assert_eq!(gpu["collision"]["bodies"], 2);
    assert!((tip_y(&cpu) - tip_y(&gpu)).abs() < 1e-3 * tip_y(&cpu).abs());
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
