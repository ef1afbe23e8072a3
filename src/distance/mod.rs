//! Compliance distance fields (thesis §4.2.2, eq. 4.3): `d_c(a, b) = ∫ c |dx|`
//! with `c = E_ref / E`, from a set of sources (frames) over the material voxels.
//!
//! Two metrics, each with a CPU reference and a GPU path:
//! - [`Method::Dijkstra`]: the 26-neighbour graph ([`graph`]). CPU: exact
//!   multi-source Dijkstra in f64 ([`dijkstra`]). GPU: Jacobi-style Bellman-Ford
//!   relaxation sweeps ([`relax`]) converging to the same graph distances.
//! - [`Method::FastMarching`]: the eikonal equation `|∇d| = c` on the 6-neighbour
//!   stencil, first or second order upwind. Each kept frame's value is its own
//!   eikonal distance on a fixed *support* (the frames among the `k + 1` nearest
//!   in the graph metric), so the frames never compete while they propagate and
//!   the result does not depend on the update order (definition in [`fmm`]).
//!   CPU: heap-based fast marching ([`fmm`]); GPU: Jacobi eikonal passes to the
//!   same fixed point ([`eikonal`]); they agree to f32 rounding. Voxels
//!   within `init_radius` voxels of a frame start from the exact Euclidean distance
//!   (scaled by compliance), so the point-source error does not spread.
//!
//! Every field keeps the `k` nearest *distinct* sources per voxel (k-nearest
//! multi-source propagation): slot `s` of voxel `i` at `i*k + s`, sorted by
//! distance, ties by label. With `k = 1` that is the distance to the nearest frame
//! and its Voronoi cell. The k-nearest graph distances are exact: if frame `f` is
//! among the k nearest of `p`, it is among the k nearest of every voxel on its
//! shortest path to `p` (any frame nearer to such a voxel is nearer to `p`).
//! Memory is `8·k` bytes per voxel instead of `4·F` for F per-frame fields: the
//! shape functions need only the few frames of neighbouring cells.
//!
//! Unreachable voxels (other component, or empty) have distance `+inf` and label
//! [`NONE`].
//!
//! ## Metrication error (homogeneous cube, measured by `tests/shape_distance.rs`)
//! 41³ voxels, one frame at the centre, relative error against the exact
//! Euclidean distance over the voxels more than 3 voxels from the frame:
//!
//! | method | mean | max |
//! |---|---|---|
//! | graph, 26 neighbours (Dijkstra / GPU relax) | 8.11 % | 12.81 % |
//! | fast marching, first order | 4.85 % | 12.63 % |
//! | fast marching, second order | 0.33 % | 2.30 % |
//!
//! (Second order was 0.42 % / 3.38 % with a hard switch to the second-order
//! stencil; the continuous ramp, [`fmm::RAMP`], also gained accuracy.)
//! The graph error does not shrink with refinement (it is a property of the
//! stencil); fast marching's does. Second order falls back to first order where
//! the compliance jumps along the stencil (the one-sided extrapolation would
//! overshoot there), and both orders weight each axis term by the mean
//! compliance of the voxel and that neighbour, so a 1-D bar gets the exact
//! trapezoid integral like the graph.

pub mod dijkstra;
pub mod eikonal;
pub mod fmm;
pub mod graph;
pub mod relax;
pub mod update;

use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::voxel::VoxelGrid;

/// Unused slot / unreachable label.
pub const NONE: u32 = u32::MAX;

/// Which distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// 26-neighbour graph distance (the thesis's Dijkstra).
    Dijkstra,
    /// Eikonal fast marching, upwind `order` 1 or 2.
    FastMarching { order: u32 },
}

/// Distance-stage parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DistanceParams {
    pub method: Method,
    /// Fast marching: voxels within this many voxels of a frame get the exact
    /// (compliance-scaled) Euclidean distance.
    pub init_radius: f64,
    /// GPU: passes between two convergence checks (one readback of a counter each).
    pub check_every: u32,
    /// GPU: give up after this many passes (`converged = false` in the result).
    pub max_passes: u32,
}

