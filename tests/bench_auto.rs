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

fn entry(scene: &str, curve: &str, ms: f64, err: f64) -> voxframe::bench::Entry {
    use voxframe::bench::config::{Backend, Config};
    voxframe::bench::Entry {
        scene: scene.into(),
        config: Config::hexfem(0, Backend::Cpu),
        label: "L0".into(),
        curve: curve.into(),
        init_ms: 1.0,
        init_stages: Default::default(),
        ms_per_step: ms,
        cg_iterations: 1.0,
        error_l2: err,
        error_max: err,
        error_l2_analytic: None,
        error_max_analytic: None,
        solve_ms: 0.0,
        solve_cg_iterations: 0,
        converged: true,
        frames: 0,
        integration_points: 0,
        failed: None,
    }
}

/// The picture (plotters, bundled font): one panel per scene plus the legend,
/// each curve's colour drawn, text drawn without system fonts, the PNG whole.
#[test]
fn speed_error_picture() {
    let entries = vec![
        entry("beam", "hexfem/cpu", 1.0, 0.1),
        entry("beam", "hexfem/cpu", 10.0, 0.01),
        entry("beam", "frames/cpu", 0.5, 0.3),
        entry("plate", "hexfem/cpu", 2.0, 0.05),
        entry("plate", "frames/cpu", 100.0, 50.0), // off scale: counted, not drawn
    ];
    let dir = std::env::temp_dir().join(format!("vf-plot-{}", std::process::id()));
    voxframe::io::ensure_dir(&dir).unwrap();
    let path = dir.join("speed_vs_error.png");
    plot::write(&path, &entries, "cpu reference").unwrap();
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    // Two scenes and the legend: 2 columns x 2 rows of 520 x 380.
    assert_eq!((info.width, info.height), (1040, 760));
    let px: Vec<[u8; 3]> = buf.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let count = |c: [u8; 3]| px.iter().filter(|&&p| p == c).count();
    // The first two palette colours (curves) and black (axes, text, rings).
    assert!(count([31, 119, 180]) > 200, "curve 1 missing");
    assert!(count([255, 127, 14]) > 200, "curve 2 missing");
    assert!(count([0, 0, 0]) > 2000, "axes and text missing");
    // Text is antialiased: the legend's cell (after the scenes, row 2 left)
    // holds grey levels of the bundled font.
    let legend_grey = (380..760)
        .flat_map(|y| (0..520).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = px[y * 1040 + x];
            p[0] == p[1] && p[1] == p[2] && p[0] > 30 && p[0] < 220
        })
        .count();
    assert!(
        legend_grey > 100,
        "no antialiased text in the legend ({legend_grey})"
    );
    let _ = std::fs::remove_dir_all(dir);
}
