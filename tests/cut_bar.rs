//! Cutting through the run loop's stage ([`CutStage`]): a clamped bar cut at
//! mid-span by a descending blade, with hexfem and with frames; thresholds;
//! a cut that leaves a one-voxel sliver. Tools here are bare test boxes
//! ([`AabbTool`]) (the scene's `[[tool]]` is tested in cut_scene.rs).

mod common;

use voxframe::app::cut::CutStage;
use voxframe::app::{build_model, init, Prepared};
use voxframe::cut::select::{AabbTool, PressureLaw};
use voxframe::cut::{removal, CutParams};
use voxframe::gpu::Exec;
use voxframe::scene::Scene;

/// A 20 × 4 × 4 bar of 1 cm voxels clamped at its x = 0 end, under gravity.
fn scene(model: &str) -> Scene {
    let text = format!(
        r#"
name = "cut_bar"
[volume]
shape = "box"
size = [0.2, 0.04, 0.04]
voxel = 0.01
[material]
young = 1e6
poisson = 0.3
density = 1000.0
[model]
{model}
[solver]
mode = "dynamic"
dt = 0.01
steps = 40
gravity = [0.0, -9.81, 0.0]
rayleigh_mass = 0.5
[[fixed]]
box = [[-1.0, -1.0, -1.0], [0.005, 1.0, 1.0]]
"#
    );
    Scene::from_str(&text, "cut_bar.toml").unwrap()
}

/// Trilinear coarse cells: with the default plane hats the bar bends more
/// (uncut tip drop 1.69e-2 m against 1.50e-2 m) and the free part, unbending
/// after it separates at step 11, swings back into the blade's slot at step 16
/// and loses 4 more voxels (20 removed), which `hexfem_bar_cut_in_two`'s count
/// does not model.
const HEX_TRILINEAR: &str = "kind = \"hexfem\"\nlevels = 1\ncoarse = \"trilinear\"";
const HEX: &str = "kind = \"hexfem\"\nlevels = 1";
const FRAMES: &str =
    "kind = \"frames\"\nframes = 6\nframe_type = \"affine\"\nintegration_points = 24\nstrain = \"corotational\"";

/// Material bounds (voxel centres, min and max) of the map.
fn centres(p: &Prepared) -> ([f64; 3], [f64; 3]) {
    let g = &p.grid;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for v in (0..g.len()).filter(|&v| g.is_material(v)) {
        let c = g.centre(v);
        for a in 0..3 {
            lo[a] = lo[a].min(c[a]);
            hi[a] = hi[a].max(c[a]);
        }
    }
    (lo, hi)
}

struct Outcome {
    removed: usize,
    first_cut: Option<usize>,
    components: usize,
    tip_drop: f64,
    mass: [f64; 3],
    max_pressure: f64,
    /// GPU path: largest gap between the surface buffer the model draws from
    /// and the host's `deform` of the same state, over the displacement bound.
    surface_gap: Option<f64>,
}

/// Runs `steps` steps with a 1.4 cm blade through x = mid-span descending at
/// 0.4 m/s from just above the bar (no blade: `threshold = None` and `cut = false`).
fn run(model: &str, threshold: Option<f64>, cut: bool, steps: usize) -> Outcome {
    run_on(model, threshold, cut, steps, &Exec::Cpu)
}

