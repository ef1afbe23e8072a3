//! The contact response on the GPU (issue 15, "Response", GPU): the penalty
//! kernel (`shaders/solve/contact.wgsl`) against its CPU twin
//! (`solve::WithContact`) at sizes that are not powers of two, and the drop of
//! `tests/collide_response.rs` through `app::run` on the GPU against the CPU,
//! for hexfem and for frames. Runs on whichever backend WGPU_BACKEND picks.

mod common;

use voxframe::app::{run, RunOptions};
use voxframe::gpu::{buffer, Exec};
use voxframe::report::Report;
use voxframe::scene::Scene;
use voxframe::solve::gpu_contact::{ForceTarget, Offsets};
use voxframe::solve::{ContactTerm, GpuContact, Mechanical, WithContact};

/// No elastic part: `WithContact` over it is the contact terms alone.
struct Bare(usize, Vec<f64>, Vec<bool>);
impl Mechanical for Bare {
    fn dim(&self) -> usize {
        self.0
    }
    fn force(&mut self, _u: &[f64], _l: f64, f: &mut [f64]) {
        f.iter_mut().for_each(|x| *x = 0.0);
    }
    fn df_du(&self, _v: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
    }
    fn mass(&self) -> &[f64] {
        &self.1
    }
    fn fixed(&self) -> &[bool] {
        &self.2
    }
}

/// `nt` terms over `n` unknowns, `len` entries each (some shared between
/// terms), volumes so that every third term is separated at `u`.
fn terms(rng: &mut common::Rng, n: usize, nt: usize, len: usize, u: &[f64]) -> Vec<ContactTerm> {
    (0..nt)
        .map(|t| {
            let mut gradient: Vec<(usize, f64)> = Vec::new();
            for _ in 0..len + 7 * t {
                let i = (rng.next_f64() * n as f64) as usize % n;
                if gradient.iter().all(|e| e.0 != i) {
                    gradient.push((i, (rng.next_f64() - 0.5) * 2e-3));
                }
            }
            let mut c = ContactTerm {
                stiffness: 1e9 * (1.0 + rng.next_f64()),
                volume: 3e-7 * (1.0 + rng.next_f64()),
                gradient,
                offset: 0.0,
            };
            // Linearised at u0 = u − δ: g·u0 = g·u − g·δ, δ random of ~0.1 mm.
            let gd: f64 = c
                .gradient
                .iter()
                .map(|&(_, g)| g * 1e-4 * (rng.next_f64() - 0.5))
                .sum();
            c.offset = c.dot(u) - gd;
            if t % 3 == 2 {
                c.offset += 2.0 * c.volume; // separated: V(u) < 0, clamped
            }
            c
        })
        .collect()
}

fn vecf(rng: &mut common::Rng, n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|_| s * (rng.next_f64() - 0.5)).collect()
}

fn f32s(x: &[f64]) -> Vec<f32> {
    x.iter().map(|&v| v as f32).collect()
}

/// Largest `|gpu − cpu|` over `max |cpu|`.
fn rel(gpu: &[f32], cpu: &[f64]) -> f64 {
    let scale = cpu.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-300);
    gpu.iter()
        .zip(cpu)
        .map(|(g, c)| (*g as f64 - c).abs())
        .fold(0.0, f64::max)
        / scale
}

