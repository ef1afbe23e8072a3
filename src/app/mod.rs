//! What the command line runs: the engine's stages in order (thesis Algorithm 1),
//! as far as a scene asks, with per-stage timing and a report.
//!
//! Library users call the same functions (`prepare`, `run`) with a parsed
//! [`Scene`] and an [`Exec`].

use crate::cut::select::{CutTool, PressureLaw};
use crate::error::{Error, Result};
use crate::gpu::{BackendChoice, Exec};
use crate::mesh::export::{write_obj, write_ply};
use crate::mesh::topology::{SurfaceMesh, SurfaceParams};
use crate::mesh::TriMesh;
use crate::render::mesh::{render_png, RenderOptions, View};
use crate::report::{BackendReport, ProbeReport, Report};
use crate::scene::Scene;
use crate::scene::{ModelKind, SolverMode};
use crate::stages::Stages;
use crate::voxel::{lame, mhd, VoxelGrid};
use sim::Simulation;
use std::path::Path;
use std::time::Instant;

pub mod contact;
pub mod cut;
pub mod frames;
pub mod frames_cut;
pub mod hexfem;
pub mod sim;

/// The embedded default scene of `voxframe demo`: a T-bone steak.
pub const DEMO_SCENE: &str = include_str!("../../assets/steak.toml");

/// Options of `voxframe run`.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub steps: Option<usize>,
    pub every: Option<usize>,
    pub png: bool,
    /// Also write what `prepare` writes, into this subfolder of the output.
    pub maps: Option<String>,
    /// Why the backend was chosen ([`crate::gpu::Chosen::reason`]), for report.json.
    pub backend_reason: Option<String>,
    /// Also write VTK files for ParaView (`maps.vti`, `surface_<step>.vtp`,
    /// hexfem `mesh_<step>.vtu`, `series.pvd`; see [`crate::vtk`]).
    pub vtk: bool,
}

/// `voxframe info`: every adapter, what `--backend auto` runs on and why, and
/// the adapter `--backend gpu` takes.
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
    match Exec::choose(BackendChoice::Auto) {
        Ok(c) => println!("--backend auto runs on: {}", c.reason),
        Err(e) => println!("--backend auto: {e}"),
    }
    match crate::gpu::Gpu::new() {
        Ok(g) => {
            println!(
                "--backend gpu takes: {} ({}){}; timestamps={} f64={} subgroups={}; max storage binding {} MiB, max buffer {} MiB, {} storage buffers/stage",
                g.info.name,
                g.backend_name(),
                if g.is_software() { ", software" } else { "" },
                g.caps.timestamps,
                g.caps.f64,
                g.caps.subgroups,
                g.limits.max_storage_buffer_binding_size >> 20,
                g.limits.max_buffer_size >> 20,
                g.limits.max_storage_buffers_per_shader_stage
            );
            Ok(())
        }
        Err(e) => {
            println!("--backend gpu: none ({e}); stages run on the CPU path");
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
            reason: String::new(),
        },
        Exec::Gpu(g) => BackendReport {
            kind: "gpu".into(),
            adapter: g.info.name.clone(),
            api: g.backend_name(),
            software: g.is_software(),
            reason: String::new(),
        },
    }
}

use crate::io::ensure_dir;

/// What the init stages produce, shared by `prepare` and `run`.
pub struct Prepared {
    pub grid: VoxelGrid,
    pub lame: lame::LameField,
    /// The surface: marching cubes of the map (raw = collision, smoothed = visual),
    /// or the scene's `[surface] file` when given (then `maps` is `None`).
    pub surface: Surface,
    pub report: Report,
    pub stages: Stages,
}

/// The mesh that follows the model, with the voxel↔triangle maps when it came
/// from the voxels (needed by cutting).
pub struct Surface {
    /// What is drawn and skinned (smoothed marching cubes or the given file).
    pub visual: TriMesh,
    pub maps: Option<SurfaceMesh>,
}

/// Marching cubes of the map (or the scene's surface file).
fn surface(scene: &Scene, exec: &Exec, grid: &VoxelGrid) -> Result<Surface> {
    if let Some(f) = &scene.surface.file {
        let visual = crate::mesh::load::load(&scene.resolve(f))
            .map_err(|e| scene.err_at("surface.file", e))?;
        return Ok(Surface { visual, maps: None });
    }
    let mut params = SurfaceParams::default();
    params.taubin.iterations = scene.surface.smooth_iterations as usize;
    params.smooth_visual = params.taubin.iterations > 0;
    let maps = SurfaceMesh::build(exec, grid, params)?;
    Ok(Surface {
        visual: maps.visual_mesh(),
        maps: Some(maps),
    })
}

