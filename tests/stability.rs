//! Stability on hard cases (small sizes; full sizes: `voxframe bench --stability`).
//! Criteria and tolerances are in `voxframe::bench::stability` (module docs):
//! finite state, energy rise <= 1 % of the energy scale, rest shape / static
//! equilibrium recovered within each case's stated tolerance, CG converged or
//! honestly reported.

mod common;

use voxframe::bench::stability::{self, Outcome, Size, ENERGY_TOL};
use voxframe::gpu::Exec;

/// `strict`: energy never rises above its running minimum by more than
/// ENERGY_TOL of its scale; otherwise only the net growth over the run is bounded.
fn check_with(o: &Outcome, strict: bool) {
    eprintln!(
        "{:<22} {:<10} pass={} finite={} growth={:.2e} recovery={:?} (tol {:?}) cg={} steps={} {:.2}s | {} | E {}",
        o.case, o.backend, o.pass, o.finite, o.energy_growth, o.recovery, o.recovery_tolerance, o.cg, o.steps, o.seconds, o.note, o.energy.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>().join(" ")
    );
    assert!(o.finite, "{}: non-finite state", o.case);
    if strict {
        assert!(
            o.energy_growth <= ENERGY_TOL,
            "{}: energy grew by {:.3e} of its scale",
            o.case,
            o.energy_growth
        );
    }
    assert!(
        o.net_energy_growth <= ENERGY_TOL,
        "{}: net energy growth {:.3e}",
        o.case,
        o.net_energy_growth
    );
    assert!(
        o.cg_honest,
        "{}: CG convergence flag disagrees with its residual: {}",
        o.case, o.cg
    );
    if let (Some(r), Some(t)) = (o.recovery, o.recovery_tolerance) {
        assert!(
            r <= t,
            "{}: recovery {r:.3e} > tolerance {t:.1e} ({})",
            o.case,
            o.note
        );
    }
    if strict {
        assert!(o.pass, "{}: {}", o.case, o.cg);
    }
}

fn check(o: &Outcome) {
    check_with(o, true)
}

fn small() -> Size {
    Size::small()
}

#[test]
fn stiffness_contrast_up_to_1e9() {
    // Strict at every contrast since the step iterates Newton and tightens its
    // CG tolerance by sqrt(contrast): before, 1e6 rose 0 -> 0.32 J and 1e9
    // 0 -> 31.7 J (linearised step, 1e-6 CG residual).
    for c in [1e3, 1e6, 1e9] {
        check(&stability::contrast(&Exec::Cpu, small(), c).unwrap());
    }
}

#[test]
fn poisson_049() {
    check(&stability::poisson_049(&Exec::Cpu, small()).unwrap());
}

#[test]
fn large_time_step() {
    check(&stability::large_dt(&Exec::Cpu, small()).unwrap());
}

#[test]
fn drop_onto_fixed_nodes() {
    check(&stability::drop_onto_fixed(&Exec::Cpu, small()).unwrap());
}

#[test]
fn twist_and_bend_static() {
    check(&stability::prescribed(&Exec::Cpu, small(), true).unwrap());
    check(&stability::prescribed(&Exec::Cpu, small(), false).unwrap());
}

#[test]
fn release_twist_and_bend() {
    // Strict: with Newton iterations in the step the 180° twist release no
    // longer peaks at 3x its start energy.
    check(&stability::release(&Exec::Cpu, small(), "twist").unwrap());
    check(&stability::release(&Exec::Cpu, small(), "bend").unwrap());
}

#[test]
fn release_compressed() {
    check(&stability::release(&Exec::Cpu, small(), "compressed").unwrap());
}

#[test]
fn release_inverted() {
    check(&stability::release(&Exec::Cpu, small(), "inverted").unwrap());
}

/// The GPU's f32 step holds the strict energy criterion at contrast 1e3. At 1e6
/// it rises transiently (46 % of the energy scale on lavapipe) and at 1e9 it
/// blows up: f32 forces cannot resolve a 1e9 contrast (the CG floor is 1e-5
/// where 3e-11 is needed); use the CPU path there (documented limitation).
#[test]
fn gpu_stiffness_contrast_1e3() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    check(&stability::contrast(&exec, small(), 1e3).unwrap());
}

#[test]
fn gpu_large_time_step() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    check(&stability::large_dt(&exec, small()).unwrap());
}

#[test]
fn twist_linear_blending_vs_dual_quaternions() {
    use voxframe::scene::Blending;
    let (lmin, lmean) = stability::blend_twist(Blending::Linear, 4).unwrap();
    let (dmin, dmean) = stability::blend_twist(Blending::DualQuaternion, 4).unwrap();
    eprintln!("180° twist, 4 rigid frames: det F linear min {lmin:.3} mean {lmean:.3}; dual quaternion min {dmin:.3} mean {dmean:.3}");
    // Candy wrapper: linear blending loses volume between frames 60° apart.
    assert!(lmin < 0.9, "linear blending kept volume (min det F {lmin})");
    assert!(
        dmin > lmin + 0.05,
        "dual quaternions no better: {dmin} vs {lmin}"
    );
    assert!(
        (dmean - 1.0).abs() < 0.1,
        "dual-quaternion mean det F {dmean}"
    );
}
