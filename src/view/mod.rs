//! The interactive viewer (`voxframe view SCENE.toml`): a window with the
//! deformed body drawn from the simulation's own buffers, an orbit camera,
//! play / step / reset, colour by label, displacement, surface stretch or von
//! Mises stress ([`stress`]), and a
//! drag spring that pulls a picked point toward the cursor.
//!
//! Everything but the window itself works headless, so tests drive it:
//! [`camera`] (orbit, pan, zoom, mouse rays), [`pick`] (ray–surface picking and
//! the drag spring), [`input`] (mouse gestures from synthetic events),
//! [`session`] (the simulation the viewer steps and drags) and [`draw`] (the
//! renderer, with an offscreen frame). [`window`] (feature `viewer`, on by
//! default) adds winit and an egui panel.
//!
//! ```no_run
//! # use voxframe::{gpu::Exec, scene::Scene, view::{session::Session, input::*, camera::Camera}};
//! let scene = Scene::from_file("assets/steak.toml").unwrap();
//! let mut s = Session::open(&scene, &Exec::Cpu).unwrap();
//! let mut c = Controls::new(Camera::framing(s.rest.bounds().unwrap()), [800, 600]);
//! c.handle(Input::Press(Button::Left, [400.0, 300.0]), &mut s).unwrap(); // picks the body
//! c.handle(Input::Move([450.0, 300.0]), &mut s).unwrap(); // the spring pulls it right
//! s.step_once().unwrap();
//! ```

pub mod camera;
pub mod draw;
#[cfg(feature = "viewer")]
mod frame;
pub mod input;
#[cfg(feature = "viewer")]
pub mod panel;
pub mod pick;
pub mod session;
#[cfg(feature = "viewer")]
mod shot;
pub mod stress;
#[cfg(feature = "viewer")]
pub mod window;
