//! Offscreen PNG renders of a [`TriMesh`] through a wgpu render pipeline
//! (`shaders/render/mesh.wgsl`) on the simulation's own adapter.
//!
//! Orthographic camera framing the mesh's bounds (5 % margin), fixed views
//! ([`View`]), Lambert shading with a headlight plus ambient, a depth buffer,
//! and a background colour. Colours: by label (fixed 8-colour palette,
//! `label % 8`) or by a per-vertex scalar through [`colormap`], with a colour bar
//! (minimum at the bottom) in a strip on the right; the bar has no text, the
//! range is returned in [`RenderInfo`].
//!
//! ```no_run
//! # use voxframe::{gpu::Gpu, mesh::TriMesh, render::mesh::*};
//! # let gpu = Gpu::new().unwrap(); let mesh = TriMesh::default();
//! render_png(&gpu, &mesh, &RenderOptions::default(), std::path::Path::new("out.png")).unwrap();
//! ```

use crate::error::{Error, Result};
use crate::gpu::{buffer, Gpu};
use crate::mesh::TriMesh;
use crate::render::slices::{colormap, write_rgb};
use crate::render::target::{surface_pipeline, Offscreen, COLOR_FORMAT};
use glam::{Mat4, Vec3, Vec4};
use std::path::Path;

/// Camera direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum View {
    /// Looking along +y, z up.
    Front,
    /// Looking along −x, z up.
    Side,
    /// Looking along −z, y up.
    Top,
    /// Looking along (−1, 1, −1), z up.
    Iso,
}

impl View {
    pub const ALL: [View; 4] = [View::Front, View::Side, View::Top, View::Iso];

    pub fn name(&self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
            View::Top => "top",
            View::Iso => "iso",
        }
    }

    /// (viewing direction, up).
    fn axes(&self) -> (Vec3, Vec3) {
        match self {
            View::Front => (Vec3::Y, Vec3::Z),
            View::Side => (-Vec3::X, Vec3::Z),
            View::Top => (-Vec3::Z, Vec3::Y),
            View::Iso => (Vec3::new(-1.0, 1.0, -1.0).normalize(), Vec3::Z),
        }
    }
}

/// How to colour the mesh.
#[derive(Clone, Debug, PartialEq)]
pub enum ColorBy {
    ByLabel,
    /// One value per vertex; the colour bar spans its finite range.
    ByScalar(Vec<f32>),
}

/// Render settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    pub view: View,
    pub width: u32,
    pub height: u32,
    pub color: ColorBy,
    /// Background RGB.
    pub background: [u8; 3],
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            view: View::Iso,
            width: 512,
            height: 512,
            color: ColorBy::ByLabel,
            background: [24, 26, 32],
        }
    }
}

/// What was drawn.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderInfo {
    /// Pixel columns used by the mesh viewport (the colour bar takes the rest).
    pub viewport_width: u32,
    /// Scalar range of the colour bar (ByScalar).
    pub range: Option<(f32, f32)>,
}

/// Label palette (label % 8).
pub const PALETTE: [[u8; 3]; 8] = [
    [230, 159, 0],
    [86, 180, 233],
    [0, 158, 115],
    [240, 228, 66],
    [0, 114, 178],
    [213, 94, 0],
    [204, 121, 167],
    [200, 200, 200],
];

/// Width of the colour-bar strip for a `width`-pixel image.
pub fn bar_width(width: u32) -> u32 {
    (width / 12).max(4)
}

/// World → clip transform framing `bounds` for `view` at `aspect` = w / h.
pub fn view_projection(bounds: ([f32; 3], [f32; 3]), view: View, aspect: f32) -> Mat4 {
    let (lo, hi) = (Vec3::from(bounds.0), Vec3::from(bounds.1));
    let c = 0.5 * (lo + hi);
    let r = (0.5 * (hi - lo).length()).max(1e-6);
    let (dir, up) = view.axes();
    let eye = c - dir * (2.0 * r);
    let v = Mat4::look_at_rh(eye, c, up);
    // Extents of the 8 corners in view space.
    let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for k in 0..8 {
        let p = Vec3::new(
            if k & 1 == 1 { hi.x } else { lo.x },
            if k & 2 == 2 { hi.y } else { lo.y },
            if k & 4 == 4 { hi.z } else { lo.z },
        );
        let q = v.transform_point3(p);
        x0 = x0.min(q.x);
        x1 = x1.max(q.x);
        y0 = y0.min(q.y);
        y1 = y1.max(q.y);
    }
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let mut hw = 0.5 * (x1 - x0).max(1e-6) * 1.05;
    let mut hh = 0.5 * (y1 - y0).max(1e-6) * 1.05;
    if hw / hh < aspect {
        hw = hh * aspect;
    } else {
        hh = hw / aspect;
    }
    let p = Mat4::orthographic_rh(cx - hw, cx + hw, cy - hh, cy + hh, 0.5 * r, 3.5 * r);
    p * v
}

