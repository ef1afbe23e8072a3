//! Voxels per second of the shape-function stages, CPU and GPU:
//! nearest-frame distance (k = 1), Voronoi weights (k = 4, 1 subdivision: frame
//! field + border field + kernels + gradients) and frame placement (farthest
//! point + 5 Lloyd iterations), on a heterogeneous ellipsoid of ~1M voxels, and
//! at the thesis's dragon size (7M voxels, 20 frames) with `VOXFRAME_BENCH_DRAGON=1`
//! or the argument `dragon`. `VOXFRAME_BENCH_CPU=0` skips the CPU rows,
//! `VOXFRAME_BENCH_GPU=0` the GPU rows, `VOXFRAME_BENCH_DIMS=nx,ny,nz` sets the size,
//! `VOXFRAME_BENCH_STAGES=graph,fmm2,weights,placement` picks the stages (all by
//! default; a software adapter takes tens of minutes per stage at dragon size).
//! The ellipsoid fills ~52% of its box (127×113×89 box: 0.67M material voxels).
//!
//! `cargo bench --profile dev --bench shape [-- dragon]` (the dev profile
//! reuses the prebuilt debug deps; `cargo bench` alone builds everything in
//! release). CPU-only dragon run: `VOXFRAME_BENCH_GPU=0
//! VOXFRAME_BENCH_DIMS=241,197,149 cargo bench --profile dev --bench shape`.
//!
//! Measured on the shared 2-core CI box (load average ~7 from other jobs, so
//! the times are noisy), `--profile dev` (opt-level 1), CPU rows, no hardware
//! GPU (voxels/s counts every grid voxel). "before" = the previous session:
//!
//! | stage | voxels | s (before) | s (now) | what changed |
//! |---|---|---|---|---|
//! | distance graph | 1.28M (127×113×89) | 1.21 | 0.27 | k = 1 Dijkstra on plain arrays, radix queue, table-driven 26-neighbour loop |
//! | distance fmm2 | 1.28M | 1.11 | 5.23 | now well-defined: graph support (k + 1 slots) + per-label heap + 2nd-order polish |
//! | weights k=4 sub=1 | 1.28M | 23.2 | 7.73 | radix queue, neighbour loop |
//! | farthest point (20 frames) | 1.28M | – | 0.59 | local f64 state, pruned insertion |
//! | placement (20 frames, 5 Lloyd) | 1.28M | 8.85 | 0.87 | + Lloyd recomputes only moved frames' cells |
//! | farthest point (20 frames) | 7.07M (241×197×149, dragon) | – | 4.4 | |
//! | distance graph | 7.07M | 25.6 | 5.3 (13.9 in a busier run) | |
//! | distance fmm2 | 7.07M | 24.4 | 96 (110) | (see above) |
//! | weights k=4 sub=1 | 7.07M | 203 | 88.6 (87.3) | distance 47.2 s, levels 40.4 s, kernels+gradients 1.0 s |
//! | placement (20 frames, 5 Lloyd) | 7.07M | > 900 (did not finish) | 9.1 (11.5) | 25 propagations |
//!
//! Release build against scikit-fmm (`scripts/skfmm_blob.py`, the same
//! ellipsoid, speed = 1/compliance, 20 seeds, order 2, best of 3), CPU,
//! session 11, load average ~3 (a helper's build on both cores, so the
//! rayon split over labels could not show: 1 and 2 threads gave the same
//! times):
//!
//! | voxels | ours fmm2 (s) | µs/voxel | scikit-fmm order 2 (s) | µs/voxel |
//! |---|---|---|---|---|
//! | 1.28M | 2.0–3.6 | 1.6–2.8 | 0.34 | 0.27 |
//! | 7.07M | 27.6–34.9 | 3.9–4.9 | 4.37 | 0.62 |
//!
//! Later, on a quiet machine (load 0.4–0.8; this VM's speed also varied, the
//! same scikit-fmm run took 0.53 s there): 1.28M voxels, 1 thread 4.8 and
//! 5.3 s, 2 threads 3.7 and 4.1 s (1.3×, the Dijkstra support stays serial).
//!
//! Not yet as fast as scikit-fmm per voxel (issue #19's target): ours also
//! builds the label supports (a k + 1 = 2 slot Dijkstra on the 26-neighbour
//! graph, ~40% of the time in `perf`) and solves two labels per voxel with
//! distance-2 second-order updates and a polish pass (~60%); scikit-fmm
//! solves one travel time on the 6-neighbour stencil.
//!
//! Dragon init (issue #19's "≤ 30 s"), release, CPU, 2 threads, quiet machine
//! (load 0.0–0.9), session 11: placement 11.9 s + weights k=4 73.3 s
//! (distance 35.1 s, levels 36.3 s, kernels+gradients 2.0 s) = 85 s; the
//! 1.28M ellipsoid: 0.87 + 8.26 s. Not met: both fast-marching passes
//! dominate (see the scikit-fmm table above).
//!
//! Session 12, the k slots of a voxel side by side (`distance::dijkstra::Slots`,
//! bit-identical maps), release, CPU, 2 threads, one pair on a quiet machine
//! (old binary, then new): weights k=4 80.8 → 65.7 s (distance 39.8 → 31.7 s,
//! levels 39.6 → 33.0 s); placement 18.0 and 8.6 s (it does not use the slots:
//! the machine's own variation). Dragon init about 74 s; ≤ 30 s is not met. The
//! weights row runs Voronoi with graph distance (`ShapeParams::default()`):
//! its two parts are k = 4 Dijkstra passes, not fast marching.
//!
//! GPU rows, Vulkan lavapipe (llvmpipe, 2 cores; a software adapter, so these
//! are not GPU performance), `VOXFRAME_BENCH_CPU=0`, after the tiled k ≤ 4
//! relaxation with active tiles/voxels (third session):
//!
//! | stage | voxels | s | voxels/s | notes |
//! |---|---|---|---|---|
//! | distance graph | 152k (61×53×47) | 0.52 (was 0.71) | 2.9e5 | 12 passes |
//! | distance fmm2 | 152k | 4.8 (was 8.9) | 3.2e4 | 96 passes (was 144) |
//! | weights k=4 sub=1 | 152k | 10.2 (was 12.0) | 1.5e4 | |
//! | placement | 152k | 4.7 (was 6.9) | 3.2e4 | 25 propagations |
//! | distance graph | 1.28M | 6.5 | 2.0e5 | 20 passes |
//! | distance fmm2 | 1.28M | 67.9 | 1.9e4 | 188 passes |
//! | weights k=4 sub=1 | 1.28M | 142.6 | 9.0e3 | distance 81.4 s, levels 60.4 s |
//! | placement | 1.28M | 68.3 | 1.9e4 | 25 propagations |
//! | distance graph | 7.07M (dragon) | 55.1 | 1.3e5 | 28 passes |
//! | placement | 7.07M | 483.5 | 1.5e4 | 25 propagations |
//! | weights k=4 sub=1 | 7.07M | 1657.7 | 4.3e3 | fourth session, z-slabs: distance 951.8 s, levels 701.6 s, kernels+gradients 3.0 s |
//!
//! At dragon size the k = 4 state (226 MiB) and the gradients (432 MiB)
//! exceed lavapipe's 128 MiB storage binding; the stages bind them in z-slabs
//! (`voxframe::gpu::slab`: 2 slabs for the state, 4 for the gradients), which
//! is bit-identical to one binding (`tests/shape_gpu.rs`). Before the slabs
//! this row was refused with a one-line error. Command:
//! `VOXFRAME_BENCH_CPU=0 VOXFRAME_BENCH_DIMS=241,197,149
//! VOXFRAME_BENCH_STAGES=weights cargo bench --profile dev --bench shape`.
//!
//! The first session's GPU rows (lavapipe, 152k voxels): distance graph
//! 3.39 s, distance fmm2 6.35 s (before the fixed-support definition),
//! weights 19.8 s, placement 30.5 s.

