//! The removal rule (thesis §3.4, after SOFA's `HexaRemover`): a blade removes
//! the material voxels whose *deformed* centre lies inside its cutting volume,
//! found by a 6-neighbourhood flood from the voxels it touches, so only material
//! connected to the contact is visited (a blade never cuts through empty space
//! into a part it does not touch).
//!
//! The rule is integer work on the host over the few voxels near the tool; the
//! deformed centres come from the model's state, which the run loop already
//! reads back every step. Ties (a centre exactly on the blade's boundary) go to
//! the blade's own `contains`, evaluated once per voxel in `f64`.

use crate::voxel::VoxelGrid;
use std::collections::VecDeque;

/// The 6 face neighbours of voxel `v` inside the grid.
pub fn face_neighbours(grid: &VoxelGrid, v: usize, mut f: impl FnMut(usize)) {
    let c = grid.coords(v);
    for a in 0..3 {
        if c[a] > 0 {
            let mut q = c;
            q[a] -= 1;
            f(grid.index(q[0], q[1], q[2]));
        }
        if c[a] + 1 < grid.dims[a] {
            let mut q = c;
            q[a] += 1;
            f(grid.index(q[0], q[1], q[2]));
        }
    }
}

/// Whether material voxel `v` lies on the body's surface (a face neighbour is
/// empty or outside the grid): the only voxels a tool coming from outside can touch.
pub fn on_surface(grid: &VoxelGrid, v: usize) -> bool {
    let c = grid.coords(v);
    if (0..3).any(|a| c[a] == 0 || c[a] + 1 == grid.dims[a]) {
        return true;
    }
    let mut open = false;
    face_neighbours(grid, v, |w| open |= !grid.is_material(w));
    open
}

/// Voxels whose deformed centre lies inside the tool, flooded through face
/// neighbours from the touched ones (inside and on the surface), sorted.
///
/// `candidates` bounds the search (the voxels whose deformed centre may lie
/// in the tool's box); `deformed(v)` gives voxel `v`'s deformed centre;
/// `inside(p)` is the tool's cutting volume. Voxels outside `candidates` are
/// never visited, so the result does not depend on the order of `candidates`.
///
/// ```
/// use voxframe::cut::removal::flood;
/// use voxframe::voxel::{Material, VoxelGrid};
/// let mut g = VoxelGrid::empty([5, 3, 3], 0.01, [0.0; 3]);
/// for i in 0..g.len() { g.set(i, Material::default(), 1); }
/// let all: Vec<usize> = (0..g.len()).collect();
/// // A slab through x = 2 (centres at x = 0.025).
/// let cut = flood(&g, &all, |v| g.centre(v), |p| (p[0] - 0.025).abs() < 0.004);
/// assert_eq!(cut.len(), 9);
/// ```
pub fn flood(
    grid: &VoxelGrid,
    candidates: &[usize],
    deformed: impl Fn(usize) -> [f64; 3],
    inside: impl Fn([f64; 3]) -> bool,
) -> Vec<usize> {
    flood_from(grid, candidates, &[], deformed, inside)
}

/// [`flood`] with given seeds as well: `pressed` (material voxels among
/// `candidates`, e.g. those a contact response presses) are taken whether or
/// not `inside` holds at their centre, and the flood spreads from them and
/// from the touched surface voxels through candidates `inside` holds for.
pub fn flood_from(
    grid: &VoxelGrid,
    candidates: &[usize],
    pressed: &[usize],
    deformed: impl Fn(usize) -> [f64; 3],
    inside: impl Fn([f64; 3]) -> bool,
) -> Vec<usize> {
    // 0 = not a candidate, 1 = candidate outside, 2 = candidate inside, 3 = taken.
    let mut state: std::collections::HashMap<usize, u8> = Default::default();
    for &v in candidates {
        if v < grid.len() && grid.is_material(v) {
            let s = if inside(deformed(v)) { 2 } else { 1 };
            state.insert(v, s);
        }
    }
    let mut seeds: Vec<usize> = state
        .iter()
        .filter(|&(&v, &s)| s == 2 && on_surface(grid, v))
        .map(|(&v, _)| v)
        .collect();
    for &v in pressed {
        if let Some(s) = state.get_mut(&v) {
            *s = 2;
            seeds.push(v);
        }
    }
    spread(grid, state, seeds)
}

/// The flood itself: from `seeds` (in index order) through face neighbours
/// of state 2 (candidate inside); returns the taken voxels, sorted.
fn spread(
    grid: &VoxelGrid,
    mut state: std::collections::HashMap<usize, u8>,
    mut seeds: Vec<usize>,
) -> Vec<usize> {
    seeds.sort_unstable();
    seeds.dedup();
    let mut out = Vec::new();
    let mut queue: VecDeque<usize> = VecDeque::new();
    for s in seeds {
        if state.get(&s) == Some(&2) {
            state.insert(s, 3);
            queue.push_back(s);
        }
        while let Some(v) = queue.pop_front() {
            out.push(v);
            face_neighbours(grid, v, |w| {
                if let Some(st) = state.get_mut(&w) {
                    if *st == 2 {
                        *st = 3;
                        queue.push_back(w);
                    }
                }
            });
        }
    }
    out.sort_unstable();
    out
}

