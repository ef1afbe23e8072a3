//! Which voxels a tool removes this step, and the contact it makes.
//!
//! The contact pressure on a tool follows the penalty response of the
//! collision (`crate::collide`): its energy `½ K V²` gives the force
//! `f = −K V dV/dx`, and `|dV/dx|` is the area `A` through which the bodies
//! overlap, so the pressure `|f| / A` is `K V` ([`PressureLaw::Penalty`]).
//! Without a given `K`, one voxel of penetration costs a pressure `E` (the
//! intent of `scene::default_stiffness`): `p = E δ / h` with the penetration
//! `δ = V / A` and `E` the mean Young's modulus of the voxels the tool
//! overlaps, the tissue it presses ([`PressureLaw::Modulus`]). A blade cuts where `p > threshold`,
//! i.e. once the penetration passes the depth at which the penalty pressure
//! reaches the threshold: the thesis's inner cutting model, offset inside the
//! contact model (§3.4). `V` is estimated from the voxels whose deformed
//! centre lies in the tool (`h³` each), `A` from their faces that open onto
//! empty space inside the tool (`h²` each).

use super::removal;
use crate::voxel::VoxelGrid;

/// A tool as the cutting sees it: where it is now, and whether it cuts.
pub trait CutTool {
    /// `Some(threshold)` (Pa) for a blade, `None` for a pusher (never cuts).
    fn threshold(&self) -> Option<f64>;
    /// Whether world point `p` lies inside the tool now.
    fn contains(&self, p: [f64; 3]) -> bool;
    /// The tool's bounding box now, `(min, max)`.
    fn bounds(&self) -> ([f64; 3], [f64; 3]);
}

/// How the overlap becomes a pressure (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum PressureLaw {
    /// `p = K V`, `K` in N/m⁵ (`[collision] stiffness`).
    Penalty(f64),
    /// `p = E V / (h A)`, `E` the overlapped voxels' mean Young's modulus.
    Modulus,
}

impl Default for PressureLaw {
    fn default() -> Self {
        PressureLaw::Modulus
    }
}

impl PressureLaw {
    /// The pressure (Pa) of an overlap `volume` (m³) over `area` (m²) at
    /// voxel `h` (m), pressing material of modulus `young` (Pa).
    pub fn pressure(&self, volume: f64, area: f64, h: f64, young: f64) -> f64 {
        match *self {
            PressureLaw::Penalty(k) => k * volume,
            PressureLaw::Modulus if area > 0.0 => young * volume / (h * area),
            PressureLaw::Modulus => 0.0,
        }
    }
}

/// A still, axis-aligned tool `[lo, hi]` (tests, benches, library use; scene
/// tools are [`super::tool::Tool`]s).
///
/// ```
/// use voxframe::cut::select::{AabbTool, CutTool};
/// let t = AabbTool { lo: [0.0; 3], hi: [1.0; 3], threshold: None };
/// assert!(t.contains([0.5; 3]) && t.threshold().is_none());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AabbTool {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Pa for a blade, `None` for a pusher.
    pub threshold: Option<f64>,
}

impl CutTool for AabbTool {
    fn threshold(&self) -> Option<f64> {
        self.threshold
    }
    fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|a| self.lo[a] <= p[a] && p[a] <= self.hi[a])
    }
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        (self.lo, self.hi)
    }
}

/// One tool's contact this step.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Contact {
    /// Material voxels whose deformed centre lies in the tool.
    pub inside_voxels: usize,
    /// Overlap volume estimate `inside_voxels · h³` (m³).
    pub volume: f64,
    /// Contact area estimate: overlapped voxels' faces onto empty space in the tool (m²).
    pub area: f64,
    /// Contact pressure (Pa), [`PressureLaw::pressure`].
    pub pressure: f64,
    /// Voxels this tool removes this step (sorted).
    pub removed: Vec<usize>,
}

