//! The hexahedral FEM model on one level of the hierarchy: condensed matrices,
//! corotational (all levels) or St Venant-Kirchhoff (fine level) forces,
//! boundary conditions, loads, probes, and the CPU [`Mechanical`] view used by
//! the shared solvers.

use super::coarse::{self, CoarseElement};
use super::hex::{self, UnitStiffness, M3};
use super::topology::{self, Topology};
use crate::error::{Error, Result};
use crate::solve::Mechanical;
use crate::voxel::VoxelGrid;
use std::collections::HashSet;

/// Constitutive law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    /// Linear elasticity in the element's rotated frame (rotation from the polar
    /// decomposition of F at the element centre); every level.
    #[default]
    Corotational,
    /// Green-Lagrange strain, Hooke in (E, S), integrated at the 8 Gauss points;
    /// fine level (`levels = 0`) only, since coarse matrices are condensed linear ones.
    StVenantKirchhoff,
    /// The frames' neo-Hookean on Green-Lagrange strain ([`super::neo`]); fine
    /// level, CPU only.
    NeoHookean,
}

/// A set of voxels or nodes.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Region {
    /// Axis-aligned box (closed), world coordinates.
    Box { min: [f64; 3], max: [f64; 3] },
    /// Voxel indices: the voxels' eight fine nodes, held as [`Region::Nodes`] holds them.
    Voxels(Vec<usize>),
    /// Fine (level-0) lattice nodes `(i, j, k)`, at `origin + (i, j, k) h`, e.g.
    /// a scene box's material nodes (`scene::Region::nodes`). On a coarse level
    /// each holds every node whose shape function is non-zero there: exact when
    /// the fine node is a coarse one, the whole element when it lies inside one
    /// (a clamp there cannot be expressed by trilinear coarse fields alone).
    Nodes(Vec<[usize; 3]>),
}

/// A total force spread evenly over the material voxels whose centres lie in a box.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Load {
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub force: [f64; 3],
}

/// Parameters of the hexahedral model (scene `[model] kind = "hexfem"`).
#[derive(Clone, Debug, PartialEq)]
pub struct HexParams {
    /// Number of coarsenings (0: one element per voxel).
    pub levels: u32,
    pub law: Law,
    /// Gravity (m/s²); default `[0, 0, −9.81]` (z up).
    pub gravity: [f64; 3],
    pub fixed: Vec<Region>,
    pub loads: Vec<Load>,
    /// Forces applied at voxel centres `(voxel index, force N)`, e.g. a scene's
    /// `[[load]]` already split among its voxels by mass.
    pub voxel_forces: Vec<(usize, [f64; 3])>,
    /// Forces applied at fine lattice nodes `(i, j, k)` (see [`Region::Nodes`]),
    /// e.g. a scene's `[[load]]` spread over a face by area.
    pub node_forces: Vec<([usize; 3], [f64; 3])>,
    /// Time step, Rayleigh coefficients and CG settings for [`HexModel::step`].
    pub euler: crate::solve::EulerParams,
    /// Newton settings for [`HexModel::solve_static`].
    pub statics: crate::solve::StaticParams,
    /// Static solves of at most this many free DOFs factor the tangent
    /// ([`super::direct`]; default 60 000); 0 always uses the matrix-free CG Newton.
    pub direct_max_dofs: usize,
    /// Condensation of coarse elements (default: plane hats, the incompatible
    /// modes of [`super::coarse`], which bend; trilinear locks).
    pub coarse: super::coarse::CoarseElement,
}

impl Default for HexParams {
    fn default() -> Self {
        HexParams {
            levels: 0,
            law: Law::Corotational,
            gravity: [0.0, 0.0, -9.81],
            fixed: Vec::new(),
            loads: Vec::new(),
            voxel_forces: Vec::new(),
            node_forces: Vec::new(),
            euler: Default::default(),
            statics: crate::solve::StaticParams {
                max_newton: 60,
                ..Default::default()
            },
            direct_max_dofs: 60_000,
            coarse: Default::default(),
        }
    }
}

/// Condensed matrices of one level: dense 24×24 stiffness per element (rest
/// frame) and lumped corner masses.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct LevelMatrices {
    pub stiffness: Vec<f64>,
    pub mass: Vec<[f64; 8]>,
}

/// Per-voxel material and the reference element.
pub(crate) struct Material {
    pub lambda: Vec<f64>,
    pub mu: Vec<f64>,
    pub density: Vec<f64>,
    pub unit: UnitStiffness,
    pub h: f64,
}

impl Material {
    pub fn new(grid: &VoxelGrid) -> Self {
        let lame = crate::voxel::lame::compute_cpu(grid);
        Material {
            lambda: lame.lambda.iter().map(|&v| v as f64).collect(),
            mu: lame.mu.iter().map(|&v| v as f64).collect(),
            density: grid.density.iter().map(|&v| v as f64).collect(),
            unit: UnitStiffness::new(),
            h: grid.spacing,
        }
    }
    pub fn voxel_stiffness(&self, v: usize, out: &mut [f64]) {
        self.unit.add_voxel(self.h, self.lambda[v], self.mu[v], out);
    }
    pub fn voxel_mass(&self, v: usize) -> f64 {
        self.density[v] * self.h.powi(3)
    }
}

