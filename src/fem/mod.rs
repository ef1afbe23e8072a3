//! Hexahedral FEM on voxels (thesis §3.2.2; Nesme et al. 2006, 2009).
//!
//! One trilinear hexahedron per material voxel at level 0 (2×2×2 Gauss points,
//! corotational or St Venant-Kirchhoff, lumped mass). Level `l+1` doubles the
//! cells; each connected component of material within a cell becomes its own
//! element ("virtual nodes", [`topology`]), and its mass and 24×24 stiffness are
//! condensed from its voxels: by default with incompatible modes condensed
//! statically ([`coarse`], `HexParams::coarse`), which bend, or as
//! `A_{l+1} = Σ H_iᵀ A_l H_i` ([`hex::interpolation`]), which locks in bending. Only the
//! last level is simulated, corotationally (`R K Rᵀ` with the condensed `K`).
//! Removing voxels updates the elements ([`HexModel::remove_voxels`]).
//!
//! Choices, where the thesis is silent:
//! - **Fixed voxels** hold every node whose shape function is non-zero at one of
//!   the voxel's eight fine nodes: the fine constraint seen through the coarse
//!   interpolation. On a coarse level that is the whole element holding the
//!   voxel, so a one-voxel clamp layer clamps a whole coarse cell. The coarse
//!   lattice is therefore anchored where the first fixed region ends inside the
//!   material ([`topology::Topology::anchor`]), so that the cells it holds lie
//!   inside the clamp. Holding only the
//!   nodes on the voxel boxes made the clamp a hinge wherever the material did
//!   not reach the coarse cell's far side.
//! - **Dynamic steps** iterate Newton on the backward-Euler equations (up to
//!   `euler.newton_iterations`, default 4, until the residual is 1e-3 of its
//!   first value; 1 gives the linearised eq. 5.5), and divide the CG tolerance
//!   by sqrt(stiffness contrast) ([`HexModel::step_cg_tolerance`]): without both,
//!   stiff parts that rotate gained energy (see `bench::stability`).
//! - **Static solves** up to `HexParams::direct_max_dofs` free DOFs (default
//!   60 000: sparse LU fill and time grow fast with size) are Newton with a
//!   sparse LU of the consistent tangent and a line search ([`direct`]), in
//!   f64 on the host on both backends: block-Jacobi CG stalled on stiffness
//!   contrasts of 1e4 and more. Larger models use the matrix-free inexact
//!   Newton below (which still stalls there).
//! - **GPU static solves** beyond that size are mixed precision: f32 Newton corrections on the
//!   GPU, the force residual in f64 on the host. f32 forces alone floor the
//!   residual at about eps32·E/(ρ g h) of the load (1.5e-2 on the 40×5×5
//!   cantilever). The GPU's dynamic step stays f32 and on the device; it holds
//!   the energy criterion up to a stiffness contrast of about 1e3 (use the CPU
//!   path beyond, e.g. bone at 1e10 Pa in soft tissue).
//! - The GPU gather removes each element's mean displacement before `K·w`
//!   (K annihilates translations), which keeps f32 forces at the scale of the
//!   elastic ones.
//!
//! ```no_run
//! use voxframe::{fem::{HexModel, HexParams, Region}, gpu::Exec, voxel::VoxelGrid};
//! # fn f(grid: &VoxelGrid) -> voxframe::Result<()> {
//! let params = HexParams {
//!     levels: 2,
//!     fixed: vec![Region::Box { min: [-1.0; 3], max: [1e-9, 1.0, 1.0] }],
//!     ..Default::default()
//! };
//! let mut m = HexModel::build(&Exec::Cpu, grid, &params)?;
//! let rep = m.solve_static()?;
//! let tip = m.probe([0.79, 0.05, 0.05]);
//! # Ok(()) }
//! ```

#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub(crate) mod cell_split;
pub(crate) mod cell_touch;
pub mod coarse;
pub(crate) mod condensed;
pub mod cutting;
pub mod direct;
pub mod dynamics;
pub(crate) mod element_memo;
pub mod gather;
pub(crate) mod gpu;
pub mod gpu_surface;
pub mod hex;
pub mod local;
pub mod model;
pub mod neo;
pub mod point_load;
pub(crate) mod prolong;
pub mod shared_k;
pub mod stvk;
pub mod topology;

pub use coarse::CoarseElement;
pub use cutting::RemovalReport;
pub use dynamics::{HexStaticReport, HexStepReport};
pub use model::{HexModel, HexParams, Law, LevelMatrices, Load, Region};
pub use topology::{TopoElement, Topology};
