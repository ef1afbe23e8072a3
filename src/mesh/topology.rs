//! The surface of a voxel object with the four relation structures of §3.2.3,
//! and local re-meshing after voxels are removed (§3.4, figure 3.5).
//!
//! Structures (all updated locally, in time proportional to what changes):
//! 1. grid index → topology index ([`SurfaceMesh::grid_to_topo`], `u32::MAX` when
//!    the voxel is not material) and 2. topology index → grid index
//!    ([`SurfaceMesh::topo_to_grid`]); removal is a swap-remove;
//! 3. voxel → triangles ([`SurfaceMesh::voxel_triangles`]): the triangles of the
//!    8 cells the voxel is a corner of, from a cell → triangles map;
//! 4. triangle → voxels ([`SurfaceMesh::triangle_voxels`]): the corners of its cell.
//!
//! [`SurfaceMesh::remove_voxels`] runs on the CPU (the patch is small): it updates
//! the field where it changed (with a smoothed field, the blur's footprint),
//! deletes the triangles of every cell with a changed corner, re-runs marching
//! cubes on exactly those cells, reuses the vertices of edges that stay cut (the
//! border of the patch keeps its ids: watertight, no duplicates), deletes the
//! vertices of edges no longer cut, and smooths the patch with its border held.
//! The rest mesh then equals a from-scratch marching cubes of the new field up
//! to vertex and triangle order (positions bit-identical to the CPU twin's).

use super::marching_cubes::{
    cell_case, cell_coords, cell_index, cell_triangles, edge_owner, edge_vertex, inside,
    marching_cubes, McStats,
};
use super::smooth::{taubin, taubin_patch, TaubinParams};
use super::volume::{blur121_at, spread_label_at, McVolume};
use super::TriMesh;
use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::voxel::VoxelGrid;
use std::collections::{HashMap, HashSet};
use std::time::Instant;

/// How the surface is built.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfaceParams {
    /// Contour the [1 2 1]-blurred occupancy instead of the raw one.
    pub smooth_field: bool,
    /// Smooth the visual mesh (Taubin); the rest mesh stays raw.
    pub smooth_visual: bool,
    pub taubin: TaubinParams,
}

impl Default for SurfaceParams {
    fn default() -> Self {
        SurfaceParams {
            smooth_field: false,
            smooth_visual: true,
            taubin: TaubinParams::default(),
        }
    }
}

/// What one local update did.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct RemeshStats {
    pub removed_voxels: usize,
    pub affected_cells: usize,
    pub removed_triangles: usize,
    pub added_triangles: usize,
    pub removed_vertices: usize,
    pub added_vertices: usize,
    pub ms: f64,
}

/// A marching-cubes surface with its voxel ↔ triangle maps.
#[derive(Clone, Debug)]
pub struct SurfaceMesh {
    pub params: SurfaceParams,
    /// The field currently contoured.
    pub volume: McVolume,
    /// Raw occupancy and labels (the field's source when it is blurred).
    mask: Vec<f32>,
    raw_labels: Vec<u32>,
    /// The raw marching-cubes mesh: collision mesh, and the rest positions the
    /// physics attach to.
    pub rest: TriMesh,
    /// Smoothed positions of the visual mesh (same vertices and triangles).
    pub visual: Vec<[f32; 3]>,
    /// Global lattice edge id of each vertex.
    pub vertex_edge: Vec<u32>,
    /// Cell of each triangle.
    pub triangle_cell: Vec<u32>,
    edge_vertex: HashMap<u32, u32>,
    cell_tris: HashMap<u32, Vec<u32>>,
    pub grid_to_topo: Vec<u32>,
    pub topo_to_grid: Vec<u32>,
    /// Diagnostics of the initial marching cubes.
    pub build_stats: McStats,
}

