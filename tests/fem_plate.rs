//! Static solves that converge on stiffness contrasts (issue 14, item 2): the
//! thesis's fig. 6.2b plate, a thin plate of millimetre voxels, soft (1e5 Pa)
//! with a stiff middle third, ν = 0.3, clamped on the face x = 0 and pulled by
//! a 5 kPa traction on the face x = L. Block-Jacobi CG Newton stopped at a
//! residual of 2.6e-1 (level 0) and 1.4e3 (level 1) at contrast 1e4.
//!
//! Every level 0..=3 must reach the 1e-6 force residual at contrasts 1e4 and
//! 1e6 (CPU path, direct solve), and its end displacement must match
//! - the 1-D estimate `σ (2L/3) / E_soft` (the stiff third barely stretches)
//!   within 8 % at level 0: the clamp and the stiff part hold the Poisson
//!   contraction, which stiffens the plate a little;
//! - level 0 within 3 % at levels 1 and 2 and 6 % at level 3 (the stiff third
//!   fills whole coarse cells, which are aligned with it; a level-3 cell is
//!   8 mm, the plate 2 mm thick: partial cells. Measured −0.6, −1.9, −4.6 %).

use voxframe::fem::{HexModel, HexParams, Region};
use voxframe::gpu::Exec;
use voxframe::voxel::VoxelGrid;

const H: f64 = 1e-3;
const DIMS: [usize; 3] = [48, 12, 2];
const TRACTION: f64 = 5e3;
const SOFT: f64 = 1e5;

/// The plate, lattice-aligned at the origin so that coarse cells hold the
/// stiff third [16, 32) mm exactly.
fn plate(contrast: f64) -> VoxelGrid {
    voxframe::bench::fixtures::contrast_plate(contrast)
}

fn params(levels: u32) -> HexParams {
    let l = DIMS[0] as f64 * H;
    let area = DIMS[1] as f64 * DIMS[2] as f64 * H * H;
    // Traction by tributary area over the end face's nodes.
    let face = voxframe::scene::Load {
        region: voxframe::scene::Region::Box {
            min: [l - 1e-6, -1.0, -1.0],
            max: [l + 1e-6, 1.0, 1.0],
        },
        force: [TRACTION * area, 0.0, 0.0],
    };
    HexParams {
        levels,
        gravity: [0.0; 3],
        fixed: vec![Region::Box {
            min: [-1.0; 3],
            max: [1e-6, 1.0, 1.0],
        }],
        node_forces: face.node_forces(&plate(1.0)).unwrap(),
        ..Default::default()
    }
}

/// Mean x displacement of the end face's centre line.
fn end(m: &HexModel) -> f64 {
    let l = DIMS[0] as f64 * H;
    let (y, z) = (DIMS[1] as f64 * H / 2.0, DIMS[2] as f64 * H / 2.0);
    m.probe([l, y, z]).unwrap()[0]
}

#[test]
fn contrast_plates_converge_at_every_level() {
    let l = DIMS[0] as f64 * H;
    let estimate = TRACTION * (2.0 * l / 3.0) / SOFT;
    for contrast in [1e4, 1e6] {
        let g = plate(contrast);
        let mut fine = 0.0;
        for level in 0..=3 {
            let p = params(level);
            let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
            let r = m
                .solve_static()
                .unwrap_or_else(|e| panic!("contrast {contrast:.0e} level {level}: {e}"));
            let d = end(&m);
            if level == 0 {
                fine = d;
            }
            eprintln!(
                "contrast {contrast:.0e} level {level}: end {d:.5e} m (1-D {estimate:.5e}, {:+.2}%; level 0 {:+.2}%), {} Newton, residual {:.1e}, direct {}, {:.2} s",
                100.0 * (d / estimate - 1.0),
                100.0 * (d / fine - 1.0),
                r.newton_iterations,
                r.residual,
                r.direct,
                r.seconds
            );
            assert!(r.direct && r.residual <= p.statics.tolerance);
            if level == 0 {
                assert!(
                    d < estimate && d > 0.92 * estimate,
                    "level 0 against 1-D: {d} vs {estimate}"
                );
            } else {
                let tol = if level == 3 { 0.06 } else { 0.03 };
                assert!(
                    (d / fine - 1.0).abs() < tol,
                    "level {level} against level 0: {d} vs {fine}"
                );
            }
        }
    }
}

