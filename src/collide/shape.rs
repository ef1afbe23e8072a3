//! Obstacle shapes (`[[obstacle]]`, also the cutting tools' blades): each is a
//! closed triangulated surface (counter-clockwise seen from outside, so the LDI
//! finds entries and exits), an inside test and a bounding box, at rest; an
//! [`Obstacle`] adds the keyframed [`Path`] that places it at time `t`.
//!
//! - `Box`: `min`/`max` corners, 12 triangles.
//! - `Sphere`: an icosphere of `subdivisions` (20·4^s triangles, vertices on the
//!   sphere, so its volume is below `4/3 π r³`: by 0.86 % at s = 3, 0.22 % at 4,
//!   0.054 % at 5, 0.014 % at 6; the deficit quarters with each subdivision).
//! - `Plane`: the half-space behind `point` (opposite `normal`), closed as a slab
//!   of half-width `extent` across and depth `extent` behind the plane, centred on
//!   `point` (the collision only ever sees where it overlaps a body).
//! - `Mesh`: any closed mesh (OBJ/STL through [`crate::mesh::load`]); inside by
//!   the generalised winding number.

use super::{Aabb, Path, Rigid};
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use glam::DVec3;

/// A rigid closed shape at rest.
///
/// ```
/// use voxframe::collide::Shape;
/// let s = Shape::sphere([0.0; 3], 0.1, 3).unwrap();
/// assert!(s.contains([0.05, 0.0, 0.0]) && !s.contains([0.11, 0.0, 0.0]));
/// let v = s.surface().enclosed_volume();
/// assert!((v / (4.0 / 3.0 * std::f64::consts::PI * 1e-3) - 1.0).abs() < 0.01); // 0.86 % below
/// ```
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Box {
        min: [f64; 3],
        max: [f64; 3],
    },
    Sphere {
        center: [f64; 3],
        radius: f64,
        subdivisions: u32,
    },
    Plane {
        point: [f64; 3],
        normal: [f64; 3],
        extent: f64,
    },
    Mesh(TriMesh),
}

impl Shape {
    /// A box from its corners; refused unless `min < max` on every axis.
    pub fn cuboid(min: [f64; 3], max: [f64; 3]) -> Result<Self> {
        let ok = (0..3).all(|a| min[a].is_finite() && max[a].is_finite() && min[a] < max[a]);
        if !ok {
            return Err(Error::Model(format!(
                "box {min:?}..{max:?}: needs min < max on every axis"
            )));
        }
        Ok(Shape::Box { min, max })
    }

    /// A sphere; `subdivisions` ≤ 7 (327 680 triangles).
    pub fn sphere(center: [f64; 3], radius: f64, subdivisions: u32) -> Result<Self> {
        if !(radius > 0.0 && radius.is_finite()) || center.iter().any(|c| !c.is_finite()) {
            return Err(Error::Model(format!(
                "sphere: radius {radius} must be > 0, centre finite"
            )));
        }
        if subdivisions > 7 {
            return Err(Error::Model(format!(
                "sphere: {subdivisions} subdivisions (at most 7)"
            )));
        }
        Ok(Shape::Sphere {
            center,
            radius,
            subdivisions,
        })
    }

    /// The half-space behind `point` along `-normal`, closed as a slab of `extent`.
    pub fn plane(point: [f64; 3], normal: [f64; 3], extent: f64) -> Result<Self> {
        let n = DVec3::from(normal);
        if !(n.length() > 0.0 && n.is_finite() && extent > 0.0 && extent.is_finite()) {
            return Err(Error::Model(format!(
                "plane: normal {normal:?} must be non-zero and extent {extent} > 0"
            )));
        }
        Ok(Shape::Plane {
            point,
            normal: n.normalize().to_array(),
            extent,
        })
    }

    /// A closed, consistently oriented mesh (outward normals); `name` goes into errors.
    pub fn mesh(m: TriMesh, name: &str) -> Result<Self> {
        let c = m.closure();
        if m.triangles.is_empty() || !c.watertight() {
            return Err(Error::Model(format!(
                "{name}: obstacle meshes must be closed ({} open or non-manifold edges)",
                c.bad_edges + c.misoriented_edges
            )));
        }
        let mut m = m;
        if m.enclosed_volume() < 0.0 {
            m.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        }
        Ok(Shape::Mesh(m))
    }

