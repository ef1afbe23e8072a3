//! Embedding voxframe in a wgpu application: the application makes its own device, hands it to
//! voxframe, steps a scene and draws the surface with its own pipeline from voxframe's buffers.
//! `cargo run --release --example embed [-- SCENE.toml] [--steps N] [--out DIR] [--window]`:
//! headless, N steps (default 100) each followed by a frame drawn offscreen, the last one
//! written to `DIR/embed.png`; `--window`, a winit window.

use std::sync::Arc;
use voxframe::app::sim::SURFACE_VERTEX_LAYOUT;
use voxframe::gpu::{buffer, counters, required_limits, Exec, Gpu};
use voxframe::render::mesh::{view_projection, View as Cam};
use voxframe::render::target::{clear_pass, depth_state, Offscreen, COLOR_FORMAT};
use voxframe::{scene::Scene, view::session::Session};
use wgpu::{InstanceDescriptor as Desc, TextureView as View};

type Res<T> = Result<T, Box<dyn std::error::Error>>;
type Opened = (Arc<Gpu>, wgpu::Adapter, Session);

const SHADER: &str = r#"
@group(0) @binding(0) var<uniform> mvp: mat4x4<f32>;
struct V { @builtin(position) clip: vec4<f32>, @location(0) world: vec3<f32> }
@vertex fn vs(@location(0) p: vec3<f32>) -> V { return V(mvp * vec4<f32>(p, 1.0), p); }
@fragment fn fs(v: V) -> @location(0) vec4<f32> {
    let n = normalize(cross(dpdx(v.world), dpdy(v.world))); // flat normal
    let k = 0.3 + 0.7 * abs(dot(n, normalize(vec3<f32>(0.3, 0.5, 1.0))));
    return vec4<f32>(vec3<f32>(0.85, 0.45, 0.42) * k, 1.0);
}
"#;

/// The application's pipeline and its camera's bind group.
pub struct Painter(wgpu::RenderPipeline, wgpu::BindGroup);

impl Painter {
    /// A pipeline for `format` targets, an iso camera on `s`'s rest bounds.
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat, s: &Session, aspect: f32) -> Painter {
        let d = &gpu.device;
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("embed"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let pipe = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("embed"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[Some(SURFACE_VERTEX_LAYOUT)], // vec4<f32> positions, stride 16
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
        });
        let mvp = view_projection(s.rest.bounds().unwrap_or_default(), Cam::Iso, aspect);
        let ubuf = buffer::uniform(gpu, "embed-mvp", &mvp.to_cols_array());
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipe.get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: ubuf.as_entire_binding(),
            }],
        });
        Painter(pipe, bind)
    }
}

/// One frame: a step, then the surface drawn from voxframe's own buffers (no vertex readback).
pub fn frame(gpu: &Gpu, s: &mut Session, p: &Painter, color: &View, depth: &View) -> Res<()> {
    s.step_once()?;
    let gone = "the model deforms its surface on the host: no GPU buffers to draw";
    let v = s.sim.surface_vertices().ok_or(gone)?; // n × vec4<f32>, stride 16
    let i = s.sim.surface_indices().ok_or(gone)?; // 3 u32 per triangle
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    let mut pass = clear_pass(&mut enc, color, depth, [1.0; 3]);
    pass.set_pipeline(&p.0);
    pass.set_bind_group(0, &p.1, &[]);
    pass.set_vertex_buffer(0, v.slice(..));
    pass.set_index_buffer(i.slice(..), wgpu::IndexFormat::Uint32);
    pass.draw_indexed(0..3 * s.rest.triangles.len() as u32, 0, 0..1); // read per frame: cuts change it
    drop(pass);
    gpu.queue.submit([enc.finish()]);
    Ok(())
}

