//! Cutting (thesis §3.3–3.4): tools that push through contact and, for
//! blades, remove the material their cutting volume covers once the contact
//! pressure passes a threshold; then every model follows the new voxel map.
//!
//! - [`removal`]: the removal rule (a flood from the touched voxels through
//!   those whose deformed centre lies inside the blade), connected components,
//!   debris and mass.
//! - [`debris`]: the debris search from the cut's neighbourhood.
//! - [`CutLog`]: the bookkeeping written to report.json's `cut` object.
//!
//! The models' updates live with the models: `HexModel::remove_voxels`
//! (fem/cutting.rs), `SurfaceMesh::remove_voxels` (mesh/topology.rs), and the
//! run loop's [`crate::app::sim::Simulation::remove_voxels`] that also
//! re-attaches the surface.

pub mod debris;
pub mod removal;
pub mod select;
pub mod tool;

use crate::voxel::VoxelGrid;

/// Parameters of the removal rule shared by every blade.
#[derive(Clone, Debug, PartialEq)]
pub struct CutParams {
    /// Components with fewer voxels than this after a cut are dropped as debris
    /// (too small to carry a frame) and counted as removed mass.
    pub min_component_voxels: usize,
}

impl Default for CutParams {
    fn default() -> Self {
        CutParams {
            min_component_voxels: 8,
        }
    }
}

/// One cut event: the step it happened after and the voxels it took.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct CutEvent {
    pub step: usize,
    /// Voxels the blades removed.
    pub removed: usize,
    /// Voxels dropped as debris (components under `min_component_voxels`).
    pub debris: usize,
}

/// Mass and voxel bookkeeping of a run's cuts (report.json `cut`).
///
/// `mass_initial = mass_final + mass_removed` holds to rounding: each removed
/// voxel's `ρ h³` is added to `mass_removed` exactly once, before it is cleared.
///
/// ```
/// use voxframe::cut::CutLog;
/// use voxframe::voxel::{Material, VoxelGrid};
/// let mut g = VoxelGrid::empty([4, 1, 1], 0.01, [0.0; 3]);
/// for i in 0..4 { g.set(i, Material::default(), 1); }
/// let mut log = CutLog::new(&g);
/// log.apply(&mut g, 3, &[1], &[0]);
/// assert_eq!(log.removed_voxels, 2);
/// log.finish(&g);
/// assert!((log.mass_initial - log.mass_final - log.mass_removed).abs() < 1e-12 * log.mass_initial);
/// ```
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct CutLog {
    /// Voxels removed in all, blades and debris.
    pub removed_voxels: usize,
    pub events: Vec<CutEvent>,
    /// Connected material components at the end (26-neighbourhood).
    pub components: usize,
    pub mass_initial: f64,
    pub mass_removed: f64,
    pub mass_final: f64,
    pub voxels_final: usize,
}

impl CutLog {
    /// Starts the bookkeeping from the initial map.
    pub fn new(grid: &VoxelGrid) -> Self {
        CutLog {
            mass_initial: removal::mass_of(grid, 0..grid.len()),
            components: removal::components(grid).1.len(),
            voxels_final: grid.material_count(),
            ..Default::default()
        }
    }

    /// Clears `cut` and `debris` from `grid` (both sorted, material voxels),
    /// recording their mass and one event.
    pub fn apply(&mut self, grid: &mut VoxelGrid, step: usize, cut: &[usize], debris: &[usize]) {
        let taken: Vec<usize> = cut
            .iter()
            .chain(debris)
            .copied()
            .filter(|&v| grid.is_material(v))
            .collect();
        self.mass_removed += removal::mass_of(grid, taken.iter().copied());
        for &v in &taken {
            grid.clear(v);
        }
        self.removed_voxels += taken.len();
        self.events.push(CutEvent {
            step,
            removed: cut.len(),
            debris: debris.len(),
        });
    }

    /// Fills the end-of-run fields from the final map.
    pub fn finish(&mut self, grid: &VoxelGrid) {
        self.mass_final = removal::mass_of(grid, 0..grid.len());
        self.components = removal::components(grid).1.len();
        self.voxels_final = grid.material_count();
    }
}
