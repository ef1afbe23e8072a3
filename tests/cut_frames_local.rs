//! Issue 16, frames: after a cut the shape functions are updated locally
//! (`shape::local::update`) and must equal a rebuild from the new map
//! (`shape::compute`): weights to 1e-6 and gradients to 1e-6 per voxel
//! width inside the updated region, every slot bit for bit outside it, and
//! the distance fields bit for bit everywhere (they are continued from
//! their f64 values). Measured: the weights come out bit-identical inside
//! the region too (largest difference printed, 0 on every case here).
//! A bar, a heterogeneous block with pins, a cut that leaves a frameless
//! component (a frame is added) and one that removes a frame's voxel.

use std::collections::HashMap;
use voxframe::distance::NONE;
use voxframe::gpu::Exec;
use voxframe::shape::local::{self, Old};
use voxframe::shape::{self, Kind, PinRegion, ShapeParams, ShapeResult};
use voxframe::voxel::{lame, Material, VoxelGrid};

fn block(
    dims: [usize; 3],
    h: f64,
    mat: impl Fn([usize; 3]) -> Option<(Material, u32)>,
) -> VoxelGrid {
    let mut g = VoxelGrid::empty(dims, h, [0.0; 3]);
    for i in 0..g.len() {
        if let Some((m, l)) = mat(g.coords(i)) {
            g.set(i, m, l);
        }
    }
    g
}

fn centre(g: &VoxelGrid, c: [usize; 3]) -> [f64; 3] {
    g.centre(g.index(c[0], c[1], c[2]))
}

/// Cuts `removed` out of `g` (compliance zeroed there, as the run loop
/// does), keeps the frames whose voxel survives, adds `added`, and checks the
/// local update against a rebuild. Returns (updated voxels, material voxels).
fn check(
    g: &VoxelGrid,
    frames: &[[f64; 3]],
    params: &ShapeParams,
    removed: &[usize],
    added: &[[f64; 3]],
) -> (usize, usize) {
    let c0 = lame::compute_cpu(g).compliance;
    let before = shape::compute(&Exec::Cpu, g, &c0, frames, params).unwrap();
    let mut g1 = g.clone();
    let mut c1 = c0.clone();
    for &v in removed {
        g1.clear(v);
        c1[v] = 0.0;
    }
    let mut relabel = vec![NONE; frames.len()];
    let mut kept = Vec::new();
    for (f, p) in frames.iter().enumerate() {
        if g1.is_material(g1.voxel_at(*p).unwrap()) {
            relabel[f] = kept.len() as u32;
            kept.push(*p);
        }
    }
    kept.extend_from_slice(added);
    let mut p1 = params.clone();
    // Pins to a gone frame go with it; the others follow their frame.
    p1.pins = params
        .pins
        .iter()
        .filter(|(_, f)| relabel[*f as usize] != NONE)
        .map(|(r, f)| (r.clone(), relabel[*f as usize]))
        .collect();
    let old = Old {
        shape: &before,
        compliance: &c0,
        frames,
        relabel: &relabel,
    };
    let loc = local::update(&Exec::Cpu, &g1, &c1, removed, &old, &kept, &p1)
        .unwrap()
        .expect("a local update for this case");
    let full = shape::compute(&Exec::Cpu, &g1, &c1, &kept, &p1).unwrap();
    compare(&g1, &loc.region, &loc.shape, &full);
    assert_eq!(loc.shape.unreached, full.unreached);
    assert!(!loc.region.is_empty(), "a cut updated no voxel");
    assert!(
        removed
            .iter()
            .all(|&v| loc.region.binary_search(&(v as u32)).is_ok()),
        "a removed voxel is outside the updated region"
    );
    (loc.region.len(), g.material_count())
}

fn slots(r: &ShapeResult, i: usize) -> HashMap<u32, (f32, [f32; 3])> {
    r.weights.of(i).map(|(f, w, gr)| (f, (w, gr))).collect()
}

