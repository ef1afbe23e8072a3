//! Configurations of the bench matrix: a model family plus the model keys it
//! sets on a scene, and the backend it runs on.

use crate::scene::{
    Blending, FrameType, IntegrationPoints, MaterialLaw, ModelKind, Scene, StrainMeasure,
};
use serde::Serialize;

/// A model family: one curve in the speed-vs-error picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    Hexfem,
    FramesRigid,
    FramesAffine,
    FramesQuadratic,
}

impl Family {
    pub fn name(self) -> &'static str {
        match self {
            Family::Hexfem => "hexfem",
            Family::FramesRigid => "frames-rigid",
            Family::FramesAffine => "frames-affine",
            Family::FramesQuadratic => "frames-quadratic",
        }
    }
    pub fn of_frame_type(t: FrameType) -> Family {
        match t {
            FrameType::Rigid => Family::FramesRigid,
            FrameType::Affine => Family::FramesAffine,
            FrameType::Quadratic => Family::FramesQuadratic,
        }
    }
}

/// Where a configuration runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    Cpu,
    Gpu,
}

/// One point of the matrix: the `[model]` keys it sets.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Config {
    pub family: Family,
    pub backend: Backend,
    /// Hexfem coarsenings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub levels: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<u32>,
    /// A count, or "voxels".
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integration_points: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blending: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strain: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law: Option<String>,
    /// Frames: enhanced assumed strain (`[model] enhanced_strain`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub enhanced: bool,
}

impl Config {
    pub fn hexfem(levels: u32, backend: Backend) -> Config {
        Config {
            family: Family::Hexfem,
            backend,
            levels: Some(levels),
            frames: None,
            integration_points: None,
            blending: None,
            strain: None,
            law: None,
            enhanced: false,
        }
    }

    /// A frame configuration (the model keys of `[model] kind = "frames"`).
    #[allow(clippy::too_many_arguments)]
    pub fn frames(
        frame_type: FrameType,
        frames: u32,
        ip: IntegrationPoints,
        blending: Blending,
        strain: StrainMeasure,
        law: MaterialLaw,
        backend: Backend,
    ) -> Config {
        Config {
            family: Family::of_frame_type(frame_type),
            backend,
            levels: None,
            frames: Some(frames),
            integration_points: Some(match ip {
                IntegrationPoints::Count(n) => n.to_string(),
                IntegrationPoints::Voxels => "voxels".into(),
            }),
            blending: Some(snake(&format!("{blending:?}"))),
            strain: Some(snake(&format!("{strain:?}"))),
            law: Some(snake(&format!("{law:?}"))),
            enhanced: false,
        }
    }

    /// The same configuration with enhanced assumed strain.
    pub fn with_enhanced(mut self) -> Config {
        self.enhanced = true;
        self
    }

    /// A short label, e.g. `hexfem L2 gpu` or `frames-affine n8 ip40 linear corotational hooke cpu`.
    pub fn label(&self) -> String {
        let mut s = self.family.name().to_string();
        if let Some(l) = self.levels {
            s += &format!(" L{l}");
        }
        if let Some(n) = self.frames {
            s += &format!(" n{n}");
        }
        if let Some(ip) = &self.integration_points {
            s += &format!(" ip:{ip}");
        }
        for x in [&self.blending, &self.strain, &self.law]
            .into_iter()
            .flatten()
        {
            s += &format!(" {x}");
        }
        if self.enhanced {
            s += " eas";
        }
        s += match self.backend {
            Backend::Cpu => " cpu",
            Backend::Gpu => " gpu",
        };
        s
    }

    /// The curve this configuration belongs to: family and backend.
    pub fn curve(&self) -> String {
        format!(
            "{}/{}",
            self.family.name(),
            match self.backend {
                Backend::Cpu => "cpu",
                Backend::Gpu => "gpu",
            }
        )
    }