/// Matrices of the last level: level 0's, the incompatible-mode elements
/// condensed from their voxels ([`coarse::element_matrices`]), or the
/// trilinear ones recursively.
pub(crate) fn condense(
    mat: &Material,
    grid: &VoxelGrid,
    levels: &[Topology],
    kind: CoarseElement,
    fixed: &[Region],
) -> LevelMatrices {
    let l0 = &levels[0];
    if levels.len() > 1 && kind != CoarseElement::Trilinear {
        let top = levels.last().unwrap();
        let mut m = LevelMatrices {
            stiffness: vec![0.0; top.elements.len() * 576],
            mass: vec![[0.0; 8]; top.elements.len()],
        };
        let pinned = pinned_nodes(grid, fixed);
        for (e, el) in top.elements.iter().enumerate() {
            let k = &mut m.stiffness[e * 576..(e + 1) * 576];
            let at = coarse::Cell::of(el, top, &pinned);
            coarse::element_matrices(mat, grid, &at, kind, k, &mut m.mass[e]);
        }
        return m;
    }
    if levels.len() == 1 {
        let mut m = LevelMatrices {
            stiffness: vec![0.0; l0.elements.len() * 576],
            mass: Vec::with_capacity(l0.elements.len()),
        };
        for (e, el) in l0.elements.iter().enumerate() {
            let v = el.voxels[0] as usize;
            mat.voxel_stiffness(v, &mut m.stiffness[e * 576..(e + 1) * 576]);
            m.mass.push([mat.voxel_mass(v) / 8.0; 8]);
        }
        return m;
    }
    // Recursive condensation A_{l+1} = Σ H_iᵀ A_l H_i, the fine level on the fly.
    let hs: Vec<[[f64; 8]; 8]> = (0..8)
        .map(|o| hex::interpolation([o & 1, (o >> 1) & 1, (o >> 2) & 1], 2))
        .collect();
    let mut prev: Option<LevelMatrices> = None;
    let mut kv = vec![0.0; 576];
    for l in 1..levels.len() {
        let (fine, top) = (&levels[l - 1], &levels[l]);
        let mut m = LevelMatrices {
            stiffness: vec![0.0; top.elements.len() * 576],
            mass: vec![[0.0; 8]; top.elements.len()],
        };
        for (e, el) in top.elements.iter().enumerate() {
            let out = &mut m.stiffness[e * 576..(e + 1) * 576];
            for &c in &el.children {
                let ch = &fine.elements[c as usize];
                let o = [0, 1, 2].map(|a| ch.cell[a] - 2 * el.cell[a]);
                let h = &hs[o[0] + 2 * o[1] + 4 * o[2]];
                let (kc, mc): (&[f64], [f64; 8]) = match &prev {
                    None => {
                        let v = ch.voxels[0] as usize;
                        kv.iter_mut().for_each(|x| *x = 0.0);
                        mat.voxel_stiffness(v, &mut kv);
                        (&kv, [mat.voxel_mass(v) / 8.0; 8])
                    }
                    Some(p) => (
                        &p.stiffness[c as usize * 576..(c as usize + 1) * 576],
                        p.mass[c as usize],
                    ),
                };
                hex::condense_add(h, kc, out);
                // Lumped mass: row-sum lumping of Hᵀ diag(m) H is Hᵀ m.
                for k in 0..8 {
                    for kk in 0..8 {
                        m.mass[e][kk] += h[k][kk] * mc[k];
                    }
                }
            }
        }
        prev = Some(m);
    }
    prev.unwrap()
}

/// `(H ⊗ I3)` of voxel `v` inside element cell `cell` at `level` (direct fine→coarse).
pub(crate) fn voxel_interpolation(
    grid: &VoxelGrid,
    v: usize,
    cell: [usize; 3],
    level: u32,
    anchor: [usize; 3],
) -> [[f64; 8]; 8] {
    let o = topology::cell_offset(grid, v, cell, level, anchor);
    hex::interpolation(o, 1usize << level)
}

/// The fine lattice nodes (grid lattice coordinates) that the fixed regions
/// name: a box's nodes inside it, a voxel's eight, a node list's own.
pub(crate) fn pinned_nodes(grid: &VoxelGrid, fixed: &[Region]) -> HashSet<[usize; 3]> {
    let mut out = HashSet::new();
    for r in fixed {
        match r {
            Region::Nodes(list) => out.extend(list.iter().copied()),
            Region::Voxels(list) => {
                for &v in list.iter().filter(|&&v| v < grid.len()) {
                    let c = grid.coords(v);
                    for k in 0..8 {
                        let q = hex::corner(k).map(|x| x as usize);
                        out.insert([c[0] + q[0], c[1] + q[1], c[2] + q[2]]);
                    }
                }
            }
            Region::Box { min, max } => {
                let (o, h, tol) = (grid.origin, grid.spacing, 1e-9);
                let lo = [0, 1, 2].map(|a| ((min[a] - o[a]) / h - tol).ceil().max(0.0) as usize);
                let hi = [0, 1, 2]
                    .map(|a| (((max[a] - o[a]) / h + tol).floor()).min(grid.dims[a] as f64) as i64);
                for z in lo[2] as i64..=hi[2] {
                    for y in lo[1] as i64..=hi[1] {
                        for x in lo[0] as i64..=hi[0] {
                            out.insert([x as usize, y as usize, z as usize]);
                        }
                    }
                }
            }
        }
    }
    out
}