    /// The point rotations turn about: box/sphere centre, plane point, mesh box centre.
    pub fn pivot(&self) -> [f64; 3] {
        match self {
            Shape::Box { min, max } => [0, 1, 2].map(|a| 0.5 * (min[a] + max[a])),
            Shape::Sphere { center, .. } => *center,
            Shape::Plane { point, .. } => *point,
            Shape::Mesh(m) => {
                let b = Aabb::of_points(m.positions.iter()).expect("checked non-empty");
                [0, 1, 2].map(|a| 0.5 * (b.min[a] + b.max[a]))
            }
        }
    }

    /// Inside test at rest (boundary points may go either way).
    pub fn contains(&self, p: [f64; 3]) -> bool {
        let q = DVec3::from(p);
        match self {
            Shape::Box { min, max } => Aabb::new(*min, *max).contains(p),
            Shape::Sphere { center, radius, .. } => q.distance(DVec3::from(*center)) <= *radius,
            Shape::Plane {
                point,
                normal,
                extent,
            } => {
                let (u, v, n) = plane_basis(*normal);
                let d = q - DVec3::from(*point);
                let h = d.dot(n);
                h <= 0.0 && h >= -extent && d.dot(u).abs() <= *extent && d.dot(v).abs() <= *extent
            }
            Shape::Mesh(m) => winding_number(m, q) > 0.5,
        }
    }

    /// Bounding box at rest.
    pub fn aabb(&self) -> Aabb {
        match self {
            Shape::Box { min, max } => Aabb::new(*min, *max),
            Shape::Sphere { center, radius, .. } => {
                Aabb::new(center.map(|c| c - radius), center.map(|c| c + radius))
            }
            _ => Aabb::of_points(self.surface().positions.iter())
                .expect("closed shapes have vertices"),
        }
    }

    /// The closed surface at rest.
    pub fn surface(&self) -> TriMesh {
        match self {
            Shape::Box { min, max } => box_mesh(*min, *max),
            Shape::Sphere {
                center,
                radius,
                subdivisions,
            } => icosphere(*center, *radius, *subdivisions),
            Shape::Plane {
                point,
                normal,
                extent,
            } => {
                let (u, v, n) = plane_basis(*normal);
                let e = *extent;
                // The unit-cube box mapped to (u, v, n) coordinates: n from -e to 0.
                let mut m = box_mesh([-e, -e, -e], [e, e, 0.0]);
                let o = DVec3::from(*point);
                for p in &mut m.positions {
                    let q = o + u * p[0] as f64 + v * p[1] as f64 + n * p[2] as f64;
                    *p = q.as_vec3().to_array();
                }
                m
            }
            Shape::Mesh(m) => m.clone(),
        }
    }
}

/// An orthonormal right-handed basis `(u, v, n)` with `n` the unit normal.
fn plane_basis(normal: [f64; 3]) -> (DVec3, DVec3, DVec3) {
    let n = DVec3::from(normal).normalize();
    let u = n.any_orthonormal_vector();
    (u, n.cross(u), n)
}

/// Sum of the signed solid angles of the triangles seen from `q`, over 4π.
fn winding_number(m: &TriMesh, q: DVec3) -> f64 {
    let mut w = 0.0;
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| DVec3::from(m.positions[i as usize].map(f64::from)) - q);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        w += 2.0 * num.atan2(den);
    }
    w / (4.0 * std::f64::consts::PI)
}

