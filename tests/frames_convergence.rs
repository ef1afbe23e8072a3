//! Convergence of the frame model through the automatic pipeline (issue #13
//! item 1): affine frames, no user frames, default placement, shape functions
//! and integration, static small strain, on thick cantilevers under gravity,
//! against fine hexfem (CPU).
//!
//! `VOXFRAME_CONV=1 cargo test --release --test frames_convergence measure -- --nocapture`
//! prints the error table (tip and mid-span deflection against hexfem at half
//! the voxel size) for several frame counts and integration choices.

use voxframe::app;
use voxframe::gpu::Exec;
use voxframe::scene::{Scene, SolverMode};

/// A cantilever `l × b × b` clamped over its first voxel layer, gravity −y.
struct Beam {
    l: f64,
    b: f64,
    c: f64,
    nu: f64,
}

impl Beam {
    fn text(&self, h: f64, model: &str, clamp: f64) -> String {
        let (l, b, c) = (self.l, self.b, self.c);
        format!(
            "name = \"conv\"\n[volume]\nshape = \"box\"\nsize = [{l}, {b}, {c}]\nvoxel = {h}\n\
             [material]\nyoung = 5e7\npoisson = {}\ndensity = 1000.0\n\
             [model]\n{model}\n\
             [surface]\nsmooth_iterations = 0\n\
             [solver]\nmode = \"static\"\ngravity = [0.0, -9.81, 0.0]\nresidual_tolerance = 1e-9\n\
             cg_tolerance = 1e-10\ncg_iterations = 8000\nnewton_iterations = 30\n\
             [[fixed]]\nbox = [[0.0, 0.0, 0.0], [{clamp}, {b}, {c}]]\n",
            self.nu
        )
    }
    /// Probe points: mid-span and tip, on the axis.
    fn probes(&self, h: f64) -> [[f64; 3]; 2] {
        let y = 0.5 * self.b;
        let z = 0.5 * self.c;
        let free = self.l - h;
        [[h + 0.5 * free, y, z], [self.l - 0.5 * h, y, z]]
    }
}

/// y displacement at mid-span and tip, or None when the static solve fails.
fn deflection(beam: &Beam, h: f64, model: &str, probe_h: f64) -> Option<[f64; 2]> {
    let scene = Scene::from_str(&beam.text(h, model, probe_h), "<conv>").unwrap();
    let exec = Exec::Cpu;
    let mut p = app::init(&scene, &exec).unwrap();
    let mut sim = match app::build_model(&scene, &exec, &mut p, &[]) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("  build: {e}");
            return None;
        }
    };
    if std::env::var("VOXFRAME_CONV_FRAMES").is_ok() {
        if let Some(f) = sim.extra().get("frames") {
            let v: Vec<String> = f
                .as_array()
                .unwrap()
                .iter()
                .map(|x| {
                    let p = x["position"].as_array().unwrap();
                    format!(
                        "({:.2},{:.2},{:.2})",
                        p[0].as_f64().unwrap(),
                        p[1].as_f64().unwrap(),
                        p[2].as_f64().unwrap()
                    )
                })
                .collect();
            eprintln!("    frames {}", v.join(" "));
        }
    }
    let r = match sim.step(SolverMode::Static) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("  solve: {e}");
            return None;
        }
    };
    if !r.converged {
        eprintln!("  {model}: not converged ({r:?})");
        return None;
    }
    let pr = beam.probes(probe_h);
    Some([0, 1].map(|k| sim.displacement(pr[k]).unwrap()[1]))
}

/// Affine frames unless `extra` names a `frame_type`.
fn frames_model(n: usize, extra: &str) -> String {
    let ty = if extra.contains("frame_type") {
        ""
    } else {
        "frame_type = \"affine\"\n"
    };
    format!("kind = \"frames\"\n{ty}frames = {n}\n{extra}")
}

/// The frame defaults before issue #13's measurement.
const FORMER_DEFAULTS: &str = "integration_points = 20\nstrain = \"green_lagrange\"\n\
    enhanced_strain = false\n[shape]\nkind = \"voronoi\"\nplacement = \"cvt\"";

const HEX: &str = "kind = \"hexfem\"\nstrain = \"corotational\"\nlevels = 0";

