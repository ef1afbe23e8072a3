//! Speed against error (`voxframe bench`), the stability cases at full size, and
//! "model only what a scene needs" ([`auto`]).
//!
//! # What is measured
//!
//! [`run`] takes each validation scene ([`scenes`]: the cantilever, the
//! heterogeneous plate in traction after thesis fig. 6.2 and its variant with a
//! near-rigid middle third, the three-material bar, the steak) and each
//! configuration of the matrix ([`config`]: hexfem levels 0..3, and when the frame
//! model is in the build, frame type × frame count × integration points
//! (counted or `"voxels"`) × blending × strain × law), on each backend. Per
//! configuration it records:
//!
//! - `init_ms`: voxelise + materials + model build (each stage in `init_stages`;
//!   a model that reports its own stages under `extra().timings_ms` adds them as
//!   `model.<stage>`).
//! - `ms_per_step`: the median wall time of an implicit Euler step, over
//!   `measure` steps after `settle` steps (first solves pay pipeline creation and
//!   large initial residuals). GPU steps are timed up to `device.poll(wait)`.
//! - `cg_iterations`: mean CG iterations of the timed steps.
//! - `error_l2`, `error_max`: the probes' displacements against the scene's
//!   converged reference. `error_l2 = ‖u − u_ref‖ / ‖u_ref‖` over all probe
//!   components; `error_max = max_i |u_i − u_ref,i| / max_i |u_ref,i|` (the worst
//!   probe, relative to the largest reference displacement). Static scenes are
//!   compared at static equilibrium (load-stepped Newton after the timed steps);
//!   the dynamic steak after the same number of steps of the same `dt`.
//!
//! # The reference
//!
//! Each scene names its primary reference ([`scenes::Primary`]): the analytic
//! solution where it is exact (the three-material bar: ν = 0, so uniaxial stress
//! `u(x) = σ ∫ dx/E` is the 3-D solution), otherwise the finest hexfem (level 0 at
//! a finer voxel size than the configurations, on the CPU in f64). The cantilever
//! also reports `error_l2_analytic` against Timoshenko's beam (bending + shear,
//! clamped at the clamp layer's face), and the plates against the 1-D estimate
//! (approximate: it ignores the clamp's lateral constraint, so expect a few %).
//! In the quick bench the steak's reference is level 0 at the same voxel size
//! (the 4 mm steak is too slow for a quick run on 2 cores), so its level-0 entry
//! reads 0 error and is left out of the picture.
//!
//! # Reading the picture
//!
//! `speed_vs_error.png` has one log-log panel per scene: x is ms per step,
//! y the relative L2 error, decade ticks labelled `1eN`. Each colour is one curve
//! = model family and backend (see the legend panel), its points joined in
//! order of cost. Black rings mark the Pareto front (configurations no other one
//! beats on both speed and error) and a dashed staircase joins them: pick the
//! front's point left of your time budget, or the cheapest point below your
//! error target. Software adapters (lavapipe, llvmpipe) are named in the legend:
//! their timings are not GPU performance.

#![allow(
    clippy::too_many_arguments,
    clippy::needless_range_loop,
    clippy::manual_is_multiple_of
)]

pub mod auto;
pub mod config;
pub mod device;
pub mod fixtures;
pub mod measure;
pub mod plot;
pub mod scenes;
pub mod stability;
pub mod stability_frames;
pub mod stability_long;

use crate::error::{Error, Result};
use crate::gpu::{BackendChoice, Exec, Gpu};
use config::{Backend, Config};
use std::fmt::Write;
use std::path::PathBuf;
use std::sync::Arc;

/// Options of `voxframe bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Small sizes and a reduced matrix (minutes on 2 cores).
    pub quick: bool,
    pub out: PathBuf,
    /// `Cpu`, `Gpu` (an error without adapter), `Auto` (the GPU when an adapter
    /// exists, skipped otherwise). Default: `[Cpu, Auto]`.
    pub backends: Vec<BackendChoice>,
    /// Also run the stability cases at full size (`stability.json`).
    pub stability: bool,
    /// Only scenes whose name contains one of these (empty: all).
    pub scenes: Vec<String>,
    /// Write progress lines to stderr.
    pub verbose: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            quick: false,
            out: PathBuf::from("bench-out"),
            backends: vec![BackendChoice::Cpu, BackendChoice::Auto],
            stability: false,
            scenes: Vec::new(),
            verbose: true,
        }
    }
}