fn compare(g: &VoxelGrid, region: &[u32], loc: &ShapeResult, full: &ShapeResult) {
    let k = full.weights.k;
    let mut inside = vec![false; g.len()];
    region.iter().for_each(|&v| inside[v as usize] = true);
    let (a, b) = (&loc.weights, &full.weights);
    let mut worst = (0.0f64, 0.0f64);
    // Every mismatch is listed (outside the region first), not only the first.
    let mut bad = Vec::new();
    for i in (0..g.len()).filter(|&i| !inside[i]) {
        let same = (i * k..(i + 1) * k).all(|s| {
            a.frame[s] == b.frame[s]
                && a.weight[s].to_bits() == b.weight[s].to_bits()
                && (0..3).all(|c| a.gradient[s][c].to_bits() == b.gradient[s][c].to_bits())
        });
        if !same {
            bad.push(format!(
                "voxel {i} {:?} outside the updated region differs: local {:?} rebuild {:?}",
                g.coords(i),
                slots(loc, i),
                slots(full, i)
            ));
        }
    }
    for i in (0..g.len()).filter(|&i| inside[i]) {
        let (sa, sb) = (slots(loc, i), slots(full, i));
        let mut keys: Vec<u32> = sa.keys().chain(sb.keys()).copied().collect();
        keys.sort_unstable();
        keys.dedup();
        for f in &keys {
            let (wa, ga) = sa.get(f).copied().unwrap_or((0.0, [0.0; 3]));
            let (wb, gb) = sb.get(f).copied().unwrap_or((0.0, [0.0; 3]));
            let dw = (wa as f64 - wb as f64).abs();
            let dg = (0..3)
                .map(|c| (ga[c] as f64 - gb[c] as f64).abs() * g.spacing)
                .fold(0.0, f64::max);
            worst = (worst.0.max(dw), worst.1.max(dg));
            if !(dw <= 1e-6 && dg <= 1e-6) {
                bad.push(format!(
                    "voxel {i} {:?} frame {f}: weight {wa} vs {wb}, gradient {ga:?} vs {gb:?}",
                    g.coords(i)
                ));
            }
        }
    }
    // Field slots (frame distance, then each level) not bit-identical to the rebuild.
    let fields = |r: &ShapeResult| {
        let mut v = vec![r.distance.clone()];
        v.extend(r.levels.iter().cloned());
        v
    };
    let off: Vec<usize> = fields(loc)
        .iter()
        .zip(fields(full).iter())
        .map(|(x, y)| {
            (0..x.cell.len())
                .filter(|&s| {
                    x.cell[s] != y.cell[s] || x.distance[s].to_bits() != y.distance[s].to_bits()
                })
                .count()
        })
        .collect();
    eprintln!(
        "updated region {} voxels; worst |dw| {:.2e}, |dgrad|*h {:.2e}; field slots not bit-identical {off:?}",
        region.len(),
        worst.0,
        worst.1
    );
    assert!(
        bad.is_empty(),
        "{} mismatches:\n{}",
        bad.len(),
        bad.join("\n")
    );
    // The fields are continued from their f64 values: bit-identical everywhere.
    assert!(
        off.iter().all(|&n| n == 0),
        "field slots off the rebuild: {off:?}"
    );
}

fn bar() -> VoxelGrid {
    block([24, 4, 4], 0.01, |_| Some((Material::default(), 1)))
}

fn bar_frames(g: &VoxelGrid) -> Vec<[f64; 3]> {
    [1, 5, 9, 13, 17, 21]
        .iter()
        .map(|&x| centre(g, [x, 1, 1]))
        .collect()
}

/// Voxels of `g` with `x` in `xs` and `y >= y0`.
fn slab(g: &VoxelGrid, xs: std::ops::RangeInclusive<usize>, y0: usize) -> Vec<usize> {
    (0..g.len())
        .filter(|&i| {
            let c = g.coords(i);
            g.is_material(i) && xs.contains(&c[0]) && c[1] >= y0
        })
        .collect()
}

fn kinds() -> Vec<ShapeParams> {
    let vor = |subdivisions| ShapeParams {
        kind: Kind::Voronoi,
        subdivisions,
        ..Default::default()
    };
    vec![
        vor(1),
        vor(2),
        ShapeParams {
            kind: Kind::Border,
            ..Default::default()
        },
    ]
}

