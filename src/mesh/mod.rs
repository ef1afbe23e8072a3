//! Triangle meshes: the surfaces made from the voxel map (marching cubes), the
//! meshes read from files (OBJ, STL) for voxelisation, and their export.
//!
//! - [`volume`]: the field contoured (occupancy or scalar), padded so material closes;
//! - [`marching_cubes`]: GPU stream-compaction marching cubes and its CPU twin;
//! - [`tables`]: the crack-free case table and the rule that makes it;
//! - [`smooth`]: Taubin smoothing of the visual mesh (GPU gather + CPU twin);
//! - [`topology`]: the voxel ↔ triangle maps of §3.2.3 and local remeshing;
//! - [`attach`]: per-vertex trilinear coordinates in the voxel grid;
//! - [`export`]: OBJ and PLY.

pub mod attach;
pub mod export;
pub mod marching_cubes;
pub mod smooth;
pub mod tables;
pub mod topology;
pub mod volume;

use std::collections::HashMap;

pub mod load;

/// An indexed triangle mesh. Triangles are counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex segmentation label (empty when unknown).
    pub labels: Vec<u32>,
}

/// Edge-manifold diagnostics of a mesh (see [`TriMesh::closure`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Closure {
    pub vertices: usize,
    pub edges: usize,
    pub faces: usize,
    /// Edges used by a number of triangles other than two.
    pub bad_edges: usize,
    /// Edges used twice in the same direction (inconsistent orientation).
    pub misoriented_edges: usize,
    /// Vertices no triangle uses.
    pub unused_vertices: usize,
    /// Vertices whose triangles do not form one fan (e.g. two cones touching at
    /// a vertex): counted only where all their edges are good.
    pub nonmanifold_vertices: usize,
    /// V - E + F over used vertices.
    pub euler: i64,
}

impl Closure {
    /// Every edge in exactly two oppositely oriented triangles, and every vertex
    /// a single fan.
    pub fn watertight(&self) -> bool {
        self.bad_edges == 0 && self.misoriented_edges == 0 && self.nonmanifold_vertices == 0
    }
}

impl TriMesh {
    /// Axis-aligned bounds (min, max); `None` for an empty mesh.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut it = self.positions.iter();
        let first = *it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| {
            (
                [0, 1, 2].map(|a| lo[a].min(p[a])),
                [0, 1, 2].map(|a| hi[a].max(p[a])),
            )
        }))
    }

    fn corner(&self, t: &[u32; 3], k: usize) -> [f64; 3] {
        self.positions[t[k] as usize].map(|x| x as f64)
    }

    /// Total area (f64 accumulation).
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (self.corner(t, 0), self.corner(t, 1), self.corner(t, 2));
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .sum()
    }

    /// Signed enclosed volume (divergence theorem; positive for outward normals).
    pub fn enclosed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (self.corner(t, 0), self.corner(t, 1), self.corner(t, 2));
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }

    /// Edge counts, orientation and Euler characteristic.
    pub fn closure(&self) -> Closure {
        let mut dir: HashMap<(u32, u32), (u32, u32)> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let e = dir.entry((a.min(b), a.max(b))).or_default();
                if a < b {
                    e.0 += 1
                } else {
                    e.1 += 1
                }
            }
        }
        let mut used = vec![false; self.positions.len()];
        for t in &self.triangles {
            for &v in t {
                used[v as usize] = true;
            }
        }
        let nused = used.iter().filter(|&&u| u).count();
        let bad = dir.values().filter(|(f, b)| f + b != 2).count();
        let mis = dir.values().filter(|(f, b)| f + b == 2 && *f != 1).count();
        Closure {
            vertices: nused,
            edges: dir.len(),
            faces: self.triangles.len(),
            bad_edges: bad,
            misoriented_edges: mis,
            unused_vertices: self.positions.len() - nused,
            nonmanifold_vertices: if bad == 0 && mis == 0 {
                self.nonmanifold_vertices()
            } else {
                0
            },
            euler: nused as i64 - dir.len() as i64 + self.triangles.len() as i64,
        }
    }

    /// Vertices whose incident triangles form more than one fan. On an oriented
    /// closed mesh each triangle (a, b, c) at vertex a links b -> c; a manifold
    /// vertex's links form one cycle.
    fn nonmanifold_vertices(&self) -> usize {
        let mut link: HashMap<u32, Vec<(u32, u32)>> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                link.entry(t[k])
                    .or_default()
                    .push((t[(k + 1) % 3], t[(k + 2) % 3]));
            }
        }
        link.values()
            .filter(|l| {
                let next: HashMap<u32, u32> = l.iter().copied().collect();
                // Walk the cycle from the first link; a single fan visits all.
                let start = l[0].0;
                let mut v = start;
                let mut steps = 0;
                loop {
                    match next.get(&v) {
                        Some(&w) => {
                            v = w;
                            steps += 1;
                        }
                        None => return true,
                    }
                    if v == start || steps > l.len() {
                        break;
                    }
                }
                steps != l.len() || next.len() != l.len()
            })
            .count()
    }

    /// Number of vertex pairs at the same position (bit-identical f32).
    pub fn duplicate_vertices(&self) -> usize {
        let mut keys: Vec<[u32; 3]> = self.positions.iter().map(|p| p.map(f32::to_bits)).collect();
        keys.sort_unstable();
        keys.windows(2).filter(|w| w[0] == w[1]).count()
    }

    /// Sorted list of triangles as sorted corner-position triples (for comparing
    /// meshes up to vertex and triangle order).
    pub fn canonical_triangles(&self) -> Vec<[[f32; 3]; 3]> {
        let mut v: Vec<[[f32; 3]; 3]> = self
            .triangles
            .iter()
            .map(|t| {
                let mut c = t.map(|i| self.positions[i as usize]);
                c.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
                c
            })
            .collect();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        v
    }

    /// Per-vertex normals (area-weighted, normalised; zero for unused vertices).
    pub fn vertex_normals(&self) -> Vec<[f32; 3]> {
        let mut n = vec![[0.0f64; 3]; self.positions.len()];
        for t in &self.triangles {
            let (a, b, c) = (self.corner(t, 0), self.corner(t, 1), self.corner(t, 2));
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let f = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            for &i in t {
                for k in 0..3 {
                    n[i as usize][k] += f[k];
                }
            }
        }
        n.iter()
            .map(|v| {
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if l > 0.0 {
                    v.map(|x| (x / l) as f32)
                } else {
                    [0.0; 3]
                }
            })
            .collect()
    }
}
