//! Near-rigid parts and regions: connected components of a voxel mask
//! (26-connectivity) and the representative voxel of a region.

use crate::distance::graph::Lattice;
use crate::voxel::VoxelGrid;

/// Connected components (26-neighbour) of the voxels where `mask` holds, largest first.
pub fn components(dims: [usize; 3], mask: &[bool]) -> Vec<Vec<u32>> {
    let lat = Lattice::new(dims);
    let mut seen = vec![false; mask.len()];
    let mut out = Vec::new();
    for s in 0..mask.len() {
        if !mask[s] || seen[s] {
            continue;
        }
        let mut comp = vec![s as u32];
        seen[s] = true;
        let mut head = 0;
        while head < comp.len() {
            let v = comp[head] as usize;
            head += 1;
            lat.for_26(v, |u, _| {
                if mask[u] && !seen[u] {
                    seen[u] = true;
                    comp.push(u as u32);
                }
            });
        }
        out.push(comp);
    }
    out.sort_by_key(|c| std::cmp::Reverse(c.len()));
    out
}

/// The voxel of `region` nearest (Euclidean) to the `weight`-weighted centroid of
/// its voxel centres (ties: smallest index). None for an empty region.
pub fn central_voxel(
    grid: &VoxelGrid,
    region: &[u32],
    weight: impl Fn(usize) -> f64,
) -> Option<u32> {
    let mut c = [0.0f64; 3];
    let mut wsum = 0.0;
    for &v in region {
        let w = weight(v as usize);
        let p = grid.centre(v as usize);
        for a in 0..3 {
            c[a] += w * p[a];
        }
        wsum += w;
    }
    if !(wsum > 0.0) {
        // No weight (e.g. all rigid): plain centroid.
        return plain(grid, region);
    }
    let c = c.map(|x| x / wsum);
    nearest_to(grid, region, c)
}

fn plain(grid: &VoxelGrid, region: &[u32]) -> Option<u32> {
    if region.is_empty() {
        return None;
    }
    let mut c = [0.0f64; 3];
    for &v in region {
        let p = grid.centre(v as usize);
        for a in 0..3 {
            c[a] += p[a] / region.len() as f64;
        }
    }
    nearest_to(grid, region, c)
}

fn nearest_to(grid: &VoxelGrid, region: &[u32], c: [f64; 3]) -> Option<u32> {
    region
        .iter()
        .map(|&v| {
            let p = grid.centre(v as usize);
            (
                (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2),
                v,
            )
        })
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map(|x| x.1)
}
