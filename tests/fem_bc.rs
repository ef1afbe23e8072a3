//! Boundary conditions as FEM users write them and defaults that run (issue 14,
//! items 4 and 5), through `app::run` on the CPU path.
//!
//! - Minimal scenes (`[volume]` and `[model]` only) run for hexfem at levels
//!   0..=3 and for frames: with no `[[fixed]]` the body falls freely, and the
//!   probe follows implicit Euler's free fall `−g h² n(n+1)/2` to 1e-6.
//! - Static mode without `[[fixed]]` is a one-line error.
//! - A face clamp box around `x = 0` and a load box on the end face: the
//!   level-0 cantilever against Timoshenko within 3 %, and the voxel-layer
//!   clamp (the old only way) shorter by about `3 h / L`.
//! - Selection rules: nodes in the box (hexfem), voxels meeting it (frames),
//!   face loads by area, probes within half a voxel.

use voxframe::app::{run, RunOptions};
use voxframe::gpu::Exec;
use voxframe::report::Report;
use voxframe::scene::{Load, Region, Scene};

fn out(tag: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("voxframe-fem-bc-{tag}"))
}

fn run_text(text: &str, tag: &str, steps: Option<usize>) -> voxframe::Result<Report> {
    let s = Scene::from_str(text, &format!("<{tag}>"))?;
    let opts = RunOptions {
        steps,
        ..Default::default()
    };
    run(&s, &out(tag), &Exec::Cpu, &opts)
}

#[test]
fn minimal_scenes_fall_freely() {
    // Default volume: a 0.1 m cube of 1 cm voxels; default dt 0.01, gravity -y.
    let steps = 3usize;
    let (g, h) = (9.81, 0.01);
    let expect = -g * h * h * (steps * (steps + 1)) as f64 / 2.0;
    let mut cases: Vec<String> = (0..=3)
        .map(|n| format!("[model]\nkind = \"hexfem\"\nlevels = {n}\n"))
        .collect();
    cases.push("[model]\nkind = \"frames\"\n".into());
    for (i, model) in cases.iter().enumerate() {
        let text = format!(
            "[volume]\nshape = \"box\"\n{model}[[probe]]\nname = \"c\"\npoint = [0.05, 0.05, 0.05]\n"
        );
        let r = run_text(&text, &format!("minimal{i}"), Some(steps))
            .unwrap_or_else(|e| panic!("{model}: {e}"));
        let d = r.probes[0].displacement;
        assert!(
            (d[1] - expect).abs() < 1e-6 * expect.abs() + 1e-12 && d[0].abs() < 1e-6 * expect.abs(),
            "{model}: free fall {d:?}, expected y {expect:.6e}"
        );
    }
}

#[test]
fn static_without_fixed_region_is_one_line_error() {
    let text =
        "[volume]\nshape = \"box\"\n[model]\nkind = \"hexfem\"\n[solver]\nmode = \"static\"\n";
    let e = run_text(text, "static-free", None).unwrap_err().to_string();
    assert!(
        e.contains("solver.mode") && e.contains("[[fixed]]") && !e.contains('\n'),
        "{e}"
    );
}

/// Cantilever L × b × b (voxel `h`), end load `p` (−y) on the face x = L.
fn cantilever(h: f64, clamp: &str, probe_x: f64) -> String {
    format!(
        r#"
[volume]
shape = "box"
size = [0.4, 0.04, 0.04]
voxel = {h}
[material]
young = 1e6
poisson = 0.3
[model]
kind = "hexfem"
[solver]
mode = "static"
gravity = [0.0, 0.0, 0.0]
cg_iterations = 5000
[[fixed]]
box = {clamp}
[[load]]
box = [[0.399, -1.0, -1.0], [0.401, 1.0, 1.0]]
force = [0.0, -0.02, 0.0]
[[probe]]
name = "tip"
point = [{probe_x}, 0.02, 0.02]
"#
    )
}