#[test]
fn penalty_kernel_matches_its_cpu_twin() {
    let Some(g) = common::gpu() else { return };
    let n = 301; // not a power of two; held unknowns every 13th
    let held: Vec<bool> = (0..n).map(|i| i % 13 == 5).collect();
    let mut rng = common::Rng(0x5eed_c0a7);
    // State as hexfem lays it out: [u | v], the force added into `out`.
    let u = vecf(&mut rng, n, 0.1);
    let mut v = vecf(&mut rng, n, 0.5);
    let mut p = vecf(&mut rng, n, 1.0);
    for i in 0..n {
        if held[i] {
            v[i] = 0.0;
            p[i] = 0.0;
        }
    }
    let mut st = f32s(&u);
    st.extend(f32s(&v));
    let state = buffer::storage(&g, "test-state", &st);
    let base = vecf(&mut rng, n, 1e-3);
    let out = buffer::storage(&g, "test-out", &f32s(&base));
    let pb = buffer::storage(&g, "test-p", &f32s(&p));
    let q0 = vecf(&mut rng, n, 1e-3);
    let qb = buffer::storage(&g, "test-q", &f32s(&q0));
    let target = ForceTarget {
        u: state.clone(),
        v: state.clone(),
        out: out.clone(),
    };
    let off = Offsets {
        v: n as u32,
        ..Default::default()
    };
    let mut c = GpuContact::new(&g.gpu, n, vec![target], off, &pb, &qb).unwrap();
    let (a_f, a_v, kc) = (0.7, 1.3, 0.9);
    // Two uploads: 5 terms, then 11 longer ones (the buffers grow, rebinding).
    for (nt, len) in [(5, 37), (11, 150)] {
        let ts = terms(&mut rng, n, nt, len, &u);
        c.upload(&ts, &held).unwrap();
        c.set_coefficients(a_f, a_v, kc);
        buffer::write(&g, &out, &f32s(&base));
        buffer::write(&g, &qb, &f32s(&q0));
        let mut enc = g.device.create_command_encoder(&Default::default());
        c.encode_force(&mut enc, 0);
        c.encode_apply(&mut enc);
        g.queue.submit([enc.finish()]);
        let got_out: Vec<f32> = buffer::read(&g, &out, n).unwrap();
        let got_q: Vec<f32> = buffer::read(&g, &qb, n).unwrap();
        // CPU twin: force at u, `K v` product at v, operator product at p.
        let mut bare = Bare(n, vec![1.0; n], held.clone());
        let mut w = WithContact::new(&mut bare, &ts);
        let mut f = vec![0.0; n];
        w.force(&u, 1.0, &mut f);
        let (mut kv, mut kp) = (vec![0.0; n], vec![0.0; n]);
        w.df_du(&v, &mut kv);
        w.df_du(&p, &mut kp);
        let pressed = ts.iter().filter(|t| t.volume_at(&u) > 0.0).count();
        assert!(pressed > 0 && pressed < nt, "{pressed} of {nt} pressed");
        let want_out: Vec<f64> = (0..n)
            .map(|i| {
                base[i]
                    + if held[i] {
                        0.0
                    } else {
                        a_f * f[i] + a_v * kv[i]
                    }
            })
            .collect();
        let want_q: Vec<f64> = (0..n)
            .map(|i| q0[i] + if held[i] { 0.0 } else { -kc * kp[i] })
            .collect();
        let d_out: Vec<f64> = (0..n).map(|i| want_out[i] - base[i]).collect();
        let d_q: Vec<f64> = (0..n).map(|i| want_q[i] - q0[i]).collect();
        let got_dout: Vec<f32> = (0..n).map(|i| got_out[i] - base[i] as f32).collect();
        let got_dq: Vec<f32> = (0..n).map(|i| got_q[i] - q0[i] as f32).collect();
        let (eo, eq) = (rel(&got_dout, &d_out), rel(&got_dq, &d_q));
        eprintln!("{nt} terms ({pressed} pressed): force+Kv {eo:.2e}, product {eq:.2e} of the largest entry");
        // f32 dot products of up to 220 entries and f32 inputs: ~1e-6 relative;
        // the linearised volume V₀ + (g·u − g·u₀) cancels g·u (≲ 4e-4 m³) down
        // to V ~ 3e-7, so its rounding (ulp 3e-11) is at worst 1e-4 of V.
        assert!(eo < 1e-4 && eq < 1e-4, "force {eo:.2e} product {eq:.2e}");
        for i in (0..n).filter(|&i| held[i]) {
            assert_eq!(got_out[i], base[i] as f32, "held {i} touched");
            assert_eq!(got_q[i], q0[i] as f32, "held {i} touched");
        }
        let co = c.read_coefficients().unwrap();
        for (t, k) in ts.iter().zip(&co) {
            let vol = t.volume_at(&u);
            assert_eq!(vol > 0.0, k[2] > 0.0, "pressed flag");
        }
    }
    // No terms: the passes record nothing.
    c.upload(&[], &held).unwrap();
    assert!(c.is_empty());
}

