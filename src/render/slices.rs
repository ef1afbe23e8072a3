//! PNG slices of a scalar field on the voxel grid, with a colour map, so a person
//! can look at a map without a volume viewer. Non-finite values (empty voxels,
//! unreachable distances) are drawn dark grey.

use crate::error::{Error, Result};
use std::path::Path;

/// A perceptual-ish colour map (viridis-like), t in [0, 1].
pub fn colormap(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [0.267, 0.005, 0.329],
        [0.230, 0.322, 0.546],
        [0.128, 0.567, 0.551],
        [0.369, 0.789, 0.383],
        [0.993, 0.906, 0.144],
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let k = (t.floor() as usize).min(3);
    let f = t - k as f64;
    let c = [0, 1, 2].map(|a| STOPS[k][a] * (1.0 - f) + STOPS[k + 1][a] * f);
    c.map(|v| (v * 255.0).round() as u8)
}

/// Writes an RGB PNG.
pub fn write_rgb(path: &Path, w: usize, h: usize, rgb: &[u8]) -> Result<()> {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, w as u32, h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(|e| Error::io(path, e))?;
    wr.write_image_data(rgb).map_err(|e| Error::io(path, e))?;
    wr.finish().map_err(|e| Error::io(path, e))?;
    crate::io::write_bytes(path, &bytes)
}

/// Writes the middle slice along each axis of `data` as `<stem>_{x,y,z}.png`,
/// scaled to the finite range of the whole field. Each voxel becomes `scale`² pixels.
pub fn write_mid_slices(dir: &Path, stem: &str, dims: [usize; 3], data: &[f32]) -> Result<()> {
    let (lo, hi) = data
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = if hi > lo { (hi - lo) as f64 } else { 1.0 };
    let idx = |x: usize, y: usize, z: usize| x + dims[0] * (y + dims[1] * z);
    // (axis name, image width axis, image height axis)
    for (name, normal, u, v) in [
        ("x", 0usize, 1usize, 2usize),
        ("y", 1, 0, 2),
        ("z", 2, 0, 1),
    ] {
        let (w, h) = (dims[u], dims[v]);
        let scale = (256 / w.max(h).max(1)).clamp(1, 8);
        let (pw, ph) = (w * scale, h * scale);
        let mut rgb = vec![0u8; pw * ph * 3];
        for py in 0..ph {
            for px in 0..pw {
                let mut c = [0usize; 3];
                c[normal] = dims[normal] / 2;
                c[u] = px / scale;
                c[v] = (ph - 1 - py) / scale; // image y grows downward
                let val = data[idx(c[0], c[1], c[2])];
                let col = if val.is_finite() {
                    colormap((val - lo) as f64 / span)
                } else {
                    [40, 40, 40]
                };
                rgb[(py * pw + px) * 3..][..3].copy_from_slice(&col);
            }
        }
        write_rgb(&dir.join(format!("{stem}_{name}.png")), pw, ph, &rgb)?;
    }
    Ok(())
}
