//! Layered-depth-image collision: time of one pair's narrow phase (three axes,
//! volume and dV/dx) against triangle count and resolution, CPU twin and GPU.
//! `cargo bench --bench collision` (VOXFRAME_BENCH_BIG=1 adds the 1M-triangle
//! pair on the GPU, and 1M at 256). The GPU figure includes uploading the
//! meshes and reading back V and dV/dx. Software adapters (lavapipe, llvmpipe)
//! are not GPU performance. `VOXFRAME_BENCH_ONLY=100000x64` runs only the rows
//! of that triangle count and resolution (for profiling); `WGPU_BACKEND=dx12`
//! finds no adapter on Linux, so only the CPU column runs.

use std::time::Instant;
use voxframe::collide::{ldi, ldi_gpu};
use voxframe::gpu::Gpu;

/// A closed latitude-longitude sphere of `4 n (n − 1)` triangles.
fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    std::hint::black_box(f());
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(f());
    }
    t.elapsed().as_secs_f64() * 1e3 / reps as f64
}

fn main() {
    let gpu = Gpu::new().ok();
    let big = std::env::var("VOXFRAME_BENCH_BIG").is_ok();
    let adapter = gpu.as_ref().map_or("none".into(), |g| {
        format!("{} ({})", g.info.name, g.backend_name())
    });
    println!(
        "adapter: {adapter}; cpu: {} threads (the twin runs its three axes in parallel)",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    println!(
        "{:>10} {:>5} {:>10} {:>9} {:>10} {:>10}",
        "triangles", "res", "fragments", "overflow", "cpu ms", "gpu ms"
    );
    let pair = voxframe::bench::fixtures::sphere_pair;
    let mut runs: Vec<(usize, u32)> = [10_000, 100_000, 1_000_000]
        .iter()
        .map(|&t| (t, 64))
        .collect();
    runs.extend([32, 128, 256].iter().map(|&r| (100_000, r)));
    if big {
        runs.push((1_000_000, 256));
    }
    if let Ok(only) = std::env::var("VOXFRAME_BENCH_ONLY") {
        runs.retain(|&(t, r)| format!("{t}x{r}") == only);
    }
    for (tris, res) in runs {
        let (a, b) = pair(tris);
        let p = ldi::LdiParams {
            resolution: res,
            ..Default::default()
        };
        let reps = if tris >= 1_000_000 { 3 } else { 10 };
        let c = ldi::pair_cpu(&a, &b, &p);
        let cpu = time(reps, || ldi::pair_cpu(&a, &b, &p));
        let gpu_ms = match &gpu {
            Some(g) if tris < 1_000_000 || big => {
                time(reps, || ldi_gpu::pair_gpu(g, &a, &b, &p).unwrap())
            }
            _ => f64::NAN,
        };
        println!(
            "{:>10} {:>5} {:>10} {:>9} {:>10.2} {:>10.2}",
            a.triangles.len() + b.triangles.len(),
            res,
            c.fragments,
            c.overflow,
            cpu,
            gpu_ms
        );
    }
}
