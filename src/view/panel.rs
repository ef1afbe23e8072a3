//! The viewer's egui side panel: what runs, the controls, the timings.

use crate::view::session::Session;

/// How the surface is coloured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColourBy {
    Label,
    Displacement,
    /// Surface stretch (mean relative edge-length change).
    Stretch,
    /// Von Mises stress of the voxel under each vertex ([`crate::view::stress`]).
    Stress,
}

/// The panel's state between frames.
#[derive(Clone, Debug)]
pub struct PanelState {
    pub playing: bool,
    pub step_requested: bool,
    pub reset_requested: bool,
    pub colour: ColourBy,
    /// Displacement at the top of the colour map (mm).
    pub scale_mm: f32,
    /// The time step edited in the panel (ms).
    pub dt_ms: f64,
    /// Wall time of the last frame (ms) and what of it was not the step.
    pub frame_ms: f64,
    pub render_ms: f64,
    /// Who renders and who simulates.
    pub adapter: String,
    pub backend: String,
    pub last_error: Option<String>,
}

impl PanelState {
    pub fn new(session: &Session, adapter: String, backend: String) -> PanelState {
        PanelState {
            playing: false,
            step_requested: false,
            reset_requested: false,
            colour: ColourBy::Label,
            scale_mm: 10.0,
            dt_ms: session.dt * 1e3,
            frame_ms: 0.0,
            render_ms: 0.0,
            adapter,
            backend,
            last_error: None,
        }
    }
}

/// Draws the panel into `ui` and records what was asked for in `st` (the
/// caller applies it: the panel never steps the simulation itself).
pub fn show(ui: &mut egui::Ui, st: &mut PanelState, s: &Session) {
    egui::Panel::left("voxframe-panel")
        .exact_size(230.0)
        .show(ui, |ui| {
            ui.heading(format!("voxframe: {}", s.scene().name));
            ui.label(format!("render: {}", st.adapter));
            ui.label(format!("simulate: {}", st.backend));
            ui.label(format!(
                "{} vertices, {} triangles\n{} frames, {} integration points",
                s.rest.positions.len(),
                s.rest.triangles.len(),
                s.sim.frames(),
                s.sim.integration_points()
            ));
            ui.separator();
            ui.horizontal(|ui| {
                let play = if st.playing { "Pause" } else { "Play" };
                if ui.button(play).clicked() {
                    st.playing = !st.playing;
                }
                if ui.button("Step").clicked() {
                    st.step_requested = true;
                }
                if ui.button("Reset").clicked() {
                    st.reset_requested = true;
                }
            });
            ui.horizontal(|ui| {
                ui.label("dt (ms)");
                ui.add(egui::DragValue::new(&mut st.dt_ms).range(0.01..=100.0).speed(0.1));
            });
            ui.label("colour by");
            ui.radio_value(&mut st.colour, ColourBy::Label, "label");
            ui.radio_value(&mut st.colour, ColourBy::Displacement, "displacement");
            ui.radio_value(&mut st.colour, ColourBy::Stretch, "surface stretch")
                .on_hover_text("mean relative edge-length change (reads the vertices back)");
            ui.radio_value(&mut st.colour, ColourBy::Stress, "von Mises stress")
                .on_hover_text("per voxel, from the displacement at the voxel corners; colours span this frame's lowest to highest value (reads the state back)");
            if st.colour == ColourBy::Displacement {
                ui.add(egui::Slider::new(&mut st.scale_mm, 0.1..=100.0).text("mm at top").logarithmic(true));
            }
            ui.separator();
            ui.label(format!(
                "step {} (t = {:.3} s)\n{:.2} ms/step\n{:.2} ms/frame ({:.2} ms not stepping)",
                s.steps,
                s.steps as f64 * s.dt,
                s.step_ms,
                st.frame_ms,
                st.render_ms
            ));
            ui.label(format!("drag spring {:.0} N/m", s.spring));
            ui.add_enabled(false, egui::Button::new("Cut"))
                .on_disabled_hover_text("The viewer's blade waits for the cutting work (issue 16); scene [[tool]] blades cut in `voxframe run`.");
            ui.separator();
            ui.small("left-drag the body: pull it\nleft-drag around it: orbit\nright/middle-drag: pan, wheel: zoom");
            if let Some(e) = &st.last_error {
                ui.colored_label(egui::Color32::LIGHT_RED, e);
            }
        });
}
