//! Direct solve of the small frame systems (issue #13, item 6): the positive
//! stiffness `K_s = −∂f/∂q` is assembled densely from each sample's 9×9
//! tangent `∂P/∂F` and factorised (faer Cholesky, LU when the tangent is not
//! positive definite) once per Newton step. Frame systems are small (20
//! affine frames: 240 DOFs), where a factorisation costs less than CG's
//! ~one iteration per DOF of matrix-free products. Large systems keep CG:
//! [`FrameModel::uses_direct`] picks by size ([`DIRECT_MAX_DOFS`]).

use super::model::FrameModel;
use crate::error::{Error, Result};
use crate::material::piola_delta;
use faer::linalg::solvers::Solve;
use glam::DMat3;

/// Largest system (DOFs) solved directly by [`LinearSolver::Auto`].
/// `cargo bench --bench frames` (release, 2 cores, demo steak, linearised
/// step): direct vs CG 2145 vs 1441 steps/s at 36 DOFs, 238 vs 118 at 120,
/// 68 vs 36 at 240 (the largest measured). Above, the O(n³) factorisation
/// (≈ 70 Mflop at 600 DOFs) is estimated to lose to ~20 CG products; 600 is
/// that estimate, not a measurement.
pub const DIRECT_MAX_DOFS: usize = 600;

/// How the frame model solves its linear systems.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// Direct up to [`DIRECT_MAX_DOFS`] DOFs, CG above.
    #[default]
    Auto,
    /// Dense factorisation of the assembled system.
    Direct,
    /// Matrix-free block-Jacobi PCG.
    Cg,
}

impl FrameModel {
    /// Whether this model's CPU solves factorise (by [`super::FrameParams::linear_solver`]
    /// and size).
    pub fn uses_direct(&self) -> bool {
        match self.params.linear_solver {
            LinearSolver::Direct => true,
            LinearSolver::Cg => false,
            LinearSolver::Auto => self.ndof() <= DIRECT_MAX_DOFS,
        }
    }

    /// Dense `K_s = −K` (ndof × ndof, row-major) at the state of the last
    /// [`Self::forces`], assembled per sample: 9 tangent evaluations, then
    /// one column per local DOF. Equals [`Self::assemble_stiffness`] negated.
    /// `geometric` adds the change-of-rotation term whatever the parameters say.
    pub fn assemble_positive_stiffness(&self, geometric: bool) -> Vec<f64> {
        self.assemble_ks(geometric, false)
    }

    /// [`Self::assemble_positive_stiffness`]; with `symmetrise` its
    /// symmetric part (linear blending: each sample's tangent symmetrised).
    fn assemble_ks(&self, geometric: bool, symmetrise: bool) -> Vec<f64> {
        let n = self.ndof();
        if self.enhanced.is_some() {
            // The enhancement couples samples: columns of the full product.
            return self.assemble_stiffness().iter().map(|v| -v).collect();
        }
        let nd = self.params.frame_type.dofs();
        let mut k = vec![0.0; n * n];
        let linear = self.params.blending == super::Blending::Linear
            && self.params.frame_type != super::FrameType::Rigid;
        let mut e = vec![0.0; n];
        let mut col = vec![0.0; n];
        let mut local = Vec::new();
        for (si, s) in self.samples.samples.iter().enumerate() {
            // δP is linear in δF: its value on the 9 unit directions.
            let t: Vec<DMat3> = (0..9)
                .map(|u| {
                    let mut a = [0.0; 9];
                    a[u] = 1.0;
                    piola_delta(
                        self.params.law,
                        &s.law,
                        &self.cache[si],
                        DMat3::from_cols_array(&a),
                        geometric,
                    )
                })
                .collect();
            if linear {
                self.add_sample_block(si, &t, symmetrise, &mut k, &mut local);
                continue;
            }
            for &(fr, _, _) in &s.influences {
                let fr = fr as usize;
                for kk in 0..nd {
                    e[fr * nd + kk] = 1.0;
                    let lifted = self.lift_one(fr, &e);
                    let df = self.delta_f_one(si, fr, &e, &lifted).to_cols_array();
                    e[fr * nd + kk] = 0.0;
                    let dp = (0..9).fold(DMat3::ZERO, |acc, u| acc + t[u] * df[u]);
                    self.scatter(si, dp, &mut col, None);
                    for &(fr2, _, _) in &s.influences {
                        let fr2 = fr2 as usize;
                        for r in fr2 * nd..(fr2 + 1) * nd {
                            k[r * n + fr * nd + kk] -= col[r];
                            col[r] = 0.0;
                        }
                    }
                }
            }
        }
        k
    }

