//! The GPU pipeline of [`super::ldi`]: `shaders/collide/ldi.wgsl`, two dispatches
//! per pair (raster, walk) for all three axes at once.
//!
//! Fragments go to per-pixel slots through `u32` atomics. Volumes leave as
//! per-workgroup partial sums (f32 tree, summed in f64 on the host). The
//! gradient is accumulated in fixed point with `i32` atomics, since WGSL has
//! no float atomics (llvmpipe's GL has none at all): each fragment adds
//! `round(±b_i · 2^F)` in units of the pixel area `a`, with
//! `F = `[`FIXED_BITS`]. The rounding error is at most `2^-(F+1) a` per
//! fragment, `1.2·10⁻⁴ a` (against contributions of order `a/3`), and a
//! vertex overflows `i32` only past `2^(31−F) = 2^19` pixel areas of
//! contact, 8 times a 256² image: [`pair_gpu`] refuses grids that large.
//!
//! ```no_run
//! use voxframe::collide::{ldi, ldi_gpu, Shape};
//! let gpu = voxframe::gpu::Gpu::new().unwrap();
//! let a = Shape::sphere([0.0; 3], 0.05, 4).unwrap().surface();
//! let b = Shape::sphere([0.06, 0.0, 0.0], 0.05, 4).unwrap().surface();
//! let c = ldi_gpu::pair_gpu(&gpu, &a, &b, &ldi::LdiParams::default()).unwrap();
//! println!("V = {:e} m³, {} fragments dropped", c.volume, c.overflow);
//! ```

use super::grid::PairGrid;
use super::ldi::{pair_grid, LdiParams, PairContact};
use crate::error::{Error, Result};
use crate::gpu::{buffer, kernel, Gpu};
use crate::mesh::TriMesh;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("collide", "ldi");
const WG: u32 = 64;
/// Most fragment slots per pixel the walk kernel sorts (`MAX_SLOTS` in WGSL).
pub const MAX_SLOTS: u32 = 64;
/// Fractional bits of the fixed-point gradient.
pub const FIXED_BITS: u32 = 12;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    lo: [f32; 4],
    dims: [u32; 4],
    dims2: [u32; 4],
    offs: [u32; 4],
    scale: [f32; 4],
    inv: [f32; 4],
}

/// [`super::ldi::pair_cpu`] on the GPU: same result, volumes in f32 per pixel.
pub fn pair_gpu(gpu: &Gpu, a: &TriMesh, b: &TriMesh, p: &LdiParams) -> Result<PairContact> {
    match pair_grid(a, b, p.resolution) {
        Some(grid) => pair_gpu_on(gpu, a, b, &grid, p),
        None => Ok(super::ldi::pair_cpu(a, b, p)),
    }
}

