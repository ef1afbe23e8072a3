//! The scene's sections, as read from TOML. Every key and its default is listed in
//! the [module docs](super).

use super::de;
use crate::voxel::Material;
use serde::{Deserialize, Deserializer};
use std::path::PathBuf;

/// How the voxel map is made (`[volume] shape`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VolumeShape {
    #[default]
    Box,
    Sphere,
    Cylinder,
    File,
    Meshes,
}

impl VolumeShape {
    pub fn name(self) -> &'static str {
        match self {
            VolumeShape::Box => "box",
            VolumeShape::Sphere => "sphere",
            VolumeShape::Cylinder => "cylinder",
            VolumeShape::File => "file",
            VolumeShape::Meshes => "meshes",
        }
    }
}

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    X,
    Y,
    #[default]
    Z,
}

impl Axis {
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One closed mesh of `shape = "meshes"`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    /// OBJ or STL file, relative to the scene file.
    pub path: PathBuf,
    /// Label of the voxels inside (>= 1); default: position in the list + 1.
    #[serde(default, deserialize_with = "de::opt_label")]
    pub label: Option<u32>,
}

/// `[volume]`. Shape-specific keys are optional; a key the shape does not use is refused.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VolumeSpec {
    pub shape: VolumeShape,
    #[serde(deserialize_with = "de::opt_size3")]
    pub size: Option<[f64; 3]>,
    #[serde(deserialize_with = "de::opt_finite3")]
    pub center: Option<[f64; 3]>,
    #[serde(deserialize_with = "de::opt_positive")]
    pub radius: Option<f64>,
    #[serde(deserialize_with = "de::opt_positive")]
    pub height: Option<f64>,
    pub axis: Option<Axis>,
    pub file: Option<PathBuf>,
    #[serde(deserialize_with = "de::opt_positive")]
    pub voxel: Option<f64>,
    pub mesh: Vec<MeshSpec>,
    #[serde(deserialize_with = "de::count_usize")]
    pub max_voxels: usize,
}

impl Default for VolumeSpec {
    fn default() -> Self {
        VolumeSpec {
            shape: VolumeShape::Box,
            size: None,
            center: None,
            radius: None,
            height: None,
            axis: None,
            file: None,
            voxel: None,
            mesh: Vec::new(),
            max_voxels: 64_000_000,
        }
    }
}

impl VolumeSpec {
    /// Box size (m), default 0.1 m cube.
    pub fn size(&self) -> [f64; 3] {
        self.size.unwrap_or([0.1; 3])
    }
    /// Sphere/cylinder centre, default the origin.
    pub fn center(&self) -> [f64; 3] {
        self.center.unwrap_or([0.0; 3])
    }
    /// Sphere/cylinder radius, default 0.05 m.
    pub fn radius(&self) -> f64 {
        self.radius.unwrap_or(0.05)
    }
    /// Cylinder height, default 0.1 m.
    pub fn height(&self) -> f64 {
        self.height.unwrap_or(0.1)
    }
    /// Cylinder axis, default z.
    pub fn axis(&self) -> Axis {
        self.axis.unwrap_or_default()
    }
    /// Voxel edge (m), default 0.01 m (unused by `file`, whose spacing is the image's).
    pub fn voxel(&self) -> f64 {
        self.voxel.unwrap_or(0.01)
    }
}

/// `[[material.label]]`: the material of the voxels carrying a label. Omitted
/// properties come from the default `[material]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelMaterial {
    #[serde(deserialize_with = "de::label")]
    pub value: u32,
    #[serde(default, deserialize_with = "de::opt_young")]
    pub young: Option<f64>,
    #[serde(default, deserialize_with = "de::opt_poisson")]
    pub poisson: Option<f64>,
    #[serde(default, deserialize_with = "de::opt_density")]
    pub density: Option<f64>,
    /// Near-rigid part: its modulus is raised to at least `10 × shape.rigid_ratio × E_min`.
    #[serde(default)]
    pub rigid: bool,
}

