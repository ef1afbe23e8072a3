//! Speed against error: the same matrix as `voxframe bench` (quick unless
//! `VOXFRAME_BENCH_FULL=1`), written to `target/bench-speed-error/`; prints the
//! markdown table (scene, config, init ms, ms/step, CG iterations, errors).
//! `VOXFRAME_BENCH_STABILITY=1` adds the full-size stability cases;
//! `VOXFRAME_BENCH_SCENES=a,b` keeps scenes whose name contains a or b
//! (`none`: stability only); `VOXFRAME_BENCH_CPU_ONLY=1` skips the GPU.

use voxframe::bench::{run, BenchOptions};

fn main() {
    let full = std::env::var("VOXFRAME_BENCH_FULL").as_deref() == Ok("1");
    let opts = BenchOptions {
        quick: !full,
        out: std::path::PathBuf::from("target/bench-speed-error"),
        stability: std::env::var("VOXFRAME_BENCH_STABILITY").as_deref() == Ok("1"),
        scenes: std::env::var("VOXFRAME_BENCH_SCENES")
            .map(|s| s.split(',').map(str::to_string).collect())
            .unwrap_or_default(),
        backends: if std::env::var("VOXFRAME_BENCH_CPU_ONLY").as_deref() == Ok("1") {
            vec![voxframe::gpu::BackendChoice::Cpu]
        } else {
            vec![
                voxframe::gpu::BackendChoice::Cpu,
                voxframe::gpu::BackendChoice::Auto,
            ]
        },
        ..Default::default()
    };
    match run(&opts) {
        Ok(r) => println!("{}", voxframe::bench::markdown(&r)),
        Err(e) => {
            eprintln!("speed_error: {e}");
            std::process::exit(1);
        }
    }
}
