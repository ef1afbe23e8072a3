//! Stability cases of the frame model (issue "stability"), through the same
//! [`Simulation`] the run loop drives, with the same pass criteria as the
//! hexfem cases in [`super::stability`]:
//!
//! - **few voxels per cell**: many affine frames in a small bar, so each
//!   frame's Voronoi cell holds only a handful of voxels (badly conditioned
//!   mass and stiffness blocks), released under gravity with one end held;
//! - **drop onto fixed frames**: a bar whose middle frames are held (the
//!   frames inside a fixed region), falling under gravity around them.
//!
//! Each runs dynamic steps, tracks the total energy ([`Simulation::energy`]),
//! and compares the final shape with a static solve of the same scene.

use super::stability::{Outcome, ENERGY_TOL};
use crate::app::sim::Simulation;
use crate::error::Result;
use crate::gpu::Exec;
use crate::scene::{Scene, SolverMode};

/// A bar `n × 3 × 3` voxels of 1 cm, `frames` affine frames, integration over
/// every voxel, held by the voxels inside `fixed` (a box, metres).
fn bar_scene(n: usize, frames: usize, fixed: [[f64; 3]; 2], dt: f64) -> Result<Scene> {
    let l = n as f64 * 0.01;
    Scene::from_str(
        &format!(
            "name = \"frames_stability\"\n[volume]\nshape = \"box\"\nsize = [{l}, 0.03, 0.03]\nvoxel = 0.01\n\
             [material]\nyoung = 1e5\npoisson = 0.3\ndensity = 1000.0\n\
             [model]\nkind = \"frames\"\nframe_type = \"affine\"\nframes = {frames}\n\
             integration_points = \"voxels\"\nstrain = \"corotational\"\n\
             [surface]\nsmooth_iterations = 0\n\
             [solver]\ndt = {dt}\ngravity = [0.0, -9.81, 0.0]\nrayleigh_mass = 2.0\n\
             cg_iterations = 2000\ncg_tolerance = 1e-8\nnewton_iterations = 30\n\
             [[fixed]]\nbox = [[{}, {}, {}], [{}, {}, {}]]\n",
            fixed[0][0], fixed[0][1], fixed[0][2], fixed[1][0], fixed[1][1], fixed[1][2]
        ),
        "<frames stability>",
    )
}

fn build(scene: &Scene, exec: &Exec) -> Result<Box<dyn Simulation>> {
    let mut p = crate::app::init(scene, exec)?;
    crate::app::build_model(scene, exec, &mut p, &[])
}

