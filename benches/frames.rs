//! Frame-model benchmark on the thesis's table 6.1 steak configurations
//! (3 frames / 10 points, 10 / 53, 20 / 140) through the real pipeline: the
//! demo steak (`assets/steak.toml`: bone, flesh, fat, 21.7k voxels) with the
//! scene's placement, shape functions and integration, only `frames` and
//! `integration_points` changed. For each: steps/s, linear solves
//! (CG iterations or factorisations) per step, with the linearised step
//! (`newton = 1`) and the scene's Newton, direct and CG solves, CPU and GPU.
//!
//! `cargo bench --bench frames` (or `cargo test --bench frames` for a quick
//! debug-profile run). `VOXFRAME_BENCH_STEPS` sets the timed steps (default 30);
//! `VOXFRAME_BENCH_ONLY="cpu 20 1 Direct"` runs only the rows whose
//! "backend frames newton solver" contains that text (for profiling).

use std::time::Instant;
use voxframe::frames::{FrameModel, LinearSolver};
use voxframe::gpu::{Exec, Gpu};
use voxframe::scene::Scene;

fn scene(nf: usize, np: usize) -> Scene {
    voxframe::bench::fixtures::steak_scene(nf, np).expect("steak scene")
}

fn model(exec: &Exec, s: &Scene, newton: usize, solver: LinearSolver) -> FrameModel {
    voxframe::bench::fixtures::frame_model(s, exec, |p| {
        p.newton_steps = newton;
        p.linear_solver = solver;
    })
    .expect("frame model")
}

fn run(
    exec: &Exec,
    label: &str,
    nf: usize,
    np: usize,
    newton: usize,
    solver: LinearSolver,
    steps: usize,
) {
    let key = format!("{} {nf} {newton} {solver:?}", &label[..3]);
    if std::env::var("VOXFRAME_BENCH_ONLY").is_ok_and(|f| !key.contains(&f)) {
        return;
    }
    let s = scene(nf, np);
    let mut m = model(exec, &s, newton, solver);
    m.step().expect("warm-up step");
    let t1 = Instant::now();
    let (mut cg, mut fac, mut newt) = (0, 0, 0);
    for _ in 0..steps {
        let r = m.step().expect("step").cg;
        cg += r.iterations;
        fac += r.factorizations;
        newt += r.newton_iterations;
    }
    // GPU steps keep the state on the device: the timing includes one read back.
    m.sync().expect("sync");
    let dt = t1.elapsed().as_secs_f64();
    println!(
        "{label:<28} {nf:>2} frames {:>3} points {:>5} samples {:>4.1} infl/sample | newton {newton:>2} {:<6} | {:>8.1} steps/s | {:>6.1} CG it/step {:>5.2} fact/step {:>5.2} newton it/step",
        m.samples.points.len(),
        m.samples.samples.len(),
        m.samples.samples.iter().map(|s| s.influences.len()).sum::<usize>() as f64
            / m.samples.samples.len().max(1) as f64,
        format!("{solver:?}"),
        steps as f64 / dt,
        cg as f64 / steps as f64,
        fac as f64 / steps as f64,
        newt as f64 / steps as f64,
    );
}

fn main() {
    let steps: usize = std::env::var("VOXFRAME_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let newton = scene(3, 10).solver.step_newton_iterations as usize;
    let gpu = Gpu::new().ok().map(std::sync::Arc::new);
    for (nf, np) in [(3, 10), (10, 53), (20, 140)] {
        for n in [1, newton] {
            for solver in [LinearSolver::Direct, LinearSolver::Cg] {
                run(&Exec::Cpu, "cpu", nf, np, n, solver, steps);
            }
        }
        if let Some(gp) = &gpu {
            let label = format!("gpu {} ({})", gp.info.name, gp.backend_name());
            run(
                &Exec::Gpu(gp.clone()),
                &label,
                nf,
                np,
                1,
                LinearSolver::Cg,
                steps,
            );
        }
    }
}