/// The default plane-hat elements at level 3, contrast 1e6, in one requested
/// load step: the Newton stalled at a residual of 1.3e-2 before load
/// increments were cut; now it converges through cuts (reported), and the
/// trilinear cells need none.
#[test]
fn stalled_load_increment_is_cut() {
    let g = plate(1e6);
    let p = params(3);
    assert_eq!(p.statics.load_steps, 1);
    let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let r = m.solve_static().unwrap();
    eprintln!("plane hats L3: {r:?}");
    assert!(r.residual <= p.statics.tolerance);
    assert!(r.load_cuts > 0 && r.sub_steps > 1, "{r:?}");
    let mut t = p.clone();
    t.coarse = voxframe::fem::CoarseElement::Trilinear;
    let r = HexModel::build(&Exec::Cpu, &g, &t)
        .unwrap()
        .solve_static()
        .unwrap();
    assert!(r.load_cuts == 0 && r.sub_steps == 1, "{r:?}");
}

#[test]
fn matrix_free_newton_reports_the_residual_it_reached() {
    // The former path (block-Jacobi CG Newton) on the 1e4 plate: it must fail
    // with the residual reached, and leave the partial state in the model.
    let g = plate(1e4);
    let mut p = params(0);
    p.direct_max_dofs = 0;
    p.statics.max_newton = 3;
    p.statics.cg.max_iterations = 50;
    p.statics.cg.require_convergence = false;
    let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    let e = m.solve_static().unwrap_err().to_string();
    assert!(e.contains("not converged") && e.contains("residual"), "{e}");
    assert!(end(&m) > 0.0, "partial state kept");
}

#[test]
fn failed_static_run_writes_a_partial_report() {
    let dir = std::env::temp_dir().join("voxframe-fem-plate-partial");
    let _ = std::fs::remove_file(dir.join("report.partial.json"));
    let text = "[volume]\nsize = [0.04, 0.01, 0.01]\nvoxel = 0.01\n[material]\nyoung = 1e5\n\
                [model]\nkind = \"hexfem\"\n[solver]\nmode = \"static\"\nnewton_iterations = 1\n\
                residual_tolerance = 1e-15\n\
                [[fixed]]\nbox = [[-0.001, -1, -1], [0.001, 1, 1]]\n\
                [[probe]]\nname = \"tip\"\npoint = [0.04, 0.005, 0.005]\n";
    let s = voxframe::scene::Scene::from_str(text, "<partial>").unwrap();
    let e = voxframe::app::run(&s, &dir, &Exec::Cpu, &Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("residual"), "{e}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.partial.json")).unwrap())
            .unwrap();
    assert!(r["error"].as_str().unwrap().contains("residual"));
    assert!(
        r["probes"][0]["displacement"][1].as_f64().unwrap() < 0.0,
        "{r}"
    );
}

#[test]
fn static_run_reports_its_load_sub_steps() {
    let dir = std::env::temp_dir().join("voxframe-fem-plate-substeps");
    let text = "[volume]\nsize = [0.04, 0.01, 0.01]\nvoxel = 0.01\n[material]\nyoung = 1e5\n\
                [model]\nkind = \"hexfem\"\n[solver]\nmode = \"static\"\n\
                [[fixed]]\nbox = [[-0.001, -1, -1], [0.001, 1, 1]]\n";
    let s = voxframe::scene::Scene::from_str(text, "<substeps>").unwrap();
    voxframe::app::run(&s, &dir, &Exec::Cpu, &Default::default()).unwrap();
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let st = &r["model"]["static"];
    assert_eq!(st["sub_steps"].as_u64(), Some(1), "{st}");
    assert_eq!(st["load_cuts"].as_u64(), Some(0), "{st}");
}

#[test]
fn gpu_plate_converges() {
    // The GPU model solves statics of this size on the host (direct) and
    // writes the state back to the device; check the device state is current.
    let Ok(gpu) = voxframe::gpu::Gpu::new() else {
        if std::env::var("VOXFRAME_ALLOW_NO_GPU").as_deref() == Ok("1") {
            return;
        }
        panic!("no GPU adapter (set VOXFRAME_ALLOW_NO_GPU=1 to skip)");
    };
    let g = plate(1e6);
    let p = params(1);
    let mut c = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    c.solve_static().unwrap();
    let mut m = HexModel::build(&Exec::Gpu(std::sync::Arc::new(gpu)), &g, &p).unwrap();
    let r = m.solve_static().unwrap();
    assert!(r.residual <= p.statics.tolerance);
    m.sync().unwrap();
    assert!(
        (end(&m) / end(&c) - 1.0).abs() < 1e-6,
        "{} {}",
        end(&m),
        end(&c)
    );
}
