//! Voxelising a closed triangle mesh: which voxel centres lie inside.
//!
//! Ray parity along each of the three axes: for every column of voxel centres, the
//! crossings of the ray with the mesh are sorted and a centre is inside when an odd
//! number lie before it. A ray that grazes an edge or vertex counts a crossing
//! twice or not at all, so each axis's rays are shifted by a tiny irrational-ish
//! fraction of a voxel (10⁻⁴, different per axis, making exact grazing practically
//! impossible) and the three axes vote: a voxel is inside when at least two say so.
//! Cost: O(columns touched by triangle bounding boxes + voxels) per axis, no
//! per-voxel loop over triangles.
//!
//! ```
//! use voxframe::mesh::TriMesh;
//! use voxframe::voxel::from_mesh::inside_mask;
//! // A tetrahedron (0,0,0),(1,0,0),(0,1,0),(0,0,1), outward CCW.
//! let m = TriMesh {
//!     positions: vec![[0.,0.,0.],[1.,0.,0.],[0.,1.,0.],[0.,0.,1.]],
//!     triangles: vec![[0,2,1],[0,1,3],[0,3,2],[1,2,3]],
//!     labels: vec![],
//! };
//! let inside = inside_mask(&m, [4, 4, 4], 0.25, [0.0; 3]).unwrap();
//! assert!(inside[0]);                   // centre (0.125, 0.125, 0.125)
//! assert!(!inside[63]);                 // centre (0.875, 0.875, 0.875)
//! ```

use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use std::collections::HashMap;

/// Edges used by an odd number of triangles (after welding equal positions): 0 for
/// a closed mesh.
pub fn boundary_edges(mesh: &TriMesh) -> usize {
    let mut weld: HashMap<[u32; 3], u32> = HashMap::new();
    let id: Vec<u32> = mesh
        .positions
        .iter()
        .map(|p| {
            let key = p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
            let n = weld.len() as u32;
            *weld.entry(key).or_insert(n)
        })
        .collect();
    let mut count: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (id[t[k] as usize], id[t[(k + 1) % 3] as usize]);
            if a != b {
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
    }
    count.values().filter(|&&c| c % 2 == 1).count()
}

/// Inside test of every voxel centre of the grid `dims`, `spacing`, `origin` (min
/// corner). Refuses open meshes and out-of-range indices.
pub fn inside_mask(
    mesh: &TriMesh,
    dims: [usize; 3],
    spacing: f64,
    origin: [f64; 3],
) -> Result<Vec<bool>> {
    let nv = mesh.positions.len();
    if let Some(t) = mesh
        .triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= nv))
    {
        return Err(Error::Volume(format!(
            "triangle {t:?} indexes past the {nv} vertices"
        )));
    }
    let open = boundary_edges(mesh);
    if open > 0 {
        return Err(Error::Volume(format!(
            "the mesh is not closed: {open} boundary edges (voxelisation needs a watertight surface)"
        )));
    }
    let n = dims[0] * dims[1] * dims[2];
    let mut votes = vec![0u8; n];
    const JU: [f64; 3] = [0.371_904_12, 0.577_215_664, 0.721_349_17];
    const JV: [f64; 3] = [0.618_033_988, 0.271_828_182, 0.414_213_562];
    for a in 0..3 {
        let (u, v) = ((a + 1) % 3, (a + 2) % 3);
        let (nu, nvv) = (dims[u], dims[v]);
        let ju = JU[a] * 1e-4 * spacing;
        let jv = JV[a] * 1e-4 * spacing;
        let mut hits: Vec<Vec<f64>> = vec![Vec::new(); nu * nvv];
        for t in &mesh.triangles {
            let p = t.map(|i| mesh.positions[i as usize].map(f64::from));
            let (u0, v0) = (p[0][u], p[0][v]);
            let (du1, dv1) = (p[1][u] - u0, p[1][v] - v0);
            let (du2, dv2) = (p[2][u] - u0, p[2][v] - v0);
            let det = du1 * dv2 - du2 * dv1;
            if det == 0.0 {
                continue; // parallel to the ray: no transversal crossing
            }
            let range = |c: usize, off: f64, n: usize| {
                let lo = p.iter().map(|q| q[c]).fold(f64::INFINITY, f64::min);
                let hi = p.iter().map(|q| q[c]).fold(f64::NEG_INFINITY, f64::max);
                let i0 = ((lo - origin[c] - off) / spacing - 0.5).ceil().max(0.0);
                let i1 = ((hi - origin[c] - off) / spacing - 0.5).floor();
                if i1 < 0.0 || i0 > i1 {
                    None
                } else {
                    Some((i0 as usize, (i1 as usize).min(n - 1)))
                }
            };
            let (Some((iu0, iu1)), Some((iv0, iv1))) = (range(u, ju, nu), range(v, jv, nvv)) else {
                continue;
            };
            for iv in iv0..=iv1 {
                let pv = origin[v] + (iv as f64 + 0.5) * spacing + jv - v0;
                for iu in iu0..=iu1 {
                    let pu = origin[u] + (iu as f64 + 0.5) * spacing + ju - u0;
                    let w1 = (pu * dv2 - du2 * pv) / det;
                    let w2 = (du1 * pv - pu * dv1) / det;
                    if w1 >= 0.0 && w2 >= 0.0 && w1 + w2 <= 1.0 {
                        let depth = (1.0 - w1 - w2) * p[0][a] + w1 * p[1][a] + w2 * p[2][a];
                        hits[iu + nu * iv].push(depth);
                    }
                }
            }
        }
        for iv in 0..nvv {
            for iu in 0..nu {
                let col = &mut hits[iu + nu * iv];
                if col.is_empty() {
                    continue;
                }
                col.sort_by(f64::total_cmp);
                let mut k = 0;
                for ia in 0..dims[a] {
                    let c = origin[a] + (ia as f64 + 0.5) * spacing;
                    while k < col.len() && col[k] < c {
                        k += 1;
                    }
                    if k % 2 == 1 {
                        let mut ijk = [0usize; 3];
                        ijk[a] = ia;
                        ijk[u] = iu;
                        ijk[v] = iv;
                        votes[ijk[0] + dims[0] * (ijk[1] + dims[1] * ijk[2])] += 1;
                    }
                }
            }
        }
    }
    Ok(votes.into_iter().map(|c| c >= 2).collect())
}