impl Default for DistanceParams {
    fn default() -> Self {
        DistanceParams {
            method: Method::Dijkstra,
            init_radius: 2.0,
            check_every: 16,
            max_passes: 200_000,
        }
    }
}

/// A source of the propagation: voxel, label (frame id), initial distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Source {
    pub voxel: u32,
    pub label: u32,
    pub dist: f32,
}

/// A k-nearest distance field with diagnostics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DistanceField {
    /// Slots per voxel.
    pub k: usize,
    /// Distance per slot (`+inf` when unused / unreachable), ascending per voxel.
    pub distance: Vec<f32>,
    /// Source label (Voronoi cell for slot 0) per slot, [`NONE`] when unused.
    pub cell: Vec<u32>,
    /// GPU passes run (CPU: 0).
    pub passes: u32,
    /// CPU: heap pops; GPU: passes.
    pub iterations: u64,
    /// False if the GPU hit `max_passes` before the field stopped changing.
    pub converged: bool,
    /// Wall time of the propagation (s).
    pub seconds: f64,
}

impl DistanceField {
    /// Distance to the nearest source per voxel.
    pub fn nearest(&self) -> Vec<f32> {
        self.distance
            .iter()
            .step_by(self.k.max(1))
            .copied()
            .collect()
    }
    /// Voronoi cell (nearest source label) per voxel.
    pub fn cells(&self) -> Vec<u32> {
        self.cell.iter().step_by(self.k.max(1)).copied().collect()
    }
    /// Distance from source `label` at voxel `i`, if kept.
    pub fn of(&self, i: usize, label: u32) -> Option<f32> {
        (i * self.k..(i + 1) * self.k)
            .find(|&s| self.cell[s] == label)
            .map(|s| self.distance[s])
    }
    /// An empty field with `k` slots per voxel.
    pub fn unreached(n: usize, k: usize) -> Self {
        DistanceField {
            k,
            distance: vec![f32::INFINITY; n * k],
            cell: vec![NONE; n * k],
            converged: true,
            ..Default::default()
        }
    }
}

/// Frames -> sources. Graph metric: the frame's voxel starts at `c·|centre − p|`.
/// Fast marching: every material voxel within `init_radius` voxels of the frame
/// starts at the exact compliance-scaled Euclidean distance `c̄·|centre − p|`
/// (c̄ the mean of the voxel's and the frame voxel's compliance). Errors when a
/// frame lies outside the grid or in an empty voxel.
pub fn sources(
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    params: &DistanceParams,
) -> Result<Vec<Source>> {
    let mut out = Vec::new();
    let lat = graph::Lattice::new(grid.dims);
    for (f, p) in frames.iter().enumerate() {
        let v = frame_voxel(grid, f, *p)?;
        let cf = compliance[v] as f64;
        let dist = |i: usize| {
            let c = grid.centre(i);
            ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2)).sqrt()
        };
        match params.method {
            Method::Dijkstra => out.push(Source {
                voxel: v as u32,
                label: f as u32,
                dist: (cf * dist(v)) as f32,
            }),
            Method::FastMarching { .. } => {
                let r = params.init_radius.max(0.0).ceil() as i64;
                let c0 = lat.coords(v);
                for dz in -r..=r {
                    for dy in -r..=r {
                        for dx in -r..=r {
                            let Some(i) = lat.offset(c0, [dx, dy, dz]) else {
                                continue;
                            };
                            let d = dist(i);
                            if i != v
                                && (compliance[i] <= 0.0 || d > params.init_radius * grid.spacing)
                            {
                                continue;
                            }
                            let cm = 0.5 * (cf + compliance[i] as f64);
                            out.push(Source {
                                voxel: i as u32,
                                label: f as u32,
                                dist: (cm * d) as f32,
                            });
                        }
                    }
                }
            }
        }
    }
    Ok(out)
}

