//! One frame of `voxframe view` (see [`super::window`]): the panel's
//! requests, a step when playing, the body and the egui panel drawn into the
//! window's surface, the frame and step times.

use super::draw::{label_colours, scalar_colours, Frame, Shading, BACKGROUND};
use super::panel::{self, ColourBy};
use super::window::Running;
use crate::error::Result;
use crate::render::target::{clear_pass, depth_view};
use std::path::PathBuf;
use std::time::Instant;

impl Running {
    pub(super) fn resize(&mut self, size: [u32; 2]) {
        let g = &mut self.gfx;
        g.config.width = size[0].max(1);
        g.config.height = size[1].max(1);
        g.surface.configure(&g.gpu.device, &g.config);
        g.depth = depth_view(&g.gpu.device, [g.config.width, g.config.height]);
        self.controls.size = [g.config.width, g.config.height];
    }

    /// Applies the panel's requests, steps when playing, draws.
    pub(super) fn frame(&mut self, shot: Option<&PathBuf>, last: Option<usize>) -> Result<()> {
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
        match p.colour {
            ColourBy::Stretch => g
                .renderer
                .set_colours(&g.gpu, &scalar_colours(&self.session.sync_stretch()?)),
            ColourBy::Stress => g
                .renderer
                .set_colours(&g.gpu, &scalar_colours(&self.session.sync_stress()?)),
            _ if matches!(self.shown, ColourBy::Stretch | ColourBy::Stress) => g
                .renderer
                .set_colours(&g.gpu, &label_colours(&self.session.rest)),
            _ => {}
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
    pub(super) fn report(&self) {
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