/// The fine lattice plane per axis where the first fixed region ends inside
/// the material, else the material's low face. The coarse lattice is anchored
/// there ([`Topology::anchor`]): a fine node held inside a coarse cell holds
/// the whole cell (a trilinear field vanishing on two planes vanishes between
/// them), so a clamp that ends inside a cell held the cell, up to 2^L − 1
/// voxels too far (the three-material bar at level 3 was 58 % off).
fn clamp_plane(grid: &VoxelGrid, fixed: &[Region]) -> [usize; 3] {
    let (mut blo, mut bhi) = ([usize::MAX; 3], [0usize; 3]);
    for v in (0..grid.len()).filter(|&v| grid.is_material(v)) {
        let c = grid.coords(v);
        for a in 0..3 {
            blo[a] = blo[a].min(c[a]);
            bhi[a] = bhi[a].max(c[a] + 1);
        }
    }
    // The fine-node extent of the first region, per axis.
    let extent = |nodes: &mut dyn Iterator<Item = [usize; 3]>| {
        nodes.fold(([usize::MAX; 3], [0usize; 3]), |(lo, hi), n| {
            (
                [0, 1, 2].map(|a| lo[a].min(n[a])),
                [0, 1, 2].map(|a| hi[a].max(n[a])),
            )
        })
    };
    let (lo, hi) = match fixed.first() {
        None => return blo,
        Some(Region::Box { min, max }) => {
            let (o, h) = (grid.origin, grid.spacing);
            let tol = 1e-9;
            let lo = [0, 1, 2].map(|a| (((min[a] - o[a]) / h - tol).ceil().max(0.0)) as usize);
            let hi = [0, 1, 2].map(|a| ((max[a] - o[a]) / h + tol).floor().max(-1.0) as i64);
            if (0..3).any(|a| hi[a] < lo[a] as i64) {
                return blo;
            }
            (lo, hi.map(|x| x as usize))
        }
        Some(Region::Nodes(list)) => extent(&mut list.iter().copied()),
        Some(Region::Voxels(list)) => extent(&mut list.iter().flat_map(|&v| {
            let c = grid.coords(v.min(grid.len() - 1));
            [c, c.map(|x| x + 1)]
        })),
    };
    [0, 1, 2].map(|a| {
        if lo[a] > hi[a] {
            blo[a]
        } else if hi[a] > blo[a] && hi[a] < bhi[a] {
            hi[a]
        } else if lo[a] > blo[a] && lo[a] < bhi[a] {
            lo[a]
        } else {
            blo[a]
        }
    })
}

/// Hexahedral FEM model on the coarsest requested level.
pub struct HexModel {
    pub params: HexParams,
    pub(crate) grid: VoxelGrid,
    pub(crate) material: Material,
    /// Topologies of levels `0..=levels`.
    pub levels: Vec<Topology>,
    /// Matrices of the simulated level (the last of `levels`).
    pub matrices: LevelMatrices,
    /// Element size (m).
    pub size: f64,
    /// Rest position of each node.
    pub rest: Vec<[f64; 3]>,
    /// Element of each voxel (`u32::MAX` for empty voxels).
    pub voxel_element: Vec<u32>,
    pub(crate) mass: Vec<f64>,
    pub(crate) fixed: Vec<bool>,
    pub(crate) fext: Vec<f64>,
    /// Nodal displacement and velocity (3 per node).
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub(crate) rot: Vec<M3>,
    /// Node-to-element-corner lists of the simulated level, for the
    /// deterministic parallel element loops ([`super::gather`]).
    pub(crate) gather: super::gather::NodeGather,
    /// The element matrices stored once per distinct one (the CPU product's).
    pub(crate) shared_k: super::shared_k::SharedStiffness,
    /// Linearisation point of the St Venant-Kirchhoff law.
    pub(crate) lin_u: Vec<f64>,
    /// Largest over smallest shear modulus of the material voxels (set by
    /// `derive`); tightens the dynamic CG tolerance, see [`HexModel::step`].
    pub(crate) contrast: f64,
    pub(crate) gpu: Option<super::gpu::GpuHex>,
    pub(crate) exec: crate::gpu::Exec,
    /// Penalty contact of the next dynamic steps (CPU path; set by the run
    /// loop's detection, see [`crate::solve::contact`]).
    pub contact: Vec<crate::solve::ContactTerm>,
}