    /// Adds sample `si`'s block of `K_s` (linear blending, A-form DOFs) to
    /// the dense row-major `k`, from its tangent `t[u] = δP(e_u)`. DOFs are
    /// the entries of A: a unit `(r', c')` of frame k gives
    /// `δF = e_r' ⊗ G_k[c']`, so with `T_rr'[b'][b] = δP(e_r' ⊗ e_b)[r][b']`
    /// the block of rows `(r, j, ·)` and columns `(r', k, ·)` is
    /// `vol G T_rr' Gᵀ`, `G` the sample's influences' `G_k` stacked. It is
    /// built in `local` (rows `(r, j, c)`, columns `(r', k, c')`: inner loops
    /// along contiguous rows of all influences), then added to `k` (was one
    /// `DMat3` column per DOF, written down strided columns: 56% of a
    /// 20-frame step).
    ///
    /// A symmetric tangent (`T_r'r = T_rr'ᵀ`: hyperelastic laws without the
    /// geometric term, or `symmetrise`, which takes its symmetric part)
    /// gives `block(r', r) = block(r, r')ᵀ`: 6 of the 9 blocks are computed.
    fn add_sample_block(
        &self,
        si: usize,
        t: &[DMat3],
        symmetrise: bool,
        k: &mut [f64],
        local: &mut Vec<f64>,
    ) {
        let s = &self.samples.samples[si];
        let (n, nd, d) = (self.ndof(), self.params.frame_type.dofs(), self.state.d());
        let g = &self.g[si];
        let md = s.influences.len() * d;
        // tt[r][r'][b'][b]
        let mut tt = [[[[0.0f64; 3]; 3]; 3]; 3];
        for (b, rp) in (0..3).flat_map(|b| (0..3).map(move |rp| (b, rp))) {
            let dp = t[b * 3 + rp];
            for r in 0..3 {
                for bq in 0..3 {
                    tt[r][rp][bq][b] = dp.col(bq)[r];
                }
            }
        }
        // gs[(k, c)][b] = G_k[c][b] and its transpose gt[b][(k, c)].
        let gs: Vec<f64> = g.iter().flat_map(|gk| gk.iter().copied()).collect();
        let mut gt = vec![0.0f64; 3 * md];
        for kc in 0..md {
            for b in 0..3 {
                gt[b * md + kc] = gs[kc * 3 + b];
            }
        }
        let idx = |r: usize, rp: usize, bq: usize, b: usize| (r, rp, bq, b);
        let mut asym = 0.0f64;
        let mut big = 0.0f64;
        for (r, rp, bq, b) in (0..81).map(|u| idx(u / 27, u / 9 % 3, u / 3 % 3, u % 3)) {
            let (x, y) = (tt[r][rp][bq][b], tt[rp][r][b][bq]);
            asym = asym.max((x - y).abs());
            big = big.max(x.abs());
            if symmetrise && (r, bq) < (rp, b) {
                let m = 0.5 * (x + y);
                tt[r][rp][bq][b] = m;
                tt[rp][r][b][bq] = m;
            }
        }
        let symmetric = symmetrise || asym <= 1e-13 * big;
        let w = 3 * md;
        if local.len() < w * w {
            local.resize(w * w, 0.0);
        }
        let (g0, rest) = gt.split_at(md);
        let (g1, g2) = rest.split_at(md);
        for r in 0..3 {
            for (rp, m3) in tt[r].iter().enumerate() {
                if symmetric && rp < r {
                    // block(r, r') = block(r', r)ᵀ, computed already.
                    for jc in 0..md {
                        for kc in 0..md {
                            local[(r * md + jc) * w + rp * md + kc] =
                                local[(rp * md + kc) * w + r * md + jc];
                        }
                    }
                    continue;
                }
                for jc in 0..md {
                    // h[b] = vol Σ_b' G[jc][b'] T_rr'[b'][b]
                    let gj = &gs[jc * 3..jc * 3 + 3];
                    let h: [f64; 3] = std::array::from_fn(|b| {
                        s.volume * (gj[0] * m3[0][b] + gj[1] * m3[1][b] + gj[2] * m3[2][b])
                    });
                    let row = (r * md + jc) * w + rp * md;
                    let dst = &mut local[row..row + md];
                    for (kc, out) in dst.iter_mut().enumerate() {
                        *out = h[0] * g0[kc] + h[1] * g1[kc] + h[2] * g2[kc];
                    }
                }
            }
        }
        for (j, &(fj, _, _)) in s.influences.iter().enumerate() {
            for r in 0..3 {
                for c in 0..d {
                    let row = (fj as usize * nd + r * d + c) * n;
                    let lrow = (r * md + j * d + c) * w;
                    for rp in 0..3 {
                        for (kk, &(fk, _, _)) in s.influences.iter().enumerate() {
                            let col = row + fk as usize * nd + rp * d;
                            let src = &local[lrow + rp * md + kk * d..][..d];
                            for (o, v) in k[col..col + d].iter_mut().zip(src) {
                                *o += v;
                            }
                        }
                    }
                }
            }
        }
    }

