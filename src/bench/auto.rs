//! "Model only what a scene needs": `[model] budget_ms = X` or `target_error = Y`.
//!
//! A short study at init builds each candidate discretisation of the scene's
//! model family (hexfem: levels 0..=3 that the grid allows; frames: frame type ×
//! frame count × integration points), runs it briefly (static scenes: the static
//! solve; dynamic: a few steps, timed after one settle step) and reads the
//! displacement at sample points (the scene's probes, or up to 8 material voxel
//! centres when it has none). The error of each candidate is estimated against
//! the richest candidate of the study (finest level / most frames and points),
//! as relative L2 over the sample points.
//!
//! Choice: with `budget_ms`, the most accurate candidate whose ms per step (or
//! per static solve) fits the budget, else the fastest; with `target_error`, the
//! fastest candidate whose estimated error is at most the target, else the
//! richest. Both given: the budget filters first, the target picks the fastest
//! of those meeting it. The candidates and the reason go into report.json as
//! `auto_model`.

use super::measure::errors;
use crate::app::sim::Simulation;
use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::scene::{FrameType, IntegrationPoints, ModelKind, Scene, SolverMode};
use std::time::Instant;

/// One candidate of the study.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Candidate {
    pub kind: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub levels: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_type: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integration_points: Option<String>,
    pub init_ms: f64,
    pub ms_per_step: f64,
    /// Estimated relative L2 error against the richest candidate.
    pub error: f64,
    /// Why it could not be measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed: Option<String>,
    #[serde(skip)]
    scene: Option<Scene>,
}

/// What the study chose and why (report.json `auto_model`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct AutoReport {
    pub budget_ms: Option<f64>,
    pub target_error: Option<f64>,
    pub chosen: usize,
    pub reason: String,
    pub error_reference: String,
    pub sample_points: Vec<[f64; 3]>,
    pub study_ms: f64,
    pub candidates: Vec<Candidate>,
}

/// Candidate scenes of the scene's family, cheapest first, richest last.
fn candidates(scene: &Scene) -> Vec<Candidate> {
    let mut out = Vec::new();
    let base = |s: &Scene| {
        let mut s = s.clone();
        s.model.budget_ms = None;
        s.model.target_error = None;
        s
    };
    match scene.model.kind {
        ModelKind::Hexfem => {
            for l in (0..=3u32).rev() {
                let mut s = base(scene);
                s.model.levels = l;
                s.model.strain = Some(crate::scene::StrainMeasure::Corotational);
                out.push(Candidate {
                    kind: "hexfem".into(),
                    levels: Some(l),
                    frames: None,
                    frame_type: None,
                    integration_points: None,
                    init_ms: f64::NAN,
                    ms_per_step: f64::NAN,
                    error: f64::NAN,
                    failed: None,
                    scene: Some(s),
                });
            }
        }
        ModelKind::Frames => {
            let user = scene.frames.len() as u32;
            let mut push = |t: FrameType, n: u32, ip: IntegrationPoints| {
                let mut s = base(scene);
                s.model.frame_type = t;
                s.model.frames = n.max(user).max(1);
                s.model.integration_points = ip;
                if t != FrameType::Rigid {
                    s.model.blending = crate::scene::Blending::Linear;
                }
                out.push(Candidate {
                    kind: "frames".into(),
                    levels: None,
                    frames: Some(s.model.frames),
                    frame_type: Some(format!("{t:?}").to_lowercase()),
                    integration_points: Some(match ip {
                        IntegrationPoints::Count(n) => n.to_string(),
                        IntegrationPoints::Voxels => "voxels".into(),
                    }),
                    init_ms: f64::NAN,
                    ms_per_step: f64::NAN,
                    error: f64::NAN,
                    failed: None,
                    scene: Some(s),
                });
            };
            for n in [4u32, 8, 16] {
                push(FrameType::Rigid, n, IntegrationPoints::Count(3 * n));
                push(FrameType::Affine, n, IntegrationPoints::Count(3 * n));
            }
            push(FrameType::Quadratic, 8, IntegrationPoints::Count(48));
            push(FrameType::Affine, 16, IntegrationPoints::Count(96));
            // The richest: most frames, quadratic, one point per voxel.
            push(FrameType::Quadratic, 16, IntegrationPoints::Voxels);
        }
    }
    out
}

/// Probe points, or up to 8 material voxel centres spread over the map.
fn sample_points(scene: &Scene) -> Result<Vec<[f64; 3]>> {
    if !scene.probes.is_empty() {
        return Ok(scene.probes.iter().map(|p| p.point).collect());
    }
    let g = scene.build_grid()?;
    let mat: Vec<usize> = (0..g.len()).filter(|&i| g.is_material(i)).collect();
    let k = mat.len().clamp(1, 8);
    Ok((0..k)
        .filter_map(|j| mat.get(j * mat.len() / k + mat.len() / (2 * k)))
        .map(|&i| g.centre(i))
        .collect())
}

fn probe(sim: &dyn Simulation, pts: &[[f64; 3]]) -> Vec<[f64; 3]> {
    pts.iter()
        .map(|p| sim.displacement(*p).unwrap_or([f64::NAN; 3]))
        .collect()
}