impl HexModel {
    /// Builds the hierarchy, condenses the matrices and applies the boundary
    /// conditions; on `Exec::Gpu` also uploads the simulated level.
    pub fn build(exec: &crate::gpu::Exec, grid: &VoxelGrid, params: &HexParams) -> Result<Self> {
        grid.validate()?;
        if grid.material_count() == 0 {
            return Err(Error::Model("hexfem: the voxel map has no material".into()));
        }
        if params.levels > 12 {
            return Err(Error::Model(format!(
                "hexfem: {} levels is too many",
                params.levels
            )));
        }
        if params.law != Law::Corotational && params.levels > 0 {
            return Err(Error::Model(format!(
                "hexfem: {:?} is a fine-level law (levels = 0); coarse levels are corotational",
                params.law
            )));
        }
        if params.law == Law::NeoHookean && matches!(exec, crate::gpu::Exec::Gpu(_)) {
            return Err(Error::Model(
                "hexfem: neo-Hookean runs on the CPU only (backend = \"cpu\")".into(),
            ));
        }
        let material = Material::new(grid);
        let anchor = topology::anchor_for(clamp_plane(grid, &params.fixed), params.levels);
        let levels = topology::hierarchy_anchored(grid, params.levels, anchor);
        let matrices = condense(&material, grid, &levels, params.coarse, &params.fixed);
        let mut m = HexModel {
            params: params.clone(),
            grid: grid.clone(),
            material,
            levels,
            matrices,
            size: grid.spacing * (1u64 << params.levels) as f64,
            rest: Vec::new(),
            voxel_element: Vec::new(),
            mass: Vec::new(),
            fixed: Vec::new(),
            fext: Vec::new(),
            u: Vec::new(),
            v: Vec::new(),
            rot: Vec::new(),
            gather: Default::default(),
            shared_k: Default::default(),
            lin_u: Vec::new(),
            contrast: 1.0,
            gpu: None,
            exec: exec.clone(),
            contact: Vec::new(),
        };
        m.derive()?;
        m.upload()?;
        Ok(m)
    }

    /// Stiffness contrast of the material (largest over smallest shear modulus).
    pub fn stiffness_contrast(&self) -> f64 {
        self.contrast
    }

    /// The simulated level's topology.
    pub fn topology(&self) -> &Topology {
        self.levels.last().unwrap()
    }
    pub fn node_count(&self) -> usize {
        self.topology().node_count
    }
    pub fn element_count(&self) -> usize {
        self.topology().elements.len()
    }
    /// Lumped mass per DOF.
    pub fn mass_per_dof(&self) -> &[f64] {
        &self.mass
    }
    /// Dirichlet mask per DOF.
    pub fn fixed_dofs(&self) -> &[bool] {
        &self.fixed
    }
    /// External force per DOF (gravity and loads, at full load).
    pub fn external_force(&self) -> &[f64] {
        &self.fext
    }

    pub(crate) fn upload(&mut self) -> Result<()> {
        self.gpu = match &self.exec {
            crate::gpu::Exec::Gpu(g) => Some(super::gpu::GpuHex::new(g, self)?),
            crate::gpu::Exec::Cpu => None,
        };
        Ok(())
    }

