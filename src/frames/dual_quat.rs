//! Dual-quaternion blending of rigid frames (eq. 5.2-5.3, annex 3).
//!
//! Each frame's rest-to-current transform `x ↦ R_i x + τ_i`, `τ_i = t_i − R_i x̄_i`
//! (the product `q_i ∘ q̄_i⁻¹` of eq. 5.3), is a unit dual quaternion
//! `(r_i, ½ τ_i ∘ r_i)`. They are blended with the (locally linear) weights,
//! sign-aligned to the first influence, normalised (annex formula) and applied:
//! `p = R(b') p̄ + t(b')`.
//!
//! Derivatives — `F` (eq. 5.10), the Jacobian `J_i` (eq. 5.8) and `∂F/∂q_i` — are
//! computed by nested forward-mode dual numbers over this same function: exact
//! to rounding, equivalent to the annex's hand-expanded Q, N, W, L operators
//! but without transcribing them.

use super::state::FrameState;
use glam::{DMat3, DVec3};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Minimal scalar for forward-mode differentiation.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn c(v: f64) -> Self;
    fn sqrt(self) -> Self;
    fn val(self) -> f64;
}
impl Scalar for f64 {
    fn c(v: f64) -> Self {
        v
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn val(self) -> f64 {
        self
    }
}

/// Dual number `re + ε du`.
#[derive(Clone, Copy, Debug)]
pub struct Dual<T> {
    pub re: T,
    pub du: T,
}
impl<T: Scalar> Add for Dual<T> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Dual {
            re: self.re + o.re,
            du: self.du + o.du,
        }
    }
}
impl<T: Scalar> Sub for Dual<T> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Dual {
            re: self.re - o.re,
            du: self.du - o.du,
        }
    }
}
impl<T: Scalar> Mul for Dual<T> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Dual {
            re: self.re * o.re,
            du: self.du * o.re + self.re * o.du,
        }
    }
}
impl<T: Scalar> Div for Dual<T> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let re = self.re / o.re;
        Dual {
            re,
            du: (self.du - re * o.du) / o.re,
        }
    }
}
impl<T: Scalar> Neg for Dual<T> {
    type Output = Self;
    fn neg(self) -> Self {
        Dual {
            re: -self.re,
            du: -self.du,
        }
    }
}
impl<T: Scalar> Scalar for Dual<T> {
    fn c(v: f64) -> Self {
        Dual {
            re: T::c(v),
            du: T::c(0.0),
        }
    }
    fn sqrt(self) -> Self {
        let re = self.re.sqrt();
        Dual {
            re,
            du: self.du / (re * T::c(2.0)),
        }
    }
    fn val(self) -> f64 {
        self.re.val()
    }
}

type Q<S> = [S; 4]; // x, y, z, w

fn qmul<S: Scalar>(a: Q<S>, b: Q<S>) -> Q<S> {
    [
        a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
        a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
        a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
        a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
    ]
}
fn conj<S: Scalar>(a: Q<S>) -> Q<S> {
    [-a[0], -a[1], -a[2], a[3]]
}
fn rotate<S: Scalar>(q: Q<S>, v: [S; 3]) -> [S; 3] {
    let r = qmul(qmul(q, [v[0], v[1], v[2], S::c(0.0)]), conj(q));
    [r[0], r[1], r[2]]
}

/// One frame's input to the blend: position, orientation, rest position.
#[derive(Clone, Copy)]
pub struct DqFrame<S> {
    pub t: [S; 3],
    pub rot: Q<S>,
    pub rest: [f64; 3],
}

/// Blended position at `x` with weights `w_i + ∇w_i·(x − xs)` (eq. 5.2-5.3).
pub fn blend<S: Scalar>(
    x: [S; 3],
    xs: DVec3,
    infl: &[(f64, DVec3)],
    frames: &[DqFrame<S>],
) -> [S; 3] {
    let z = S::c(0.0);
    let mut b0 = [z; 4];
    let mut be = [z; 4];
    let ref_rot = frames[0].rot;
    for ((w, g), f) in infl.iter().zip(frames) {
        let wx = S::c(*w)
            + S::c(g.x) * (x[0] - S::c(xs.x))
            + S::c(g.y) * (x[1] - S::c(xs.y))
            + S::c(g.z) * (x[2] - S::c(xs.z));
        let dot = (0..4)
            .map(|k| f.rot[k].val() * ref_rot[k].val())
            .sum::<f64>();
        let sgn = S::c(if dot < 0.0 { -1.0 } else { 1.0 });
        let rr = rotate(f.rot, f.rest.map(S::c));
        let tau = [f.t[0] - rr[0], f.t[1] - rr[1], f.t[2] - rr[2], z];
        let dual = qmul(tau, f.rot);
        for k in 0..4 {
            b0[k] = b0[k] + sgn * wx * f.rot[k];
            be[k] = be[k] + sgn * wx * S::c(0.5) * dual[k];
        }
    }
    let n2 = b0[0] * b0[0] + b0[1] * b0[1] + b0[2] * b0[2] + b0[3] * b0[3];
    let n = n2.sqrt();
    let d0e = b0[0] * be[0] + b0[1] * be[1] + b0[2] * be[2] + b0[3] * be[3];
    let r = b0.map(|v| v / n);
    let mut e = [z; 4];
    for k in 0..4 {
        e[k] = be[k] / n - d0e / (n2 * n) * b0[k];
    }
    let tq = qmul(e, conj(r));
    let rx = rotate(r, x);
    [
        rx[0] + S::c(2.0) * tq[0],
        rx[1] + S::c(2.0) * tq[1],
        rx[2] + S::c(2.0) * tq[2],
    ]
}

