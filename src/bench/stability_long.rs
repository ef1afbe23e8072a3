//! Long dynamic runs of the frame model (issue #13, item 5): every shipped
//! scene (`assets/*.toml`, static ones run dynamically) and the combined hard
//! case (stiffness contrast, ν = 0.49 and dt = 0.1 s in one scene), tracked
//! step by step for
//!
//! - **energy**: the total energy ([`Simulation::energy`]) never rises above
//!   its running minimum by more than [`ENERGY_TOL`] of its scale
//!   ([`super::stability::energy_growth`]);
//! - **frames**: no frame's linear part falls below [`MIN_DET`] of its rest
//!   determinant (1: frames start at the identity).
//!
//! `tests/stability_long.rs` runs short CI variants; the 2000-step runs
//! (release) are behind `VOXFRAME_LONG=1` there.

use super::stability::ENERGY_TOL;
use crate::app::frames::{shapes, FrameSim};
use crate::app::sim::Simulation;
use crate::error::{Error, Result};
use crate::frames::FrameType;
use crate::gpu::Exec;
use crate::scene::{Scene, SolverMode};

/// Smallest allowed `det L / det L̄` of a frame's linear part.
pub const MIN_DET: f64 = 0.2;

/// The result of one long run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct LongRun {
    pub case: String,
    pub backend: String,
    pub steps: usize,
    /// Largest rise above the running minimum / energy scale.
    pub energy_growth: f64,
    pub net_energy_growth: f64,
    /// Smallest `det L` over frames and steps.
    pub min_det: f64,
    /// Dense factorisations and CG iterations per step (CPU direct / CG).
    pub factorizations_per_step: f64,
    pub cg_per_step: f64,
    pub seconds: f64,
    /// Total energy (J) at the first steps and the last.
    pub energy: Vec<f64>,
}

impl LongRun {
    /// Energy within [`ENERGY_TOL`] and frames above [`MIN_DET`].
    pub fn pass(&self) -> bool {
        self.energy_growth <= ENERGY_TOL && self.min_det >= MIN_DET
    }
}

/// A shipped scene (`assets/<file>`), switched to dynamic mode.
pub fn asset(file: &str) -> Result<Scene> {
    let mut s = Scene::from_file(format!("{}/assets/{file}", env!("CARGO_MANIFEST_DIR")))?;
    s.solver.mode = SolverMode::Dynamic;
    Ok(s)
}

/// Every shipped scene: `assets/*.toml` and `assets/*/*.toml`.
pub fn asset_files() -> Vec<String> {
    let root = format!("{}/assets", env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    let toml = |p: &std::path::Path| p.extension().is_some_and(|e| e == "toml");
    for e in std::fs::read_dir(&root).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            for f in std::fs::read_dir(&p).into_iter().flatten().flatten() {
                if toml(&f.path()) {
                    let dir = p.file_name().unwrap_or_default().to_string_lossy();
                    out.push(format!("{dir}/{}", f.file_name().to_string_lossy()));
                }
            }
        } else if toml(&p) {
            out.push(e.file_name().to_string_lossy().into_owned());
        }
    }
    out.sort();
    out
}

/// The combined hard case: a soft bar (E = 1e5, ν = 0.49, 15 × 3 × 3
/// voxels of 1 cm) whose middle third is `contrast` times stiffer, held at
/// x = 0 and released under gravity with dt = 0.1 s; 6 affine frames, the
/// default integration, `newton` Newton iterations per step.
pub fn combined_hard(contrast: f64, newton: u32) -> Result<Scene> {
    Scene::from_str(
        &format!(
            "name = \"combined_hard\"\n[volume]\nshape = \"box\"\nsize = [0.15, 0.03, 0.03]\nvoxel = 0.01\n\
             [material]\nyoung = 1e5\npoisson = 0.49\ndensity = 1000.0\n\
             [[material.label]]\nvalue = 2\nyoung = {}\npoisson = 0.49\ndensity = 1000.0\n\
             [[material.region]]\nbox = [[0.05, 0.0, 0.0], [0.1, 0.03, 0.03]]\nlabel = 2\n\
             [model]\nkind = \"frames\"\nframe_type = \"affine\"\nframes = 6\nstrain = \"corotational\"\n\
             [surface]\nsmooth_iterations = 0\n\
             [solver]\ndt = 0.1\ngravity = [0.0, -9.81, 0.0]\nstep_newton_iterations = {newton}\n\
             [[fixed]]\nbox = [[-1.0, -1.0, -1.0], [0.0101, 1.0, 1.0]]\n",
            1e5 * contrast
        ),
        "<combined hard case>",
    )
}

/// Builds the frame simulation of `scene` on `exec` (as [`crate::app::build_model`]).
pub fn build(scene: &Scene, exec: &Exec) -> Result<FrameSim> {
    let mut p = crate::app::init(scene, exec)?;
    let sh = shapes(scene, exec, &p.grid, &p.lame.compliance, &mut p.stages)?;
    FrameSim::build(scene, exec, &p.grid, sh, &[])
}

/// Smallest determinant of the frames' linear parts (affine / quadratic:
/// columns 1–3 of A; rigid frames are rotations: 1).
pub fn min_det(sim: &FrameSim) -> f64 {
    let st = &sim.model.state;
    if st.ty == FrameType::Rigid {
        return 1.0;
    }
    let d = st.d();
    (0..st.len())
        .map(|i| {
            let a = &st.a[i * 3 * d..(i + 1) * 3 * d];
            let c = |k: usize| glam::DVec3::new(a[k], a[d + k], a[2 * d + k]);
            glam::DMat3::from_cols(c(1), c(2), c(3)).determinant()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Runs `steps` dynamic steps of `scene` on `exec`, reading the state back
/// after each (GPU) to track energy and frames.
pub fn run(case: &str, scene: &Scene, exec: &Exec, steps: usize) -> Result<LongRun> {
    run_with(case, scene, exec, steps, |_| {})
}

/// [`run`] with the built simulation adjusted by `tweak` first (diagnosis:
/// e.g. the model's parameters).
pub fn run_with(
    case: &str,
    scene: &Scene,
    exec: &Exec,
    steps: usize,
    tweak: impl FnOnce(&mut FrameSim),
) -> Result<LongRun> {
    let t0 = std::time::Instant::now();
    let mut sim = build(scene, exec)?;
    tweak(&mut sim);
    let mut es = vec![sim.energy()?];
    let mut det = min_det(&sim);
    let (mut fac, mut cg) = (0usize, 0usize);
    for k in 0..steps {
        let r = sim.model.step()?;
        fac += r.cg.factorizations;
        cg += r.cg.iterations;
        sim.sync()?;
        let e = sim.energy()?;
        if !e.is_finite() {
            return Err(Error::Model(format!(
                "{case}: energy not finite at step {k}"
            )));
        }
        es.push(e);
        det = det.min(min_det(&sim));
    }
    let (growth, net) = super::stability::energy_growth(&es);
    Ok(LongRun {
        case: case.into(),
        backend: match exec {
            Exec::Cpu => "cpu".into(),
            Exec::Gpu(g) => format!("{} ({})", g.info.name, g.backend_name()),
        },
        steps,
        energy_growth: growth,
        net_energy_growth: net,
        min_det: det,
        factorizations_per_step: fac as f64 / steps.max(1) as f64,
        cg_per_step: cg as f64 / steps.max(1) as f64,
        seconds: t0.elapsed().as_secs_f64(),
        energy: es.iter().take(8).chain(es.last()).copied().collect(),
    })
}
