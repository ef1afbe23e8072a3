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
    /// Timoshenko deflection (y, negative) at the probes of [`Self::probes`]:
    /// uniform load `ρ g b c`, clamped at `x = h`, shear factor
    /// `10(1+ν)/(12+11ν)` (rectangle).
    fn timoshenko(&self, h: f64) -> [f64; 2] {
        let (e, rho, g) = (5e7, 1000.0, 9.81);
        let a = self.b * self.c;
        let q = rho * g * a;
        let ei = e * self.c * self.b.powi(3) / 12.0;
        let kga =
            10.0 * (1.0 + self.nu) / (12.0 + 11.0 * self.nu) * e / (2.0 * (1.0 + self.nu)) * a;
        let l = self.l - h;
        self.probes(h).map(|p| {
            let x = p[0] - h;
            -(q * x * x * (6.0 * l * l - 4.0 * l * x + x * x) / (24.0 * ei)
                + q * (l * x - 0.5 * x * x) / kga)
        })
    }
    /// `n` user frames on the axis: one in the clamp (held), the rest evenly
    /// from there to the last voxel.
    fn axis_frames(&self, h: f64, n: usize) -> String {
        let (y, z) = (0.5 * self.b, 0.5 * self.c);
        let x0 = 0.5 * h;
        let step = (self.l - h) / (n as f64 - 1.0);
        if let Ok(xs) = std::env::var("VOXFRAME_CONV_XS") {
            return xs
                .split(',')
                .map(|x| format!("[[frame]]\npoint = [{x}, {y}, {z}]\n"))
                .collect();
        }
        (0..n)
            .map(|k| format!("[[frame]]\npoint = [{}, {y}, {z}]\n", x0 + step * k as f64))
            .collect()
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
    let mut text = beam.text(h, model, probe_h);
    if model.contains("AXIS_FRAMES") {
        let n: usize = model
            .lines()
            .find_map(|l| l.strip_prefix("frames = "))
            .unwrap()
            .parse()
            .unwrap();
        text = text.replace("AXIS_FRAMES", "") + &beam.axis_frames(h, n);
    }
    let scene = Scene::from_str(&text, "<conv>").unwrap();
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
    if std::env::var("VOXFRAME_CONV_CURVE").is_ok() {
        let mut x = 0.5 * h;
        let mut line = String::new();
        while x < beam.l {
            let u = sim.displacement([x, pr[0][1], pr[0][2]]).unwrap();
            line += &format!(" {x:.3}:{:.4e}", u[1]);
            x += 4.0 * h;
        }
        eprintln!("   curve{line}");
    }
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
        let skip = std::env::var("VOXFRAME_CONV_REF").as_deref() == Ok("timoshenko");
        let cached = if skip { Some(vec![1.0; 4]) } else { cached };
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
        let mut r = [0, 1].map(|k| (2.25 * r3[k] - r2[k]) / 1.25);
        let timo = beam.timoshenko(h);
        eprintln!(
            "  Timoshenko mid {:.4e} tip {:.4e} ({:+.2}% {:+.2}% of the extrapolation)",
            timo[0],
            timo[1],
            100.0 * (timo[0] / r[0] - 1.0),
            100.0 * (timo[1] / r[1] - 1.0)
        );
        if std::env::var("VOXFRAME_CONV_REF").as_deref() == Ok("timoshenko") {
            r = timo;
        }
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

/// Issue #13 item 1's bounds against Timoshenko (ν = 0 beams): within 5 % at
/// 9 frames and 2 % at 16 and 25 (mid-span and tip), and the error never
/// rises by more than 0.5 % from one count to the next.
fn assert_converges(beam: &Beam, h: f64) {
    let r = beam.timoshenko(h);
    let err: Vec<f64> = [9, 16, 25]
        .iter()
        .map(|&n| {
            let model = format!("kind = \"frames\"\nframes = {n}");
            let d = deflection(beam, h, &model, h).unwrap();
            let e = [0, 1].map(|k| d[k] / r[k] - 1.0);
            eprintln!(
                "{n} frames: mid {:+.2}% tip {:+.2}%",
                100.0 * e[0],
                100.0 * e[1]
            );
            e[0].abs().max(e[1].abs())
        })
        .collect();
    for k in 1..err.len() {
        assert!(err[k] < err[k - 1] + 0.005, "rises: {err:?}");
    }
    assert!(err[0] < 0.05, "9 frames: {err:?}");
    assert!(err[1] < 0.02 && err[2] < 0.02, "16 / 25 frames: {err:?}");
}

/// The defaults converge in the refined-voxel limit: a scene naming only
/// `kind = "frames"` and `frames = N` (affine frames, medial placement, border
/// weights, per-voxel integration with 4 samples per voxel and enhanced strain,
/// corotational Hooke) on a 40 × 8 × 8-voxel cantilever (0.4 × 0.08² m,
/// aspect 5, gravity, ν = 0 so that Timoshenko's deflection is the exact
/// reference: it matched hexfem extrapolated to 0.03% on this beam) meets
/// [`assert_converges`]. Measured: +0.2/+0.4% (9), +0.8/+0.7% (16), +0.8/+0.7%
/// (25, 17 placed), mid/tip; −3.0/−4.9% and +0.4/−0.2% at 9 and 16 with the
/// last frame two voxels short of the tip (`sampling::place`). Before the border
/// weights' crossing seeds, the held frame on the axis and the 4-sample rule
/// (docs/bench/frames_accuracy.md) the same scenes gave −14.6/−12.6% and
/// −9.9/−7.4%: the weights varied by ~0.06 across each section, which locks.
/// (The former `defaults_converge`, the same beam at 20 × 4 × 4 voxels against
/// hexfem at h/2, passed at −5.9/−3.5% and −0.8/+0.6% by cancellation: those
/// weight errors' stiffness against one centre sample per voxel's 6% softness
/// in bending.)
#[test]
fn defaults_converge_refined() {
    let beam = Beam {
        l: 0.4,
        b: 0.08,
        c: 0.08,
        nu: 0.0,
    };
    let h = 0.01;
    assert_converges(&beam, h);
}

/// A wide square section, 50 × 10 × 10 voxels (0.5 × 0.1² m, h = 0.01,
/// ν = 0), against Timoshenko with the same bounds: ten voxels across, it has
/// an axis (`sampling::axis`). Measured: −0.2/+0.0% (9), +0.2/+0.3% (16 and
/// 25, 18 placed), mid/tip; −4.3/−5.8% at 9 with the last frame short of the
/// tip (`sampling::place`); with the frames on its depth ridge
/// the 16 frames went in pairs off the axis and it was −22/−23% (−24/−26% at
/// 25, docs/bench/frames_accuracy.md, "Square sections").
#[test]
fn wide_square_section_converges() {
    let beam = Beam {
        l: 0.5,
        b: 0.1,
        c: 0.1,
        nu: 0.0,
    };
    assert_converges(&beam, 0.01);
}

/// Aspect 10, 80 × 8 × 8 voxels (0.8 × 0.08² m, h = 0.01, ν = 0), against
/// Timoshenko with the same bounds. Measured: −0.3/−0.1% (9), +0.2/+0.2% (16),
/// +0.6/+0.4% (25), mid/tip. With Lloyd's
/// end frame three voxels short of the tip (before the axis ends were kept,
/// `sampling::place`) it was −15.9/−22.3 % at 9 frames and −4.4/−6.3 % at 16.
#[test]
fn slender_square_beam_converges() {
    let beam = Beam {
        l: 0.8,
        b: 0.08,
        c: 0.08,
        nu: 0.0,
    };
    assert_converges(&beam, 0.01);
}

/// A rectangular section, 40 × 8 × 4 voxels (0.2 × 0.04 × 0.02 m, h = 5 mm,
/// ν = 0), bending across its width, against Timoshenko, with the same
/// bounds as the square beam above. Its depth ridge is a sheet; medial
/// placement now puts its frames on the principal line and the weights are
/// the axis's over each section (`sampling::axis`, `shape::axial`).
/// Measured: +0.2/+0.3% (9), +0.6/+0.5% (16), +0.8/+0.8% (25), mid/tip
/// (−3.5/−5.0% at 9 with the last frame short of the tip); main gave −18% at
/// 9 frames (ν = 0.3, docs/bench/frames_accuracy.md). Turned on its side
/// (40 × 4 × 8, bending across the thickness) 16 frames give +1.4/+1.0%.
#[test]
fn rectangular_section_converges() {
    let beam = Beam {
        l: 0.2,
        b: 0.04,
        c: 0.02,
        nu: 0.0,
    };
    let h = 0.005;
    assert_converges(&beam, h);
}

/// Weight diagnostic (`VOXFRAME_CONV_DUMP=1`, beam of `VOXFRAME_CONV_BEAMS`'s
/// first entry, `VOXFRAME_CONV_H`, `VOXFRAME_CONV_N`'s first count, model
/// lines `VOXFRAME_CONV_IP`): per voxel column x, each frame's weight near the
/// axis, its spread over the section, ∂w/∂x there and the largest transverse
/// gradient over the section.
#[test]
fn dump_weights() {
    if std::env::var("VOXFRAME_CONV_DUMP").is_err() {
        return;
    }
    let v: Vec<f64> = std::env::var("VOXFRAME_CONV_BEAMS")
        .unwrap_or("0.4,0.08,0.08,0.3".into())
        .split(';')
        .next()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let beam = Beam {
        l: v[0],
        b: v[1],
        c: v[2],
        nu: v[3],
    };
    let h: f64 = std::env::var("VOXFRAME_CONV_H")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.02);
    let n: usize = std::env::var("VOXFRAME_CONV_N")
        .ok()
        .and_then(|s| s.split(',').next().unwrap().parse().ok())
        .unwrap_or(9);
    let ex = std::env::var("VOXFRAME_CONV_IP").unwrap_or_default();
    let mut text = beam.text(h, &frames_model(n, &ex), h);
    if ex.contains("AXIS_FRAMES") {
        text = text.replace("AXIS_FRAMES", "") + &beam.axis_frames(h, n);
    }
    let scene = Scene::from_str(&text, "<dump>").unwrap();
    let exec = Exec::Cpu;
    let mut p = app::init(&scene, &exec).unwrap();
    let sh =
        app::frames::shapes(&scene, &exec, &p.grid, &p.lame.compliance, &mut p.stages).unwrap();
    let g = &p.grid;
    let [nx, ny, nz] = g.dims;
    for (f, x) in sh.placement.frames.iter().enumerate() {
        eprintln!("frame {f}: {x:?} fixed {}", sh.placement.fixed[f]);
    }
    let w = &sh.shape.weights;
    let idx = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
    for x in 0..nx {
        let a = idx(x, ny / 2, nz / 2);
        let mut line = format!("x {:6.3}:", g.centre(a)[0]);
        for (f, wa, ga) in w.of(a) {
            let (mut lo, mut hi, mut gt) = (f32::MAX, f32::MIN, 0.0f32);
            for z in 0..nz {
                for y in 0..ny {
                    let i = idx(x, y, z);
                    let s = w.of(i).find(|s| s.0 == f);
                    let (wv, gv) = s.map(|s| (s.1, s.2)).unwrap_or((0.0, [0.0; 3]));
                    lo = lo.min(wv);
                    hi = hi.max(wv);
                    gt = gt.max(gv[1].abs()).max(gv[2].abs());
                }
            }
            line += &format!(
                "  f{f} {wa:.3} ±{:.3} dx {:+.2} dyz {:.2}",
                hi - lo,
                ga[0],
                gt
            );
        }
        eprintln!("{line}");
    }
    // Section maps of the first two weights of the axis voxel at VOXFRAME_CONV_DUMPX.
    for xs in std::env::var("VOXFRAME_CONV_DUMPX")
        .unwrap_or_default()
        .split(',')
    {
        let Ok(x) = xs.parse::<usize>() else { continue };
        let a = idx(x, ny / 2, nz / 2);
        for (f, _, _) in w.of(a) {
            eprintln!("x index {x}, frame {f}: weight / dw/dx / dw/dy");
            for z in 0..nz {
                let mut line = String::new();
                for y in 0..ny {
                    let s = w.of(idx(x, y, z)).find(|s| s.0 == f);
                    let (wv, gv) = s.map(|s| (s.1, s.2)).unwrap_or((-1.0, [0.0; 3]));
                    line += &format!(" {wv:5.2}/{:+6.1}/{:+5.1}", gv[0], gv[1]);
                }
                eprintln!("{line}");
            }
        }
    }
}

