//! Material-aware shape functions (thesis §4.2-4.3): Voronoi kernels in
//! compliance distance, normalised weights and their gradients, the harmonic
//! alternative, pinned regions, and inspection output.
//!
//! Pipeline ([`compute`]): k-nearest frame distance (`k = max_influences`,
//! [`crate::distance`]) → isosurface levels ([`voronoi`], `subdivisions` extra
//! k-slot fields) → kernel values → normalisation + pins ([`normalize`]) →
//! central-difference gradients ([`gradient`]). [`Kind::Harmonic`] replaces the
//! kernels by Jacobi smoothing to convergence with Dirichlet values at the frames
//! and pins ([`harmonic`]), keeping the `max_influences` largest weights.
//!
//! Memory: the Voronoi path keeps `8·k` bytes per voxel per level, never one field
//! per frame: a voxel only needs the frames of its own and neighbouring cells,
//! which are its k nearest. The harmonic path needs one dense f32 field per frame
//! (`4·F` bytes per voxel, twice on the GPU).
//!
//! ```
//! use voxframe::{gpu::Exec, shape::{self, ShapeParams}, voxel::{lame, Material, VoxelGrid}};
//! let mut g = VoxelGrid::empty([9, 1, 1], 1.0, [0.0; 3]);
//! for i in 0..9 { g.set(i, Material::default(), 1); }
//! let lf = lame::compute_cpu(&g);
//! let s = shape::compute(&Exec::Cpu, &g, &lf.compliance, &[[0.5, 0.5, 0.5], [8.5, 0.5, 0.5]],
//!                        &ShapeParams::default()).unwrap();
//! let w0: f32 = s.weights.of(4).filter(|x| x.0 == 0).map(|x| x.1).sum();
//! assert!((w0 - 0.5).abs() < 1e-6);
//! ```

pub mod axial;
pub mod border;
pub mod gradient;
pub mod harmonic;
pub mod inspect;
pub mod iso_seed;
pub mod local;
pub mod normalize;
pub mod voronoi;
pub mod weights;

pub use inspect::{inspection_fields, write_inspection};

use crate::distance::{self, DistanceField, DistanceParams, NONE};
use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::voxel::VoxelGrid;

/// Normalised shape-function weights stored sparse per voxel: `k` slots per
/// voxel, slot `s` of voxel `i` at index `i * k + s`. Unused slots have
/// `frame == u32::MAX` and weight 0. Weights of a material voxel sum to 1.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Weights {
    /// Influences per voxel (`max_influences`).
    pub k: usize,
    /// Frame index per slot, `u32::MAX` when unused.
    pub frame: Vec<u32>,
    /// Weight per slot.
    pub weight: Vec<f32>,
    /// World-space gradient per slot (1/m).
    pub gradient: Vec<[f32; 3]>,
}

impl Weights {
    /// Unused slot marker.
    pub const NONE: u32 = u32::MAX;

    /// The (frame, weight, gradient) slots of voxel `i` that are in use.
    pub fn of(&self, i: usize) -> impl Iterator<Item = (u32, f32, [f32; 3])> + '_ {
        (i * self.k..(i + 1) * self.k)
            .filter(|&s| self.frame[s] != Self::NONE)
            .map(|s| (self.frame[s], self.weight[s], self.gradient[s]))
    }

    /// Dense weight of `frame` per voxel (0 where it has no slot).
    pub fn dense(&self, frame: u32) -> Vec<f32> {
        let n = self.frame.len() / self.k.max(1);
        (0..n)
            .map(|i| gradient::weight_of(self, i, frame))
            .collect()
    }
}

/// Which shape functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Kind {
    /// Voronoi kernels in compliance distance (§4.2.2).
    #[default]
    Voronoi,
    /// Harmonic weights: smoothing to convergence, Dirichlet at the frames (§4.2.1).
    Harmonic,
    /// Border-distance kernels ([`border`]): hats along the path between
    /// adjacent frames, from the distance to their common cell border.
    Border,
}

/// A region attached rigidly to one frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum PinRegion {
    /// Every voxel with this label.
    Label(u32),
    /// These voxel indices.
    Voxels(Vec<u32>),
}

/// Shape-function parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShapeParams {
    pub kind: Kind,
    /// Recursive isosurface levels of the Voronoi kernels (0..=4; 1 = the cell border).
    pub subdivisions: u32,
    /// Frames kept per voxel (1..=8).
    pub max_influences: usize,
    pub distance: DistanceParams,
    /// Regions attached rigidly to one frame: weight 1 on that frame.
    pub pins: Vec<(PinRegion, u32)>,
    /// Harmonic: stop when no weight changes by more than this in a pass.
    pub harmonic_tolerance: f32,
    /// Harmonic: pass limit.
    pub harmonic_max_passes: u32,
    /// Straight parts with an axis take their axis's weights over each section
    /// ([`axial`]); the scene pipeline sets it with medial placement, which
    /// puts such parts' frames on the axis.
    #[serde(default)]
    pub axial: bool,
}

