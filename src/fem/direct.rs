//! Static Newton with a sparse direct solve (faer's sparse LU, COLAMD
//! ordering) of the assembled consistent tangent, and a backtracking line
//! search on the total potential and the force residual.
//!
//! Why: block-Jacobi CG stalls on stiffness contrasts of 1e4 and more (the
//! thesis's fig. 6.2b plate, soft 1e5 Pa with a 1e9 Pa middle third, stopped at
//! a residual of 2.6e-1 at level 0 and 1.4e3 at level 1), while a factorisation
//! does not see the contrast. It is used for models up to
//! [`super::HexParams::direct_max_dofs`] free DOFs, on both backends (the GPU
//! path's state is written back after the host solve); larger models keep the
//! matrix-free inexact Newton.

use super::dynamics::HexStaticReport;
use super::hex::{self, M3};
use super::model::{HexModel, Law};
use crate::error::{Error, Result};
use crate::solve::{Mechanical, StaticParams};
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};

/// Element tangent `K̂_e = −∂f_e/∂u_e` (24×24, row-major) at `u`, consistent
/// with the force: corotational `R K Rᵀ` plus the terms of the rotation's own
/// derivative (polar decomposition of the centre gradient, `dR = R [ω]×`,
/// `ω = 2 (tr S I − S)⁻¹ axial(skew(Rᵀ dF))`). Without them, a thin plate in
/// tension diverged: tension stiffens its bending modes by far more than their
/// elastic stiffness (σ L²/(E t²) ≈ 40 on the fig. 6.2b plate), and the
/// rotation-held tangent amplifies them each iteration. St Venant-Kirchhoff:
/// its exact tangent. The corotational one is not symmetric.
fn element_tangent(m: &HexModel, e: usize, u: &[f64], out: &mut [f64; 576]) {
    if m.params.law == Law::StVenantKirchhoff {
        return super::stvk::element_tangent(m, e, u, out);
    }
    if m.params.law == Law::NeoHookean {
        return super::neo::element_tangent(m, e, u, out);
    }
    let r = m.rot[e];
    let k = &m.matrices.stiffness[e * 576..(e + 1) * 576];
    let el = &m.topology().elements[e];
    let size = m.size;
    // y = Rᵀ x (local positions), w = y − X, kw = K w.
    let mut y = [0.0; 24];
    let mut w = [0.0; 24];
    let mut fm = [0.0; 9];
    let gc = hex::gradients([0.5; 3]);
    for kk in 0..8 {
        let c = hex::corner(kk);
        let n = el.nodes[kk] as usize;
        let x = [0, 1, 2].map(|a| c[a] * size + u[3 * n + a]);
        for a in 0..3 {
            y[3 * kk + a] = (0..3).map(|d| r[d * 3 + a] * x[d]).sum();
            w[3 * kk + a] = y[3 * kk + a] - c[a] * size;
            for b in 0..3 {
                fm[a * 3 + b] += x[a] * gc[kk][b] / size;
            }
        }
    }
    let kw: Vec<f64> = (0..24)
        .map(|i| (0..24).map(|j| k[i * 24 + j] * w[j]).sum())
        .collect();
    // S = Rᵀ F, A = tr(S) I − S and its inverse.
    let rt = [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]];
    let sm = hex::mul(&rt, &fm);
    let tr = sm[0] + sm[4] + sm[8];
    let am: M3 = std::array::from_fn(|i| if i % 4 == 0 { tr } else { 0.0 } - sm[i]);
    let ainv = invert3(&am);
    for col in 0..24 {
        let (j, a) = (col / 3, col % 3);
        // dF = e_a ⊗ ∇N_j / size; M = Rᵀ dF; v = axial(skew M).
        let mm: M3 = std::array::from_fn(|i| r[a * 3 + i / 3] * gc[j][i % 3] / size);
        let v = [
            0.5 * (mm[7] - mm[5]),
            0.5 * (mm[2] - mm[6]),
            0.5 * (mm[3] - mm[1]),
        ];
        let om = match &ainv {
            Some(ai) => [0, 1, 2].map(|i| 2.0 * (0..3).map(|c| ai[i * 3 + c] * v[c]).sum::<f64>()),
            None => [0.0; 3],
        };
        // q = −[ω]× (K w) + K ([ω]× y) − K Rᵀ e_col (local frame); df = R q.
        let mut oy = [0.0; 24];
        for kk in 0..8 {
            let c = cross(om, [y[3 * kk], y[3 * kk + 1], y[3 * kk + 2]]);
            oy[3 * kk..3 * kk + 3].copy_from_slice(&c);
        }
        let mut q = [0.0; 24];
        for i in 0..24 {
            let row = &k[i * 24..(i + 1) * 24];
            let koy: f64 = row.iter().zip(&oy).map(|(x, z)| x * z).sum();
            // K Rᵀ e_col: column j's block of K times the a-th row of R.
            let krt: f64 = (0..3).map(|d| row[3 * j + d] * r[a * 3 + d]).sum();
            q[i] = koy - krt;
        }
        for kk in 0..8 {
            let c = cross(om, [kw[3 * kk], kw[3 * kk + 1], kw[3 * kk + 2]]);
            for b in 0..3 {
                q[3 * kk + b] -= c[b];
            }
        }
        for kk in 0..8 {
            for b in 0..3 {
                let df: f64 = (0..3).map(|d| r[b * 3 + d] * q[3 * kk + d]).sum();
                out[(3 * kk + b) * 24 + col] = -df;
            }
        }
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn invert3(a: &M3) -> Option<M3> {
    let d = hex::det(a);
    if !(d.abs() > 1e-300) {
        return None;
    }
    let c = [
        a[4] * a[8] - a[5] * a[7],
        a[2] * a[7] - a[1] * a[8],
        a[1] * a[5] - a[2] * a[4],
        a[5] * a[6] - a[3] * a[8],
        a[0] * a[8] - a[2] * a[6],
        a[2] * a[3] - a[0] * a[5],
        a[3] * a[7] - a[4] * a[6],
        a[1] * a[6] - a[0] * a[7],
        a[0] * a[4] - a[1] * a[3],
    ];
    Some(c.map(|x| x / d))
}

/// The tangent on the free DOFs (`free[i]` is DOF i's index there), as a
/// sparse column matrix.
fn assemble(
    m: &HexModel,
    u: &[f64],
    free: &[usize],
    nfree: usize,
) -> Result<SparseColMat<usize, f64>> {
    let mut trip = Vec::with_capacity(m.element_count() * 300);
    let mut ke = [0.0; 576];
    for e in 0..m.element_count() {
        element_tangent(m, e, u, &mut ke);
        let nodes = m.topology().elements[e].nodes;
        for i in 0..24 {
            let r = free[3 * nodes[i / 3] as usize + i % 3];
            if r == usize::MAX {
                continue;
            }
            for j in 0..24 {
                let c = free[3 * nodes[j / 3] as usize + j % 3];
                if c != usize::MAX && ke[i * 24 + j] != 0.0 {
                    trip.push(Triplet::new(r, c, ke[i * 24 + j]));
                }
            }
        }
    }
    SparseColMat::try_new_from_triplets(nfree, nfree, &trip)
        .map_err(|e| Error::Model(format!("static (direct): assembly failed: {e:?}")))
}

/// Free-DOF residual norm of the total force at `u` (re-linearises there).
fn residual(m: &mut HexModel, u: &[f64], load: f64, f: &mut [f64]) -> f64 {
    Mechanical::force(m, u, load, f);
    crate::solve::implicit::free_norm(f, &m.fixed)
}

impl HexModel {
    /// Free DOFs of the simulated level.
    pub fn free_dofs(&self) -> usize {
        self.fixed.iter().filter(|f| !**f).count()
    }

    /// Changes the simulation: load-stepped Newton on the host in f64, each
    /// correction from a sparse LU of the consistent tangent, with a
    /// backtracking line search (halving up to 8 times) that accepts a step
    /// lowering the total potential or the force residual.
    ///
    /// A load increment whose Newton stalls (the residual not halved over
    /// [`STALL_WINDOW`] iterations), diverges or reaches `max_newton` is cut in
    /// half and retried from the last converged state, up to [`MAX_CUTS`]
    /// times (1/256 of a requested step); after a converged sub-step the
    /// increment doubles again, up to the requested one. Why: with condensed
    /// incompatible modes the contrast-1e6 thin plate at level 3 stalled at a
    /// residual of 1.3e-2 in one load step, and converged in four. On failure
    /// `u` keeps the last iterate and the error gives the residual reached.
    pub(crate) fn solve_static_direct(&mut self, p: &StaticParams) -> Result<HexStaticReport> {
        let n = 3 * self.node_count();
        if p.load_steps == 0 {
            return Err(Error::Model("static: zero load steps".into()));
        }
        let mut free = vec![usize::MAX; n];
        let mut nfree = 0;
        for i in 0..n {
            if !self.fixed[i] {
                free[i] = nfree;
                nfree += 1;
            }
        }
        let mut f = vec![0.0; n];
        let zero = vec![0.0; n];
        let fext = residual(self, &zero, 1.0, &mut f).max(f64::MIN_POSITIVE);
        let mut u = std::mem::take(&mut self.u);
        let mut rep = HexStaticReport {
            direct: true,
            ..Default::default()
        };
        let steps = p.load_steps;
        let step = 1.0 / steps as f64;
        let mut done = 0.0;
        let mut converged = u.clone();
        for s in 1..=steps {
            let target = s as f64 / steps as f64;
            let mut inc = step;
            while done < target - 1e-12 * step {
                let load = (done + inc).min(target);
                let sys = Sys {
                    free: &free,
                    nfree,
                    fext,
                };
                let r = match self.newton(&sys, &mut u, load, p, &mut rep) {
                    Ok(r) => r,
                    Err(e) => {
                        self.u = u;
                        return Err(e);
                    }
                };
                match r {
                    Ok(res) => {
                        rep.residual = res;
                        rep.sub_steps += 1;
                        done = load;
                        converged.copy_from_slice(&u);
                        inc = (2.0 * inc).min(step);
                    }
                    Err(_) if inc > 1.5 * step / (1u64 << MAX_CUTS) as f64 => {
                        rep.load_cuts += 1;
                        u.copy_from_slice(&converged);
                        inc *= 0.5;
                    }
                    Err((it, res)) => {
                        self.u = u;
                        rep.residual = res;
                        return Err(Error::Model(format!(
                            "static (direct): Newton not converged at load step {s}/{steps} after {it} iterations (residual {res:.3e}; load {load:.4} of 1 after {} cuts of the increment, {} sub-steps converged)",
                            rep.load_cuts, rep.sub_steps
                        )));
                    }
                }
            }
        }
        self.u = u;
        Ok(rep)
    }

    /// Newton at one load level from `u`: `Ok(residual)` once it is below the
    /// tolerance, `Err((iterations, residual))` when it stalls, diverges or
    /// runs out of iterations (`u` holds the last iterate). A singular
    /// tangent is the outer error: no smaller increment mends a free body.
    fn newton(
        &mut self,
        sys: &Sys,
        u: &mut [f64],
        load: f64,
        p: &StaticParams,
        rep: &mut HexStaticReport,
    ) -> Result<std::result::Result<f64, (usize, f64)>> {
        let (free, nfree, fext) = (sys.free, sys.nfree, sys.fext);
        let n = u.len();
        let mut f = vec![0.0; n];
        let mut trial = vec![0.0; n];
        let mut res = residual(self, u, load, &mut f) / fext;
        let mut history = vec![res];
        let mut it = 0;
        while res > p.tolerance {
            let stalled = it >= STALL_WINDOW && res > 0.5 * history[it - STALL_WINDOW];
            if it >= p.max_newton || !res.is_finite() || stalled {
                return Ok(Err((it, res)));
            }
            let k = assemble(self, u, free, nfree)?;
            let lu = k.sp_lu().map_err(|e| {
                Error::Model(format!(
                    "static (direct): tangent singular at load {load:.4} ({e:?}; residual {res:.3e}); is the body held?"
                ))
            })?;
            let mut rhs = faer::Mat::<f64>::zeros(nfree, 1);
            for i in 0..n {
                if free[i] != usize::MAX {
                    rhs[(free[i], 0)] = f[i];
                }
            }
            let du = lu.solve(&rhs);
            // Backtracking: the first step length that lowers the total
            // potential or the residual. The residual alone is a poor
            // judge: a slender beam's full first step leaves axial forces
            // (from ½θ²) larger than the load, though it lands next to the
            // solution; halving then crawled for ten iterations.
            let pot = |m: &HexModel, x: &[f64]| {
                m.elastic_energy(x) - load * x.iter().zip(&m.fext).map(|(a, b)| a * b).sum::<f64>()
            };
            let p0 = pot(self, u);
            let mut alpha = 1.0;
            let mut best = (f64::INFINITY, 0.0);
            for _ in 0..9 {
                for i in 0..n {
                    trial[i] = u[i]
                        + if free[i] == usize::MAX {
                            0.0
                        } else {
                            alpha * du[(free[i], 0)]
                        };
                }
                let r = residual(self, &trial, load, &mut f) / fext;
                if r < best.0 {
                    best = (r, alpha);
                }
                if r < res || pot(self, &trial) < p0 {
                    best = (r, alpha);
                    break;
                }
                alpha *= 0.5;
            }
            let alpha = best.1;
            for i in 0..n {
                if free[i] != usize::MAX {
                    u[i] += alpha * du[(free[i], 0)];
                }
            }
            res = residual(self, u, load, &mut f) / fext;
            history.push(res);
            it += 1;
            rep.newton_iterations += 1;
        }
        Ok(Ok(res))
    }
}

/// Newton iterations over which the residual must at least halve; a load
/// increment that does not is cut ([`HexModel::solve_static_direct`]).
pub const STALL_WINDOW: usize = 8;
/// Halvings of a requested load step at most (down to 1/256 of it).
pub const MAX_CUTS: u32 = 8;

/// The free-DOF numbering and the load scale of one solve.
struct Sys<'a> {
    free: &'a [usize],
    nfree: usize,
    fext: f64,
}