/// `[material]`: the default material plus the label table and region overrides.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialSpec {
    #[serde(deserialize_with = "de::young")]
    pub young: f64,
    #[serde(deserialize_with = "de::poisson")]
    pub poisson: f64,
    #[serde(deserialize_with = "de::density")]
    pub density: f64,
    pub label: Vec<LabelMaterial>,
    pub region: Vec<super::MaterialRegion>,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        let m = Material::default();
        MaterialSpec {
            young: m.young,
            poisson: m.poisson,
            density: m.density,
            label: Vec::new(),
            region: Vec::new(),
        }
    }
}

impl MaterialSpec {
    /// The default material.
    pub fn default_material(&self) -> Material {
        Material {
            density: self.density,
            young: self.young,
            poisson: self.poisson,
        }
    }
    /// The material of `label`: its table entry (gaps filled by the default), else the default.
    pub fn of_label(&self, label: u32) -> Material {
        let d = self.default_material();
        match self.label.iter().find(|l| l.value == label) {
            Some(l) => Material {
                density: l.density.unwrap_or(d.density),
                young: l.young.unwrap_or(d.young),
                poisson: l.poisson.unwrap_or(d.poisson),
            },
            None => d,
        }
    }
    /// Labels marked `rigid = true`.
    pub fn rigid_labels(&self) -> Vec<u32> {
        self.label
            .iter()
            .filter(|l| l.rigid)
            .map(|l| l.value)
            .collect()
    }
}

/// `[model] kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    #[default]
    Frames,
    Hexfem,
}

/// `[model] frame_type`: rigid (6 DOF), affine (12), quadratic (30).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameType {
    Rigid,
    #[default]
    Affine,
    Quadratic,
}

/// `[model] blending`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Blending {
    #[default]
    Linear,
    DualQuaternion,
}

/// `[model] strain`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainMeasure {
    #[default]
    GreenLagrange,
    Corotational,
}

/// `[model] law`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaterialLaw {
    #[default]
    Hooke,
    Svk,
    NeoHookean,
    MooneyRivlin,
}

/// `[model] integration_points`: a count (>= 1) or `"voxels"` (one per voxel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegrationPoints {
    Count(u32),
    Voxels,
}

impl Default for IntegrationPoints {
    /// One sample per voxel: the only integration measured to converge under
    /// refinement of the frames (docs/bench/frames_accuracy.md).
    fn default() -> Self {
        IntegrationPoints::Voxels
    }
}

impl<'de> Deserialize<'de> for IntegrationPoints {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = IntegrationPoints;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an integer >= 1 or \"voxels\"")
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
                match u32::try_from(v) {
                    Ok(n) if n >= 1 => Ok(IntegrationPoints::Count(n)),
                    _ => Err(E::custom(format!(
                        "must be an integer >= 1 or \"voxels\", got {v}"
                    ))),
                }
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
                self.visit_i64(i64::try_from(v).unwrap_or(-1))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                if v == "voxels" {
                    Ok(IntegrationPoints::Voxels)
                } else {
                    Err(E::custom(format!(
                        "must be an integer >= 1 or \"voxels\", got \"{v}\""
                    )))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// `[model]`: which simulation model and its discretisation.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelSpec {
    pub kind: ModelKind,
    /// Total frame count, user `[[frame]]`s included.
    #[serde(deserialize_with = "de::count")]
    pub frames: u32,
    pub frame_type: FrameType,
    pub blending: Blending,
    pub integration_points: IntegrationPoints,
    /// `None`: the model's default ([`ModelSpec::strain_or_default`]).
    pub strain: Option<StrainMeasure>,
    pub law: MaterialLaw,
    /// Hexahedral FEM coarsenings (0 = one element per voxel).
    pub levels: u32,
    /// Hexfem coarse elements: trilinear, or with condensed incompatible modes
    /// that bend (`fem::coarse`).
    pub coarse: crate::fem::CoarseElement,
    #[serde(deserialize_with = "de::opt_positive")]
    pub budget_ms: Option<f64>,
    #[serde(deserialize_with = "de::opt_positive")]
    pub target_error: Option<f64>,
    /// `k` of the volume term `k/2 (J-1)^2` (Pa).
    #[serde(deserialize_with = "de::opt_non_negative")]
    pub volume_stiffness: Option<f64>,
    /// Frames: enhanced assumed strain against Poisson locking of affine
    /// cross-sections (`frames::enhanced`); counted or per-voxel integration points,
    /// linear blending; corotational Hooke (CPU and GPU) or Green-Lagrange svk /
    /// neo_hookean / mooney_rivlin (CPU). `None`: [`ModelSpec::enhanced_or_default`].
    pub enhanced_strain: Option<bool>,
    /// Frames, per-voxel integration: samples per voxel, 1 or 4
    /// (`frames::integration::voxel_rule`). `None`: 4.
    pub voxel_samples: Option<u32>,
}