fn frames_of<S: Scalar>(
    state: &FrameState,
    ids: &[u32],
    seed: impl Fn(usize, usize) -> S,
) -> Vec<DqFrame<S>> {
    ids.iter()
        .enumerate()
        .map(|(j, &f)| {
            let f = f as usize;
            let t = state.t[f];
            let q = state.rot[f];
            // DOF perturbation: t + δt, rot + ½ (δθ, 0) ∘ rot.
            let dth = [seed(j, 3), seed(j, 4), seed(j, 5)];
            let base = [S::c(q.x), S::c(q.y), S::c(q.z), S::c(q.w)];
            let dq = qmul([dth[0], dth[1], dth[2], S::c(0.0)], base);
            let rot = [0, 1, 2, 3].map(|k| base[k] + S::c(0.5) * dq[k]);
            DqFrame {
                t: [
                    S::c(t.x) + seed(j, 0),
                    S::c(t.y) + seed(j, 1),
                    S::c(t.z) + seed(j, 2),
                ],
                rot,
                rest: state.rest[f].to_array(),
            }
        })
        .collect()
}

/// Blended position of rest point `x` (weights taken as constant there).
pub fn position(state: &FrameState, x: DVec3, infl: &[(u32, f64)]) -> DVec3 {
    let ids: Vec<u32> = infl.iter().map(|i| i.0).collect();
    let wl: Vec<(f64, DVec3)> = infl.iter().map(|i| (i.1, DVec3::ZERO)).collect();
    let fr = frames_of::<f64>(state, &ids, |_, _| 0.0);
    DVec3::from_array(blend(x.to_array(), x, &wl, &fr))
}

/// Jacobian columns `∂p/∂q_jk` (6 per influence) at rest point `x`.
pub fn jacobian(state: &FrameState, x: DVec3, infl: &[(u32, f64)]) -> Vec<[DVec3; 6]> {
    let ids: Vec<u32> = infl.iter().map(|i| i.0).collect();
    let wl: Vec<(f64, DVec3)> = infl.iter().map(|i| (i.1, DVec3::ZERO)).collect();
    (0..ids.len())
        .map(|j| {
            let mut cols = [DVec3::ZERO; 6];
            for (k, col) in cols.iter_mut().enumerate() {
                let fr = frames_of::<Dual<f64>>(state, &ids, |jj, kk| Dual {
                    re: 0.0,
                    du: if jj == j && kk == k { 1.0 } else { 0.0 },
                });
                let xd = x.to_array().map(Dual::<f64>::c);
                let p = blend(xd, x, &wl, &fr);
                *col = DVec3::new(p[0].du, p[1].du, p[2].du);
            }
            cols
        })
        .collect()
}

/// `F` and `∂F/∂q_jk` at sample `xs` with influences `(frame, w, ∇w)`.
pub fn deformation(
    state: &FrameState,
    xs: DVec3,
    infl: &[(u32, f64, DVec3)],
) -> (DMat3, Vec<[DMat3; 6]>) {
    type D2 = Dual<Dual<f64>>;
    let ids: Vec<u32> = infl.iter().map(|i| i.0).collect();
    let wl: Vec<(f64, DVec3)> = infl.iter().map(|i| (i.1, i.2)).collect();
    let mut f = DMat3::ZERO;
    let mut df = vec![[DMat3::ZERO; 6]; ids.len()];
    for c in 0..3 {
        let x: [D2; 3] = [0, 1, 2].map(|a| Dual {
            re: Dual { re: xs[a], du: 0.0 },
            du: Dual {
                re: if a == c { 1.0 } else { 0.0 },
                du: 0.0,
            },
        });
        for j in 0..ids.len() {
            for k in 0..6 {
                let fr = frames_of::<D2>(state, &ids, |jj, kk| Dual {
                    re: Dual {
                        re: 0.0,
                        du: if jj == j && kk == k { 1.0 } else { 0.0 },
                    },
                    du: Dual { re: 0.0, du: 0.0 },
                });
                let p = blend(x, xs, &wl, &fr);
                let fcol = DVec3::new(p[0].du.re, p[1].du.re, p[2].du.re);
                let dcol = DVec3::new(p[0].du.du, p[1].du.du, p[2].du.du);
                if j == 0 && k == 0 {
                    *f.col_mut(c) = fcol;
                }
                *df[j][k].col_mut(c) = dcol;
            }
        }
    }
    (f, df)
}