    /// Everything that follows from topology + matrices + params.
    pub(crate) fn derive(&mut self) -> Result<()> {
        let top = self.levels.last().unwrap();
        let nn = top.node_count;
        self.gather = super::gather::NodeGather::new(top);
        self.shared_k = super::shared_k::SharedStiffness::new(&self.matrices);
        let o = self.lattice_origin();
        self.rest = top
            .node_lattice
            .iter()
            .map(|p| [0, 1, 2].map(|a| o[a] + p[a] as f64 * self.size))
            .collect();
        self.voxel_element = vec![u32::MAX; self.grid.len()];
        for (e, el) in top.elements.iter().enumerate() {
            for &v in &el.voxels {
                self.voxel_element[v as usize] = e as u32;
            }
        }
        self.mass = vec![0.0; 3 * nn];
        for (e, el) in top.elements.iter().enumerate() {
            for k in 0..8 {
                for a in 0..3 {
                    self.mass[3 * el.nodes[k] as usize + a] += self.matrices.mass[e][k];
                }
            }
        }
        let (lo, hi) = top
            .elements
            .iter()
            .flat_map(|el| el.voxels.iter())
            .map(|&v| self.material.mu[v as usize])
            .filter(|&m| m > 0.0)
            .fold((f64::INFINITY, 0.0f64), |(a, b), m| (a.min(m), b.max(m)));
        self.contrast = if lo.is_finite() && hi > 0.0 {
            hi / lo
        } else {
            1.0
        };
        // Dirichlet nodes.
        self.fixed = vec![false; 3 * nn];
        let tol = 1e-9 * self.size;
        let inside = |p: &[f64; 3], lo: &[f64; 3], hi: &[f64; 3]| {
            (0..3).all(|a| p[a] >= lo[a] - tol && p[a] <= hi[a] + tol)
        };
        let mut held = Vec::new();
        for r in &self.params.fixed {
            match r {
                Region::Box { min, max } => {
                    for (n, p) in self.rest.iter().enumerate() {
                        if inside(p, min, max) {
                            self.fixed[3 * n..3 * n + 3]
                                .iter_mut()
                                .for_each(|f| *f = true);
                        }
                    }
                }
                Region::Voxels(list) => {
                    for &v in list {
                        if v >= self.grid.len() {
                            return Err(Error::Model(format!(
                                "hexfem: fixed voxel {v} outside the grid"
                            )));
                        }
                        let c = self.grid.coords(v);
                        for k in 0..8 {
                            let q = hex::corner(k).map(|x| x as usize);
                            let n = [c[0] + q[0], c[1] + q[1], c[2] + q[2]];
                            self.held_by_fine_node(n, &mut held);
                        }
                    }
                }
                Region::Nodes(list) => {
                    for &n in list {
                        if (0..3).any(|a| n[a] > self.grid.dims[a]) {
                            return Err(Error::Model(format!(
                                "hexfem: fixed node {n:?} outside the grid"
                            )));
                        }
                        self.held_by_fine_node(n, &mut held);
                    }
                }
            }
        }
        for m in held {
            self.fixed[3 * m..3 * m + 3]
                .iter_mut()
                .for_each(|f| *f = true);
        }
        // External forces: gravity on the lumped mass, loads at voxel centres.
        self.fext = (0..3 * nn)
            .map(|i| self.mass[i] * self.params.gravity[i % 3])
            .collect();
        for l in &self.params.loads {
            let vox: Vec<usize> = (0..self.grid.len())
                .filter(|&v| {
                    self.voxel_element[v] != u32::MAX
                        && inside(&self.grid.centre(v), &l.min, &l.max)
                })
                .collect();
            if vox.is_empty() {
                return Err(Error::Model(format!(
                    "hexfem: load box {:?}..{:?} holds no material",
                    l.min, l.max
                )));
            }
            let share = l.force.map(|f| f / vox.len() as f64);
            for v in vox {
                let (e, w) = self.locate_in(v, self.grid.centre(v));
                for k in 0..8 {
                    let n = top.elements[e].nodes[k] as usize;
                    for a in 0..3 {
                        self.fext[3 * n + a] += w[k] * share[a];
                    }
                }
            }
        }
        for &(v, f) in &self.params.voxel_forces {
            if v >= self.grid.len() || self.voxel_element[v] == u32::MAX {
                return Err(Error::Model(format!(
                    "hexfem: force at voxel {v}, which holds no material"
                )));
            }
            let (e, w) = self.locate_in(v, self.grid.centre(v));
            for k in 0..8 {
                let n = top.elements[e].nodes[k] as usize;
                for a in 0..3 {
                    self.fext[3 * n + a] += w[k] * f[a];
                }
            }
        }
        let consistent = top.level > 0 && self.params.coarse != CoarseElement::Trilinear;
        let mut by_element: std::collections::BTreeMap<usize, Vec<([usize; 3], [f64; 3])>> =
            Default::default();
        for &(n, f) in &self.params.node_forces {
            let Some((e, w)) = self.fine_node_elements(n).first().copied() else {
                return Err(Error::Model(format!(
                    "hexfem: force at node {n:?}, which touches no material"
                )));
            };
            if consistent {
                by_element
                    .entry(e)
                    .or_default()
                    .push((self.local_node(e, n), f));
                continue;
            }
            for k in 0..8 {
                let m = self.levels.last().unwrap().elements[e].nodes[k] as usize;
                for a in 0..3 {
                    self.fext[3 * m + a] += w[k] * f[a];
                }
            }
        }
        // Coarse elements with condensed DOFs: the consistent load `Pᵀ f`.
        let pinned = pinned_nodes(&self.grid, &self.params.fixed);
        for (e, list) in by_element {
            let top = self.levels.last().unwrap();
            let el = &top.elements[e];
            let at = coarse::Cell::of(el, top, &pinned);
            let nodes: Vec<[usize; 3]> = list.iter().map(|x| x.0).collect();
            let maps =
                coarse::node_map(&self.material, &self.grid, &at, self.params.coarse, &nodes);
            let corners = el.nodes;
            for ((_, f), p) in list.iter().zip(&maps) {
                for c in 0..24 {
                    let m = corners[c / 3] as usize;
                    self.fext[3 * m + c % 3] += (0..3).map(|a| p[a][c] * f[a]).sum::<f64>();
                }
            }
        }
        self.u = vec![0.0; 3 * nn];
        self.v = vec![0.0; 3 * nn];
        self.lin_u = vec![0.0; 3 * nn];
        self.rot = vec![[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]; top.elements.len()];
        Ok(())
    }

    /// The elements around fine lattice node `n` (one per material voxel that
    /// has it as a corner, deduplicated) and the node's trilinear weights in each.
    fn fine_node_elements(&self, n: [usize; 3]) -> Vec<(usize, [f64; 8])> {
        let g = &self.grid;
        let p = [0, 1, 2].map(|a| g.origin[a] + n[a] as f64 * g.spacing);
        let mut out: Vec<(usize, [f64; 8])> = Vec::new();
        for o in 0..8 {
            let c = [n[0] + (o & 1), n[1] + ((o >> 1) & 1), n[2] + ((o >> 2) & 1)];
            if (0..3).any(|a| c[a] == 0 || c[a] > g.dims[a]) {
                continue;
            }
            let v = g.index(c[0] - 1, c[1] - 1, c[2] - 1);
            if self.voxel_element[v] == u32::MAX
                || out.iter().any(|x| x.0 == self.voxel_element[v] as usize)
            {
                continue;
            }
            out.push(self.locate_in(v, p));
        }
        out
    }

