//! Composite cells with virtual nodes (Nesme et al. 2009; thesis §3.2.2).
//!
//! Level 0 has one element per material voxel, nodes shared by lattice point.
//! Level `l+1` groups the level-`l` elements by parent cell (cells double in
//! size); within a parent, children whose voxels touch inside that cell form
//! one connected component, and each component becomes one element (several
//! elements may overlap one cell). Two coarse elements in neighbouring cells
//! share their common corners only if some of their voxels touch, i.e. where
//! material connects them across their common boundary; otherwise they get
//! distinct ("virtual") nodes at the same place. Connectivity through material
//! outside the cell (the base of a U joining its prongs) does not merge the
//! prongs' elements, though they may share the nodes where the base meets them.

use crate::voxel::VoxelGrid;
use std::collections::BTreeMap;

/// One element of a level.
#[derive(Clone, Debug, PartialEq)]
pub struct TopoElement {
    /// Cell coordinates at this level (anchored voxel coordinates `>> level`,
    /// see [`Topology::anchor`]).
    pub cell: [usize; 3],
    pub nodes: [u32; 8],
    /// Indices of the level-`l−1` elements condensed into this one (empty at level 0).
    pub children: Vec<u32>,
    /// The fine voxels of this component, sorted.
    pub voxels: Vec<u32>,
}

/// The elements and nodes of one level.
#[derive(Clone, Debug, PartialEq)]
pub struct Topology {
    pub level: u32,
    pub elements: Vec<TopoElement>,
    pub node_count: usize,
    /// Lattice coordinates of each node (in cells of this level).
    pub node_lattice: Vec<[usize; 3]>,
    /// Voxels added before the grid's origin on each axis before cells are
    /// taken: voxel `c` lies in cell `(c + anchor) >> level`, and lattice node
    /// `p` at `origin + (p · 2^level − anchor) h`. It puts coarse node planes
    /// where a clamp ends ([`anchor_for`]). The same at every level.
    pub anchor: [usize; 3],
}

/// The anchor (see [`Topology::anchor`]) that puts a level-`levels` node plane
/// on fine lattice plane `plane[a]` of each axis.
pub fn anchor_for(plane: [usize; 3], levels: u32) -> [usize; 3] {
    let n = 1usize << levels;
    plane.map(|p| (n - p % n) % n)
}

struct Dsu(Vec<u32>);
impl Dsu {
    fn new(n: usize) -> Self {
        Dsu((0..n as u32).collect())
    }
    fn find(&mut self, mut a: u32) -> u32 {
        while self.0[a as usize] != a {
            let p = self.0[self.0[a as usize] as usize];
            self.0[a as usize] = p;
            a = p;
        }
        a
    }
    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.0[hi as usize] = lo;
        }
    }
}

fn corner_off(k: usize) -> [usize; 3] {
    [k & 1, (k >> 1) & 1, (k >> 2) & 1]
}

/// Voxel `v`'s position in its level-`level` cell `cell`, in voxels (0..2^level).
pub(crate) fn cell_offset(
    grid: &VoxelGrid,
    v: usize,
    cell: [usize; 3],
    level: u32,
    anchor: [usize; 3],
) -> [usize; 3] {
    let c = grid.coords(v);
    [0, 1, 2].map(|a| c[a] + anchor[a] - (cell[a] << level))
}

/// Level 0: one element per material voxel.
pub fn fine(grid: &VoxelGrid) -> Topology {
    fine_anchored(grid, [0; 3])
}

/// [`fine`] with cells and lattice shifted by `anchor` voxels.
pub fn fine_anchored(grid: &VoxelGrid, anchor: [usize; 3]) -> Topology {
    let [nx, ny, _] = grid.dims;
    let (lx, ly) = (nx + 1 + anchor[0], ny + 1 + anchor[1]);
    let mut ids: std::collections::HashMap<usize, u32> = Default::default();
    let mut node_lattice = Vec::new();
    let mut elements = Vec::new();
    for i in 0..grid.len() {
        if !grid.is_material(i) {
            continue;
        }
        let c0 = grid.coords(i);
        let c = [0, 1, 2].map(|a| c0[a] + anchor[a]);
        let mut nodes = [0u32; 8];
        for (k, n) in nodes.iter_mut().enumerate() {
            let o = corner_off(k);
            let p = [c[0] + o[0], c[1] + o[1], c[2] + o[2]];
            let key = p[0] + lx * (p[1] + ly * p[2]);
            *n = *ids.entry(key).or_insert_with(|| {
                node_lattice.push(p);
                (node_lattice.len() - 1) as u32
            });
        }
        elements.push(TopoElement {
            cell: c,
            nodes,
            children: Vec::new(),
            voxels: vec![i as u32],
        });
    }
    Topology {
        level: 0,
        node_count: node_lattice.len(),
        elements,
        node_lattice,
        anchor,
    }
}

/// The 26 neighbours of voxel `v` that hold material.
pub(crate) fn neighbours(grid: &VoxelGrid, v: usize, mut f: impl FnMut(usize)) {
    let c = grid.coords(v);
    for dz in -1i64..=1 {
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                if dx == 0 && dy == 0 && dz == 0 {
                    continue;
                }
                let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                if (0..3).any(|a| q[a] < 0 || q[a] >= grid.dims[a] as i64) {
                    continue;
                }
                let w = grid.index(q[0] as usize, q[1] as usize, q[2] as usize);
                if grid.is_material(w) {
                    f(w);
                }
            }
        }
    }
}

