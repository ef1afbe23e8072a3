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
/// `cargo bench --bench frames` (release, 2 shared cores, demo steak,
/// linearised step, docs/bench/frames.md): direct vs CG 2.0× at 36 DOFs,
/// 3.1× at 120, 2.9× at 240 (the largest measured). Above, the O(n³)
/// factorisation (≈ 70 Mflop at 600 DOFs) is estimated to lose to ~20 CG
/// products; 600 is that estimate, not a measurement.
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
    /// its blocks (`frames/assemble.rs`; one column per local DOF for rigid
    /// frames and dual quaternions). Equals [`Self::assemble_stiffness`] negated.
    /// `geometric` adds the change-of-rotation term whatever the parameters say.
    pub fn assemble_positive_stiffness(&self, geometric: bool) -> Vec<f64> {
        self.assemble_ks(geometric, false)
    }

    /// [`Self::assemble_positive_stiffness`]; with `symmetrise` its
    /// symmetric part (linear blending: each sample's tangent symmetrised).
    fn assemble_ks(&self, geometric: bool, symmetrise: bool) -> Vec<f64> {
        let n = self.ndof();
        // Enhanced strain: the plain per-sample assembly plus its condensed
        // correction per group; corotational Hooke without the geometric
        // term, Green-Lagrange always with it (`δF S`, the exact tangent).
        let geometric = match self.enhanced {
            None => geometric,
            Some(_) => self.params.strain == crate::material::StrainMeasure::GreenLagrange,
        };
        let nd = self.params.frame_type.dofs();
        let mut acc = super::assemble::Blocked::new(n, nd, self.state.d());
        let linear = self.params.blending == super::Blending::Linear
            && self.params.frame_type != super::FrameType::Rigid;
        let mut e = vec![0.0; n];
        let mut col = vec![0.0; n];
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
                self.add_sample_blocks(si, &t, symmetrise, &mut acc);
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
                            acc.full[r * n + fr * nd + kk] -= col[r];
                            col[r] = 0.0;
                        }
                    }
                }
            }
        }
        let mut k = acc.finish();
        self.add_enhanced_stiffness(&mut k);
        self.add_contact_dense(&mut k);
        k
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
