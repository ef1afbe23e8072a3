//! Parallel primitives that later stages build on: reductions (sum, max, min)
//! and an exclusive prefix sum (stream compaction for marching cubes).

pub mod reduce;
pub mod scan;

/// The 16-byte uniform header most kernels take: an item count and three words.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params4 {
    pub n: u32,
    pub a: u32,
    pub b: u32,
    pub c: u32,
}