/// One row of the bench.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Entry {
    pub scene: String,
    pub config: Config,
    /// Short configuration label.
    pub label: String,
    /// Curve of the picture (family/backend).
    pub curve: String,
    pub init_ms: f64,
    pub init_stages: std::collections::BTreeMap<String, f64>,
    pub ms_per_step: f64,
    pub cg_iterations: f64,
    pub error_l2: f64,
    pub error_max: f64,
    /// Against the analytic solution, where the scene has one.
    pub error_l2_analytic: Option<f64>,
    pub error_max_analytic: Option<f64>,
    /// Static solve (static scenes): wall time and CG iterations.
    pub solve_ms: f64,
    pub solve_cg_iterations: usize,
    pub converged: bool,
    pub frames: usize,
    pub integration_points: usize,
    /// Why the configuration did not run to the end (CG not converged, model
    /// not available, ...); its numbers are then NaN.
    pub failed: Option<String>,
}

/// What [`run`] wrote.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    pub adapter: String,
    pub quick: bool,
    /// Per scene: the reference kind and the reference probe displacements.
    pub references: serde_json::Value,
    pub entries: Vec<Entry>,
    pub stability: Option<Vec<stability::Outcome>>,
    pub seconds: f64,
    /// Families not in this build (e.g. the frame model before it is merged).
    pub unavailable: Vec<String>,
}

fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|x| x.trim().to_string())
        })
        .unwrap_or_else(|| "cpu".into())
}

/// Resolves the backend choices into executors (deduplicated).
fn executors(choices: &[BackendChoice]) -> Result<Vec<(Backend, Exec)>> {
    let mut out: Vec<(Backend, Exec)> = Vec::new();
    let mut gpu: Option<Arc<Gpu>> = None;
    for c in choices {
        let b = match c {
            BackendChoice::Cpu => Some((Backend::Cpu, Exec::Cpu)),
            BackendChoice::Gpu => {
                if gpu.is_none() {
                    gpu = Some(Arc::new(Gpu::new()?));
                }
                gpu.clone().map(|g| (Backend::Gpu, Exec::Gpu(g)))
            }
            // The same rule as `run`: a hardware adapter, or a software one only
            // when WGPU_BACKEND / WGPU_ADAPTER_NAME names it.
            BackendChoice::Auto => {
                if gpu.is_none() {
                    let c = Exec::choose(BackendChoice::Auto)?;
                    match c.exec {
                        Exec::Gpu(g) => gpu = Some(g),
                        Exec::Cpu => eprintln!("voxframe bench: {}; CPU rows only", c.reason),
                    }
                }
                gpu.clone().map(|g| (Backend::Gpu, Exec::Gpu(g)))
            }
        };
        if let Some((b, e)) = b {
            if !out.iter().any(|(x, _)| *x == b) {
                out.push((b, e));
            }
        }
    }
    if out.is_empty() {
        out.push((Backend::Cpu, Exec::Cpu));
    }
    Ok(out)
}