impl Default for ModelSpec {
    fn default() -> Self {
        ModelSpec {
            kind: ModelKind::Frames,
            frames: 9,
            frame_type: FrameType::Affine,
            blending: Blending::Linear,
            integration_points: IntegrationPoints::default(),
            strain: None,
            law: MaterialLaw::Hooke,
            levels: 0,
            coarse: Default::default(),
            budget_ms: None,
            target_error: None,
            volume_stiffness: None,
            enhanced_strain: None,
            voxel_samples: None,
        }
    }
}

impl ModelSpec {
    /// The strain measure used: the scene's, or the model's default, so that a
    /// scene without `strain` runs with any kind and level: Green-Lagrange for
    /// frames and fine hexfem (`levels = 0`, St Venant-Kirchhoff), corotational
    /// for coarse hexfem (condensed matrices are linear ones).
    pub fn strain_or_default(&self) -> StrainMeasure {
        match (self.strain, self.kind) {
            (Some(s), _) => s,
            (None, ModelKind::Hexfem) if self.levels > 0 => StrainMeasure::Corotational,
            (None, ModelKind::Frames) if self.law == MaterialLaw::Hooke => {
                StrainMeasure::Corotational
            }
            (None, _) => StrainMeasure::GreenLagrange,
        }
    }
    /// Samples per voxel of per-voxel frame integration: the scene's, else 4
    /// (the degree-2 rule: one sample per voxel was 6% too soft in bending
    /// with 4 voxels across a beam, docs/bench/frames_accuracy.md).
    pub fn voxel_samples_or_default(&self) -> u32 {
        self.voxel_samples.unwrap_or(4)
    }
    /// Enhanced strain: the scene's, else on exactly where it was measured to
    /// converge: per-voxel integration of affine or quadratic frames, linear
    /// blending, and corotational Hooke with no volume term (both backends)
    /// or Green-Lagrange St Venant-Kirchhoff (no volume term) or neo-Hookean
    /// (CPU only: the GPU refuses these in one line); with counted points it
    /// is spuriously soft (docs/bench/frames_accuracy.md).
    pub fn enhanced_or_default(&self) -> bool {
        let hooke = matches!(self.law, MaterialLaw::Hooke | MaterialLaw::Svk);
        let law_ok = match self.strain_or_default() {
            StrainMeasure::Corotational => self.law == MaterialLaw::Hooke,
            StrainMeasure::GreenLagrange => hooke || self.law == MaterialLaw::NeoHookean,
        };
        self.enhanced_strain.unwrap_or(
            self.integration_points == IntegrationPoints::Voxels
                && self.frame_type != FrameType::Rigid
                && self.blending == Blending::Linear
                && law_ok
                && (self.volume_stiffness.is_none() || !hooke),
        )
    }
}

/// `[shape] kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    Voronoi,
    Harmonic,
    #[default]
    Border,
}

/// `[shape] distance`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistanceMethod {
    #[default]
    Dijkstra,
    FastMarching,
}

