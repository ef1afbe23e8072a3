//! Picking a surface point with the mouse ray, and the drag spring that pulls
//! it toward the cursor.
//!
//! The picked point is kept as a material point (barycentric in its triangle,
//! hence a rest position), so the spring acts on the same material while the
//! body moves. The cursor's target lies on the plane through the picked point
//! facing the camera (the plane is fixed at the press).
//!
//! ```
//! use glam::Vec3;
//! use voxframe::view::pick::pick;
//! let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
//! let hit = pick(&p, &[[0, 1, 2]], Vec3::new(0.2, 0.2, 1.0), -Vec3::Z).unwrap();
//! assert!((hit.t - 1.0).abs() < 1e-6 && hit.triangle == 0);
//! ```

use glam::{DVec3, Vec3};

/// Where a ray meets the surface first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub triangle: usize,
    /// Barycentric weights of the triangle's three vertices.
    pub bary: [f32; 3],
    /// Distance along the (unit) ray.
    pub t: f32,
}

impl Hit {
    /// The hit point on a mesh with vertex `positions` (rest or deformed).
    pub fn point(&self, positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec3 {
        let tri = triangles[self.triangle];
        (0..3)
            .map(|k| Vec3::from(positions[tri[k] as usize]) * self.bary[k])
            .sum()
    }
}

/// The nearest triangle the ray `o + t d` (t > 0) crosses (Möller–Trumbore, both faces).
pub fn pick(positions: &[[f32; 3]], triangles: &[[u32; 3]], o: Vec3, d: Vec3) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    for (i, tri) in triangles.iter().enumerate() {
        let at = |k: usize| positions.get(tri[k] as usize).map(|&p| Vec3::from(p));
        let (Some(a), Some(b), Some(c)) = (at(0), at(1), at(2)) else {
            continue;
        };
        let (e1, e2) = (b - a, c - a);
        let q = d.cross(e2);
        let det = e1.dot(q);
        if det.abs() < 1e-12 {
            continue;
        }
        let s = o - a;
        let u = s.dot(q) / det;
        let r = s.cross(e1);
        let v = d.dot(r) / det;
        let t = e2.dot(r) / det;
        if u < 0.0 || v < 0.0 || u + v > 1.0 || t <= 0.0 {
            continue;
        }
        if best.is_none_or(|h| t < h.t) {
            best = Some(Hit {
                triangle: i,
                bary: [1.0 - u - v, u, v],
                t,
            });
        }
    }
    best
}

/// A drag in progress: the material point held and the cursor's target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drag {
    /// The held point at rest (where the spring force is applied).
    pub rest: DVec3,
    /// The drag plane: a point on it and its normal (toward the camera).
    plane: (Vec3, Vec3),
    /// Where the cursor's ray meets the drag plane.
    pub target: Vec3,
}

impl Drag {
    /// Starts a drag at `hit`, whose deformed position is `at`, seen along `view_dir`.
    pub fn start(rest: DVec3, at: Vec3, view_dir: Vec3) -> Drag {
        Drag {
            rest,
            plane: (at, -view_dir.normalize_or(Vec3::Z)),
            target: at,
        }
    }

    /// Moves the target to where the ray `o + t d` meets the drag plane (kept
    /// when the ray runs parallel to it).
    pub fn move_to(&mut self, o: Vec3, d: Vec3) {
        let (p, n) = self.plane;
        let den = d.dot(n);
        if den.abs() > 1e-6 {
            let t = (p - o).dot(n) / den;
            if t > 0.0 {
                self.target = o + t * d;
            }
        }
    }

    /// The spring force `k (target − current)` (N) on the held point, now at `current`.
    pub fn force(&self, current: DVec3, k: f64) -> DVec3 {
        k * (self.target.as_dvec3() - current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_of_two_stacked_triangles_is_picked() {
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 0.5],
            [1.0, 0.0, 0.5],
            [0.0, 1.0, 0.5],
        ];
        let t = [[0, 1, 2], [3, 4, 5]];
        let h = pick(&p, &t, Vec3::new(0.25, 0.25, 2.0), -Vec3::Z).unwrap();
        assert_eq!(h.triangle, 1);
        let at = h.point(&p, &t);
        assert!((at - Vec3::new(0.25, 0.25, 0.5)).length() < 1e-5, "{at}");
        assert!(pick(&p, &t, Vec3::new(2.0, 2.0, 2.0), -Vec3::Z).is_none());
    }

    #[test]
    fn the_drag_target_follows_the_ray_on_the_plane() {
        let mut d = Drag::start(DVec3::ZERO, Vec3::ZERO, -Vec3::Z);
        d.move_to(Vec3::new(0.3, 0.0, 5.0), -Vec3::Z);
        assert!((d.target - Vec3::new(0.3, 0.0, 0.0)).length() < 1e-6);
        let f = d.force(DVec3::ZERO, 10.0);
        assert!((f - DVec3::new(3.0, 0.0, 0.0)).length() < 1e-5, "{f}");
    }
}
