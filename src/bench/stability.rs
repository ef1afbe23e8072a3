//! Hard cases for the solvers (issue "stability"): stiffness contrast up to
//! 1e9, ν = 0.49, a 180° twist and a 90° bend (static with the end prescribed,
//! dynamic as a release from that shape), dt = 0.1 s, release from a 50 %
//! compressed and from an inverted (mirrored) start, and a drop under gravity
//! onto fixed nodes. Each case returns an [`Outcome`] checked against:
//!
//! - **finite**: no NaN/inf in the state or the energy at any step;
//! - **energy**: with only conservative loads (gravity), the total energy
//!   `E = ½ vᵀMv + Σ_e ½ wₑᵀKₑwₑ − uᵀf_ext` (corotational elastic energy,
//!   `wₑ = Rₑᵀx − X`) never rises above its running minimum by more than
//!   [`ENERGY_TOL`] of the energy scale `max_k |E_k − E_0|` (`energy_growth`,
//!   strict: implicit Euler is dissipative), and ends no higher than it started
//!   (`net_energy_growth` ≤ [`ENERGY_TOL`]).
//!
//!   Hexfem's step iterates Newton on the backward-Euler equations (up to
//!   `euler.newton_iterations`) and divides its CG tolerance by
//!   sqrt(stiffness contrast). With the linearised step and a plain 1e-6 CG
//!   residual, the 180° twist release peaked at 3× its start energy and the
//!   1e9 contrast bar gained 31.7 J; both now pass the strict criterion;
//! - **recovery** (releases, settling): the final displacement is within
//!   the case's stated tolerance of the rest shape (or the static equilibrium);
//! - **CG**: every solve converged, or said it did not (`CgResult.converged` is
//!   false exactly when the reported residual is above the tolerance) — an
//!   `Error` that names the non-convergence also counts as reported, never a
//!   silent wrong answer.
//!
//! Small sizes run in `tests/stability.rs`; `voxframe bench --stability` runs them
//! at full size.

use crate::error::Result;
use crate::fem::{hex, HexModel, HexParams, Law, Region};
use crate::gpu::Exec;
use crate::scene::Scene;
use crate::solve::{CgParams, EulerParams, StaticParams};
use crate::voxel::VoxelGrid;
use std::f64::consts::PI;

/// Allowed energy rise above the running minimum, relative to the energy scale.
pub const ENERGY_TOL: f64 = 1e-2;

/// The result of one case.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Outcome {
    pub case: String,
    pub backend: String,
    pub pass: bool,
    pub finite: bool,
    /// Largest energy rise above the running minimum / energy scale (strict).
    pub energy_growth: f64,
    /// `(E_final − E_0)` / energy scale: net growth over the run.
    pub net_energy_growth: f64,
    /// Final distance to the target shape (relative, see `note`).
    pub recovery: Option<f64>,
    pub recovery_tolerance: Option<f64>,
    /// "converged", "reported: k of n solves not converged", or the error text.
    pub cg: String,
    /// True when every non-convergence was reported consistently.
    pub cg_honest: bool,
    pub steps: usize,
    pub seconds: f64,
    pub note: String,
    /// Total energy at the first steps and the last (J), for diagnosis.
    pub energy: Vec<f64>,
}

/// A bar along x: `n` voxels long, `m` × `m` across, voxel `h`, with
/// `young(x)` per voxel column and Poisson ratio `nu`.
pub fn bar(n: usize, m: usize, h: f64, nu: f64, young: impl Fn(f64) -> f64) -> Result<VoxelGrid> {
    let (l, b) = (n as f64 * h, m as f64 * h);
    let mut t = format!(
        "[volume]\nshape = \"box\"\nsize = [{l}, {b}, {b}]\nvoxel = {h}\n[material]\nyoung = 1e6\npoisson = {nu}\ndensity = 1000.0\n"
    );
    for i in 0..n {
        let (x0, x1) = (i as f64 * h, (i + 1) as f64 * h);
        t += &format!(
            "[[material.region]]\nbox = [[{x0}, 0.0, 0.0], [{x1}, {b}, {b}]]\nyoung = {:e}\n",
            young(0.5 * (x0 + x1))
        );
    }
    Scene::from_str(&t, "<stability bar>")?.build_grid()
}