/// The shipped frame scenes place every frame they ask for, with no
/// placement warning: the knee (femur and tibia near-rigid, 10 frames) once
/// took an axis through its bones, whose free voxels held only two frames
/// (`sampling::axis`, the free-share rule).
#[test]
fn shipped_frame_scenes_place_their_frames() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets");
    for file in [
        "beam.toml",
        "steak.toml",
        "steak_cut.toml",
        "knee/knee.toml",
    ] {
        let scene = Scene::from_file(dir.join(file)).unwrap();
        let mut p = app::init(&scene, &Exec::Cpu).unwrap();
        let sim = app::build_model(&scene, &Exec::Cpu, &mut p, &[]).unwrap();
        let extra = sim.extra();
        let placed = extra["frames"].as_array().map_or(0, |f| f.len());
        assert_eq!(
            placed, scene.model.frames as usize,
            "{file}: {placed} frames placed"
        );
        assert_eq!(
            extra["placement_warnings"]
                .as_array()
                .map_or(0, |w| w.len()),
            0,
            "{file}: {}",
            extra["placement_warnings"]
        );
    }
}

/// `assets/beam.toml` names only `frames = 8`: its static tip deflection is
/// within 2 % of Timoshenko's (1.108e-2 m; the asset's own comment). With
/// its former 40 counted points and no enhanced strain it was 26 % stiff.
#[test]
fn shipped_beam_matches_timoshenko() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets");
    let scene = Scene::from_file(dir.join("beam.toml")).unwrap();
    let mut p = app::init(&scene, &Exec::Cpu).unwrap();
    let mut sim = app::build_model(&scene, &Exec::Cpu, &mut p, &[]).unwrap();
    assert!(sim.step(SolverMode::Static).unwrap().converged);
    let tip = sim.displacement(scene.probes[0].point).unwrap()[1];
    let (e, nu, b, l): (f64, f64, f64, f64) = (5e7, 0.3, 0.1, 0.78);
    let q = 1000.0 * 9.81 * b * b;
    let kga = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu) * e / (2.0 * (1.0 + nu)) * b * b;
    let timo = q * l.powi(4) / (8.0 * e * b.powi(4) / 12.0) + q * l * l / (2.0 * kga);
    eprintln!("tip {tip:.4e}, Timoshenko {:.4e}", -timo);
    assert!(
        (-tip / timo - 1.0).abs() < 0.02,
        "tip {tip} against {}",
        -timo
    );
}
