//! Preconditioned conjugate gradient on the CPU (f64), generic over a
//! matrix-free operator, with a block-Jacobi preconditioner.
//!
//! This is also the reference twin of the GPU solver ([`super::gpu_cg`]): same
//! algorithm, same stopping rule (`‖r‖ ≤ tol·‖b‖`), same handling of a converged
//! state (α = β = 0, iterations frozen).
//!
//! ```
//! use voxframe::solve::{pcg, BlockJacobi, CgParams, LinearOperator};
//! struct Diag(Vec<f64>);
//! impl LinearOperator for Diag {
//!     fn dim(&self) -> usize { self.0.len() }
//!     fn apply(&self, x: &[f64], y: &mut [f64]) {
//!         for i in 0..x.len() { y[i] = self.0[i] * x[i]; }
//!     }
//! }
//! let a = Diag(vec![1.0, 2.0, 4.0]);
//! let mut x = vec![0.0; 3];
//! let r = pcg(&a, &BlockJacobi::identity(3), &[1.0, 1.0, 1.0], &mut x, &CgParams::default()).unwrap();
//! assert!(r.converged && (x[2] - 0.25).abs() < 1e-9);
//! ```

use crate::error::{Error, Result};

/// A symmetric positive definite operator `y = A x`, applied without a matrix.
pub trait LinearOperator {
    fn dim(&self) -> usize;
    /// Writes `A x` into `y` (both of length `dim()`; `y` need not be zeroed).
    fn apply(&self, x: &[f64], y: &mut [f64]);
}

/// Stopping rule and failure policy of CG (CPU and GPU alike).
#[derive(Clone, Debug, PartialEq)]
pub struct CgParams {
    pub max_iterations: usize,
    /// Relative residual: stop when `‖b − A x‖ ≤ tolerance · ‖b‖`.
    pub tolerance: f64,
    /// GPU only: read the residual back every this many iterations (an
    /// iteration itself never reads back).
    pub check_every: usize,
    /// When true (default) an unconverged solve is an `Error::Model`; when false
    /// the result is returned with `converged == false` (fixed-budget stepping).
    pub require_convergence: bool,
}

impl Default for CgParams {
    fn default() -> Self {
        CgParams {
            max_iterations: 1000,
            tolerance: 1e-6,
            check_every: 16,
            require_convergence: true,
        }
    }
}

/// Diagnostics of one solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CgResult {
    pub iterations: usize,
    /// Final relative residual `‖r‖ / ‖b‖` (absolute `‖r‖` when `b = 0`).
    pub residual: f64,
    pub converged: bool,
}

impl CgResult {
    /// Turns a non-converged result into an error (used when `require_convergence`).
    pub fn check(self, params: &CgParams, what: &str) -> Result<Self> {
        if self.converged || !params.require_convergence {
            Ok(self)
        } else {
            Err(Error::Model(format!(
                "{what}: CG not converged after {} iterations (relative residual {:.3e} > {:.1e})",
                self.iterations, self.residual, params.tolerance
            )))
        }
    }
}

/// Block-Jacobi preconditioner: `z = diag(B_k⁻¹) r` with dense `b×b` inverses.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockJacobi {
    pub block: usize,
    /// Row-major inverses, block `k` at `k*b*b`.
    pub inv: Vec<f64>,
}

impl BlockJacobi {
    /// The identity on `n` unknowns (block size 1): plain CG.
    pub fn identity(n: usize) -> Self {
        BlockJacobi {
            block: 1,
            inv: vec![1.0; n],
        }
    }

    /// From already inverted blocks.
    pub fn from_inverses(block: usize, inv: Vec<f64>) -> Result<Self> {
        if block == 0 || inv.len() % (block * block) != 0 {
            return Err(Error::Model(format!(
                "block-Jacobi: {} values are not whole {block}x{block} blocks",
                inv.len()
            )));
        }
        Ok(BlockJacobi { block, inv })
    }

    /// Inverts the diagonal blocks `blocks` (row-major, `b×b` each). A singular
    /// block (a node with no stiffness nor mass) is an error.
    pub fn from_blocks(block: usize, blocks: &[f64]) -> Result<Self> {
        let bb = block * block;
        if block == 0 || blocks.len() % bb != 0 {
            return Err(Error::Model(format!(
                "block-Jacobi: {} values are not whole {block}x{block} blocks",
                blocks.len()
            )));
        }
        let mut inv = vec![0.0; blocks.len()];
        for (k, (a, out)) in blocks.chunks(bb).zip(inv.chunks_mut(bb)).enumerate() {
            invert_dense(block, a, out).ok_or_else(|| {
                Error::Model(format!("block-Jacobi: diagonal block {k} is singular"))
            })?;
        }
        Ok(BlockJacobi { block, inv })
    }

    /// Number of unknowns covered.
    pub fn dim(&self) -> usize {
        self.inv.len() / self.block
    }

    /// `z = P r`.
    pub fn apply(&self, r: &[f64], z: &mut [f64]) {
        let b = self.block;
        z.par_chunks_mut(b)
            .zip(self.inv.par_chunks(b * b))
            .zip(r.par_chunks(b))
            .with_min_len(par::CHUNK / b)
            .for_each(|((z, m), r)| {
                for i in 0..b {
                    z[i] = (0..b).map(|j| m[i * b + j] * r[j]).sum();
                }
            });
    }

    /// The inverses in f32 for the GPU.
    pub fn to_f32(&self) -> Vec<f32> {
        self.inv.iter().map(|&v| v as f32).collect()
    }
}

