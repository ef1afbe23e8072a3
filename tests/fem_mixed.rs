//! Mixed coarse cells (stiffness contrast over `coarse::MAX_MODE_CONTRAST`)
//! condensed from their fine voxels (`fem::condensed`): the bench's
//! rigid-middle plate and the demo steak against level 0.

use voxframe::bench::{measure, scenes};
use voxframe::gpu::Exec;

fn timing() -> measure::Timing {
    measure::Timing {
        settle: 0,
        measure: 1,
    }
}

/// `error_l2` of the bench scene (`HEXMIX_SCENE`; default the rigid-middle
/// plate) at each level against its reference (finest hexfem, static).
fn plate_errors(levels: &[u32]) -> (String, Vec<(u32, f64)>) {
    let v = match std::env::var("HEXMIX_SCENE").as_deref() {
        Ok("plate") => scenes::plate(0.01, 0.005, false).unwrap(),
        Ok("cantilever") => scenes::cantilever(0.02, 0.01).unwrap(),
        Ok("bar") => scenes::three_material_bar(0.01, 0.005).unwrap(),
        _ => scenes::plate(0.01, 0.005, true).unwrap(),
    };
    let r = measure::measure(&v.reference, &Exec::Cpu, timing(), 0).unwrap();
    assert!(r.solve_error.is_none(), "{:?}", r.solve_error);
    let errors = levels
        .iter()
        .map(|&l| {
            let mut s = v.scene.clone();
            s.model.levels = l;
            let m = measure::measure(&s, &Exec::Cpu, timing(), 0).unwrap();
            assert!(m.solve_error.is_none(), "level {l}: {:?}", m.solve_error);
            if std::env::var("HEXMIX_PROBES").is_ok() {
                for (a, b) in m.probes.iter().zip(&r.probes) {
                    eprintln!(
                        "  L{l} probe {:.3e} {:.3e} {:.3e} (ref {:.3e} {:.3e} {:.3e})",
                        a[0], a[1], a[2], b[0], b[1], b[2]
                    );
                }
            }
            (l, measure::errors(&m.probes, &r.probes).0)
        })
        .collect();
    (v.name, errors)
}

/// With `HEXMIX_TABLE=plate,steak` (either or both): the tables of
/// docs/bench/hexfem_coarse.md
/// (`HEXMIX_SCENE` = plate | cantilever | bar swaps the rigid-middle plate).
#[test]
fn table_mixed() {
    let Ok(which) = std::env::var("HEXMIX_TABLE") else {
        return;
    };
    if which.contains("plate") {
        let (name, errors) = plate_errors(&[0, 1, 2, 3]);
        for (l, e) in errors {
            eprintln!("{name} L{l}: error_l2 {e:.3e}");
        }
    }
    if which.contains("steak") {
        let v = scenes::steak(0.008, 0.008, 12).unwrap();
        let t0 = std::time::Instant::now();
        let r = measure::measure(&v.reference, &Exec::Cpu, timing(), 12).unwrap();
        eprintln!("steak L0 {:.1} s", t0.elapsed().as_secs_f64());
        for l in 1..4 {
            let mut s = v.scene.clone();
            s.model.levels = l;
            let t0 = std::time::Instant::now();
            let m = measure::measure(&s, &Exec::Cpu, timing(), 12).unwrap();
            for (a, b) in m.probes.iter().zip(&r.probes) {
                eprintln!(
                    "  L{l} probe y {:.3e} (L0 {:.3e}) ratio {:.3}",
                    a[1],
                    b[1],
                    a[1] / b[1]
                );
            }
            eprintln!(
                "steak L{l}: error_l2 {:.3e} ({:.1} s, init {:?})",
                measure::errors(&m.probes, &r.probes).0,
                t0.elapsed().as_secs_f64(),
                m.init_stages.get("model.condense")
            );
        }
    }
}
