//! Steps per second of the hexahedral model, CPU and GPU paths.
//!
//! Cases: (a) a 96 000-voxel block (64×50×30) simulated on coarse levels 3 and
//! 2 (the thesis's cutting scene ran its whole pipeline at 16 FPS with ~500
//! elements); (b) the SofaCUDA benchmark beam of 16×16×76 hexahedra on the fine
//! level. Each step is one linearised implicit Euler step with a fixed budget
//! of 25 CG iterations (no convergence check: `require_convergence = false`, as
//! SofaCUDA's benchmark) and also, for the coarse cases, the engine's default
//! step: up to 4 Newton iterations, CG to 1e-5.
//!
//! (c) `statics`: the static solve (time, Newton iterations, load-increment
//! cuts) of `tests/fem_plate.rs`'s contrast plates (1e4, 1e6) and the
//! 32×4×4-voxel cantilever of `tests/fem_coarse.rs` at levels 0-3, with the
//! default plane-hat coarse elements.
//!
//! `cargo bench --bench hexfem` (quick: 3 steps per path). Environment:
//! `HEXFEM_STEPS=n` steps per path, `HEXFEM_CASES=build,coarse,beam,statics`
//! to choose (`build`: model build time per coarse element kind).

use std::time::Instant;
use voxframe::bench::fixtures::block;
use voxframe::fem::{HexModel, HexParams, Region};
use voxframe::gpu::{Exec, Gpu};
use voxframe::solve::CgParams;
use voxframe::voxel::VoxelGrid;

/// Model build time (hierarchy, condensation, boundary conditions; CPU) of
/// each coarse element kind: incompatible modes cost a larger projection per
/// voxel and an elimination of `9 (n − 1)` modes per element.
fn build_times(grid: &VoxelGrid) {
    use voxframe::fem::CoarseElement;
    for levels in [2, 3] {
        for coarse in [
            CoarseElement::Trilinear,
            CoarseElement::Bubble,
            CoarseElement::PlaneHats,
        ] {
            let p = HexParams {
                levels,
                coarse,
                ..Default::default()
            };
            let t = Instant::now();
            match HexModel::build(&Exec::Cpu, grid, &p) {
                Ok(m) => println!(
                    "block 96k voxels, level {levels}, {coarse:?}: build {:.0} ms ({} elements)",
                    1e3 * t.elapsed().as_secs_f64(),
                    m.element_count()
                ),
                Err(e) => println!("level {levels} {coarse:?}: build failed: {e}"),
            }
        }
    }
}