/// Runs the study and returns the scene with the chosen model keys.
pub fn choose(scene: &Scene, exec: &Exec) -> Result<(Scene, AutoReport)> {
    let t0 = Instant::now();
    let (budget, target) = (scene.model.budget_ms, scene.model.target_error);
    let pts = sample_points(scene)?;
    let mut cands = candidates(scene);
    let mut results: Vec<Option<Vec<[f64; 3]>>> = Vec::new();
    let steps = 3usize;
    for c in cands.iter_mut() {
        let s = c.scene.clone().unwrap();
        let r = (|| -> Result<(f64, f64, Vec<[f64; 3]>)> {
            let (mut sim, st) = super::measure::build(&s, exec)?;
            let init: f64 = st.values().sum();
            let mut times = Vec::new();
            match s.solver.mode {
                SolverMode::Static => {
                    let t = Instant::now();
                    sim.step(SolverMode::Static)?;
                    sim.sync()?;
                    times.push(t.elapsed().as_secs_f64() * 1e3);
                }
                SolverMode::Dynamic => {
                    for k in 0..=steps {
                        let t = Instant::now();
                        sim.step(SolverMode::Dynamic)?;
                        if let Some(g) = exec.gpu() {
                            g.wait()?;
                        }
                        if k > 0 {
                            times.push(t.elapsed().as_secs_f64() * 1e3);
                        }
                    }
                    sim.sync()?;
                }
            }
            times.sort_by(f64::total_cmp);
            Ok((init, times[times.len() / 2], probe(sim.as_ref(), &pts)))
        })();
        match r {
            Ok((i, ms, p)) => {
                c.init_ms = i;
                c.ms_per_step = ms;
                results.push(Some(p));
            }
            Err(e) => {
                c.failed = Some(e.to_string());
                results.push(None);
            }
        }
    }
    // Richest = the last candidate that ran.
    let rich = (0..cands.len())
        .rev()
        .find(|&i| results[i].is_some())
        .ok_or_else(|| {
            Error::Model(format!(
                "auto model: no candidate could run ({})",
                cands[0].failed.clone().unwrap_or_default()
            ))
        })?;
    let reference = results[rich].clone().unwrap();
    for (c, r) in cands.iter_mut().zip(&results) {
        if let Some(p) = r {
            c.error = errors(p, &reference).0;
        }
    }
    let ok: Vec<usize> = (0..cands.len())
        .filter(|&i| results[i].is_some() && cands[i].error.is_finite())
        .collect();
    let fastest = |set: &[usize]| {
        set.iter()
            .copied()
            .min_by(|&a, &b| cands[a].ms_per_step.total_cmp(&cands[b].ms_per_step))
    };
    let in_budget: Vec<usize> = match budget {
        Some(b) => ok
            .iter()
            .copied()
            .filter(|&i| cands[i].ms_per_step <= b)
            .collect(),
        None => ok.clone(),
    };
    let (chosen, reason) = match (budget, target) {
        (_, Some(t)) => {
            let meet: Vec<usize> = in_budget
                .iter()
                .copied()
                .filter(|&i| cands[i].error <= t)
                .collect();
            match fastest(&meet) {
                Some(i) => (
                    i,
                    format!(
                        "fastest candidate with estimated error {:.2e} <= target {t:e}{}",
                        cands[i].error,
                        if budget.is_some() {
                            " within the budget"
                        } else {
                            ""
                        }
                    ),
                ),
                None if budget.is_some() && !in_budget.is_empty() => {
                    let i = in_budget
                        .iter()
                        .copied()
                        .min_by(|&a, &b| cands[a].error.total_cmp(&cands[b].error))
                        .unwrap();
                    (i, "no candidate within the budget meets the target: most accurate within the budget".into())
                }
                None => (rich, "no candidate meets the target: the richest".into()),
            }
        }
        (Some(b), None) => match in_budget.iter().copied().min_by(|&x, &y| {
            cands[x]
                .error
                .total_cmp(&cands[y].error)
                .then(cands[x].ms_per_step.total_cmp(&cands[y].ms_per_step))
        }) {
            Some(i) => (
                i,
                format!(
                    "most accurate candidate within the budget ({:.3} ms <= {b} ms)",
                    cands[i].ms_per_step
                ),
            ),
            None => {
                let i = fastest(&ok).unwrap_or(rich);
                (
                    i,
                    format!(
                        "no candidate fits {b} ms: the fastest ({:.3} ms)",
                        cands[i].ms_per_step
                    ),
                )
            }
        },
        (None, None) => (rich, "no budget or target: the richest".into()),
    };
    let scene_out = cands[chosen].scene.clone().unwrap();
    let report = AutoReport {
        budget_ms: budget,
        target_error: target,
        chosen,
        reason,
        error_reference: format!(
            "candidate {rich} (the richest that ran), relative L2 over the sample points"
        ),
        sample_points: pts,
        study_ms: t0.elapsed().as_secs_f64() * 1e3,
        candidates: cands,
    };
    Ok((scene_out, report))
}
