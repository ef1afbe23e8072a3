//! Pictures a person looks at: colour maps and PNG slices of voxel fields
//! ([`slices`]), offscreen renders of meshes ([`mesh`]), and the offscreen
//! target both they and the viewer draw into ([`target`]).

pub mod mesh;
pub mod slices;
pub mod target;
