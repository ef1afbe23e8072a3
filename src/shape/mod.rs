//! Material-aware shape functions (thesis §4.2-4.3): compliance distance,
//! Voronoi kernels, normalised weights and their gradients, frame placement.

/// Normalised shape-function weights stored sparse per voxel: `k` slots per
/// voxel, slot `s` of voxel `i` at index `i * k + s`. Unused slots have
/// `frame == u32::MAX` and weight 0. Weights of a material voxel sum to 1.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Weights {
    /// Influences per voxel (`max_influences`).
    pub k: usize,
    /// Frame index per slot, `u32::MAX` when unused.
    pub frame: Vec<u32>,
    /// Weight per slot.
    pub weight: Vec<f32>,
    /// World-space gradient per slot (1/m).
    pub gradient: Vec<[f32; 3]>,
}

impl Weights {
    /// Unused slot marker.
    pub const NONE: u32 = u32::MAX;

    /// The (frame, weight, gradient) slots of voxel `i` that are in use.
    pub fn of(&self, i: usize) -> impl Iterator<Item = (u32, f32, [f32; 3])> + '_ {
        (i * self.k..(i + 1) * self.k)
            .filter(|&s| self.frame[s] != Self::NONE)
            .map(|s| (self.frame[s], self.weight[s], self.gradient[s]))
    }
}
