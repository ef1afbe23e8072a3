//! `[[obstacle]]` and `[collision]`: rigid kinematic obstacles on keyframed
//! paths, and the contact parameters (see [`crate::collide`]).

use super::de;
use crate::collide::{self, Key, Obstacle, Path, Shape};
use crate::error::Result;
use serde::Deserialize;
use std::path::PathBuf;

/// `[[obstacle]] shape`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleShape {
    Box,
    Sphere,
    Plane,
    Mesh,
}

/// One `[[obstacle]]`. Keys the shape does not use are refused.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    pub shape: ObstacleShape,
    /// box: `[[min], [max]]`.
    #[serde(default, rename = "box", deserialize_with = "de::opt_aabb")]
    pub bounds: Option<[[f64; 3]; 2]>,
    /// sphere: `center`, `radius`, `subdivisions` = 3.
    #[serde(default, deserialize_with = "de::opt_finite3")]
    pub center: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "de::opt_positive")]
    pub radius: Option<f64>,
    pub subdivisions: Option<u32>,
    /// plane: `point`, `normal` (outward), `extent` = 1 m.
    #[serde(default, deserialize_with = "de::opt_finite3")]
    pub point: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "de::opt_finite3")]
    pub normal: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "de::opt_positive")]
    pub extent: Option<f64>,
    /// mesh: a closed OBJ/STL, relative to the scene file.
    pub file: Option<PathBuf>,
    /// `[[obstacle.key]]`: `time`, `translate`, `rotate` (degrees about x, y, z).
    #[serde(default)]
    pub key: Vec<Key>,
}

impl ObstacleSpec {
    /// The keys this shape needs and the ones it may take, for [`Self::check`].
    fn keys(&self) -> (&'static [&'static str], &'static [&'static str]) {
        match self.shape {
            ObstacleShape::Box => (&["box"], &[]),
            ObstacleShape::Sphere => (&["center", "radius"], &["subdivisions"]),
            ObstacleShape::Plane => (&["point", "normal"], &["extent"]),
            ObstacleShape::Mesh => (&["file"], &[]),
        }
    }

    /// A missing or extraneous shape key, or bad key times: `(key, message)`.
    pub fn check(&self) -> std::result::Result<(), (String, String)> {
        let given = [
            ("box", self.bounds.is_some()),
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("subdivisions", self.subdivisions.is_some()),
            ("point", self.point.is_some()),
            ("normal", self.normal.is_some()),
            ("extent", self.extent.is_some()),
            ("file", self.file.is_some()),
        ];
        let (need, may) = self.keys();
        let shape = format!("{:?}", self.shape).to_lowercase();
        for (k, set) in given {
            if need.contains(&k) && !set {
                return Err((k.into(), format!("shape \"{shape}\" needs `{k}`")));
            }
            if set && !need.contains(&k) && !may.contains(&k) {
                return Err((k.into(), format!("shape \"{shape}\" does not use `{k}`")));
            }
        }
        if self.subdivisions.is_some_and(|s| s > 7) {
            return Err((
                "subdivisions".into(),
                "at most 7 (327 680 triangles)".into(),
            ));
        }
        if self.normal.is_some_and(|n| n.iter().all(|&c| c == 0.0)) {
            return Err(("normal".into(), "must not be zero".into()));
        }
        Path::new(self.key.clone()).map_err(|e| ("key".into(), e.to_string()))?;
        Ok(())
    }

    /// The obstacle, loading its mesh (`resolve` maps `file` to a path).
    pub fn build(&self, resolve: impl Fn(&std::path::Path) -> PathBuf) -> Result<Obstacle> {
        let shape = match self.shape {
            ObstacleShape::Box => {
                let [lo, hi] = self.bounds.unwrap_or([[0.0; 3], [0.1; 3]]);
                Shape::cuboid(lo, hi)?
            }
            ObstacleShape::Sphere => Shape::sphere(
                self.center.unwrap_or([0.0; 3]),
                self.radius.unwrap_or(0.05),
                self.subdivisions.unwrap_or(3),
            )?,
            ObstacleShape::Plane => Shape::plane(
                self.point.unwrap_or([0.0; 3]),
                self.normal.unwrap_or([0.0, 1.0, 0.0]),
                self.extent.unwrap_or(1.0),
            )?,
            ObstacleShape::Mesh => {
                let f = resolve(self.file.as_deref().unwrap_or(std::path::Path::new("")));
                let m = crate::mesh::load::load(&f)?;
                Shape::mesh(m, &f.display().to_string())?
            }
        };
        Ok(Obstacle::new(shape, Path::new(self.key.clone())?))
    }
}

/// `[collision]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollisionSpec {
    pub enabled: bool,
    /// Pixels along the longest side of each pair's overlap box.
    #[serde(deserialize_with = "de::count")]
    pub resolution: u32,
    /// Fragment slots per pixel; more crossings drop the pixel (counted).
    #[serde(deserialize_with = "de::count")]
    pub slots: u32,
    /// Penalty `K` of the energy `½ K V²` (N/m⁵); default [`default_stiffness`].
    #[serde(deserialize_with = "de::opt_positive")]
    pub stiffness: Option<f64>,
    /// Self-collision of one body (not built: refused when true).
    #[serde(rename = "self")]
    pub self_collision: bool,
    /// Redos of a step whose end state meets a contact the step did not
    /// press (detection at the step's end, `app::contact::ContactStage::settle`);
    /// 0 (default): detect once, ahead. 1 rests the CPU drop, but the redo's
    /// threshold decision flips on the GPU's f32 round-off, so the paths part
    /// (docs/collision.md, "Resting contact"): opt-in until that is solved.
    pub rounds: u32,
}

impl Default for CollisionSpec {
    fn default() -> Self {
        let p = collide::ldi::LdiParams::default();
        CollisionSpec {
            enabled: false,
            resolution: p.resolution,
            slots: p.slots,
            stiffness: None,
            self_collision: false,
            rounds: 0,
        }
    }
}

impl CollisionSpec {
    /// The narrow phase's parameters.
    pub fn ldi(&self) -> collide::ldi::LdiParams {
        collide::ldi::LdiParams {
            resolution: self.resolution,
            slots: self.slots,
        }
    }
}

/// The default penalty of a pair: `K = E / (v · A)` with `E` the Young's
/// modulus of the material the contact presses (per body, the mean over the
/// pressed surface vertices of their voxels' moduli, weighted by `|dV/dx|`;
/// the stiffer body's), `v` the voxel edge and `A = |dV/dx|` the pair's
/// contact area (the gradient's norm, at least one voxel face). A penetration
/// `δ` over the contact gives `V ≈ A δ` and a total force
/// `K V A = E A δ / v` (N): one voxel of penetration costs a pressure `E`,
/// the stress of a unit strain of the surface voxel layer. Units:
/// Pa / (m · m²) = N/m⁵, those of `K` in `½ K V²`.
pub fn default_stiffness(young: f64, voxel: f64, area: f64) -> f64 {
    young / (voxel * area.max(voxel * voxel))
}
