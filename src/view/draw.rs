//! The viewer's renderer: draws the deformed surface straight from the
//! simulation's vertex and index buffers ([`crate::app::sim::Simulation::surface_vertices`]),
//! or from buffers it uploads itself (CPU path, host-deformed models).
//!
//! Vertex streams: 0 = deformed positions (`vec4<f32>`, stride 16, the model's
//! buffer), 1 = rest positions and 2 = colours (both uploaded once). Colour by
//! label or by a host scalar uses stream 2; colour by displacement is computed
//! in the vertex shader from streams 0 and 1, so it costs no readback. Normals
//! are flat, from screen-space derivatives (no normal buffer to keep up to date).
//!
//! ```no_run
//! # use voxframe::{gpu::Gpu, mesh::TriMesh, view::{camera::Camera, draw::*}};
//! # let gpu = Gpu::new().unwrap(); let mesh = TriMesh::default();
//! let r = Renderer::new(&gpu, voxframe::render::target::COLOR_FORMAT, &mesh).unwrap();
//! let cam = Camera::framing(mesh.bounds().unwrap());
//! let rgb = r.render_offscreen(&gpu, &Frame::new(&cam, Shading::Colours), None, None, [256, 256]);
//! ```

use crate::app::sim::SURFACE_VERTEX_LAYOUT;
use crate::error::{Error, Result};
use crate::gpu::{buffer, Gpu};
use crate::mesh::TriMesh;
use crate::render::mesh::PALETTE;
use crate::render::slices::colormap;
use crate::render::target::{surface_pipeline, Offscreen};
use crate::view::camera::Camera;
use glam::Vec3;

/// Background of the viewer (RGB, 0..1).
pub const BACKGROUND: [f64; 3] = [0.094, 0.102, 0.125];

/// Where a vertex's colour comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shading {
    /// The colour stream ([`Renderer::set_colours`]; labels at creation).
    Colours,
    /// `|deformed − rest|` through the colour map, `scale` (m) at the top.
    Displacement { scale: f32 },
}

/// What one frame needs: the camera and the shading.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub camera: Camera,
    pub shading: Shading,
}