/// A notch half through a bar: the update stays local (it leaves the far
/// end's voxels alone) and equals the rebuild.
#[test]
fn bar_notch_equals_rebuild() {
    let g = bar();
    let fr = bar_frames(&g);
    let cut = slab(&g, 11..=11, 2);
    for p in kinds() {
        let (upd, all) = check(&g, &fr, &p, &cut, &[]);
        eprintln!(
            "{:?}/{}: {upd} of {all} voxels updated",
            p.kind, p.subdivisions
        );
        assert!(upd < all, "{:?}: the whole bar was updated", p.kind);
    }
}

/// A heterogeneous block (a stiff inclusion, a soft layer) with nine frames,
/// a pinned label and a notch cut through the soft layer and the inclusion.
#[test]
fn heterogeneous_notch_equals_rebuild() {
    let soft = Material {
        young: 2e5,
        ..Default::default()
    };
    let stiff = Material {
        young: 5e7,
        ..Default::default()
    };
    let g = block([18, 12, 6], 0.005, |c| match c {
        [x, y, _] if (7..=10).contains(&x) && (3..=8).contains(&y) => Some((stiff, 3)),
        [_, y, _] if y >= 9 => Some((soft, 2)),
        [x, y, _] if x <= 2 && y <= 2 => None,
        _ => Some((Material::default(), 1)),
    });
    let fr: Vec<[f64; 3]> = [
        [3, 4, 2],
        [8, 5, 3],
        [14, 3, 2],
        [4, 10, 3],
        [12, 10, 2],
        [16, 8, 4],
        [9, 1, 1],
        [1, 8, 4],
        [13, 5, 5],
    ]
    .iter()
    .map(|&c| centre(&g, c))
    .collect();
    let cut: Vec<usize> = (0..g.len())
        .filter(|&i| {
            let c = g.coords(i);
            g.is_material(i) && c[0] == 9 && c[1] >= 5 && c[2] <= 3
        })
        .collect();
    for mut p in kinds() {
        p.pins = vec![(PinRegion::Label(3), 1)];
        let (upd, all) = check(&g, &fr, &p, &cut, &[]);
        eprintln!(
            "{:?}/{}: {upd} of {all} voxels updated",
            p.kind, p.subdivisions
        );
        assert!(upd < all);
    }
}

/// A cut right through the bar near its free end leaves a frameless piece:
/// it gets a frame (added last); the rest of the bar near the clamp is not
/// touched.
#[test]
fn frameless_component_gets_a_frame() {
    let g = bar();
    let fr = bar_frames(&g);
    let cut = slab(&g, 22..=22, 0);
    let add = [centre(&g, [23, 1, 1])];
    for p in kinds() {
        let (upd, all) = check(&g, &fr, &p, &cut, &add);
        assert!(upd < all);
    }
}

/// A cut through frame 1's voxel (x = 5) removes that frame; its cell is re-weighted
/// by its neighbours (frame indices after it shift down by one).
#[test]
fn removed_frame_goes() {
    let g = bar();
    let fr = bar_frames(&g);
    let cut = slab(&g, 5..=5, 1);
    for p in kinds() {
        let (upd, all) = check(&g, &fr, &p, &cut, &[]);
        assert!(upd < all);
    }
}

