//! Keyframed rigid paths of obstacles (`[[obstacle.key]]`): translation and
//! rotation (degrees about x, y, z) linear in time between keys, held before the
//! first key and after the last.
//!
//! The rotation of Euler angles `(ax, ay, az)` is `Rz(az) · Ry(ay) · Rx(ax)`
//! (about x first, in the fixed world frame) and turns about the shape's pivot
//! ([`super::Shape::pivot`]), so `rotate` spins a shape in place and `translate`
//! moves it: `x(t) = pivot + translate + R (x_rest − pivot)`.

use crate::error::{Error, Result};
use glam::{DMat3, DVec3};

/// One key of a path: at `time` (s) the shape is translated by `translate` (m) and
/// rotated by `rotate` (degrees about x, y, z) from its rest placement.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Key {
    pub time: f64,
    #[serde(default)]
    pub translate: [f64; 3],
    #[serde(default)]
    pub rotate: [f64; 3],
}

/// A rigid transform `x ↦ pivot + translate + R (x − pivot)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    pub rotation: DMat3,
    pub translate: DVec3,
    pub pivot: DVec3,
}

impl Rigid {
    /// The identity about `pivot`.
    pub fn identity(pivot: [f64; 3]) -> Self {
        Rigid {
            rotation: DMat3::IDENTITY,
            translate: DVec3::ZERO,
            pivot: DVec3::from(pivot),
        }
    }

    /// Rest → world.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        (self.pivot + self.translate + self.rotation * (DVec3::from(p) - self.pivot)).to_array()
    }

    /// World → rest (the inverse of [`Rigid::apply`]).
    pub fn inverse_apply(&self, p: [f64; 3]) -> [f64; 3] {
        (self.pivot + self.rotation.transpose() * (DVec3::from(p) - self.pivot - self.translate))
            .to_array()
    }
}

/// Rotation matrix of Euler angles in degrees, `Rz · Ry · Rx`.
pub fn rotation_deg(r: [f64; 3]) -> DMat3 {
    let [x, y, z] = r.map(f64::to_radians);
    DMat3::from_rotation_z(z) * DMat3::from_rotation_y(y) * DMat3::from_rotation_x(x)
}

/// A keyframed path; no key means the shape stays at rest.
///
/// ```
/// use voxframe::collide::{Key, Path};
/// let p = Path::new(vec![
///     Key { time: 0.0, ..Default::default() },
///     Key { time: 1.0, translate: [0.0, -0.1, 0.0], rotate: [0.0, 0.0, 90.0] },
/// ]).unwrap();
/// let (t, r) = p.at(0.5);
/// assert!((t[1] + 0.05).abs() < 1e-12 && (r[2] - 45.0).abs() < 1e-12);
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Path {
    keys: Vec<Key>,
}

impl Path {
    /// Checks that times are finite and strictly increasing and values finite.
    pub fn new(keys: Vec<Key>) -> Result<Self> {
        for (i, k) in keys.iter().enumerate() {
            let finite =
                k.time.is_finite() && k.translate.iter().chain(&k.rotate).all(|v| v.is_finite());
            if !finite {
                return Err(Error::Model(format!("path key {i}: values must be finite")));
            }
            if i > 0 && k.time <= keys[i - 1].time {
                return Err(Error::Model(format!(
                    "path key {i}: time {} must be after the previous key's {}",
                    k.time,
                    keys[i - 1].time
                )));
            }
        }
        Ok(Path { keys })
    }

    pub fn keys(&self) -> &[Key] {
        &self.keys
    }

    /// Translation and Euler angles (degrees) at time `t`.
    pub fn at(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let k = &self.keys;
        match k.iter().position(|key| key.time > t) {
            None => k
                .last()
                .map_or(([0.0; 3], [0.0; 3]), |l| (l.translate, l.rotate)),
            Some(0) => (k[0].translate, k[0].rotate),
            Some(i) => {
                let (a, b) = (&k[i - 1], &k[i]);
                let s = (t - a.time) / (b.time - a.time);
                let lerp = |u: [f64; 3], v: [f64; 3]| [0, 1, 2].map(|j| u[j] + s * (v[j] - u[j]));
                (lerp(a.translate, b.translate), lerp(a.rotate, b.rotate))
            }
        }
    }

    /// The rigid transform at time `t` about `pivot`.
    pub fn transform(&self, t: f64, pivot: [f64; 3]) -> Rigid {
        let (tr, rot) = self.at(t);
        Rigid {
            rotation: rotation_deg(rot),
            translate: DVec3::from(tr),
            pivot: DVec3::from(pivot),
        }
    }

    /// Velocity of the transformed point `p` (world, at time `t`), by a central
    /// difference of the path over ±`h` (the path is piecewise linear, so this is
    /// exact away from keys for translation).
    pub fn velocity(&self, t: f64, pivot: [f64; 3], p: [f64; 3], h: f64) -> [f64; 3] {
        let rest = self.transform(t, pivot).inverse_apply(p);
        let a = self.transform(t - h, pivot).apply(rest);
        let b = self.transform(t + h, pivot).apply(rest);
        [0, 1, 2].map(|j| (b[j] - a[j]) / (2.0 * h))
    }
}
