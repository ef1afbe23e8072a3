//! The debris a cut leaves, found from the cut's neighbourhood instead of a
//! components pass over the whole map ([`super::removal::debris`], 9 ms on
//! the 96k-voxel bench block, every event).
//!
//! When every component of the map before the cut holds at least
//! `min_voxels` voxels, a component of the map after it that holds fewer
//! must touch a removed voxel: one that touches none was a whole component
//! before, unchanged. So only the material 26-neighbours of the removed
//! voxels seed floods, and a flood stops as soon as it has `min_voxels`
//! voxels (or meets one a stopped flood reached): its component is kept.
//! Each flood visits fewer than `min_voxels` voxels, so the effort is
//! bounded by the cut's neighbourhood; past a budget the caller falls back
//! to the global pass.

use crate::fem::topology::neighbours;
use crate::voxel::VoxelGrid;

/// The voxels of components under `min_voxels` once the sorted material
/// voxels `cut` are cleared from `grid` (the map before the cut), sorted:
/// [`super::removal::debris`] of the map after it, provided every component
/// of `grid` holds at least `min_voxels` voxels. `None` when the floods
/// would visit more than `budget` voxels.
pub fn local(
    grid: &VoxelGrid,
    cut: &[usize],
    min_voxels: usize,
    budget: usize,
) -> Option<Vec<usize>> {
    // Per voxel, flat: what the search knows of it.
    let mut state = vec![UNSEEN; grid.len()];
    cut.iter().for_each(|&v| state[v] = CUT);
    let mut out = Vec::new();
    let (mut visited, mut stack, mut flood) = (0usize, Vec::new(), Vec::new());
    let mut seeds = Vec::new();
    for &v in cut {
        seeds.clear();
        neighbours(grid, v, |w| seeds.push(w));
        for &s in &seeds {
            if state[s] != UNSEEN {
                continue;
            }
            let kept = fill(grid, s, min_voxels, &mut state, &mut stack, &mut flood);
            visited += flood.len();
            if visited > budget {
                return None;
            }
            if !kept {
                out.extend(&flood);
            }
            let mark = if kept { KEPT } else { DEBRIS };
            flood.iter().for_each(|&w| state[w] = mark);
        }
    }
    out.sort_unstable();
    Some(out)
}

const UNSEEN: u8 = 0;
const CUT: u8 = 1;
const KEPT: u8 = 2;
const DEBRIS: u8 = 3;
const FLOODED: u8 = 4;

/// Floods `flood` from `s` through unseen material voxels (marking them
/// `FLOODED`); stops, returning `true` (kept), once it holds `min_voxels`
/// voxels or meets a kept one; `false` when its component ends under
/// `min_voxels`.
fn fill(
    grid: &VoxelGrid,
    s: usize,
    min_voxels: usize,
    state: &mut [u8],
    stack: &mut Vec<usize>,
    flood: &mut Vec<usize>,
) -> bool {
    stack.clear();
    flood.clear();
    stack.push(s);
    flood.push(s);
    state[s] = FLOODED;
    let mut kept = false;
    while let Some(v) = stack.pop() {
        if flood.len() >= min_voxels || kept {
            return true;
        }
        neighbours(grid, v, |w| match state[w] {
            _ if kept => {}
            KEPT => kept = true,
            UNSEEN => {
                state[w] = FLOODED;
                flood.push(w);
                stack.push(w);
            }
            _ => {}
        });
    }
    kept || flood.len() >= min_voxels
}

#[cfg(test)]
mod tests {
    use super::super::removal::debris;
    use super::*;
    use crate::voxel::Material;

    fn block(n: [usize; 3]) -> VoxelGrid {
        let mut g = VoxelGrid::empty(n, 0.01, [0.0; 3]);
        for i in 0..g.len() {
            g.set(i, Material::default(), 1);
        }
        g
    }

    /// The local search against the global pass on the map after `cut`.
    fn check(g: &VoxelGrid, cut: &mut Vec<usize>, min: usize) -> usize {
        cut.sort_unstable();
        cut.dedup();
        let mut after = g.clone();
        cut.iter().for_each(|&v| after.clear(v));
        let global = debris(&after, min);
        assert_eq!(local(g, cut, min, usize::MAX), Some(global.clone()));
        global.len()
    }

    #[test]
    fn local_debris_equals_the_global_pass() {
        let g = block([12, 6, 5]);
        let at = |c: [usize; 3]| g.index(c[0], c[1], c[2]);
        let plane =
            |x: usize| -> Vec<usize> { (0..g.len()).filter(|&v| g.coords(v)[0] == x).collect() };
        // A slab that parts the block: two big pieces, no debris.
        assert_eq!(check(&g, &mut plane(5), 8), 0);
        // Two slabs one voxel apart: the sliver between them (30 voxels) is
        // debris at min 31, kept at min 30.
        let mut two = plane(5);
        two.extend(plane(7));
        assert_eq!(check(&g, &mut two, 31), 30);
        assert_eq!(check(&g, &mut two, 30), 0);
        // Past the budget, the caller is told to run the global pass.
        assert_eq!(local(&g, &two, 31, 3), None);
        // A single voxel carved free at a corner: its three face, three edge
        // and one corner neighbour go (7 voxels), it stays alone.
        let mut corner: Vec<usize> = (0..g.len())
            .filter(|&v| {
                let c = g.coords(v);
                c.iter().all(|&x| x <= 1) && c != [0, 0, 0]
            })
            .collect();
        assert_eq!(check(&g, &mut corner.clone(), 8), 1);
        assert_eq!(check(&g, &mut corner, 1), 0);
        // A one-voxel sliver at the end: the x = 11 column at (y, z) = (3, 2)
        // cut loose by removing its x = 10 neighbours and its own plane
        // around it; edge contacts join, so the ring has to go too.
        let mut sliver: Vec<usize> = plane(10);
        sliver.extend(plane(11).into_iter().filter(|&v| v != at([11, 3, 2])));
        assert_eq!(check(&g, &mut sliver, 8), 1);
        // A scattered cut that leaves no small piece, and the budget.
        let mut every: Vec<usize> = (0..g.len()).filter(|v| v % 7 == 0).collect();
        check(&g, &mut every, 8);
    }
}