/// `newton`: Newton iterations per step at most (1 = one linearisation, as
/// SofaCUDA's implicit Euler; the default of the engine is 4 with a 1e-3
/// residual test).
fn run(
    name: &str,
    exec: &Exec,
    grid: &VoxelGrid,
    levels: u32,
    cg: CgParams,
    newton: usize,
    steps: usize,
) {
    let p = HexParams {
        levels,
        fixed: vec![Region::Box {
            min: [-1.0; 3],
            max: [0.0, 10.0, 10.0],
        }],
        euler: voxframe::solve::EulerParams {
            dt: 0.01,
            cg: cg.clone(),
            newton_iterations: newton,
            ..Default::default()
        },
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut m = match HexModel::build(exec, grid, &p) {
        Ok(m) => m,
        Err(e) => {
            println!("{name}: build failed: {e}");
            return;
        }
    };
    let build = t0.elapsed().as_secs_f64();
    // One warm-up step (pipelines, caches).
    if let Err(e) = m.step() {
        println!("{name}: step failed: {e}");
        return;
    }
    let _ = m.sync();
    let t = Instant::now();
    let (mut its, mut solves) = (0, 0);
    for _ in 0..steps {
        let r = m.step().unwrap_or_default();
        its += r.cg.iterations;
        solves += r.newton_iterations;
    }
    let _ = m.sync();
    let dt = t.elapsed().as_secs_f64();
    let budget = if cg.require_convergence {
        format!("tol {:.0e}", cg.tolerance)
    } else {
        format!("{} its", cg.max_iterations)
    };
    println!(
        "{name:<44} {:>7} el {:>7} nodes  build {build:>7.2} s  {:>9.2} steps/s  ({} CG its/step, {budget}, {:.1} solves/step of at most {newton})",
        m.element_count(),
        m.node_count(),
        steps as f64 / dt,
        its / steps.max(1),
        solves as f64 / steps.max(1) as f64,
    );
}

/// `tests/fem_plate.rs`'s plate: 48×12×2 millimetre voxels, soft 1e5 Pa with
/// a middle third `contrast` times stiffer, ν = 0.3, clamped on x = 0, 5 kPa
/// on x = L; and the cantilever under its own weight.
fn statics(execs: &[(String, Exec)]) {
    use voxframe::voxel::Material as M;
    let h = 1e-3;
    let plate = voxframe::bench::fixtures::contrast_plate;
    let face = voxframe::scene::Load {
        region: voxframe::scene::Region::Box {
            min: [0.048 - 1e-6, -1.0, -1.0],
            max: [0.048 + 1e-6, 1.0, 1.0],
        },
        force: [5e3 * 12.0 * 2.0 * h * h, 0.0, 0.0],
    };
    let mut beam = VoxelGrid::empty([32, 4, 4], 0.025, [0.0; 3]);
    for i in 0..beam.len() {
        beam.set(
            i,
            M {
                density: 1000.0,
                young: 5e7,
                poisson: 0.3,
            },
            1,
        );
    }
    let clamp = vec![Region::Box {
        min: [-1.0; 3],
        max: [1e-6, 1.0, 1.0],
    }];
    for (label, exec) in execs {
        for (name, g, probe) in [
            ("plate 1e4", plate(1e4), [0.048, 0.006, 0.001]),
            ("plate 1e6", plate(1e6), [0.048, 0.006, 0.001]),
            ("cantilever 32x4x4", beam.clone(), [0.8, 0.05, 0.05]),
        ] {
            for levels in 0..4 {
                let is_plate = name.starts_with("plate");
                let p = HexParams {
                    levels,
                    gravity: if is_plate {
                        [0.0; 3]
                    } else {
                        [0.0, 0.0, -9.81]
                    },
                    fixed: clamp.clone(),
                    node_forces: if is_plate {
                        face.node_forces(&g).unwrap()
                    } else {
                        Vec::new()
                    },
                    ..Default::default()
                };
                let t = Instant::now();
                let mut m = match HexModel::build(exec, &g, &p) {
                    Ok(m) => m,
                    Err(e) => {
                        println!("{name} level {levels}, {label}: build failed: {e}");
                        continue;
                    }
                };
                let build = t.elapsed().as_secs_f64();
                match m.solve_static() {
                    Ok(r) => {
                        let _ = m.sync();
                        let d = m.probe(probe).unwrap_or([f64::NAN; 3]);
                        println!(
                            "static {name:<18} level {levels}, {label}: {:>6} free DOFs  build {build:.3} s  solve {:.3} s  {} Newton, {} sub-steps ({} cuts), residual {:.1e}, probe {:.5e} m",
                            m.free_dofs(),
                            r.seconds,
                            r.newton_iterations,
                            r.sub_steps,
                            r.load_cuts,
                            r.residual,
                            if is_plate { d[0] } else { d[2] },
                        );
                    }
                    Err(e) => println!("static {name} level {levels}, {label}: {e}"),
                }
            }
        }
    }
}

fn main() {
    let steps: usize = std::env::var("HEXFEM_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let cases =
        std::env::var("HEXFEM_CASES").unwrap_or_else(|_| "build,coarse,beam,statics".into());
    let gpu = Gpu::new().ok().map(std::sync::Arc::new);
    let mut execs = vec![("cpu".to_string(), Exec::Cpu)];
    match &gpu {
        Some(g) => execs.push((
            format!("gpu {} ({})", g.info.name, g.backend_name()),
            Exec::Gpu(g.clone()),
        )),
        None => println!("no GPU adapter: CPU only"),
    }
    let fixed = CgParams {
        max_iterations: 25,
        tolerance: 0.0,
        require_convergence: false,
        ..Default::default()
    };
    let tol = CgParams {
        tolerance: 1e-5,
        max_iterations: 2000,
        ..Default::default()
    };
    println!("hexfem bench: {steps} steps per path (after 1 warm-up), dt = 0.01 s");
    if cases.contains("build") {
        build_times(&block([64, 50, 30], 0.005));
    }
    if cases.contains("coarse") {
        let g = block([64, 50, 30], 0.005);
        for (label, exec) in &execs {
            for levels in [3, 2] {
                run(
                    &format!("block 96k voxels, level {levels}, {label}"),
                    exec,
                    &g,
                    levels,
                    fixed.clone(),
                    1,
                    steps,
                );
                run(
                    &format!("block 96k voxels, level {levels}, {label}"),
                    exec,
                    &g,
                    levels,
                    tol.clone(),
                    4,
                    steps,
                );
            }
        }
    }
    if cases.contains("statics") {
        statics(&execs);
    }
    if cases.contains("beam") {
        let g = block([76, 16, 16], 0.01);
        for (label, exec) in &execs {
            run(
                &format!("SofaCUDA beam 16x16x76, {label}"),
                exec,
                &g,
                0,
                fixed.clone(),
                1,
                steps,
            );
        }
    }
}