/// The application's own device (the limits voxframe documents), handed to voxframe; the scene.
pub fn open(inst: &wgpu::Instance, surf: Option<&wgpu::Surface>, scene: &str) -> Res<Opened> {
    let mut opts = wgpu::RequestAdapterOptions::default();
    opts.compatible_surface = surf;
    let adapter = pollster::block_on(inst.request_adapter(&opts))?;
    let mut desc = wgpu::DeviceDescriptor::default();
    desc.required_limits = required_limits(&adapter.limits(), None);
    let (device, queue) = pollster::block_on(adapter.request_device(&desc))?;
    let gpu = Arc::new(Gpu::from_device(device, queue, adapter.get_info())?);
    let scene = Scene::from_file(std::path::Path::new(scene))?;
    let s = Session::open(&scene, &Exec::Gpu(gpu.clone()))?;
    Ok((gpu, adapter, s))
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |f: &str| args.windows(2).find(|w| w[0] == f).map(|w| w[1].as_str());
    let steps: usize = flag("--steps").unwrap_or("100").parse()?;
    let out = std::path::Path::new(flag("--out").unwrap_or("."));
    let steak = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/steak.toml").to_string();
    let scene = args.iter().find(|a| a.ends_with(".toml")).unwrap_or(&steak);
    #[cfg(feature = "viewer")] // winit comes with voxframe's default `viewer` feature
    if args.iter().any(|a| a == "--window") {
        return window::run(scene);
    }
    let inst = wgpu::Instance::new(Desc::new_without_display_handle().with_env());
    let (gpu, _, mut s) = open(&inst, None, scene)?;
    let t = Offscreen::new(&gpu, 768, 576)?;
    let p = Painter::new(&gpu, COLOR_FORMAT, &s, 768.0 / 576.0);
    let (before, start) = (counters::snapshot(), std::time::Instant::now());
    for _ in 0..steps {
        frame(&gpu, &mut s, &p, &t.color, &t.depth)?;
    }
    gpu.device.poll(wgpu::PollType::wait_indefinitely())?;
    let ms = start.elapsed().as_secs_f64() * 1e3 / steps.max(1) as f64;
    let c = counters::snapshot().since(&before);
    std::fs::create_dir_all(out)?;
    let png = out.join("embed.png");
    voxframe::render::slices::write_rgb(&png, 768, 576, &t.read_rgb(&gpu)?)?;
    let (n, name) = (steps.max(1) as f64, (&s.scene().name, &gpu.info.name));
    println!("embed: '{}' on {}: {steps} frames at {ms:.2} ms (step + draw); {:.1} readbacks, {:.0} bytes a frame (solver scalars; vertices drawn from voxframe's buffer) -> {}", name.0, name.1, c.readbacks as f64 / n, c.bytes_read as f64 / n, png.display());
    Ok(())
}

#[cfg(feature = "viewer")]
mod window {
    use super::*;
    use wgpu::Surface;
    use winit::window::{Window, WindowId};
    use winit::{application::ApplicationHandler, event::WindowEvent, event_loop::ActiveEventLoop};

    /// The window, its surface and depth; the device and the scene drawn.
    type Gfx = (Arc<Window>, Surface<'static>, View);
    type Shown = (Gfx, Arc<Gpu>, Session, Painter);

    struct App(String, Option<Shown>, Option<String>);

    pub fn run(scene: &str) -> Res<()> {
        let mut app = App(scene.into(), None, None);
        winit::event_loop::EventLoop::new()?.run_app(&mut app)?;
        app.2.map_or(Ok(()), |e| Err(e.into()))
    }

    fn show(el: &ActiveEventLoop, scene: &str) -> Res<Shown> {
        let window = Arc::new(el.create_window(Default::default())?);
        let display = Box::new(el.owned_display_handle());
        let inst = wgpu::Instance::new(Desc::new_with_display_handle_from_env(display));
        let surface = inst.create_surface(window.clone())?;
        let (gpu, adapter, s) = open(&inst, Some(&surface), scene)?;
        let (w, h) = window.inner_size().into();
        let c = surface
            .get_default_config(&adapter, w, h)
            .ok_or("cannot present")?;
        surface.configure(&gpu.device, &c);
        let p = Painter::new(&gpu, c.format, &s, c.width as f32 / c.height as f32);
        let depth = voxframe::render::target::depth_view(&gpu.device, [c.width, c.height]);
        Ok(((window, surface, depth), gpu, s, p))
    }

    impl ApplicationHandler for App {
        fn resumed(&mut self, el: &ActiveEventLoop) {
            match show(el, &self.0) {
                Ok(s) => self.1 = Some(s),
                Err(e) => (self.2, _) = (Some(e.to_string()), el.exit()),
            }
        }
        fn window_event(&mut self, el: &ActiveEventLoop, _: WindowId, ev: WindowEvent) {
            let Some(((window, surface, depth), gpu, s, p)) = &mut self.1 else {
                return;
            };
            match ev {
                WindowEvent::CloseRequested => el.exit(),
                WindowEvent::RedrawRequested => {
                    if let wgpu::CurrentSurfaceTexture::Success(t) = surface.get_current_texture() {
                        let view = t.texture.create_view(&Default::default());
                        if let Err(e) = frame(gpu, s, p, &view, depth) {
                            (self.2, _) = (Some(e.to_string()), el.exit());
                        }
                        gpu.queue.present(t);
                    }
                    window.request_redraw();
                }
                _ => {}
            }
        }
    }
}