/// Connected components of the material (26-neighbourhood, as the hexfem
/// hierarchy and the compliance-distance graph connect voxels): per voxel its
/// component id (`u32::MAX` for empty voxels) and the voxel count of each.
pub fn components(grid: &VoxelGrid) -> (Vec<u32>, Vec<usize>) {
    let mut id = vec![u32::MAX; grid.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for s in 0..grid.len() {
        if !grid.is_material(s) || id[s] != u32::MAX {
            continue;
        }
        let c = sizes.len() as u32;
        id[s] = c;
        stack.push(s);
        let mut n = 0;
        while let Some(v) = stack.pop() {
            n += 1;
            crate::fem::topology::neighbours(grid, v, |w| {
                if id[w] == u32::MAX {
                    id[w] = c;
                    stack.push(w);
                }
            });
        }
        sizes.push(n);
    }
    (id, sizes)
}

/// The voxels of components smaller than `min_voxels`, sorted: debris too
/// small to carry a frame, dropped and counted as removed mass.
pub fn debris(grid: &VoxelGrid, min_voxels: usize) -> Vec<usize> {
    let (id, sizes) = components(grid);
    (0..grid.len())
        .filter(|&v| id[v] != u32::MAX && sizes[id[v] as usize] < min_voxels)
        .collect()
}

/// Mass of the given voxels, `Σ ρ h³`, summed in `f64` in index order.
pub fn mass_of(grid: &VoxelGrid, voxels: impl IntoIterator<Item = usize>) -> f64 {
    let vol = grid.spacing.powi(3);
    voxels
        .into_iter()
        .filter(|&v| grid.is_material(v))
        .map(|v| grid.density[v] as f64 * vol)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::voxel::Material;

    fn bar(n: [usize; 3]) -> VoxelGrid {
        let mut g = VoxelGrid::empty([n[0] + 2, n[1] + 2, n[2] + 2], 0.01, [0.0; 3]);
        for z in 1..=n[2] {
            for y in 1..=n[1] {
                for x in 1..=n[0] {
                    let i = g.index(x, y, z);
                    g.set(i, Material::default(), 1);
                }
            }
        }
        g
    }

    #[test]
    fn flood_takes_only_material_connected_to_the_touched_surface() {
        let mut g = bar([7, 3, 5]);
        // A slab through x = 4: the buried voxels of the cross-section are
        // reached from the touched surface ones.
        let all: Vec<usize> = (0..g.len()).collect();
        let slab = |p: [f64; 3]| (p[0] - 0.045).abs() < 0.004;
        let cut = flood(&g, &all, |v| g.centre(v), slab);
        assert_eq!(cut.len(), 15, "the whole 3 × 5 cross-section");
        // A buried blade volume (no surface voxel inside) touches nothing.
        let buried = |p: [f64; 3]| (0..3).all(|a| (p[a] - [0.045, 0.025, 0.035][a]).abs() < 0.004);
        assert!(flood(&g, &all, |v| g.centre(v), buried).is_empty());
        // An emptied voxel is not taken twice; the 14 others still are.
        let i = g.index(4, 2, 3);
        g.clear(i);
        assert_eq!(flood(&g, &all, |v| g.centre(v), slab).len(), 14);
        // Candidates bound the search; their order does not matter.
        let mut rev = all.clone();
        rev.reverse();
        assert_eq!(
            flood(&g, &rev, |v| g.centre(v), slab),
            flood(&g, &all, |v| g.centre(v), slab)
        );
    }

    #[test]
    fn components_debris_and_mass() {
        let mut g = bar([9, 2, 2]);
        assert_eq!(components(&g).1, vec![36]);
        for y in 1..=2 {
            for z in 1..=2 {
                let i = g.index(5, y, z);
                g.clear(i);
            }
        }
        let (_, sizes) = components(&g);
        assert_eq!(sizes, vec![16, 16]);
        // An edge contact joins (26-neighbourhood, as hexfem nodes and the
        // distance graph do): put one voxel back on the diagonal.
        let i = g.index(5, 1, 1);
        g.set(i, Material::default(), 1);
        assert_eq!(components(&g).1.len(), 1);
        assert_eq!(debris(&g, 17).len(), 0);
        g.clear(i);
        assert_eq!(debris(&g, 17).len(), 32);
        let m = mass_of(&g, 0..g.len());
        assert!((m - 32.0 * Material::default().density * 1e-6).abs() < 1e-15);
    }
}
