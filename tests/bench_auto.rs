//! `[model] budget_ms` / `target_error`: the study's choice obeys its rule, and
//! the bench's error metric and Pareto front are what the docs say.

use voxframe::bench::{auto, measure, plot};
use voxframe::gpu::Exec;
use voxframe::scene::Scene;

fn bar(extra: &str) -> Scene {
    Scene::from_str(
        &format!(
            "[volume]\nshape = \"box\"\nsize = [0.12, 0.03, 0.03]\nvoxel = 0.01\n\
             [material]\nyoung = 1e5\n[model]\nkind = \"hexfem\"\nstrain = \"corotational\"\n{extra}\n\
             [solver]\nmode = \"static\"\ncg_iterations = 2000\n[[fixed]]\nbox = [[0.0, 0.0, 0.0], [0.01, 0.03, 0.03]]\n\
             [[probe]]\npoint = [0.11, 0.015, 0.015]\n[[probe]]\npoint = [0.06, 0.015, 0.015]\n"
        ),
        "auto.toml",
    )
    .unwrap()
}

#[test]
fn target_error_picks_fastest_meeting_it() {
    let (s, r) = auto::choose(&bar("target_error = 0.5"), &Exec::Cpu).unwrap();
    let ran: Vec<_> = r.candidates.iter().filter(|c| c.failed.is_none()).collect();
    assert!(ran.len() >= 2, "{:?}", r.candidates);
    let c = &r.candidates[r.chosen];
    assert!(c.error <= 0.5, "chosen error {} > target", c.error);
    for o in &ran {
        if o.error <= 0.5 {
            assert!(
                c.ms_per_step <= o.ms_per_step,
                "{} slower than {}",
                c.ms_per_step,
                o.ms_per_step
            );
        }
    }
    assert_eq!(Some(s.model.levels), c.levels);
    assert!(s.model.target_error.is_none());
    // The richest (level 0) is the error reference: its own error is 0.
    let rich = r
        .candidates
        .iter()
        .rev()
        .find(|c| c.failed.is_none())
        .unwrap();
    assert_eq!(rich.error, 0.0);
}

#[test]
fn tiny_budget_falls_back_to_fastest() {
    let (_, r) = auto::choose(&bar("budget_ms = 1e-9"), &Exec::Cpu).unwrap();
    let c = &r.candidates[r.chosen];
    assert!(r.reason.contains("fastest"), "{}", r.reason);
    for o in r.candidates.iter().filter(|c| c.failed.is_none()) {
        assert!(c.ms_per_step <= o.ms_per_step);
    }
}

#[test]
fn run_records_auto_model() {
    let dir = std::env::temp_dir().join(format!("vf-auto-{}", std::process::id()));
    let rep = voxframe::app::run(
        &bar("budget_ms = 1e6"),
        &dir,
        &Exec::Cpu,
        &Default::default(),
    )
    .unwrap();
    let a = rep.extra.get("auto_model").expect("auto_model in report");
    assert!(a["candidates"].as_array().unwrap().len() >= 2);
    assert!(a["reason"].as_str().unwrap().contains("budget"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn error_metric_and_pareto() {
    let r = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
    let u = [[1.1, 0.0, 0.0], [0.0, 2.0, 0.0]];
    let (l2, mx) = measure::errors(&u, &r);
    assert!((l2 - 0.1 / 5f64.sqrt()).abs() < 1e-12);
    assert!((mx - 0.05).abs() < 1e-12);
    let pts = [(1.0, 1.0), (2.0, 0.5), (3.0, 0.7), (0.5, 2.0), (1.0, 1.5)];
    assert_eq!(plot::pareto(&pts), vec![0, 1, 3]);
}