/// The material voxel holding frame `f` at `p`, or a clear error.
pub fn frame_voxel(grid: &VoxelGrid, f: usize, p: [f64; 3]) -> Result<usize> {
    let v = grid
        .voxel_at(p)
        .ok_or_else(|| Error::Model(format!("frame {f} at {p:?} lies outside the voxel grid")))?;
    if !grid.is_material(v) {
        return Err(Error::Model(format!(
            "frame {f} at {p:?} lies in an empty voxel"
        )));
    }
    Ok(v)
}

/// CPU graph distance from `sources` ([`dijkstra::dijkstra_exact`]): the
/// field of [`from_sources`] and the f64 value of each slot.
pub fn from_sources_exact(
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
) -> Result<(DistanceField, Vec<f64>)> {
    check(grid, compliance, sources, k)?;
    Ok(dijkstra::dijkstra_exact(grid, compliance, sources, k))
}

/// k-nearest distance field from `sources` with the method of `params`.
pub fn from_sources(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    params: &DistanceParams,
) -> Result<DistanceField> {
    check(grid, compliance, sources, k)?;
    if let Exec::Gpu(g) = exec {
        check_gpu_binding(g, grid, k, params)?;
    }
    match (exec, params.method) {
        (Exec::Cpu, Method::Dijkstra) => Ok(dijkstra::dijkstra_cpu(grid, compliance, sources, k)),
        (Exec::Gpu(g), Method::Dijkstra) => {
            relax::relax_gpu(g, grid, compliance, sources, k, params, None)
        }
        (Exec::Cpu, Method::FastMarching { order }) => {
            Ok(fmm::fmm_cpu(grid, compliance, sources, k, order))
        }
        (Exec::Gpu(g), Method::FastMarching { order }) => {
            eikonal::eikonal_gpu(g, grid, compliance, sources, k, order, params)
        }
    }
}

/// Distance to the `k` nearest frames (`k = 1`: distance and Voronoi cell).
///
/// ```
/// use voxframe::{distance::{compute, DistanceParams}, gpu::Exec, voxel::{lame, Material, VoxelGrid}};
/// let mut g = VoxelGrid::empty([5, 1, 1], 1.0, [0.0; 3]);
/// for i in 0..5 { g.set(i, Material::default(), 1); }
/// let c = lame::compute_cpu(&g).compliance;
/// let d = compute(&Exec::Cpu, &g, &c, &[[0.5, 0.5, 0.5]], 1, &DistanceParams::default()).unwrap();
/// assert_eq!(d.nearest(), vec![0.0, 1.0, 2.0, 3.0, 4.0]);
/// ```
pub fn compute(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    k: usize,
    params: &DistanceParams,
) -> Result<DistanceField> {
    let src = sources(grid, compliance, frames, params)?;
    from_sources(exec, grid, compliance, &src, k, params)
}

/// A clear error, before any work, when the GPU state of a `k`-slot field on
/// `grid` (fast marching: its `k + 1`-slot support) cannot be allocated or
/// cut into z-slabs that fit `gpu`'s storage bindings ([`crate::gpu::slab`]).
pub fn check_gpu_binding(
    gpu: &crate::gpu::Gpu,
    grid: &VoxelGrid,
    k: usize,
    params: &DistanceParams,
) -> Result<()> {
    let slots = match params.method {
        Method::Dijkstra => k,
        Method::FastMarching { .. } => fmm::support_slots(k),
    };
    gpu.slabs(grid.dims, slots as u64 * 8, "the distance field")
        .map(|_| ())
}

fn check(grid: &VoxelGrid, compliance: &[f32], sources: &[Source], k: usize) -> Result<()> {
    grid.validate()?;
    if compliance.len() != grid.len() {
        return Err(Error::Model(format!(
            "{} compliance values for {} voxels",
            compliance.len(),
            grid.len()
        )));
    }
    if !(1..=relax::MAX_K).contains(&k) {
        return Err(Error::Model(format!(
            "distance slots k = {k} must lie in 1..={}",
            relax::MAX_K
        )));
    }
    for s in sources {
        let v = s.voxel as usize;
        if v >= grid.len() || !(compliance[v] > 0.0) {
            return Err(Error::Model(format!(
                "source of frame {} at voxel {v} is not a material voxel",
                s.label
            )));
        }
        if s.label >= 0x8000_0000 || !(s.dist >= 0.0) {
            return Err(Error::Model(format!("bad source {s:?}")));
        }
    }
    Ok(())
}

