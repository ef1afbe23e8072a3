//! Topology changes (thesis §3.2.2, "Relation avec les voxels"): removing voxels
//! deletes emptied elements, splits cells whose material splits into one element
//! per new component, disconnects nodes whose last material link went away, and
//! updates the condensed matrices directly from the fine level,
//! `A_L −= Σ H_{(L)i}ᵀ A_0 H_{(L)i}` over the voxels an element lost.
//!
//! The simulated level's elements and nodes are updated locally, only in the
//! cells that lost voxels and at their corners ([`super::local`]; the finer
//! levels of `HexModel::levels` are left as built); matrices are only touched
//! for elements whose voxel set changed, and unchanged elements keep theirs. A new element is derived from the old one it
//! came from by subtraction, or condensed afresh from its own voxels when it
//! keeps fewer voxels than it lost (same result, less work). Incompatible-mode
//! coarse elements ([`super::coarse`]) are not additive and are always
//! condensed afresh.

use super::coarse::{self, CoarseElement};
use super::gpu_surface::Attachment;
use super::hex;
use super::local;
use super::model::{voxel_interpolation, HexModel};
use crate::error::{Error, Result};

/// What a removal changed.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RemovalReport {
    pub removed_voxels: usize,
    pub elements_before: usize,
    pub elements_after: usize,
    /// Elements whose matrices were updated (subtraction or fresh condensation).
    pub updated: usize,
    pub nodes_before: usize,
    pub nodes_after: usize,
    /// Per element before, its index after where its voxels did not change
    /// (`u32::MAX` where they did).
    #[serde(skip)]
    pub element_map: Vec<u32>,
}

impl HexModel {
    /// Removes material voxels (indices into the grid; empty ones are ignored).
    /// Displacements and velocities carry over to the surviving nodes.
    pub fn remove_voxels(&mut self, voxels: &[usize]) -> Result<RemovalReport> {
        if let Some(&v) = voxels.iter().find(|&&v| v >= self.grid.len()) {
            return Err(Error::Model(format!("hexfem: voxel {v} outside the grid")));
        }
        self.sync()?;
        let mut gone = Vec::new();
        for &v in voxels {
            if self.grid.is_material(v) {
                self.grid.clear(v);
                gone.push(v);
            }
        }
        let removed = gone.len();
        // Taken, not copied (a copy of every element's voxels per cut): the
        // new level replaces it and `derive` rebuilds the voxel map.
        let empty = super::topology::Topology {
            level: 0,
            elements: Vec::new(),
            node_count: 0,
            node_lattice: Vec::new(),
            anchor: [0; 3],
        };
        let old_top = std::mem::replace(self.levels.last_mut().unwrap(), empty);
        let old_vox_el = std::mem::take(&mut self.voxel_element);
        let old_k = std::mem::take(&mut self.matrices.stiffness);
        let old_m = std::mem::take(&mut self.matrices.mass);
        let (old_u, old_v) = (std::mem::take(&mut self.u), std::mem::take(&mut self.v));
        let mut rep = RemovalReport {
            removed_voxels: removed,
            elements_before: old_top.elements.len(),
            nodes_before: old_top.node_count,
            element_map: vec![u32::MAX; old_top.elements.len()],
            ..Default::default()
        };
        if self.grid.material_count() == 0 {
            return Err(Error::Model("hexfem: removal left no material".into()));
        }
        let (top, _) = local::update(&old_top, &self.grid, &gone);
        let level = self.params.levels;
        let ne = top.elements.len();
        let mut k = vec![0.0; ne * 576];
        let mut mass = vec![[0.0; 8]; ne];
        let mut kv = vec![0.0; 576];
        let anchor = top.anchor;
        let pinned = super::model::pinned_nodes(&self.grid, &self.params.fixed);
        let mut add_voxel = |v: usize,
                             cell: [usize; 3],
                             sign: f64,
                             kout: &mut [f64],
                             mout: &mut [f64; 8],
                             grid: &crate::voxel::VoxelGrid| {
            let h = voxel_interpolation(grid, v, cell, level, anchor);
            kv.iter_mut().for_each(|x| *x = 0.0);
            self.material.voxel_stiffness(v, &mut kv);
            if sign < 0.0 {
                kv.iter_mut().for_each(|x| *x = -*x);
            }
            hex::condense_add(&h, &kv, kout);
            let mv = sign * self.material.voxel_mass(v) / 8.0;
            for c in 0..8 {
                for kk in 0..8 {
                    mout[kk] += h[c][kk] * mv;
                }
            }
        };
        let mut new_u = vec![0.0; 3 * top.node_count];
        let mut new_v = vec![0.0; 3 * top.node_count];
        for (e, el) in top.elements.iter().enumerate() {
            let o = old_vox_el[el.voxels[0] as usize] as usize;
            let old = &old_top.elements[o];
            let ko = &mut k[e * 576..(e + 1) * 576];
            if old.voxels == el.voxels {
                rep.element_map[o] = e as u32;
                ko.copy_from_slice(&old_k[o * 576..(o + 1) * 576]);
                mass[e] = old_m[o];
            } else {
                rep.updated += 1;
                let lost: Vec<u32> = old
                    .voxels
                    .iter()
                    .copied()
                    .filter(|v| el.voxels.binary_search(v).is_err())
                    .collect();
                if self.params.coarse != CoarseElement::Trilinear && level > 0 {
                    // Condensed bubbles are not additive over voxels: afresh.
                    let (mat, g, kind) = (&self.material, &self.grid, self.params.coarse);
                    let at = coarse::Cell::of(el, &top, &pinned);
                    coarse::element_matrices(mat, g, &at, kind, ko, &mut mass[e]);
                } else if lost.len() <= el.voxels.len() {
                    ko.copy_from_slice(&old_k[o * 576..(o + 1) * 576]);
                    mass[e] = old_m[o];
                    for &v in &lost {
                        add_voxel(v as usize, el.cell, -1.0, ko, &mut mass[e], &self.grid);
                    }
                } else {
                    for &v in &el.voxels {
                        add_voxel(v as usize, el.cell, 1.0, ko, &mut mass[e], &self.grid);
                    }
                }
            }
            // State carries over corner by corner (same cell, same corner).
            for c in 0..8 {
                let (nn, on) = (el.nodes[c] as usize, old.nodes[c] as usize);
                for a in 0..3 {
                    new_u[3 * nn + a] = old_u[3 * on + a];
                    new_v[3 * nn + a] = old_v[3 * on + a];
                }
            }
        }
        rep.elements_after = ne;
        rep.nodes_after = top.node_count;
        *self.levels.last_mut().unwrap() = top;
        self.matrices.stiffness = k;
        self.matrices.mass = mass;
        self.derive()?;
        self.u = new_u;
        self.v = new_v;
        self.upload()?;
        if let Some(g) = &self.gpu {
            g.write_state(&self.u, &self.v);
        }
        Ok(rep)
    }
}

/// The attachment a surface vertex keeps after a removal, when it did not move
/// (`same_place`): an attachment is a function of the point and of the
/// elements around it, and the voxel [`HexModel::locate`] picked is still the
/// first material one of its search where its element kept its voxels.
/// `None`: locate the vertex again.
pub fn kept_attachment(
    same_place: bool,
    old: Option<&Attachment>,
    element_map: &[u32],
) -> Option<Attachment> {
    match old? {
        _ if !same_place => None,
        None => Some(None),
        Some((e, w)) => {
            let n = *element_map.get(*e)?;
            (n != u32::MAX).then_some(Some((n as usize, *w)))
        }
    }
}