/// `tests/collide_response.rs`'s drop (`common::drop`): a 3 cm box 5 cm above
/// a held 4 cm box.
fn drop_scene(model: &str, steps: usize, solver: &str) -> Scene {
    let text =
        common::drop::drop_scene_with(model, "enabled = true\nresolution = 32", steps, solver);
    Scene::from_str(&text, "<drop>").unwrap()
}

fn series(r: &Report, key: &str) -> Vec<f64> {
    serde_json::from_value(r.extra["collision"][key].clone()).unwrap()
}

fn upper_y(r: &Report) -> Vec<f64> {
    let t: Vec<[f64; 3]> =
        serde_json::from_value(r.extra["probe_trajectory"]["upper"].clone()).unwrap();
    t.iter().map(|d| d[1]).collect()
}

/// Runs the drop on both paths: the largest probe gap over the trajectory
/// relative to the 5 cm fall, and the CPU and GPU volume series.
fn compare_drop(
    model: &str,
    steps: usize,
    solver: &str,
    tag: &str,
) -> Option<(f64, Vec<f64>, Vec<f64>)> {
    let gpu = common::gpu()?;
    let sc = drop_scene(model, steps, solver);
    let base = std::env::temp_dir().join(format!("voxframe-collide-gpu-response-{tag}"));
    let opts = RunOptions::default();
    let rc = run(&sc, &base.join("cpu"), &Exec::Cpu, &opts).unwrap();
    let rg = run(&sc, &base.join("gpu"), &Exec::Gpu(gpu.gpu.clone()), &opts).unwrap();
    assert_eq!(rg.backend.kind, "gpu");
    let (yc, yg) = (upper_y(&rc), upper_y(&rg));
    assert_eq!(yc.len(), steps);
    let diff = yc
        .iter()
        .zip(&yg)
        .map(|(c, g)| (c - g).abs())
        .fold(0.0, f64::max);
    let (vc, vg) = (series(&rc, "volume"), series(&rg, "volume"));
    let pairs = |r: &Report| series(r, "pairs").iter().filter(|&&p| p > 0.0).count();
    eprintln!(
        "{tag} on {}: fall {:.4} m (cpu) {:.4} m (gpu), max probe gap {diff:.3e} m, contact in {} (cpu) / {} (gpu) of {} detections, readbacks/step {}",
        rg.backend.adapter,
        -yc[steps - 1],
        -yg[steps - 1],
        pairs(&rc),
        pairs(&rg),
        vc.len(),
        rg.extra["gpu"]["readbacks_per_step"]
    );
    // It fell and met the lower box on both paths.
    assert!(yc[steps - 1] < -0.04 && pairs(&rc) > 0 && pairs(&rg) > 0);
    Some((diff / 0.05, vc, vg))
}

/// The volume series agree: summed over the run, the detections' volumes
/// differ by at most `tol` of the CPU's total.
fn volumes_close(vc: &[f64], vg: &[f64], tol: f64, tag: &str) {
    assert_eq!(vc.len(), vg.len());
    let total: f64 = vc.iter().sum();
    let gap: f64 = vc.iter().zip(vg).map(|(c, g)| (c - g).abs()).sum();
    eprintln!(
        "{tag}: summed contact volume cpu {total:.3e} gpu {:.3e} m³, summed gap {gap:.3e} ({:.2e})",
        vg.iter().sum::<f64>(),
        gap / total
    );
    assert!(
        total > 0.0 && gap <= tol * total,
        "{tag}: {gap:.3e} of {total:.3e}"
    );
}

