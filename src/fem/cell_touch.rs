//! Which elements of two neighbouring cells touch (some of their voxels are
//! 26-neighbours), read from the layer of voxels that faces the other cell
//! only. Why: the local topology update ([`super::local`]) asked it per
//! element over every voxel on the cell's six faces and all 26 neighbours,
//! 3–7 ms a cut on the 96k-voxel bench block at level 3; a face pair needs
//! `n²` voxels and 9 neighbours each, an edge pair `n` and 3, a corner pair 1.

use crate::voxel::VoxelGrid;
use std::collections::HashSet;

/// Adds to `out` the pairs `(min, max)` of elements, one in cell `a` and one
/// in the neighbouring cell `b` (of a level-`level` lattice anchored at
/// `anchor`), whose voxels touch. `elem_of` maps a voxel to its element
/// (`u32::MAX` for none).
pub(crate) fn touching(
    grid: &VoxelGrid,
    level: u32,
    anchor: [usize; 3],
    elem_of: &[u32],
    [a, b]: [[usize; 3]; 2],
    out: &mut HashSet<(u32, u32)>,
) {
    let n = 1i64 << level;
    let d = [0, 1, 2].map(|k| b[k] as i64 - a[k] as i64);
    // The layer of `a` facing `b`, in anchored voxel coordinates, and per
    // axis the steps into `b` from it.
    let lo = [0, 1, 2].map(|k| a[k] as i64 * n + if d[k] == 1 { n - 1 } else { 0 });
    let hi = [0, 1, 2].map(|k| a[k] as i64 * n + if d[k] == -1 { 0 } else { n - 1 });
    let steps = |k: usize| if d[k] == 0 { -1..=1 } else { d[k]..=d[k] };
    let (cell_lo, cell_hi) = (
        [0, 1, 2].map(|k| b[k] as i64 * n),
        [0, 1, 2].map(|k| b[k] as i64 * n + n - 1),
    );
    let voxel = |c: [i64; 3]| -> Option<usize> {
        let g = [0, 1, 2].map(|k| c[k] - anchor[k] as i64);
        if (0..3).any(|k| g[k] < 0 || g[k] >= grid.dims[k] as i64) {
            return None;
        }
        Some(grid.index(g[0] as usize, g[1] as usize, g[2] as usize))
    };
    for z in lo[2]..=hi[2] {
        for y in lo[1]..=hi[1] {
            for x in lo[0]..=hi[0] {
                let Some(e) = voxel([x, y, z]).map(|v| elem_of[v]) else {
                    continue;
                };
                if e == u32::MAX {
                    continue;
                }
                for dz in steps(2) {
                    for dy in steps(1) {
                        for dx in steps(0) {
                            let w = [x + dx, y + dy, z + dz];
                            if (0..3).any(|k| w[k] < cell_lo[k] || w[k] > cell_hi[k]) {
                                continue;
                            }
                            match voxel(w).map(|v| elem_of[v]) {
                                Some(f) if f != u32::MAX => {
                                    out.insert((e.min(f), e.max(f)));
                                }
                                _ => {}
                            }
                        }
                    }
                }
            }
        }
    }
}
