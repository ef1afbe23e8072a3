//! Voxel maps: the engine's input. Each voxel holds density, Young's modulus,
//! Poisson's ratio and a label. A voxel is *material* when its density is > 0;
//! empty voxels have density, young and poisson all 0 and label 0.
//!
//! Conventions (DESIGN.md): index `i = x + nx*(y + ny*z)`, centre
//! `origin + (index + 0.5) * spacing`, SI units.
//!
//! ```
//! use voxframe::voxel::{VoxelGrid, Material};
//! let mut g = VoxelGrid::empty([3, 4, 5], 0.01, [0.0; 3]);
//! g.set(g.index(1, 2, 3), Material { density: 1000.0, young: 1e6, poisson: 0.3 }, 1);
//! assert_eq!(g.material_count(), 1);
//! assert!((g.centre(g.index(1, 2, 3))[0] - 0.015).abs() < 1e-12);
//! ```

pub mod from_mesh;
pub mod lame;
pub mod mhd;
pub mod mhd_read;

use crate::error::{Error, Result};

/// A homogeneous material: density (kg/m³), Young's modulus (Pa), Poisson's ratio.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Material {
    pub density: f64,
    pub young: f64,
    pub poisson: f64,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            density: 1000.0,
            young: 1e6,
            poisson: 0.3,
        }
    }
}

impl Material {
    /// Refuses NaN, E <= 0, density <= 0 and nu outside (-1, 0.5).
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.young.is_finite() && self.young > 0.0) {
            return Err(format!(
                "Young's modulus must be finite and > 0, got {}",
                self.young
            ));
        }
        if !(self.density.is_finite() && self.density > 0.0) {
            return Err(format!(
                "density must be finite and > 0, got {}",
                self.density
            ));
        }
        if !(self.poisson.is_finite() && self.poisson > -1.0 && self.poisson < 0.5) {
            return Err(format!(
                "Poisson's ratio must lie in (-1, 0.5), got {}",
                self.poisson
            ));
        }
        Ok(())
    }
}

/// A regular grid of voxels, stored structure-of-arrays (f32 as on the GPU).
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelGrid {
    /// Number of voxels along x, y, z.
    pub dims: [usize; 3],
    /// Voxel edge length in metres (cubic voxels).
    pub spacing: f64,
    /// World position of the grid's min corner.
    pub origin: [f64; 3],
    pub density: Vec<f32>,
    pub young: Vec<f32>,
    pub poisson: Vec<f32>,
    pub label: Vec<u32>,
}

