//! Pictures a person looks at: colour maps and PNG slices of voxel fields
//! (and, later, offscreen renders of meshes).

pub mod mesh;
pub mod slices;
