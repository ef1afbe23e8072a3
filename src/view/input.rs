//! Mouse gestures, independent of the window system so tests can send
//! synthetic events: left drag on the body pulls it (drag spring), left drag
//! elsewhere orbits, right or middle drag pans, the wheel zooms.
//!
//! ```
//! use voxframe::view::{camera::Camera, input::{Button, Controls, Input}};
//! let mut c = Controls::new(Camera::framing(([0.0; 3], [1.0; 3])), [640, 480]);
//! let yaw = c.camera.yaw;
//! // No session: a left drag always orbits.
//! c.handle_camera(Input::Press(Button::Left, [10.0, 10.0]));
//! c.handle_camera(Input::Move([60.0, 10.0]));
//! assert_ne!(c.camera.yaw, yaw);
//! ```

use crate::error::Result;
use crate::view::camera::Camera;
use crate::view::session::Session;

/// A mouse button.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Button {
    Left,
    Middle,
    Right,
}

/// One input event, in window pixels (x right, y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Input {
    Press(Button, [f32; 2]),
    Move([f32; 2]),
    Release(Button),
    /// Wheel notches, positive away from the user (zoom in).
    Scroll(f32),
}

/// What a held button is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gesture {
    Orbit,
    Pan,
    /// Pulling a picked point of the body.
    Pull,
}

/// Camera, viewport and the gesture in progress.
#[derive(Clone, Debug)]
pub struct Controls {
    pub camera: Camera,
    /// Viewport size in pixels.
    pub size: [u32; 2],
    pub gesture: Option<Gesture>,
    cursor: [f32; 2],
}

impl Controls {
    pub fn new(camera: Camera, size: [u32; 2]) -> Controls {
        Controls {
            camera,
            size,
            gesture: None,
            cursor: [0.0; 2],
        }
    }

    /// Handles `ev` with a session: a left press on the body starts a pull.
    pub fn handle(&mut self, ev: Input, session: &mut Session) -> Result<()> {
        match ev {
            Input::Press(Button::Left, p) => {
                self.cursor = p;
                let (o, d) = self.camera.ray(p, self.size);
                self.gesture = Some(match session.start_drag(o, d)? {
                    true => Gesture::Pull,
                    false => Gesture::Orbit,
                });
            }
            Input::Move(p) if self.gesture == Some(Gesture::Pull) => {
                self.cursor = p;
                let (o, d) = self.camera.ray(p, self.size);
                session.move_drag(o, d);
            }
            Input::Release(Button::Left) if self.gesture == Some(Gesture::Pull) => {
                self.gesture = None;
                session.end_drag()?;
            }
            other => self.handle_camera(other),
        }
        Ok(())
    }

    /// Handles `ev` for the camera only (left drag orbits).
    pub fn handle_camera(&mut self, ev: Input) {
        match ev {
            Input::Press(b, p) => {
                self.cursor = p;
                self.gesture = Some(match b {
                    Button::Left => Gesture::Orbit,
                    _ => Gesture::Pan,
                });
            }
            Input::Move(p) => {
                let (dx, dy) = (p[0] - self.cursor[0], p[1] - self.cursor[1]);
                self.cursor = p;
                match self.gesture {
                    Some(Gesture::Orbit) => self.camera.orbit_by(dx, dy),
                    Some(Gesture::Pan) => self.camera.pan_by(dx, dy, self.size[1]),
                    _ => {}
                }
            }
            Input::Release(_) => self.gesture = None,
            Input::Scroll(s) => self.camera.zoom_by(s),
        }
    }
}
