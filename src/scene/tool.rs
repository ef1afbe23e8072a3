//! `[[tool]]`: a cutting tool, a kinematic obstacle (any `[[obstacle]]` shape
//! and `[[tool.key]]` path) that is a `"blade"`, which also removes material
//! where the contact pressure on it exceeds `threshold` (Pa), or a `"pusher"`,
//! which never cuts (see [`crate::cut`]).

use super::collision::ObstacleSpec;
use serde::{de::Error as _, Deserialize};

/// `[[tool]] kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ToolKind {
    Blade,
    Pusher,
}

/// One `[[tool]]`: `kind`, `threshold` (blades only) and the obstacle keys.
///
/// ```
/// let s = voxframe::scene::Scene::from_str(r#"
/// [volume]
/// shape = "box"
/// size = [0.1, 0.1, 0.1]
/// voxel = 0.01
/// [[tool]]
/// kind = "blade"
/// threshold = 2e4
/// shape = "box"
/// box = [[0.04, 0.1, -0.1], [0.05, 0.2, 0.2]]
/// [[tool.key]]
/// time = 1.0
/// translate = [0.0, -0.1, 0.0]
/// "#, "t.toml").unwrap();
/// assert_eq!(s.tools[0].threshold, Some(2e4));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ToolSpec {
    pub kind: ToolKind,
    /// Contact pressure (Pa) above which a blade cuts.
    pub threshold: Option<f64>,
    /// Shape and path, as for `[[obstacle]]`.
    pub body: ObstacleSpec,
}

impl<'de> Deserialize<'de> for ToolSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let mut t = toml::Table::deserialize(d)?;
        let kind = t
            .remove("kind")
            .ok_or_else(|| D::Error::custom("missing field `kind`"))?;
        let kind = ToolKind::deserialize(kind)
            .map_err(|_| D::Error::custom("kind: expected \"blade\" or \"pusher\""))?;
        let threshold = match t.remove("threshold") {
            None => None,
            Some(toml::Value::Float(x)) => Some(x),
            Some(toml::Value::Integer(i)) => Some(i as f64),
            Some(_) => return Err(D::Error::custom("threshold: expected a number (Pa)")),
        };
        let body = ObstacleSpec::deserialize(toml::Value::Table(t)).map_err(D::Error::custom)?;
        Ok(ToolSpec {
            kind,
            threshold,
            body,
        })
    }
}

impl ToolSpec {
    /// The blade's threshold rules, then the shape's: `(key, message)`.
    pub fn check(&self) -> std::result::Result<(), (String, String)> {
        match (self.kind, self.threshold) {
            (ToolKind::Blade, None) => {
                return Err(("threshold".into(), "a blade needs `threshold` (Pa)".into()))
            }
            (ToolKind::Blade, Some(t)) if !(t.is_finite() && t >= 0.0) => {
                return Err((
                    "threshold".into(),
                    format!("must be a finite pressure >= 0 Pa, got {t}"),
                ))
            }
            (ToolKind::Pusher, Some(_)) => {
                return Err((
                    "threshold".into(),
                    "a pusher never cuts: no `threshold`".into(),
                ))
            }
            _ => {}
        }
        self.body.check()
    }
}