fn params(fixed: Vec<Region>, dt: f64, gravity: [f64; 3], damping: f64) -> HexParams {
    let cg = CgParams {
        max_iterations: 3000,
        tolerance: 1e-6,
        require_convergence: false,
        ..Default::default()
    };
    HexParams {
        levels: 0,
        law: Law::Corotational,
        gravity,
        fixed,
        euler: EulerParams {
            dt,
            rayleigh_mass: damping,
            rayleigh_stiffness: 0.0,
            cg: cg.clone(),
            ..Default::default()
        },
        statics: StaticParams {
            load_steps: 1,
            max_newton: 40,
            tolerance: 1e-6,
            cg: CgParams {
                tolerance: 1e-9,
                max_iterations: 5000,
                ..cg
            },
        },
        ..Default::default()
    }
}

/// Total energy (see module docs) from the host state (call `sync` first).
pub fn energy(m: &mut HexModel) -> f64 {
    let u = m.u.clone();
    m.update_rotations(&u);
    let mut e = 0.0;
    for el in 0..m.element_count() {
        let nodes = m.topology().elements[el].nodes;
        let r = m.rot[el];
        let k = &m.matrices.stiffness[el * 576..(el + 1) * 576];
        let mut w = [0.0; 24];
        for c in 0..8 {
            let cc = hex::corner(c);
            let n = nodes[c] as usize;
            let x = [0, 1, 2].map(|a| cc[a] * m.size + u[3 * n + a]);
            for a in 0..3 {
                w[3 * c + a] = r[a] * x[0] + r[3 + a] * x[1] + r[6 + a] * x[2] - cc[a] * m.size;
            }
        }
        for i in 0..24 {
            let row: f64 = (0..24).map(|j| k[i * 24 + j] * w[j]).sum();
            e += 0.5 * w[i] * row;
        }
    }
    let (mass, fext) = (m.mass_per_dof().to_vec(), m.external_force().to_vec());
    for i in 0..u.len() {
        e += 0.5 * mass[i] * m.v[i] * m.v[i] - u[i] * fext[i];
    }
    e
}

/// Sets `u` (and the GPU copy) of every node from a map of rest positions;
/// fixed nodes keep the value the map gives them (prescribed displacement).
fn set_displacement(m: &mut HexModel, f: impl Fn([f64; 3]) -> [f64; 3]) -> Result<()> {
    for (n, p) in m.rest.clone().iter().enumerate() {
        let q = f(*p);
        for a in 0..3 {
            m.u[3 * n + a] = q[a] - p[a];
        }
    }
    m.v.iter_mut().for_each(|v| *v = 0.0);
    m.upload()
}

struct Run {
    energies: Vec<f64>,
    net: f64,
    finite: bool,
    growth: f64,
    cg_ok: bool,
    cg_honest: bool,
    not_converged: usize,
    steps: usize,
    error: Option<String>,
}

/// `steps` dynamic steps, tracking energy and CG reports.
fn dynamic(m: &mut HexModel, steps: usize) -> Run {
    let tol = m.step_cg_tolerance().max(if m.gpu.is_some() {
        crate::fem::dynamics::GPU_CG_FLOOR
    } else {
        0.0
    });
    let mut es = vec![energy(m)];
    let mut run = Run {
        energies: Vec::new(),
        net: 0.0,
        finite: es[0].is_finite(),
        growth: 0.0,
        cg_ok: true,
        cg_honest: true,
        not_converged: 0,
        steps: 0,
        error: None,
    };
    for _ in 0..steps {
        let r = match m.step() {
            Ok(r) => r,
            Err(e) => {
                run.error = Some(e.to_string());
                run.cg_ok = false;
                run.cg_honest = e.to_string().contains("not converged");
                break;
            }
        };
        run.steps += 1;
        if !r.cg.converged {
            run.not_converged += 1;
            run.cg_ok = false;
        }
        // Honest: the flag agrees with the reported residual (5 % slack for the
        // GPU's periodic residual check).
        let says = r.cg.residual <= tol * 1.05 || !r.cg.residual.is_finite();
        if r.cg.converged != says && r.cg.residual.is_finite() {
            run.cg_honest = false;
        }
        if m.sync().is_err() {
            run.finite = false;
            break;
        }
        let e = energy(m);
        if !e.is_finite() || m.u.iter().chain(&m.v).any(|x| !x.is_finite()) {
            run.finite = false;
            break;
        }
        es.push(e);
    }
    run.energies = es.iter().take(8).chain(es.last()).copied().collect();
    (run.growth, run.net) = energy_growth(&es);
    run
}