impl Frame {
    pub fn new(camera: &Camera, shading: Shading) -> Frame {
        Frame {
            camera: *camera,
            shading,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    mvp: [[f32; 4]; 4],
    /// Towards the light (world), ambient in w.
    light: [f32; 4],
    /// x: 1 = displacement shading, y: 1 / scale.
    mode: [f32; 4],
    stops: [[f32; 4]; 5],
}

/// A pipeline for one colour format, with the surface's constant streams.
pub struct Renderer {
    pipeline: wgpu::RenderPipeline,
    bind: wgpu::BindGroup,
    uniforms: wgpu::Buffer,
    rest: wgpu::Buffer,
    colours: wgpu::Buffer,
    /// Indices uploaded here, for a simulation that exposes none.
    indices: wgpu::Buffer,
    /// Deformed positions uploaded by [`Self::upload_positions`] (CPU path).
    uploaded: wgpu::Buffer,
    pub vertices: usize,
    pub triangles: usize,
}

/// `[x, y, z, 0]` per point.
fn vec4s(p: &[[f32; 3]]) -> Vec<[f32; 4]> {
    p.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect()
}

/// Palette colour (0..1) of each vertex's label.
pub fn label_colours(mesh: &TriMesh) -> Vec<[f32; 3]> {
    (0..mesh.positions.len())
        .map(|i| {
            let l = mesh.labels.get(i).copied().unwrap_or(0) as usize;
            PALETTE[l % 8].map(|c| c as f32 / 255.0)
        })
        .collect()
}

/// Scalars through the colour map (0..1 colours), their finite range spread over it.
pub fn scalar_colours(s: &[f32]) -> Vec<[f32; 3]> {
    let (lo, hi) = s
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    s.iter()
        .map(|&v| match v.is_finite() {
            true => colormap(((v - lo) / span) as f64).map(|c| c as f32 / 255.0),
            false => [0.3; 3],
        })
        .collect()
}

impl Renderer {
    /// A renderer drawing into `format` targets, for `mesh` (rest positions,
    /// labels and triangles; the simulation's surface in the same vertex order).
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat, mesh: &TriMesh) -> Result<Renderer> {
        let nv = mesh.positions.len();
        if nv == 0 || mesh.triangles.is_empty() {
            return Err(Error::Model("view: the surface is empty".into()));
        }
        if let Some(i) = mesh.triangles.iter().flatten().find(|&&i| i as usize >= nv) {
            return Err(Error::Model(format!(
                "view: triangle index {i} >= {nv} vertices"
            )));
        }
        let dev = &gpu.device;
        let stream = |attributes| wgpu::VertexBufferLayout {
            array_stride: 16,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes,
        };
        let (rest, col) = (
            wgpu::vertex_attr_array![1 => Float32x3],
            wgpu::vertex_attr_array![2 => Float32x3],
        );
        let streams = [
            Some(SURFACE_VERTEX_LAYOUT),
            Some(stream(&rest)),
            Some(stream(&col)),
        ];
        let pipeline = surface_pipeline(dev, "view/surface", SHADER, &streams, format);
        let uniforms = buffer::with_usage(
            gpu,
            "view-uniforms",
            &[0u8; std::mem::size_of::<Uniforms>()],
            wgpu::BufferUsages::UNIFORM,
        );
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            }],
        });
        let vtx = wgpu::BufferUsages::VERTEX;
        let rest4 = vec4s(&mesh.positions);
        let cols = vec4s(&label_colours(mesh));
        Ok(Renderer {
            pipeline,
            bind,
            uniforms,
            rest: buffer::with_usage(gpu, "view-rest", &rest4, vtx),
            colours: buffer::with_usage(gpu, "view-colours", &cols, vtx),
            indices: buffer::with_usage(
                gpu,
                "view-indices",
                &mesh.triangles,
                wgpu::BufferUsages::INDEX,
            ),
            uploaded: buffer::with_usage(gpu, "view-uploaded", &rest4, vtx),
            vertices: nv,
            triangles: mesh.triangles.len(),
        })
    }

    /// Replaces the colour stream (one colour per vertex, 0..1).
    pub fn set_colours(&self, gpu: &Gpu, colours: &[[f32; 3]]) {
        if colours.len() == self.vertices {
            buffer::write(gpu, &self.colours, &vec4s(colours));
        }
    }

    /// Uploads deformed positions drawn when no vertex buffer is given (CPU path).
    pub fn upload_positions(&self, gpu: &Gpu, p: &[[f32; 3]]) {
        if p.len() == self.vertices {
            buffer::write(gpu, &self.uploaded, &vec4s(p));
        }
    }

    /// Records the surface into `pass` (a target `size` pixels, this renderer's
    /// format, depth [`crate::render::target::DEPTH_FORMAT`]). `vertices`/`indices`: the simulation's
    /// buffers, else the uploaded ones.
    pub fn draw(
        &self,
        gpu: &Gpu,
        pass: &mut wgpu::RenderPass<'_>,
        frame: &Frame,
        vertices: Option<&wgpu::Buffer>,
        indices: Option<&wgpu::Buffer>,
        size: [u32; 2],
    ) {
        let cam = &frame.camera;
        let aspect = size[0] as f32 / size[1].max(1) as f32;
        let light = (cam.eye() - cam.target).normalize_or(Vec3::Z) + 0.4 * Vec3::Z;
        let light = light.normalize();
        let mode = match frame.shading {
            Shading::Colours => [0.0; 4],
            Shading::Displacement { scale } => [1.0, 1.0 / scale.max(1e-9), 0.0, 0.0],
        };
        let stops = [0.0, 0.25, 0.5, 0.75, 1.0].map(|t| {
            let c = colormap(t).map(|c| c as f32 / 255.0);
            [c[0], c[1], c[2], 1.0]
        });
        let u = Uniforms {
            mvp: cam.view_proj(aspect).to_cols_array_2d(),
            light: [light.x, light.y, light.z, 0.3],
            mode,
            stops,
        };
        gpu.queue
            .write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&u));
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.set_vertex_buffer(0, vertices.unwrap_or(&self.uploaded).slice(..));
        pass.set_vertex_buffer(1, self.rest.slice(..));
        pass.set_vertex_buffer(2, self.colours.slice(..));
        let ib = indices.unwrap_or(&self.indices);
        pass.set_index_buffer(ib.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..3 * self.triangles as u32, 0, 0..1);
    }

    /// One frame into an offscreen `size` target, as RGB8 rows (top first).
    /// The renderer must have been made for [`crate::render::target::COLOR_FORMAT`].
    pub fn render_offscreen(
        &self,
        gpu: &Gpu,
        frame: &Frame,
        vertices: Option<&wgpu::Buffer>,
        indices: Option<&wgpu::Buffer>,
        size: [u32; 2],
    ) -> Result<Vec<u8>> {
        let t = Offscreen::new(gpu, size[0], size[1])?;
        let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let mut pass = t.clear_pass(&mut enc, BACKGROUND);
            self.draw(gpu, &mut pass, frame, vertices, indices, size);
        }
        gpu.queue.submit([enc.finish()]);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!("view: {e}")));
        }
        t.read_rgb(gpu)
    }
}

const SHADER: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/shaders/render/view.wgsl"
));