fn run_on(model: &str, threshold: Option<f64>, cut: bool, steps: usize, exec: &Exec) -> Outcome {
    let sc = scene(model);
    let exec = exec.clone();
    let mut p = init(&sc, &exec).unwrap();
    let mut rest = p.surface.visual.positions.clone();
    let mut sim = build_model(&sc, &exec, &mut p, &rest).unwrap();
    let (lo, hi) = centres(&p);
    let h = p.grid.spacing;
    let mid = lo[0] + 10.0 * h; // the centre of the 11th column
    let tip = [hi[0], hi[1], 0.5 * (lo[2] + hi[2])];
    let mut stage = CutStage::new(&p, 1, PressureLaw::Penalty(1e12), CutParams::default());
    let mut first_cut = None;
    for k in 0..steps {
        sim.step(sc.solver.mode).unwrap();
        sim.sync().unwrap();
        let e = sim.energy().unwrap();
        assert!(e.is_finite(), "energy {e} at step {k}");
        if !cut {
            continue;
        }
        let t = (k + 1) as f64 * sc.solver.dt;
        let bottom = (hi[1] + 0.6 * h - 0.4 * t).max(lo[1] - 3.0 * h);
        let blade = AabbTool {
            lo: [mid - 0.7 * h, bottom, lo[2] - 2.0 * h],
            hi: [mid + 0.7 * h, bottom + 0.1, hi[2] + 2.0 * h],
            threshold,
        };
        let n = stage
            .apply_step(k + 1, &[&blade], &sc, &exec, &mut p, &mut *sim, &mut rest)
            .unwrap();
        if n > 0 && first_cut.is_none() {
            first_cut = Some(k + 1);
        }
    }
    let rep = stage.report_finish(&p);
    eprintln!(
        "updates: {:?}\nevents {:?}",
        stage.updates, stage.log.events
    );
    let d = sim.displacement(tip).unwrap();
    assert!(d.iter().all(|x| x.is_finite()));
    let surface_gap = match (&exec, sim.surface_vertices()) {
        (Exec::Gpu(g), Some(b)) => {
            let out: Vec<[f32; 4]> = voxframe::gpu::buffer::read(g, b, rest.len()).unwrap();
            let host = sim.deform(&rest);
            let gap = out
                .iter()
                .zip(&host)
                .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs() as f64))
                .fold(0.0, f64::max);
            Some(gap / sim.displacement_bound())
        }
        _ => None,
    };
    Outcome {
        removed: stage.log.removed_voxels,
        first_cut,
        components: rep["components"].as_u64().unwrap() as usize,
        tip_drop: -d[1],
        mass: [
            stage.log.mass_initial,
            stage.log.mass_removed,
            stage.log.mass_final,
        ],
        max_pressure: stage.pressure[0].iter().copied().fold(0.0, f64::max),
        surface_gap,
    }
}

fn bar_cut_in_two(model: &str) {
    let steps = 30;
    let uncut = run(model, None, false, steps);
    let cut = run(model, Some(0.0), true, steps);
    eprintln!(
        "{model}: uncut tip drop {:.3e} m; cut: {} voxels removed from step {:?}, {} components, tip drop {:.3e} m, mass {:?}",
        uncut.tip_drop, cut.removed, cut.first_cut, cut.components, cut.tip_drop, cut.mass
    );
    // The whole 4 × 4 cross-section at mid-span goes, nothing else.
    assert_eq!(cut.removed, 16, "removed {}", cut.removed);
    assert_eq!(cut.components, 2);
    assert!(
        cut.tip_drop > 10.0 * uncut.tip_drop,
        "free part drop {} vs uncut {}",
        cut.tip_drop,
        uncut.tip_drop
    );
    let [m0, mr, mf] = cut.mass;
    assert!(((m0 - mf - mr) / m0).abs() < 1e-9, "{m0} != {mf} + {mr}");
    assert!(
        (mr - 16.0 * 1000.0 * 1e-6).abs() < 1e-9 * m0,
        "removed mass {mr}"
    );
}

#[test]
fn hexfem_bar_cut_in_two() {
    bar_cut_in_two(HEX_TRILINEAR);
}

/// The cut through `HexSim` on the GPU: the removal rebuilds the device
/// state, re-attaches the surface kernel and rebuilds the index buffer. The
/// GPU run removes the same voxels at the same step as the CPU run, its free
/// part falls the same (f32 against f64), and the surface buffer it draws
/// from matches the host's embedding of the same state.
#[test]
fn hexfem_bar_cut_on_the_gpu_follows_the_cpu() {
    let Some(g) = common::gpu() else { return };
    let steps = 30;
    let cpu = run_on(HEX_TRILINEAR, Some(0.0), true, steps, &Exec::Cpu);
    let gpu = run_on(
        HEX_TRILINEAR,
        Some(0.0),
        true,
        steps,
        &Exec::Gpu(g.gpu.clone()),
    );
    let drift = (gpu.tip_drop - cpu.tip_drop).abs() / cpu.tip_drop;
    eprintln!(
        "cut on the GPU: removed {} from step {:?} (CPU {} from {:?}); tip drop {:.4e} vs {:.4e} ({drift:.1e}); surface gap {:.1e} of the displacement",
        gpu.removed, gpu.first_cut, cpu.removed, cpu.first_cut, gpu.tip_drop, cpu.tip_drop,
        gpu.surface_gap.unwrap()
    );
    assert_eq!(
        (gpu.removed, gpu.first_cut, gpu.components),
        (cpu.removed, cpu.first_cut, cpu.components)
    );
    assert!(
        drift < 1e-3,
        "tip drop {} vs {}",
        gpu.tip_drop,
        cpu.tip_drop
    );
    assert!(
        gpu.surface_gap.unwrap() < 1e-5,
        "surface gap {:?}",
        gpu.surface_gap
    );
}