impl SurfaceMesh {
    /// Marching cubes (and Taubin smoothing) on `exec`, maps on the CPU.
    pub fn build(exec: &Exec, grid: &VoxelGrid, params: SurfaceParams) -> Result<Self> {
        params.taubin.validate()?;
        let volume = McVolume::occupancy(grid, params.smooth_field)?;
        let mc = marching_cubes(exec, &volume)?;
        let visual = if params.smooth_visual {
            taubin(exec, &mc.mesh, None, &params.taubin)?
        } else {
            mc.mesh.positions.clone()
        };
        let mut cell_tris: HashMap<u32, Vec<u32>> = HashMap::new();
        for (t, &c) in mc.triangle_cell.iter().enumerate() {
            cell_tris.entry(c).or_default().push(t as u32);
        }
        let edge_vertex = mc
            .vertex_edge
            .iter()
            .enumerate()
            .map(|(v, &e)| (e, v as u32))
            .collect();
        let mut grid_to_topo = vec![u32::MAX; grid.len()];
        let mut topo_to_grid = Vec::new();
        for i in 0..grid.len() {
            if grid.is_material(i) {
                grid_to_topo[i] = topo_to_grid.len() as u32;
                topo_to_grid.push(i as u32);
            }
        }
        Ok(SurfaceMesh {
            params,
            mask: grid
                .density
                .iter()
                .map(|&d| if d > 0.0 { 1.0 } else { 0.0 })
                .collect(),
            raw_labels: grid.label.clone(),
            volume,
            rest: mc.mesh,
            visual,
            vertex_edge: mc.vertex_edge,
            triangle_cell: mc.triangle_cell,
            edge_vertex,
            cell_tris,
            grid_to_topo,
            topo_to_grid,
            build_stats: mc.stats,
        })
    }

    /// The visual mesh (smoothed positions, rest topology and labels).
    pub fn visual_mesh(&self) -> TriMesh {
        TriMesh {
            positions: self.visual.clone(),
            triangles: self.rest.triangles.clone(),
            labels: self.rest.labels.clone(),
        }
    }