// Tolerances: the GPU steps in f32 (CG floor 1e-5), the CPU in f64. Probes
// within 1e-3 of the 5 cm fall (run_gpu_cpu's bound; measured ~1e-5) and the
// detections' volumes within 1 % summed (measured ~4e-4): far below what a
// missing term does (no contact on the GPU: the box falls through).
const PROBE_TOL: f64 = 1e-3;
const VOLUME_TOL: f64 = 1e-2;

#[test]
fn hexfem_drop_on_the_gpu_matches_the_cpu() {
    let Some((e, vc, vg)) = compare_drop("kind = \"hexfem\"\nlevels = 0", 40, "", "hex") else {
        return;
    };
    assert!(e < PROBE_TOL, "hexfem drop: probe gap {e:.2e} of the fall");
    volumes_close(&vc, &vg, VOLUME_TOL, "hexfem drop");
}

/// The impact step is non-smooth (the clamp at `V = 0`): the GPU's
/// fixed-count plain Newton reaches the backward-Euler step the CPU's
/// line-search Newton finds only with more iterations than the default 4 (at
/// 4 the probes part by 4e-4 m, 0.8 % of the fall, at impact and meet again
/// at rest), so both run 12.
#[test]
fn frames_drop_on_the_gpu_matches_the_cpu() {
    let m = "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"";
    let Some((e, vc, vg)) = compare_drop(m, 40, "step_newton_iterations = 12", "frames") else {
        return;
    };
    assert!(e < PROBE_TOL, "frames drop: probe gap {e:.2e} of the fall");
    volumes_close(&vc, &vg, VOLUME_TOL, "frames drop");
}

/// The step redone at its end-state detection (`[collision] rounds = 1`) on
/// the GPU: the saved state goes back up to the device (`restore_state`),
/// steps are redone, and the box falls onto the held one and stays there with
/// its energy bounded (the CPU test's bounds: `tests/collide_response.rs`).
/// The paths are not compared step by step: the redo's threshold decision
/// flips on f32 round-off, and the trajectories part after it
/// (docs/collision.md, "Resting contact").
#[test]
fn a_drop_with_redone_steps_runs_on_the_gpu() {
    let Some(gpu) = common::gpu() else {
        return;
    };
    for (tag, model) in [
        ("hex", "kind = \"hexfem\"\nlevels = 0"),
        (
            "frames",
            "kind = \"frames\"\nframes = 4\nframe_type = \"affine\"",
        ),
    ] {
        let collision = "enabled = true\nresolution = 32\nrounds = 1";
        let text = common::drop::drop_scene_with(model, collision, 40, "");
        let sc = Scene::from_str(&text, "<drop>").unwrap();
        let dir = std::env::temp_dir().join(format!("voxframe-collide-gpu-redo-{tag}"));
        let r = run(
            &sc,
            &dir,
            &Exec::Gpu(gpu.gpu.clone()),
            &RunOptions::default(),
        )
        .unwrap();
        let redone: f64 = series(&r, "redone").iter().sum();
        let y = upper_y(&r);
        let mgh = 0.04 * 0.04 * 0.03 * 1000.0 * 9.81 * 0.05;
        let top = r.energy.iter().cloned().fold(f64::MIN, f64::max);
        eprintln!(
            "{tag}: {redone} steps redone, fall {:.4} m, energy max {top:.2e} J",
            -y[y.len() - 1]
        );
        assert!(redone > 0.0, "{tag}");
        // Fell the 5 cm gap, not through the lower box (at most a voxel).
        assert!(
            y[y.len() - 1] < -0.04 && y[y.len() - 1] > -0.06,
            "{tag}: {y:?}"
        );
        assert!(top <= 0.02 * mgh, "{tag}: energy rose to {top}");
    }
}
