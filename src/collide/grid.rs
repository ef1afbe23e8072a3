//! The pixel grids of one pair's layered depth images and the rasteriser's
//! watertight coverage rule, shared by the CPU twin and mirrored by
//! `shaders/collide/ldi.wgsl`.
//!
//! The grid covers the pair's intersection box with square pixels of edge
//! `h = longest side / resolution`. Along axis `k` the image plane is spanned by
//! `u = (k+1) % 3` and `v = (k+2) % 3` (right-handed, so the ray goes `+k`), and
//! coordinates are taken in pixel units with pixel centres on integers.
//!
//! **Fill rule.** A pixel centre is covered by a triangle when it is strictly on
//! the triangle's side of its three projected edges. Each edge is evaluated in
//! a canonical form (endpoints ordered by projected `(u, v)`), so two triangles
//! sharing an edge (or two edges projecting onto the same segment) compute the
//! same f32 value; a centre exactly on an edge is decided by moving it by the
//! symbolic `(ε, ε²)`, which puts it on one side of every edge at once. A ray
//! through a shared edge therefore crosses the surface once, and a ray through a
//! silhouette edge twice or not at all, so inside intervals stay paired.

use super::Aabb;

/// Axis `k`'s image axes `(u, v)`.
pub fn plane_axes(k: usize) -> (usize, usize) {
    ((k + 1) % 3, (k + 2) % 3)
}

/// The three images of a pair: box, pixel edge and pixel counts per axis.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PairGrid {
    pub bounds: Aabb,
    /// Pixel edge (m).
    pub h: f64,
    /// `[nu, nv]` per axis.
    pub dims: [[u32; 2]; 3],
}

impl PairGrid {
    /// `resolution` pixels along the box's longest side; at least one pixel per side.
    pub fn new(bounds: Aabb, resolution: u32) -> Self {
        let s = bounds.size();
        let h = s[0].max(s[1]).max(s[2]) / resolution.max(1) as f64;
        let n = |a: usize| ((s[a] / h).ceil() as u32).clamp(1, resolution.max(1));
        let dims = [0, 1, 2].map(|k| {
            let (u, v) = plane_axes(k);
            [n(u), n(v)]
        });
        PairGrid { bounds, h, dims }
    }

    /// Pixels of axis `k`.
    pub fn pixels(&self, k: usize) -> usize {
        (self.dims[k][0] * self.dims[k][1]) as usize
    }

    /// First pixel of axis `k` in the concatenation of the three images.
    pub fn offset(&self, k: usize) -> usize {
        (0..k).map(|j| self.pixels(j)).sum()
    }

    /// A world point's `(u, v)` in pixel units of axis `k`, in f32 as the GPU
    /// computes it (pixel `(i, j)` has its centre at `(i, j)`).
    pub fn project(&self, k: usize, p: [f32; 3]) -> [f32; 2] {
        let (u, v) = plane_axes(k);
        let inv = (1.0 / self.h) as f32;
        let m = self.bounds.min.map(|x| x as f32);
        [(p[u] - m[u]) * inv - 0.5, (p[v] - m[v]) * inv - 0.5]
    }
}

/// Canonical edge function of `(a, b)` at `p`, perturbed off zero: positive
/// when `p` is left of the edge directed from the lexicographically smaller
/// endpoint to the larger.
pub fn edge(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> f32 {
    let (a, b) = if (a[0], a[1]) <= (b[0], b[1]) {
        (a, b)
    } else {
        (b, a)
    };
    let e = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
    if e != 0.0 {
        e
    } else if b[1] != a[1] {
        a[1] - b[1]
    } else {
        b[0] - a[0]
    }
}

/// Same canonical edge function without perturbation (the side of a vertex).
fn side(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> f32 {
    let (a, b) = if (a[0], a[1]) <= (b[0], b[1]) {
        (a, b)
    } else {
        (b, a)
    };
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Whether the projected triangle `q` covers pixel centre `p` (fill rule above);
/// a triangle seen edge-on covers nothing.
pub fn covers(q: [[f32; 2]; 3], p: [f32; 2]) -> bool {
    (0..3).all(|i| {
        let (a, b, c) = (q[i], q[(i + 1) % 3], q[(i + 2) % 3]);
        let s = side(a, b, c);
        s != 0.0 && (edge(a, b, p) > 0.0) == (s > 0.0)
    })
}

/// Barycentric weights of `p` in the projected triangle (f64).
pub fn barycentric(q: [[f32; 2]; 3], p: [f32; 2]) -> [f64; 3] {
    let q = q.map(|x| x.map(f64::from));
    let p = p.map(f64::from);
    let e =
        |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
    let area =
        (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0]);
    let b0 = e(q[1], q[2]) / area;
    let b1 = e(q[2], q[0]) / area;
    [b0, b1, 1.0 - b0 - b1]
}
