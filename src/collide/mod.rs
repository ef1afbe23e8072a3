//! Collision and contact (thesis §3.3.1, after Faure, Barbier, Allard and
//! Falipou, SCA 2008): obstacle shapes and keyframed paths, broad phase by
//! bounding boxes, layered depth images (LDI) along three axes giving the
//! intersection volume `V` of each pair and its gradient `dV/dx` at the surface
//! vertices, and the penalty response `f = −K V dV/dx`.
//!
//! - [`shape`]: rigid obstacle shapes (box, sphere, plane, mesh) with
//!   [`Obstacle`]s moving along keyframed [`Path`]s ([`path`]);
//! - [`aabb`]: the boxes of the broad phase;
//! - [`grid`]: the pair's pixel grids and the watertight fill rule;
//! - [`ldi`]: the layered depth images of a pair, volume and gradient (CPU twin);
//! - [`ldi_gpu`]: the same in WGSL (`shaders/collide/ldi.wgsl`);
//! - [`broad`]: pairs by overlapping boxes, and detection over all pairs;
//! - [`penalty`]: `½ K V²`, its forces and implicit stiffness at the vertices.
//!
//! The response inside the models' steps is `app::contact` (bodies,
//! detection per step) and [`crate::solve::contact`] (the linearised penalty
//! in model unknowns), CPU path only. Not built: the GPU response,
//! self-collision, friction (none: the contact is frictionless).

pub mod aabb;
pub mod broad;
pub mod grid;
pub mod ldi;
pub mod ldi_gpu;
pub mod path;
pub mod penalty;
pub mod shape;

pub use aabb::Aabb;
pub use path::{Key, Path, Rigid};
pub use shape::{Obstacle, Shape};