/// `(growth, net)` of an energy history (the criterion in the module docs):
/// the largest rise above the running minimum and `E_last − E_0`, both over the
/// energy scale `max_k |E_k − E_0|`.
pub fn energy_growth(es: &[f64]) -> (f64, f64) {
    let Some(&e0) = es.first() else {
        return (0.0, 0.0);
    };
    let scale = es
        .iter()
        .map(|e| (e - e0).abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    let (mut growth, mut lo) = (0.0f64, e0);
    for &e in es {
        growth = growth.max((e - lo) / scale);
        lo = lo.min(e);
    }
    (growth, (es[es.len() - 1] - e0) / scale)
}

fn max_norm(u: &[f64]) -> f64 {
    u.chunks(3)
        .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt())
        .fold(0.0, f64::max)
}

fn outcome(
    case: &str,
    exec: &Exec,
    run: &Run,
    recovery: Option<(f64, f64)>,
    note: String,
    t0: std::time::Instant,
) -> Outcome {
    let rec_ok = recovery.map(|(r, t)| r <= t).unwrap_or(true);
    let cg = match (&run.error, run.not_converged) {
        (Some(e), _) => e.clone(),
        (None, 0) => "converged".into(),
        (None, k) => format!("reported: {k} of {} solves not converged", run.steps),
    };
    Outcome {
        case: case.into(),
        backend: match exec {
            Exec::Cpu => "cpu".into(),
            Exec::Gpu(g) => g.info.name.clone(),
        },
        pass: run.finite
            && run.growth <= ENERGY_TOL
            && rec_ok
            && run.cg_honest
            && run.error.is_none(),
        finite: run.finite,
        energy_growth: run.growth,
        net_energy_growth: run.net,
        recovery: recovery.map(|r| r.0),
        recovery_tolerance: recovery.map(|r| r.1),
        cg,
        cg_honest: run.cg_honest,
        steps: run.steps,
        seconds: t0.elapsed().as_secs_f64(),
        note,
        energy: run.energies.clone(),
    }
}

/// Case sizes: voxels along the bar and across it.
#[derive(Clone, Copy, Debug)]
pub struct Size {
    pub n: usize,
    pub m: usize,
    pub steps: usize,
}

impl Size {
    pub fn small() -> Size {
        Size {
            n: 10,
            m: 3,
            steps: 60,
        }
    }
    pub fn full() -> Size {
        Size {
            n: 30,
            m: 6,
            steps: 200,
        }
    }
    fn h(&self) -> f64 {
        0.1 / self.n as f64
    }
}

fn clamp_x0(h: f64) -> Region {
    Region::Box {
        min: [-1.0; 3],
        max: [h * 1.01, 1.0, 1.0],
    }
}

/// Dynamic settle under gravity with dt, then the distance to the static
/// equilibrium relative to its largest displacement (tolerance `tol`).
fn settle_case(
    case: &str,
    exec: &Exec,
    s: Size,
    grid: &VoxelGrid,
    fixed: Vec<Region>,
    dt: f64,
    steps: usize,
    tol: f64,
    note: &str,
) -> Result<Outcome> {
    let t0 = std::time::Instant::now();
    let p = params(fixed, dt, [0.0, -9.81, 0.0], 2.0);
    let mut stat = HexModel::build(&Exec::Cpu, grid, &p)?;
    let sr = stat.solve_static();
    let mut m = HexModel::build(exec, grid, &p)?;
    let run = dynamic(&mut m, steps);
    let _ = s;
    let rec = match &sr {
        Ok(_) => {
            let d: Vec<f64> = m.u.iter().zip(&stat.u).map(|(a, b)| a - b).collect();
            Some((max_norm(&d) / max_norm(&stat.u).max(1e-300), tol))
        }
        Err(_) => None,
    };
    let note = format!(
        "{note}; recovery = max|u - u_static| / max|u_static| after {steps} steps of dt {dt}{}",
        sr.err()
            .map(|e| format!(" (static reference failed: {e})"))
            .unwrap_or_default()
    );
    Ok(outcome(case, exec, &run, rec, note, t0))
}

