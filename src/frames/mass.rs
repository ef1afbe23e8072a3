//! Lumped generalised mass (§5.4): `M_ii = ∫ ρ w_i φ_iᵀ φ_i dV`, where
//! `J_i = w_i φ_i` is the Jacobian of the skinned position w.r.t. frame i's DOFs.
//!
//! Lumping choice: the cross blocks are dropped and the diagonal blocks use
//! `w_i` instead of `w_i²` — frame i carries the exact inertia of its weight
//! share of the material. Because `Σw_i = 1`, the translational blocks sum to
//! `∫ρ dV` exactly (total mass and translational inertia), and gravity is
//! `M [g; 0]` = `∫ρ Jᵀ g` exactly. Blocks are integrated over every material
//! voxel (midpoint rule plus each voxel's own `h²/12` second moment).
//!
//! Affine/quadratic blocks are `I₃ ⊗ m_i` with `m_i = ∫ρ w_i y* y*ᵀ` and never
//! change. Rigid blocks are stored in the frame's rest orientation
//! (mass, first moment `s`, inertia `I`) and rotated each step:
//! `[[m I, −[R s]×], [[R s]×, R I Rᵀ]]`. Dual-quaternion models use the same
//! rigid blocks (the blend's Jacobian agrees with the linear one at rest).

use super::basis;
use super::integration::voxel_influences;
use super::FrameType;
use crate::shape::Weights;
use crate::voxel::VoxelGrid;
use glam::{DMat3, DVec3};

/// Per-frame lumped mass.
#[derive(Clone, Debug, PartialEq)]
pub struct LumpedMass {
    pub ty: FrameType,
    /// Affine/quadratic: `d×d` moment matrix per frame (row-major).
    pub moments: Vec<Vec<f64>>,
    /// Rigid: mass, first moment, inertia about the frame origin (rest orientation).
    pub mass: Vec<f64>,
    pub first: Vec<DVec3>,
    pub inertia: Vec<DMat3>,
}

impl LumpedMass {
    pub fn build(grid: &VoxelGrid, weights: &Weights, rest: &[DVec3], ty: FrameType) -> Self {
        let d = ty.basis_len();
        let n = rest.len();
        let h = grid.spacing;
        let e = h * h / 12.0;
        let mut lm = LumpedMass {
            ty,
            moments: vec![vec![0.0; d * d]; n],
            mass: vec![0.0; n],
            first: vec![DVec3::ZERO; n],
            inertia: vec![DMat3::ZERO; n],
        };
        for i in 0..grid.len() {
            if grid.density[i] <= 0.0 {
                continue;
            }
            let x = DVec3::from_array(grid.centre(i));
            let m = grid.density[i] as f64 * h * h * h;
            for (f, w, _) in voxel_influences(weights, i) {
                let f = f as usize;
                let y = x - rest[f];
                let mw = m * w;
                let b = basis::values(d, y);
                let mo = &mut lm.moments[f];
                for r in 0..d {
                    for c in 0..d {
                        mo[r * d + c] += mw * b[r] * b[c];
                    }
                }
                for k in 1..4 {
                    mo[k * d + k] += mw * e;
                }
                lm.mass[f] += mw;
                lm.first[f] += y * mw;
                let yy = DMat3::from_cols(y * y.x, y * y.y, y * y.z) + DMat3::IDENTITY * e;
                let tr = yy.x_axis.x + yy.y_axis.y + yy.z_axis.z;
                lm.inertia[f] += (DMat3::IDENTITY * tr - yy) * mw;
            }
        }
        lm
    }

    /// Total mass `Σ_i m_i` (equals `∫ρ dV`).
    pub fn total(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Dense `ndof×ndof` block of frame `i` for orientation `r` (rigid).
    pub fn block(&self, i: usize, r: DMat3) -> Vec<f64> {
        let nd = self.ty.dofs();
        let mut b = vec![0.0; nd * nd];
        match self.ty {
            FrameType::Rigid => {
                let m = self.mass[i];
                let s = r * self.first[i];
                let ii = r * self.inertia[i] * r.transpose();
                let sx = skew(s);
                for a in 0..3 {
                    b[a * 6 + a] = m;
                    for c in 0..3 {
                        b[a * 6 + 3 + c] = -sx.col(c)[a];
                        b[(3 + a) * 6 + c] = sx.col(c)[a];
                        b[(3 + a) * 6 + 3 + c] = ii.col(c)[a];
                    }
                }
            }
            _ => {
                let d = self.ty.basis_len();
                let mo = &self.moments[i];
                for rr in 0..3 {
                    for c in 0..d {
                        for c2 in 0..d {
                            b[(rr * d + c) * nd + rr * d + c2] = mo[c * d + c2];
                        }
                    }
                }
            }
        }
        b
    }
}

/// `[v]×` with `[v]× u = v × u`.
pub fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}
