//! The simulated level's topology after a removal, updated locally instead of
//! rebuilt from the fine level.
//!
//! An element of level `L` is a 26-connected component of the material voxels
//! of its cell (the hierarchy merges children whose voxels touch inside the
//! parent, so by induction each element is such a component), and its corners
//! are shared with the elements around a lattice point whose voxels touch.
//! A removal therefore changes only the cells that lost voxels (`S`), and only
//! the nodes at their corners (`P`): the classes at any other lattice point
//! involve unchanged elements with unchanged voxels. So:
//! 1. elements of cells outside `S` are kept (with their nodes off `P`);
//! 2. each cell of `S` is re-split into the components of its remaining voxels;
//! 3. at each point of `P`, the slots of the elements around it are merged
//!    where their voxels touch; old nodes at `P` are freed, the new ones take
//!    freed ids first, and the ids are compacted.
//!
//! The result equals `topology::hierarchy(grid, L)`'s last level up to the
//! order of elements and nodes (tests/fem_topology.rs). Children lists of
//! re-split elements are left empty: finer levels are not maintained.

use super::cell_split::split_cell;
use super::topology::{TopoElement, Topology};
use crate::voxel::VoxelGrid;
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};

fn cell_of(grid: &VoxelGrid, v: usize, level: u32, anchor: [usize; 3]) -> [usize; 3] {
    let c = grid.coords(v);
    [0, 1, 2].map(|a| (c[a] + anchor[a]) >> level)
}

/// The level-`old.level` topology of `grid` (the map after the removal of
/// `removed`), from `old`. Returns the new topology and its voxel → element map.
pub fn update(old: &Topology, grid: &VoxelGrid, removed: &[usize]) -> (Topology, Vec<u32>) {
    let level = old.level;
    let changed: BTreeSet<[usize; 3]> = removed
        .iter()
        .map(|&v| cell_of(grid, v, level, old.anchor))
        .collect();
    // 1. Kept elements, then 2. the components of each changed cell.
    let mut elements: Vec<TopoElement> = Vec::new();
    let mut old_in_cell: BTreeMap<[usize; 3], Vec<usize>> = BTreeMap::new();
    for (e, el) in old.elements.iter().enumerate() {
        if changed.contains(&el.cell) {
            old_in_cell.entry(el.cell).or_default().push(e);
        } else {
            elements.push(el.clone());
        }
    }
    let kept = elements.len();
    let mut elem_of = vec![u32::MAX; grid.len()];
    for (e, el) in elements.iter().enumerate() {
        for &v in &el.voxels {
            elem_of[v as usize] = e as u32;
        }
    }
    for cell in old_in_cell.keys() {
        for voxels in split_cell(grid, *cell, level, old.anchor) {
            let id = elements.len() as u32;
            voxels.iter().for_each(|&v| elem_of[v as usize] = id);
            elements.push(TopoElement {
                cell: *cell,
                nodes: [u32::MAX; 8],
                children: Vec::new(),
                voxels,
            });
        }
    }
    // 3. Node classes at the corners of the changed cells.
    let corner = |cell: [usize; 3], k: usize| {
        [
            cell[0] + (k & 1),
            cell[1] + (k >> 1 & 1),
            cell[2] + (k >> 2 & 1),
        ]
    };
    let points: BTreeSet<[usize; 3]> = changed
        .iter()
        .flat_map(|&c| (0..8).map(move |k| corner(c, k)))
        .collect();
    let mut by_cell: HashMap<[usize; 3], Vec<u32>> = HashMap::new();
    for (e, el) in elements.iter().enumerate() {
        by_cell.entry(el.cell).or_default().push(e as u32);
    }
    // Element pairs of neighbouring cells whose voxels touch, per cell pair.
    let mut touching: HashSet<(u32, u32)> = HashSet::new();
    let mut pairs_done: HashSet<[[usize; 3]; 2]> = HashSet::new();
    let mut freed: BTreeSet<u32> = BTreeSet::new();
    for el in &elements[..kept] {
        for k in 0..8 {
            if points.contains(&corner(el.cell, k)) {
                freed.insert(el.nodes[k]);
            }
        }
    }
    for e in &old_in_cell {
        for &o in e.1 {
            for k in 0..8 {
                freed.insert(old.elements[o].nodes[k]);
            }
        }
    }
    let mut node_lattice = old.node_lattice.clone();
    let mut free: Vec<u32> = freed.iter().rev().copied().collect();
    for &p in &points {
        // The (element, corner) slots at p.
        let mut slots: Vec<(u32, usize)> = Vec::new();
        for k in 0..8 {
            let o = [k & 1, k >> 1 & 1, k >> 2 & 1];
            if (0..3).any(|a| p[a] < o[a]) {
                continue;
            }
            let cell = [0, 1, 2].map(|a| p[a] - o[a]);
            for &e in by_cell.get(&cell).map(|v| v.as_slice()).unwrap_or(&[]) {
                slots.push((e, k));
            }
        }
        for i in 0..slots.len() {
            for j in i + 1..slots.len() {
                let mut pair = [slots[i].0, slots[j].0].map(|e| elements[e as usize].cell);
                pair.sort_unstable();
                if pair[0] != pair[1] && pairs_done.insert(pair) {
                    let (lv, an) = (level, old.anchor);
                    super::cell_touch::touching(grid, lv, an, &elem_of, pair, &mut touching);
                }
            }
        }
        let mut class: Vec<usize> = (0..slots.len()).collect();
        fn find(c: &mut [usize], mut a: usize) -> usize {
            while c[a] != a {
                c[a] = c[c[a]];
                a = c[a];
            }
            a
        }
        for i in 0..slots.len() {
            for j in i + 1..slots.len() {
                let (a, b) = (slots[i].0, slots[j].0);
                if touching.contains(&(a.min(b), a.max(b))) {
                    let (a, b) = (find(&mut class, i), find(&mut class, j));
                    class[a.max(b)] = a.min(b);
                }
            }
        }
        let mut ids: HashMap<usize, u32> = HashMap::new();
        for i in 0..slots.len() {
            let r = find(&mut class, i);
            let id = *ids.entry(r).or_insert_with(|| match free.pop() {
                Some(id) => {
                    node_lattice[id as usize] = p;
                    id
                }
                None => {
                    node_lattice.push(p);
                    (node_lattice.len() - 1) as u32
                }
            });
            let (e, k) = slots[i];
            elements[e as usize].nodes[k] = id;
        }
    }
    // Compact: the highest ids move into the holes left by freed nodes.
    let mut holes: BTreeSet<u32> = free.into_iter().collect();
    let mut count = node_lattice.len() as u32;
    let mut remap: HashMap<u32, u32> = HashMap::new();
    loop {
        while count > 0 && holes.remove(&(count - 1)) {
            count -= 1;
        }
        let Some(h) = holes.pop_first() else { break };
        let last = count - 1;
        remap.insert(last, h);
        node_lattice[h as usize] = node_lattice[last as usize];
        count -= 1;
    }
    node_lattice.truncate(count as usize);
    for el in &mut elements {
        for nd in &mut el.nodes {
            if let Some(&m) = remap.get(nd) {
                *nd = m;
            }
        }
    }
    let mut voxel_element = vec![u32::MAX; grid.len()];
    for (e, el) in elements.iter().enumerate() {
        for &v in &el.voxels {
            voxel_element[v as usize] = e as u32;
        }
    }
    (
        Topology {
            level,
            node_count: node_lattice.len(),
            elements,
            node_lattice,
            anchor: old.anchor,
        },
        voxel_element,
    )
}
