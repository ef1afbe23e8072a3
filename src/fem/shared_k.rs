//! Element stiffness matrices stored once per distinct matrix, for the CPU
//! product. A 24×24 f64 matrix is 4.6 kB; streamed once per element and per CG
//! iteration (the SofaCUDA beam: 90 MB per product), the corotational product
//! waits on memory. On voxel models most elements share a matrix bitwise (one
//! material, full cells), so the product reads a few matrices from cache.
//! `LevelMatrices::stiffness` stays the per-element array that the GPU
//! upload, the direct solve and the reports read.

use super::model::LevelMatrices;
use std::collections::HashMap;

/// Per element, the index of its matrix among the distinct ones.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SharedStiffness {
    index: Vec<u32>,
    distinct: Vec<f64>,
}

impl SharedStiffness {
    /// Groups the bitwise-equal matrices of `m` (built at `derive`, so again
    /// after every change of the matrices).
    pub fn new(m: &LevelMatrices) -> Self {
        let mut by_hash: HashMap<u64, Vec<u32>> = HashMap::new();
        let mut s = SharedStiffness::default();
        for k in m.stiffness.chunks_exact(576) {
            let h = k.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
                (h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3)
            });
            let ids = by_hash.entry(h).or_default();
            let found = ids.iter().copied().find(|&i| s.block(i as usize) == k);
            let id = found.unwrap_or_else(|| {
                let i = (s.distinct.len() / 576) as u32;
                s.distinct.extend_from_slice(k);
                ids.push(i);
                i
            });
            s.index.push(id);
        }
        s
    }

    fn block(&self, i: usize) -> &[f64] {
        &self.distinct[576 * i..576 * (i + 1)]
    }

    /// Element `e`'s matrix (row-major 24×24), bitwise that of `stiffness`.
    pub fn element(&self, e: usize) -> &[f64] {
        self.block(self.index[e] as usize)
    }

    /// How many distinct matrices there are.
    pub fn distinct(&self) -> usize {
        self.distinct.len() / 576
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_matrices_are_stored_once_and_read_back_bitwise() {
        let a: Vec<f64> = (0..576).map(|i| (i as f64).sin()).collect();
        let mut b = a.clone();
        b[17] = f64::from_bits(b[17].to_bits() + 1); // one ulp apart: distinct
        let mut m = LevelMatrices::default();
        for k in [&a, &b, &a, &a, &b] {
            m.stiffness.extend_from_slice(k);
        }
        let s = SharedStiffness::new(&m);
        assert_eq!(s.distinct(), 2);
        for e in 0..5 {
            assert_eq!(s.element(e), &m.stiffness[576 * e..576 * (e + 1)]);
        }
    }
}
