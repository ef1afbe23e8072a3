//! Inspection output: the fields behind the shape functions as MET_FLOAT
//! MetaImages on the voxel grid plus PNG mid-slices (`voxframe prepare`).

use super::Weights;
use crate::distance::{DistanceField, NONE};
use crate::error::{Error, Result};
use crate::render::slices::write_mid_slices;
use crate::voxel::{mhd, VoxelGrid};
use std::path::Path;

/// The inspection fields, per voxel: `distance` (compliance distance to the
/// nearest frame, +inf outside), `cells` (Voronoi cell, -1 outside), `weight_<k>`
/// per frame and `weight_gradient_norm`; also drawn into `maps.vti` by `--vtk`.
pub fn inspection_fields(
    grid: &VoxelGrid,
    distance: &DistanceField,
    weights: &Weights,
    frames: &[[f64; 3]],
) -> Result<Vec<(String, Vec<f32>)>> {
    let n = grid.len();
    if distance.distance.len() != n * distance.k || weights.frame.len() != n * weights.k {
        return Err(Error::Model(format!(
            "inspection fields do not match the {n}-voxel grid"
        )));
    }
    let mut out = Vec::new();
    let d: Vec<f32> = (0..n)
        .map(|i| {
            if grid.is_material(i) {
                distance.distance[i * distance.k]
            } else {
                f32::INFINITY
            }
        })
        .collect();
    out.push(("distance".to_string(), d));
    let c: Vec<f32> = distance
        .cells()
        .iter()
        .enumerate()
        .map(|(i, &l)| {
            if l == NONE || !grid.is_material(i) {
                -1.0
            } else {
                l as f32
            }
        })
        .collect();
    out.push(("cells".to_string(), c));
    for f in 0..frames.len() {
        out.push((format!("weight_{f}"), weights.dense(f as u32)));
    }
    let g: Vec<f32> = (0..n)
        .map(|i| {
            weights
                .of(i)
                .map(|(_, _, g)| (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt())
                .fold(0.0f32, f32::max)
        })
        .collect();
    out.push(("weight_gradient_norm".to_string(), g));
    Ok(out)
}

/// Writes `distance.mhd` (compliance distance to the nearest frame, +inf outside
/// material or unreachable), `cells.mhd` (Voronoi cell id, −1 where none),
/// `weight_<k>.mhd` (normalised weight of frame k) and `weight_gradient_norm.mhd`
/// (per voxel, the largest |∇w| over its frames), each with `<stem>_{x,y,z}.png`.
pub fn write_inspection(
    dir: &Path,
    grid: &VoxelGrid,
    distance: &DistanceField,
    weights: &Weights,
    frames: &[[f64; 3]],
) -> Result<()> {
    let fields = inspection_fields(grid, distance, weights, frames)?;
    crate::io::ensure_dir(dir)?;
    let sp = [grid.spacing; 3];
    let org = grid.centre(0);
    for (stem, data) in &fields {
        mhd::write::<f32>(&dir.join(format!("{stem}.mhd")), grid.dims, sp, org, data)?;
        write_mid_slices(dir, stem, grid.dims, data)?;
    }
    Ok(())
}
