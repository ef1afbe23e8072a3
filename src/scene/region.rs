//! Regions of space or of the segmentation, shared by `[[fixed]]`, `[[load]]`,
//! `[[pin]]` and `[[material.region]]`. In a scene a region is written as exactly
//! one of `box = [[min], [max]]`, `sphere = { center = [..], radius = r }` or
//! `label = N` (the voxels carrying label N).
//!
//! What a region selects depends on its use. `[[material.region]]` and `[[pin]]`
//! take the voxels whose centre lies inside ([`Region::voxels`]). `[[fixed]]` and
//! `[[load]]` take what FEM users expect (SOFA's BoxROI): for hexfem the lattice
//! nodes of material inside the region ([`Region::nodes`]), so a thin box around
//! the face `x = 0` holds that face and nothing more; for frames, the voxels
//! whose extent meets the region ([`Region::voxels_meeting`]; touching along a
//! face does not count). A voxel-centre box around the first layer,
//! `[[-h/2, ..], [h, ..]]`, therefore holds the nodes on both faces of that
//! layer (hexfem) and that layer's voxels (frames).

use super::de;
use crate::voxel::VoxelGrid;
use serde::Deserialize;

/// A set of voxels: by position (box, sphere) or by label.
///
/// ```
/// use voxframe::scene::Region;
/// let b = Region::Box { min: [0.0; 3], max: [1.0; 3] };
/// assert!(b.contains([0.5, 0.5, 1.0], 0));
/// assert!(!b.contains([0.5, 0.5, 1.01], 0));
/// assert!(Region::Label(3).contains([9.0; 3], 3));
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(try_from = "RegionFields")]
pub enum Region {
    /// Closed axis-aligned box, min < max on every axis.
    Box { min: [f64; 3], max: [f64; 3] },
    /// Closed ball, radius > 0.
    Sphere { center: [f64; 3], radius: f64 },
    /// Every voxel whose label equals this one (>= 1).
    Label(u32),
}

impl Region {
    /// Whether a voxel with centre `p` and label `label` belongs to the region.
    pub fn contains(&self, p: [f64; 3], label: u32) -> bool {
        match self {
            Region::Box { min, max } => (0..3).all(|a| p[a] >= min[a] && p[a] <= max[a]),
            Region::Sphere { center, radius } => {
                let d2: f64 = (0..3).map(|a| (p[a] - center[a]).powi(2)).sum();
                d2 <= radius * radius
            }
            Region::Label(l) => label == *l,
        }
    }

    /// Indices of the grid's material voxels whose centre is in the region.
    pub fn voxels(&self, grid: &VoxelGrid) -> Vec<usize> {
        (0..grid.len())
            .filter(|&i| grid.is_material(i) && self.contains(grid.centre(i), grid.label[i]))
            .collect()
    }

    /// Material voxels whose extent meets the region by more than a face
    /// contact (within 1e-6 of a voxel); label regions: the voxels labelled so.
    pub fn voxels_meeting(&self, grid: &VoxelGrid) -> Vec<usize> {
        (0..grid.len())
            .filter(|&i| grid.is_material(i) && self.meets(grid, i))
            .collect()
    }

    /// Whether material voxel `i` meets the region (see [`Self::voxels_meeting`]).
    fn meets(&self, grid: &VoxelGrid, i: usize) -> bool {
        let h = grid.spacing;
        let e = 1e-6 * h;
        let c = grid.centre(i);
        let lo = c.map(|x| x - 0.5 * h + e);
        let hi = c.map(|x| x + 0.5 * h - e);
        match self {
            Region::Box { min, max } => (0..3).all(|a| lo[a] <= max[a] && hi[a] >= min[a]),
            Region::Sphere { center, radius } => {
                let d2: f64 = (0..3)
                    .map(|a| (center[a].clamp(lo[a], hi[a]) - center[a]).powi(2))
                    .sum();
                d2 <= radius * radius
            }
            Region::Label(l) => grid.label[i] == *l,
        }
    }