#[test]
fn frames_bar_cut_in_two() {
    bar_cut_in_two(FRAMES);
}

#[test]
fn threshold_delays_or_prevents_the_cut_and_a_pusher_never_cuts() {
    let steps = 16;
    let low = run(HEX, Some(0.0), true, steps);
    // Pressure K V with K = 1e12 N/m⁵: one voxel inside is 1e6 Pa, a layer of
    // the cross-section (4 voxels) 4e6 Pa; 6e6 Pa needs the blade two layers deep.
    let mid = run(HEX, Some(6e6), true, steps);
    let never = run(HEX, Some(1e15), true, steps);
    let pusher = run(HEX, None, true, steps);
    eprintln!(
        "first cut: threshold 0 at {:?}, 6e6 Pa at {:?}; 1e15 Pa removed {} (max pressure {:.2e}); pusher removed {} (max pressure {:.2e})",
        low.first_cut, mid.first_cut, never.removed, never.max_pressure, pusher.removed, pusher.max_pressure
    );
    let (a, b) = (low.first_cut.unwrap(), mid.first_cut.unwrap());
    assert!(a < b, "a lower threshold must cut earlier: {a} vs {b}");
    assert_eq!(never.removed, 0);
    assert!(never.max_pressure > 0.0 && never.max_pressure < 1e15);
    assert_eq!(pusher.removed, 0);
    assert!(pusher.max_pressure > 0.0);
}

#[test]
fn a_one_voxel_sliver_is_dropped_as_debris() {
    // A one-voxel nub on top of the bar; a tool takes the bar voxels it
    // touches, so it is left alone: dropped, counted as removed mass, no NaN.
    for model in [HEX, FRAMES] {
        let sc = scene(model);
        let exec = Exec::Cpu;
        let mut p = init(&sc, &exec).unwrap();
        let (lo, hi) = centres(&p);
        let h = p.grid.spacing;
        let g = p.grid.clone();
        let base = g.voxel_at([lo[0] + 5.0 * h, hi[1], lo[2]]).unwrap();
        let c = g.coords(base);
        let m = voxframe::voxel::Material {
            density: 1000.0,
            young: 1e6,
            poisson: 0.3,
        };
        // One voxel in the empty margin layer above the bar's top voxel `base`.
        assert!(c[1] + 1 < g.dims[1]);
        let nub = [g.index(c[0], c[1] + 1, c[2])];
        let mut g2 = g.clone();
        g2.set(nub[0], m, 1);
        p.grid = g2.clone();
        p.lame = voxframe::voxel::lame::compute(&exec, &p.grid).unwrap();
        let maps = voxframe::mesh::topology::SurfaceMesh::build(&exec, &p.grid, Default::default())
            .unwrap();
        p.surface.visual = maps.visual_mesh();
        p.surface.maps = Some(maps);
        let mut rest = p.surface.visual.positions.clone();
        let mut sim = build_model(&sc, &exec, &mut p, &rest).unwrap();
        let mut stage = CutStage::new(&p, 1, PressureLaw::Penalty(1e12), CutParams::default());
        let _ = sim.step(sc.solver.mode).unwrap();
        sim.sync().unwrap();
        // Take the bar's voxels under and around the nub in the top layer
        // (a 3 × 1 × 3 patch), so the nub touches nothing by face, edge or corner.
        let cb = g.centre(base);
        let tool = AabbTool {
            lo: [cb[0] - 1.5 * h, cb[1] - 0.5 * h, cb[2] - 1.5 * h],
            hi: [cb[0] + 1.5 * h, cb[1] + 0.45 * h, cb[2] + 1.5 * h],
            threshold: Some(0.0),
        };
        let n = stage
            .apply_step(1, &[&tool], &sc, &exec, &mut p, &mut *sim, &mut rest)
            .unwrap();
        let ev = &stage.log.events[0];
        eprintln!(
            "sliver: removed {} + debris {} ({n})",
            ev.removed, ev.debris
        );
        assert_eq!(ev.debris, 1, "the lone nub voxel is debris");
        assert!(!p.grid.is_material(nub[0]));
        for _ in 0..3 {
            sim.step(sc.solver.mode).unwrap();
            sim.sync().unwrap();
            assert!(sim.energy().unwrap().is_finite());
        }
        stage.report_finish(&p);
        let l = &stage.log;
        assert!(((l.mass_initial - l.mass_final - l.mass_removed) / l.mass_initial).abs() < 1e-9);
        assert_eq!(removal::components(&p.grid).1.len(), 1);
    }
}