/// Timoshenko tip deflection of the cantilever above (κ = 10(1+ν)/(12+11ν)).
fn timoshenko() -> f64 {
    let (l, b, e, nu, p) = (0.4f64, 0.04f64, 1e6f64, 0.3f64, 0.02f64);
    let i = b.powi(4) / 12.0;
    let g = e / (2.0 * (1.0 + nu));
    let kappa = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu);
    p * l.powi(3) / (3.0 * e * i) + p * l / (kappa * g * b * b)
}

#[test]
fn face_clamp_cantilever_matches_timoshenko() {
    let h = 0.005;
    let face = "[[-0.001, -1.0, -1.0], [0.001, 1.0, 1.0]]";
    // The tip probe on the end face x = L (a surface point).
    let r = run_text(&cantilever(h, face, 0.4), "face", None).unwrap();
    let tip = -r.probes[0].displacement[1];
    let t = timoshenko();
    let err = tip / t - 1.0;
    eprintln!(
        "face clamp: tip {tip:.5e} m, Timoshenko {t:.5e} m, error {:+.2}%",
        100.0 * err
    );
    assert!(err.abs() < 0.03, "face clamp: {:+.2}%", 100.0 * err);
    assert_eq!(
        r.probes[0].rest,
        [0.4, 0.02, 0.02],
        "surface point used as is"
    );
    // A box around the first voxel layer holds both of its faces: a beam
    // shorter by one voxel, about 3h/L stiffer.
    let layer = format!("[[-0.001, -1.0, -1.0], [{}, 1.0, 1.0]]", h * 1.001);
    let rl = run_text(&cantilever(h, &layer, 0.4), "layer", None).unwrap();
    let ratio = -rl.probes[0].displacement[1] / tip;
    let short = ((0.4 - h) / 0.4f64).powi(3);
    eprintln!("layer clamp / face clamp {ratio:.4} (beam shorter by a voxel: {short:.4})");
    assert!((ratio - short).abs() < 0.01, "{ratio} vs {short}");
}

fn grid_of(text: &str) -> (Scene, voxframe::voxel::VoxelGrid) {
    let s = Scene::from_str(text, "<sel>").unwrap();
    let g = s.build_grid().unwrap();
    (s, g)
}

#[test]
fn boxes_select_nodes_and_voxels_meeting_them() {
    // 5 × 2 × 2 voxels of 1 cm.
    let (_, g) = grid_of("[volume]\nsize = [0.05, 0.02, 0.02]\nvoxel = 0.01\n");
    let face = Region::Box {
        min: [-0.001, -1.0, -1.0],
        max: [0.001, 1.0, 1.0],
    };
    let n = face.nodes(&g);
    assert_eq!(n.len(), 9, "the 3 × 3 nodes of the face x = 0");
    let x0 = ((0.0 - g.origin[0]) / g.spacing).round() as usize;
    assert!(n.iter().all(|(c, _)| c[0] == x0));
    assert_eq!(face.voxels_meeting(&g).len(), 4, "the first layer's voxels");
    assert!(
        face.voxels(&g).is_empty(),
        "no voxel centre in the face box"
    );
    // A voxel-centre box around the first layer: its two node planes, its voxels.
    let layer = Region::Box {
        min: [-0.005, -1.0, -1.0],
        max: [0.01, 1.0, 1.0],
    };
    assert_eq!(layer.nodes(&g).len(), 18);
    assert_eq!(
        layer.voxels_meeting(&g).len(),
        4,
        "touching x = 0.01 does not count"
    );
    let none = Region::Box {
        min: [0.2, 0.2, 0.2],
        max: [0.3, 0.3, 0.3],
    };
    assert!(none.nodes(&g).is_empty() && none.voxels_meeting(&g).is_empty());
    // An end-face load spreads by area: corner 1/4, edge 1/2, interior 1 of h².
    let load = Load {
        region: Region::Box {
            min: [0.049, -1.0, -1.0],
            max: [0.051, 1.0, 1.0],
        },
        force: [0.0, -8.0, 0.0],
    };
    let f = load.node_forces(&g).unwrap();
    assert_eq!(f.len(), 9);
    let total: f64 = f.iter().map(|x| x.1[1]).sum();
    assert!((total + 8.0).abs() < 1e-12, "{total}");
    let mut shares: Vec<f64> = f.iter().map(|x| -x.1[1]).collect();
    shares.sort_by(f64::total_cmp);
    // Face area 4 h²: corners 0.5 N, edges 1 N, centre 2 N.
    let want = [0.5, 0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0, 2.0];
    for (a, b) in shares.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{shares:?}");
    }
    // A box from the face outward touches the material along the face only:
    // the same shares.
    let outward = Load {
        region: Region::Box {
            min: [0.05, -1.0, -1.0],
            max: [1.0, 1.0, 1.0],
        },
        force: [0.0, -8.0, 0.0],
    };
    let mut o: Vec<f64> = outward
        .node_forces(&g)
        .unwrap()
        .iter()
        .map(|x| -x.1[1])
        .collect();
    o.sort_by(f64::total_cmp);
    assert_eq!(o, shares);
    // A box around the last voxel layer: a body force on that layer, half on
    // each of its two node planes.
    let layer = Load {
        region: Region::Box {
            min: [0.04, -1.0, -1.0],
            max: [0.06, 1.0, 1.0],
        },
        force: [0.0, -8.0, 0.0],
    };
    let f = layer.node_forces(&g).unwrap();
    assert_eq!(f.len(), 18);
    let end_plane = f.iter().map(|x| x.0[0]).max().unwrap();
    let on_end: f64 = f
        .iter()
        .filter(|x| x.0[0] == end_plane)
        .map(|x| x.1[1])
        .sum();
    assert!((on_end + 4.0).abs() < 1e-12, "{on_end}");
    let empty = Load {
        region: none,
        force: [1.0, 0.0, 0.0],
    };
    assert!(empty
        .node_forces(&g)
        .unwrap_err()
        .contains("no material node"));
}