    /// Lattice nodes `(i, j, k)` (position `origin + (i, j, k) h`) of the
    /// material in the region, each with its share of the region's lumped
    /// volume: the number of material voxels around it that meet the region
    /// (or, when the region only touches the material along a face, of all
    /// material voxels around it), over 8. Box and sphere: nodes inside
    /// (closed, within 1e-9 of a voxel); label: the nodes of the voxels
    /// labelled so.
    pub fn nodes(&self, grid: &VoxelGrid) -> Vec<([usize; 3], f64)> {
        let [nx, ny, nz] = grid.dims;
        let h = grid.spacing;
        let tol = 1e-9 * h;
        let mut out = Vec::new();
        let mut touching = Vec::new();
        for k in 0..=nz {
            for j in 0..=ny {
                for i in 0..=nx {
                    let (mut all, mut meet) = (0usize, 0usize);
                    for o in 0..8 {
                        let c = [i + (o & 1), j + ((o >> 1) & 1), k + ((o >> 2) & 1)];
                        if (0..3).any(|a| c[a] == 0 || c[a] > grid.dims[a]) {
                            continue;
                        }
                        let v = grid.index(c[0] - 1, c[1] - 1, c[2] - 1);
                        if grid.is_material(v) {
                            all += 1;
                            meet += self.meets(grid, v) as usize;
                        }
                    }
                    if all == 0 {
                        continue;
                    }
                    let p = [0, 1, 2].map(|a| grid.origin[a] + [i, j, k][a] as f64 * h);
                    let inside = match self {
                        Region::Box { min, max } => {
                            (0..3).all(|a| p[a] >= min[a] - tol && p[a] <= max[a] + tol)
                        }
                        Region::Sphere { center, radius } => {
                            let d2: f64 = (0..3).map(|a| (p[a] - center[a]).powi(2)).sum();
                            d2.sqrt() <= radius + tol
                        }
                        Region::Label(_) => meet > 0,
                    };
                    if inside {
                        out.push(([i, j, k], meet as f64 / 8.0));
                        touching.push(all as f64 / 8.0);
                    }
                }
            }
        }
        if out.iter().all(|n| n.1 == 0.0) {
            for (n, w) in out.iter_mut().zip(touching) {
                n.1 = w;
            }
        }
        out
    }
}

impl Load {
    /// The load as per-voxel forces `(voxel, force)` (frames): the total force
    /// shared among the material voxels meeting the region
    /// ([`Region::voxels_meeting`]) in proportion to their mass (density), so a
    /// uniform region gets equal shares and the shares sum to `force`.
    /// Refuses a region without material.
    pub fn voxel_forces(&self, grid: &VoxelGrid) -> Result<Vec<(usize, [f64; 3])>, String> {
        let ids = self.region.voxels_meeting(grid);
        let total: f64 = ids.iter().map(|&i| grid.density[i] as f64).sum();
        if ids.is_empty() || total <= 0.0 {
            return Err(format!(
                "the load's region {:?} holds no material voxel",
                self.region
            ));
        }
        Ok(ids
            .into_iter()
            .map(|i| {
                let w = grid.density[i] as f64 / total;
                (i, self.force.map(|f| f * w))
            })
            .collect())
    }
}

impl Load {
    /// The load as nodal forces `(lattice node, force)` (hexfem): the total force
    /// shared among the material nodes in the region ([`Region::nodes`]) by
    /// lumped volume. On a flat face that is by tributary area (corner 1/4,
    /// edge 1/2, interior 1), so an end-face box applies a uniform traction; a
    /// box around the last voxel layer shares it like a body force on that
    /// layer (half on each of its two node planes).
    /// The shares sum to `force`. Refuses a region without material nodes.
    pub fn node_forces(&self, grid: &VoxelGrid) -> Result<Vec<([usize; 3], [f64; 3])>, String> {
        let nodes = self.region.nodes(grid);
        let total: f64 = nodes.iter().map(|n| n.1).sum();
        if nodes.is_empty() || total <= 0.0 {
            return Err(format!(
                "the load's region {:?} holds no material node",
                self.region
            ));
        }
        Ok(nodes
            .into_iter()
            .map(|(n, w)| (n, self.force.map(|f| f * w / total)))
            .collect())
    }
}

/// The sphere form of a region.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    #[serde(deserialize_with = "de::finite3")]
    pub center: [f64; 3],
    #[serde(deserialize_with = "de::positive")]
    pub radius: f64,
}