    /// `scene` with this configuration's model keys.
    pub fn apply(&self, scene: &Scene) -> Scene {
        let mut s = scene.clone();
        let m = &mut s.model;
        m.budget_ms = None;
        m.target_error = None;
        match self.family {
            Family::Hexfem => {
                m.kind = ModelKind::Hexfem;
                m.levels = self.levels.unwrap_or(0);
                m.strain = Some(StrainMeasure::Corotational);
            }
            f => {
                m.kind = ModelKind::Frames;
                m.frame_type = match f {
                    Family::FramesRigid => FrameType::Rigid,
                    Family::FramesQuadratic => FrameType::Quadratic,
                    _ => FrameType::Affine,
                };
                if let Some(n) = self.frames {
                    m.frames = n.max(s.frames.len() as u32);
                }
                m.integration_points = match self.integration_points.as_deref() {
                    Some("voxels") => IntegrationPoints::Voxels,
                    Some(n) => n.parse().map(IntegrationPoints::Count).unwrap_or_default(),
                    None => m.integration_points,
                };
                m.blending = match self.blending.as_deref() {
                    Some("dual_quaternion") => Blending::DualQuaternion,
                    Some(_) => Blending::Linear,
                    None => m.blending,
                };
                m.strain = match self.strain.as_deref() {
                    Some("corotational") => Some(StrainMeasure::Corotational),
                    Some(_) => Some(StrainMeasure::GreenLagrange),
                    None => m.strain,
                };
                m.enhanced_strain = Some(self.enhanced);
                m.law = match self.law.as_deref() {
                    Some("svk") => MaterialLaw::Svk,
                    Some("neo_hookean") => MaterialLaw::NeoHookean,
                    Some("mooney_rivlin") => MaterialLaw::MooneyRivlin,
                    Some(_) => MaterialLaw::Hooke,
                    None => m.law,
                };
            }
        }
        s
    }
}

/// `DualQuaternion` -> `dual_quaternion`.
fn snake(s: &str) -> String {
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if c.is_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.extend(c.to_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// The hexfem part of the matrix: levels 0..=3 on each backend.
pub fn hexfem_matrix(backends: &[Backend]) -> Vec<Config> {
    backends
        .iter()
        .flat_map(|&b| (0..=3).map(move |l| Config::hexfem(l, b)))
        .collect()
}

/// The frame part of the matrix (used when the frame model is available).
/// Quick: affine frames at three counts with counted and per-voxel integration,
/// one rigid linear-vs-dual-quaternion pair, one quadratic; full adds counts,
/// strain measures and laws.
pub fn frames_matrix(quick: bool, backends: &[Backend]) -> Vec<Config> {
    use IntegrationPoints::{Count, Voxels};
    let mut out = Vec::new();
    let counts: &[u32] = if quick { &[4, 8, 16] } else { &[4, 8, 16, 32] };
    for &b in backends {
        for &n in counts {
            for ip in [Count(2 * n), Count(6 * n), Voxels] {
                out.push(Config::frames(
                    FrameType::Affine,
                    n,
                    ip,
                    Blending::Linear,
                    StrainMeasure::Corotational,
                    MaterialLaw::Hooke,
                    b,
                ));
            }
        }
        for bl in [Blending::Linear, Blending::DualQuaternion] {
            out.push(Config::frames(
                FrameType::Rigid,
                8,
                Count(48),
                bl,
                StrainMeasure::Corotational,
                MaterialLaw::Hooke,
                b,
            ));
        }
        {
            // Enhanced assumed strain: the Poisson-locking remedy, per voxel
            // (the scene defaults' combination, both backends) and, on the
            // CPU, on counted points.
            for &n in counts {
                let ips = if b == Backend::Cpu {
                    vec![Voxels, Count(6 * n)]
                } else {
                    vec![Voxels]
                };
                for ip in ips {
                    out.push(
                        Config::frames(
                            FrameType::Affine,
                            n,
                            ip,
                            Blending::Linear,
                            StrainMeasure::Corotational,
                            MaterialLaw::Hooke,
                            b,
                        )
                        .with_enhanced(),
                    );
                }
            }
        }
        out.push(Config::frames(
            FrameType::Quadratic,
            8,
            Count(48),
            Blending::Linear,
            StrainMeasure::Corotational,
            MaterialLaw::Hooke,
            b,
        ));
        if !quick {
            for (st, law) in [
                (StrainMeasure::GreenLagrange, MaterialLaw::Hooke),
                (StrainMeasure::GreenLagrange, MaterialLaw::NeoHookean),
                (StrainMeasure::GreenLagrange, MaterialLaw::MooneyRivlin),
            ] {
                out.push(Config::frames(
                    FrameType::Affine,
                    8,
                    Count(48),
                    Blending::Linear,
                    st,
                    law,
                    b,
                ));
            }
        }
    }
    out
}
