//! Measuring one configuration on one scene: init time per stage, ms per step
//! (median after a settle phase), CG iterations, and probe displacements.

use crate::app::sim::Simulation;
use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::scene::{Scene, SolverMode};
use std::collections::BTreeMap;
use std::time::Instant;

/// How long to measure.
#[derive(Clone, Copy, Debug)]
pub struct Timing {
    /// Dynamic steps run before timing starts (first solves are slower: cold
    /// caches, pipeline creation, large initial residuals).
    pub settle: usize,
    /// Timed dynamic steps; the median is reported.
    pub measure: usize,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            settle: 2,
            measure: 5,
        }
    }
}

/// What one run of a configuration measured.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Measured {
    /// Init stages (ms): voxelize, materials, model (and the model's own stages
    /// when it reports them under `extra().timings_ms`).
    pub init_stages: BTreeMap<String, f64>,
    pub init_ms: f64,
    pub ms_per_step: f64,
    /// Mean CG iterations per timed step.
    pub cg_iterations: f64,
    /// Whether every solve converged (an unconverged CG that is an error stops
    /// the run and is reported as the entry's `failed`).
    pub converged: bool,
    /// Static scenes: CG iterations and wall time of the static solve.
    pub solve_cg_iterations: usize,
    pub solve_ms: f64,
    /// Probe displacements at the end (after the static solve, or after the
    /// scene's dynamic steps).
    pub probes: Vec<[f64; 3]>,
    pub frames: usize,
    pub integration_points: usize,
    pub model: serde_json::Value,
    /// The static solve's error (timing is still valid).
    pub solve_error: Option<String>,
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

fn wait(exec: &Exec) -> Result<()> {
    if let Some(g) = exec.gpu() {
        g.wait()?;
    }
    Ok(())
}

/// Builds `scene`'s model through the run pipeline's `build_model`, timing
/// each init stage.
pub fn build(scene: &Scene, exec: &Exec) -> Result<(Box<dyn Simulation>, BTreeMap<String, f64>)> {
    let mut p = crate::app::init(scene, exec)?;
    let sim = crate::app::build_model(scene, exec, &mut p, &[])?;
    wait(exec)?;
    p.stages.finish();
    let mut stages = p.stages.times.clone();
    if let Some(t) = sim.extra().get("timings_ms").and_then(|t| t.as_object()) {
        for (k, v) in t {
            if let Some(x) = v.as_f64() {
                stages.insert(format!("model.{k}"), x);
            }
        }
    }
    Ok((sim, stages))
}

/// Runs `scene` as configured. Timing: a fresh model from rest takes
/// `settle + measure` dynamic steps (at least `dyn_steps`). Static scenes then
/// solve for equilibrium on a second fresh model (from rest, so the timed steps
/// cannot spoil Newton's start); dynamic scenes read the probes after the steps.
/// A failed static solve keeps the timing and is returned in `solve_error`.
pub fn measure(scene: &Scene, exec: &Exec, timing: Timing, dyn_steps: usize) -> Result<Measured> {
    let (mut sim, init_stages) = build(scene, exec)?;
    let init_ms = init_stages
        .iter()
        .filter(|(k, _)| !k.starts_with("model."))
        .map(|(_, v)| v)
        .sum();
    let mut out = Measured {
        init_stages,
        init_ms,
        converged: true,
        frames: sim.frames(),
        integration_points: sim.integration_points(),
        model: sim.extra(),
        ..Default::default()
    };
    let mut times = Vec::new();
    let mut cg = 0usize;
    let total = (timing.settle + timing.measure).max(dyn_steps);
    for k in 0..total {
        let t = Instant::now();
        let info = sim.step(SolverMode::Dynamic)?;
        wait(exec)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        out.converged &= info.converged;
        if k >= timing.settle && times.len() < timing.measure {
            times.push(ms);
            cg += info.cg_iterations;
        }
    }
    out.cg_iterations = cg as f64 / times.len().max(1) as f64;
    out.ms_per_step = median(&mut times);
    sim.sync()?;
    if scene.solver.mode == SolverMode::Static {
        let (s2, _) = build(scene, exec)?;
        sim = s2;
        let t = Instant::now();
        match sim.step(SolverMode::Static) {
            Ok(info) => {
                wait(exec)?;
                out.solve_ms = t.elapsed().as_secs_f64() * 1e3;
                out.solve_cg_iterations = info.cg_iterations;
                out.converged &= info.converged;
                sim.sync()?;
            }
            Err(e) => {
                out.solve_error = Some(e.to_string());
                out.converged = false;
                return Ok(out);
            }
        }
    }
    for p in &scene.probes {
        let d = sim
            .displacement(p.point)
            .ok_or_else(|| Error::Model(format!("probe {:?} outside the model", p.point)))?;
        if d.iter().any(|x| !x.is_finite()) {
            out.solve_error = Some(format!("probe '{}' is not finite", p.name));
            out.probes.clear();
            return Ok(out);
        }
        out.probes.push(d);
    }
    Ok(out)
}

/// Relative L2 error over all probe displacement components,
/// `‖u − u_ref‖ / ‖u_ref‖`, and the largest probe error relative to the largest
/// reference displacement, `max_i |u_i − u_ref,i| / max_i |u_ref,i|`.
pub fn errors(u: &[[f64; 3]], reference: &[[f64; 3]]) -> (f64, f64) {
    let norm = |a: &[f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let diff: Vec<f64> = u
        .iter()
        .zip(reference)
        .map(|(a, b)| norm(&[a[0] - b[0], a[1] - b[1], a[2] - b[2]]))
        .collect();
    let l2 = diff.iter().map(|d| d * d).sum::<f64>().sqrt()
        / reference
            .iter()
            .map(|r| norm(r).powi(2))
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE);
    let max = diff.iter().cloned().fold(0.0, f64::max)
        / reference
            .iter()
            .map(norm)
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
    (l2, max)
}
