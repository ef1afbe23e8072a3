//! A coarse element's condensed stiffness and lumped mass, memoised per the
//! exact content of its cell: (element kind, cell size, h, and the offsets
//! in the cell of its voxels with their λ, μ and density). Why: the
//! condensation from the voxels ([`super::coarse::element_matrices`]) was
//! most of a hexfem cut's model update (0.9 ms an element at level 3, 35
//! elements for a 1 000-voxel slab through the 96k-voxel bench block), and a
//! plane cut through a homogeneous body leaves many cells of the same shape,
//! as a build does with its full cells. The memo returns the very matrices
//! the computation gives, bit for bit (the condensation's pivot test is not
//! robust to rounding, see [`super::prolong`]), so a local update still
//! equals a rebuild.

use super::coarse::{Cell, CoarseElement};
use super::model::Material;
use crate::voxel::VoxelGrid;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Stiffness (576, row-major) and lumped corner masses.
pub(crate) type Matrices = Arc<(Vec<f64>, [f64; 8])>;

/// Entries kept at most (a heterogeneous cell's key is 32 bytes a voxel):
/// past it, matrices are computed and not stored.
const MAX_ENTRIES: usize = 512;

/// The key of the element at `at`: a header, then the set of offsets as a
/// bit mask and the one material when the cell is homogeneous, else each
/// voxel's packed offset and material (voxels in index order, which is the
/// offsets' order within a cell).
pub(crate) fn key(mat: &Material, grid: &VoxelGrid, at: &Cell, kind: CoarseElement) -> Vec<u64> {
    let n = 1usize << at.level;
    let bits = |v: usize| [mat.lambda[v], mat.mu[v], mat.density[v]].map(f64::to_bits);
    let offset = |v: usize| super::topology::cell_offset(grid, v, at.cell, at.level, at.anchor);
    let mut key = vec![
        kind as u64,
        n as u64,
        mat.h.to_bits(),
        at.voxels.len() as u64,
    ];
    let first = bits(at.voxels[0] as usize);
    if at.voxels.iter().all(|&v| bits(v as usize) == first) {
        key.push(1);
        key.extend(first);
        let mut mask = vec![0u64; (n * n * n).div_ceil(64)];
        for &v in at.voxels {
            let o = offset(v as usize);
            let i = o[0] + n * (o[1] + n * o[2]);
            mask[i / 64] |= 1 << (i % 64);
        }
        key.extend(mask);
    } else {
        key.push(0);
        for &v in at.voxels {
            let o = offset(v as usize);
            key.push((o[0] | o[1] << 20 | o[2] << 40) as u64);
            key.extend(bits(v as usize));
        }
    }
    key
}

/// The memoised `compute()` for `key`.
pub(crate) fn matrices(key: Vec<u64>, compute: impl FnOnce() -> (Vec<f64>, [f64; 8])) -> Matrices {
    static CACHE: OnceLock<Mutex<HashMap<Vec<u64>, Matrices>>> = OnceLock::new();
    super::prolong::memoised(
        CACHE.get_or_init(Default::default),
        MAX_ENTRIES,
        key,
        compute,
    )
}

#[cfg(test)]
mod tests {
    use super::super::coarse::{self, Cell, CoarseElement};
    use super::super::model::Material;
    use super::super::topology;
    use crate::voxel::{Material as Mat, VoxelGrid};
    use std::collections::{HashMap, HashSet};

    /// A 12 × 8 × 8 block, shear modulus striped along x (contrast 3, so
    /// heterogeneous cells keep their modes), with a notch and a hole.
    fn grid(striped: bool) -> VoxelGrid {
        let mut g = VoxelGrid::empty([12, 8, 8], 0.01, [0.0; 3]);
        for i in 0..g.len() {
            let c = g.coords(i);
            let young = if striped {
                1e6 * (1 + c[0] % 3) as f64
            } else {
                1e6
            };
            let m = Mat {
                young,
                ..Mat::default()
            };
            if !(c[0] == 5 && c[1] > 2) && c != [9, 4, 4] {
                g.set(i, m, 1);
            }
        }
        g
    }

    #[test]
    fn memoised_matrices_equal_the_direct_condensation_bit_for_bit() {
        let pinned = HashSet::new();
        let kind = CoarseElement::PlaneHats;
        // Per key, the direct condensation: equal keys must mean equal matrices.
        let mut seen: HashMap<Vec<u64>, (Vec<f64>, [f64; 8])> = HashMap::new();
        let mut elements = 0;
        for striped in [false, true] {
            let g = grid(striped);
            let mat = Material::new(&g);
            let top = topology::hierarchy(&g, 2).pop().unwrap();
            for el in &top.elements {
                let at = Cell::of(el, &top, &pinned);
                let direct = coarse::condensed(&mat, &g, &at, kind);
                // Twice: the second is served from the memo.
                for _ in 0..2 {
                    let (mut k, mut m) = (vec![0.0; 576], [0.0; 8]);
                    coarse::element_matrices(&mat, &g, &at, kind, &mut k, &mut m);
                    assert_eq!((k, m), direct);
                }
                let key = super::key(&mat, &g, &at, kind);
                assert_eq!(seen.entry(key).or_insert(direct.clone()), &direct);
                elements += 1;
            }
        }
        // Both shared keys (full cells) and distinct ones occur.
        assert!(
            seen.len() > 4 && seen.len() < elements,
            "{} keys",
            seen.len()
        );
    }
}
