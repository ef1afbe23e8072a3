//! Z-slab binding of per-voxel buffers larger than one storage binding.
//!
//! Why: the k = 4 distance state takes 32 bytes per voxel and the weight
//! gradients 64, so at the thesis's dragon size (7M voxels) they exceed the
//! 128 MiB that lavapipe, llvmpipe's GL and WebGPU's default limits bind per
//! storage buffer, while the buffers themselves fit (`max_buffer_size`, 2 GiB
//! there). A stage then records each dispatch once per slab of z-planes and
//! binds, of every multi-slot per-voxel buffer, only the slab's sub-range: its
//! own planes plus [`HALO`] planes on each side (the widest stencil, the
//! second-order eikonal, reaches 2 planes), from a start aligned to the
//! adapter's storage offset alignment. Kernels index those buffers by
//! `i - P.base` and cover the voxels (or tiles) of planes `[P.z0, P.z1)`; the
//! 4-byte per-voxel buffers (compliance, flags, pins) stay bound whole.
//! Slab boundaries are multiples of [`PLANES`] (the tiles' depth), so a tile
//! never straddles two slabs. Each voxel's arithmetic is unchanged and the
//! dispatches of one pass run in order, so the result is bit-identical to one
//! slab (`tests/shape_gpu.rs`, `slabs_are_bit_identical_to_one_binding`).
//! A map whose `PLANES + 2·HALO` planes do not fit one binding is refused
//! with a one-line error.
//!
//! ```
//! use voxframe::gpu::slab::plan;
//! // 100×100×700 voxels, 32 bytes each, 128 MiB bindings, 256-byte alignment.
//! let s = plan([100, 100, 700], 32, 128 << 20, 256).unwrap();
//! assert_eq!(s.len(), 2);
//! assert_eq!((s[0].z0, s[1].z1), (0, 700));
//! assert!(s.iter().all(|s| (s.end - s.base) as u64 * 32 <= 128 << 20));
//! ```

/// Depth of a slab boundary step (planes): the tiled relaxation's tile depth.
pub const PLANES: u32 = 4;
/// Halo planes bound on each side of a slab.
pub const HALO: u32 = 2;

/// One slab: owned planes `[z0, z1)`, bound voxels `[base, end)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slab {
    pub z0: u32,
    pub z1: u32,
    /// First bound voxel (aligned): sliced bindings start here.
    pub base: u32,
    /// One past the last bound voxel.
    pub end: u32,
}

impl Slab {
    /// The whole grid as one slab.
    pub fn whole(dims: [u32; 3]) -> Slab {
        Slab {
            z0: 0,
            z1: dims[2],
            base: 0,
            end: dims[0] * dims[1] * dims[2],
        }
    }

    /// Voxels of the owned planes (the items of a per-voxel dispatch).
    pub fn voxels(&self, dims: [usize; 3]) -> u32 {
        (self.z1 - self.z0) * (dims[0] * dims[1]) as u32
    }

    /// Tiles of depth [`PLANES`] over the owned planes, with `per_plane` tiles per tile plane.
    pub fn tiles(&self, per_plane: u32) -> u32 {
        (self.z1.div_ceil(PLANES) - self.z0 / PLANES) * per_plane
    }

    /// Byte offset and size of the slab's range of a buffer of `stride` bytes per voxel.
    pub fn bytes(&self, stride: u64) -> (u64, u64) {
        (
            self.base as u64 * stride,
            (self.end - self.base) as u64 * stride,
        )
    }
}

/// Slabs of a `dims` grid whose per-voxel buffers take at most `stride` bytes
/// per voxel, for bindings of at most `max_binding` bytes starting at multiples
/// of `align` bytes. One slab when the whole buffer fits.
pub fn plan(
    dims: [u32; 3],
    stride: u64,
    max_binding: u64,
    align: u64,
) -> Result<Vec<Slab>, String> {
    let nxy = dims[0] as u64 * dims[1] as u64;
    let n = nxy * dims[2] as u64;
    if n * stride <= max_binding {
        return Ok(vec![Slab::whole(dims)]);
    }
    // Every stride is a multiple of 4 bytes: a start at a multiple of
    // align/4 voxels is aligned for all of them.
    let av = (align / 4).max(1);
    let cap = max_binding / stride.max(1);
    let fit = cap.saturating_sub(av) / nxy.max(1);
    let planes = (fit.saturating_sub(2 * HALO as u64) / PLANES as u64) * PLANES as u64;
    if planes == 0 {
        return Err(format!(
            "a slab of {} planes of {}×{} voxels needs {} KiB per binding at {stride} bytes per voxel",
            PLANES + 2 * HALO,
            dims[0],
            dims[1],
            (((PLANES + 2 * HALO) as u64 * nxy + av) * stride).div_ceil(1 << 10)
        ));
    }
    let p = planes as u32;
    let mut out = Vec::new();
    let mut z0 = 0;
    while z0 < dims[2] {
        let z1 = (z0 + p).min(dims[2]);
        let lo = z0.saturating_sub(HALO) as u64 * nxy;
        let base = lo / av * av;
        let end = ((z1 + HALO).min(dims[2]) as u64 * nxy).min(n);
        out.push(Slab {
            z0,
            z1,
            base: base as u32,
            end: end as u32,
        });
        z0 = z1;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slabs_cover_the_grid_with_halos_within_the_limit() {
        for &(dims, stride, max) in &[
            ([37u32, 29, 41], 64u64, 1u64 << 20),
            ([101, 103, 97], 32, 4 << 20),
            ([7, 5, 300], 40, 1 << 14),
        ] {
            let s = plan(dims, stride, max, 256).unwrap();
            assert!(s.len() > 1, "{dims:?}");
            let nxy = dims[0] * dims[1];
            assert_eq!(s[0].z0, 0);
            assert_eq!(s.last().unwrap().z1, dims[2]);
            for w in s.windows(2) {
                assert_eq!(w[0].z1, w[1].z0);
            }
            for x in &s {
                assert_eq!(x.z0 % PLANES, 0);
                assert!((x.end - x.base) as u64 * stride <= max);
                assert_eq!((x.base as u64 * stride) % 256, 0);
                assert!(x.base <= x.z0.saturating_sub(HALO) * nxy);
                assert!(x.end >= ((x.z1 + HALO).min(dims[2])) * nxy);
            }
        }
    }

    #[test]
    fn one_slab_when_it_fits_and_an_error_when_a_slab_cannot() {
        assert_eq!(
            plan([10, 10, 10], 64, 64_000, 256).unwrap(),
            vec![Slab::whole([10, 10, 10])]
        );
        let e = plan([1000, 1000, 10], 64, 128 << 20, 256).unwrap_err();
        assert!(e.contains("1000×1000"), "{e}");
    }
}