fn box_mesh(min: [f64; 3], max: [f64; 3]) -> TriMesh {
    let positions = (0..8)
        .map(|i| [0, 1, 2].map(|a| if i >> a & 1 == 1 { max[a] } else { min[a] } as f32))
        .collect();
    // Corner i has bit a set when at max along axis a; faces counter-clockwise outside.
    let quads = [
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    TriMesh {
        positions,
        triangles,
        labels: Vec::new(),
    }
}

fn icosphere(center: [f64; 3], radius: f64, subdivisions: u32) -> TriMesh {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pts: Vec<DVec3> = [
        [-1.0, g, 0.0],
        [1.0, g, 0.0],
        [-1.0, -g, 0.0],
        [1.0, -g, 0.0],
        [0.0, -1.0, g],
        [0.0, 1.0, g],
        [0.0, -1.0, -g],
        [0.0, 1.0, -g],
        [g, 0.0, -1.0],
        [g, 0.0, 1.0],
        [-g, 0.0, -1.0],
        [-g, 0.0, 1.0],
    ]
    .iter()
    .map(|p| DVec3::from(*p).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid = std::collections::HashMap::new();
        let mut split = |a: u32, b: u32, pts: &mut Vec<DVec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pts.push((pts[a as usize] + pts[b as usize]).normalize());
                pts.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let (ab, bc, ca) = (
                split(a, b, &mut pts),
                split(b, c, &mut pts),
                split(c, a, &mut pts),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    let c = DVec3::from(center);
    TriMesh {
        positions: pts
            .iter()
            .map(|p| (c + *p * radius).as_vec3().to_array())
            .collect(),
        triangles: tris,
        labels: Vec::new(),
    }
}

/// A shape moving along a keyframed path: kinematic, it pushes and is not pushed.
///
/// ```
/// use voxframe::collide::{Key, Obstacle, Path, Shape};
/// let s = Shape::cuboid([0.0; 3], [1.0; 3]).unwrap();
/// let path = Path::new(vec![
///     Key { time: 0.0, ..Default::default() },
///     Key { time: 2.0, translate: [2.0, 0.0, 0.0], ..Default::default() },
/// ]).unwrap();
/// let o = Obstacle::new(s, path);
/// assert!(o.contains_at([1.5, 0.5, 0.5], 1.0) && !o.contains_at([0.5, 0.5, 0.5], 1.0));
/// assert_eq!(o.aabb_at(1.0).min, [1.0, 0.0, 0.0]);
/// ```
#[derive(Clone, Debug)]
pub struct Obstacle {
    pub shape: Shape,
    pub path: Path,
    /// The shape's surface at rest (cached).
    rest: TriMesh,
}

impl Obstacle {
    pub fn new(shape: Shape, path: Path) -> Self {
        let rest = shape.surface();
        Obstacle { shape, path, rest }
    }

    /// Rest → world transform at time `t`.
    pub fn transform_at(&self, t: f64) -> Rigid {
        self.path.transform(t, self.shape.pivot())
    }

    /// The closed surface at rest (its vertices are what [`Obstacle::surface_at`] moves).
    pub fn rest_surface(&self) -> &TriMesh {
        &self.rest
    }

    /// The closed surface placed at time `t` (same triangles as at rest).
    pub fn surface_at(&self, t: f64) -> TriMesh {
        let r = self.transform_at(t);
        let mut m = self.rest.clone();
        for p in &mut m.positions {
            *p = r.apply(p.map(f64::from)).map(|x| x as f32);
        }
        m
    }

    /// Whether world point `p` is inside the shape at time `t`.
    pub fn contains_at(&self, p: [f64; 3], t: f64) -> bool {
        self.shape.contains(self.transform_at(t).inverse_apply(p))
    }

    /// World bounding box at time `t` (of the placed surface).
    pub fn aabb_at(&self, t: f64) -> Aabb {
        let r = self.transform_at(t);
        match (&self.shape, self.path.keys().is_empty()) {
            (s, true) => s.aabb(),
            _ => self
                .rest
                .positions
                .iter()
                .map(|p| r.apply(p.map(f64::from)))
                .fold(None, |b: Option<Aabb>, q| {
                    Some(b.map_or(Aabb::new(q, q), |b| b.including(q)))
                })
                .expect("closed shapes have vertices"),
        }
    }

    /// World velocity at time `t` of the shape's material point at world `p`.
    pub fn velocity_at(&self, p: [f64; 3], t: f64) -> [f64; 3] {
        self.path.velocity(t, self.shape.pivot(), p, 1e-4)
    }
}
