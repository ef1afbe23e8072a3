//! Stability on hard cases (small sizes; full sizes: `voxframe bench --stability`).
//! Criteria and tolerances are in `voxframe::bench::stability` (module docs):
//! finite state, energy rise <= 1 % of the energy scale, rest shape / static
//! equilibrium recovered within each case's stated tolerance, CG converged or
//! honestly reported.

mod common;

use voxframe::bench::stability::{self, Outcome, Size, ENERGY_TOL};
use voxframe::gpu::Exec;

fn check(o: &Outcome) {
    eprintln!(
        "{:<22} {:<10} pass={} finite={} growth={:.2e} recovery={:?} (tol {:?}) cg={} steps={} {:.2}s | {}",
        o.case, o.backend, o.pass, o.finite, o.energy_growth, o.recovery, o.recovery_tolerance, o.cg, o.steps, o.seconds, o.note
    );
    assert!(o.finite, "{}: non-finite state", o.case);
    assert!(o.energy_growth <= ENERGY_TOL, "{}: energy grew by {:.3e} of its scale", o.case, o.energy_growth);
    assert!(o.cg_honest, "{}: CG convergence flag disagrees with its residual: {}", o.case, o.cg);
    if let (Some(r), Some(t)) = (o.recovery, o.recovery_tolerance) {
        assert!(r <= t, "{}: recovery {r:.3e} > tolerance {t:.1e} ({})", o.case, o.note);
    }
    assert!(o.pass, "{}: {}", o.case, o.cg);
}

fn small() -> Size {
    Size::small()
}

#[test]
fn stiffness_contrast_up_to_1e9() {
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

#[test]
fn gpu_large_time_step() {
    let Some(gpu) = common::gpu() else { return };
    let exec = Exec::Gpu(gpu.gpu.clone());
    check(&stability::large_dt(&exec, small()).unwrap());
}