fn adapter_line(execs: &[(Backend, Exec)]) -> String {
    execs
        .iter()
        .map(|(_, e)| match e {
            Exec::Cpu => format!(
                "cpu: {} ({} threads)",
                cpu_name(),
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            ),
            Exec::Gpu(g) => format!(
                "gpu: {} ({}{})",
                g.info.name,
                g.backend_name(),
                if g.is_software() {
                    ", software: not GPU performance"
                } else {
                    ""
                }
            ),
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Whether the frame model is in this build: `app::build_model` refuses
/// `kind = "frames"` otherwise.
pub fn frames_available() -> bool {
    let Ok(s) = scenes::three_material_bar(0.01, 0.01) else {
        return false;
    };
    let mut s = s.scene;
    s.model.kind = crate::scene::ModelKind::Frames;
    s.model.frames = 3;
    s.model.integration_points = crate::scene::IntegrationPoints::Count(6);
    match crate::app::init(&s, &Exec::Cpu) {
        Ok(mut p) => crate::app::build_model(&s, &Exec::Cpu, &mut p, &[]).is_ok(),
        Err(_) => false,
    }
}

fn nan_entry(scene: &str, cfg: &Config, why: String) -> Entry {
    Entry {
        scene: scene.into(),
        label: cfg.label(),
        curve: cfg.curve(),
        config: cfg.clone(),
        init_ms: f64::NAN,
        init_stages: Default::default(),
        ms_per_step: f64::NAN,
        cg_iterations: f64::NAN,
        error_l2: f64::NAN,
        error_max: f64::NAN,
        error_l2_analytic: None,
        error_max_analytic: None,
        solve_ms: f64::NAN,
        solve_cg_iterations: 0,
        converged: false,
        frames: 0,
        integration_points: 0,
        failed: Some(why),
    }
}

/// Runs the bench and writes `bench.json`, `bench.md`, `speed_vs_error.png`
/// (and `stability.json` with `stability`) into `opts.out`.
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    let t0 = std::time::Instant::now();
    crate::io::ensure_dir(&opts.out)?;
    let execs = executors(&opts.backends)?;
    let adapter = adapter_line(&execs);
    let timing = if opts.quick {
        measure::Timing {
            settle: 2,
            measure: 5,
        }
    } else {
        measure::Timing {
            settle: 3,
            measure: 15,
        }
    };
    let backends: Vec<Backend> = execs.iter().map(|(b, _)| *b).collect();
    let mut matrix = config::hexfem_matrix(&backends);
    let mut unavailable = Vec::new();
    if frames_available() {
        // Quick: the frame matrix on the CPU, plus one affine configuration on
        // the GPU (software adapters time nothing useful, but the GPU path's
        // error is measured on every scene); full: every backend.
        let fb: Vec<Backend> = if opts.quick {
            vec![Backend::Cpu]
        } else {
            backends.clone()
        };
        matrix.extend(config::frames_matrix(opts.quick, &fb));
        if opts.quick && backends.contains(&Backend::Gpu) {
            matrix.push(config::Config::frames(
                crate::scene::FrameType::Affine,
                8,
                crate::scene::IntegrationPoints::Count(48),
                crate::scene::Blending::Linear,
                crate::scene::StrainMeasure::Corotational,
                crate::scene::MaterialLaw::Hooke,
                Backend::Gpu,
            ));
        }
    } else {
        unavailable
            .push("frames (app::build_model refuses kind = \"frames\" in this build)".into());
    }
    let mut entries = Vec::new();
    let mut refs = serde_json::Map::new();
    let log = |s: String| {
        if opts.verbose {
            eprintln!("[bench {:6.1}s] {s}", t0.elapsed().as_secs_f64());
        }
    };
    for v in scenes::all(opts.quick)? {
        if !opts.scenes.is_empty() && !opts.scenes.iter().any(|s| v.name.contains(s.as_str())) {
            continue;
        }
        log(format!("{}: reference (finest hexfem, cpu)", v.name));
        let fem_ref = measure::measure(
            &v.reference,
            &Exec::Cpu,
            measure::Timing {
                settle: 0,
                measure: 1,
            },
            v.steps,
        );
        let fem_ref = match fem_ref {
            Ok(m) => Some(m.probes),
            Err(e) => {
                log(format!("{}: reference failed: {e}", v.name));
                None
            }
        };
        let primary = match (v.primary, &v.analytic, &fem_ref) {
            (scenes::Primary::Analytic, Some(a), _) => Some(("analytic", a.clone())),
            (_, _, Some(r)) => Some(("finest_hexfem", r.clone())),
            (_, Some(a), None) => Some(("analytic", a.clone())),
            _ => None,
        };
        refs.insert(
            v.name.clone(),
            serde_json::json!({
                "primary": primary.as_ref().map(|p| p.0),
                "reference_voxel": v.reference.volume.voxel(),
                "config_voxel": v.scene.volume.voxel(),
                "finest_hexfem": fem_ref,
                "analytic": v.analytic,
                "probes": v.scene.probes.iter().map(|p| p.point).collect::<Vec<_>>(),
            }),
        );
        for cfg in &matrix {
            let exec = &execs.iter().find(|(b, _)| *b == cfg.backend).unwrap().1;
            let scene = cfg.apply(&v.scene);
            let r = measure::measure(&scene, exec, timing, v.steps);
            let e = match r {
                Err(err) => nan_entry(&v.name, cfg, err.to_string()),
                Ok(m) => {
                    let have = m.probes.len() == v.scene.probes.len() && m.solve_error.is_none();
                    let (l2, mx) = primary
                        .as_ref()
                        .filter(|_| have)
                        .map(|(_, r)| measure::errors(&m.probes, r))
                        .unwrap_or((f64::NAN, f64::NAN));
                    let an = v
                        .analytic
                        .as_ref()
                        .filter(|_| have)
                        .map(|a| measure::errors(&m.probes, a));
                    Entry {
                        scene: v.name.clone(),
                        label: cfg.label(),
                        curve: cfg.curve(),
                        config: cfg.clone(),
                        init_ms: m.init_ms,
                        init_stages: m.init_stages,
                        ms_per_step: m.ms_per_step,
                        cg_iterations: m.cg_iterations,
                        error_l2: l2,
                        error_max: mx,
                        error_l2_analytic: an.map(|a| a.0),
                        error_max_analytic: an.map(|a| a.1),
                        solve_ms: m.solve_ms,
                        solve_cg_iterations: m.solve_cg_iterations,
                        converged: m.converged,
                        frames: m.frames,
                        integration_points: m.integration_points,
                        failed: m.solve_error.clone(),
                    }
                }
            };
            log(format!(
                "{}: {} -> {:.3} ms/step, err {:.2e}{}",
                v.name,
                e.label,
                e.ms_per_step,
                e.error_l2,
                e.failed
                    .as_ref()
                    .map(|f| format!(" FAILED: {f}"))
                    .unwrap_or_default()
            ));
            entries.push(e);
        }
    }
    let stab = if opts.stability {
        log("stability cases (full size)".into());
        Some(stability::run_all(
            &execs.iter().map(|(_, e)| e.clone()).collect::<Vec<_>>(),
            false,
        ))
    } else {
        None
    };
    let report = BenchReport {
        adapter,
        quick: opts.quick,
        references: serde_json::Value::Object(refs),
        entries,
        stability: stab,
        seconds: t0.elapsed().as_secs_f64(),
        unavailable,
    };
    write(opts, &report)?;
    log(format!("wrote {}", opts.out.display()));
    Ok(report)
}

fn write(opts: &BenchOptions, r: &BenchReport) -> Result<()> {
    let p = opts.out.join("bench.json");
    let text = serde_json::to_string_pretty(r).map_err(|e| Error::io(&p, e))?;
    crate::io::write_bytes(&p, text.as_bytes())?;
    let p = opts.out.join("bench.md");
    crate::io::write_bytes(&p, markdown(r).as_bytes())?;
    plot::write(&opts.out.join("speed_vs_error.png"), &r.entries, &r.adapter)
}

fn fmt_e(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2e}")
    } else {
        "-".into()
    }
}

