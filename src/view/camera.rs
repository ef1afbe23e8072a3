//! The viewer's orbit camera: a perspective eye on a sphere around a target,
//! turned by yaw and pitch (z up), moved by pan and zoom; and the mouse ray
//! through a pixel, for picking.
//!
//! ```
//! use voxframe::view::camera::Camera;
//! let mut c = Camera::framing(([0.0; 3], [1.0; 3]));
//! let before = c.eye();
//! c.orbit_by(40.0, 0.0);
//! assert!(c.eye().distance(before) > 0.0);
//! let (o, d) = c.ray([320.0, 240.0], [640, 480]); // centre pixel
//! assert!((o + d * c.distance - c.target).length() < 1e-3);
//! ```

use glam::{Mat4, Vec3, Vec4};

/// Radians turned per pixel of orbit drag.
const ORBIT_RAD_PER_PX: f32 = 0.008;

/// An orbit camera (z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The point looked at and orbited around.
    pub target: Vec3,
    /// Angle of the eye around z from +x (radians).
    pub yaw: f32,
    /// Elevation of the eye above the xy plane (radians, within ±89°).
    pub pitch: f32,
    /// Eye–target distance.
    pub distance: f32,
    /// Vertical field of view (radians).
    pub fov_y: f32,
}

impl Camera {
    /// Looks at the centre of `bounds` from the front-left, above, with the box filling the view.
    pub fn framing(bounds: ([f32; 3], [f32; 3])) -> Camera {
        let (lo, hi) = (Vec3::from(bounds.0), Vec3::from(bounds.1));
        let r = (0.5 * (hi - lo).length()).max(1e-4);
        let fov_y = 40f32.to_radians();
        Camera {
            target: 0.5 * (lo + hi),
            yaw: -60f32.to_radians(),
            pitch: 35f32.to_radians(),
            distance: 1.15 * r / (0.5 * fov_y).sin(),
            fov_y,
        }
    }

    /// Unit vector from the target to the eye.
    fn back(&self) -> Vec3 {
        let (cp, sp) = (self.pitch.cos(), self.pitch.sin());
        Vec3::new(cp * self.yaw.cos(), cp * self.yaw.sin(), sp)
    }

    /// Where the eye is.
    pub fn eye(&self) -> Vec3 {
        self.target + self.distance * self.back()
    }

    /// World → view transform.
    pub fn view(&self) -> Mat4 {
        Mat4::look_at_rh(self.eye(), self.target, Vec3::Z)
    }

    /// World → clip transform at `aspect` = width / height (depth 0..1).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let near = (self.distance * 0.01).max(1e-5);
        let far = self.distance * 20.0;
        Mat4::perspective_rh(self.fov_y, aspect.max(1e-3), near, far) * self.view()
    }

    /// Ray (origin at the eye, unit direction) through pixel `px` (x right,
    /// y down) of a `size` viewport.
    pub fn ray(&self, px: [f32; 2], size: [u32; 2]) -> (Vec3, Vec3) {
        let (w, h) = (size[0].max(1) as f32, size[1].max(1) as f32);
        let inv = self.view_proj(w / h).inverse();
        let ndc = [2.0 * px[0] / w - 1.0, 1.0 - 2.0 * px[1] / h];
        let far = inv * Vec4::new(ndc[0], ndc[1], 1.0, 1.0);
        let far = far.truncate() / far.w;
        let eye = self.eye();
        (eye, (far - eye).normalize_or(-self.back()))
    }

    /// Orbits by a mouse drag of `dx`, `dy` pixels (right turns the object right).
    pub fn orbit_by(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * ORBIT_RAD_PER_PX;
        let lim = 89f32.to_radians();
        self.pitch = (self.pitch + dy * ORBIT_RAD_PER_PX).clamp(-lim, lim);
    }

    /// Pans by a mouse drag of `dx`, `dy` pixels in a viewport `height` pixels
    /// tall: the point under the cursor follows it (at the target's depth).
    pub fn pan_by(&mut self, dx: f32, dy: f32, height: u32) {
        let per_px = 2.0 * self.distance * (0.5 * self.fov_y).tan() / height.max(1) as f32;
        let right = self.back().cross(Vec3::Z).normalize_or(Vec3::X) * -1.0;
        let up = right.cross(-self.back());
        self.target += (-dx * right + dy * up) * per_px;
    }

    /// Zooms by `steps` wheel notches (positive: closer), 10 % per notch.
    pub fn zoom_by(&mut self, steps: f32) {
        self.distance = (self.distance * 0.9f32.powf(steps)).max(1e-5);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pan_moves_the_target_with_the_cursor_and_zoom_closer() {
        let mut c = Camera::framing(([0.0; 3], [1.0; 3]));
        let m = c.view_proj(1.0);
        let t0 = c.target;
        c.pan_by(50.0, 0.0, 500);
        // The old target now projects to the right of the centre (it moved with the cursor).
        let q = c.view_proj(1.0).project_point3(t0);
        assert!(q.x > 0.05, "{q:?}");
        assert!(m.project_point3(t0).x.abs() < 1e-4);
        let d = c.distance;
        c.zoom_by(2.0);
        assert!(c.distance < d);
    }

    #[test]
    fn ray_through_a_projected_point_passes_through_it() {
        let c = Camera::framing(([-1.0; 3], [2.0, 1.0, 0.5]));
        let p = Vec3::new(0.3, -0.2, 0.1);
        let q = c.view_proj(640.0 / 480.0).project_point3(p);
        let px = [(q.x + 1.0) * 320.0, (1.0 - q.y) * 240.0];
        let (o, d) = c.ray(px, [640, 480]);
        let miss = (p - o).cross(d).length();
        assert!(miss < 1e-3, "{miss}");
    }
}
