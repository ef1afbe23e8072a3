//! Frame-model stability cases (criteria in `voxframe::bench::stability`):
//! frames whose cells hold only a few voxels, and a drop onto fixed frames.

use voxframe::bench::stability::{Outcome, ENERGY_TOL};
use voxframe::bench::stability_frames as sf;
use voxframe::gpu::Exec;

fn check(o: &Outcome) {
    eprintln!(
        "{:<24} {:<6} pass={} finite={} growth={:.2e} net={:.2e} recovery={:?} (tol {:?}) cg={} steps={} {:.2}s | {} | E {}",
        o.case, o.backend, o.pass, o.finite, o.energy_growth, o.net_energy_growth, o.recovery, o.recovery_tolerance, o.cg, o.steps, o.seconds, o.note,
        o.energy.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>().join(" ")
    );
    assert!(o.finite, "{}: non-finite state", o.case);
    assert!(
        o.energy_growth <= ENERGY_TOL,
        "{}: energy grew by {:.3e} of its scale",
        o.case,
        o.energy_growth
    );
    assert!(o.cg_honest, "{}: dishonest CG report: {}", o.case, o.cg);
    let (r, t) = (
        o.recovery.expect("static reference"),
        o.recovery_tolerance.unwrap(),
    );
    assert!(r <= t, "{}: recovery {r:.3e} > {t:.1e}", o.case);
    assert!(o.pass, "{}: {}", o.case, o.cg);
}

#[test]
fn frames_drop_onto_fixed_frames() {
    check(&sf::drop_onto_fixed_frames(&Exec::Cpu, 150).unwrap());
}
#[test]
fn frames_with_few_voxels_per_cell() {
    let o = sf::few_voxels_per_cell(&Exec::Cpu, 200).unwrap();
    check(&o);
    // The model was capped to what 117 voxels support (18 voxels per affine frame).
    assert!(o.note.contains("6 frames used"), "{}", o.note);
}