/// A per-voxel sorted list of up to `k` (distance, label) pairs, the merge rule
/// every path (CPU and GPU) shares: better = smaller distance, ties to the smaller label.
#[inline]
pub(crate) fn better(d: f64, l: u32, d2: f64, l2: u32) -> bool {
    d < d2 || (d == d2 && l < l2)
}

/// Inserts `(d, l)` into the sorted list `dist/lab` (len k) keeping distinct labels;
/// returns true if it changed.
#[inline]
pub(crate) fn insert<T: Copy + PartialOrd + Into<f64>>(
    dist: &mut [T],
    lab: &mut [u32],
    d: T,
    l: u32,
) -> bool {
    let k = dist.len();
    if !d.into().is_finite() {
        return false;
    }
    let mut pos = match lab.iter().position(|&x| x == l) {
        Some(p) => {
            if !better(d.into(), l, dist[p].into(), lab[p]) {
                return false;
            }
            p
        }
        None => {
            if lab[k - 1] != NONE && !better(d.into(), l, dist[k - 1].into(), lab[k - 1]) {
                return false;
            }
            k - 1
        }
    };
    dist[pos] = d;
    lab[pos] = l;
    while pos > 0
        && (lab[pos - 1] == NONE || better(d.into(), l, dist[pos - 1].into(), lab[pos - 1]))
    {
        dist.swap(pos, pos - 1);
        lab.swap(pos, pos - 1);
        pos -= 1;
    }
    true
}

/// Adds `new` sources to a nearest-source field (`k = 1`) in place of a full
/// recomputation (frame insertion). GPU graph metric: warm-started relaxation,
/// which only runs while the new cell grows. Otherwise: the field of the new
/// sources alone, merged by minimum (exact for the graph metric; for fast
/// marching the new frame's distance is then unrestricted by the others'
/// supports, an upper bound on nothing but close: fine for farthest-point
/// insertion). CPU graph metric: Dijkstra from the new sources pruned where it
/// does not improve.
pub fn add_sources(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    field: &DistanceField,
    new: &[Source],
    params: &DistanceParams,
) -> Result<DistanceField> {
    if field.k != 1 {
        return Err(Error::Model(
            "add_sources needs a nearest-source field (k = 1)".into(),
        ));
    }
    check(grid, compliance, new, 1)?;
    if let Exec::Gpu(g) = exec {
        check_gpu_binding(g, grid, 1, params)?;
    }
    match (exec, params.method) {
        (Exec::Gpu(g), Method::Dijkstra) => {
            return relax::relax_gpu(g, grid, compliance, new, 1, params, Some(field));
        }
        (Exec::Cpu, Method::Dijkstra) => {
            let t0 = std::time::Instant::now();
            let mut out = field.clone();
            out.iterations = dijkstra::insert_sources_cpu(grid, compliance, &mut out, new);
            out.seconds = t0.elapsed().as_secs_f64();
            return Ok(out);
        }
        _ => {}
    }
    let add = from_sources(exec, grid, compliance, new, 1, params)?;
    let mut out = field.clone();
    for i in 0..out.distance.len() {
        if better(
            add.distance[i] as f64,
            add.cell[i],
            out.distance[i] as f64,
            out.cell[i],
        ) && add.cell[i] != NONE
        {
            out.distance[i] = add.distance[i];
            out.cell[i] = add.cell[i];
        }
    }
    out.passes = add.passes;
    out.iterations = add.iterations;
    out.seconds = add.seconds;
    out.converged = add.converged;
    Ok(out)
}