    /// Fine lattice node `n` (grid lattice) in element `e`'s local lattice.
    fn local_node(&self, e: usize, n: [usize; 3]) -> [usize; 3] {
        let top = self.topology();
        let c = top.elements[e].cell;
        [0, 1, 2].map(|a| n[a] + top.anchor[a] - (c[a] << top.level))
    }

    /// The node forces that [`Self::derive`] gives element `e` (local lattice, world frame).
    fn element_node_forces(&self, e: usize) -> Vec<([usize; 3], [f64; 3])> {
        self.params
            .node_forces
            .iter()
            .filter(|(n, _)| self.fine_node_elements(*n).first().map(|x| x.0) == Some(e))
            .map(|&(n, f)| (self.local_node(e, n), f))
            .collect()
    }

    /// Holds fine lattice node `n`: seen through the trilinear interpolation of
    /// each element around it, every node whose shape function is non-zero at
    /// `n` (at the fine level, `n` itself; see [`Region::Nodes`]). Holding the
    /// nodes of a voxel this way holds a whole coarse element when the voxel
    /// lies inside it (a trilinear field vanishing on two planes vanishes
    /// between them); holding fewer left the clamp a hinge.
    fn held_by_fine_node(&self, n: [usize; 3], out: &mut Vec<usize>) {
        for (e, w) in self.fine_node_elements(n) {
            for j in 0..8 {
                if w[j] > 1e-12 {
                    out.push(self.topology().elements[e].nodes[j] as usize);
                }
            }
        }
    }

    /// Where lattice node (0, 0, 0) lies: the grid's origin less the anchor
    /// ([`Topology::anchor`]).
    pub fn lattice_origin(&self) -> [f64; 3] {
        let (o, a) = (self.grid.origin, self.topology().anchor);
        [0, 1, 2].map(|i| o[i] - a[i] as f64 * self.grid.spacing)
    }

    /// Element of material voxel `v` and trilinear weights of point `p` in it.
    fn locate_in(&self, v: usize, p: [f64; 3]) -> (usize, [f64; 8]) {
        let e = self.voxel_element[v] as usize;
        let cell = self.topology().elements[e].cell;
        let o = self.lattice_origin();
        let local = [0, 1, 2].map(|a| ((p[a] - o[a]) / self.size - cell[a] as f64).clamp(0.0, 1.0));
        (e, hex::weights(local))
    }

    /// Element and trilinear weights of a point: inside the material voxel that
    /// holds it (the component of that voxel), or of a material voxel touching it
    /// (points on the surface: mesh vertices, voxel corners). `None` off material.
    pub fn locate(&self, p: [f64; 3]) -> Option<(usize, [f64; 8])> {
        self.locate_voxel(p).map(|v| self.locate_in(v, p))
    }

