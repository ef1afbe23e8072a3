//! Marching-cubes throughput, CPU twin and GPU pipeline: voxels/s and
//! triangles/s at 128³ and 256³ (512³ with VOXFRAME_BENCH_512=1), on a sphere
//! (R = 0.4) and a gyroid (dense surface, most cells active). GPU "gpu" rows are
//! wall time of `marching_cubes_gpu` (upload, 4 kernels + 3 scans, two
//! readbacks); "gpuK" rows count only its kernel phases (`McStats::kernels_ms`).
//!
//! `cargo bench --bench mc` (add `--profile dev` to reuse debug dependencies).

use std::time::Instant;
use voxframe::gpu::Gpu;
use voxframe::mesh::marching_cubes::{marching_cubes_cpu, marching_cubes_gpu};

fn best<F: FnMut() -> (f64, usize)>(reps: usize, mut f: F) -> (f64, usize) {
    (0..reps)
        .map(|_| f())
        .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
}

fn main() {
    let mut sizes = vec![128usize, 256];
    if std::env::var("VOXFRAME_BENCH_512").as_deref() == Ok("1") {
        sizes.push(512);
    }
    let gpu = match Gpu::new() {
        Ok(g) => {
            println!(
                "adapter: {} ({:?}, {:?})",
                g.info.name, g.info.backend, g.info.device_type
            );
            Some(g)
        }
        Err(e) => {
            println!("no adapter ({e}): CPU only");
            None
        }
    };
    println!(
        "{:>5} {:>7} {:>4} {:>10} {:>11} {:>10} {:>10}",
        "N", "field", "path", "ms", "triangles", "Mvox/s", "Mtri/s"
    );
    for &n in &sizes {
        for gyroid in [false, true] {
            let vol = voxframe::bench::fixtures::mc_field(n, gyroid).unwrap();
            let name = if gyroid { "gyroid" } else { "sphere" };
            let cells = vol.cell_count() as f64;
            let reps = if n >= 256 { 2 } else { 3 };
            let row = |path: &str, (ms, tris): (f64, usize)| {
                println!(
                    "{n:>5} {name:>7} {path:>4} {ms:>10.1} {tris:>11} {:>10.1} {:>10.2}",
                    cells / ms * 1e-3,
                    tris as f64 / ms * 1e-3
                );
            };
            row(
                "cpu",
                best(reps, || {
                    let t = Instant::now();
                    let m = marching_cubes_cpu(&vol).unwrap();
                    (t.elapsed().as_secs_f64() * 1e3, m.stats.triangles)
                }),
            );
            if let Some(g) = &gpu {
                let _ = marching_cubes_gpu(g, &vol); // warm-up: pipelines
                let (mut kern, mut tris) = (f64::INFINITY, 0);
                row(
                    "gpu",
                    best(reps, || {
                        let t = Instant::now();
                        let m = marching_cubes_gpu(g, &vol).unwrap();
                        kern = kern.min(m.stats.kernels_ms);
                        tris = m.stats.triangles;
                        (t.elapsed().as_secs_f64() * 1e3, m.stats.triangles)
                    }),
                );
                row("gpuK", (kern, tris));
            }
        }
    }
}
