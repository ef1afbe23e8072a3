//! Coarse composite elements that bend: incompatible (bubble) modes per
//! composite cell, condensed statically (Wilson et al. 1973; Taylor et al. 1976).
//!
//! `Σ_v Hᵀ K_v H` with the trilinear prolongation `H` inherits the trilinear
//! hexahedron's shear locking at the coarse scale: a trilinear field cannot
//! bend without shearing, so a beam one or two coarse cells thick was 20-80 %
//! too stiff at levels 2-3. Here the prolongation of a coarse element to its
//! voxels' fine nodes is extended by nine modes `e_a φ_b`, `φ_b = 1 − ξ_b²`
//! (`ξ ∈ [−1, 1]` across the cell), which hold the quadratic displacements of
//! pure bending (and its Poisson terms). The 33×33 stiffness `Σ_v Qᵀ K_v Q` is
//! condensed onto the 24 corner DOFs, `K = K_cc − K_cb K_bb⁺ K_bc`, so the rest
//! of the engine (corotational forces, GPU kernels, direct solves) keeps its
//! 24×24 matrices. The bubbles carry no mass and are not seen by probes.
//!
//! Why it keeps what the trilinear cells had:
//! - **Patch test**: each bubble is shifted by the linear field of its mean
//!   gradient over the cell's voxels (Taylor's correction), so `∫ ∇φ_b = 0`
//!   over the material and a constant stress does no work on a bubble: a
//!   homogeneous cell reproduces constant strain exactly, full or partial. On
//!   full cells the shift is zero.
//! - **Rigid motions and positivity**: `K` is a Schur complement of a positive
//!   semi-definite matrix that annihilates rigid motions of the corners (with
//!   zero bubbles), so it is positive semi-definite and annihilates them too.
//! - **Heterogeneous cells**: the voxels' own Lamé parameters enter `K_v`.
//!
//! The condensed matrix is not additive over voxels: a cell that loses voxels
//! must be condensed afresh ([`element_matrices`]), not updated by subtraction.

use super::hex;
use super::model::Material;
use crate::voxel::VoxelGrid;

/// How coarse elements (levels ≥ 1) are condensed from their voxels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoarseElement {
    /// Trilinear prolongation only (Nesme et al. 2009); locks in bending.
    Trilinear,
    /// Trilinear plus nine condensed incompatible modes per element.
    #[default]
    Incompatible,
}

/// The bubbles `1 − ξ_b² = 4 p_b (1 − p_b)` at cell-local `p ∈ [0, 1]³`.
fn bubbles(p: [f64; 3]) -> [f64; 3] {
    p.map(|x| 4.0 * x * (1.0 - x))
}

/// Extended prolongation of voxel `v` in the element at `cell` (`n` voxels
/// across): row = voxel corner, columns 0-7 the trilinear weights, 8-10 the
/// three bubbles; and the corners' cell-local positions.
fn prolongation(
    grid: &VoxelGrid,
    v: usize,
    cell: [usize; 3],
    n: usize,
) -> ([[f64; 11]; 8], [[f64; 3]; 8]) {
    let c = grid.coords(v);
    let mut q = [[0.0; 11]; 8];
    let mut pos = [[0.0; 3]; 8];
    for k in 0..8 {
        let o = hex::corner(k);
        let p = [0, 1, 2].map(|a| ((c[a] - cell[a] * n) as f64 + o[a]) / n as f64);
        q[k][..8].copy_from_slice(&hex::weights(p));
        q[k][8..].copy_from_slice(&bubbles(p));
        pos[k] = p;
    }
    (q, pos)
}

/// Stiffness (24×24, added into `kout`) and lumped corner masses (added into
/// `mout`) of the level-`level` element at `cell` holding `voxels`.
pub(crate) fn element_matrices(
    mat: &Material,
    grid: &VoxelGrid,
    voxels: &[u32],
    cell: [usize; 3],
    level: u32,
    kind: CoarseElement,
    kout: &mut [f64],
    mout: &mut [f64; 8],
) {
    let n = 1usize << level;
    let mut kv = vec![0.0; 576];
    let add_mass = |q: &[[f64; 11]; 8], v: usize, mout: &mut [f64; 8]| {
        // Row-sum lumping of Hᵀ diag(m) H is Hᵀ m (trilinear part only).
        let mv = mat.voxel_mass(v) / 8.0;
        for row in q {
            for kk in 0..8 {
                mout[kk] += row[kk] * mv;
            }
        }
    };
    if kind == CoarseElement::Trilinear || level == 0 {
        for &v in voxels {
            let v = v as usize;
            let (q, _) = prolongation(grid, v, cell, n);
            let h: [[f64; 8]; 8] = q.map(|r| std::array::from_fn(|j| r[j]));
            kv.iter_mut().for_each(|x| *x = 0.0);
            mat.voxel_stiffness(v, &mut kv);
            hex::condense_add(&h, &kv, kout);
            add_mass(&q, v, mout);
        }
        return;
    }
    // Taylor's correction: the mean gradient (cell-local units) of each
    // bubble's trilinear interpolant over the voxels.
    let gc = hex::gradients([0.5; 3]);
    let mut g = [[0.0; 3]; 3];
    for &v in voxels {
        let (q, _) = prolongation(grid, v as usize, cell, n);
        for (k, row) in q.iter().enumerate() {
            for b in 0..3 {
                for d in 0..3 {
                    g[b][d] += row[8 + b] * gc[k][d] * n as f64 / voxels.len() as f64;
                }
            }
        }
    }
    let mut k33 = vec![0.0; 33 * 33];
    for &v in voxels {
        let v = v as usize;
        let (mut q, pos) = prolongation(grid, v, cell, n);
        for (row, p) in q.iter_mut().zip(&pos) {
            for b in 0..3 {
                row[8 + b] -= (0..3).map(|d| g[b][d] * p[d]).sum::<f64>();
            }
        }
        kv.iter_mut().for_each(|x| *x = 0.0);
        mat.voxel_stiffness(v, &mut kv);
        hex::project_add(&q, &kv, &mut k33);
        add_mass(&q, v, mout);
    }
    condense_bubbles(&mut k33, kout);
}

/// `kout += K_cc − K_cb K_bb⁺ K_bc` of the 33×33 `k` (corner DOFs 0-23, bubble
/// DOFs 24-32), by eliminating the bubbles one by one. A pivot that falls below
/// 1e-12 of its diagonal is a bubble combination without energy on these
/// voxels (e.g. a rotation of a single voxel); its row and column vanish with
/// it, so it is dropped (the pseudo-inverse).
fn condense_bubbles(k: &mut [f64], kout: &mut [f64]) {
    const W: usize = 33;
    let diag: Vec<f64> = (0..W).map(|i| k[i * W + i]).collect();
    for i in 24..W {
        let piv = k[i * W + i];
        if !(piv > 1e-12 * diag[i]) {
            continue;
        }
        let col: Vec<f64> = (0..W).map(|r| k[r * W + i] / piv).collect();
        for r in 0..W {
            if r == i || col[r] == 0.0 {
                continue;
            }
            for c in 0..W {
                k[r * W + c] -= col[r] * k[i * W + c];
            }
        }
        for r in 0..W {
            k[r * W + i] = 0.0;
            k[i * W + r] = 0.0;
        }
    }
    for r in 0..24 {
        for c in 0..24 {
            kout[r * 24 + c] += 0.5 * (k[r * W + c] + k[c * W + r]);
        }
    }
}
