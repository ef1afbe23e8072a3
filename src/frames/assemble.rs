//! Blocked assembly of the dense positive stiffness `K_s` of linear-blending
//! A-form models (affine / quadratic frames): the direct solve's hot loop.
//!
//! DOFs are the entries of A: a unit `(r', c')` of frame k gives
//! `δF = e_r' ⊗ G_k[c']`, so with `T_rr'[b'][b] = δP(e_r' ⊗ e_b)[r][b']` the
//! entry of rows `(r, j, c)` and columns `(r', k, c')` is
//! `vol Σ_bb' G_j[c][b'] T_rr'[b'][b] G_k[c'][b]`. With `H = vol G_j T_rr'`
//! per row, a whole row of the `(r, r')` block over every influence `(k, c')`
//! is `Σ_b H[b] Gᵀ[b][·]`: three contiguous axpys of length `m·d`, which
//! vectorise (the earlier per-pair 4-entry products did not: 43% of a
//! 20-frame linearised step).
//!
//! Consecutive samples with the same influence list (an integration point's
//! samples) add into one local `3md × 3md` block, scattered once into `K`.
//! A symmetric tangent (hyperelastic laws without the geometric term, or the
//! symmetrised exact tangent) makes block `(r', r)` the transpose of `(r, r')`:
//! only `r ≤ r'` is computed, the rest mirrored at the scatter.

use super::model::FrameModel;
use glam::DMat3;

/// The dense `K_s` being assembled, and the current group of samples
/// sharing one influence list.
pub(super) struct Blocked {
    pub full: Vec<f64>,
    n: usize,
    nd: usize,
    d: usize,
    /// The group's frames, and whether its samples' tangents are symmetric.
    frames: Vec<u32>,
    symmetric: bool,
    /// Local block, rows and columns `(r, j, c)` (`r·m·d + j·d + c`).
    local: Vec<f64>,
}

impl Blocked {
    pub fn new(n: usize, nd: usize, d: usize) -> Self {
        Blocked {
            full: vec![0.0; n * n],
            n,
            nd,
            d,
            frames: Vec::new(),
            symmetric: true,
            local: Vec::new(),
        }
    }

    /// Starts a group for `frames` unless the current one matches.
    fn group(&mut self, frames: impl Iterator<Item = u32> + Clone, symmetric: bool) {
        if symmetric == self.symmetric && self.frames.iter().copied().eq(frames.clone()) {
            return;
        }
        self.flush();
        self.frames.clear();
        self.frames.extend(frames);
        self.symmetric = symmetric;
        let l = 3 * self.frames.len() * self.d;
        self.local.clear();
        self.local.resize(l * l, 0.0);
    }

    /// Adds the local block to `full` (mirroring `r > r'` blocks of a
    /// symmetric group first) and empties it: `d` contiguous entries at a time.
    fn flush(&mut self) {
        let (n, nd, d) = (self.n, self.nd, self.d);
        let l = self.frames.len() * d;
        let ll = 3 * l;
        if self.symmetric {
            for row in l..ll {
                for col in 0..(row / l) * l {
                    self.local[row * ll + col] = self.local[col * ll + row];
                }
            }
        }
        for row in 0..ll {
            let (r, j, c) = (row / l, row % l / d, row % d);
            let gr = self.frames[j] as usize * nd + r * d + c;
            let src = &self.local[row * ll..(row + 1) * ll];
            let out = &mut self.full[gr * n..(gr + 1) * n];
            for (kd, chunk) in src.chunks_exact(d).enumerate() {
                let (rp, k) = (kd / self.frames.len(), kd % self.frames.len());
                let at = self.frames[k] as usize * nd + rp * d;
                for (o, v) in out[at..at + d].iter_mut().zip(chunk) {
                    *o += v;
                }
            }
        }
        self.local.fill(0.0);
    }

    /// The assembled `K_s` contribution.
    pub fn finish(mut self) -> Vec<f64> {
        self.flush();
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
        acc.group(s.influences.iter().map(|x| x.0), symmetric);
        let l = m * D;
        let ll = 3 * l;
        // gt[b][k·D + c'] = G_k[c'][b]: one row of a block is Σ_b H[b] gt[b].
        let mut gt = vec![0.0f64; 3 * l];
        for (k, gk) in g.iter().enumerate() {
            for c in 0..D {
                for b in 0..3 {
                    gt[b * l + k * D + c] = gk[c * 3 + b];
                }
            }
        }
        let (g0, rest) = gt.split_at(l);
        let (g1, g2) = rest.split_at(l);
        for (j, gj) in g.iter().enumerate() {
            for c in 0..D {
                let gc = &gj[c * 3..c * 3 + 3];
                for (r, trow) in tt.iter().enumerate() {
                    let row = r * l + j * D + c;
                    for (rp, m3) in trow.iter().enumerate() {
                        if symmetric && rp < r {
                            continue;
                        }
                        // H[b] = vol Σ_b' G_j[c][b'] T_rr'[b'][b]
                        let h: [f64; 3] = std::array::from_fn(|b| {
                            s.volume * (gc[0] * m3[0][b] + gc[1] * m3[1][b] + gc[2] * m3[2][b])
                        });
                        let out = &mut acc.local[row * ll + rp * l..row * ll + rp * l + l];
                        for (o, ((x, y), z)) in out.iter_mut().zip(g0.iter().zip(g1).zip(g2)) {
                            *o += h[0] * x + h[1] * y + h[2] * z;
                        }
                    }
                }
            }
        }
    }
}