/// Voxelises the scene and derives per-voxel material fields.
pub fn init(scene: &Scene, exec: &Exec) -> Result<Prepared> {
    let mut stages = Stages::new();
    let grid = stages.run("voxelize", || scene.build_grid())?;
    grid.validate()?;
    let lame = stages.run("materials", || lame::compute(exec, &grid))?;
    let surface = stages.run("marching_cubes", || surface(scene, exec, &grid))?;
    let mut report = Report {
        scene: scene.name.clone(),
        backend: backend_report(exec),
        ..Default::default()
    };
    report.counts.voxels = grid.material_count();
    report.counts.voxels_final = report.counts.voxels;
    report.counts.vertices = surface.visual.positions.len();
    report.counts.triangles = surface.visual.triangles.len();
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
        surface,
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

/// `maps.vti`: every voxel map of [`write_maps`] and the model's own fields.
pub fn write_vti(
    dir: &Path,
    g: &VoxelGrid,
    field: &lame::LameField,
    extra: &[(String, Vec<f32>)],
) -> Result<()> {
    let label_f: Vec<f32> = g.label.iter().map(|&l| l as f32).collect();
    let mut fields: Vec<(&str, &[f32])> = vec![
        ("density", &g.density),
        ("young", &g.young),
        ("poisson", &g.poisson),
        ("label", &label_f),
        ("lambda", &field.lambda),
        ("mu", &field.mu),
        ("compliance", &field.compliance),
    ];
    fields.extend(extra.iter().map(|(n, v)| (n.as_str(), v.as_slice())));
    crate::vtk::write_vti(&dir.join("maps.vti"), g.dims, g.spacing, g.origin, &fields)
}

/// Writes `<stem>.obj` and `<stem>.ply` (with per-vertex labels).
pub fn write_surface(dir: &Path, stem: &str, mesh: &TriMesh) -> Result<()> {
    write_obj(&dir.join(format!("{stem}.obj")), mesh)?;
    write_ply(&dir.join(format!("{stem}.ply")), mesh, None)
}

/// Renders `mesh` coloured by label into `<stem>_<view>.png` for a few views.
/// Needs an adapter; on the CPU path one is borrowed if any exists.
pub fn write_pictures(dir: &Path, stem: &str, exec: &Exec, mesh: &TriMesh) -> Result<Vec<String>> {
    let owned;
    let gpu = match exec.gpu() {
        Some(g) => g,
        None => match crate::gpu::Gpu::new() {
            Ok(g) => {
                owned = std::sync::Arc::new(g);
                &owned
            }
            Err(e) => {
                eprintln!("voxframe: warning: no adapter for pictures ({e})");
                return Ok(Vec::new());
            }
        },
    };
    let mut written = Vec::new();
    for (view, name) in [
        (View::Iso, "iso"),
        (View::Front, "front"),
        (View::Top, "top"),
    ] {
        let file = format!("{stem}_{name}.png");
        let opts = RenderOptions {
            view,
            ..Default::default()
        };
        render_png(gpu, mesh, &opts, &dir.join(&file))?;
        written.push(file);
    }
    Ok(written)
}

/// `voxframe prepare`: init stages, maps and fields written to `dir`.
pub fn prepare(scene: &Scene, dir: &Path, exec: &Exec) -> Result<Report> {
    prepare_with(scene, dir, exec, false)
}

/// [`prepare`], with `vtk`: also `maps.vti`, the rest `surface_00000.vtp` and `series.pvd`.
pub fn prepare_with(scene: &Scene, dir: &Path, exec: &Exec, vtk: bool) -> Result<Report> {
    crate::io::protect(scene.input_files());
    let mut p = init(scene, exec)?;
    let shapes = match scene.model.kind {
        ModelKind::Frames => Some(frames::shapes(
            scene,
            exec,
            &p.grid,
            &p.lame.compliance,
            &mut p.stages,
        )?),
        ModelKind::Hexfem => None,
    };
    ensure_dir(dir)?;
    p.stages
        .run("write_maps", || write_maps(dir, &p.grid, &p.lame))?;
    p.stages.run("write_surface", || {
        write_surface(dir, "surface_rest", &p.surface.visual)
    })?;
    if let Some(sh) = &shapes {
        p.stages.run("write_shape", || sh.write(dir, &p.grid))?;
        p.report.counts.frames = sh.placement.frames.len();
        p.report.put("frames", sh.frames_json());
        p.report.put("lloyd_energy", &sh.placement.lloyd_energy);
    }
    if vtk {
        let extra = match &shapes {
            Some(sh) => sh.fields(&p.grid)?,
            None => Vec::new(),
        };
        write_vti(dir, &p.grid, &p.lame, &extra)?;
        let rest = &p.surface.visual.positions;
        crate::vtk::Series::new(dir).step(0, 0.0, &p.surface.visual, rest, None)?;
    }
    p.stages.finish();
    p.report.timings_ms.init = p.stages.times.clone();
    p.report.write(dir)?;
    Ok(p.report)
}

/// Builds the scene's physics model (frames: placement and shape functions first).
pub fn build_model(
    scene: &Scene,
    exec: &Exec,
    p: &mut Prepared,
    rest: &[[f32; 3]],
) -> Result<Box<dyn Simulation>> {
    match scene.model.kind {
        ModelKind::Hexfem => {
            let grid = &p.grid;
            // Indices only for the mesh whose vertices the model deforms.
            let same = rest.len() == p.surface.visual.positions.len();
            let tris: &[[u32; 3]] = if same {
                &p.surface.visual.triangles
            } else {
                &[]
            };
            Ok(p.stages.run("model", || {
                hexfem::HexSim::build(scene, exec, grid, rest)
                    .map(|m| Box::new(m.with_indices(exec, tris)) as Box<dyn Simulation>)
            })?)
        }
        ModelKind::Frames => {
            let sh = frames::shapes(scene, exec, &p.grid, &p.lame.compliance, &mut p.stages)?;
            let grid = &p.grid;
            // Indices only for the mesh whose vertices the model skins.
            let same = rest.len() == p.surface.visual.positions.len();
            let tris: &[[u32; 3]] = if same {
                &p.surface.visual.triangles
            } else {
                &[]
            };
            Ok(p.stages.run("model", || {
                frames::FrameSim::build(scene, exec, grid, sh, rest)
                    .map(|m| Box::new(m.with_indices(exec, tris)) as Box<dyn Simulation>)
            })?)
        }
    }
}

/// Simulated time after `k` steps: `k dt` (dynamic), the load fraction 1 (static).
fn step_time(scene: &Scene, k: usize) -> f64 {
    match scene.solver.mode {
        SolverMode::Dynamic => k as f64 * scene.solver.dt,
        SolverMode::Static => k as f64,
    }
}

/// The point each probe reads: the probe itself when it lies in (or on) the
/// material, else the nearest point of the material voxels' union within half
/// a voxel (a tip written at `x = L` on a surface, or just past it). Farther is
/// refused with the probe's key.
pub fn resolve_probes(scene: &Scene, grid: &VoxelGrid) -> Result<Vec<[f64; 3]>> {
    let h = grid.spacing;
    scene
        .probes
        .iter()
        .enumerate()
        .map(|(k, pr)| {
            nearest_material_point(grid, pr.point)
                .filter(|q| dist(*q, pr.point) <= 0.5 * h * (1.0 + 1e-9))
                .ok_or_else(|| {
                    scene.err_at(
                        &format!("probe[{k}].point"),
                        format!(
                            "probe '{}' at {:?} is outside the material (more than half a voxel, {:.3e} m, from it)",
                            pr.name,
                            pr.point,
                            0.5 * h
                        ),
                    )
                })
        })
        .collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// Closest point to `p` on the material voxels among the 27 around `p`'s cell
/// (all voxels within a voxel of `p`); `p` itself inside material.
fn nearest_material_point(grid: &VoxelGrid, p: [f64; 3]) -> Option<[f64; 3]> {
    if grid.voxel_at(p).is_some_and(|v| grid.is_material(v)) {
        return Some(p);
    }
    let h = grid.spacing;
    let f = [0, 1, 2].map(|a| ((p[a] - grid.origin[a]) / h).floor());
    if f.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let mut best: Option<(f64, [f64; 3])> = None;
    for o in 0..27i64 {
        let c = [o % 3 - 1, (o / 3) % 3 - 1, o / 9 - 1]
            .iter()
            .zip(f)
            .map(|(d, x)| x as i64 + d)
            .collect::<Vec<_>>();
        if (0..3).any(|a| c[a] < 0 || c[a] >= grid.dims[a] as i64) {
            continue;
        }
        let v = grid.index(c[0] as usize, c[1] as usize, c[2] as usize);
        if !grid.is_material(v) {
            continue;
        }
        let q = [0, 1, 2].map(|a| {
            let lo = grid.origin[a] + c[a] as f64 * h;
            p[a].clamp(lo, lo + h)
        });
        let d = dist(p, q);
        if best.is_none_or(|b| d < b.0) {
            best = Some((d, q));
        }
    }
    best.map(|b| b.1)
}

/// `voxframe run`: init, simulate, write the report, the surfaces and (with
/// `png`) pictures. Dynamic mode runs `steps` implicit Euler steps; static mode
/// solves once for equilibrium (load-stepped Newton).
pub fn run(scene: &Scene, dir: &Path, exec: &Exec, opts: &RunOptions) -> Result<Report> {
    // `[model] budget_ms` / `target_error`: a short study picks the model keys.
    let auto = if scene.model.budget_ms.is_some() || scene.model.target_error.is_some() {
        Some(crate::bench::auto::choose(scene, exec)?)
    } else {
        None
    };
    let scene = auto.as_ref().map(|a| &a.0).unwrap_or(scene);
    crate::io::protect(scene.input_files());
    // Refused before any stage runs.
    if scene.collision.enabled && scene.solver.mode == SolverMode::Static {
        return Err(scene.err_at(
            "collision.enabled",
            "contact needs dynamic mode (the penalty is linearised per step)",
        ));
    }
    let mut p = init(scene, exec)?;
    if let Some(r) = &opts.backend_reason {
        p.report.backend.reason = r.clone();
    }
    if let Some((_, r)) = &auto {
        p.report.put("auto_model", r);
    }
    let probe_points = resolve_probes(scene, &p.grid)?;
    if scene.solver.mode == SolverMode::Static && scene.fixed.is_empty() {
        return Err(scene.err_at(
            "solver.mode",
            "static mode needs a [[fixed]] region: a free body has no equilibrium (dynamic mode lets it fall)",
        ));
    }
    let mut rest = p.surface.visual.positions.clone();
    let mut sim = build_model(scene, exec, &mut p, &rest)?;
    // Buffers or bindings past the adapter's limits are refused by wgpu at
    // creation (nothing is allocated): one line here, before any step.
    if let Some(e) = exec.gpu().and_then(|g| g.take_error()) {
        return Err(Error::Gpu(format!(
            "building the model: {e} (a smaller scene, or --backend cpu)"
        )));
    }
    ensure_dir(dir)?;
    write_surface(dir, "surface_rest", &p.surface.visual)?;
    if let Some(maps) = &opts.maps {
        ensure_dir(&dir.join(maps))?;
        write_maps(&dir.join(maps), &p.grid, &p.lame)?;
        sim.inspect(&dir.join(maps), &p.grid)?;
    }
    let mut series = opts.vtk.then(|| crate::vtk::Series::new(dir));
    if let Some(s) = &mut series {
        write_vti(dir, &p.grid, &p.lame, &sim.fields(&p.grid)?)?;
        s.step(0, 0.0, &p.surface.visual, &rest, sim.hex_model())?;
    }
    let mode = scene.solver.mode;
    let steps = match mode {
        SolverMode::Dynamic => opts.steps.unwrap_or(scene.solver.steps as usize),
        SolverMode::Static => 1,
    };
    let every = opts.every.unwrap_or(scene.solver.every as usize);
    let mut times = Vec::with_capacity(steps);
    let mut infos = Vec::with_capacity(steps);
    // Probe displacements after every step (host state, already synced).
    let mut traj: Vec<Vec<[f64; 3]>> = vec![Vec::with_capacity(steps); scene.probes.len()];
    // `[[tool]]`: blades cut after each step (see `cut`).
    let tools = crate::cut::tool::Tool::from_scene(scene)?;
    let mut cutting = (!tools.is_empty()).then(|| {
        let law = match scene.collision.stiffness {
            Some(k) => PressureLaw::Penalty(k),
            None => PressureLaw::Modulus,
        };
        cut::CutStage::new(&p, tools.len(), law, crate::cut::CutParams::default())
    });
    // `[collision] enabled`: detection one step ahead, on `u + h v` (see `contact`).
    let mut contact = contact::ContactStage::new(scene, &p.grid, &p.surface.visual)?;
    // Detection reads the host state, which the loop syncs after every step
    // (GPU: the same readback the energy needs; the terms go back up per step).
    if let Some(cs) = &mut contact {
        cs.detect(&mut *sim, &rest, step_time(scene, 1))?;
    }
    let bar = p.stages.progress(steps as u64, "steps");
    let steps_start = crate::gpu::counters::snapshot();
    for k in 0..steps {
        let t = Instant::now();
        // A failed step (solver, divergence, a GPU error or a lost device) ends
        // the run with one line, after writing what was done so far.
        // With contact, the step is redone while its end state meets a
        // contact it did not press (`ContactStage::settle`).
        let saved = match &contact {
            Some(cs) if cs.rounds > 0 => Some(sim.save_state()),
            _ => None,
        };
        let stepped =
            step_synced(&mut *sim, mode, exec, k).and_then(|first| match (&mut contact, saved) {
                (Some(cs), Some(saved)) => {
                    let t = step_time(scene, k + 1);
                    cs.settle(&mut *sim, &rest, t, &saved?, first, |s| {
                        step_synced(s, mode, exec, k)
                    })
                }
                _ => Ok(first),
            });
        let (info, mut e) = match stepped {
            Ok(x) => x,
            Err(err) => {
                // The run is not lost: the partial report gets the state reached
                // (the probes, when it can still be read) and the error, whose
                // message gives the residual.
                if sim.sync().is_ok() {
                    for (pr, q) in scene.probes.iter().zip(&probe_points) {
                        p.report.probes.push(probe_report(&*sim, &pr.name, *q));
                    }
                }
                p.report.put("model", sim.extra());
                return Err(write_partial(&mut p.report, dir, k, &times, err));
            }
        };
        // The energy gains the penalty `Σ ½ K V(u)²` of this step's contacts
        // at its end state (before a cut changes the unknowns).
        if contact.is_some() {
            e += sim.contact_energy();
        }
        if let Some(cs) = &mut cutting {
            let placed: Vec<_> = tools
                .iter()
                .map(|t| t.at(step_time(scene, k + 1)))
                .collect();
            let refs: Vec<&dyn CutTool> = placed.iter().map(|t| t as &dyn CutTool).collect();
            // With the contact response on, the blade's pressure is the
            // response's: it pushes, and cuts once that passes the threshold.
            if let Some(c) = &contact {
                cs.response = Some(c.tool_pressures(&*sim, tools.len()));
            }
            match cs.apply_step(k + 1, &refs, scene, exec, &mut p, &mut *sim, &mut rest) {
                Ok(n) if n > 0 => {
                    // The model's contacts were on the old unknowns: the next
                    // detection hands new ones over the new bodies.
                    if let Some(c) = &mut contact {
                        c.rebuild(&p.grid, &p.surface.visual);
                        if let Err(err) = sim.set_contact(&[]) {
                            p.report.put("model", sim.extra());
                            return Err(write_partial(&mut p.report, dir, k, &times, err));
                        }
                    }
                }
                Ok(_) => {}
                Err(err) => {
                    p.report.put("model", sim.extra());
                    return Err(write_partial(&mut p.report, dir, k, &times, err));
                }
            }
        }
        // Then the next step's contacts.
        if let Some(cs) = &mut contact {
            match cs.detect(&mut *sim, &rest, step_time(scene, k + 2)) {
                Ok(_) => {}
                Err(err) => {
                    p.report.put("model", sim.extra());
                    return Err(write_partial(&mut p.report, dir, k, &times, err));
                }
            }
        }
        times.push(t.elapsed().as_secs_f64() * 1e3);
        infos.push(info);
        p.report.energy.push(e);
        for (t, q) in traj.iter_mut().zip(&probe_points) {
            t.push(sim.displacement(*q).unwrap_or([f64::NAN; 3]));
        }
        if every > 0 && (k + 1) % every == 0 && k + 1 < steps {
            let mut m = p.surface.visual.clone();
            m.positions = sim.deform(&rest);
            write_obj(&dir.join(format!("surface_{:05}.obj", k + 1)), &m)?;
            if let Some(s) = &mut series {
                s.step(k + 1, step_time(scene, k + 1), &m, &rest, sim.hex_model())?;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let spent = crate::gpu::counters::snapshot().since(&steps_start);
    let mut fin = p.surface.visual.clone();
    fin.positions = sim.deform(&rest);
    write_surface(dir, "surface_final", &fin)?;
    if let Some(s) = &mut series {
        s.step(steps, step_time(scene, steps), &fin, &rest, sim.hex_model())?;
    }
    // `rest` is the point read (the probe, or the material point nearest it);
    // `probe_points` gives both.
    let mut attach = serde_json::Map::new();
    for (pr, q) in scene.probes.iter().zip(&probe_points) {
        p.report.probes.push(probe_report(&*sim, &pr.name, *q));
        attach.insert(
            pr.name.clone(),
            serde_json::json!({ "requested": pr.point, "used": q, "distance": dist(pr.point, *q) }),
        );
    }
    p.report.put("probe_points", attach);
    if opts.png {
        let mut pics = write_pictures(dir, "rest", exec, &p.surface.visual)?;
        pics.extend(write_pictures(dir, "final", exec, &fin)?);
        p.report.put("pictures", pics);
    }
    p.stages.finish();
    if let Some(cs) = &mut cutting {
        p.report.put("cut", cs.report_finish(&p));
    }
    if let Some(cs) = &contact {
        p.report.put("collision", cs.report());
        p.report.timings_ms.step_stages.insert(
            "collision".into(),
            crate::report::StepTimes::of(&cs.ms[1..]),
        );
    }
    p.report.counts.voxels_final = p.grid.material_count();
    p.report.counts.frames = sim.frames();
    p.report.counts.integration_points = sim.integration_points();
    p.report.timings_ms.init = p.stages.times.clone();
    p.report.set_step_times(&times);
    let cg: Vec<usize> = infos.iter().map(|i| i.cg_iterations).collect();
    let mut warnings = Vec::new();
    let capped: Vec<&sim::StepInfo> = infos.iter().filter(|i| !i.converged).collect();
    if mode == SolverMode::Dynamic && !capped.is_empty() {
        let worst = capped.iter().map(|i| i.residual).fold(0.0, f64::max);
        let w = format!(
            "{} of {steps} steps stopped at their CG budget (cg_iterations = {}, cg_tolerance = {:e}); largest relative residual {worst:.3e}",
            capped.len(),
            scene.solver.cg_iterations,
            scene.solver.cg_tolerance
        );
        eprintln!("voxframe: warning: {w}");
        warnings.push(w);
    }
    p.report.put(
        "solver",
        serde_json::json!({
            "mode": format!("{mode:?}").to_lowercase(),
            "steps": steps,
            "cg_iterations": cg,
            "cg_iterations_mean": cg.iter().sum::<usize>() as f64 / cg.len().max(1) as f64,
            "residuals": infos.iter().map(|i| i.residual).collect::<Vec<_>>(),
            "newton_iterations": infos.iter().map(|i| i.newton_iterations).collect::<Vec<_>>(),
            "factorizations": infos.iter().map(|i| i.factorizations).collect::<Vec<_>>(),
            "factorizations_mean": infos.iter().map(|i| i.factorizations).sum::<usize>() as f64 / infos.len().max(1) as f64,
            "all_converged": infos.iter().all(|i| i.converged),
            "warnings": warnings,
        }),
    );
    p.report.put("model", sim.extra());
    // What the GPU path cost the host per step (the run loop's own readbacks for
    // the energy and probes included), and the process's memory.
    let per = |x: u64| x as f64 / steps.max(1) as f64;
    p.report.put(
        "gpu",
        serde_json::json!({
            "dispatches_per_step": per(spent.dispatches),
            "readbacks_per_step": per(spent.readbacks),
            "bytes_read_per_step": per(spent.bytes_read),
            "buffer_bytes_allocated": crate::gpu::counters::snapshot().bytes_allocated,
        }),
    );
    p.report.put(
        "memory",
        serde_json::json!({ "peak_resident_bytes": crate::gpu::counters::peak_resident_bytes() }),
    );
    let named: serde_json::Map<String, serde_json::Value> = scene
        .probes
        .iter()
        .zip(traj)
        .map(|(pr, t)| (pr.name.clone(), serde_json::json!(t)))
        .collect();
    p.report.put("probe_trajectory", named);
    p.report.write(dir)?;
    Ok(p.report)
}

/// One step of the run loop (0-based `k`), synced to the host, with its
/// energy (the report asks for the energy of every step: one state readback
/// each); a GPU error or a non-finite energy is an error.
fn step_synced(
    sim: &mut dyn Simulation,
    mode: SolverMode,
    exec: &Exec,
    k: usize,
) -> Result<(sim::StepInfo, f64)> {
    let info = sim.step(mode)?;
    sim.sync()?;
    if let Some(e) = exec.gpu().and_then(|g| g.take_error()) {
        return Err(Error::Gpu(format!("error during step {}: {e}", k + 1)));
    }
    let e = sim.energy()?;
    if !e.is_finite() {
        return Err(Error::Model(format!(
            "the simulation diverged at step {} (energy {e})",
            k + 1
        )));
    }
    Ok((info, e))
}

/// A probe's entry in report.json: the material point `q` it reads, displaced.
fn probe_report(sim: &dyn Simulation, name: &str, q: [f64; 3]) -> ProbeReport {
    let d = sim.displacement(q).unwrap_or([f64::NAN; 3]);
    ProbeReport {
        name: name.to_string(),
        rest: q,
        position: [0, 1, 2].map(|a| q[a] + d[a]),
        displacement: d,
    }
}

/// Writes `DIR/report.partial.json` for a run that failed at step `k` (0-based):
/// what ran until then and the error. `report.json` of an earlier run is left
/// as it was. Returns the error, with the partial report named.
fn write_partial(report: &mut Report, dir: &Path, k: usize, times: &[f64], err: Error) -> Error {
    report.set_step_times(times);
    report.put("error", err.to_string());
    report.put("steps_completed", k);
    let path = dir.join("report.partial.json");
    let note = match serde_json::to_vec_pretty(&*report)
        .map_err(|e| e.to_string())
        .and_then(|b| crate::io::write_bytes(&path, &b).map_err(|e| e.to_string()))
    {
        Ok(()) => format!("partial report: {}", path.display()),
        Err(w) => format!("partial report not written: {w}"),
    };
    match err {
        Error::Gpu(m) => Error::Gpu(format!("{m} ({note})")),
        Error::Model(m) => Error::Model(format!("{m} ({note})")),
        other => Error::Model(format!("{other} ({note})")),
    }
}

pub fn prepare_file(scene: &Path, dir: &Path, backend: BackendChoice, vtk: bool) -> Result<()> {
    let scene = Scene::from_file(scene)?;
    let chosen = Exec::choose(backend)?;
    let mut r = prepare_with(&scene, dir, &chosen.exec, vtk)?;
    r.backend.reason = chosen.reason.clone();
    r.write(dir)?;
    println!(
        "prepared '{}' on {} ({}): {} material voxels -> {}",
        r.scene,
        r.backend.adapter,
        chosen.reason,
        r.counts.voxels,
        dir.display()
    );
    Ok(())
}

pub fn run_file(
    scene: &Path,
    dir: &Path,
    backend: BackendChoice,
    mut opts: RunOptions,
) -> Result<()> {
    let scene = Scene::from_file(scene)?;
    let chosen = Exec::choose(backend)?;
    opts.backend_reason = Some(chosen.reason.clone());
    let r = run(&scene, dir, &chosen.exec, &opts)?;
    println!(
        "ran '{}' on {} ({}): {} material voxels -> {}",
        r.scene,
        r.backend.adapter,
        chosen.reason,
        r.counts.voxels,
        dir.join("report.json").display()
    );
    Ok(())
}

/// `voxframe demo`: the embedded steak scene run end to end, with its maps and
/// fields in `DIR/maps` and pictures of the rest and final states.
pub fn demo(dir: &Path, backend: BackendChoice, steps: Option<usize>) -> Result<()> {
    let scene = Scene::from_str(DEMO_SCENE, "<embedded steak.toml>")?;
    let chosen = Exec::choose(backend)?;
    let opts = RunOptions {
        steps,
        every: None,
        png: true,
        maps: Some("maps".into()),
        backend_reason: Some(chosen.reason.clone()),
        vtk: false,
    };
    let r = run(&scene, dir, &chosen.exec, &opts)?;
    println!(
        "demo '{}' on {} ({}): {} voxels, {} frames, {} integration points, {} steps at {:.2} ms/step -> {}",
        r.scene,
        r.backend.adapter,
        chosen.reason,
        r.counts.voxels,
        r.counts.frames,
        r.counts.integration_points,
        r.energy.len(),
        r.timings_ms.step.median,
        dir.display()
    );
    Ok(())
}
