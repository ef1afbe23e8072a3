//! `voxframe view`: the winit window, its surface and the frame loop.
//!
//! One device serves the simulation and the renderer: the window's adapter
//! makes it and hands it to voxframe ([`Gpu::from_device`]), so the renderer
//! draws the simulation's vertex and index buffers. With `--backend cpu` (or
//! `auto` on a software adapter) the simulation runs on the host and the
//! deformed vertices are uploaded each frame.
//!
//! ```no_run
//! use voxframe::view::window::{run, ViewOptions};
//! run(ViewOptions { scene: "assets/steak.toml".into(), ..Default::default() }).unwrap();
//! ```

use crate::error::{Error, Result};
use crate::gpu::{required_limits, BackendChoice, Exec, Gpu};
use crate::render::target::{clear_pass, depth_view};
use crate::scene::Scene;
use crate::view::camera::Camera;
use crate::view::draw::{label_colours, scalar_colours, Frame, Renderer, Shading, BACKGROUND};
use crate::view::input::{Button, Controls, Input};
use crate::view::panel::{self, ColourBy, PanelState};
use crate::view::session::Session;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::window::{Window, WindowId};

/// Options of `voxframe view`.
#[derive(Clone, Debug, Default)]
pub struct ViewOptions {
    pub scene: PathBuf,
    pub backend: BackendChoice,
    /// Start playing at once.
    pub play: bool,
    /// Quit after this many frames (scripted runs), printing the mean timings.
    pub frames: Option<usize>,
    /// Write the window's last frame (panel included) to this PNG (with `frames`).
    pub screenshot: Option<PathBuf>,
}

/// The surface and what draws into it.
struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    depth: wgpu::TextureView,
    gpu: Arc<Gpu>,
    renderer: Renderer,
}

/// The egui side.
struct Ui {
    ctx: egui::Context,
    state: egui_winit::State,
    renderer: egui_wgpu::Renderer,
    panel: PanelState,
}

/// A window running a session.
struct Running {
    gfx: Gfx,
    ui: Ui,
    session: Session,
    controls: Controls,
    cursor: [f32; 2],
    shown: ColourBy,
    /// Frames drawn, and the sums of frame and step times (ms) while playing.
    frames: usize,
    sums: (f64, f64, usize),
}

struct App {
    opts: ViewOptions,
    run: Option<Running>,
    error: Option<Error>,
}

