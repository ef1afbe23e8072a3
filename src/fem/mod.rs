//! Hexahedral FEM on voxels (thesis §3.2.2; Nesme et al. 2006, 2009).
//!
//! One trilinear hexahedron per material voxel at level 0 (2×2×2 Gauss points,
//! corotational or St Venant-Kirchhoff, lumped mass). Level `l+1` doubles the
//! cells; each connected component of material within a cell becomes its own
//! element ("virtual nodes", [`topology`]), and its mass and 24×24 stiffness are
//! condensed as `A_{l+1} = Σ H_iᵀ A_l H_i` ([`hex::interpolation`]). Only the
//! last level is simulated, corotationally (`R K Rᵀ` with the condensed `K`).
//! Removing voxels updates the elements ([`HexModel::remove_voxels`]).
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

pub mod cutting;
pub mod dynamics;
pub(crate) mod gpu;
pub mod hex;
pub mod model;
pub mod stvk;
pub mod topology;

pub use cutting::RemovalReport;
pub use dynamics::{HexStaticReport, HexStepReport};
pub use model::{HexModel, HexParams, Law, LevelMatrices, Load, Region};
pub use topology::{TopoElement, Topology};
