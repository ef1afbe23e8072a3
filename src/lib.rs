//! # voxframe
//!
//! GPU-first simulation of heterogeneous solids given as voxel maps, after
//! G. Bousquet's thesis (Grenoble, 2012): frame-based meshless dynamics with
//! material-aware shape functions, hexahedral FEM on voxels, marching-cubes
//! surfaces, collision and cutting.
//!
//! Every hot loop is a WGSL kernel under `shaders/<stage>/` dispatched by a thin
//! Rust host ([`gpu`]); every kernel has a plain Rust twin, selected with
//! [`gpu::Exec::Cpu`].

pub mod app;
pub mod bench;
pub mod collide;
pub mod cut;
pub mod distance;
pub mod error;
pub mod fem;
pub mod frames;
pub mod gpu;
pub mod io;
pub mod material;
pub mod mesh;
pub mod prim;
pub mod render;
pub mod report;
pub mod sampling;
pub mod scene;
pub mod shape;
pub mod solve;
pub mod stages;
pub mod view;
pub mod voxel;
pub mod vtk;

pub use error::{Error, Result};