/// Runs `steps` dynamic steps and compares with the static equilibrium at the
/// points `probes` (relative to the largest static displacement, within `tol`).
fn run_case(
    case: &str,
    scene: &Scene,
    exec: &Exec,
    steps: usize,
    probes: &[[f64; 3]],
    tol: f64,
    note: &str,
) -> Result<Outcome> {
    let t0 = std::time::Instant::now();
    let mut stat = build(scene, &Exec::Cpu)?;
    // A static solve that ends unconverged is no reference.
    let sr = stat.step(SolverMode::Static).and_then(|i| {
        if i.converged {
            Ok(i)
        } else {
            Err(crate::Error::Model(format!(
                "static Newton not converged (residual {:.1e})",
                i.residual
            )))
        }
    });
    let mut sim = build(scene, exec)?;
    let used = format!(
        "{} frames used{}",
        sim.frames(),
        sim.extra()["placement_warnings"]
            .as_array()
            .filter(|w| !w.is_empty())
            .map(|w| format!(" ({})", w[0].as_str().unwrap_or("")))
            .unwrap_or_default()
    );
    let mut es = vec![sim.energy()?];
    let (mut finite, mut not_conv, mut honest, mut error) = (es[0].is_finite(), 0, true, None);
    let mut done = 0;
    for _ in 0..steps {
        match sim.step(SolverMode::Dynamic) {
            Ok(info) => {
                done += 1;
                if !info.converged {
                    not_conv += 1;
                }
                if !info.residual.is_finite() && info.converged {
                    honest = false;
                }
            }
            Err(e) => {
                honest = e.to_string().contains("not converged");
                error = Some(e.to_string());
                break;
            }
        }
        sim.sync()?;
        let e = sim.energy()?;
        if !e.is_finite() {
            finite = false;
            break;
        }
        es.push(e);
    }
    let (growth, net) = super::stability::energy_growth(&es);
    let recovery = match &sr {
        Ok(_) => {
            let (mut d, mut s) = (0.0f64, 0.0f64);
            for p in probes {
                let (Some(a), Some(b)) = (sim.displacement(*p), stat.displacement(*p)) else {
                    continue;
                };
                let dd = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
                let bn = (0..3).map(|k| b[k] * b[k]).sum::<f64>().sqrt();
                if !dd.is_finite() {
                    finite = false;
                }
                d = d.max(dd);
                s = s.max(bn);
            }
            Some(d / s.max(1e-300))
        }
        Err(_) => None,
    };
    let cg = match (&error, not_conv) {
        (Some(e), _) => e.clone(),
        (None, 0) => "converged".into(),
        (None, k) => format!("reported: {k} of {done} solves not converged"),
    };
    let rec_ok = recovery.map(|r| r <= tol).unwrap_or(false);
    Ok(Outcome {
        case: case.into(),
        backend: match exec {
            Exec::Cpu => "cpu".into(),
            Exec::Gpu(g) => g.info.name.clone(),
        },
        pass: finite && growth <= ENERGY_TOL && rec_ok && honest && error.is_none(),
        finite,
        energy_growth: growth,
        net_energy_growth: net,
        recovery,
        recovery_tolerance: Some(tol),
        cg,
        cg_honest: honest,
        steps: done,
        seconds: t0.elapsed().as_secs_f64(),
        note: format!(
            "{note}; {used}; recovery = max probe |u - u_static| / max |u_static| after {done} steps{}",
            sr.err()
                .map(|e| format!(" (static reference failed: {e})"))
                .unwrap_or_default()
        ),
        energy: es.iter().take(8).chain(es.last()).copied().collect(),
    })
}

fn bar_probes(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .step_by(2)
        .map(|i| [(i as f64 + 0.5) * 0.01, 0.015, 0.015])
        .collect()
}

/// 12 affine frames asked for in a 13 × 3 × 3 bar (117 voxels: under 10 voxels
/// per cell), held at x = 0, settling under gravity over `steps` steps of
/// 0.01 s. Uncapped, this model is twice too soft and its static Newton does not
/// converge; [`crate::app::frames::frame_budget`] caps it at 6 frames.
pub fn few_voxels_per_cell(exec: &Exec, steps: usize) -> Result<Outcome> {
    let n = 13;
    let s = bar_scene(n, 12, [[-1.0, -1.0, -1.0], [0.0101, 1.0, 1.0]], 0.01)?;
    run_case(
        "frames_few_voxels",
        &s,
        exec,
        steps,
        &bar_probes(n),
        0.05,
        "12 affine frames, 117 voxels (< 10 per cell), held at x = 0",
    )
}

/// 7 affine frames in a 15 × 3 × 3 bar whose middle voxels are held: the frames
/// there are fixed and the two halves fall around them.
pub fn drop_onto_fixed_frames(exec: &Exec, steps: usize) -> Result<Outcome> {
    let n = 15;
    let s = bar_scene(n, 7, [[0.06, -1.0, -1.0], [0.09, 1.0, 1.0]], 0.01)?;
    run_case(
        "frames_drop_onto_fixed",
        &s,
        exec,
        steps,
        &bar_probes(n),
        0.05,
        "7 affine frames, the middle ones held (fixed region x in [0.06, 0.09])",
    )
}