/// The bench table as markdown.
pub fn markdown(r: &BenchReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# voxframe bench{}\n",
        if r.quick { " (quick)" } else { "" }
    );
    let _ = writeln!(s, "Adapter: {}\n", r.adapter);
    let _ = writeln!(
        s,
        "Error: relative L2 / max over probe displacements against the scene's primary reference \
         (three-material bar: analytic; others: finest hexfem). `an.` = against the analytic solution.\n"
    );
    let _ = writeln!(
        s,
        "| scene | config | init ms | ms/step | CG it | err L2 | err max | err L2 an. | note |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---|");
    for e in &r.entries {
        let note = match &e.failed {
            Some(f) => format!("failed: {f}"),
            None if !e.converged => "CG not converged (reported)".into(),
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.1} | {:.3} | {:.1} | {} | {} | {} | {} |",
            e.scene,
            e.label,
            e.init_ms,
            e.ms_per_step,
            e.cg_iterations,
            fmt_e(e.error_l2),
            fmt_e(e.error_max),
            e.error_l2_analytic.map(fmt_e).unwrap_or_else(|| "-".into()),
            note.replace('|', "/")
        );
    }
    for u in &r.unavailable {
        let _ = writeln!(s, "\nNot in this build: {u}");
    }
    if let Some(st) = &r.stability {
        let _ = writeln!(s, "\n## Stability (full size)\n");
        let _ = writeln!(
            s,
            "| case | backend | pass | finite | energy growth | recovery | CG | note |"
        );
        let _ = writeln!(s, "|---|---|---|---|---:|---:|---|---|");
        for o in st {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                o.case,
                o.backend,
                o.pass,
                o.finite,
                fmt_e(o.energy_growth),
                o.recovery.map(fmt_e).unwrap_or_else(|| "-".into()),
                o.cg,
                o.note.replace('|', "/")
            );
        }
    }
    let _ = writeln!(s, "\nTotal {:.1} s.", r.seconds);
    s
}
