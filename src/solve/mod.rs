//! Linear and time-stepping solvers shared by the hexahedral FEM and the frame
//! models (thesis §5.3.1): preconditioned conjugate gradient on the CPU (f64,
//! matrix-free [`LinearOperator`]) and on the GPU ([`GpuPcg`], scalars kept on
//! the GPU, matrix-free [`GpuOperator`]), block-Jacobi preconditioning,
//! implicit Euler and load-stepped Newton statics ([`implicit`]).
//!
//! Depends only on `gpu`, `prim` and `error`.

#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod cg;
pub mod contact;
pub mod gpu_cg;
pub mod gpu_contact;
pub mod implicit;
pub mod par;
pub mod spmv;

pub use cg::{invert_dense, pcg, BlockJacobi, CgParams, CgResult, Csr, LinearOperator};
pub use contact::{ContactTerm, WithContact};
pub use gpu_cg::{GpuOperator, GpuPcg};
pub use gpu_contact::{GpuContact, WithContactOp};
pub use implicit::{
    implicit_euler_step, solve_static, EulerParams, Mechanical, StaticParams, StaticResult,
    StepResult,
};
pub use spmv::GpuCsr;