/// Opens the window and runs until it is closed (or `frames` are drawn).
pub fn run(opts: ViewOptions) -> Result<()> {
    let el = EventLoop::new().map_err(|e| {
        Error::Gpu(format!(
            "view: no window system ({e}); voxframe run works headless"
        ))
    })?;
    let mut app = App {
        opts,
        run: None,
        error: None,
    };
    el.run_app(&mut app)
        .map_err(|e| Error::Gpu(format!("view: event loop: {e}")))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

fn open(el: &ActiveEventLoop, opts: &ViewOptions) -> Result<Running> {
    let scene = Scene::from_file(&opts.scene)?;
    let attrs = Window::default_attributes()
        .with_title(format!("voxframe view: {}", scene.name))
        .with_inner_size(winit::dpi::PhysicalSize::new(1280, 800));
    let window = Arc::new(
        el.create_window(attrs)
            .map_err(|e| Error::Gpu(format!("view: window: {e}")))?,
    );
    let desc = wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
        el.owned_display_handle(),
    ));
    let instance = wgpu::Instance::new(desc);
    let surface = instance
        .create_surface(window.clone())
        .map_err(|e| Error::Gpu(format!("view: surface: {e}")))?;
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        compatible_surface: Some(&surface),
        ..Default::default()
    }))
    .map_err(|e| Error::Gpu(format!("view: no adapter for the window: {e}")))?;
    let dd = wgpu::DeviceDescriptor {
        required_limits: required_limits(&adapter.limits(), None),
        ..Default::default()
    };
    let (device, queue) = pollster::block_on(adapter.request_device(&dd))
        .map_err(|e| Error::Gpu(format!("view: device: {e}")))?;
    let gpu = Arc::new(Gpu::from_device(device, queue, adapter.get_info())?);
    let soft = gpu.is_software();
    let exec = match opts.backend {
        BackendChoice::Cpu => Exec::Cpu,
        BackendChoice::Auto if soft => Exec::Cpu,
        _ => Exec::Gpu(gpu.clone()),
    };
    let size = window.inner_size();
    let caps = surface.get_capabilities(&adapter);
    let mut config = surface
        .get_default_config(&adapter, size.width.max(1), size.height.max(1))
        .ok_or_else(|| Error::Gpu("view: the adapter cannot present to this window".into()))?;
    // egui does its own gamma: a linear format when there is one.
    if let Some(f) = caps.formats.iter().find(|f| !f.is_srgb()) {
        config.format = *f;
    }
    if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
        config.usage |= wgpu::TextureUsages::COPY_SRC;
    }
    surface.configure(&gpu.device, &config);
    let session = Session::open(&scene, &exec)?;
    let renderer = Renderer::new(&gpu, config.format, &session.rest)?;
    let bounds = session.rest.bounds().unwrap_or(([0.0; 3], [1.0; 3]));
    let controls = Controls::new(Camera::framing(bounds), [config.width, config.height]);
    let ctx = egui::Context::default();
    let state = egui_winit::State::new(
        ctx.clone(),
        egui::ViewportId::ROOT,
        &window,
        Some(window.scale_factor() as f32),
        None,
        Some(gpu.limits.max_texture_dimension_2d as usize),
    );
    let er = egui_wgpu::Renderer::new(&gpu.device, config.format, Default::default());
    let backend = match &exec {
        Exec::Cpu => "CPU (vertices uploaded each frame)".to_string(),
        Exec::Gpu(g) => format!("{} (same device)", g.info.name),
    };
    let mut panel = PanelState::new(
        &session,
        format!("{} ({})", gpu.info.name, gpu.backend_name()),
        backend,
    );
    panel.playing = opts.play;
    let depth = depth_view(&gpu.device, [config.width, config.height]);
    Ok(Running {
        gfx: Gfx {
            window,
            surface,
            config,
            depth,
            gpu,
            renderer,
        },
        ui: Ui {
            ctx,
            state,
            renderer: er,
            panel,
        },
        session,
        controls,
        cursor: [0.0; 2],
        shown: ColourBy::Label,
        frames: 0,
        sums: (0.0, 0.0, 0),
    })
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.run.is_none() {
            match open(el, &self.opts) {
                Ok(r) => {
                    r.gfx.window.request_redraw();
                    self.run = Some(r);
                }
                Err(e) => {
                    self.error = Some(e);
                    el.exit();
                }
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, ev: WindowEvent) {
        let Some(r) = &mut self.run else { return };
        let used = r.ui.state.on_window_event(&r.gfx.window, &ev).consumed;
        let input = match ev {
            WindowEvent::CloseRequested => {
                el.exit();
                None
            }
            WindowEvent::Resized(s) => {
                r.resize([s.width, s.height]);
                None
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = r.frame(self.opts.screenshot.as_ref(), self.opts.frames) {
                    r.ui.panel.last_error = Some(e.to_string());
                    r.ui.panel.playing = false;
                }
                if self.opts.frames.is_some_and(|n| r.frames >= n) {
                    r.report();
                    el.exit();
                }
                r.gfx.window.request_redraw();
                None
            }
            WindowEvent::CursorMoved { position: p, .. } => {
                r.cursor = [p.x as f32, p.y as f32];
                Some(Input::Move(r.cursor))
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let b = match button {
                    MouseButton::Left => Button::Left,
                    MouseButton::Middle => Button::Middle,
                    _ => Button::Right,
                };
                Some(match state {
                    ElementState::Pressed => Input::Press(b, r.cursor),
                    ElementState::Released => Input::Release(b),
                })
            }
            WindowEvent::MouseWheel { delta, .. } => Some(Input::Scroll(match delta {
                MouseScrollDelta::LineDelta(_, y) => y,
                MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
            })),
            _ => None,
        };
        // A release always reaches the controls, so a pull ends even over the panel.
        if let Some(i) = input.filter(|i| !used || matches!(i, Input::Release(_))) {
            if let Err(e) = r.controls.handle(i, &mut r.session) {
                r.ui.panel.last_error = Some(e.to_string());
            }
        }
    }
}

impl Running {
    fn resize(&mut self, size: [u32; 2]) {
        let g = &mut self.gfx;
        g.config.width = size[0].max(1);
        g.config.height = size[1].max(1);
        g.surface.configure(&g.gpu.device, &g.config);
        g.depth = depth_view(&g.gpu.device, [g.config.width, g.config.height]);
        self.controls.size = [g.config.width, g.config.height];
    }