/// Gauss-Jordan with partial pivoting; `None` if singular (relative pivot < 1e-14).
pub fn invert_dense(n: usize, a: &[f64], out: &mut [f64]) -> Option<()> {
    let mut m = a.to_vec();
    out.iter_mut().for_each(|v| *v = 0.0);
    for i in 0..n {
        out[i * n + i] = 1.0;
    }
    let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return None;
    }
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i * n + c].abs().total_cmp(&m[j * n + c].abs()))?;
        if m[p * n + c].abs() <= 1e-14 * scale {
            return None;
        }
        if p != c {
            for j in 0..n {
                m.swap(p * n + j, c * n + j);
                out.swap(p * n + j, c * n + j);
            }
        }
        let d = 1.0 / m[c * n + c];
        for j in 0..n {
            m[c * n + j] *= d;
            out[c * n + j] *= d;
        }
        for i in 0..n {
            if i != c {
                let f = m[i * n + c];
                if f != 0.0 {
                    for j in 0..n {
                        m[i * n + j] -= f * m[c * n + j];
                        out[i * n + j] -= f * out[c * n + j];
                    }
                }
            }
        }
    }
    Some(())
}

use super::par::{self, dot};
use rayon::prelude::*;

/// Solves `A x = b` by PCG starting from the given `x` (warm start).
///
/// Errors: size mismatch, or non-convergence when `params.require_convergence`.
pub fn pcg<A: LinearOperator + ?Sized>(
    a: &A,
    pre: &BlockJacobi,
    b: &[f64],
    x: &mut [f64],
    params: &CgParams,
) -> Result<CgResult> {
    let n = a.dim();
    if b.len() != n || x.len() != n || pre.dim() != n {
        return Err(Error::Model(format!(
            "cg: sizes differ (operator {n}, rhs {}, x {}, preconditioner {})",
            b.len(),
            x.len(),
            pre.dim()
        )));
    }
    let mut r = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut q = vec![0.0; n];
    a.apply(x, &mut q);
    for i in 0..n {
        r[i] = b[i] - q[i];
    }
    pre.apply(&r, &mut z);
    let mut p = z.clone();
    let mut rho = dot(&r, &z);
    let bb = dot(b, b);
    let mut rr = dot(&r, &r);
    let thresh = params.tolerance * params.tolerance * bb;
    let norm = |rr: f64| {
        if bb > 0.0 {
            (rr / bb).sqrt()
        } else {
            rr.sqrt()
        }
    };
    let mut it = 0;
    while rr > thresh && it < params.max_iterations {
        if !rr.is_finite() {
            break;
        }
        a.apply(&p, &mut q);
        let pq = dot(&p, &q);
        if !(pq > 0.0) {
            // Not SPD along p (or breakdown): stop, reported as not converged.
            break;
        }
        let alpha = rho / pq;
        x.par_iter_mut()
            .zip(r.par_iter_mut())
            .zip(p.par_iter().zip(&q))
            .with_min_len(par::CHUNK)
            .for_each(|((x, r), (p, q))| {
                *x += alpha * p;
                *r -= alpha * q;
            });
        pre.apply(&r, &mut z);
        let rho_new = dot(&r, &z);
        rr = dot(&r, &r);
        let beta = if rho != 0.0 { rho_new / rho } else { 0.0 };
        rho = rho_new;
        par::map_in_place(&mut p, |i, p| z[i] + beta * p);
        it += 1;
    }
    let res = CgResult {
        iterations: it,
        residual: norm(rr),
        converged: rr <= thresh && rr.is_finite(),
    };
    res.check(params, "pcg")
}

/// A sparse matrix in CSR form (f64), usable as a [`LinearOperator`]; the GPU
/// twin is [`super::spmv::GpuCsr`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Csr {
    pub n: usize,
    pub row_ptr: Vec<u32>,
    pub col: Vec<u32>,
    pub val: Vec<f64>,
}

impl Csr {
    /// From (row, col, value) triplets; duplicates are summed.
    pub fn from_triplets(n: usize, mut t: Vec<(u32, u32, f64)>) -> Self {
        t.sort_by_key(|&(r, c, _)| (r, c));
        let mut row_ptr = vec![0u32; n + 1];
        let mut col = Vec::with_capacity(t.len());
        let mut val: Vec<f64> = Vec::with_capacity(t.len());
        let mut last: Option<(u32, u32)> = None;
        for (r, c, v) in t {
            if last == Some((r, c)) {
                *val.last_mut().unwrap() += v;
            } else {
                col.push(c);
                val.push(v);
                row_ptr[r as usize + 1] += 1;
                last = Some((r, c));
            }
        }
        for i in 0..n {
            row_ptr[i + 1] += row_ptr[i];
        }
        Csr {
            n,
            row_ptr,
            col,
            val,
        }
    }

    /// The `b×b` diagonal blocks (row-major), for [`BlockJacobi::from_blocks`].
    pub fn diagonal_blocks(&self, b: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.n * b];
        for i in 0..self.n {
            let k = i / b;
            for e in self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize {
                let j = self.col[e] as usize;
                if j / b == k {
                    out[k * b * b + (i % b) * b + (j % b)] += self.val[e];
                }
            }
        }
        out
    }
}

impl LinearOperator for Csr {
    fn dim(&self) -> usize {
        self.n
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        for i in 0..self.n {
            let mut s = 0.0;
            for e in self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize {
                s += self.val[e] * x[self.col[e] as usize];
            }
            y[i] = s;
        }
    }
}