#[test]
fn measure() {
    if std::env::var("VOXFRAME_CONV").is_err() {
        return;
    }
    let beams: Vec<Beam> = std::env::var("VOXFRAME_CONV_BEAMS")
        .ok()
        .map(|s| {
            s.split(';')
                .map(|b| {
                    let v: Vec<f64> = b.split(',').map(|x| x.parse().unwrap()).collect();
                    Beam {
                        l: v[0],
                        b: v[1],
                        c: v[2],
                        nu: v[3],
                    }
                })
                .collect()
        })
        .unwrap_or(vec![
            Beam {
                l: 0.4,
                b: 0.08,
                c: 0.08,
                nu: 0.3,
            },
            Beam {
                l: 0.6,
                b: 0.1,
                c: 0.06,
                nu: 0.3,
            },
        ]);
    let h = std::env::var("VOXFRAME_CONV_H")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.02);
    let counts: Vec<usize> = std::env::var("VOXFRAME_CONV_N")
        .ok()
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![4, 9, 16, 25]);
    let extras: Vec<String> = std::env::var("VOXFRAME_CONV_IP")
        .ok()
        .map(|s| s.split(';').map(|x| x.to_string()).collect())
        .unwrap_or(vec![String::new(), FORMER_DEFAULTS.into()]);
    for beam in &beams {
        let t = std::time::Instant::now();
        // Reference spacings rh/2 and rh/3 (rh = h unless VOXFRAME_CONV_REFH).
        let rh: f64 = std::env::var("VOXFRAME_CONV_REFH")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(h);
        let key = format!(
            "/tmp/voxframe_conv_{}_{}_{}_{}_{h}_{rh}",
            beam.l, beam.b, beam.c, beam.nu
        );
        let cached: Option<Vec<f64>> = std::fs::read_to_string(&key)
            .ok()
            .map(|s| s.split_whitespace().map(|x| x.parse().unwrap()).collect());
        let (r2, r3) = match cached {
            Some(v) => ([v[0], v[1]], [v[2], v[3]]),
            None => {
                let r2 = deflection(beam, 0.5 * rh, HEX, h).unwrap();
                let r3 = deflection(beam, rh / 3.0, HEX, h).unwrap();
                let _ = std::fs::write(&key, format!("{} {} {} {}", r2[0], r2[1], r3[0], r3[1]));
                (r2, r3)
            }
        };
        // Richardson, O(h²): u = (2.25 u(h/3) − u(h/2)) / 1.25.
        let r = [0, 1].map(|k| (2.25 * r3[k] - r2[k]) / 1.25);
        eprintln!(
            "beam {}x{}x{} nu {} h {h}: hexfem extrapolated mid {:.4e} tip {:.4e}; h/2 {:+.2}% {:+.2}%, h/3 {:+.2}% {:+.2}% ({:.1}s)",
            beam.l, beam.b, beam.c, beam.nu, r[0], r[1],
            100.0 * (r2[0] / r[0] - 1.0), 100.0 * (r2[1] / r[1] - 1.0),
            100.0 * (r3[0] / r[0] - 1.0), 100.0 * (r3[1] / r[1] - 1.0),
            t.elapsed().as_secs_f64()
        );
        for ex in &extras {
            let label: String = ex.replace('\n', " | ").chars().take(60).collect();
            for &n in &counts {
                let t = std::time::Instant::now();
                match deflection(beam, h, &frames_model(n, ex), h) {
                    Some(d) => eprintln!(
                        "  n {n:2} [{label}]: mid {:+.2}% tip {:+.2}% ({:.1}s)",
                        100.0 * (d[0] / r[0] - 1.0),
                        100.0 * (d[1] / r[1] - 1.0),
                        t.elapsed().as_secs_f64()
                    ),
                    None => eprintln!("  n {n:2} [{label}]: failed"),
                }
            }
        }
    }
}

/// The defaults converge: a scene naming only `kind = "frames"` and
/// `frames = N` (affine frames, medial placement, border weights, per-voxel
/// integration with enhanced strain per frame-set group, corotational Hooke),
/// 20 × 4 × 4-voxel cantilever (aspect 5, ν = 0.3, gravity): the mid-span and
/// tip deflections approach hexfem at half the voxel size (same clamp) from the
/// stiff side as frames are added, 4 → 9 → 16. Measured (release, CPU):
/// −18/−17%, −5.9/−3.5%, −0.8/+0.6% against this reference
/// (docs/bench/frames_accuracy.md). The former defaults (Green-Lagrange,
/// Voronoi weights, CVT, 20 points) gave −41/−45%, −8.3/−9.1%, +22/+19%.
#[test]
fn defaults_converge() {
    let beam = Beam {
        l: 0.4,
        b: 0.08,
        c: 0.08,
        nu: 0.3,
    };
    let h = 0.02;
    let r = deflection(&beam, 0.5 * h, HEX, h).unwrap();
    let err: Vec<f64> = [4, 9, 16]
        .iter()
        .map(|&n| {
            let model = format!("kind = \"frames\"\nframes = {n}");
            let d = deflection(&beam, h, &model, h).unwrap();
            let e = [0, 1].map(|k| d[k] / r[k] - 1.0);
            eprintln!(
                "{n} frames: mid {:+.2}% tip {:+.2}%",
                100.0 * e[0],
                100.0 * e[1]
            );
            e[0].abs().max(e[1].abs())
        })
        .collect();
    assert!(err[1] < err[0] && err[2] < err[1], "not falling: {err:?}");
    assert!(err[1] < 0.08, "9 frames: {err:?}");
    assert!(err[2] < 0.03, "16 frames: {err:?}");
}
