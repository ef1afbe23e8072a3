//! The 26-connected components of the material voxels of one cell, flooded
//! on the cell's own small lattice. Why: the local topology update
//! ([`super::local`]) flooded through the grid's 26 neighbours and recomputed
//! each neighbour's cell (integer divisions per visit), 2–3 ms for the 20
//! cells of 512 voxels a 1 000-voxel cut of the bench block re-splits.

use crate::voxel::VoxelGrid;

/// The components of the material voxels of level-`level` cell `cell`
/// (lattice anchored at `anchor`), each sorted, in the order of their first
/// voxel: the order [`super::topology`] and a flood from the sorted voxels
/// give.
pub(crate) fn split_cell(
    grid: &VoxelGrid,
    cell: [usize; 3],
    level: u32,
    anchor: [usize; 3],
) -> Vec<Vec<u32>> {
    let n = 1usize << level;
    // The cell's box in grid coordinates, clipped to the grid.
    let lo = [0, 1, 2].map(|a| (cell[a] * n).saturating_sub(anchor[a]));
    let hi = [0, 1, 2].map(|a| {
        ((cell[a] + 1) * n)
            .saturating_sub(anchor[a])
            .min(grid.dims[a])
    });
    let d = [0, 1, 2].map(|a| hi[a].saturating_sub(lo[a]));
    let voxel = |l: [usize; 3]| grid.index(lo[0] + l[0], lo[1] + l[1], lo[2] + l[2]);
    let local = |l: [usize; 3]| l[0] + d[0] * (l[1] + d[1] * l[2]);
    let len = d[0] * d[1] * d[2];
    // Per local voxel: 0 empty, 1 material not yet taken, 2 taken.
    let mut state = vec![0u8; len];
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                state[local([x, y, z])] = grid.is_material(voxel([x, y, z])) as u8;
            }
        }
    }
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for i in 0..len {
        if state[i] != 1 {
            continue;
        }
        state[i] = 2;
        stack.push([i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])]);
        let mut voxels = Vec::new();
        while let Some(l) = stack.pop() {
            voxels.push(voxel(l) as u32);
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let q = [l[0] as i64 + dx, l[1] as i64 + dy, l[2] as i64 + dz];
                        if (0..3).any(|a| q[a] < 0 || q[a] >= d[a] as i64) {
                            continue;
                        }
                        let q = q.map(|c| c as usize);
                        if state[local(q)] == 1 {
                            state[local(q)] = 2;
                            stack.push(q);
                        }
                    }
                }
            }
        }
        voxels.sort_unstable();
        out.push(voxels);
    }
    out
}
