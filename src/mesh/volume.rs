//! The scalar field marching cubes contours, sampled at voxel centres.
//!
//! Two sources: the *occupancy* of a [`VoxelGrid`] (1 at material, 0 at empty
//! voxels, optionally blurred by a separable [1 2 1]/4 filter, contoured at 0.5)
//! or any *scalar volume* with a level. Inside is `value > level` (strict, on
//! both CPU and GPU, so the two classify identically).
//!
//! The domain is padded by one layer of samples with value [`McVolume::outside`]
//! (< level) all around, so material touching the grid border is closed: the
//! mesh of any field is watertight. Cells of the padded lattice: `dims[a] + 1`
//! along axis a; cell `c`'s corner `k` is padded sample `c + bits(k)`, i.e.
//! voxel `c + bits(k) - 1`.

use crate::error::{Error, Result};
use crate::voxel::VoxelGrid;

/// Level of the blurred occupancy: 0.5 − 1/256. Blurred values are multiples of
/// 1/64, so inside ⇔ value ≥ 0.5 and no sample lies *on* the level (a sample
/// equal to the level would put the vertices of all its cut edges at its centre:
/// coincident vertices and zero-area triangles).
pub const SMOOTH_LEVEL: f32 = 0.5 - 1.0 / 256.0;

/// A sampled field with per-voxel labels, ready for marching cubes.
#[derive(Clone, Debug, PartialEq)]
pub struct McVolume {
    /// Voxels along x, y, z (unpadded).
    pub dims: [usize; 3],
    pub spacing: f64,
    pub origin: [f64; 3],
    /// One value per voxel, index `x + nx*(y + ny*z)`.
    pub values: Vec<f32>,
    /// One label per voxel; a vertex takes the label of its edge's inside end.
    pub labels: Vec<u32>,
    pub level: f32,
    /// Value of the padding ring; must be `< level`.
    pub outside: f32,
}

impl McVolume {
    /// Occupancy of `grid` (1 material, 0 empty), blurred when `smooth`, level 0.5.
    /// With `smooth`, empty voxels take the label of a material 6-neighbour (so a
    /// vertex whose inside end is an empty voxel still gets its nearest tissue).
    pub fn occupancy(grid: &VoxelGrid, smooth: bool) -> Result<Self> {
        grid.validate()?;
        let mask: Vec<f32> = grid
            .density
            .iter()
            .map(|&d| if d > 0.0 { 1.0 } else { 0.0 })
            .collect();
        let mut labels = grid.label.clone();
        let values = if smooth {
            labels = spread_labels(grid.dims, &mask, &grid.label);
            blur121(grid.dims, &mask)
        } else {
            mask
        };
        Ok(McVolume {
            dims: grid.dims,
            spacing: grid.spacing,
            origin: grid.origin,
            values,
            labels,
            level: if smooth { SMOOTH_LEVEL } else { 0.5 },
            outside: 0.0,
        })
    }

    /// A scalar volume contoured at `level` (inside: value > level). Labels are
    /// all 0 unless given. The padding takes `min(values.min(), level) - 1`.
    pub fn scalar(
        dims: [usize; 3],
        spacing: f64,
        origin: [f64; 3],
        values: Vec<f32>,
        labels: Option<Vec<u32>>,
        level: f32,
    ) -> Result<Self> {
        let n = dims.iter().product::<usize>();
        if dims.contains(&0) || values.len() != n {
            return Err(Error::Volume(format!(
                "scalar volume: {} values for dims {dims:?}",
                values.len()
            )));
        }
        if !(spacing.is_finite() && spacing > 0.0) || !level.is_finite() {
            return Err(Error::Volume(format!(
                "scalar volume: bad spacing {spacing} or level {level}"
            )));
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(Error::Volume("scalar volume: non-finite value".into()));
        }
        let labels = labels.unwrap_or_else(|| vec![0; n]);
        if labels.len() != n {
            return Err(Error::Volume(format!(
                "scalar volume: {} labels for {n} voxels",
                labels.len()
            )));
        }
        let lo = values.iter().fold(level, |a, &v| a.min(v));
        Ok(McVolume {
            dims,
            spacing,
            origin,
            values,
            labels,
            level,
            outside: lo - 1.0,
        })
    }

    /// Cells of the padded lattice along each axis (`dims + 1`).
    pub fn cell_dims(&self) -> [usize; 3] {
        self.dims.map(|d| d + 1)
    }

    pub fn cell_count(&self) -> usize {
        self.cell_dims().iter().product()
    }

    /// Value at padded sample `p` (0 and `dims + 1` are the padding ring).
    #[inline]
    pub fn sample(&self, p: [usize; 3]) -> f32 {
        match self.voxel_of(p) {
            Some(i) => self.values[i],
            None => self.outside,
        }
    }

