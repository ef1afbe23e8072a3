//! Throughput of the foundation kernels (reduce, scan, Lamé) on the CPU path
//! and the GPU path. `cargo bench --bench prim` (VOXFRAME_BENCH_BIG=1 adds 16M).
//! Software adapters (lavapipe/llvmpipe) are not GPU performance.

use std::time::Instant;
use voxframe::gpu::{buffer, Gpu};
use voxframe::prim::{reduce, scan};
use voxframe::voxel::{lame, Material, VoxelGrid};

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    f();
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(f());
    }
    t.elapsed().as_secs_f64() / reps as f64
}

fn main() {
    let gpu = Gpu::new().ok();
    let adapter = gpu.as_ref().map_or("none".to_string(), |g| {
        format!("{} ({})", g.info.name, g.backend_name())
    });
    println!("adapter: {adapter}");
    let mut sizes = vec![1usize << 20];
    if std::env::var("VOXFRAME_BENCH_BIG").is_ok() {
        sizes.push(16 << 20);
    }
    println!(
        "{:<10} {:>10} {:>14} {:>14}",
        "kernel", "n", "cpu Melem/s", "gpu Melem/s"
    );
    for &n in &sizes {
        let x: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1000) as f32 * 1e-3).collect();
        let flags: Vec<u32> = (0..n).map(|i| (i % 3 == 0) as u32).collect();
        let cpu_red = time(5, || reduce::reduce_cpu(&x, reduce::Op::Sum));
        let cpu_scan = time(5, || scan::scan_cpu(&flags));
        let mut g = VoxelGrid::empty([128, 128, n / (128 * 128)], 0.01, [0.0; 3]);
        for i in 0..g.len() {
            g.set(
                i,
                Material {
                    young: 1e5 + i as f64,
                    ..Default::default()
                },
                1,
            );
        }
        let cpu_lame = time(3, || lame::compute_cpu(&g));
        let (mut gr, mut gs, mut gl) = (f64::NAN, f64::NAN, f64::NAN);
        if let Some(gpu) = &gpu {
            let bx = buffer::storage(gpu, "x", &x);
            let r = reduce::Reduce::new(gpu, &bx, n as u32, reduce::Op::Sum).unwrap();
            gr = time(10, || {
                let mut e = gpu.device.create_command_encoder(&Default::default());
                r.encode(&mut e);
                gpu.queue.submit([e.finish()]);
                gpu.wait().unwrap();
            });
            let bf = buffer::storage(gpu, "f", &flags);
            let s = scan::Scan::new(gpu, &bf, n as u32).unwrap();
            gs = time(10, || {
                let mut e = gpu.device.create_command_encoder(&Default::default());
                s.encode(&mut e);
                gpu.queue.submit([e.finish()]);
                gpu.wait().unwrap();
            });
            // Includes upload and readback: what a caller of compute_gpu pays.
            gl = time(3, || lame::compute_gpu(gpu, &g).unwrap());
        }
        let m = n as f64 * 1e-6;
        for (k, c, gg) in [
            ("reduce", cpu_red, gr),
            ("scan", cpu_scan, gs),
            ("lame+io", cpu_lame, gl),
        ] {
            println!("{:<10} {:>10} {:>14.1} {:>14.1}", k, n, m / c, m / gg);
        }
    }
}
