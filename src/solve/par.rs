//! Deterministic parallel vector operations (rayon) for the CPU solvers.
//!
//! Floating-point sums depend on their order, and rayon's own `sum` splits work
//! by how threads steal it. Here sums run over **fixed chunks** of
//! [`CHUNK`] entries, each summed in order, and the chunk sums are then added
//! in chunk order: the result depends on the length only, never on the
//! thread count (tested in `tests/determinism.rs`). Vectors shorter than one
//! chunk are summed exactly as a serial loop would.

use rayon::prelude::*;

/// Entries per chunk of a reduction (also the smallest parallel task).
pub const CHUNK: usize = 8192;

/// `Σ_i f(i)` for `i < n`, in fixed chunks.
pub fn sum_indices<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync + Send,
{
    if n <= CHUNK {
        return (0..n).map(f).sum();
    }
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| (c * CHUNK..((c + 1) * CHUNK).min(n)).map(&f).sum())
        .collect();
    parts.iter().sum()
}

/// `a · b`, in fixed chunks.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    if a.len() <= CHUNK {
        return a.iter().zip(b).map(|(x, y)| x * y).sum();
    }
    let parts: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum())
        .collect();
    parts.iter().sum()
}

/// `y[i] = g(i, y[i])` in parallel (element-wise, so order-free).
pub fn map_in_place<G>(y: &mut [f64], g: G)
where
    G: Fn(usize, f64) -> f64 + Sync + Send,
{
    y.par_iter_mut()
        .with_min_len(CHUNK)
        .enumerate()
        .for_each(|(i, v)| *v = g(i, *v));
}
