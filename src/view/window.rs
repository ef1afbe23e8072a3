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
use crate::render::target::depth_view;
use crate::scene::Scene;
use crate::view::camera::Camera;
use crate::view::draw::Renderer;
use crate::view::input::{Button, Controls, Input};
use crate::view::panel::{ColourBy, PanelState};
use crate::view::session::Session;
use std::path::PathBuf;
use std::sync::Arc;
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
pub(super) struct Gfx {
    pub(super) window: Arc<Window>,
    pub(super) surface: wgpu::Surface<'static>,
    pub(super) config: wgpu::SurfaceConfiguration,
    pub(super) depth: wgpu::TextureView,
    pub(super) gpu: Arc<Gpu>,
    pub(super) renderer: Renderer,
}

/// The egui side.
pub(super) struct Ui {
    pub(super) ctx: egui::Context,
    pub(super) state: egui_winit::State,
    pub(super) renderer: egui_wgpu::Renderer,
    pub(super) panel: PanelState,
}

/// A window running a session.
pub(super) struct Running {
    pub(super) gfx: Gfx,
    pub(super) ui: Ui,
    pub(super) session: Session,
    pub(super) controls: Controls,
    pub(super) cursor: [f32; 2],
    pub(super) shown: ColourBy,
    /// Frames drawn, and the sums of frame and step times (ms) while playing.
    pub(super) frames: usize,
    pub(super) sums: (f64, f64, usize),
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