    fn cells_of_voxel(&self, v: usize) -> impl Iterator<Item = u32> + '_ {
        let d = self.volume.dims;
        let x = [v % d[0], (v / d[0]) % d[1], v / (d[0] * d[1])];
        let cd = self.volume.cell_dims();
        (0..8).map(move |k| {
            let c = [0, 1, 2].map(|a| x[a] + (k >> a & 1));
            cell_index(cd, c) as u32
        })
    }

    /// Triangles whose cube has voxel `v` as a corner (structure 3).
    pub fn voxel_triangles(&self, v: usize) -> Vec<u32> {
        if v >= self.mask.len() {
            return Vec::new();
        }
        self.cells_of_voxel(v)
            .filter_map(|c| self.cell_tris.get(&c))
            .flatten()
            .copied()
            .collect()
    }

    /// Material voxels defining triangle `t`'s cube (structure 4).
    pub fn triangle_voxels(&self, t: usize) -> Vec<usize> {
        let Some(&c) = self.triangle_cell.get(t) else {
            return Vec::new();
        };
        let c = cell_coords(self.volume.cell_dims(), c as usize);
        (0..8)
            .filter_map(|k| {
                let p = [0, 1, 2].map(|a| c[a] + (k >> a & 1));
                self.volume.voxel_of(p)
            })
            .filter(|&i| self.mask[i] > 0.0)
            .collect()
    }

    /// The (up to 4) cells around global edge `g`.
    fn edge_cells(&self, g: u32) -> impl Iterator<Item = u32> + '_ {
        let cd = self.volume.cell_dims();
        let (owner, axis) = ((g / 3) as usize, (g % 3) as usize);
        let o = cell_coords(cd, owner);
        let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
        (0..4).filter_map(move |k| {
            let (u, v) = (k & 1, k >> 1);
            if o[b] < u || o[c] < v {
                return None;
            }
            let mut q = o;
            q[b] -= u;
            q[c] -= v;
            Some(cell_index(cd, q) as u32)
        })
    }

    fn edge_is_cut(&self, g: u32) -> bool {
        let cd = self.volume.cell_dims();
        let o = cell_coords(cd, (g / 3) as usize);
        let mut q = o;
        q[(g % 3) as usize] += 1;
        inside(&self.volume, o) != inside(&self.volume, q)
    }

    /// Removes `voxels` (grid indices; non-material ones are ignored) and
    /// re-meshes locally. See the module docs.
    pub fn remove_voxels(&mut self, voxels: &[usize]) -> Result<RemeshStats> {
        let t0 = Instant::now();
        let n = self.mask.len();
        if let Some(&v) = voxels.iter().find(|&&v| v >= n) {
            return Err(Error::Volume(format!(
                "remove_voxels: voxel {v} outside the grid of {n}"
            )));
        }
        let mut st = RemeshStats::default();
        let mut removed = Vec::new();
        for &v in voxels {
            let t = self.grid_to_topo[v];
            if t == u32::MAX {
                continue;
            }
            // Topology maps: swap-remove.
            let last = *self.topo_to_grid.last().expect("non-empty");
            self.topo_to_grid.swap_remove(t as usize);
            if last as usize != v {
                self.grid_to_topo[last as usize] = t;
            }
            self.grid_to_topo[v] = u32::MAX;
            self.mask[v] = 0.0;
            self.raw_labels[v] = 0;
            removed.push(v);
        }
        st.removed_voxels = removed.len();
        if removed.is_empty() {
            return Ok(st);
        }
        // 1. Field update where it changes.
        let d = self.volume.dims;
        let mut cand: Vec<usize> = if self.params.smooth_field {
            let mut s = HashSet::new();
            for &v in &removed {
                let x = [v % d[0], (v / d[0]) % d[1], v / (d[0] * d[1])];
                for k in 0..27usize {
                    let o = [k % 3, (k / 3) % 3, k / 9];
                    let q: Option<Vec<usize>> = (0..3)
                        .map(|a| (x[a] + o[a]).checked_sub(1).filter(|&c| c < d[a]))
                        .collect();
                    if let Some(q) = q {
                        s.insert(q[0] + d[0] * (q[1] + d[1] * q[2]));
                    }
                }
            }
            s.into_iter().collect()
        } else {
            removed.clone()
        };
        cand.sort_unstable();
        let mut changed = Vec::new();
        for &i in &cand {
            let (val, lab) = if self.params.smooth_field {
                (
                    blur121_at(d, &self.mask, i),
                    spread_label_at(d, &self.mask, &self.raw_labels, i),
                )
            } else {
                (self.mask[i], self.raw_labels[i])
            };
            if val != self.volume.values[i] || lab != self.volume.labels[i] {
                self.volume.values[i] = val;
                self.volume.labels[i] = lab;
                changed.push(i);
            }
        }
        // 2. Affected cells.
        let mut cells: Vec<u32> = changed
            .iter()
            .flat_map(|&v| self.cells_of_voxel(v))
            .collect();
        cells.sort_unstable();
        cells.dedup();
        st.affected_cells = cells.len();
        let affected: HashSet<u32> = cells.iter().copied().collect();
        // 3. Delete their triangles (descending swap-remove, fixing moved ones).
        let mut old_tris: Vec<u32> = Vec::new();
        for c in &cells {
            if let Some(l) = self.cell_tris.remove(c) {
                old_tris.extend(l);
            }
        }
        old_tris.sort_unstable_by(|a, b| b.cmp(a));
        let mut touched: HashSet<u32> = HashSet::new();
        for &t in &old_tris {
            for &v in &self.rest.triangles[t as usize] {
                touched.insert(v);
            }
            let last = (self.rest.triangles.len() - 1) as u32;
            self.rest.triangles.swap_remove(t as usize);
            self.triangle_cell.swap_remove(t as usize);
            if last != t {
                let c = self.triangle_cell[t as usize];
                if let Some(l) = self.cell_tris.get_mut(&c) {
                    if let Some(x) = l.iter_mut().find(|x| **x == last) {
                        *x = t;
                    }
                }
            }
        }
        st.removed_triangles = old_tris.len();
        // 4. Re-run marching cubes on the affected cells, reusing edge vertices.
        let cd = self.volume.cell_dims();
        let first_new = self.rest.triangles.len();
        let mut fresh: HashSet<u32> = HashSet::new();
        for &ci in &cells {
            let c = cell_coords(cd, ci as usize);
            let case = cell_case(&self.volume, c);
            let mut list = Vec::new();
            for tri in cell_triangles(case) {
                let ids = tri.map(|e| {
                    let (off, a) = edge_owner(e);
                    let o = [c[0] + off[0], c[1] + off[1], c[2] + off[2]];
                    let g = (cell_index(cd, o) * 3 + a) as u32;
                    let (p, l) = edge_vertex(&self.volume, o, a);
                    match self.edge_vertex.get(&g) {
                        Some(&v) => {
                            self.rest.positions[v as usize] = p;
                            self.rest.labels[v as usize] = l;
                            v
                        }
                        None => {
                            let v = self.rest.positions.len() as u32;
                            self.rest.positions.push(p);
                            self.rest.labels.push(l);
                            self.visual.push(p);
                            self.vertex_edge.push(g);
                            self.edge_vertex.insert(g, v);
                            fresh.insert(v);
                            v
                        }
                    }
                });
                list.push(self.rest.triangles.len() as u32);
                self.rest.triangles.push(ids);
                self.triangle_cell.push(ci);
            }
            if !list.is_empty() {
                self.cell_tris.insert(ci, list);
            }
        }
        st.added_triangles = self.rest.triangles.len() - first_new;
        st.added_vertices = fresh.len();
        // 5. Delete vertices of edges no longer cut (descending swap-remove).
        let mut dead: Vec<u32> = touched
            .iter()
            .copied()
            .filter(|&v| !self.edge_is_cut(self.vertex_edge[v as usize]))
            .collect();
        dead.sort_unstable_by(|a, b| b.cmp(a));
        for &v in &dead {
            let last = (self.rest.positions.len() - 1) as u32;
            self.edge_vertex.remove(&self.vertex_edge[v as usize]);
            self.rest.positions.swap_remove(v as usize);
            self.rest.labels.swap_remove(v as usize);
            self.visual.swap_remove(v as usize);
            self.vertex_edge.swap_remove(v as usize);
            if last != v {
                let g = self.vertex_edge[v as usize];
                self.edge_vertex.insert(g, v);
                let cellz: Vec<u32> = self.edge_cells(g).collect();
                for c in cellz {
                    if let Some(l) = self.cell_tris.get(&c) {
                        for &t in l {
                            for x in self.rest.triangles[t as usize].iter_mut() {
                                if *x == last {
                                    *x = v;
                                }
                            }
                        }
                    }
                }
                if fresh.remove(&last) {
                    fresh.insert(v);
                }
            }
        }
        st.removed_vertices = dead.len();
        // 6. Smooth the patch, border held: a vertex is free when every cell
        // around its edge was re-meshed.
        let patch: Vec<[u32; 3]> = self.rest.triangles[first_new..].to_vec();
        let free: HashSet<u32> = patch
            .iter()
            .flatten()
            .copied()
            .filter(|&v| {
                self.edge_cells(self.vertex_edge[v as usize])
                    .all(|c| affected.contains(&c))
            })
            .collect();
        for &v in &free {
            self.visual[v as usize] = self.rest.positions[v as usize];
        }
        if self.params.smooth_visual {
            taubin_patch(
                &mut self.visual,
                &patch,
                |v| !free.contains(&v),
                &self.params.taubin,
            );
        }
        st.ms = t0.elapsed().as_secs_f64() * 1e3;
        Ok(st)
    }
}
