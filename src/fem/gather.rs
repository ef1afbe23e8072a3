//! Deterministic parallel element loops (rayon) for the CPU path.
//!
//! An element loop that scatters into shared nodes races when run in
//! parallel. Here every element first writes its own corner values into a
//! private slice (a parallel map), and then every node sums the slices of its
//! elements (a parallel gather), **in increasing element order**. The sum a
//! node sees is therefore the same sequence of additions for any thread count,
//! and the same as the former serial loop that added element by element: the
//! results are bit-identical whatever `RAYON_NUM_THREADS` is (tested in
//! `tests/determinism.rs`).

use super::topology::Topology;
use rayon::prelude::*;

/// Elements per rayon task: small models run in one task (no split cost).
const MIN_ELEMENTS: usize = 64;
/// Nodes per rayon task of the gather.
const MIN_NODES: usize = 512;

/// For each node, the element corners (`8 e + k`) that hold it, by element.
#[derive(Clone, Debug, Default)]
pub struct NodeGather {
    offsets: Vec<u32>,
    slots: Vec<u32>,
}

impl NodeGather {
    /// The corner lists of `top`'s nodes.
    pub fn new(top: &Topology) -> Self {
        let mut offsets = vec![0u32; top.node_count + 1];
        for el in &top.elements {
            for &n in &el.nodes {
                offsets[n as usize + 1] += 1;
            }
        }
        for i in 0..top.node_count {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut slots = vec![0u32; offsets[top.node_count] as usize];
        // Elements in increasing order: each node's list comes out sorted.
        for (e, el) in top.elements.iter().enumerate() {
            for (k, &n) in el.nodes.iter().enumerate() {
                let f = &mut fill[n as usize];
                slots[*f as usize] = (8 * e + k) as u32;
                *f += 1;
            }
        }
        NodeGather { offsets, slots }
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// `out[w n + a] += Σ local[w c + a]` over the corners `c` of node `n`, in
    /// element order (`w` values per corner).
    pub fn add_into(&self, local: &[f64], w: usize, out: &mut [f64]) {
        debug_assert_eq!(out.len(), w * self.nodes());
        out.par_chunks_mut(w)
            .with_min_len(MIN_NODES)
            .enumerate()
            .for_each(|(n, o)| {
                for &c in &self.slots[self.offsets[n] as usize..self.offsets[n + 1] as usize] {
                    let src = &local[w * c as usize..w * c as usize + w];
                    for (x, s) in o.iter_mut().zip(src) {
                        *x += s;
                    }
                }
            });
    }
}

/// Runs `f(e, corner_values)` for every element in parallel, each writing its
/// eight corners' `w` values (`8 w` numbers, zeroed), and returns them by
/// element for [`NodeGather::add_into`].
pub fn per_element<F>(elements: usize, w: usize, f: F) -> Vec<f64>
where
    F: Fn(usize, &mut [f64]) + Sync + Send,
{
    let mut local = vec![0.0; elements * 8 * w];
    local
        .par_chunks_mut(8 * w)
        .with_min_len(MIN_ELEMENTS)
        .enumerate()
        .for_each(|(e, out)| f(e, out));
    local
}

/// `Σ_e f(e)` summed in fixed chunks of elements and then in chunk order: the
/// same value for any thread count.
pub fn sum_elements<F>(elements: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync + Send,
{
    crate::solve::par::sum_indices(elements, f)
}