/// Material voxels whose rest centre lies within the box grown by `margin`
/// (the bound of the displacement), in index order.
pub fn candidates(grid: &VoxelGrid, lo: [f64; 3], hi: [f64; 3], margin: f64) -> Vec<usize> {
    let h = grid.spacing;
    let mut r = [[0usize; 2]; 3];
    for a in 0..3 {
        let f = |x: f64| ((x - grid.origin[a]) / h - 0.5).clamp(-1.0, grid.dims[a] as f64);
        let (l, u) = (f(lo[a] - margin).ceil(), f(hi[a] + margin).floor());
        if u < 0.0 || l > grid.dims[a] as f64 - 1.0 || l > u {
            return Vec::new();
        }
        r[a] = [l.max(0.0) as usize, (u as usize).min(grid.dims[a] - 1)];
    }
    let mut out = Vec::new();
    for z in r[2][0]..=r[2][1] {
        for y in r[1][0]..=r[1][1] {
            for x in r[0][0]..=r[0][1] {
                let v = grid.index(x, y, z);
                if grid.is_material(v) {
                    out.push(v);
                }
            }
        }
    }
    out
}

/// Whether a voxel of deformed centre `c` and size `h` touches the tool: its
/// centre or one of its six face centres lies inside. With the contact
/// response on, the response holds the tissue at a penetration under half a
/// voxel, so no centre need ever enter the tool: the voxels the tool's volume
/// covers are then those whose cell it reaches.
pub fn touches(tool: &dyn CutTool, c: [f64; 3], h: f64) -> bool {
    tool.contains(c)
        || (0..3).any(|a| {
            [-0.5, 0.5].iter().any(|s| {
                let mut q = c;
                q[a] += s * h;
                tool.contains(q)
            })
        })
}

/// The contact of `tool` with the body and, for a blade above its threshold,
/// the voxels it removes. `deformed(v)` is voxel `v`'s deformed centre,
/// `margin` bounds the displacement. `response` is the contact response's
/// pressure on the tool (Pa) and the voxels it presses (under the surface
/// vertices of its contacts), when collision is on: the pressure replaces the
/// overlap's estimate, and a blade over its threshold then removes the
/// pressed voxels and, flooded from them, those it [`touches`], instead of
/// those whose centre it holds.
pub fn contact(
    grid: &VoxelGrid,
    tool: &dyn CutTool,
    deformed: impl Fn(usize) -> [f64; 3],
    margin: f64,
    law: PressureLaw,
    response: Option<(f64, &[usize])>,
) -> Contact {
    let (lo, hi) = tool.bounds();
    let cand = candidates(grid, lo, hi, margin + grid.spacing);
    let pos: std::collections::HashMap<usize, [f64; 3]> =
        cand.iter().map(|&v| (v, deformed(v))).collect();
    let inside: Vec<usize> = cand
        .iter()
        .copied()
        .filter(|v| tool.contains(pos[v]))
        .collect();
    let h = grid.spacing;
    let volume = inside.len() as f64 * h.powi(3);
    // Contact faces: an overlapped voxel's faces whose outer side is empty and
    // inside the tool (the tool occupies it: it came in through that face).
    let mut faces = 0usize;
    for &v in &inside {
        let (x, c) = (pos[&v], grid.coords(v));
        for a in 0..3 {
            for s in [-1i64, 1] {
                let q = c[a] as i64 + s;
                let open = q < 0 || q >= grid.dims[a] as i64 || {
                    let mut n = c;
                    n[a] = q as usize;
                    !grid.is_material(grid.index(n[0], n[1], n[2]))
                };
                let mut y = x;
                y[a] += s as f64 * h;
                if open && tool.contains(y) {
                    faces += 1;
                }
            }
        }
    }
    let area = faces as f64 * h * h;
    let young =
        inside.iter().map(|&v| grid.young[v] as f64).sum::<f64>() / inside.len().max(1) as f64;
    let pressure = match response {
        Some((p, _)) => p,
        None => law.pressure(volume, area, h, young),
    };
    let removed = match (tool.threshold(), response) {
        (Some(t), None) if pressure > t => {
            removal::flood(grid, &cand, |v| pos[&v], |p| tool.contains(p))
        }
        (Some(t), Some((_, pressed))) if pressure > t => {
            let mut cand = cand.clone();
            cand.extend(pressed.iter().filter(|v| !pos.contains_key(v)));
            let at = |v: usize| pos.get(&v).copied().unwrap_or_else(|| deformed(v));
            removal::flood_from(grid, &cand, pressed, at, |p| touches(tool, p, h))
        }
        _ => Vec::new(),
    };
    Contact {
        inside_voxels: inside.len(),
        volume,
        area,
        pressure,
        removed,
    }
}
