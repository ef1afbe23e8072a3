//! Screenshots of the viewer's window: its surface texture, panel included,
//! copied out before it is presented.

use crate::error::{Error, Result};
use crate::gpu::{buffer, Gpu};

/// Bytes per row of `t`'s copy (4 bytes a pixel, padded to the copy alignment).
fn row(t: &wgpu::Texture) -> u32 {
    (t.width() * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
}

/// Records a copy of `t` (needs `COPY_SRC`) into a new buffer.
pub fn copy_out(gpu: &Gpu, enc: &mut wgpu::CommandEncoder, t: &wgpu::Texture) -> wgpu::Buffer {
    let buf = buffer::storage_zeroed(gpu, "view-shot", (row(t) * t.height()) as usize);
    enc.copy_texture_to_buffer(
        t.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buf,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row(t)),
                rows_per_image: Some(t.height()),
            },
        },
        t.size(),
    );
    buf
}

/// Reads `buf` (a copy of `t`) and writes it as an RGB PNG.
pub fn write(
    gpu: &Gpu,
    buf: &wgpu::Buffer,
    t: &wgpu::Texture,
    path: &std::path::Path,
) -> Result<()> {
    let (w, h, r) = (t.width() as usize, t.height() as usize, row(t) as usize);
    let bgra = match t.format() {
        wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb => true,
        wgpu::TextureFormat::Rgba8Unorm | wgpu::TextureFormat::Rgba8UnormSrgb => false,
        f => {
            return Err(Error::Gpu(format!(
                "view: screenshot of a {f:?} surface is not supported"
            )))
        }
    };
    let raw: Vec<u8> = buffer::read(gpu, buf, r * h)?;
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for p in raw[y * r..][..w * 4].chunks(4) {
            rgb.extend_from_slice(&if bgra {
                [p[2], p[1], p[0]]
            } else {
                [p[0], p[1], p[2]]
            });
        }
    }
    crate::render::slices::write_rgb(path, w, h, &rgb)
}