/// Level `l+1` from level `l`. Connectivity is that of the material itself:
/// two voxels are connected when they share a fine node (26-neighbours).
/// Children in one parent cell form one element when their voxels connect
/// *inside* that cell; elements of neighbouring cells share their common
/// corners when some of their voxels are neighbours.
pub fn coarsen(prev: &Topology, grid: &VoxelGrid) -> Topology {
    let level = prev.level + 1;
    let mut child_of = vec![u32::MAX; grid.len()];
    for (e, el) in prev.elements.iter().enumerate() {
        for &v in &el.voxels {
            child_of[v as usize] = e as u32;
        }
    }
    // 1. Children by parent cell (ordered: z, y, x).
    let mut parents: BTreeMap<[usize; 3], Vec<u32>> = BTreeMap::new();
    for (e, el) in prev.elements.iter().enumerate() {
        let p = el.cell.map(|c| c >> 1);
        parents
            .entry([p[2], p[1], p[0]])
            .or_default()
            .push(e as u32);
    }
    let anchor = prev.anchor;
    let parent_cell = |v: usize| {
        let c = grid.coords(v);
        [0, 1, 2].map(|a| (c[a] + anchor[a]) >> level)
    };
    // 2. Components within each parent: children whose voxels touch inside it.
    let mut elements: Vec<TopoElement> = Vec::new();
    for (key, kids) in &parents {
        let cell = [key[2], key[1], key[0]];
        let mut dsu = Dsu::new(kids.len());
        let local = |c: u32| kids.iter().position(|&k| k == c).unwrap() as u32;
        for (a, &kid) in kids.iter().enumerate() {
            for &v in &prev.elements[kid as usize].voxels {
                neighbours(grid, v as usize, |w| {
                    let cw = child_of[w];
                    if cw != kid && cw != u32::MAX && parent_cell(w) == cell {
                        dsu.union(a as u32, local(cw));
                    }
                });
            }
        }
        let mut comps: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for a in 0..kids.len() {
            comps.entry(dsu.find(a as u32)).or_default().push(kids[a]);
        }
        for (_, children) in comps {
            let mut voxels: Vec<u32> = children
                .iter()
                .flat_map(|&c| prev.elements[c as usize].voxels.iter().copied())
                .collect();
            voxels.sort_unstable();
            elements.push(TopoElement {
                cell,
                nodes: [0; 8],
                children,
                voxels,
            });
        }
    }
    // 3. Corner slots merged between elements whose voxels are neighbours.
    let mut elem_of = vec![u32::MAX; grid.len()];
    for (e, el) in elements.iter().enumerate() {
        for &v in &el.voxels {
            elem_of[v as usize] = e as u32;
        }
    }
    let mut pairs = std::collections::BTreeSet::new();
    for (e, el) in elements.iter().enumerate() {
        for &v in &el.voxels {
            neighbours(grid, v as usize, |w| {
                let ew = elem_of[w];
                if ew != u32::MAX && ew > e as u32 {
                    pairs.insert((e as u32, ew));
                }
            });
        }
    }
    let mut dsu = Dsu::new(elements.len() * 8);
    let lattice = |e: &TopoElement, k: usize| {
        let o = corner_off(k);
        [e.cell[0] + o[0], e.cell[1] + o[1], e.cell[2] + o[2]]
    };
    for &(a, b) in &pairs {
        let (ea, eb) = (&elements[a as usize], &elements[b as usize]);
        for ka in 0..8 {
            let pa = lattice(ea, ka);
            for kb in 0..8 {
                if lattice(eb, kb) == pa {
                    dsu.union(a * 8 + ka as u32, b * 8 + kb as u32);
                }
            }
        }
    }
    // 4. Compact node ids.
    let mut id = vec![u32::MAX; elements.len() * 8];
    let mut node_lattice = Vec::new();
    for e in 0..elements.len() {
        for k in 0..8 {
            let r = dsu.find((e * 8 + k) as u32) as usize;
            if id[r] == u32::MAX {
                id[r] = node_lattice.len() as u32;
                node_lattice.push(lattice(&elements[e], k));
            }
            elements[e].nodes[k] = id[r];
        }
    }
    Topology {
        level,
        node_count: node_lattice.len(),
        elements,
        node_lattice,
        anchor,
    }
}

/// Levels `0..=levels` of the grid.
pub fn hierarchy(grid: &VoxelGrid, levels: u32) -> Vec<Topology> {
    hierarchy_anchored(grid, levels, [0; 3])
}

/// [`hierarchy`] with the cells shifted by `anchor` voxels.
pub fn hierarchy_anchored(grid: &VoxelGrid, levels: u32, anchor: [usize; 3]) -> Vec<Topology> {
    let mut out = vec![fine_anchored(grid, anchor)];
    for _ in 0..levels {
        let next = coarsen(out.last().unwrap(), grid);
        out.push(next);
    }
    out
}
