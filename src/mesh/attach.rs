//! Attachment of a mesh to the voxel grid: per vertex, the voxel-centre cell
//! holding its rest position and trilinear coordinates in it. Hexahedral models
//! interpolate their node displacements with these; frame models evaluate their
//! weights at the rest position instead (the physics issues do that).

use super::TriMesh;
use crate::voxel::VoxelGrid;

/// A vertex's cell of voxel centres: the lower corner voxel's coordinates (may be
/// -1 or `dims - 1` next to the border, where the cell reaches the padding) and
/// local coordinates in [0, 1]³.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trilinear {
    pub base: [i64; 3],
    pub local: [f32; 3],
}

impl Trilinear {
    /// The 8 weights, corner k at `base + bits(k)` (bit 0 = x).
    pub fn weights(&self) -> [f32; 8] {
        let l = self.local;
        std::array::from_fn(|k| {
            (0..3)
                .map(|a| if k >> a & 1 == 1 { l[a] } else { 1.0 - l[a] })
                .product()
        })
    }
}

/// Trilinear coordinates of every rest position of `mesh` in `grid`'s lattice of
/// voxel centres (`origin + (i + 0.5) * spacing`).
pub fn trilinear(grid: &VoxelGrid, mesh: &TriMesh) -> Vec<Trilinear> {
    mesh.positions
        .iter()
        .map(|p| {
            let mut base = [0i64; 3];
            let mut local = [0f32; 3];
            for a in 0..3 {
                let u = (p[a] as f64 - grid.origin[a]) / grid.spacing - 0.5;
                let hi = grid.dims[a] as i64 - 1;
                let b = (u.floor() as i64).clamp(-1, hi.max(-1));
                base[a] = b;
                local[a] = ((u - b as f64).clamp(0.0, 1.0)) as f32;
            }
            Trilinear { base, local }
        })
        .collect()
}
