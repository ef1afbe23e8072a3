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
//! - [`ldi`]: the layered depth images of a pair, volume and gradient (CPU twin).

pub mod aabb;
pub mod grid;
pub mod ldi;
pub mod path;
pub mod shape;

pub use aabb::Aabb;
pub use path::{Key, Path, Rigid};
pub use shape::{Obstacle, Shape};
