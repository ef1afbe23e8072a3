//! The thesis's cutting scene (§6.3.2): a 96k-voxel block (60 × 40 × 40 voxels
//! of 1 cm) clamped at one end, hexfem at `levels` 3 (VOXFRAME_CUT_LEVELS), a
//! blade slicing it. Prints, CPU path:
//! - one local update for a cut of 1000 voxels (map, surface re-mesh, model),
//!   split into its parts, hexfem and frames (frames twice: with the local
//!   shape-function update, and with the full rebuild it must equal,
//!   `VOXFRAME_SHAPE_REBUILD=1`);
//! - the full step (model step, contact, cut and updates) with a descending blade.
//!
//! `cargo bench --bench cut` (`VOXFRAME_CUT_MODELS=hexfem,frames,frames-rebuild`
//! picks the rows). Collision response is not in these figures (see
//! docs/cutting.md).

use std::time::Instant;
use voxframe::app::cut::CutStage;
use voxframe::app::{build_model, init};
use voxframe::cut::select::{AabbTool, PressureLaw};
use voxframe::cut::CutParams;
use voxframe::gpu::Exec;
use voxframe::scene::Scene;

fn scene(model: &str) -> Scene {
    let text = format!(
        r#"
name = "cut_block"
[volume]
shape = "box"
size = [0.6, 0.4, 0.4]
voxel = 0.01
[material]
young = 1e5
poisson = 0.3
density = 1000.0
[model]
{model}
[solver]
mode = "dynamic"
dt = 0.01
gravity = [0.0, -9.81, 0.0]
cg_iterations = 20
cg_tolerance = 1e-4
[surface]
smooth_iterations = 0
[[fixed]]
box = [[-1.0, -1.0, -1.0], [0.005, 1.0, 1.0]]
"#
    );
    Scene::from_str(&text, "cut_block.toml").unwrap()
}

fn main() {
    let levels = std::env::var("VOXFRAME_CUT_LEVELS").unwrap_or("3".into());
    let models = [
        ("hexfem", format!("kind = \"hexfem\"\nlevels = {levels}")),
        (
            "frames",
            "kind = \"frames\"\nframes = 20\nframe_type = \"affine\"\nintegration_points = 200\nstrain = \"corotational\"".to_string(),
        ),
        // The same with the shape functions rebuilt after every cut (the
        // path before the local update), for the before/after figures.
        (
            "frames-rebuild",
            "kind = \"frames\"\nframes = 20\nframe_type = \"affine\"\nintegration_points = 200\nstrain = \"corotational\"".to_string(),
        ),
    ];
    let exec = Exec::Cpu;
    // `VOXFRAME_CUT_MODELS=hexfem,frames` picks the rows (all by default).
    let only = std::env::var("VOXFRAME_CUT_MODELS").ok();
    let wanted = |n: &str| only.as_deref().is_none_or(|o| o.split(',').any(|x| x == n));
    for (name, m) in models.iter().filter(|(n, _)| wanted(n)) {
        match *name {
            "frames-rebuild" => std::env::set_var(voxframe::app::frames_cut::REBUILD_ENV, "1"),
            _ => std::env::remove_var(voxframe::app::frames_cut::REBUILD_ENV),
        }
        let sc = scene(m);
        let t0 = Instant::now();
        let mut p = init(&sc, &exec).unwrap();
        let mut rest = p.surface.visual.positions.clone();
        let mut sim = build_model(&sc, &exec, &mut p, &rest).unwrap();
        println!(
            "{name}: {} voxels, {} triangles, model {}, built in {:.2} s",
            p.grid.material_count(),
            p.surface.visual.triangles.len(),
            sim.extra(),
            t0.elapsed().as_secs_f64()
        );
        sim.step(sc.solver.mode).unwrap();
        sim.sync().unwrap();
        // One cut of 40 × 25 = 1000 voxels: a one-voxel slab at mid-length
        // through the top 25 layers.
        let h = 0.01;
        let g = &p.grid;
        let lo = g.centre((0..g.len()).find(|&v| g.is_material(v)).unwrap());
        let x = lo[0] + 30.0 * h;
        let top = lo[1] + 39.0 * h;
        let slab = AabbTool {
            lo: [x - 0.4 * h, top - 24.5 * h, -1.0],
            hi: [x + 0.4 * h, top + 0.5 * h, 1.0],
            threshold: Some(0.0),
        };
        if *name == "hexfem" {
            let t = Instant::now();
            let _ = voxframe::fem::topology::hierarchy(&p.grid, levels.parse().unwrap_or(3));
            println!(
                "hexfem: the hierarchy's topology from scratch: {:.1} ms",
                t.elapsed().as_secs_f64() * 1e3
            );
        }
        let mut stage = CutStage::new(&p, 1, PressureLaw::Penalty(1e12), CutParams::default());
        let t = Instant::now();
        let n = stage
            .apply_step(1, &[&slab], &sc, &exec, &mut p, &mut *sim, &mut rest)
            .unwrap();
        let total = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "{name}: one cut of {n} voxels: {total:.1} ms in all (contact + removal + updates); updates [debris, map, surface, model] = {:.1?} ms",
            stage.update_ms[0]
        );
        if name.starts_with("frames") {
            // The frames model's own split: shape functions (locally, or
            // rebuilt for "frames-rebuild"), then integration points, mass,
            // state and surface attachment.
            let r = &stage.updates[0];
            println!(
                "{name}: shape functions updated on {} voxels (full rebuild: {}), [shape, model] = {:.1?} ms",
                r["shape_updated_voxels"],
                r["shape_full_rebuild"],
                r["ms"]
            );
        }
        // Full steps with a blade descending through the rest of the section.
        let steps = 10;
        let t = Instant::now();
        for k in 0..steps {
            sim.step(sc.solver.mode).unwrap();
            sim.sync().unwrap();
            let y = top - 25.0 * h - (k as f64 + 1.0) * h;
            let b = AabbTool {
                lo: [x - 0.4 * h, y, -1.0],
                hi: [x + 0.4 * h, y + 26.0 * h, 1.0],
                threshold: Some(0.0),
            };
            stage
                .apply_step(k + 2, &[&b], &sc, &exec, &mut p, &mut *sim, &mut rest)
                .unwrap();
        }
        let s = t.elapsed().as_secs_f64();
        println!(
            "{name}: full step with cutting: {:.1} ms/step ({:.1} steps/s), {} events, {} voxels removed",
            1e3 * s / steps as f64,
            steps as f64 / s,
            stage.log.events.len(),
            stage.log.removed_voxels
        );
    }
}
