//! The penalty response inside the models' steps (issue 15, "Response" and
//! its dynamic tests): a soft box dropped onto a held one rests on it (and
//! falls through without collision), two free bodies meeting head-on keep
//! their total momentum, a keyframed plane and a `[[tool]]` push a body
//! along, and static mode refuses collision. Small voxel counts, CPU path
//! (the GPU path: `tests/collide_gpu_response.rs`).

mod common;

use voxframe::app::{
    self, contact::ContactStage, hexfem::HexSim, run, sim::Simulation, RunOptions,
};
use voxframe::gpu::Exec;
use voxframe::scene::{Scene, SolverMode};

use common::drop::drop_scene;

fn run_scene(text: &str, tag: &str) -> serde_json::Value {
    let sc = Scene::from_str(text, "collide_response.toml").unwrap();
    let dir = std::env::temp_dir().join(format!("voxframe-collide-response-{tag}"));
    run(&sc, &dir, &Exec::Cpu, &RunOptions::default()).unwrap();
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// The final world `y` of a probe.
fn probe_y(r: &serde_json::Value, name: &str) -> f64 {
    let p = r["probes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .unwrap();
    p["position"][1].as_f64().unwrap()
}

const HEX: &str = "kind = \"hexfem\"\nlevels = 0";

#[test]
fn a_dropped_box_rests_on_the_held_one_and_falls_through_without_collision() {
    let steps = 100;
    let on = run_scene(
        &drop_scene(HEX, "enabled = true\nresolution = 32\nrounds = 1", steps),
        "drop-on",
    );
    let off = run_scene(&drop_scene(HEX, "enabled = false", steps), "drop-off");
    let pen = |r: &serde_json::Value| probe_y(r, "lower") - probe_y(r, "upper");
    let (p_on, p_off) = (pen(&on), pen(&off));
    eprintln!("penetration: with collision {p_on:.3e} m, without {p_off:.3e} m");
    // Resting on it: at most one voxel into it, and not hovering above it.
    assert!(p_on <= 0.01 && p_on > -0.002, "{p_on}");
    // Without collision the upper box has fallen well into (through) the lower one.
    assert!(p_off > 0.03, "{p_off}");
    // Two bodies, one pair in contact at the end, nothing dropped.
    let c = &on["collision"];
    assert_eq!(c["bodies"], 2);
    assert_eq!(c["overflow"], 0);
    assert_eq!(c["volume"].as_array().unwrap().len(), steps + 1);
    // With a step redone at its end-state detection (`rounds = 1`), at rest
    // (docs/collision.md, "Resting contact"): one pair in contact at every
    // one of the last 20 detections, its volume steady below 4 × the rest
    // volume `m g v / E` the default stiffness sets (2.35e-8 m³; measured
    // 4.5e-9 to 2.6e-8). Detecting once per step (`rounds = 0`, the default)
    // chatters with period two between about 4.5e-7 m³ and 0: 7 of the last
    // 20 find no contact. This trajectory is sensitive to `SETTLE_TOL` (5 %
    // or 100 % chatter again now and then): a measured case, not a bound.
    let series = |key: &str| -> Vec<f64> {
        c[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p.as_f64().unwrap())
            .collect()
    };
    let (pairs, volume) = (series("pairs"), series("volume"));
    let v_rest = 0.04 * 0.04 * 0.03 * 1000.0 * 9.81 * 0.01 / 2e5;
    let (tail, tail_v) = (&pairs[pairs.len() - 20..], &volume[volume.len() - 20..]);
    eprintln!("last 20 volumes {tail_v:?} (rest volume {v_rest:.2e})");
    assert!(tail.iter().all(|&p| p == 1.0), "{tail:?}");
    assert!(
        tail_v.iter().all(|&v| v > 0.0 && v < 4.0 * v_rest),
        "{tail_v:?}"
    );
    assert!(
        on["timings_ms"]["step_stages"]["collision"]["median"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    // Energy bounded: never above the start (0 J) by more than 2 % of the
    // drop's potential energy m g h, and at rest at the end.
    let e: Vec<f64> = on["energy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let mgh = 0.04 * 0.04 * 0.03 * 1000.0 * 9.81 * 0.05;
    let top = e.iter().cloned().fold(f64::MIN, f64::max);
    eprintln!(
        "energy max {top:.3e} J, last {:.3e} J, mgh {mgh:.3e} J",
        e[e.len() - 1]
    );
    assert!(top <= 0.02 * mgh, "energy rose to {top}");
    let last = &e[e.len() - 10..];
    let spread = last.iter().cloned().fold(f64::MIN, f64::max)
        - last.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 0.01 * mgh, "not at rest: {spread}");
}

#[test]
fn a_frames_box_dropped_on_the_held_one_rests_on_it() {
    // Affine frames, linear blending: contact through Jᵀ of the skinning.
    let frames = "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"";
    let r = run_scene(
        &drop_scene(frames, "enabled = true\nresolution = 32", 100),
        "drop-frames",
    );
    let pen = probe_y(&r, "lower") - probe_y(&r, "upper");
    eprintln!("frames penetration {pen:.3e} m");
    assert!(pen <= 0.01 && pen > -0.002, "{pen}");
    let e: Vec<f64> = r["energy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let mgh = 0.04 * 0.04 * 0.03 * 1000.0 * 9.81 * 0.05;
    let top = e.iter().cloned().fold(f64::MIN, f64::max);
    assert!(top <= 0.02 * mgh, "energy rose to {top}");
}

/// Two free blocks along x (3 and 5 voxels long, 2 cm apart), no gravity and
/// no damping: the short one moves at 1 m/s onto the long one at rest.
#[test]
fn two_free_bodies_head_on_conserve_momentum() {
    let text = r#"
name = "head_on"
[volume]
shape = "box"
size = [0.10, 0.03, 0.03]
voxel = 0.01
[material]
young = 1e5
poisson = 0.3
density = 1000.0
[[material.region]]
box = [[0.03, -1.0, -1.0], [0.05, 1.0, 1.0]]
empty = true
[model]
kind = "hexfem"
levels = 0
[solver]
mode = "dynamic"
dt = 0.002
gravity = [0.0, 0.0, 0.0]
rayleigh_mass = 0.0
rayleigh_stiffness = 0.0
cg_tolerance = 1e-10
[collision]
enabled = true
resolution = 32
# The step redone at its end-state detection keeps momentum too.
rounds = 1
"#;
    let sc = Scene::from_str(text, "head_on.toml").unwrap();
    let mut p = app::init(&sc, &Exec::Cpu).unwrap();
    let rest = p.surface.visual.positions.clone();
    let mut sim = HexSim::build(&sc, &Exec::Cpu, &p.grid, &rest).unwrap();
    let mut cs = ContactStage::new(&sc, &p.grid, &p.surface.visual)
        .unwrap()
        .unwrap();
    assert_eq!(cs.bodies.len(), 2);
    let n = sim.model.node_count();
    for i in 0..n {
        if sim.model.rest[i][0] < 0.035 {
            sim.model.v[3 * i] = 1.0;
        }
    }
    let momentum = |s: &HexSim| -> [f64; 3] {
        let m = s.model.mass_per_dof();
        [0, 1, 2].map(|a| (0..n).map(|i| m[3 * i + a] * s.model.v[3 * i + a]).sum())
    };
    let split = |s: &HexSim| -> f64 {
        let m = s.model.mass_per_dof();
        (0..n)
            .filter(|&i| s.model.rest[i][0] > 0.045)
            .map(|i| m[3 * i] * s.model.v[3 * i])
            .sum()
    };
    let p0 = momentum(&sim);
    let mut touched = 0;
    let mut worst = 0.0f64;
    for k in 0..40 {
        cs.detect(&mut sim, &rest, k as f64 * 0.002).unwrap();
        touched += cs.pairs.last().copied().unwrap_or(0);
        let saved = sim.save_state().unwrap();
        let info = sim.step(SolverMode::Dynamic).unwrap();
        // Redone at its end-state detection, as the run loop does.
        let t = (k + 1) as f64 * 0.002;
        cs.settle(&mut sim, &rest, t, &saved, (info, 0.0), |s| {
            Ok((s.step(SolverMode::Dynamic)?, 0.0))
        })
        .unwrap();
        let pk = momentum(&sim);
        worst = worst.max((pk[0] - p0[0]).abs() / p0[0]);
        assert!(pk[1].abs() + pk[2].abs() < 0.01 * p0[0], "{pk:?}");
    }
    let got = split(&sim) / p0[0];
    eprintln!("momentum error {worst:.2e}, long block got {got:.3} of it, {touched} contact steps");
    let redone: usize = cs.redone.iter().sum();
    eprintln!("steps redone {redone}");
    assert!(touched > 0 && redone > 0);
    // The contact happened: the long block carries a good share of the momentum.
    assert!(got > 0.3, "{got}");
    assert!(worst < 0.01, "{worst}");
    let _ = &mut p;
}

/// A free 3 cm block of 1 cm voxels, no gravity, heavily mass-damped, with
/// `pusher` (an `[[obstacle]]` or `[[tool]]` table and its keys) behind it.
fn pushed_block(name: &str, pusher: &str) -> String {
    format!(
        r#"
name = "{name}"
[volume]
shape = "box"
size = [0.03, 0.03, 0.03]
voxel = 0.01
[material]
young = 1e5
poisson = 0.3
density = 1000.0
[model]
kind = "hexfem"
levels = 0
[solver]
mode = "dynamic"
dt = 0.005
steps = 50
gravity = [0.0, 0.0, 0.0]
rayleigh_mass = 20.0
rayleigh_stiffness = 0.0
[collision]
enabled = true
resolution = 32
{pusher}
[[probe]]
name = "back"
point = [0.0, 0.015, 0.015]
"#
    )
}

/// A free 3 cm block (no gravity) and a plane obstacle 5 mm behind it moving
/// +x at 0.2 m/s: the block's back face follows the plane.
#[test]
fn a_keyframed_plane_pushes_a_body_along() {
    let text = pushed_block(
        "pushed",
        r#"[[obstacle]]
shape = "plane"
point = [-0.005, 0.015, 0.015]
normal = [1.0, 0.0, 0.0]
extent = 0.2
[[obstacle.key]]
time = 0.0
[[obstacle.key]]
time = 0.3
translate = [0.06, 0.0, 0.0]"#,
    );
    let r = run_scene(&text, "plane");
    let d = r["probes"][0]["displacement"][0].as_f64().unwrap();
    // At t = 0.25 s the plane has moved 5 cm: its face is at x = 0.045.
    eprintln!("back face moved {d:.4} m (plane face at 0.045)");
    assert!((d - 0.045).abs() < 0.005, "{d}");
    assert_eq!(r["collision"]["obstacles"], 1);
}

/// The default stiffness costs a pressure `E` per voxel of penetration over
/// any contact area: a 0.2 × 0.5 m face (A = 0.1 m²) pressed 1 cm at
/// E = 1e5 Pa with 1 cm voxels pushes back with E A δ / v = 1e4 N.
#[test]
fn default_stiffness_gives_the_modulus_as_pressure_per_voxel() {
    use voxframe::collide::{ldi, penalty::Penalty, Shape};
    let a = Shape::cuboid([0.0; 3], [0.3, 0.2, 0.5]).unwrap().surface();
    let b = Shape::cuboid([0.29, 0.0, 0.0], [0.6, 0.2, 0.5])
        .unwrap()
        .surface();
    let c = ldi::pair_cpu(&a, &b, &Default::default());
    let p = Penalty::new(&c, None, 1e5, 0.01);
    let fx: f64 = p.forces()[0].iter().map(|v| v[0]).sum();
    assert!((fx + 1e4).abs() < 1e2, "{fx}");
}

/// Contact is linearised per step: static mode with `[collision] enabled`
/// is refused with one line, before any stage runs (nothing is written).
#[test]
fn collision_in_static_mode_is_refused_in_one_line() {
    let text = drop_scene(HEX, "enabled = true", 3).replace("\"dynamic\"", "\"static\"");
    let sc = Scene::from_str(&text, "collide_response.toml").unwrap();
    let dir = std::env::temp_dir().join("voxframe-collide-response-static");
    let _ = std::fs::remove_dir_all(&dir);
    let Err(e) = run(&sc, &dir, &Exec::Cpu, &RunOptions::default()) else {
        panic!("static mode with collision ran");
    };
    let e = e.to_string();
    assert!(
        e.contains("collision.enabled") && e.contains("dynamic mode"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(!dir.exists(), "a stage ran before the refusal");
}

/// With `[collision] enabled`, a `[[tool]]` pushes through the contact
/// response: a pusher box moving +x at 0.2 m/s drives the free block (the
/// plane test's scene with a tool for the plane).
#[test]
fn a_pusher_tool_pushes_through_the_contact() {
    let text = pushed_block(
        "pusher",
        r#"[[tool]]
kind = "pusher"
shape = "box"
box = [[-0.025, -0.01, -0.01], [-0.005, 0.04, 0.04]]
[[tool.key]]
time = 0.0
[[tool.key]]
time = 0.3
translate = [0.06, 0.0, 0.0]"#,
    );
    let r = run_scene(&text, "pusher");
    let d = r["probes"][0]["displacement"][0].as_f64().unwrap();
    eprintln!("pushed by the tool: {d:.4} m (tool face at 0.045)");
    assert!((d - 0.045).abs() < 0.005, "{d}");
    assert_eq!(r["cut"]["removed_voxels"], 0);
}

/// The default stiffness takes the modulus of the material a contact
/// presses, not the body's stiffest: a box pressing the soft skin of a block
/// whose core is 1e5 times stiffer gets the same `K` as on an all-soft block
/// (the skin's `E / (v · A)`), 1e5 times less than on an all-stiff one. With
/// the body's largest modulus, a blade on the steak's flesh was as stiff as
/// on its bone (1.1e9 Pa of pressure, 67 J of penalty energy:
/// docs/cutting.md).
#[test]
fn default_stiffness_takes_the_pressed_material() {
    let stiffness = |core: f64, skin: f64| -> f64 {
        let text = format!(
            r#"
name = "skin"
[volume]
shape = "box"
size = [0.05, 0.03, 0.03]
voxel = 0.01
[material]
young = {skin:e}
poisson = 0.3
density = 1000.0
[[material.label]]
value = 2
young = {core:e}
[[material.region]]
box = [[0.02, -1.0, -1.0], [1.0, 1.0, 1.0]]
label = 2
[model]
kind = "hexfem"
levels = 0
[solver]
mode = "dynamic"
dt = 0.005
steps = 1
gravity = [0.0, 0.0, 0.0]
[collision]
enabled = true
resolution = 32
[[obstacle]]
shape = "box"
box = [[-0.1, -0.1, -0.1], [0.003, 0.1, 0.1]]
"#
        );
        let sc = Scene::from_str(&text, "skin.toml").unwrap();
        let p = app::init(&sc, &Exec::Cpu).unwrap();
        let rest = p.surface.visual.positions.clone();
        let mut sim = HexSim::build(&sc, &Exec::Cpu, &p.grid, &rest).unwrap();
        let mut cs = ContactStage::new(&sc, &p.grid, &p.surface.visual)
            .unwrap()
            .unwrap();
        cs.detect(&mut sim, &rest, 0.0).unwrap();
        assert_eq!(cs.terms.len(), 1, "one contact, the box on the skin");
        cs.terms[0].stiffness
    };
    let soft = stiffness(1e5, 1e5);
    let mixed = stiffness(1e10, 1e5);
    let hard = stiffness(1e10, 1e10);
    eprintln!("K: soft {soft:.4e}, stiff core {mixed:.4e}, all stiff {hard:.4e} N/m^5");
    assert!(soft > 0.0);
    assert!((mixed - soft).abs() <= 1e-9 * soft, "{mixed} vs {soft}");
    assert!((hard / soft - 1e5).abs() < 1e-3 * 1e5, "{}", hard / soft);
}

/// Resolution convergence of the resting contact (issue 15; Faure et al.
/// 2008 recorded the resting kinetic energy against the LDI resolution): the
/// drop above with its steps redone at the end-state detection (`rounds =
/// 1`), at rest over steps 61-100. A coarse image loses the contact now and
/// then (the box hops off and falls back); the count of detections that find
/// none falls as the resolution rises and is 0 from 32 px on. The rest
/// penetration itself is set by the default stiffness (`V = m g v / E` at
/// every resolution, docs/collision.md), so it is not what converges.
#[test]
fn resting_contact_converges_with_resolution() {
    let lost: Vec<usize> = [8, 16, 32]
        .iter()
        .map(|&px| {
            let text = drop_scene(
                HEX,
                &format!("enabled = true\nresolution = {px}\nrounds = 1"),
                100,
            );
            let r = run_scene(&text, &format!("drop-res-{px}"));
            let pairs = r["collision"]["pairs"].as_array().unwrap().clone();
            let n = pairs[61..=100]
                .iter()
                .filter(|p| p.as_f64().unwrap() == 0.0)
                .count();
            eprintln!("{px} px: {n} of 40 resting detections without contact");
            n
        })
        .collect();
    assert!(lost[0] > 0, "the coarse image chatters: {lost:?}");
    assert!(lost.windows(2).all(|w| w[1] <= w[0]), "{lost:?}");
    assert_eq!(lost[2], 0, "{lost:?}");
}
