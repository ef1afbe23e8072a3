//! Voxelising a scene's `[volume]` into a [`VoxelGrid`].
//!
//! Every grid gets exactly one layer of empty voxels around the material's
//! bounding box (procedural shapes and meshes: the box is rounded up to whole
//! voxels and centred; files: the image is padded by one voxel), so surfaces and
//! distance fields close. A voxel is material when its centre is inside.

use super::*;
use crate::mesh::load;
use crate::voxel::{from_mesh, mhd_read, Material, VoxelGrid};
use std::collections::HashMap;

impl Scene {
    /// Builds the voxel grid: shape, then label materials, then `[[material.region]]`s
    /// in order, then near-rigid labels; refuses an empty result.
    pub fn build_grid(&self) -> Result<VoxelGrid> {
        let v = &self.volume;
        let (dims, spacing, origin, labels) = match v.shape {
            VolumeShape::Box => {
                let s = v.size();
                self.procedural([0.0; 3], s, |p| (0..3).all(|a| p[a] >= 0.0 && p[a] <= s[a]))?
            }
            VolumeShape::Sphere => {
                let (c, r) = (v.center(), v.radius());
                self.procedural(c.map(|x| x - r), c.map(|x| x + r), |p| {
                    (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>() <= r * r
                })?
            }
            VolumeShape::Cylinder => {
                let (c, r, h, ax) = (v.center(), v.radius(), v.height(), v.axis().index());
                let half = |a: usize| if a == ax { h / 2.0 } else { r };
                let lo = [0, 1, 2].map(|a| c[a] - half(a));
                let hi = [0, 1, 2].map(|a| c[a] + half(a));
                self.procedural(lo, hi, |p| {
                    let radial: f64 = (0..3)
                        .filter(|&a| a != ax)
                        .map(|a| (p[a] - c[a]).powi(2))
                        .sum();
                    (p[ax] - c[ax]).abs() <= h / 2.0 && radial <= r * r
                })?
            }
            VolumeShape::File => self.image_labels()?,
            VolumeShape::Meshes => self.mesh_labels()?,
        };
        let mut grid = VoxelGrid::empty(dims, spacing, origin);
        let mut table: HashMap<u32, Material> = HashMap::new();
        for (i, &l) in labels.iter().enumerate() {
            if l != 0 {
                let m = *table.entry(l).or_insert_with(|| self.material.of_label(l));
                grid.set(i, m, l);
            }
        }
        drop(labels);
        self.apply_regions(&mut grid);
        self.stiffen_rigid(&mut grid);
        grid.validate().map_err(|e| {
            let msg = e.to_string();
            self.err_at("volume", msg.strip_prefix("volume: ").unwrap_or(&msg))
        })?;
        Ok(grid)
    }

    /// Grid dims for a bounding box: whole voxels plus one margin voxel per side,
    /// centred; refused past `max_voxels` before anything is allocated.
    fn frame_box(&self, lo: [f64; 3], hi: [f64; 3], h: f64) -> Result<([usize; 3], [f64; 3])> {
        let mut dims = [0usize; 3];
        let mut origin = [0.0; 3];
        for a in 0..3 {
            // The slack absorbs f32 mesh coordinates and decimal voxel sizes (0.8/0.02):
            // an overhang under 1e-4 voxel stays far from the margin voxel's centre.
            let cells = ((hi[a] - lo[a]) / h - 1e-4).ceil().max(1.0);
            if !cells.is_finite() || cells >= 1e12 {
                return Err(self.err_at(
                    "volume.voxel",
                    format!("voxel {h} m is far too small for the volume"),
                ));
            }
            dims[a] = cells as usize + 2;
            origin[a] = 0.5 * (lo[a] + hi[a]) - 0.5 * dims[a] as f64 * h;
        }
        self.check_budget(dims, "volume.voxel")?;
        Ok((dims, origin))
    }

    fn check_budget(&self, dims: [usize; 3], key: &str) -> Result<()> {
        let n = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        let max = self.volume.max_voxels;
        match n {
            Some(n) if n <= max => Ok(()),
            _ => Err(self.err_at(
                key,
                format!(
                    "the grid would have {}x{}x{} voxels, over volume.max_voxels = {max}: use bigger voxels or raise max_voxels",
                    dims[0], dims[1], dims[2]
                ),
            )),
        }
    }

    #[allow(clippy::type_complexity)]
    fn procedural(
        &self,
        lo: [f64; 3],
        hi: [f64; 3],
        inside: impl Fn([f64; 3]) -> bool,
    ) -> Result<([usize; 3], f64, [f64; 3], Vec<u32>)> {
        let h = self.volume.voxel();
        let (dims, origin) = self.frame_box(lo, hi, h)?;
        let n = dims[0] * dims[1] * dims[2];
        let mut labels = vec![0u32; n];
        for (i, l) in labels.iter_mut().enumerate() {
            let c = [
                i % dims[0],
                (i / dims[0]) % dims[1],
                i / (dims[0] * dims[1]),
            ];
            let p = [0, 1, 2].map(|a| origin[a] + (c[a] as f64 + 0.5) * h);
            if inside(p) {
                *l = 1;
            }
        }
        Ok((dims, h, origin, labels))
    }

    #[allow(clippy::type_complexity)]
    fn image_labels(&self) -> Result<([usize; 3], f64, [f64; 3], Vec<u32>)> {
        let key = "volume.file";
        let path = self.resolve(self.volume.file.as_deref().unwrap_or(Path::new("")));
        let wrap = |e: Error| {
            self.err_at(
                key,
                e.to_string()
                    .strip_prefix("volume: ")
                    .map(str::to_string)
                    .unwrap_or(e.to_string()),
            )
        };
        let h = mhd_read::read_header(&path).map_err(wrap)?;
        let s = h.spacing;
        if (1..3).any(|a| (s[a] - s[0]).abs() > 1e-6 * s[0]) {
            return Err(self.err_at(key, format!(
                "{}: ElementSpacing {} {} {} is anisotropic; voxframe needs cubic voxels (resample the image first)",
                path.display(), s[0], s[1], s[2]
            )));
        }
        // Saturating: a DimSize near usize::MAX must reach the budget check, not overflow.
        let dims = h.dims.map(|d| d.saturating_add(2));
        self.check_budget(dims, key)?;
        let img = mhd_read::read(&path).map_err(wrap)?;
        let sp = s[0];
        // Offset is the first voxel's centre; one padding voxel before it.
        let origin = [0, 1, 2].map(|a| img.offset[a] - 1.5 * sp);
        let d = img.dims;
        let mut labels = vec![0u32; dims[0] * dims[1] * dims[2]];
        for (j, &val) in img.data.iter().enumerate() {
            let (x, y, z) = (j % d[0], (j / d[0]) % d[1], j / (d[0] * d[1]));
            let r = val.round();
            if !(val.is_finite() && r >= 0.0 && (val - r).abs() <= 1e-3 && r <= u32::MAX as f32) {
                return Err(self.err_at(key, format!(
                    "{}: value {val} at voxel ({x}, {y}, {z}) is not a label (integer >= 0, 0 = empty)",
                    path.display()
                )));
            }
            labels[(x + 1) + dims[0] * ((y + 1) + dims[1] * (z + 1))] = r as u32;
        }
        Ok((dims, sp, origin, labels))
    }

    #[allow(clippy::type_complexity)]
    fn mesh_labels(&self) -> Result<([usize; 3], f64, [f64; 3], Vec<u32>)> {
        let h = self.volume.voxel();
        let mut meshes = Vec::new();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for (i, spec) in self.volume.mesh.iter().enumerate() {
            let key = format!("volume.mesh[{i}].path");
            let m = load::load(&self.resolve(&spec.path)).map_err(|e| {
                let s = e.to_string();
                self.err_at(&key, s.strip_prefix("volume: ").unwrap_or(&s))
            })?;
            let (a, b) = m
                .bounds()
                .ok_or_else(|| self.err_at(&key, "the mesh has no vertex"))?;
            for k in 0..3 {
                lo[k] = lo[k].min(a[k] as f64);
                hi[k] = hi[k].max(b[k] as f64);
            }
            meshes.push((key, spec.label.unwrap_or(i as u32 + 1), m));
        }
        let (dims, origin) = self.frame_box(lo, hi, h)?;
        let mut labels = vec![0u32; dims[0] * dims[1] * dims[2]];
        for (key, label, m) in &meshes {
            let inside = from_mesh::inside_mask(m, dims, h, origin).map_err(|e| {
                let s = e.to_string();
                self.err_at(key, s.strip_prefix("volume: ").unwrap_or(&s))
            })?;
            for (l, ins) in labels.iter_mut().zip(inside) {
                if ins {
                    *l = *label;
                }
            }
        }
        Ok((dims, h, origin, labels))
    }

    fn apply_regions(&self, grid: &mut VoxelGrid) {
        for r in &self.material.region {
            for i in 0..grid.len() {
                if !grid.is_material(i) || !r.region.contains(grid.centre(i), grid.label[i]) {
                    continue;
                }
                if r.empty {
                    grid.clear(i);
                    continue;
                }
                let mut m = match r.assign_label {
                    Some(l) if self.material.label.iter().any(|e| e.value == l) => {
                        self.material.of_label(l)
                    }
                    _ => Material {
                        density: grid.density[i] as f64,
                        young: grid.young[i] as f64,
                        poisson: grid.poisson[i] as f64,
                    },
                };
                m.young = r.young.unwrap_or(m.young);
                m.poisson = r.poisson.unwrap_or(m.poisson);
                m.density = r.density.unwrap_or(m.density);
                let label = r.assign_label.unwrap_or(grid.label[i]);
                grid.set(i, m, label);
            }
        }
    }

    /// Raises `rigid = true` labels to at least 10 × rigid_ratio × E_min (non-rigid).
    fn stiffen_rigid(&self, grid: &mut VoxelGrid) {
        let rigid = self.material.rigid_labels();
        if rigid.is_empty() {
            return;
        }
        let e_min = (0..grid.len())
            .filter(|&i| grid.is_material(i) && !rigid.contains(&grid.label[i]))
            .map(|i| grid.young[i])
            .fold(f32::INFINITY, f32::min);
        if !e_min.is_finite() {
            return;
        }
        let floor = (10.0 * self.shape.rigid_ratio * e_min as f64) as f32;
        for i in 0..grid.len() {
            if grid.is_material(i) && rigid.contains(&grid.label[i]) {
                grid.young[i] = grid.young[i].max(floor);
            }
        }
    }
}