    /// Applies the panel's requests, steps when playing, draws.
    fn frame(&mut self, shot: Option<&PathBuf>, last: Option<usize>) -> Result<()> {
        let t0 = Instant::now();
        let p = &mut self.ui.panel;
        if std::mem::take(&mut p.reset_requested) {
            self.session.reset()?;
        }
        // A refused time step or a failed step is shown, and the frame still drawn.
        if let Err(e) = self.session.set_time_step(p.dt_ms * 1e-3) {
            p.dt_ms = self.session.dt * 1e3;
            p.last_error = Some(e.to_string());
        }
        let mut stepped = p.playing || std::mem::take(&mut p.step_requested);
        if stepped {
            if let Err(e) = self.session.step_once() {
                (p.playing, stepped) = (false, false);
                p.last_error = Some(e.to_string());
            }
        }
        let g = &self.gfx;
        if self.session.sim.surface_vertices().is_none() {
            g.renderer
                .upload_positions(&g.gpu, &self.session.sync_positions()?);
        }
        let shading = match p.colour {
            ColourBy::Displacement => Shading::Displacement {
                scale: p.scale_mm * 1e-3,
            },
            _ => Shading::Colours,
        };
        if p.colour == ColourBy::Stretch {
            g.renderer
                .set_colours(&g.gpu, &scalar_colours(&self.session.sync_stretch()?));
        } else if self.shown == ColourBy::Stretch {
            g.renderer
                .set_colours(&g.gpu, &label_colours(&self.session.rest));
        }
        self.shown = p.colour;
        let raw = self.ui.state.take_egui_input(&g.window);
        let session = &self.session;
        let mut out = self
            .ui
            .ctx
            .run_ui(raw, |ui| panel::show(ui, &mut self.ui.panel, session));
        self.ui
            .state
            .handle_platform_output(&g.window, out.platform_output);
        let prims = self.ui.ctx.tessellate(out.shapes, out.pixels_per_point);
        let (dev, queue) = (&g.gpu.device, &g.gpu.queue);
        for (id, deltas) in &out.textures_delta.set {
            for d in deltas {
                self.ui.renderer.update_texture(dev, queue, *id, d);
            }
        }
        // Applied: freed after this frame is submitted.
        let free: Vec<egui::TextureId> = out.textures_delta.free.iter().copied().collect();
        out.textures_delta.clear();
        let tex = match g.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            _ => {
                g.surface.configure(dev, &g.config);
                return Ok(());
            }
        };
        let view = tex.texture.create_view(&Default::default());
        let size = [g.config.width, g.config.height];
        let mut enc = dev.create_command_encoder(&Default::default());
        {
            let mut pass = clear_pass(&mut enc, &view, &g.depth, BACKGROUND);
            let frame = Frame::new(&self.controls.camera, shading);
            let sim = &self.session.sim;
            g.renderer.draw(
                &g.gpu,
                &mut pass,
                &frame,
                sim.surface_vertices(),
                sim.surface_indices(),
                size,
            );
        }
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: size,
            pixels_per_point: out.pixels_per_point,
        };
        let extra = self
            .ui
            .renderer
            .update_buffers(dev, queue, &mut enc, &prims, &screen);
        {
            let mut pass = enc
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("view/egui"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Load,
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            self.ui.renderer.render(&mut pass, &prims, &screen);
        }
        let grab = shot.filter(|_| last.is_some_and(|n| self.frames + 1 == n));
        let pixels = grab.map(|_| super::shot::copy_out(&g.gpu, &mut enc, &tex.texture));
        queue.submit(extra.into_iter().chain([enc.finish()]));
        if let (Some(path), Some(buf)) = (grab, pixels) {
            super::shot::write(&g.gpu, &buf, &tex.texture, path)?;
        }
        queue.present(tex);
        for id in &free {
            self.ui.renderer.free_texture(id);
        }
        self.frames += 1;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let p = &mut self.ui.panel;
        p.frame_ms = ms;
        p.render_ms = ms - if stepped { self.session.step_ms } else { 0.0 };
        if stepped {
            self.sums.0 += ms;
            self.sums.1 += self.session.step_ms;
            self.sums.2 += 1;
        }
        Ok(())
    }

    /// Prints the mean frame and step times of the frames that stepped.
    fn report(&self) {
        let (f, s, n) = self.sums;
        let n = n.max(1) as f64;
        println!(
            "view '{}': {} frames, {} steps on {}; {:.2} ms/frame = {:.2} ms/step + {:.2} ms other (render, panel, present)",
            self.session.scene().name,
            self.frames,
            self.session.steps,
            self.ui.panel.backend,
            f / n,
            s / n,
            (f - s) / n
        );
    }
}
