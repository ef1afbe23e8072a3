//! The thesis's heterogeneous plates (fig. 6.2) through the automatic frame
//! pipeline (issue #13 item 1): affine frames, default placement, shape
//! functions and integration, static small strain, against fine hexfem at
//! half the voxel size. The plate is 0.24 × 0.1 × 0.02 m at 1 cm voxels
//! (24 × 10 × 2), not the bench's 0.2 m plate.
//!
//! Straight flat parts put their frames on their principal line and take
//! its weights over each section (`sampling::axis`, `shape::axial`); before
//! that the same frames spread across the plate's soft end and locked.

use voxframe::bench::config::{Backend, Config, Family};
use voxframe::bench::measure::{errors, measure, Timing};
use voxframe::bench::scenes::plate_sized;
use voxframe::gpu::Exec;

const SIZE: [f64; 3] = [0.24, 0.1, 0.02];

/// Probes inside voxels (not on their faces, where a voxel-wise field reads
/// either side): at 0.062, 0.122, 0.182 and 0.222 m, on the centre row and a
/// fifth of the width in, mid-thickness row.
fn probes() -> Vec<[f64; 3]> {
    [0.062, 0.122, 0.182, 0.222]
        .iter()
        .flat_map(|&x| [[x, 0.052, 0.012], [x, 0.022, 0.012]])
        .collect()
}

/// Relative L2 error of `frames` affine frames (scene defaults otherwise)
/// against level-0 hexfem at 5 mm.
fn plate_error(rigid_middle: bool, frames: u32) -> f64 {
    let v = plate_sized(SIZE, &probes(), 0.01, 0.005, rigid_middle).unwrap();
    let t = Timing {
        settle: 0,
        measure: 0,
    };
    let reference = measure(&v.reference, &Exec::Cpu, t, 0).unwrap();
    assert!(
        reference.solve_error.is_none(),
        "{:?}",
        reference.solve_error
    );
    let cfg = Config {
        family: Family::FramesAffine,
        frames: Some(frames),
        ..Config::hexfem(0, Backend::Cpu)
    };
    let mut scene = cfg.apply(&v.scene);
    scene.model.levels = 0;
    scene.model.enhanced_strain = None;
    scene.model.strain = None;
    let m = measure(&scene, &Exec::Cpu, t, 0).unwrap();
    assert!(m.solve_error.is_none(), "{:?}", m.solve_error);
    let (l2, _) = errors(&m.probes, &reference.probes);
    eprintln!(
        "plate rigid_middle={rigid_middle}, {frames} frames: L2 {:.2}%",
        100.0 * l2
    );
    l2
}

/// Graded modulus (1e6 down to 1e5 Pa along x), ν = 0.3: within the issue's
/// 3 % with 4 and 8 frames. Measured: 2.27 % and 1.81 % (2.91 % at 3 frames,
/// 1.59 % at 12). Before the axis rule the bench's 0.2 m plate was 4.8 and
/// 10.8 % off at 4 and 8 frames per voxel.
#[test]
fn graded_plate_within_three_percent() {
    for n in [4, 8] {
        let e = plate_error(false, n);
        assert!(e < 0.03, "{n} frames: {:.2}%", 100.0 * e);
    }
}

/// Soft–rigid–soft thirds (the middle at 1e9 Pa): within the 3 %
/// at 6 and 8 frames. The weights of the plate are 1-D hats linear in
/// compliance along its axis (`shape::axial::write_hats`). Measured: 1.69 %
/// at 8 frames; with the copied Voronoi weights of each section it was
/// 3.09 % (5.9 % at 6), and before the axis rule the bench's plate was 25 %
/// off at 8 frames per voxel.
#[test]
fn rigid_middle_plate_within_three_percent() {
    for n in [6, 8] {
        let e = plate_error(true, n);
        assert!(e < 0.03, "{n} frames: {:.2}%", 100.0 * e);
    }
}

/// The table of docs/bench/frames_accuracy.md ("Straight flat parts"):
/// `VOXFRAME_PLATES=1 cargo test --release --test frames_plates sweep -- --nocapture`
/// runs the bench's 0.2 m plates (`bench::scenes::plate`, 1 cm voxels unless
/// `VOXFRAME_PLATES_VOXEL`, reference at half of it) with affine frames per
/// voxel as the bench configures them (corotational, no enhanced strain) at
/// `VOXFRAME_PLATES_N` frames (default 3,4,6,8,12).
#[test]
fn sweep() {
    if std::env::var("VOXFRAME_PLATES").is_err() {
        return;
    }
    let h: f64 = std::env::var("VOXFRAME_PLATES_VOXEL")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.01);
    let counts: Vec<u32> = std::env::var("VOXFRAME_PLATES_N")
        .unwrap_or("3,4,6,8,12".into())
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let t = Timing {
        settle: 0,
        measure: 0,
    };
    for rigid in [false, true] {
        let v = voxframe::bench::scenes::plate(h, 0.5 * h, rigid).unwrap();
        let reference = measure(&v.reference, &Exec::Cpu, t, 0).unwrap();
        for &n in &counts {
            let cfg = Config {
                family: Family::FramesAffine,
                levels: None,
                frames: Some(n),
                integration_points: Some("voxels".into()),
                ..Config::hexfem(0, Backend::Cpu)
            };
            let m = measure(&cfg.apply(&v.scene), &Exec::Cpu, t, 0).unwrap();
            match m.solve_error {
                None => {
                    let (l2, mx) = errors(&m.probes, &reference.probes);
                    eprintln!(
                        "rigid_middle={rigid} n{n} ({} placed): L2 {:.2}% max {:.2}%",
                        m.frames,
                        100.0 * l2,
                        100.0 * mx
                    );
                }
                Some(e) => eprintln!("rigid_middle={rigid} n{n}: {e}"),
            }
        }
    }
}
