//! Frame transforms and their DOF updates.
//!
//! Every frame type exposes the same "A-form": a 3×d matrix `A_i` (row-major,
//! index `r*d + c`) mapping local basis values `y*` to world positions. Forces
//! and stiffness products are computed in A-form and projected onto the
//! frame's DOFs by [`FrameState::project`]; DOF changes are lifted to A-form by
//! [`FrameState::lift`]. For rigid frames `A_i = [t_i | R_i]`, a DOF change
//! `[δt, δθ]` lifts to `[δt | δθ × R_i]` and an A-form force `X` projects to
//! `[X₀, Σ_c R_c × X_c]` (force, torque).

use super::FrameType;
use glam::{DMat3, DQuat, DVec3};

/// Current transforms of all frames.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameState {
    pub ty: FrameType,
    /// Rest positions `x̄_i`.
    pub rest: Vec<DVec3>,
    /// A-form matrices, `3*d` per frame.
    pub a: Vec<f64>,
    /// Rigid frames: positions and orientations (unused otherwise).
    pub t: Vec<DVec3>,
    pub rot: Vec<DQuat>,
}

impl FrameState {
    /// All frames at rest.
    pub fn new(ty: FrameType, rest: &[DVec3]) -> Self {
        let d = ty.basis_len();
        let mut s = FrameState {
            ty,
            rest: rest.to_vec(),
            a: vec![0.0; rest.len() * 3 * d],
            t: rest.to_vec(),
            rot: vec![DQuat::IDENTITY; rest.len()],
        };
        for i in 0..rest.len() {
            s.set_frame_affine(i, DMat3::IDENTITY, DVec3::ZERO);
        }
        s
    }
    pub fn len(&self) -> usize {
        self.rest.len()
    }
    pub fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }
    /// Basis size d.
    pub fn d(&self) -> usize {
        self.ty.basis_len()
    }
    /// A-form of frame `i`.
    pub fn a_of(&self, i: usize) -> &[f64] {
        let n = 3 * self.d();
        &self.a[i * n..(i + 1) * n]
    }
    /// Rotation matrix of a rigid frame (identity otherwise).
    pub fn rotation(&self, i: usize) -> DMat3 {
        DMat3::from_quat(self.rot[i])
    }

    /// Gives frame `i` the global transform `p = M p̄ + c` (quadratic part 0).
    /// For rigid frames `M` must be a rotation (it is orthonormalised).
    pub fn set_frame_affine(&mut self, i: usize, m: DMat3, c: DVec3) {
        let d = self.d();
        let origin = m * self.rest[i] + c;
        let a = &mut self.a[i * 3 * d..(i + 1) * 3 * d];
        a.fill(0.0);
        for r in 0..3 {
            a[r * d] = origin[r];
            for k in 0..3 {
                a[r * d + 1 + k] = m.col(k)[r];
            }
        }
        if self.ty == FrameType::Rigid {
            self.t[i] = origin;
            self.rot[i] = DQuat::from_mat3(&m).normalize();
            self.refresh(i);
        }
    }

    /// Recomputes the A-form of rigid frame `i` from `t`, `rot`.
    fn refresh(&mut self, i: usize) {
        if self.ty != FrameType::Rigid {
            return;
        }
        let r = DMat3::from_quat(self.rot[i]);
        let a = &mut self.a[i * 12..(i + 1) * 12];
        for row in 0..3 {
            a[row * 4] = self.t[i][row];
            for k in 0..3 {
                a[row * 4 + 1 + k] = r.col(k)[row];
            }
        }
    }

    /// `q ← q + s·dq` for all frames. Rigid orientation: eq. 5.6,
    /// `q ← q + s/2 (ω, 0) ∘ q`, then renormalised.
    pub fn apply(&mut self, dq: &[f64], s: f64) {
        let n = self.ty.dofs();
        match self.ty {
            FrameType::Rigid => {
                for i in 0..self.len() {
                    let v = &dq[i * n..i * n + 6];
                    self.t[i] += DVec3::new(v[0], v[1], v[2]) * s;
                    let w = DQuat::from_xyzw(v[3] * s * 0.5, v[4] * s * 0.5, v[5] * s * 0.5, 0.0);
                    let q = self.rot[i];
                    self.rot[i] = (q + w * q).normalize();
                    self.refresh(i);
                }
            }
            _ => {
                for (a, d) in self.a.iter_mut().zip(dq) {
                    *a += s * d;
                }
            }
        }
    }

    /// `q ← q + s·dq` with the rotational part of affine / quadratic frames
    /// applied as an exact rotation (rigid frames: [`Self::apply`]). For frame
    /// `i` with linear part `L = QU` (polar) and rate `V` (columns 1..d of `A`,
    /// of `dq`), `Ω = skew(V_L Qᵀ)` is the spatial spin; the non-translation columns
    /// become `A_c ← R A_c + s (V_c − Ω A_c)` with `R = exp(sΩ)` (Rodrigues).
    /// A linear update `L + sΩL` of a spinning frame stretches it by
    /// `≈ (sω)²/2` per step, which a very stiff part (bone) turns into large
    /// spurious strain energy; the rotation does not. Returns each frame's `R`
    /// (identity for rigid frames), so callers can turn velocities with it.
    pub fn apply_rotating(&mut self, dq: &[f64], s: f64) -> Vec<DMat3> {
        const ROTATING_MIN_DET: f64 = 0.5;
        if self.ty == FrameType::Rigid {
            self.apply(dq, s);
            return vec![DMat3::IDENTITY; self.len()];
        }
        let d = self.d();
        let n = 3 * d;
        (0..self.len())
            .map(|i| {
                let a = &mut self.a[i * n..(i + 1) * n];
                let v = &dq[i * n..(i + 1) * n];
                let col = |m: &[f64], c: usize| DVec3::new(m[c], m[d + c], m[2 * d + c]);
                let l = DMat3::from_cols(col(a, 1), col(a, 2), col(a, 3));
                let vl = DMat3::from_cols(col(v, 1), col(v, 2), col(v, 3));
                // Spin from the polar rotation Q of L: skew(V Qᵀ) is Ω for a
                // rotating frame (V = ΩQ) and stays bounded when L nears
                // singularity (an inverse of L would not).
                let q = DMat3::from_quat(crate::material::polar::rotation(l, DQuat::IDENTITY));
                // Only frames whose linear part is a well-conditioned near-rotation
                // spin: a frame close to singular or inverted (thin regions of the
                // steak) has an unstable polar rotation, and turning it by a spin
                // taken from it diverged (demo steak, step 49). Those keep the
                // linear update. The test: det L ≥ ROTATING_MIN_DET · (‖L‖_F/√3)³.
                let scale = (l.x_axis.length_squared()
                    + l.y_axis.length_squared()
                    + l.z_axis.length_squared())
                    / 3.0;
                let well = l.determinant() >= ROTATING_MIN_DET * scale.powf(1.5);
                let (r, om) = if well && l.is_finite() && vl.is_finite() {
                    let w = vl * q.transpose();
                    let om = (w - w.transpose()) * 0.5;
                    let axis = DVec3::new(om.y_axis.z, om.z_axis.x, om.x_axis.y);
                    let th = axis.length() * s;
                    let r = if th > 1e-300 {
                        DMat3::from_axis_angle(axis / axis.length(), th)
                    } else {
                        DMat3::IDENTITY
                    };
                    (r, om)
                } else {
                    (DMat3::IDENTITY, DMat3::ZERO)
                };
                for row in 0..3 {
                    a[row * d] += s * v[row * d];
                }
                for c in 1..d {
                    let ac = col(a, c);
                    let nc = r * ac + (col(v, c) - om * ac) * s;
                    for row in 0..3 {
                        a[row * d + c] = nc[row];
                    }
                }
                r
            })
            .collect()
    }

    /// Lifts a DOF vector of frame `i` to an A-form change.
    pub fn lift(&self, i: usize, dq: &[f64], out: &mut [f64]) {
        match self.ty {
            FrameType::Rigid => {
                let r = self.rotation(i);
                let th = DVec3::new(dq[3], dq[4], dq[5]);
                for row in 0..3 {
                    out[row * 4] = dq[row];
                }
                for k in 0..3 {
                    let c = th.cross(r.col(k));
                    for row in 0..3 {
                        out[row * 4 + 1 + k] = c[row];
                    }
                }
            }
            _ => out.copy_from_slice(dq),
        }
    }

    /// Projects an A-form generalised force of frame `i` onto its DOFs.
    pub fn project(&self, i: usize, fa: &[f64], out: &mut [f64]) {
        match self.ty {
            FrameType::Rigid => {
                let r = self.rotation(i);
                let mut tau = DVec3::ZERO;
                for k in 0..3 {
                    let x = DVec3::new(fa[1 + k], fa[5 + k], fa[9 + k]);
                    tau += r.col(k).cross(x);
                }
                out[..3].copy_from_slice(&[fa[0], fa[4], fa[8]]);
                out[3..6].copy_from_slice(&tau.to_array());
            }
            _ => out.copy_from_slice(fa),
        }
    }
}