/// Stiffness contrast `c` (E = 1e5 | 1e5·c | 1e5 in thirds) under gravity.
pub fn contrast(exec: &Exec, s: Size, c: f64) -> Result<Outcome> {
    let l = s.n as f64 * s.h();
    let g = bar(s.n, s.m, s.h(), 0.3, |x| {
        if x > l / 3.0 && x < 2.0 * l / 3.0 {
            1e5 * c
        } else {
            1e5
        }
    })?;
    settle_case(
        &format!("contrast_{c:.0e}"),
        exec,
        s,
        &g,
        vec![clamp_x0(s.h())],
        0.01,
        s.steps,
        0.05,
        "thirds E = 1e5 / 1e5 c / 1e5, clamped at x = 0",
    )
}

/// ν = 0.49 cantilever under gravity.
pub fn poisson_049(exec: &Exec, s: Size) -> Result<Outcome> {
    let g = bar(s.n, s.m, s.h(), 0.49, |_| 1e6)?;
    settle_case(
        "poisson_0.49",
        exec,
        s,
        &g,
        vec![clamp_x0(s.h())],
        0.01,
        s.steps,
        0.05,
        "E = 1e6, nu = 0.49",
    )
}

/// dt = 0.1 s: a cantilever settles to its static sag.
pub fn large_dt(exec: &Exec, s: Size) -> Result<Outcome> {
    let g = bar(s.n, s.m, s.h(), 0.3, |_| 1e6)?;
    settle_case(
        "dt_0.1",
        exec,
        s,
        &g,
        vec![clamp_x0(s.h())],
        0.1,
        s.steps / 2,
        0.02,
        "E = 1e6, dt = 0.1 s",
    )
}

/// A bar dropped under gravity onto fixed nodes in its middle (a peg), settles.
pub fn drop_onto_fixed(exec: &Exec, s: Size) -> Result<Outcome> {
    let h = s.h();
    let l = s.n as f64 * h;
    let g = bar(s.n, s.m, h, 0.3, |_| 2e5)?;
    let peg = Region::Box {
        min: [0.5 * l - h, -1.0, -1.0],
        max: [0.5 * l + h, h * 1.01, 1.0],
    };
    settle_case(
        "drop_onto_fixed",
        exec,
        s,
        &g,
        vec![peg],
        0.01,
        s.steps,
        0.05,
        "E = 2e5 bar held by a peg of nodes under its middle",
    )
}

/// The deformation maps of the twist (angle θ(x) = a·(x − x0)/(L − x0) about the
/// bar axis) and the bend (pure bending to an arc turning by `a`).
fn twist_map(a: f64, x0: f64, l: f64, c: f64) -> impl Fn([f64; 3]) -> [f64; 3] {
    move |p| {
        let t = a * ((p[0] - x0).max(0.0) / (l - x0));
        let (y, z) = (p[1] - c, p[2] - c);
        [
            p[0],
            c + y * t.cos() - z * t.sin(),
            c + y * t.sin() + z * t.cos(),
        ]
    }
}

fn bend_map(a: f64, x0: f64, l: f64, c: f64) -> impl Fn([f64; 3]) -> [f64; 3] {
    let r = (l - x0) / a;
    move |p| {
        let s = (p[0] - x0).max(0.0).min(l - x0);
        let phi = s / r;
        let eta = p[1] - c;
        let extra = (p[0] - x0 - s).max(0.0); // beyond the end: along the tangent (none for nodes inside)
        [
            x0 + (r - eta) * phi.sin() + extra * phi.cos() + (p[0] - x0).min(0.0),
            c + r - (r - eta) * phi.cos() + extra * phi.sin(),
            p[2],
        ]
    }
}