/// Pixel position (x right, y down, continuous) of world point `p` under `m`
/// in a viewport of `w` × `h` pixels.
pub fn project(m: &Mat4, p: [f32; 3], w: u32, h: u32) -> [f32; 2] {
    let q = *m * Vec4::new(p[0], p[1], p[2], 1.0);
    let (nx, ny) = (q.x / q.w, q.y / q.w);
    [(nx + 1.0) * 0.5 * w as f32, (1.0 - ny) * 0.5 * h as f32]
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    mvp: [[f32; 4]; 4],
    /// Light direction (world, towards the light), ambient in w.
    light: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Vertex {
    pos: [f32; 3],
    nrm: [f32; 3],
    col: [f32; 3],
}

/// Renders into an RGB8 image (row-major, top row first).
pub fn render_rgb(gpu: &Gpu, mesh: &TriMesh, o: &RenderOptions) -> Result<(Vec<u8>, RenderInfo)> {
    let (w, h) = (o.width, o.height);
    let maxd = gpu.limits.max_texture_dimension_2d;
    if w < 16 || h < 16 || w > maxd || h > maxd {
        return Err(Error::Model(format!(
            "render: image size {w}x{h} outside 16..={maxd}"
        )));
    }
    let nv = mesh.positions.len();
    if let Some(i) = mesh.triangles.iter().flatten().find(|&&i| i as usize >= nv) {
        return Err(Error::Model(format!(
            "render: triangle index {i} >= {nv} vertices"
        )));
    }
    let Some(bounds) = mesh.bounds() else {
        return Err(Error::Model("render: empty mesh".into()));
    };
    // Per-vertex colours.
    let mut info = RenderInfo::default();
    let cols: Vec<[f32; 3]> = match &o.color {
        ColorBy::ByLabel => (0..nv)
            .map(|i| {
                let l = mesh.labels.get(i).copied().unwrap_or(0) as usize;
                PALETTE[l % 8].map(|c| c as f32 / 255.0)
            })
            .collect(),
        ColorBy::ByScalar(s) => {
            if s.len() != nv {
                return Err(Error::Model(format!(
                    "render: {} scalars for {nv} vertices",
                    s.len()
                )));
            }
            let (lo, hi) = s
                .iter()
                .filter(|v| v.is_finite())
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
            info.range = Some((lo, hi));
            let span = if hi > lo { hi - lo } else { 1.0 };
            s.iter()
                .map(|&v| {
                    if v.is_finite() {
                        colormap(((v - lo) / span) as f64).map(|c| c as f32 / 255.0)
                    } else {
                        [0.3; 3]
                    }
                })
                .collect()
        }
    };
    let bar = if info.range.is_some() {
        bar_width(w)
    } else {
        0
    };
    let vw = w - bar;
    info.viewport_width = vw;
    let normals = mesh.vertex_normals();
    // Non-indexed triangle list (flat arrays, no index-format limits).
    let mut verts = Vec::with_capacity(mesh.triangles.len() * 3);
    for t in &mesh.triangles {
        for &i in t {
            let i = i as usize;
            verts.push(Vertex {
                pos: mesh.positions[i],
                nrm: normals[i],
                col: cols[i],
            });
        }
    }
    let m = view_projection(bounds, o.view, vw as f32 / h as f32);
    let (dir, up) = o.view.axes();
    let light = (-dir + 0.4 * up).normalize();
    let uni = Uniforms {
        mvp: m.to_cols_array_2d(),
        light: [light.x, light.y, light.z, 0.25],
    };
    let ubuf = buffer::uniform(gpu, "render-uniforms", &uni);
    let vbuf = buffer::with_usage(gpu, "render-vertices", &verts, wgpu::BufferUsages::VERTEX);
    let dev = &gpu.device;
    let scope = dev.push_error_scope(wgpu::ErrorFilter::Validation);
    let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3];
    let layout = wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<Vertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &attrs,
    };
    let pipe = surface_pipeline(dev, "render/mesh", SHADER, &[Some(layout)], COLOR_FORMAT);
    let target = Offscreen::new(gpu, w, h)?;
    let bg = kernel_bind(gpu, &pipe, &ubuf);
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut pass = target.clear_pass(&mut enc, o.background.map(|c| c as f64 / 255.0));
        pass.set_viewport(0.0, 0.0, vw as f32, h as f32, 0.0, 1.0);
        pass.set_pipeline(&pipe);
        pass.set_bind_group(0, &bg, &[]);
        pass.set_vertex_buffer(0, vbuf.slice(..));
        pass.draw(0..verts.len() as u32, 0..1);
    }
    gpu.queue.submit([enc.finish()]);
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(Error::Gpu(format!("render: {e}")));
    }
    let mut rgb = target.read_rgb(gpu)?;
    if bar > 0 {
        // Colour bar: a strip with a 2-pixel background gap, min at the bottom.
        let margin = h as usize / 10;
        for y in margin..h as usize - margin {
            let t = 1.0 - (y - margin) as f64 / (h as usize - 2 * margin - 1).max(1) as f64;
            let c = colormap(t);
            for x in (vw + 2) as usize..(w - 2) as usize {
                rgb[(y * w as usize + x) * 3..][..3].copy_from_slice(&c);
            }
        }
    }
    Ok((rgb, info))
}

fn kernel_bind(gpu: &Gpu, pipe: &wgpu::RenderPipeline, ubuf: &wgpu::Buffer) -> wgpu::BindGroup {
    gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipe.get_bind_group_layout(0),
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: ubuf.as_entire_binding(),
        }],
    })
}

const SHADER: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/shaders/render/mesh.wgsl"
));

/// Renders `mesh` and writes an RGB PNG at `path`.
pub fn render_png(gpu: &Gpu, mesh: &TriMesh, o: &RenderOptions, path: &Path) -> Result<RenderInfo> {
    let (rgb, info) = render_rgb(gpu, mesh, o)?;
    write_rgb(path, o.width as usize, o.height as usize, &rgb)?;
    Ok(info)
}