impl Default for ShapeParams {
    fn default() -> Self {
        ShapeParams {
            kind: Kind::Voronoi,
            subdivisions: 1,
            max_influences: 4,
            distance: DistanceParams::default(),
            pins: Vec::new(),
            harmonic_tolerance: 1e-6,
            harmonic_max_passes: 100_000,
            axial: false,
        }
    }
}

/// Shape functions with the fields they came from and diagnostics.
#[derive(Clone, Debug, Default)]
pub struct ShapeResult {
    pub weights: Weights,
    /// The k-nearest frame distance (slot 0: distance and Voronoi cell).
    pub distance: DistanceField,
    /// CPU path: the isosurface-level fields (Voronoi) or the cell-border
    /// field (border), kept for [`local::update`]; empty on the GPU path.
    pub levels: Vec<DistanceField>,
    /// CPU graph distance: the f64 values of `distance`'s slots, then of
    /// each level's (8 bytes per slot), so that [`local::update`] continues
    /// the propagation bit for bit; empty on the other paths.
    pub exact: Vec<Vec<f64>>,
    /// Per-voxel pin frame (`NONE` where not pinned), as applied.
    pub pins: Vec<u32>,
    /// Propagation passes (GPU) or heap pops (CPU) per isosurface level.
    pub level_iterations: Vec<u64>,
    /// Harmonic smoothing passes (0 for Voronoi).
    pub harmonic_passes: u32,
    /// Voxels that took their axis's weights ([`axial`]).
    pub axial_voxels: usize,
    /// Material voxels no frame reaches (they get no weights).
    pub unreached: usize,
    /// Seconds: (distance, levels, weights).
    pub seconds: [f64; 3],
}

/// Per-voxel pin frame (NONE where not pinned); checks frames and voxels.
pub fn pin_map(grid: &VoxelGrid, pins: &[(PinRegion, u32)], frames: usize) -> Result<Vec<u32>> {
    let mut m = vec![NONE; grid.len()];
    for (r, f) in pins {
        if *f as usize >= frames {
            return Err(Error::Model(format!(
                "pin to frame {f}, but there are {frames} frames"
            )));
        }
        match r {
            PinRegion::Label(l) => {
                for i in 0..grid.len() {
                    if grid.is_material(i) && grid.label[i] == *l {
                        m[i] = *f;
                    }
                }
            }
            PinRegion::Voxels(v) => {
                for &i in v {
                    if i as usize >= grid.len() {
                        return Err(Error::Model(format!("pinned voxel {i} outside the grid")));
                    }
                    if grid.is_material(i as usize) {
                        m[i as usize] = *f;
                    }
                }
            }
        }
    }
    Ok(m)
}

fn check(params: &ShapeParams, frames: &[[f64; 3]]) -> Result<()> {
    if frames.is_empty() {
        return Err(Error::Model(
            "shape functions need at least one frame".into(),
        ));
    }
    if !(1..=distance::relax::MAX_K).contains(&params.max_influences) {
        return Err(Error::Model(format!(
            "max_influences = {} must lie in 1..={}",
            params.max_influences,
            distance::relax::MAX_K
        )));
    }
    if params.subdivisions > voronoi::MAX_SUBDIVISIONS {
        return Err(Error::Model(format!(
            "subdivisions = {} exceeds {}",
            params.subdivisions,
            voronoi::MAX_SUBDIVISIONS
        )));
    }
    Ok(())
}

/// Shape functions of `frames` on `grid` (compliance from [`crate::voxel::lame`]).
pub fn compute(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    params: &ShapeParams,
) -> Result<ShapeResult> {
    check(params, frames)?;
    if let Exec::Gpu(g) = exec {
        // Widest per-voxel buffers, refused up front if they cannot be had
        // or sliced into z-slabs: the gradients (16 bytes per slot), the
        // distance slots, the harmonic path's dense per-frame field.
        let k = params.max_influences;
        g.slabs(grid.dims, k as u64 * 16, "the weight gradients")?;
        distance::check_gpu_binding(g, grid, k, &params.distance)?;
        if params.kind == Kind::Harmonic {
            g.slabs(grid.dims, frames.len() as u64 * 4, "the harmonic weights")?;
        }
    }
    let pins = pin_map(grid, &params.pins, frames.len())?;
    let mut r = match (exec, params.kind) {
        (_, Kind::Border) => border_cpu(grid, compliance, frames, &pins, params)?,
        (Exec::Cpu, _) => voronoi_cpu(grid, compliance, frames, &pins, params)?,
        (Exec::Gpu(g), _) => weights::voronoi_gpu(g, grid, compliance, frames, &pins, params)?,
    };
    if params.kind == Kind::Harmonic {
        let t0 = std::time::Instant::now();
        let (w, passes) =
            harmonic::harmonic(exec, grid, compliance, frames, &pins, &r.weights, params)?;
        r.weights = w;
        r.harmonic_passes = passes;
        r.seconds[2] += t0.elapsed().as_secs_f64();
    }
    if params.axial {
        if let Some(rep) = axial::representatives(grid, &pins) {
            let t0 = std::time::Instant::now();
            r.axial_voxels = axial::project(&rep, &mut r.weights);
            axial::write_hats(grid, compliance, frames, &pins, &rep, &mut r.weights);
            let material: Vec<bool> = compliance.iter().map(|&c| c > 0.0).collect();
            gradient::gradient_cpu(grid.dims, grid.spacing, &material, &mut r.weights);
            r.seconds[2] += t0.elapsed().as_secs_f64();
        }
    }
    r.pins = pins;
    r.unreached = (0..grid.len())
        .filter(|&i| grid.is_material(i) && r.weights.frame[i * r.weights.k] == NONE)
        .count();
    Ok(r)
}

