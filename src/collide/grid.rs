//! The pixel grids of one pair's layered depth images and the rasteriser's
//! watertight coverage rule, shared by the CPU twin and mirrored by
//! `shaders/collide/ldi.wgsl`.
//!
//! The grid tiles the pair's intersection box with pixels of edge at most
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

/// The three images of a pair: box, pixel edges and pixel counts per axis.
///
/// Each world axis of the box is cut into `n_a = ⌈s_a / h⌉` equal cells with
/// `h = longest side / resolution`, so pixels tile the box exactly (a thin
/// overlap is one thin pixel across, not one pixel of edge `h` that would
/// count volume outside the box).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PairGrid {
    pub bounds: Aabb,
    /// Nominal pixel edge `h` (m): the longest side over the resolution.
    pub h: f64,
    /// Cell edge along each world axis (m), at most `h`.
    pub cell: [f64; 3],
    /// `[nu, nv]` per axis.
    pub dims: [[u32; 2]; 3],
}

impl PairGrid {
    /// `resolution` pixels along the box's longest side; at least one pixel per side.
    pub fn new(bounds: Aabb, resolution: u32) -> Self {
        let s = bounds.size();
        let r = resolution.max(1);
        let h = s[0].max(s[1]).max(s[2]) / r as f64;
        let n = [0, 1, 2].map(|a| ((s[a] / h).ceil() as u32).clamp(1, r));
        let cell = [0, 1, 2].map(|a| s[a] / n[a] as f64);
        let dims = [0, 1, 2].map(|k| {
            let (u, v) = plane_axes(k);
            [n[u], n[v]]
        });
        PairGrid {
            bounds,
            h,
            cell,
            dims,
        }
    }

    /// Pixels of axis `k`.
    pub fn pixels(&self, k: usize) -> usize {
        (self.dims[k][0] * self.dims[k][1]) as usize
    }

    /// Area of one pixel of axis `k` (m²).
    pub fn pixel_area(&self, k: usize) -> f64 {
        let (u, v) = plane_axes(k);
        self.cell[u] * self.cell[v]
    }

    /// Inverse cell edges (f32, as the GPU takes them).
    pub fn inv_cell(&self) -> [f32; 3] {
        self.cell.map(|c| (1.0 / c) as f32)
    }

    /// A world point's `(u, v)` in pixel units of axis `k`, in f32 as the GPU
    /// computes it (pixel `(i, j)` has its centre at `(i, j)`).
    pub fn project(&self, k: usize, p: [f32; 3]) -> [f32; 2] {
        let (u, v) = plane_axes(k);
        let inv = self.inv_cell();
        let m = self.bounds.min.map(|x| x as f32);
        [(p[u] - m[u]) * inv[u] - 0.5, (p[v] - m[v]) * inv[v] - 0.5]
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

/// [`covers`] for one triangle at many pixel centres: the sides of its
/// vertices are computed once (the same values, so the same decisions).
pub struct Coverage {
    q: [[f32; 2]; 3],
    /// Whether each vertex is left of its opposite edge; `None` when seen edge-on.
    left: Option<[bool; 3]>,
}

impl Coverage {
    pub fn new(q: [[f32; 2]; 3]) -> Self {
        let s = [0, 1, 2].map(|i| side(q[i], q[(i + 1) % 3], q[(i + 2) % 3]));
        let left = s.iter().all(|&x| x != 0.0).then(|| s.map(|x| x > 0.0));
        Coverage { q, left }
    }

    /// Same as `covers(q, p)`.
    pub fn covers(&self, p: [f32; 2]) -> bool {
        let q = self.q;
        self.left
            .is_some_and(|l| (0..3).all(|i| (edge(q[i], q[(i + 1) % 3], p) > 0.0) == l[i]))
    }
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