/// [`pair_gpu`] on a given grid.
pub fn pair_gpu_on(
    gpu: &Gpu,
    a: &TriMesh,
    b: &TriMesh,
    grid: &PairGrid,
    p: &LdiParams,
) -> Result<PairContact> {
    if p.slots == 0 || p.slots > MAX_SLOTS {
        return Err(Error::Model(format!(
            "collision: {} slots per pixel (1 to {MAX_SLOTS} on the GPU)",
            p.slots
        )));
    }
    let pixels: Vec<u32> = (0..3).map(|k| grid.pixels(k) as u32).collect();
    if pixels.iter().any(|&n| n > 1 << 19) {
        return Err(Error::Model(format!(
            "collision: {pixels:?} pixels per image (at most 2^19 for the fixed-point gradient)"
        )));
    }
    let offs = [0, pixels[0].next_multiple_of(WG)];
    let offs = [offs[0], offs[1], offs[1] + pixels[1].next_multiple_of(WG)];
    let total = offs[2] + pixels[2].next_multiple_of(WG);
    let na = a.positions.len() as u32;
    let pos: Vec<[f32; 4]> = a
        .positions
        .iter()
        .chain(&b.positions)
        .map(|q| [q[0], q[1], q[2], 0.0])
        .collect();
    let tris: Vec<[u32; 4]> = a
        .triangles
        .iter()
        .map(|t| [t[0], t[1], t[2], 0])
        .chain(
            b.triangles
                .iter()
                .map(|t| [t[0] + na, t[1] + na, t[2] + na, 1]),
        )
        .collect();
    let ntri = tris.len() as u32;
    let m = grid.bounds.min.map(|x| x as f32);
    let d = grid.dims;
    let params = Params {
        lo: [m[0], m[1], m[2], 0.0],
        dims: [d[0][0], d[0][1], d[1][0], d[1][1]],
        dims2: [d[2][0], d[2][1], p.slots, ntri],
        offs: [offs[0], offs[1], offs[2], total],
        scale: [(1u32 << FIXED_BITS) as f32, 0.0, 0.0, 0.0],
        inv: {
            let i = grid.inv_cell();
            [i[0], i[1], i[2], 0.0]
        },
    };
    let frag_bytes = total as u64 * p.slots as u64 * 16;
    gpu.check_binding(frag_bytes, "collision fragment slots")?;
    let walk_grid = kernel::grid_1d(total, WG);
    let groups = (walk_grid[0] * walk_grid[1]) as usize;
    let bufs = [
        buffer::uniform(gpu, "ldi-params", &params),
        buffer::storage(gpu, "ldi-pos", &pos),
        buffer::storage(gpu, "ldi-tris", &tris),
        buffer::storage(gpu, "ldi-count", &vec![0u32; total as usize]),
        buffer::storage_zeroed(gpu, "ldi-frags", frag_bytes as usize),
        buffer::storage(gpu, "ldi-partial", &vec![0f32; groups]),
        buffer::storage(gpu, "ldi-grad", &vec![0i32; 3 * pos.len()]),
        buffer::storage(gpu, "ldi-stats", &[0u32; 4]),
    ];
    let at = |ks: &[u32]| -> Vec<(u32, &wgpu::Buffer)> {
        ks.iter().map(|&k| (k, &bufs[k as usize])).collect()
    };
    // Automatic layouts hold only the bindings an entry point uses.
    let raster = gpu.pipeline(&SOURCE, "raster")?;
    let walk = gpu.pipeline(&SOURCE, "walk")?;
    let bg_r = kernel::bind_at(gpu, &raster, 0, &at(&[0, 1, 2, 3, 4]));
    let bg_w = kernel::bind_at(gpu, &walk, 0, &at(&[0, 2, 3, 4, 5, 6, 7]));
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    kernel::dispatch(
        &mut enc,
        &raster,
        &[&bg_r],
        kernel::grid_1d(3 * ntri, WG),
        None,
    );
    kernel::dispatch(&mut enc, &walk, &[&bg_w], walk_grid, None);
    gpu.queue.submit([enc.finish()]);
    let partial: Vec<f32> = buffer::read(gpu, &bufs[5], groups)?;
    let grad: Vec<i32> = buffer::read(gpu, &bufs[6], 3 * pos.len())?;
    let stats: Vec<u32> = buffer::read(gpu, &bufs[7], 2)?;
    if let Some(e) = gpu.take_error() {
        return Err(Error::Gpu(e));
    }
    let mut out = PairContact {
        grid: Some(*grid),
        fragments: stats[1] as u64,
        overflow: stats[0] as u64,
        ..Default::default()
    };
    for (g, s) in partial.iter().enumerate() {
        let px = g as u32 * WG;
        let k = (px >= offs[1]) as usize + (px >= offs[2]) as usize;
        out.axis_volume[k] += *s as f64 * grid.pixel_area(k);
    }
    out.volume = out.axis_volume.iter().cloned().fold(0.0, f64::max);
    let unit = [0, 1, 2].map(|k| grid.pixel_area(k) / (1u64 << FIXED_BITS) as f64);
    let to_vec = |r: std::ops::Range<usize>| -> Vec<[f64; 3]> {
        r.map(|v| [0, 1, 2].map(|k| grad[3 * v + k] as f64 * unit[k]))
            .collect()
    };
    out.gradient = [to_vec(0..na as usize), to_vec(na as usize..pos.len())];
    Ok(out)
}
