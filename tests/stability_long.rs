//! Long dynamic runs of the frame model (issue #13, item 5; criteria in
//! `voxframe::bench::stability_long`): every shipped scene and the combined
//! hard case, energy never rising by more than 1% of its scale and no frame
//! below a fifth of its rest determinant.
//!
//! CI runs short variants: 200 CPU steps and 2 GPU steps per shipped scene
//! (a GPU steak step costs ~12 s on lavapipe: its Newton is 20 fixed full
//! steps of up to 200 CG iterations). `VOXFRAME_LONG=1 cargo test --release
//! --test stability_long -- --nocapture` runs the 2000-step runs the issue
//! asks for, CPU and GPU (hours on a software adapter);
//! `VOXFRAME_LONG_ONLY=beam.toml,steak.toml` runs only those scenes.
//!
//! The combined hard case passes on both (issue #13 item 5; cause and fix
//! in docs/bench/frames_accuracy.md, "Energy in the combined hard case");
//! the GPU runs 4 steps in CI (~35 s on lavapipe: 20 Newton iterations of
//! up to 200 CG iterations each per step).

mod common;
use voxframe::bench::stability::ENERGY_TOL;
use voxframe::bench::stability_long::{self as sl, LongRun, MIN_DET};
use voxframe::gpu::Exec;

/// The shipped scenes, or those `VOXFRAME_LONG_ONLY` names.
fn scenes() -> Vec<String> {
    let only = std::env::var("VOXFRAME_LONG_ONLY").unwrap_or_default();
    sl::asset_files()
        .into_iter()
        .filter(|f| only.is_empty() || only.split(',').any(|o| o == f))
        .collect()
}

fn long() -> bool {
    std::env::var("VOXFRAME_LONG").as_deref() == Ok("1")
}

fn check(r: &LongRun) {
    eprintln!(
        "{:<24} {:<40} steps={} growth={:.2e} net={:.2e} min_det={:.3} fact/step={:.2} cg/step={:.1} {:.1}s | E {}",
        r.case, r.backend, r.steps, r.energy_growth, r.net_energy_growth, r.min_det,
        r.factorizations_per_step, r.cg_per_step, r.seconds,
        r.energy.iter().map(|e| format!("{e:.4e}")).collect::<Vec<_>>().join(" ")
    );
    assert!(
        r.energy_growth <= ENERGY_TOL,
        "{} ({}): energy rose by {:.3e} of its scale",
        r.case,
        r.backend,
        r.energy_growth
    );
    assert!(
        r.min_det >= MIN_DET,
        "{} ({}): a frame's linear part fell to det {:.3}",
        r.case,
        r.backend,
        r.min_det
    );
}

/// Steps per shipped scene: 2000 with `VOXFRAME_LONG=1`, else CI's `ci`.
fn steps(ci: usize) -> usize {
    if long() {
        2000
    } else {
        ci
    }
}

#[test]
fn shipped_scenes_cpu() {
    assert!(
        sl::asset_files().len() >= 3,
        "assets: {:?}",
        sl::asset_files()
    );
    for f in scenes() {
        let s = sl::asset(&f).unwrap();
        check(&sl::run(&f, &s, &Exec::Cpu, steps(200)).unwrap());
    }
}

#[test]
fn shipped_scenes_gpu() {
    let Some(g) = common::gpu() else { return };
    for f in scenes() {
        let s = sl::asset(&f).unwrap();
        check(&sl::run(&f, &s, &Exec::Gpu(g.gpu.clone()), steps(2)).unwrap());
    }
}

/// Contrast 1e9, ν = 0.49, dt = 0.1 s together: backward Euler adds no energy.
#[test]
fn combined_hard_case_cpu() {
    for c in [1e9, 1e13] {
        let s = sl::combined_hard(c, 20).unwrap();
        check(&sl::run(&format!("combined_{c:.0e}"), &s, &Exec::Cpu, 20).unwrap());
    }
}

#[test]
fn combined_hard_case_gpu() {
    let Some(g) = common::gpu() else { return };
    let s = sl::combined_hard(1e9, 20).unwrap();
    check(&sl::run("combined_1e9", &s, &Exec::Gpu(g.gpu.clone()), steps(4)).unwrap());
}

/// Diagnosis harness (`VOXFRAME_TRACE=1`, `--nocapture`): per-step energies
/// of the combined hard case and their parts, CPU.
#[test]
fn combined_hard_trace() {
    if std::env::var("VOXFRAME_TRACE").as_deref() != Ok("1") {
        return;
    }
    let c: f64 = std::env::var("TRACE_CONTRAST")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e9);
    let n: usize = std::env::var("TRACE_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let rot = std::env::var("TRACE_ROT").as_deref() != Ok("0");
    let s = sl::combined_hard(c, 20).unwrap();
    let exec = if std::env::var("TRACE_GPU").as_deref() == Ok("1") {
        let Some(g) = common::gpu() else { return };
        Exec::Gpu(g.gpu.clone())
    } else {
        Exec::Cpu
    };
    let mut sim = sl::build(&s, &exec).unwrap();
    sim.model.params.rotating_update = rot;
    let m = &sim.model;
    eprintln!(
        "frames {:?} fixed {:?} dt {} ray {} {} newton {} tol {} ls {} rot {}",
        m.state.rest,
        m.fixed,
        m.params.dt,
        m.params.rayleigh_mass,
        m.params.rayleigh_stiffness,
        m.params.newton_steps,
        m.params.newton_tolerance,
        m.params.newton_line_search,
        m.params.rotating_update
    );
    for k in 0..=n {
        if k > 0 {
            let r = sim.model.step().unwrap();
            sim.model.sync().unwrap();
            eprint!(
                "  newton {} fact {} cg {} ",
                r.cg.newton_iterations, r.cg.factorizations, r.cg.iterations
            );
        }
        if k > 0 && std::env::var("TRACE_CMP").is_ok() {
            let (_, wg) = sim.model.forces_gpu().unwrap();
            let fg = sim.model.deformation_gradients_gpu().unwrap();
            let (_, wh) = sim.model.forces();
            let fh = sim.model.deformation_gradients();
            let df = fg
                .iter()
                .zip(&fh)
                .map(|(a, b)| {
                    (*a - *b)
                        .to_cols_array()
                        .iter()
                        .fold(0.0f64, |m, v| m.max(v.abs()))
                })
                .fold(0.0, f64::max);
            eprintln!("  cmp: W gpu {wg:.6e} host {wh:.6e}; max |F_gpu - F_host| {df:.3e}");
        }
        let m = &sim.model;
        let (ke, w, pg) = (m.kinetic_energy(), m.strain_energy(), m.potential_energy());
        eprintln!(
            "step {k:3} E {:+.6e} KE {:.6e} W {:.6e} Pg {:+.6e} det {:.4}",
            ke + w + pg,
            ke,
            w,
            pg,
            sl::min_det(&sim)
        );
    }
}
