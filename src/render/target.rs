//! An offscreen colour + depth target and its readback, shared by the mesh
//! renders ([`super::mesh`]), the viewer's headless frame ([`crate::view`]) and
//! applications that draw voxframe's buffers themselves (`examples/embed.rs`).
//!
//! ```no_run
//! # use voxframe::{gpu::Gpu, render::target::Offscreen};
//! let gpu = Gpu::new().unwrap();
//! let t = Offscreen::new(&gpu, 256, 256).unwrap();
//! let mut enc = gpu.device.create_command_encoder(&Default::default());
//! t.clear_pass(&mut enc, [1.0; 3]); // draw calls would go in this pass
//! gpu.queue.submit([enc.finish()]);
//! let rgb = t.read_rgb(&gpu).unwrap(); // 256 × 256 × 3 bytes, top row first
//! # let _ = rgb;
//! ```

use crate::error::{Error, Result};
use crate::gpu::{buffer, Gpu};

/// Colour format of [`Offscreen`].
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth format of [`Offscreen`] and of the viewer's window.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// A `width × height` colour texture (copyable) with its depth buffer.
pub struct Offscreen {
    pub width: u32,
    pub height: u32,
    pub color: wgpu::TextureView,
    pub depth: wgpu::TextureView,
    texture: wgpu::Texture,
}

/// Depth test and write for [`DEPTH_FORMAT`] (nearer wins).
pub fn depth_state() -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format: DEPTH_FORMAT,
        depth_write_enabled: Some(true),
        depth_compare: Some(wgpu::CompareFunction::Less),
        stencil: Default::default(),
        bias: Default::default(),
    }
}

/// A triangle-list pipeline of `wgsl` (entry points `vs`, `fs`, bind group 0
/// derived from the shader) reading vertex `buffers`, drawing into `format` with
/// the depth test of [`depth_state`].
pub fn surface_pipeline(
    dev: &wgpu::Device,
    label: &str,
    wgsl: &str,
    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(wgsl.into()),
    });
    dev.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: None,
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers,
        },
        primitive: Default::default(),
        depth_stencil: Some(depth_state()),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A 2D texture of `size` for `usage`.
pub fn texture(
    dev: &wgpu::Device,
    size: [u32; 2],
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    dev.create_texture(&wgpu::TextureDescriptor {
        label: Some("render-target"),
        size: wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// A render pass on `color` and `depth` that clears both (background `rgb`).
pub fn clear_pass<'e>(
    enc: &'e mut wgpu::CommandEncoder,
    color: &wgpu::TextureView,
    depth: &wgpu::TextureView,
    rgb: [f64; 3],
) -> wgpu::RenderPass<'e> {
    enc.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("render-target"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: color,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color {
                    r: rgb[0],
                    g: rgb[1],
                    b: rgb[2],
                    a: 1.0,
                }),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: depth,
            depth_ops: Some(wgpu::Operations {
                load: wgpu::LoadOp::Clear(1.0),
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

impl Offscreen {
    /// A target of `width × height` pixels (16 up to the adapter's texture limit).
    pub fn new(gpu: &Gpu, width: u32, height: u32) -> Result<Offscreen> {
        let maxd = gpu.limits.max_texture_dimension_2d;
        if width < 16 || height < 16 || width > maxd || height > maxd {
            return Err(Error::Model(format!(
                "render: image size {width}x{height} outside 16..={maxd}"
            )));
        }
        let size = [width, height];
        let use_c = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let texture = texture(&gpu.device, size, COLOR_FORMAT, use_c);
        let depth = depth_view(&gpu.device, size);
        Ok(Offscreen {
            width,
            height,
            color: texture.create_view(&Default::default()),
            depth,
            texture,
        })
    }

    /// A pass clearing this target to background `rgb` (0..1).
    pub fn clear_pass<'e>(
        &self,
        enc: &'e mut wgpu::CommandEncoder,
        rgb: [f64; 3],
    ) -> wgpu::RenderPass<'e> {
        clear_pass(enc, &self.color, &self.depth, rgb)
    }

    /// The pixels as RGB8, row-major, top row first (one readback).
    pub fn read_rgb(&self, gpu: &Gpu) -> Result<Vec<u8>> {
        let (w, h) = (self.width, self.height);
        let row = (w * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let rb = buffer::storage_zeroed(gpu, "render-readback", (row * h) as usize);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            self.texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &rb,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            self.texture.size(),
        );
        gpu.queue.submit([enc.finish()]);
        let raw = buffer::read::<u8>(gpu, &rb, (row * h) as usize)?;
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h as usize {
            for p in raw[y * row as usize..][..w as usize * 4].chunks(4) {
                rgb.extend_from_slice(&p[..3]);
            }
        }
        Ok(rgb)
    }
}

/// A depth buffer view of `size` (a window resizes it with its surface).
pub fn depth_view(dev: &wgpu::Device, size: [u32; 2]) -> wgpu::TextureView {
    texture(
        dev,
        size,
        DEPTH_FORMAT,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    )
    .create_view(&Default::default())
}