/// Through the run loop's cut stage (`app::cut::CutStage`, frames model): a
/// clamped bar cut in two by a descending blade, once with the local update
/// and once with the full rebuild (`VOXFRAME_SHAPE_REBUILD=1`). The same voxels
/// go at the same steps, every event is updated locally (on part of the map),
/// and the tip ends at the same place, bit for bit.
#[test]
fn run_loop_cut_equals_the_rebuild_path() {
    use voxframe::app::cut::CutStage;
    use voxframe::app::frames_cut::REBUILD_ENV;
    use voxframe::app::{build_model, init};
    use voxframe::cut::select::{AabbTool, PressureLaw};
    use voxframe::cut::CutParams;
    let sc = voxframe::scene::Scene::from_str(
        r#"
name = "cut_bar_local"
[volume]
shape = "box"
size = [0.24, 0.04, 0.04]
voxel = 0.01
[material]
young = 1e6
poisson = 0.3
density = 1000.0
[model]
kind = "frames"
frames = 8
frame_type = "affine"
integration_points = 32
strain = "corotational"
[solver]
mode = "dynamic"
dt = 0.01
gravity = [0.0, -9.81, 0.0]
rayleigh_mass = 0.5
[[fixed]]
box = [[-1.0, -1.0, -1.0], [0.005, 1.0, 1.0]]
"#,
        "cut_bar_local.toml",
    )
    .unwrap();
    struct Run {
        maps: Vec<Vec<bool>>,
        reports: Vec<serde_json::Value>,
        tip: [f64; 3],
        material: usize,
    }
    let run = |rebuild: bool| {
        match rebuild {
            true => std::env::set_var(REBUILD_ENV, "1"),
            false => std::env::remove_var(REBUILD_ENV),
        }
        let exec = Exec::Cpu;
        let mut p = init(&sc, &exec).unwrap();
        let mut rest = p.surface.visual.positions.clone();
        let mut sim = build_model(&sc, &exec, &mut p, &rest).unwrap();
        let g = &p.grid;
        let mats: Vec<usize> = (0..g.len()).filter(|&v| g.is_material(v)).collect();
        let lo = g.centre(mats[0]);
        let hi = g.centre(*mats.last().unwrap());
        let h = g.spacing;
        let material = mats.len();
        let mut stage = CutStage::new(&p, 1, PressureLaw::Penalty(1e12), CutParams::default());
        let mut maps = Vec::new();
        for k in 0..24 {
            sim.step(sc.solver.mode).unwrap();
            sim.sync().unwrap();
            let t = (k + 1) as f64 * sc.solver.dt;
            let bottom = (hi[1] + 0.6 * h - 0.4 * t).max(lo[1] - 3.0 * h);
            let x = lo[0] + 13.0 * h;
            let blade = AabbTool {
                lo: [x - 0.7 * h, bottom, lo[2] - 2.0 * h],
                hi: [x + 0.7 * h, bottom + 0.1, hi[2] + 2.0 * h],
                threshold: Some(0.0),
            };
            stage
                .apply_step(k + 1, &[&blade], &sc, &exec, &mut p, &mut *sim, &mut rest)
                .unwrap();
            maps.push((0..p.grid.len()).map(|v| p.grid.is_material(v)).collect());
        }
        let tip = sim
            .displacement([hi[0], hi[1], 0.5 * (lo[2] + hi[2])])
            .unwrap();
        std::env::remove_var(REBUILD_ENV);
        Run {
            maps,
            reports: stage.updates.clone(),
            tip,
            material,
        }
    };
    let (a, b) = (run(false), run(true));
    assert!(a.reports.len() >= 2, "{} cut events", a.reports.len());
    for (ra, rb) in a.reports.iter().zip(&b.reports) {
        eprintln!(
            "local: {} voxels updated, [shape, model] {} ms; rebuild: [shape, model] {} ms",
            ra["shape_updated_voxels"], ra["ms"], rb["ms"]
        );
        assert!(ra["shape_full_rebuild"].is_null(), "{ra}");
        assert_eq!(rb["shape_full_rebuild"], REBUILD_ENV.to_string() + "=1");
        let upd = ra["shape_updated_voxels"].as_u64().unwrap() as usize;
        assert!(upd > 0 && upd < a.material, "{upd} of {}", a.material);
        for key in ["frames_removed", "frames_added", "integration_points"] {
            assert_eq!(ra[key], rb[key], "{key}");
        }
    }
    assert_eq!(a.reports.len(), b.reports.len());
    for (k, (ma, mb)) in a.maps.iter().zip(&b.maps).enumerate() {
        assert!(ma == mb, "the maps differ after step {}", k + 1);
    }
    let d = (0..3)
        .map(|c| (a.tip[c] - b.tip[c]).abs())
        .fold(0.0, f64::max);
    let m = (0..3).map(|c| b.tip[c].abs()).fold(0.0, f64::max);
    eprintln!(
        "tip: local {:?}, rebuild {:?} (|diff| {d:.2e} of {m:.2e})",
        a.tip, b.tip
    );
    // Bit-identical shape functions give the same model, hence the same motion.
    assert!(m > 0.0 && d == 0.0, "tip {:?} vs {:?}", a.tip, b.tip);
}
