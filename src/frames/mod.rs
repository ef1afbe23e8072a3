//! Frame-based deformable model (thesis chapters 4-5): rigid, affine or
//! quadratic frames blended by skinning, integrated on a few integration
//! points (or every voxel), moved by implicit Euler or a static Newton solve.
//!
//! Conventions (chosen here, see DESIGN.md):
//! - A frame `i` sits at its rest position `x̄_i`; its transform acts on local
//!   coordinates `y = p̄ − x̄_i`: `p = A_i y*` with `A_i` a 3×d matrix
//!   (`d` = 4 or 10), stored row-major. At rest `A_i = [x̄_i | I | 0]`.
//! - DOFs per frame: affine/quadratic — the entries of `A_i` (12 / 30);
//!   rigid — velocity `[v, ω]` (world angular velocity), state = position `t_i`
//!   and unit quaternion, `A_i = [t_i | R_i]`.
//! - Elastic forces are `f = −∂W/∂q`; [`model::FrameModel::stiffness_product`]
//!   returns `K v` with `K = ∂f/∂q` (negative semi-definite).

mod assemble;
pub mod basis;
pub mod cut;
pub mod direct;
pub mod dual_quat;
pub mod dynamics;
pub mod enhanced;
pub mod gpu;
pub mod gpu_enhanced;
pub mod gpu_euler;
pub mod gpu_linesearch;
pub mod integration;
pub mod linalg;
pub mod mapping;
pub mod mass;
pub mod model;
mod newton;
pub mod skin;
pub mod state;

pub use direct::LinearSolver;
pub use integration::{IntegrationPoint, Sample, Samples};
pub use model::{FrameModel, StaticReport, StepReport};
pub use state::FrameState;

use crate::material::{Law, StrainMeasure};

/// Frame (node) type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameType {
    /// 6 DOF: translation + rotation.
    Rigid,
    /// 12 DOF: a 3×4 affine matrix.
    #[default]
    Affine,
    /// 30 DOF: a 3×10 matrix on the quadratic basis.
    Quadratic,
}

impl FrameType {
    /// Velocity DOFs per frame.
    pub fn dofs(self) -> usize {
        match self {
            FrameType::Rigid => 6,
            FrameType::Affine => 12,
            FrameType::Quadratic => 30,
        }
    }
    /// Polynomial basis size `d`.
    pub fn basis_len(self) -> usize {
        match self {
            FrameType::Quadratic => 10,
            _ => 4,
        }
    }
}

/// How frame transforms are blended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Blending {
    /// Linear blend skinning, eq. 5.1.
    #[default]
    Linear,
    /// Dual-quaternion blending, eq. 5.2-5.3 (rigid frames only).
    DualQuaternion,
}

/// Spatial integration of the elastic energy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegrationCount {
    /// This many integration points (regions), at least one per frame set.
    Count(usize),
    /// Every material voxel is a sample (the accuracy reference).
    Voxels,
}

impl Default for IntegrationCount {
    fn default() -> Self {
        IntegrationCount::Count(10)
    }
}

/// Where the weight gradients `∇w` of the frame model come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightGradients {
    /// Differences of the weight values on the voxel grid, over every frame of
    /// the voxel and its face neighbours, with compliance-weighted face values
    /// ([`integration::consistent_influences`]): the gradient of the field the
    /// model skins with. Right for the shape stage's maps (which keep and
    /// differentiate only `max_influences` frames per voxel).
    #[default]
    FromWeights,
    /// The map's own gradients (e.g. exact gradients of analytic weights).
    Given,
}

/// Parameters of the frame model.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FrameParams {
    pub frame_type: FrameType,
    pub blending: Blending,
    pub strain: StrainMeasure,
    pub law: Law,
    pub integration_points: IntegrationCount,
    /// Samples per voxel in voxels mode: 1 (centre) or 4 (degree-2 rule,
    /// [`integration::voxel_rule`]).
    pub voxel_samples: usize,
    /// Source of `∇w`.
    pub weight_gradients: WeightGradients,
    /// Enhanced assumed strain per integration point against Poisson locking
    /// ([`enhanced`]): points or voxels mode, linear blending; corotational Hooke
    /// (no volume term or geometric stiffness; CPU and GPU), or Green-Lagrange
    /// strain with Hooke (St Venant-Kirchhoff, no volume term), neo-Hookean or
    /// Mooney-Rivlin (CPU only).
    pub enhanced_strain: bool,
    /// Extra volume term `k/2 (J−1)²` added to any law, as a multiple of the
    /// point's bulk modulus (0 = none).
    pub volume_factor: f64,
    /// Mooney-Rivlin share of μ on the Ī2 term.
    pub mr_fraction: f64,
    /// Time step (s).
    pub dt: f64,
    /// Rayleigh damping `C = αM + βK`.
    pub rayleigh_mass: f64,
    pub rayleigh_stiffness: f64,
    /// Gravity (m/s²).
    pub gravity: [f64; 3],
    /// Include the geometric (change of direction) stiffness term.
    pub geometric_stiffness: bool,
    /// Nonlinear iterations per implicit Euler step: 1 is the linearly
    /// implicit eq. 5.5 of the thesis; more re-linearise at the new positions
    /// (Newton on the backward Euler residual), which removes the spurious
    /// stretch that a linear update of affine frames gives to fast rotations
    /// (it matters for very stiff parts such as bone).
    pub newton_steps: usize,
    /// CPU Newton stops once the residual is below this fraction of the
    /// step's first right-hand side.
    pub newton_tolerance: f64,
    /// CPU Newton of affine / quadratic frames minimises the step's
    /// incremental potential with a line search, from the better of the
    /// linearised step and `v0`, with the exact tangent where it is positive
    /// definite (off, and always for rigid frames: full steps with the
    /// parameters' tangent, the GPU's iteration and its CPU twin).
    pub newton_line_search: bool,
    /// Time steps move affine / quadratic frames with the rotational part of
    /// their rate applied as an exact rotation, and turn the rate with it
    /// ([`state::FrameState::apply_rotating`]); off: the linear update `A + hV`.
    pub rotating_update: bool,
    /// CG relative residual tolerance and iteration cap.
    pub cg_tolerance: f64,
    pub cg_max_iterations: usize,
    /// Dense factorisation or matrix-free CG (CPU path; the GPU runs CG).
    pub linear_solver: direct::LinearSolver,
    /// Static solve: force-residual tolerance relative to the external load,
    /// Newton iterations per load step, load steps.
    pub static_tolerance: f64,
    pub newton_iterations: usize,
    pub load_steps: usize,
}

impl Default for FrameParams {
    fn default() -> Self {
        FrameParams {
            frame_type: FrameType::Affine,
            blending: Blending::Linear,
            strain: StrainMeasure::Corotational,
            law: Law::Hooke,
            integration_points: IntegrationCount::Count(10),
            voxel_samples: 1,
            weight_gradients: WeightGradients::FromWeights,
            enhanced_strain: false,
            volume_factor: 0.0,
            mr_fraction: 0.3,
            dt: 1.0 / 60.0,
            rayleigh_mass: 0.1,
            rayleigh_stiffness: 0.01,
            gravity: [0.0, 0.0, -9.81],
            geometric_stiffness: false,
            newton_steps: 1,
            newton_tolerance: 1e-3,
            newton_line_search: true,
            rotating_update: true,
            cg_tolerance: 1e-8,
            cg_max_iterations: 500,
            linear_solver: direct::LinearSolver::Auto,
            static_tolerance: 1e-6,
            newton_iterations: 30,
            load_steps: 1,
        }
    }
}