#[test]
fn empty_boxes_and_far_probes_are_one_line_errors() {
    let base = "[volume]\nsize = [0.05, 0.02, 0.02]\nvoxel = 0.01\n[model]\nkind = \"hexfem\"\n\
                [solver]\nmode = \"static\"\n[[fixed]]\nbox = [[-0.001, -1, -1], [0.001, 1, 1]]\n";
    for (extra, key) in [
        ("[[fixed]]\nbox = [[1, 1, 1], [2, 2, 2]]\n", "fixed[1]"),
        (
            "[[load]]\nbox = [[1, 1, 1], [2, 2, 2]]\nforce = [1, 0, 0]\n",
            "load[0]",
        ),
        // 0.006 m past the end face: more than half a 1 cm voxel.
        (
            "[[probe]]\nname = \"far\"\npoint = [0.056, 0.01, 0.01]\n",
            "probe[0].point",
        ),
    ] {
        let e = run_text(&format!("{base}{extra}"), "err", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && !e.contains('\n'), "{key}: {e}");
    }
}

#[test]
fn probe_near_the_surface_attaches_to_the_nearest_material_point() {
    let text = "[volume]\nsize = [0.05, 0.02, 0.02]\nvoxel = 0.01\n[model]\nkind = \"hexfem\"\n\
                [solver]\nmode = \"static\"\ngravity = [0, -9.81, 0]\n\
                [[fixed]]\nbox = [[-0.001, -1, -1], [0.001, 1, 1]]\n\
                [[probe]]\nname = \"past\"\npoint = [0.053, 0.01, 0.023]\n\
                [[probe]]\nname = \"tip\"\npoint = [0.05, 0.01, 0.02]\n";
    let r = run_text(text, "near", None).unwrap();
    assert_eq!(
        r.probes[0].rest,
        [0.05, 0.01, 0.02],
        "nearest point of the material"
    );
    assert_eq!(r.probes[1].rest, [0.05, 0.01, 0.02]);
    assert_eq!(r.probes[0].displacement, r.probes[1].displacement);
    assert!(r.probes[1].displacement[1] < 0.0, "the tip sags");
    let used = &r.extra["probe_points"]["past"];
    assert_eq!(used["requested"], serde_json::json!([0.053, 0.01, 0.023]));
    assert_eq!(used["used"], serde_json::json!([0.05, 0.01, 0.02]));
}
