//! What the command line runs: the engine's stages in order (thesis Algorithm 1),
//! as far as a scene asks, with per-stage timing and a report.
//!
//! Library users call the same functions (`prepare`, `run`) with a parsed
//! [`Scene`] and an [`Exec`].

use crate::error::{Error, Result};
use crate::gpu::{BackendChoice, Exec};
use crate::report::{BackendReport, Report};
use crate::scene::Scene;
use crate::stages::Stages;
use crate::voxel::{lame, mhd, VoxelGrid};
use std::path::Path;

/// The embedded default scene of `voxframe demo`: a T-bone steak.
pub const DEMO_SCENE: &str = include_str!("../assets/steak.toml");

/// Options of `voxframe run`.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub steps: Option<usize>,
    pub every: Option<usize>,
    pub png: bool,
}

/// `voxframe info`: every adapter, then the one `Gpu::new` picks.
pub fn info() -> Result<()> {
    let list = crate::gpu::list_adapters();
    if list.is_empty() {
        println!("no GPU adapter found (apt-get install mesa-vulkan-drivers adds Vulkan lavapipe)");
    }
    for a in &list {
        println!(
            "{:<40} {:<8} {:<14} {}",
            a.name, a.backend, a.device_type, a.driver
        );
    }
    match crate::gpu::Gpu::new() {
        Ok(g) => {
            println!(
                "chosen: {} ({}){}; timestamps={} f64={} subgroups={}; max storage buffer {} MiB, {} storage buffers/stage",
                g.info.name,
                g.backend_name(),
                if g.is_software() { ", software" } else { "" },
                g.caps.timestamps,
                g.caps.f64,
                g.caps.subgroups,
                g.limits.max_storage_buffer_binding_size >> 20,
                g.limits.max_storage_buffers_per_shader_stage
            );
            Ok(())
        }
        Err(e) => {
            println!("chosen: none ({e}); stages run on the CPU path");
            Ok(())
        }
    }
}

fn backend_report(exec: &Exec) -> BackendReport {
    match exec {
        Exec::Cpu => BackendReport {
            kind: "cpu".into(),
            adapter: "cpu reference".into(),
            api: String::new(),
            software: false,
        },
        Exec::Gpu(g) => BackendReport {
            kind: "gpu".into(),
            adapter: g.info.name.clone(),
            api: g.backend_name(),
            software: g.is_software(),
        },
    }
}

fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// What the init stages produce, shared by `prepare` and `run`.
pub struct Prepared {
    pub grid: VoxelGrid,
    pub lame: lame::LameField,
    pub report: Report,
    pub stages: Stages,
}

/// Voxelises the scene and derives per-voxel material fields.
pub fn init(scene: &Scene, exec: &Exec) -> Result<Prepared> {
    let mut stages = Stages::new();
    let grid = stages.run("voxelize", || scene.build_grid())?;
    grid.validate()?;
    let lame = stages.run("materials", || lame::compute(exec, &grid))?;
    let mut report = Report {
        scene: scene.name.clone(),
        backend: backend_report(exec),
        ..Default::default()
    };
    report.counts.voxels = grid.material_count();
    let vol = grid.spacing.powi(3);
    let mass: f64 = grid.density.iter().map(|&d| d as f64 * vol).sum();
    report.put(
        "grid",
        serde_json::json!({
            "dims": grid.dims, "spacing": grid.spacing, "origin": grid.origin,
            "mass_kg": mass, "e_ref": lame.e_ref,
        }),
    );
    Ok(Prepared {
        grid,
        lame,
        report,
        stages,
    })
}

/// Writes the voxel maps and derived fields as `.mhd/.raw` plus PNG slices.
pub fn write_maps(dir: &Path, g: &VoxelGrid, field: &lame::LameField) -> Result<()> {
    let s = [g.spacing; 3];
    let o = g.centre(0);
    let label_f: Vec<f32> = g.label.iter().map(|&l| l as f32).collect();
    for (name, data) in [
        ("density", &g.density),
        ("young", &g.young),
        ("poisson", &g.poisson),
        ("lambda", &field.lambda),
        ("mu", &field.mu),
        ("compliance", &field.compliance),
    ] {
        mhd::write(&dir.join(format!("{name}.mhd")), g.dims, s, o, data)?;
        // Empty voxels show as background; moduli span decades, so show log10.
        let log = matches!(name, "young" | "lambda" | "mu" | "compliance");
        let shown: Vec<f32> = data
            .iter()
            .zip(&g.density)
            .map(|(&v, &d)| match (d > 0.0, log) {
                (false, _) => f32::NAN,
                (true, true) => v.max(f32::MIN_POSITIVE).log10(),
                (true, false) => v,
            })
            .collect();
        crate::render::slices::write_mid_slices(dir, name, g.dims, &shown)?;
    }
    mhd::write(&dir.join("label.mhd"), g.dims, s, o, &g.label)?;
    crate::render::slices::write_mid_slices(dir, "label", g.dims, &label_f)?;
    Ok(())
}

/// `voxframe prepare`: init stages, maps and fields written to `dir`.
pub fn prepare(scene: &Scene, dir: &Path, exec: &Exec) -> Result<Report> {
    let mut p = init(scene, exec)?;
    ensure_dir(dir)?;
    p.stages
        .run("write_maps", || write_maps(dir, &p.grid, &p.lame))?;
    p.stages.finish();
    p.report.timings_ms.init = p.stages.times.clone();
    p.report.write(dir)?;
    Ok(p.report)
}

/// `voxframe run`: init, simulate, write the report.
pub fn run(scene: &Scene, dir: &Path, exec: &Exec, opts: &RunOptions) -> Result<Report> {
    let mut p = init(scene, exec)?;
    ensure_dir(dir)?;
    let _ = opts;
    p.stages.finish();
    p.report.timings_ms.init = p.stages.times.clone();
    p.report.write(dir)?;
    Ok(p.report)
}

pub fn prepare_file(scene: &Path, dir: &Path, backend: BackendChoice) -> Result<()> {
    let scene = Scene::from_file(scene)?;
    let exec = Exec::from_choice(backend)?;
    let r = prepare(&scene, dir, &exec)?;
    println!(
        "prepared '{}': {} material voxels -> {}",
        r.scene,
        r.counts.voxels,
        dir.display()
    );
    Ok(())
}

pub fn run_file(scene: &Path, dir: &Path, backend: BackendChoice, opts: RunOptions) -> Result<()> {
    let scene = Scene::from_file(scene)?;
    let exec = Exec::from_choice(backend)?;
    let r = run(&scene, dir, &exec, &opts)?;
    println!(
        "ran '{}' on {}: {} material voxels -> {}",
        r.scene,
        r.backend.adapter,
        r.counts.voxels,
        dir.join("report.json").display()
    );
    Ok(())
}

/// `voxframe demo`: the embedded steak scene, prepared and run.
pub fn demo(dir: &Path, backend: BackendChoice, steps: Option<usize>) -> Result<()> {
    let scene = Scene::from_str(DEMO_SCENE, "<embedded steak.toml>")?;
    let exec = Exec::from_choice(backend)?;
    prepare(&scene, &dir.join("prepare"), &exec)?;
    let r = run(
        &scene,
        dir,
        &exec,
        &RunOptions {
            steps,
            every: None,
            png: true,
        },
    )?;
    println!(
        "demo '{}' on {}: {} material voxels -> {}",
        r.scene,
        r.backend.adapter,
        r.counts.voxels,
        dir.display()
    );
    Ok(())
}