/// Static: both ends held, the far end turned by `angle` (twist) or bent, from
/// the analytic shape as initial guess. Checks the mid-length section against
/// pure torsion (rotation = angle/2) or pure bending (on the arc).
pub fn prescribed(exec: &Exec, s: Size, twist: bool) -> Result<Outcome> {
    let t0 = std::time::Instant::now();
    let h = s.h();
    let (l, c) = (s.n as f64 * h, 0.5 * s.m as f64 * h);
    let g = bar(s.n, s.m, h, 0.3, |_| 1e6)?;
    let end = Region::Box {
        min: [l - h * 1.01, -1.0, -1.0],
        max: [2.0, 1.0, 1.0],
    };
    let p = params(vec![clamp_x0(h), end], 0.01, [0.0, -9.81, 0.0], 0.0);
    let mut m = HexModel::build(&Exec::Cpu, &g, &p)?;
    let (x0, x1) = (h, l - h);
    let name = if twist {
        "twist_180_static"
    } else {
        "bend_90_static"
    };
    if twist {
        set_displacement(&mut m, twist_map(PI, x0, x1, c))?;
    } else {
        set_displacement(&mut m, bend_map(PI / 2.0, x0, x1, c))?;
    }
    let _ = exec; // the static Newton runs on the CPU (f64); the GPU path is covered by the dynamic cases
    let r = m.solve_static();
    let mut run = Run {
        energies: Vec::new(),
        net: 0.0,
        finite: m.u.iter().all(|x| x.is_finite()),
        growth: 0.0,
        cg_ok: r.is_ok(),
        cg_honest: true,
        not_converged: 0,
        steps: 1,
        error: None,
    };
    if let Err(e) = &r {
        run.cg_honest = e.to_string().contains("not converged");
        run.error = Some(e.to_string());
    }
    // Mid-length section nodes.
    let xm = 0.5 * (x0 + x1);
    let mid: Vec<usize> = (0..m.rest.len())
        .filter(|&n| (m.rest[n][0] - xm).abs() < 0.51 * h)
        .collect();
    let mut dev: f64 = 0.0;
    for &n in &mid {
        let p = m.rest[n];
        let q = [0, 1, 2].map(|a| p[a] + m.u[3 * n + a]);
        if twist {
            let (a0, a1) = ((p[2] - c).atan2(p[1] - c), (q[2] - c).atan2(q[1] - c));
            if ((p[1] - c).powi(2) + (p[2] - c).powi(2)).sqrt() > 0.25 * h {
                let mut d = a1 - a0 - PI / 2.0;
                d = (d + PI).rem_euclid(2.0 * PI) - PI;
                dev = dev.max(d.abs());
            }
        } else {
            let r = (x1 - x0) / (PI / 2.0);
            let centre = [x0, c + r];
            let rad = ((q[0] - centre[0]).powi(2) + (q[1] - centre[1]).powi(2)).sqrt();
            let want = r - (p[1] - c);
            dev = dev.max((rad - want).abs() / r);
        }
    }
    let (tol, what) = if twist {
        (
            10f64.to_radians(),
            "max |section rotation - 90°| (rad) at mid-length",
        )
    } else {
        (
            0.05,
            "max |radius - (R - eta)| / R at mid-length (pure bending arc)",
        )
    };
    Ok(outcome(
        name,
        &Exec::Cpu,
        &run,
        Some((dev, tol)),
        format!("recovery = {what}; {:?}", r.map(|x| x.newton_iterations)),
        t0,
    ))
}

/// Release from a deformed start with only x = 0 clamped: the bar must come
/// back to rest (max |u| / L within `tol`).
pub fn release(exec: &Exec, s: Size, kind: &str) -> Result<Outcome> {
    let t0 = std::time::Instant::now();
    let h = s.h();
    let (l, c) = (s.n as f64 * h, 0.5 * s.m as f64 * h);
    let g = bar(s.n, s.m, h, 0.3, |_| 1e5)?;
    let p = params(vec![clamp_x0(h)], 0.01, [0.0, 0.0, 0.0], 5.0);
    let mut m = HexModel::build(exec, &g, &p)?;
    let x0 = h;
    match kind {
        "twist" => set_displacement(&mut m, twist_map(PI, x0, l, c))?,
        "bend" => set_displacement(&mut m, bend_map(PI / 2.0, x0, l, c))?,
        "compressed" => set_displacement(&mut m, |p| {
            [
                x0 + 0.5 * (p[0] - x0).max(0.0) + (p[0] - x0).min(0.0),
                p[1],
                p[2],
            ]
        })?,
        _ => set_displacement(&mut m, |p| {
            [x0 - (p[0] - x0).max(0.0) + (p[0] - x0).min(0.0), p[1], p[2]]
        })?,
    }
    let run = dynamic(&mut m, s.steps * 2);
    let rec = max_norm(&m.u) / l;
    Ok(outcome(
        &format!("release_{kind}"),
        exec,
        &run,
        Some((rec, 0.01)),
        format!(
            "recovery = max|u| / L after {} steps of dt 0.01 (Rayleigh mass 5/s)",
            run.steps
        ),
        t0,
    ))
}