impl VoxelGrid {
    /// An all-empty grid.
    pub fn empty(dims: [usize; 3], spacing: f64, origin: [f64; 3]) -> Self {
        let n = dims[0] * dims[1] * dims[2];
        VoxelGrid {
            dims,
            spacing,
            origin,
            density: vec![0.0; n],
            young: vec![0.0; n],
            poisson: vec![0.0; n],
            label: vec![0; n],
        }
    }
    /// Total voxel count (material or not).
    pub fn len(&self) -> usize {
        self.density.len()
    }
    pub fn is_empty(&self) -> bool {
        self.density.is_empty()
    }
    #[inline]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.dims[0] * (y + self.dims[1] * z)
    }
    #[inline]
    pub fn coords(&self, i: usize) -> [usize; 3] {
        let nx = self.dims[0];
        let ny = self.dims[1];
        [i % nx, (i / nx) % ny, i / (nx * ny)]
    }
    /// World position of voxel `i`'s centre.
    #[inline]
    pub fn centre(&self, i: usize) -> [f64; 3] {
        let c = self.coords(i);
        [0, 1, 2].map(|a| self.origin[a] + (c[a] as f64 + 0.5) * self.spacing)
    }
    /// Voxel containing world point `p`, if inside the grid.
    pub fn voxel_at(&self, p: [f64; 3]) -> Option<usize> {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let f = (p[a] - self.origin[a]) / self.spacing;
            if !(f >= 0.0) || f >= self.dims[a] as f64 {
                return None;
            }
            c[a] = f as usize;
        }
        Some(self.index(c[0], c[1], c[2]))
    }
    /// Of the 27 voxels around `p` that `keep` accepts, the one whose
    /// centre is nearest `p` (ties: the first in z, y, x order).
    pub fn nearest_voxel(&self, p: [f64; 3], keep: impl Fn(usize) -> bool) -> Option<usize> {
        let f = [0, 1, 2].map(|a| ((p[a] - self.origin[a]) / self.spacing).floor() as i64);
        let mut best: Option<(f64, usize)> = None;
        for dz in -1i64..=1 {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let c = [f[0] + dx, f[1] + dy, f[2] + dz];
                    if (0..3).any(|a| c[a] < 0 || c[a] >= self.dims[a] as i64) {
                        continue;
                    }
                    let v = self.index(c[0] as usize, c[1] as usize, c[2] as usize);
                    if !keep(v) {
                        continue;
                    }
                    let q = self.centre(v);
                    let d: f64 = (0..3).map(|a| (q[a] - p[a]).powi(2)).sum();
                    if best.is_none_or(|(b, _)| d < b) {
                        best = Some((d, v));
                    }
                }
            }
        }
        best.map(|(_, v)| v)
    }
    #[inline]
    pub fn is_material(&self, i: usize) -> bool {
        self.density[i] > 0.0
    }
    pub fn material_count(&self) -> usize {
        self.density.iter().filter(|&&d| d > 0.0).count()
    }
    /// Writes a material and label into voxel `i`.
    pub fn set(&mut self, i: usize, m: Material, label: u32) {
        self.density[i] = m.density as f32;
        self.young[i] = m.young as f32;
        self.poisson[i] = m.poisson as f32;
        self.label[i] = label;
    }
    /// Makes voxel `i` empty.
    pub fn clear(&mut self, i: usize) {
        self.density[i] = 0.0;
        self.young[i] = 0.0;
        self.poisson[i] = 0.0;
        self.label[i] = 0;
    }
    /// Smallest Young's modulus over material voxels (`E_ref` of the compliance).
    pub fn min_young(&self) -> Option<f32> {
        (0..self.len())
            .filter(|&i| self.is_material(i))
            .map(|i| self.young[i])
            .min_by(|a, b| a.total_cmp(b))
    }
    /// Checks sizes and material values; the one gate every stage relies on.
    pub fn validate(&self) -> Result<()> {
        let n = self.dims.iter().product::<usize>();
        if n == 0 {
            return Err(Error::Volume(format!(
                "grid has a zero dimension: {:?}",
                self.dims
            )));
        }
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(Error::Volume(format!(
                "voxel size must be > 0, got {}",
                self.spacing
            )));
        }
        for (name, len) in [
            ("density", self.density.len()),
            ("young", self.young.len()),
            ("poisson", self.poisson.len()),
            ("label", self.label.len()),
        ] {
            if len != n {
                return Err(Error::Volume(format!(
                    "{name} has {len} values for {n} voxels"
                )));
            }
        }
        let mut count = 0usize;
        for i in 0..n {
            let d = self.density[i];
            if d.is_nan() || d < 0.0 {
                return Err(Error::Volume(format!("voxel {i}: bad density {d}")));
            }
            if d > 0.0 {
                count += 1;
                let (e, nu) = (self.young[i], self.poisson[i]);
                if !(e.is_finite() && e > 0.0) {
                    return Err(Error::Volume(format!(
                        "voxel {i}: Young's modulus must be > 0, got {e}"
                    )));
                }
                if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
                    return Err(Error::Volume(format!(
                        "voxel {i}: Poisson's ratio must lie in (-1, 0.5), got {nu}"
                    )));
                }
            }
        }
        if count == 0 {
            return Err(Error::Volume("the volume holds no material voxel".into()));
        }
        Ok(())
    }
}