fn pick(
    bx: Option<[[f64; 3]; 2]>,
    sphere: Option<SphereSpec>,
    label: Option<u32>,
) -> Result<Region, String> {
    match (bx, sphere, label) {
        (Some([min, max]), None, None) => Ok(Region::Box { min, max }),
        (None, Some(s), None) => Ok(Region::Sphere {
            center: s.center,
            radius: s.radius,
        }),
        (None, None, Some(l)) => Ok(Region::Label(l)),
        (None, None, None) => Err("needs a region: one of box, sphere or label".into()),
        _ => Err("give only one of box, sphere or label".into()),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RegionFields {
    #[serde(rename = "box", default, deserialize_with = "de::opt_aabb")]
    bx: Option<[[f64; 3]; 2]>,
    #[serde(default)]
    sphere: Option<SphereSpec>,
    #[serde(default, deserialize_with = "de::opt_label")]
    label: Option<u32>,
}

impl TryFrom<RegionFields> for Region {
    type Error = String;
    fn try_from(r: RegionFields) -> Result<Self, String> {
        pick(r.bx, r.sphere, r.label)
    }
}

/// `[[load]]`: a total force spread over the material inside a region.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(try_from = "LoadFields")]
pub struct Load {
    pub region: Region,
    /// Total force (N), shared among the region's material voxels by mass.
    pub force: [f64; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LoadFields {
    #[serde(rename = "box", default, deserialize_with = "de::opt_aabb")]
    bx: Option<[[f64; 3]; 2]>,
    #[serde(default)]
    sphere: Option<SphereSpec>,
    #[serde(default, deserialize_with = "de::opt_label")]
    label: Option<u32>,
    #[serde(deserialize_with = "de::finite3")]
    force: [f64; 3],
}

impl TryFrom<LoadFields> for Load {
    type Error = String;
    fn try_from(r: LoadFields) -> Result<Self, String> {
        Ok(Load {
            region: pick(r.bx, r.sphere, r.label)?,
            force: r.force,
        })
    }
}

/// `[[pin]]`: the region's weights are pinned to one user frame (`[[frame]]` index),
/// so the region moves rigidly with it.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(try_from = "PinFields")]
pub struct Pin {
    pub region: Region,
    /// Index into `Scene::frames`.
    pub frame: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PinFields {
    #[serde(rename = "box", default, deserialize_with = "de::opt_aabb")]
    bx: Option<[[f64; 3]; 2]>,
    #[serde(default)]
    sphere: Option<SphereSpec>,
    #[serde(default, deserialize_with = "de::opt_label")]
    label: Option<u32>,
    frame: usize,
}

impl TryFrom<PinFields> for Pin {
    type Error = String;
    fn try_from(r: PinFields) -> Result<Self, String> {
        Ok(Pin {
            region: pick(r.bx, r.sphere, r.label)?,
            frame: r.frame,
        })
    }
}

/// `[[material.region]]`: changes the material voxels inside a region, in file order.
///
/// With `box` or `sphere`, `label = N` *assigns* label N (and N's `[[material.label]]`
/// material, if any, before the overrides); without them, `label = N` *selects* the
/// voxels currently labelled N.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(try_from = "MaterialRegionFields")]
pub struct MaterialRegion {
    pub region: Region,
    pub young: Option<f64>,
    pub poisson: Option<f64>,
    pub density: Option<f64>,
    /// Carve the region out (voxels become empty).
    pub empty: bool,
    /// Label assigned to the region's voxels.
    pub assign_label: Option<u32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialRegionFields {
    #[serde(rename = "box", default, deserialize_with = "de::opt_aabb")]
    bx: Option<[[f64; 3]; 2]>,
    #[serde(default)]
    sphere: Option<SphereSpec>,
    #[serde(default, deserialize_with = "de::opt_label")]
    label: Option<u32>,
    #[serde(default, deserialize_with = "de::opt_young")]
    young: Option<f64>,
    #[serde(default, deserialize_with = "de::opt_poisson")]
    poisson: Option<f64>,
    #[serde(default, deserialize_with = "de::opt_density")]
    density: Option<f64>,
    #[serde(default)]
    empty: bool,
}

impl TryFrom<MaterialRegionFields> for MaterialRegion {
    type Error = String;
    fn try_from(r: MaterialRegionFields) -> Result<Self, String> {
        let positional = r.bx.is_some() || r.sphere.is_some();
        let (region, assign_label) = if positional {
            (pick(r.bx, r.sphere, None)?, r.label)
        } else {
            (pick(None, None, r.label)?, None)
        };
        let overrides = r.young.is_some() || r.poisson.is_some() || r.density.is_some();
        if r.empty && (overrides || assign_label.is_some()) {
            return Err(
                "empty = true carves the region out; it takes no young, poisson, density or label"
                    .into(),
            );
        }
        if !r.empty && !overrides && assign_label.is_none() {
            return Err(
                "region changes nothing: give young, poisson, density, label or empty = true"
                    .into(),
            );
        }
        Ok(MaterialRegion {
            region,
            young: r.young,
            poisson: r.poisson,
            density: r.density,
            empty: r.empty,
            assign_label,
        })
    }
}