/// CPU reference of the Voronoi path.
pub fn voronoi_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    pins: &[u32],
    params: &ShapeParams,
) -> Result<ShapeResult> {
    let k = params.max_influences;
    let t0 = std::time::Instant::now();
    let mut exact = Vec::new();
    let f0 = match params.distance.method {
        distance::Method::Dijkstra => {
            let src = distance::sources(grid, compliance, frames, &params.distance)?;
            let (f, e) = distance::from_sources_exact(grid, compliance, &src, k)?;
            exact.push(e);
            f
        }
        _ => distance::compute(&Exec::Cpu, grid, compliance, frames, k, &params.distance)?,
    };
    let t1 = std::time::Instant::now();
    let mut levels: Vec<DistanceField> = Vec::new();
    let mut iters = Vec::new();
    for _ in 0..params.subdivisions {
        let seeds = iso_seed::seeds_cpu(grid.dims, compliance, &f0, &levels);
        // Fast marching: each frame's isosurface distance on the frame field's
        // supports (the labels of `f0`), see `distance::fmm`.
        let f = match params.distance.method {
            distance::Method::FastMarching { order } => {
                distance::fmm::fmm_support_cpu(grid, compliance, &f0, &seeds, order)
            }
            distance::Method::Dijkstra => {
                let (f, e) = distance::from_sources_exact(grid, compliance, &seeds, k)?;
                exact.push(e);
                f
            }
        };
        iters.push(f.iterations);
        levels.push(f);
    }
    let t2 = std::time::Instant::now();
    let kern = voronoi::kernels_cpu(&f0, &levels);
    let mut w = normalize::normalize_cpu(&f0, &kern, pins);
    let material: Vec<bool> = compliance.iter().map(|&c| c > 0.0).collect();
    gradient::gradient_cpu(grid.dims, grid.spacing, &material, &mut w);
    let t3 = std::time::Instant::now();
    Ok(ShapeResult {
        weights: w,
        distance: f0,
        levels,
        exact,
        level_iterations: iters,
        seconds: [
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
        ],
        ..Default::default()
    })
}

/// The border-distance weights of [`Kind::Border`] (CPU on both paths): the
/// k-nearest frame field, its cell-border level field, [`border::kernels_cpu`],
/// normalisation with pins and gradients.
pub fn border_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    frames: &[[f64; 3]],
    pins: &[u32],
    params: &ShapeParams,
) -> Result<ShapeResult> {
    let k = params.max_influences;
    let t0 = std::time::Instant::now();
    let src = match params.distance.method {
        distance::Method::Dijkstra => {
            for (f, p) in frames.iter().enumerate() {
                distance::frame_voxel(grid, f, *p)?;
            }
            border::point_sources(grid, compliance, frames)
        }
        _ => distance::sources(grid, compliance, frames, &params.distance)?,
    };
    let mut exact = Vec::new();
    let f0 = match params.distance.method {
        distance::Method::Dijkstra => {
            let (f, e) = distance::from_sources_exact(grid, compliance, &src, k)?;
            exact.push(e);
            f
        }
        _ => distance::from_sources(&Exec::Cpu, grid, compliance, &src, k, &params.distance)?,
    };
    let t1 = std::time::Instant::now();
    let seeds = border::crossing_seeds(grid, compliance, &f0);
    let level = match params.distance.method {
        distance::Method::FastMarching { order } => {
            distance::fmm::fmm_support_cpu(grid, compliance, &f0, &seeds, order)
        }
        distance::Method::Dijkstra => {
            let (f, e) = distance::from_sources_exact(grid, compliance, &seeds, k)?;
            exact.push(e);
            f
        }
    };
    let t2 = std::time::Instant::now();
    let fv = frames
        .iter()
        .enumerate()
        .map(|(f, p)| distance::frame_voxel(grid, f, *p))
        .collect::<Result<Vec<usize>>>()?;
    let kern = border::kernels_cpu(grid.dims, &f0, &level, &fv);
    let mut w = normalize::normalize_cpu(&f0, &kern, pins);
    let material: Vec<bool> = compliance.iter().map(|&c| c > 0.0).collect();
    gradient::gradient_cpu(grid.dims, grid.spacing, &material, &mut w);
    let t3 = std::time::Instant::now();
    Ok(ShapeResult {
        weights: w,
        distance: f0,
        level_iterations: vec![level.iterations],
        levels: vec![level],
        exact,
        seconds: [
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
        ],
        ..Default::default()
    })
}
