//! Blocked assembly of the dense positive stiffness `K_s` of linear-blending
//! A-form models (affine / quadratic frames), per sample and per pair of its
//! influences: the direct solve's hot loop (`assemble_ks` was 56% of a
//! 20-frame step as one `DMat3` column per DOF, written down strided
//! columns).
//!
//! DOFs are the entries of A: a unit `(r', c')` of frame k gives
//! `δF = e_r' ⊗ G_k[c']`, so with `T_rr'[b'][b] = δP(e_r' ⊗ e_b)[r][b']` the
//! block of rows `(j, r, c)` and columns `(k, r', c')` is
//! `vol Σ_bb' G_j[c][b'] T_rr'[b'][b] G_k[c'][b]`. With `H = vol G_j T_rr'`
//! per row, each entry is a 3-term product along a contiguous row of `K`.
//! A symmetric tangent (hyperelastic laws without the geometric term, or the
//! symmetrised exact tangent) makes the `(k, j)` block the transpose of the
//! `(j, k)` one: only pairs `j ≤ k` are computed, into `upper`.

use super::model::FrameModel;
use glam::DMat3;

/// Accumulators: `full` takes every pair of a sample with an asymmetric
/// tangent, `upper` the pairs `j ≤ k` of symmetric ones.
pub(super) struct Blocked {
    pub full: Vec<f64>,
    upper: Vec<f64>,
    n: usize,
    nd: usize,
}

impl Blocked {
    pub fn new(n: usize, nd: usize) -> Self {
        Blocked {
            full: vec![0.0; n * n],
            upper: vec![0.0; n * n],
            n,
            nd,
        }
    }

    /// `full + upper + upperᵀ` (the transpose off the diagonal frame blocks).
    pub fn finish(mut self) -> Vec<f64> {
        let (n, nd) = (self.n, self.nd);
        for r in 0..n {
            for c in 0..n {
                let mut v = self.upper[r * n + c];
                if r / nd != c / nd {
                    v += self.upper[c * n + r];
                }
                self.full[r * n + c] += v;
            }
        }
        self.full
    }
}

impl FrameModel {
    /// Adds sample `si`'s blocks to `acc` from its tangent `t[u] = δP(e_u)`
    /// (`e_u` column-major); `symmetrise` takes the tangent's symmetric part.
    pub(super) fn add_sample_blocks(
        &self,
        si: usize,
        t: &[DMat3],
        symmetrise: bool,
        acc: &mut Blocked,
    ) {
        match self.state.d() {
            4 => self.add_blocks::<4>(si, t, symmetrise, acc),
            10 => self.add_blocks::<10>(si, t, symmetrise, acc),
            d => unreachable!("basis length {d}"),
        }
    }

    fn add_blocks<const D: usize>(
        &self,
        si: usize,
        t: &[DMat3],
        symmetrise: bool,
        acc: &mut Blocked,
    ) {
        let s = &self.samples.samples[si];
        let (n, nd) = (acc.n, acc.nd);
        let g = &self.g[si];
        let m = s.influences.len();
        // tt[r][r'][b'][b]
        let mut tt = [[[[0.0f64; 3]; 3]; 3]; 3];
        for (b, rp) in (0..3).flat_map(|b| (0..3).map(move |rp| (b, rp))) {
            let dp = t[b * 3 + rp];
            for (r, row) in tt.iter_mut().enumerate() {
                for (bq, x) in row[rp].iter_mut().enumerate() {
                    x[b] = dp.col(bq)[r];
                }
            }
        }
        let (mut asym, mut big) = (0.0f64, 0.0f64);
        for u in 0..81 {
            let (r, rp, bq, b) = (u / 27, u / 9 % 3, u / 3 % 3, u % 3);
            let (x, y) = (tt[r][rp][bq][b], tt[rp][r][b][bq]);
            asym = asym.max((x - y).abs());
            big = big.max(x.abs());
            if symmetrise && (r, bq) < (rp, b) {
                let mean = 0.5 * (x + y);
                tt[r][rp][bq][b] = mean;
                tt[rp][r][b][bq] = mean;
            }
        }
        let symmetric = symmetrise || asym <= 1e-13 * big;
        // h[j][c][r][r'][b] = vol Σ_b' G_j[c][b'] T_rr'[b'][b]
        let mut h = vec![[0.0f64; 3]; m * D * 9];
        for (j, gj) in g.iter().enumerate() {
            for c in 0..D {
                let gc = &gj[c * 3..c * 3 + 3];
                for (r, row) in tt.iter().enumerate() {
                    for (rp, m3) in row.iter().enumerate() {
                        h[((j * D + c) * 3 + r) * 3 + rp] = std::array::from_fn(|b| {
                            s.volume * (gc[0] * m3[0][b] + gc[1] * m3[1][b] + gc[2] * m3[2][b])
                        });
                    }
                }
            }
        }
        // gt[k][b][c'] = G_k[c'][b]
        let gt: Vec<[[f64; D]; 3]> = g
            .iter()
            .map(|gk| std::array::from_fn(|b| std::array::from_fn(|c| gk[c * 3 + b])))
            .collect();
        let dst = if symmetric {
            &mut acc.upper
        } else {
            &mut acc.full
        };
        for (j, &(fj, _, _)) in s.influences.iter().enumerate() {
            for (kk, &(fk, _, _)) in s.influences.iter().enumerate() {
                if symmetric && kk < j {
                    continue;
                }
                let gk = &gt[kk];
                for r in 0..3 {
                    for c in 0..D {
                        let row = (fj as usize * nd + r * D + c) * n + fk as usize * nd;
                        for rp in 0..3 {
                            let hv = h[((j * D + c) * 3 + r) * 3 + rp];
                            let out: &mut [f64; D] = (&mut dst[row + rp * D..row + rp * D + D])
                                .try_into()
                                .expect("D entries");
                            for cp in 0..D {
                                out[cp] +=
                                    hv[0] * gk[0][cp] + hv[1] * gk[1][cp] + hv[2] * gk[2][cp];
                            }
                        }
                    }
                }
            }
        }
    }
}
