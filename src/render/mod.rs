//! Pictures a person looks at: colour maps and PNG slices of voxel fields
//! ([`slices`]) and offscreen renders of meshes ([`mesh`]).

pub mod mesh;
pub mod slices;
