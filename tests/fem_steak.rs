//! The demo steak as a hexfem scene (bone 1.5e10 Pa, flesh 2e4 Pa, fat 5e3 Pa,
//! held by the bone's vertical bar, gravity, 12 dynamic steps at 8 mm voxels)
//! at levels 0 and 2 with the default plane hats, through `voxframe run`.
//!
//! Level 2 plane hats gave −17.3 mm at `bottom_right` (level 0: −2.83 mm,
//! level 1: −2.89 mm) and the bone cross bar's tip sagged 13 mm (level 0:
//! 0.002 mm): the incompatible modes hinged the stiff bar at every cell face
//! (`coarse::MAX_MODE_CONTRAST`). Cells over that contrast kept the trilinear
//! prolongation (level 2 0.63 ×, level 3 0.36 × level 0 at `bottom_right`);
//! they are now condensed from their fine voxels (`fem::condensed`).
//! Bounds at `bottom_right`: level 2 within [0.7, 1.5] × level 0 and level 3
//! within [0.5, 1.5] × (both fail with the trilinear mixed cells; level 1 is
//! 1.02 ×; 6.1 × was the mechanism), and the level-2 bar tip under 0.1 mm.

use std::process::Command;

fn run(level: u32) -> serde_json::Value {
    let text =
        include_str!("steak_coarse.toml").replace("levels = 2", &format!("levels = {level}"));
    let d = std::env::temp_dir().join(format!("voxframe-steak-{level}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let scene = d.join("steak.toml");
    std::fs::write(&scene, text).unwrap();
    let out = d.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_voxframe"))
        .env("VOXFRAME_ALLOW_NO_GPU", "1")
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

fn last_y(r: &serde_json::Value, probe: &str) -> f64 {
    let t = r["probe_trajectory"][probe].as_array().unwrap();
    t.last().unwrap()[1].as_f64().unwrap()
}

#[test]
fn steak_level2_plane_hats_near_level0() {
    let (r0, r2, r3) = (run(0), run(2), run(3));
    let (b0, b2) = (last_y(&r0, "bottom_right"), last_y(&r2, "bottom_right"));
    let b3 = last_y(&r3, "bottom_right");
    let tip = last_y(&r2, "bartip");
    eprintln!(
        "bottom_right y: level 0 {:.3} mm, level 2 {:.3} mm ({:.3}x), level 3 {:.3} mm ({:.3}x); bar tip {:.4} mm",
        1e3 * b0,
        1e3 * b2,
        b2 / b0,
        1e3 * b3,
        b3 / b0,
        1e3 * tip
    );
    assert!(
        b0 < 0.0 && (0.7..1.5).contains(&(b2 / b0)),
        "level 2 {b2} vs level 0 {b0}"
    );
    assert!(
        (0.5..1.5).contains(&(b3 / b0)),
        "level 3 {b3} vs level 0 {b0}"
    );
    assert!(tip.abs() < 1e-4, "bone cross bar tip {tip} m");
}