use std::sync::Arc;
use std::time::Instant;
use voxframe::distance::{self, DistanceParams, Method};
use voxframe::gpu::{Exec, Gpu};
use voxframe::sampling::{self, SamplingParams};
use voxframe::shape::{self, ShapeParams};
use voxframe::voxel::lame;

fn row(stage: &str, backend: &str, n: usize, secs: f64, extra: &str) {
    println!(
        "| {stage:<22} | {backend:<28} | {n:>9} | {secs:>8.3} | {:>12.3e} | {extra}",
        n as f64 / secs
    );
}

fn main() {
    let dragon = std::env::args().any(|a| a == "dragon")
        || std::env::var("VOXFRAME_BENCH_DRAGON").as_deref() == Ok("1");
    let cpu_rows = std::env::var("VOXFRAME_BENCH_CPU").as_deref() != Ok("0");
    // VOXFRAME_BENCH_DIMS=nx,ny,nz replaces the ~1M-voxel default (quick runs on
    // software adapters).
    let base = std::env::var("VOXFRAME_BENCH_DIMS")
        .ok()
        .and_then(|v| {
            let d: Vec<usize> = v.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            (d.len() == 3).then(|| [d[0], d[1], d[2]])
        })
        .unwrap_or([127, 113, 89]);
    let mut sizes = vec![(base, 20usize)];
    if dragon {
        sizes.push(([241, 197, 149], 20));
    }
    let gpu = Gpu::new().ok().map(Arc::new);
    let mut execs: Vec<(String, Exec)> = Vec::new();
    if cpu_rows {
        execs.push(("cpu".into(), Exec::Cpu));
    }
    let gpu = if std::env::var("VOXFRAME_BENCH_GPU").as_deref() == Ok("0") {
        None
    } else {
        gpu
    };
    if let Some(g) = &gpu {
        execs.push((
            format!("{} ({:?})", g.info.name, g.info.backend),
            Exec::Gpu(g.clone()),
        ));
    } else {
        eprintln!("no GPU adapter: GPU rows skipped");
    }
    println!("| stage                  | backend                      |    voxels |      s   |    voxels/s  | notes");
    println!("|---|---|---|---|---|---|");
    for (dims, nframes) in sizes {
        let g = voxframe::bench::fixtures::blob(dims);
        let c = lame::compute_cpu(&g).compliance;
        let n = g.len();
        let sp = SamplingParams {
            frames: nframes,
            lloyd_iterations: 5,
            ..Default::default()
        };
        // Frames for the distance/weights rows: placed once on the fastest path
        // (farthest point only, timed as its own row).
        let t = Instant::now();
        let fp = sampling::place(
            &Exec::Cpu,
            &g,
            &c,
            &SamplingParams {
                lloyd_iterations: 0,
                ..sp.clone()
            },
        )
        .unwrap();
        if cpu_rows {
            row(
                "farthest point",
                "cpu",
                n,
                t.elapsed().as_secs_f64(),
                &format!(
                    "{} frames, {} propagations",
                    fp.frames.len(),
                    fp.propagations
                ),
            );
        }
        let frames = fp.frames;
        let stages = std::env::var("VOXFRAME_BENCH_STAGES")
            .unwrap_or_else(|_| "graph,fmm2,weights,placement".into());
        let want = |s: &str| stages.split(',').any(|x| x.trim() == s);
        for (name, exec) in &execs {
            for m in [Method::Dijkstra, Method::FastMarching { order: 2 }] {
                if !want(if m == Method::Dijkstra {
                    "graph"
                } else {
                    "fmm2"
                }) {
                    continue;
                }
                let p = DistanceParams {
                    method: m,
                    ..Default::default()
                };
                let t = Instant::now();
                let d = distance::compute(exec, &g, &c, &frames, 1, &p).unwrap();
                let label = format!(
                    "distance {}",
                    if m == Method::Dijkstra {
                        "graph"
                    } else {
                        "fmm2"
                    }
                );
                row(
                    &label,
                    name,
                    n,
                    t.elapsed().as_secs_f64(),
                    &format!(
                        "{} frames, {} passes/pops {}",
                        frames.len(),
                        d.passes,
                        d.iterations
                    ),
                );
            }
            if want("weights") {
                let t = Instant::now();
                let s = shape::compute(exec, &g, &c, &frames, &ShapeParams::default()).unwrap();
                row(
                    "weights k=4 sub=1",
                    name,
                    n,
                    t.elapsed().as_secs_f64(),
                    &format!(
                        "distance {:.2}s, levels {:.2}s, kernels+grad {:.2}s",
                        s.seconds[0], s.seconds[1], s.seconds[2]
                    ),
                );
            }
            if !want("placement") {
                continue;
            }
            let t = Instant::now();
            let pl = sampling::place(exec, &g, &c, &sp).unwrap();
            row(
                "placement",
                name,
                n,
                t.elapsed().as_secs_f64(),
                &format!(
                    "{} frames, {} propagations, {} Lloyd steps kept",
                    pl.frames.len(),
                    pl.propagations,
                    pl.lloyd_energy.len() - 1
                ),
            );
        }
    }
}