    /// Factorises `cm M + ck K_s` on free DOFs (identity rows on held ones)
    /// at the state of the last [`Self::forces`]. With `exact` the tangent
    /// includes the geometric term (the exact Hessian of the corotational
    /// energy, which Newton needs to converge near rigid parts), and `None`
    /// comes back when that system is not positive definite; otherwise
    /// Cholesky with an LU fallback.
    pub(crate) fn factorise(&self, cm: f64, ck: f64, exact: bool) -> Result<Option<Factor>> {
        let n = self.ndof();
        let mask = self.free_mask();
        // The exact tangent is a Hessian (symmetric); its assembly is only up
        // to the geometric term's own asymmetry: symmetrised.
        let blocks = self.enhanced.is_none()
            && self.params.blending == super::Blending::Linear
            && self.params.frame_type != super::FrameType::Rigid;
        let ks = self.assemble_ks(exact || self.params.geometric_stiffness, exact && blocks);
        let sym = exact && !blocks;
        let a = self.shifted_dense(cm, &mask, |r, c| {
            ck * if sym {
                0.5 * (ks[r * n + c] + ks[c * n + r])
            } else {
                ks[r * n + c]
            }
        });
        // Affine frames give a symmetric tangent; rigid frames' [v, ω] one is
        // not away from equilibrium (the torque turns with the frame), and
        // CG applies it as it is: LU then, Cholesky otherwise.
        let big = ks.iter().fold(0.0f64, |x, v| x.max(v.abs()));
        let symmetric =
            (0..n).all(|r| (0..r).all(|c| (a[(r, c)] - a[(c, r)]).abs() <= 1e-10 * ck * big));
        if !exact && !symmetric {
            return Ok(Some(Factor::Lu(a.partial_piv_lu())));
        }
        Ok(match a.llt(faer::Side::Lower) {
            Ok(llt) => Some(Factor::Llt(llt)),
            Err(_) if exact => None,
            Err(_) => Some(Factor::Lu(a.partial_piv_lu())),
        })
    }

    /// The dense system `cm M + k(r, c)` on the free DOFs, identity rows and
    /// columns on the held ones (`mask` false), `M` the lumped mass blocks.
    pub(crate) fn shifted_dense(
        &self,
        cm: f64,
        mask: &[bool],
        k: impl Fn(usize, usize) -> f64,
    ) -> faer::Mat<f64> {
        let n = self.ndof();
        let nd = self.params.frame_type.dofs();
        let mb = self.mass_blocks();
        faer::Mat::<f64>::from_fn(n, n, |r, c| {
            if !mask[r] || !mask[c] {
                return if r == c { 1.0 } else { 0.0 };
            }
            let m = if r / nd == c / nd {
                mb[r / nd][(r % nd) * nd + c % nd]
            } else {
                0.0
            };
            cm * m + k(r, c)
        })
    }
}

/// A factorised frame system (Cholesky, or LU where it is not symmetric
/// positive definite): kept across a step's Newton iterations, which reuse
/// it while it converges fast enough ([`FrameModel::step`]).
pub(crate) enum Factor {
    Llt(faer::linalg::solvers::Llt<f64>),
    Lu(faer::linalg::solvers::PartialPivLu<f64>),
}

impl Factor {
    /// `x` with `A x = rhs` on free DOFs (`mask`), zero on held ones.
    pub(crate) fn solve(&self, rhs: &[f64], mask: &[bool]) -> Result<Vec<f64>> {
        let b = b_of(rhs, mask);
        let x = match self {
            Factor::Llt(f) => f.solve(&b),
            Factor::Lu(f) => f.solve(&b),
        };
        finite((0..rhs.len()).map(|r| x[(r, 0)]).collect())
    }
}

/// The right-hand side as a column, zero on held DOFs.
fn b_of(rhs: &[f64], mask: &[bool]) -> faer::Mat<f64> {
    faer::Mat::<f64>::from_fn(rhs.len(), 1, |r, _| if mask[r] { rhs[r] } else { 0.0 })
}

fn finite(x: Vec<f64>) -> Result<Vec<f64>> {
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::Model(
            "the frame system is singular (direct solve gave non-finite values)".into(),
        ));
    }
    Ok(x)
}