/// All cases on each executor (the GPU runs the dynamic cases only).
pub fn run_all(execs: &[Exec], small: bool) -> Vec<Outcome> {
    let s = if small { Size::small() } else { Size::full() };
    let mut out = Vec::new();
    let mut push = |r: Result<Outcome>, case: &str| {
        out.push(r.unwrap_or_else(|e| Outcome {
            case: case.into(),
            cg: e.to_string(),
            note: "could not build the case".into(),
            ..Default::default()
        }))
    };
    for exec in execs {
        for c in [1e3, 1e6, 1e9] {
            push(contrast(exec, s, c), "contrast");
        }
        push(poisson_049(exec, s), "poisson_0.49");
        push(large_dt(exec, s), "dt_0.1");
        push(drop_onto_fixed(exec, s), "drop_onto_fixed");
        for k in ["twist", "bend", "compressed", "inverted"] {
            push(release(exec, s, k), k);
        }
        if matches!(exec, Exec::Cpu) {
            push(prescribed(exec, s, true), "twist_static");
            push(prescribed(exec, s, false), "bend_static");
        }
    }
    out
}

/// Candy-wrapper check: rigid frames along a bar turned progressively to a
/// 180° twist (frame i rotated by θ(x_i) about the bar axis), with linear or
/// dual-quaternion blending. Returns `(min det F, mean det F)` over the
/// integration points: linear blending of rotations shrinks the volume between
/// frames turned far apart (det F < 1), dual quaternions keep it near 1.
pub fn blend_twist(blending: crate::scene::Blending, frames: u32) -> Result<(f64, f64)> {
    use glam::{DMat3, DVec3};
    let (l, b) = (0.12, 0.03);
    let bl = match blending {
        crate::scene::Blending::Linear => "linear",
        crate::scene::Blending::DualQuaternion => "dual_quaternion",
    };
    let s = Scene::from_str(
        &format!(
            "[volume]\nshape = \"box\"\nsize = [{l}, {b}, {b}]\nvoxel = 0.01\n[material]\nyoung = 1e5\n\
             [model]\nkind = \"frames\"\nframe_type = \"rigid\"\nblending = \"{bl}\"\nframes = {frames}\n\
             integration_points = \"voxels\"\nstrain = \"corotational\"\n[solver]\ngravity = [0.0, 0.0, 0.0]\n"
        ),
        "<blend twist>",
    )?;
    let exec = Exec::Cpu;
    let mut p = crate::app::init(&s, &exec)?;
    let sh = crate::app::frames::shapes(&s, &exec, &p.grid, &p.lame.compliance, &mut p.stages)?;
    let mut fs = crate::app::frames::FrameSim::build(&s, &exec, &p.grid, sh, &[])?;
    let m = &mut fs.model;
    let xs: Vec<f64> = m.state.rest.iter().map(|r| r.x).collect();
    let (x0, x1) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), &x| {
            (a.min(x), c.max(x))
        });
    let axis = DVec3::new(0.0, 0.5 * b, 0.5 * b);
    for (i, &x) in xs.iter().enumerate() {
        let t = PI * ((x - x0) / (x1 - x0).max(1e-12));
        let r = DMat3::from_axis_angle(DVec3::X, t);
        m.state.set_frame_affine(i, r, axis - r * axis);
    }
    m.forces();
    let dets: Vec<f64> = m
        .deformation_gradients()
        .iter()
        .map(|f| f.determinant())
        .collect();
    if dets.is_empty() {
        return Err(crate::Error::Model(
            "blend twist: no integration points".into(),
        ));
    }
    let min = dets.iter().cloned().fold(f64::INFINITY, f64::min);
    let mean = dets.iter().sum::<f64>() / dets.len() as f64;
    Ok((min, mean))
}