    /// The voxel index of padded sample `p`, `None` in the padding.
    #[inline]
    pub fn voxel_of(&self, p: [usize; 3]) -> Option<usize> {
        let d = self.dims;
        if (0..3).any(|a| p[a] == 0 || p[a] > d[a]) {
            return None;
        }
        Some((p[0] - 1) + d[0] * ((p[1] - 1) + d[1] * (p[2] - 1)))
    }

    /// World position of padded sample `p` (f64).
    #[inline]
    pub fn sample_pos(&self, p: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| self.origin[a] + (p[a] - 0.5) * self.spacing)
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let n = self.dims.iter().product::<usize>();
        if self.dims.contains(&0) || self.values.len() != n || self.labels.len() != n {
            return Err(Error::Volume(format!(
                "marching cubes: field of {} values / {} labels for dims {:?}",
                self.values.len(),
                self.labels.len(),
                self.dims
            )));
        }
        if !(self.outside < self.level) {
            return Err(Error::Volume(format!(
                "marching cubes: padding value {} must be below the level {}",
                self.outside, self.level
            )));
        }
        let cells = self.cell_count() as u64;
        if cells * 3 >= u32::MAX as u64 {
            return Err(Error::Volume(format!(
                "marching cubes: grid {:?} too large (edge ids are u32)",
                self.dims
            )));
        }
        Ok(())
    }
}

/// Separable [1 2 1]/4 blur along each axis, zero outside the grid.
pub fn blur121(dims: [usize; 3], f: &[f32]) -> Vec<f32> {
    let mut cur = f.to_vec();
    let stride = [1, dims[0], dims[0] * dims[1]];
    for a in 0..3 {
        let mut next = vec![0.0f32; cur.len()];
        for (i, o) in next.iter_mut().enumerate() {
            let c = (i / stride[a]) % dims[a];
            let lo = if c > 0 { cur[i - stride[a]] } else { 0.0 };
            let hi = if c + 1 < dims[a] {
                cur[i + stride[a]]
            } else {
                0.0
            };
            *o = 0.25 * lo + 0.5 * cur[i] + 0.25 * hi;
        }
        cur = next;
    }
    cur
}

/// Blurred value of voxel `i` from the raw mask, computed locally (27 taps), with
/// the same operation order as [`blur121`] so results are bit-identical.
pub fn blur121_at(dims: [usize; 3], mask: &[f32], i: usize) -> f32 {
    let stride = [1, dims[0], dims[0] * dims[1]];
    let c = [
        i % dims[0],
        (i / dims[0]) % dims[1],
        i / (dims[0] * dims[1]),
    ];
    // tap(a, j, off): value after blurring axes < a, at index j shifted by off on axis a.
    fn pass(
        dims: [usize; 3],
        stride: [usize; 3],
        mask: &[f32],
        a: usize,
        j: usize,
        cj: [usize; 3],
    ) -> f32 {
        if a == 0 {
            return mask[j];
        }
        let b = a - 1;
        let v = |k: usize, ck: [usize; 3]| pass(dims, stride, mask, b, k, ck);
        let lo = if cj[b] > 0 {
            let mut ck = cj;
            ck[b] -= 1;
            v(j - stride[b], ck)
        } else {
            0.0
        };
        let hi = if cj[b] + 1 < dims[b] {
            let mut ck = cj;
            ck[b] += 1;
            v(j + stride[b], ck)
        } else {
            0.0
        };
        0.25 * lo + 0.5 * v(j, cj) + 0.25 * hi
    }
    pass(dims, stride, mask, 3, i, c)
}

/// Labels of empty voxels replaced by a material 6-neighbour's (first found).
pub fn spread_labels(dims: [usize; 3], mask: &[f32], label: &[u32]) -> Vec<u32> {
    (0..mask.len())
        .map(|i| spread_label_at(dims, mask, label, i))
        .collect()
}

/// One voxel of [`spread_labels`].
pub fn spread_label_at(dims: [usize; 3], mask: &[f32], label: &[u32], i: usize) -> u32 {
    if mask[i] > 0.0 {
        return label[i];
    }
    let stride = [1, dims[0], dims[0] * dims[1]];
    let c = [
        i % dims[0],
        (i / dims[0]) % dims[1],
        i / (dims[0] * dims[1]),
    ];
    for a in 0..3 {
        if c[a] > 0 && mask[i - stride[a]] > 0.0 {
            return label[i - stride[a]];
        }
        if c[a] + 1 < dims[a] && mask[i + stride[a]] > 0.0 {
            return label[i + stride[a]];
        }
    }
    label[i]
}
