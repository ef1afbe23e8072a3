//! The command line: one-line errors (no panic, no backtrace), exit codes, and
//! `run` writing report.json with the keys issue 2 fixes.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_voxframe"));
    c.env("VOXFRAME_ALLOW_NO_GPU", "1");
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("voxframe-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs and returns (success, stderr without the GL loader's XDG chatter).
fn run(args: &[&str]) -> (bool, String) {
    let o = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr)
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
        .collect::<Vec<_>>()
        .join("\n");
    (o.status.success(), err)
}

#[test]
fn malformed_scenes_fail_with_one_line() {
    let d = tmp("bad");
    let cases = [
        ("unknown.toml", "name = \"x\"\n[volume]\nshape = \"box\"\nsize = [1, 1, 1]\nvoxel = 0.1\nvoxle = 2\n", ":6: volume.voxle"),
        ("type.toml", "name = \"x\"\n[volume]\nshape = \"box\"\nsize = \"big\"\nvoxel = 0.1\n", ":4: volume.size"),
        ("e0.toml", "name = \"x\"\n[volume]\nshape = \"box\"\nsize = [1, 1, 1]\nvoxel = 0.1\n[material]\nyoung = 0\n", ":7: material.young"),
        ("file.toml", "name = \"x\"\n[volume]\nshape = \"file\"\nfile = \"nope.mhd\"\n", ":4: volume.file"),
    ];
    for (f, text, want) in cases {
        std::fs::write(d.join(f), text).unwrap();
        let out = d.join("out");
        let (ok, err) = run(&[
            "run",
            d.join(f).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
        ]);
        assert!(!ok, "{f} should fail");
        assert_eq!(err.lines().count(), 1, "{f}: not one line: {err}");
        assert!(
            err.starts_with("voxframe: error: ") && err.contains(want),
            "{f}: {err}"
        );
        assert!(
            !err.contains("panicked") && !err.contains("backtrace"),
            "{f}: {err}"
        );
        assert!(!out.exists(), "{f}: output written for a bad scene");
    }
    let (ok, err) = run(&[
        "run",
        d.join("missing.toml").to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert!(
        !ok && err.lines().count() == 1 && err.contains("missing.toml"),
        "{err}"
    );
}

#[test]
fn probe_outside_material_is_refused() {
    let d = tmp("probe");
    let text = "name = \"x\"\n[volume]\nshape = \"box\"\nsize = [0.1, 0.05, 0.05]\nvoxel = 0.01\n[model]\nkind = \"hexfem\"\n\
                [[fixed]]\nbox = [[0, 0, 0], [0.01, 0.05, 0.05]]\n[[probe]]\nname = \"far\"\npoint = [0.5, 0.0, 0.0]\n";
    std::fs::write(d.join("s.toml"), text).unwrap();
    let (ok, err) = run(&[
        "run",
        d.join("s.toml").to_str().unwrap(),
        "--out",
        d.join("o").to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert!(
        !ok && err.contains(":12: probe[0].point") && err.contains("outside"),
        "{err}"
    );
}

#[test]
fn run_writes_report_and_surfaces() {
    let d = tmp("run");
    let text = r#"name = "small-beam"
[volume]
shape = "box"
size = [0.12, 0.03, 0.03]
voxel = 0.01
[material]
young = 1e6
poisson = 0.3
density = 1000.0
[model]
kind = "hexfem"
[solver]
mode = "dynamic"
dt = 0.01
steps = 6
every = 2
gravity = [0.0, -9.81, 0.0]
[[fixed]]
box = [[0.0, 0.0, 0.0], [0.01, 0.03, 0.03]]
[[probe]]
name = "tip"
point = [0.115, 0.015, 0.015]
"#;
    std::fs::write(d.join("s.toml"), text).unwrap();
    let out = d.join("out");
    let (ok, err) = run(&[
        "run",
        d.join("s.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert!(ok, "{err}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["scene"], "small-beam");
    assert_eq!(r["backend"]["kind"], "cpu");
    assert_eq!(r["counts"]["voxels"], 12 * 3 * 3);
    assert!(r["counts"]["triangles"].as_u64().unwrap() > 0);
    for k in ["voxelize", "materials", "marching_cubes", "model"] {
        assert!(r["timings_ms"]["init"][k].as_f64().is_some(), "init.{k}");
    }
    assert!(r["timings_ms"]["step"]["median"].as_f64().unwrap() > 0.0);
    assert_eq!(r["energy"].as_array().unwrap().len(), 6);
    let tip = &r["probes"][0];
    assert_eq!(tip["name"], "tip");
    // Gravity pulls the free end down.
    assert!(tip["displacement"][1].as_f64().unwrap() < 0.0, "{tip}");
    let pos = tip["position"][1].as_f64().unwrap();
    assert!((pos - (0.015 + tip["displacement"][1].as_f64().unwrap())).abs() < 1e-12);
    for f in [
        "surface_rest.obj",
        "surface_rest.ply",
        "surface_final.obj",
        "surface_00002.obj",
        "surface_00004.obj",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    assert_eq!(r["solver"]["cg_iterations"].as_array().unwrap().len(), 6);
}

#[test]
fn info_lists_adapters() {
    let o = bin().arg("info").output().unwrap();
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("--backend auto runs on:"), "{out}");
    assert!(out.contains("--backend gpu"), "{out}");
}
