//! Frame-model benchmark on the thesis's table 6.1 steak configurations:
//! 3 frames / 10 points, 10 / 53, 20 / 140 on a ~67k-voxel steak (bone strip
//! in 5e3-2e4 Pa tissue), CPU and GPU paths. Prints init time, steps/s and CG
//! iterations per step. Weights: normalised inverse-distance kernels of the 4
//! nearest frames (a stand-in until the shape stage is wired in).
//!
//! `cargo bench --bench frames` (or `cargo test --bench frames` for a quick
//! debug-profile run). `VOXFRAME_BENCH_STEPS` sets the timed steps (default 30).

use std::time::Instant;
use voxframe::frames::{FrameModel, FrameParams, FrameType, IntegrationCount};
use voxframe::gpu::{Exec, Gpu};
use voxframe::shape::Weights;
use voxframe::voxel::{Material, VoxelGrid};

fn steak() -> VoxelGrid {
    let h = 0.004;
    let dims = [64, 42, 25];
    let mut g = VoxelGrid::empty(dims, h, [0.0; 3]);
    for i in 0..g.len() {
        let c = g.coords(i);
        let m = if (28..34).contains(&c[0]) && c[1] > 4 {
            Material {
                density: 1900.0,
                young: 1.5e10,
                poisson: 0.3,
            }
        } else {
            Material {
                density: 1000.0,
                young: 5e3 + 1.5e4 * c[1] as f64 / dims[1] as f64,
                poisson: 0.45,
            }
        };
        g.set(i, m, 1);
    }
    g
}

fn frames_for(g: &VoxelGrid, n: usize) -> Vec<[f64; 3]> {
    // Frames spread on a lattice over the box (deterministic).
    let ext = [0, 1, 2].map(|a| g.dims[a] as f64 * g.spacing);
    let nx = ((n as f64).cbrt() * 1.6).ceil() as usize;
    let mut out = Vec::new();
    let mut k = 0usize;
    while out.len() < n {
        let t = (k as f64 + 0.5) / n as f64;
        let u = ((k * 7 + 3) % (nx.max(2) * 3)) as f64 / (nx.max(2) * 3) as f64;
        let v = ((k * 5 + 1) % 4) as f64 / 4.0 + 0.125;
        out.push([t * ext[0], (0.1 + 0.8 * u) * ext[1], v * ext[2]]);
        k += 1;
    }
    out
}

fn weights(g: &VoxelGrid, frames: &[[f64; 3]]) -> Weights {
    let k = frames.len().min(4);
    let n = g.len();
    let mut w = Weights {
        k,
        frame: vec![Weights::NONE; n * k],
        weight: vec![0.0; n * k],
        gradient: vec![[0.0; 3]; n * k],
    };
    for i in 0..n {
        let x = g.centre(i);
        let mut d: Vec<(usize, f64)> = frames
            .iter()
            .enumerate()
            .map(|(j, f)| (j, (0..3).map(|a| (x[a] - f[a]).powi(2)).sum::<f64>() + 1e-5))
            .collect();
        d.sort_by(|a, b| a.1.total_cmp(&b.1));
        d.truncate(k);
        let phi: Vec<f64> = d.iter().map(|(_, r2)| 1.0 / r2).collect();
        let dphi: Vec<[f64; 3]> = d
            .iter()
            .map(|(j, r2)| [0, 1, 2].map(|a| -2.0 * (x[a] - frames[*j][a]) / (r2 * r2)))
            .collect();
        let s: f64 = phi.iter().sum();
        let ds: [f64; 3] = [0, 1, 2].map(|a| dphi.iter().map(|g| g[a]).sum());
        for (slot, (j, _)) in d.iter().enumerate() {
            w.frame[i * k + slot] = *j as u32;
            w.weight[i * k + slot] = (phi[slot] / s) as f32;
            w.gradient[i * k + slot] =
                [0, 1, 2].map(|a| ((dphi[slot][a] * s - phi[slot] * ds[a]) / (s * s)) as f32);
        }
    }
    w
}

fn run(exec: &Exec, label: &str, g: &VoxelGrid, nf: usize, np: usize, steps: usize) {
    let frames = frames_for(g, nf);
    let w = weights(g, &frames);
    let mut fixed = vec![false; nf];
    fixed[0] = true;
    let params = FrameParams {
        frame_type: FrameType::Affine,
        integration_points: IntegrationCount::Count(np),
        cg_tolerance: 1e-6,
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut m = match FrameModel::build(exec, g, &w, &frames, &fixed, params) {
        Ok(m) => m,
        Err(e) => {
            println!("{label}: build failed: {e}");
            return;
        }
    };
    let init = t0.elapsed().as_secs_f64();
    m.step().expect("warm-up step");
    let t1 = Instant::now();
    let mut cg = 0;
    for _ in 0..steps {
        cg += m.step().expect("step").cg.iterations;
    }
    // GPU steps keep the state on the device: the timing includes one read back.
    m.sync().expect("sync");
    let dt = t1.elapsed().as_secs_f64();
    println!(
        "{label}: steak {} voxels, {nf} frames, {} points ({} samples): init {init:.2} s, {:.1} steps/s, {:.1} CG iterations/step",
        g.material_count(),
        m.samples.points.len(),
        m.samples.samples.len(),
        steps as f64 / dt,
        cg as f64 / steps as f64
    );
}

fn main() {
    let steps: usize = std::env::var("VOXFRAME_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let g = steak();
    let gpu = Gpu::new().ok().map(std::sync::Arc::new);
    for (nf, np) in [(3, 10), (10, 53), (20, 140)] {
        run(&Exec::Cpu, "cpu", &g, nf, np, steps);
        if let Some(gp) = &gpu {
            run(
                &Exec::Gpu(gp.clone()),
                &format!("gpu {} ({})", gp.info.name, gp.backend_name()),
                &g,
                nf,
                np,
                steps,
            );
        }
    }
}