    /// The material voxel [`Self::locate`] places `p` in.
    fn locate_voxel(&self, p: [f64; 3]) -> Option<usize> {
        let g = &self.grid;
        let h = g.spacing;
        let f = [0, 1, 2].map(|a| (p[a] - g.origin[a]) / h);
        let tol = 1e-9;
        let mut best: Option<usize> = None;
        'outer: for dz in [0i64, -1, 1] {
            for dy in [0i64, -1, 1] {
                for dx in [0i64, -1, 1] {
                    let c = [
                        f[0].floor() as i64 + dx,
                        f[1].floor() as i64 + dy,
                        f[2].floor() as i64 + dz,
                    ];
                    if (0..3).any(|a| c[a] < 0 || c[a] >= g.dims[a] as i64) {
                        continue;
                    }
                    if (0..3).any(|a| f[a] < c[a] as f64 - tol || f[a] > (c[a] + 1) as f64 + tol) {
                        continue;
                    }
                    let v = g.index(c[0] as usize, c[1] as usize, c[2] as usize);
                    if self.voxel_element[v] != u32::MAX {
                        best = Some(v);
                        break 'outer;
                    }
                }
            }
        }
        best
    }

    /// [`Self::locate`], else the element of the nearest material voxel among
    /// the 27 around `p` (weights of `p` clamped into it): a smoothed surface's
    /// vertex that bulges just off the material still follows it (it stayed
    /// at rest, and tore the surface, before). `None` farther than a voxel.
    pub fn locate_near(&self, p: [f64; 3]) -> Option<(usize, [f64; 8])> {
        if let Some(x) = self.locate(p) {
            return Some(x);
        }
        self.nearest_voxel(p).map(|v| self.locate_in(v, p))
    }

    /// The material voxel of the 27 around `p` whose centre is nearest.
    fn nearest_voxel(&self, p: [f64; 3]) -> Option<usize> {
        self.grid
            .nearest_voxel(p, |v| self.voxel_element[v] != u32::MAX)
    }

    /// Displacement at a point, `None` off material: trilinear inside its
    /// element, plus on coarse incompatible-mode elements the modes'
    /// displacement recovered from the corners ([`coarse::recover`], in the
    /// element's rotation), so a probe sees the fine field inside a cell.
    pub fn probe(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        Some(self.probe_in(self.locate_voxel(p)?, p))
    }

    /// As [`Self::probe`], also for a point just off the material (within a
    /// voxel, as [`Self::locate_near`]): a picked point on the smoothed surface.
    pub fn probe_near(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        let v = self.locate_voxel(p).or_else(|| self.nearest_voxel(p))?;
        Some(self.probe_in(v, p))
    }

    /// The trilinear corner field at `p` (within a voxel of the material),
    /// without the condensed modes' recovery: what the surfaces show, cheap
    /// enough to sample everywhere (the viewer's stress picture).
    pub fn corner_displacement(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        let (e, w) = self.locate_near(p)?;
        Some(self.corner_field(e, &w))
    }

    /// `Σ_k w_k u(node_k)` over element `e`'s corners.
    fn corner_field(&self, e: usize, w: &[f64; 8]) -> [f64; 3] {
        let el = &self.topology().elements[e];
        let mut d = [0.0; 3];
        for k in 0..8 {
            let n = el.nodes[k] as usize;
            for a in 0..3 {
                d[a] += w[k] * self.u[3 * n + a];
            }
        }
        d
    }

    fn probe_in(&self, v: usize, p: [f64; 3]) -> [f64; 3] {
        let (e, w) = self.locate_in(v, p);
        let el = &self.topology().elements[e];
        let mut d = self.corner_field(e, &w);
        let top = self.topology();
        if top.level > 0 && self.params.coarse != CoarseElement::Trilinear {
            let x = self.local_positions(e, &self.u);
            let r = hex::polar_rotation(&hex::centre_gradient(&x, self.size));
            let wc = self.unrotated_offsets(&x, &r);
            let pinned = pinned_nodes(&self.grid, &self.params.fixed);
            let loads: Vec<([usize; 3], [f64; 3])> = self
                .element_node_forces(e)
                .into_iter()
                .map(|(o, f)| {
                    (
                        o,
                        [0, 1, 2].map(|b| (0..3).map(|a| r[3 * a + b] * f[a]).sum()),
                    )
                })
                .collect();
            let at = coarse::Cell {
                loads: &loads,
                ..coarse::Cell::of(el, top, &pinned)
            };
            let loc = coarse::recover(
                &self.material,
                &self.grid,
                &at,
                self.params.coarse,
                &wc,
                v,
                p,
            );
            for a in 0..3 {
                d[a] += (0..3).map(|b| r[3 * a + b] * loc[b]).sum::<f64>();
            }
        }
        d
    }

    /// Element `e`'s corner positions relative to its corner 0 at rest, plus `u`.
    fn local_positions(&self, e: usize, u: &[f64]) -> [[f64; 3]; 8] {
        let el = &self.topology().elements[e];
        let mut x = [[0.0; 3]; 8];
        for k in 0..8 {
            let c = hex::corner(k);
            let n = el.nodes[k] as usize;
            for a in 0..3 {
                x[k][a] = c[a] * self.size + u[3 * n + a];
            }
        }
        x
    }

    /// Element rotations from the polar decomposition of F at the centre.
    pub(crate) fn update_rotations(&mut self, u: &[f64]) {
        use rayon::prelude::*;
        let mut rot = std::mem::take(&mut self.rot);
        rot.resize(self.element_count(), [0.0; 9]);
        rot.par_iter_mut()
            .with_min_len(64)
            .enumerate()
            .for_each(|(e, r)| {
                let x = self.local_positions(e, u);
                *r = hex::polar_rotation(&hex::centre_gradient(&x, self.size));
            });
        self.rot = rot;
    }

    /// `Rᵀ x − X` per corner: the element's deformed corners brought back by
    /// its rotation, less their rest offsets (what `K` acts on).
    fn unrotated_offsets(&self, x: &[[f64; 3]; 8], r: &M3) -> [f64; 24] {
        let mut w = [0.0; 24];
        for k in 0..8 {
            let c = hex::corner(k);
            for a in 0..3 {
                w[3 * k + a] =
                    r[a] * x[k][0] + r[3 + a] * x[k][1] + r[6 + a] * x[k][2] - c[a] * self.size;
            }
        }
        w
    }

    /// Writes `−R K w` (corotational) for element `e` into its corners' slice
    /// `out` (24 values), where `w` holds the element's corner vectors in its
    /// rotated frame.
    fn corot_apply(&self, e: usize, local: &[f64; 24], out: &mut [f64]) {
        let r = &self.rot[e];
        let k = self.shared_k.element(e);
        // K w as Σ_j (row j) w_j: K is symmetric, so this is each row's dot
        // product with its terms in the same order, but the 24 sums advance
        // side by side on contiguous rows (vectorised), instead of one
        // latency-bound in-order sum per row.
        let mut g = [0.0; 24];
        for (row, &wj) in k.chunks_exact(24).zip(local) {
            for (gi, &kij) in g.iter_mut().zip(row) {
                *gi += kij * wj;
            }
        }
        for i in 0..8 {
            let g = &g[3 * i..3 * i + 3];
            for a in 0..3 {
                out[3 * i + a] = -(r[a * 3] * g[0] + r[a * 3 + 1] * g[1] + r[a * 3 + 2] * g[2]);
            }
        }
    }

    /// Elastic energy at displacement `u`, in f64 on the host; a query (no
    /// rotation cache or GPU state is touched). Corotational: `½ wᵀ K w` with
    /// `w = Rᵀx − X` per element, the potential whose gradient (rotation held)
    /// is the corotational force; St Venant-Kirchhoff: `∫ μ E:E + λ/2 tr(E)²`.
    pub fn elastic_energy(&self, u: &[f64]) -> f64 {
        match self.params.law {
            Law::Corotational => super::gather::sum_elements(self.element_count(), |e| {
                let x = self.local_positions(e, u);
                let r = hex::polar_rotation(&hex::centre_gradient(&x, self.size));
                let w = self.unrotated_offsets(&x, &r);
                let k = &self.matrices.stiffness[e * 576..(e + 1) * 576];
                let kw: f64 = (0..24)
                    .map(|i| w[i] * (0..24).map(|j| k[i * 24 + j] * w[j]).sum::<f64>())
                    .sum();
                0.5 * kw
            }),
            Law::StVenantKirchhoff => super::stvk::energy(self, u),
            Law::NeoHookean => super::neo::energy(self, u),
        }
    }

    /// Total energy of the host state `(u, v)`: kinetic + elastic + potential of
    /// gravity and loads (`−u·f_ext`). A query: on the GPU path call
    /// [`Self::sync`] first so that `u`, `v` are current.
    pub fn energy(&self) -> f64 {
        let m = &self.mass;
        let mut e = self.elastic_energy(&self.u);
        for i in 0..self.u.len() {
            e += 0.5 * m[i] * self.v[i] * self.v[i] - self.u[i] * self.fext[i];
        }
        e
    }

    /// Elastic force at displacement `u` (re-linearises).
    pub(crate) fn elastic_force(&mut self, u: &[f64], f: &mut [f64]) {
        match self.params.law {
            Law::Corotational => {
                self.update_rotations(u);
                let local = super::gather::per_element(self.element_count(), 3, |e, out| {
                    let x = self.local_positions(e, u);
                    let w = self.unrotated_offsets(&x, &self.rot[e]);
                    self.corot_apply(e, &w, out);
                });
                self.gather.add_into(&local, 3, f);
            }
            Law::StVenantKirchhoff => {
                self.lin_u.copy_from_slice(u);
                super::stvk::force(self, u, f);
            }
            Law::NeoHookean => {
                self.lin_u.copy_from_slice(u);
                super::neo::force(self, u, f);
            }
        }
    }

    /// `out += (∂f_elastic/∂u) v`.
    pub(crate) fn elastic_df(&self, v: &[f64], out: &mut [f64]) {
        match self.params.law {
            Law::Corotational => {
                let local = super::gather::per_element(self.element_count(), 3, |e, lo| {
                    let el = &self.topology().elements[e];
                    let r = &self.rot[e];
                    let mut w = [0.0; 24];
                    for k in 0..8 {
                        let n = el.nodes[k] as usize;
                        for a in 0..3 {
                            w[3 * k + a] =
                                r[a] * v[3 * n] + r[3 + a] * v[3 * n + 1] + r[6 + a] * v[3 * n + 2];
                        }
                    }
                    self.corot_apply(e, &w, lo);
                });
                self.gather.add_into(&local, 3, out);
            }
            Law::StVenantKirchhoff => super::stvk::df(self, &self.lin_u, v, out),
            Law::NeoHookean => super::neo::df(self, &self.lin_u, v, out),
        }
    }

    /// Diagonal 3×3 blocks of `R K Rᵀ` (rest-frame blocks for St Venant-Kirchhoff).
    pub(crate) fn diagonal_blocks(&self) -> Vec<f64> {
        let mut b = vec![0.0; 9 * self.node_count()];
        let local = super::gather::per_element(self.element_count(), 9, |e, out| {
            let r = &self.rot[e];
            let k = &self.matrices.stiffness[e * 576..(e + 1) * 576];
            for c in 0..8 {
                let mut kb = [0.0; 9];
                for a in 0..3 {
                    for bb in 0..3 {
                        kb[a * 3 + bb] = k[(3 * c + a) * 24 + 3 * c + bb];
                    }
                }
                let rt = [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]];
                out[9 * c..9 * c + 9].copy_from_slice(&hex::mul(&hex::mul(r, &kb), &rt));
            }
        });
        self.gather.add_into(&local, 9, &mut b);
        b
    }
}

impl Mechanical for HexModel {
    fn dim(&self) -> usize {
        3 * self.node_count()
    }
    fn force(&mut self, u: &[f64], load: f64, f: &mut [f64]) {
        for i in 0..f.len() {
            f[i] = load * self.fext[i];
        }
        self.elastic_force(u, f);
    }
    fn df_du(&self, v: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
        self.elastic_df(v, out);
    }
    fn mass(&self) -> &[f64] {
        &self.mass
    }
    fn fixed(&self) -> &[bool] {
        &self.fixed
    }
    fn stiffness_blocks(&self) -> Option<Vec<f64>> {
        Some(self.diagonal_blocks())
    }
}