/// `[shape]`: shape functions and frame placement.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShapeSpec {
    pub kind: ShapeKind,
    pub subdivisions: u32,
    #[serde(deserialize_with = "de::count")]
    pub max_influences: u32,
    pub distance: DistanceMethod,
    pub lloyd_iterations: u32,
    #[serde(deserialize_with = "de::positive")]
    pub rigid_ratio: f64,
    /// Frame placement: `cvt` (farthest point + Lloyd) or `medial` (the same,
    /// held to the medial axis of thick parts, `sampling::medial`).
    pub placement: Placement,
}

/// `[shape] placement`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    Cvt,
    #[default]
    Medial,
}

impl Default for ShapeSpec {
    fn default() -> Self {
        // Border weights on medially placed frames: the only automatic shape
        // functions measured to converge (docs/bench/frames_accuracy.md).
        ShapeSpec {
            kind: ShapeKind::default(),
            subdivisions: 1,
            max_influences: 4,
            distance: DistanceMethod::Dijkstra,
            lloyd_iterations: 10,
            rigid_ratio: 100.0,
            placement: Placement::default(),
        }
    }
}

/// `[[frame]]`: a user frame, kept fixed by placement.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameSpec {
    #[serde(deserialize_with = "de::finite3")]
    pub point: [f64; 3],
}

/// `[solver] mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverMode {
    #[default]
    Dynamic,
    Static,
}

/// `[solver]`: time stepping and the linear/non-linear solvers.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolverSpec {
    pub mode: SolverMode,
    #[serde(deserialize_with = "de::positive")]
    pub dt: f64,
    #[serde(deserialize_with = "de::count")]
    pub steps: u32,
    #[serde(deserialize_with = "de::finite3")]
    pub gravity: [f64; 3],
    #[serde(deserialize_with = "de::non_negative")]
    pub rayleigh_mass: f64,
    #[serde(deserialize_with = "de::non_negative")]
    pub rayleigh_stiffness: f64,
    #[serde(deserialize_with = "de::count")]
    pub cg_iterations: u32,
    /// Relative CG residual; `0` is a fixed budget of exactly `cg_iterations`.
    #[serde(deserialize_with = "de::non_negative")]
    pub cg_tolerance: f64,
    #[serde(deserialize_with = "de::count")]
    pub newton_iterations: u32,
    #[serde(deserialize_with = "de::count")]
    pub load_steps: u32,
    #[serde(deserialize_with = "de::positive")]
    pub residual_tolerance: f64,
    /// Dynamic steps: Newton iterations per step at most (1 = linearly
    /// implicit). Used by hexfem; see `solve::EulerParams::newton_iterations`.
    #[serde(deserialize_with = "de::count")]
    pub step_newton_iterations: u32,
    /// Dynamic steps: stop Newton when the backward-Euler residual is below this
    /// fraction of its first value.
    #[serde(deserialize_with = "de::positive")]
    pub step_newton_tolerance: f64,
    /// Write output every N steps (0 = only at the end).
    pub every: u32,
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            mode: SolverMode::Dynamic,
            dt: 0.01,
            steps: 200,
            gravity: [0.0, -9.81, 0.0],
            rayleigh_mass: 0.0,
            rayleigh_stiffness: 0.0,
            cg_iterations: 200,
            cg_tolerance: 1e-6,
            newton_iterations: 20,
            load_steps: 1,
            residual_tolerance: 1e-6,
            step_newton_iterations: 4,
            step_newton_tolerance: 1e-3,
            every: 0,
        }
    }
}

/// `[surface]`: an optional mesh skinned onto the model, and the smoothing of the
/// marching-cubes visual mesh.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceSpec {
    pub file: Option<PathBuf>,
    pub smooth_iterations: u32,
}

impl Default for SurfaceSpec {
    fn default() -> Self {
        SurfaceSpec {
            file: None,
            smooth_iterations: 10,
        }
    }
}

/// `[[probe]]`: a point whose displacement is reported.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// Defaults to `probe<i>`.
    #[serde(default)]
    pub name: String,
    #[serde(deserialize_with = "de::finite3")]
    pub point: [f64; 3],
}
