//! Shape functions after a cut, updated where the cut can change them
//! (issue 16): the result equals [`super::compute`] on the new map, bit for
//! bit outside the returned region (the old slots, renumbered) and, through
//! the f64 distance values, inside it too (the tests' bound there is 1e-6).
//!
//! Stage by stage (CPU, graph metric, Voronoi or border kernels):
//! 1. **Frame distance.** [`distance::update::update`] (exact; why in its
//!    doc): removed voxels, frames gone (their labels), sources that moved
//!    or appeared (a frame added to a frameless component, a border point
//!    source in a removed voxel).
//! 2. **Level fields.** A level's seeds at voxel `i` depend on the fields at
//!    `i` and its 26 neighbours only, so they can change only in `D`, the
//!    26-dilation of the voxels whose earlier fields changed. The old and new
//!    seeds are derived in `D`; their difference is the removed and added
//!    sources of the same local update.
//! 3. **Kernels and normalisation** are per voxel, so they change only where
//!    a field or the pin map changed. Border kernels also read the span
//!    `L_fg` of every adjacent cell pair (a global table): the spans are
//!    recomputed (one pass over the map) and every voxel holding a pair whose
//!    span changed, appeared or vanished is re-evaluated.
//! 4. **Gradients** read the six face neighbours: re-evaluated on the face
//!    dilation of the re-normalised and removed voxels.
//!
//! Falls back (returns `None`) where exactness is out of reach: the harmonic
//! kind (Jacobi smoothing to a tolerance over the whole map: a local solve
//! stops at another iterate), fast marching (each frame's support comes from
//! the `k + 1` nearest frames and the eikonal update is not a monotone
//! per-edge relaxation, so the cone argument does not hold), the GPU path
//! (its fields are f32 relaxations, not kept on the host), a result
//! without its level fields, their f64 values ([`ShapeResult::exact`]) or
//! pin map, and axial weights ([`super::axial`]) before or after the cut
//! (a section's weights come from its axis voxel, which the cut's region
//! need not contain).
//!
//! **Bit for bit.** The distance fields are continued from their f64 values,
//! so they come out bit-identical to a rebuild's everywhere; the seeds, the
//! kernels and the normalisation are the same per-voxel arithmetic. The
//! weights inside the region are therefore expected to be bit-identical
//! too; the tests hold them to 1e-6 there (the bound) and report
//! the largest difference.

use super::{border, gradient, iso_seed, normalize, pin_map, voronoi, Kind, ShapeParams};
use super::{ShapeResult, Weights};
use crate::distance::graph::Lattice;
use crate::distance::update::{self, Change, DEAD};
use crate::distance::{self, DistanceField, Method, Source, NONE};
use crate::error::Result;
use crate::gpu::Exec;
use crate::voxel::VoxelGrid;
use std::collections::{HashMap, HashSet};

/// The shape result before the cut and what it was computed on.
pub struct Old<'a> {
    pub shape: &'a ShapeResult,
    /// Compliance before the cut (removed voxels still material).
    pub compliance: &'a [f32],
    pub frames: &'a [[f64; 3]],
    /// Old frame -> new frame index, `NONE` where the frame is gone. The
    /// surviving frames keep their order; added frames come after them.
    pub relabel: &'a [u32],
}

/// A local update: the new result and the voxels whose weights or
/// gradients were recomputed (sorted). Elsewhere the old slots are kept,
/// with frame indices renumbered.
pub struct Local {
    pub shape: ShapeResult,
    pub region: Vec<u32>,
    /// Voxels whose frame-distance lists were recomputed (the set `R`).
    pub distance_region: usize,
}

/// Why no local update is possible for these parameters, if it is not.
pub fn unsupported(exec: &Exec, params: &ShapeParams) -> Option<&'static str> {
    match (exec, params.kind, params.distance.method) {
        (Exec::Gpu(_), _, _) => Some("GPU path"),
        (_, Kind::Harmonic, _) => Some("harmonic weights"),
        (_, _, Method::FastMarching { .. }) => Some("fast-marching distance"),
        _ => None,
    }
}

/// Updates `old` for a cut that cleared `removed` from `grid` (now with
/// `compliance`) and left `frames`; `None` when the case falls back to a
/// full [`super::compute`] (see the module doc).
pub fn update(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    removed: &[usize],
    old: &Old,
    frames: &[[f64; 3]],
    params: &ShapeParams,
) -> Result<Option<Local>> {
    let n = grid.len();
    let k = params.max_influences;
    let nlev = match params.kind {
        Kind::Border => 1,
        _ => params.subdivisions as usize,
    };
    let s = old.shape;
    if unsupported(exec, params).is_some()
        || s.axial_voxels > 0
        || s.pins.len() != n
        || s.levels.len() != nlev
        || s.exact.len() != nlev + 1
        || s.exact.iter().any(|e| e.len() != n * k)
        || s.distance.k != k
        || s.weights.k != k
        || old.relabel.len() != old.frames.len()
        || old.compliance.len() != n
    {
        return Ok(None);
    }
    super::check(params, frames)?;
    let pins = pin_map(grid, &params.pins, frames.len())?;
    // A part the cut left straight and flat takes axial weights on a rebuild.
    if params.axial && super::axial::representatives(grid, &pins).is_some() {
        return Ok(None);
    }
    let rl = |l: u32| match l {
        NONE => NONE,
        l if old.relabel[l as usize] != NONE => old.relabel[l as usize],
        l => DEAD + l,
    };
    let relabel = |f: &DistanceField| DistanceField {
        cell: f.cell.iter().map(|&l| rl(l)).collect(),
        ..f.clone()
    };
    let f0_old = relabel(&s.distance);
    let lev_old: Vec<DistanceField> = s.levels.iter().map(relabel).collect();
    let lat = Lattice::new(grid.dims);
    let h = grid.spacing;
    let (oc, nc) = (old.compliance, compliance);
    let t0 = std::time::Instant::now();

    // 1. Frame distance.
    let (src_old, src_new) = frame_sources(grid, oc, nc, old, frames, params)?;
    let (rm, add) = diff(&src_old, &src_new);
    let mut by_voxel: HashMap<u32, Vec<Source>> = HashMap::new();
    for s in &src_new {
        by_voxel.entry(s.voxel).or_default().push(*s);
    }
    let ch = Change {
        old_compliance: oc,
        compliance: nc,
        removed,
        removed_sources: &rm,
        added_sources: &add,
    };
    let u0 = update::update(grid.dims, h, &f0_old, &s.exact[0], &ch, |v, out| {
        out.extend(by_voxel.get(&(v as u32)).into_iter().flatten())
    });
    let distance_region = u0.recomputed;
    let mut changed = vec![false; n];
    u0.changed.iter().for_each(|&v| changed[v as usize] = true);
    let f0 = u0.field;
    let mut exact = vec![u0.exact];
    let t1 = std::time::Instant::now();

    // 2. Level fields.
    let mut levels: Vec<DistanceField> = Vec::new();
    let mut iters = vec![u0.pops];
    for (l, lo) in lev_old.iter().enumerate() {
        let d = dilate26(&lat, &changed);
        let seeds =
            |c: &[f32], f: &DistanceField, lv: &[DistanceField], i, out: &mut Vec<_>| match params
                .kind
            {
                Kind::Border => border::crossing_seeds_at(&lat, h, c, f, i, out),
                _ => iso_seed::seeds_at(&lat, c, f, lv, i, out),
            };
        let (mut so, mut sn) = (Vec::new(), Vec::new());
        for &i in &d {
            seeds(oc, &f0_old, &lev_old[..l], i, &mut so);
            seeds(nc, &f0, &levels, i, &mut sn);
        }
        let (rm, add) = diff(&so, &sn);
        let ch = Change {
            removed_sources: &rm,
            added_sources: &add,
            ..ch
        };
        let u = update::update(grid.dims, h, lo, &s.exact[l + 1], &ch, |v, out| {
            seeds(nc, &f0, &levels, v, out)
        });
        u.changed.iter().for_each(|&v| changed[v as usize] = true);
        iters.push(u.pops);
        levels.push(u.field);
        exact.push(u.exact);
    }
    let t2 = std::time::Instant::now();

    // 3. Kernels and normalisation where a field, a span or a pin changed.
    let mut renorm = changed.clone();
    let span = match params.kind {
        Kind::Border => {
            let fv_new: Vec<usize> = frames
                .iter()
                .enumerate()
                .map(|(f, p)| distance::frame_voxel(grid, f, *p))
                .collect::<Result<_>>()?;
            let fv_old: Vec<Option<usize>> = old.frames.iter().map(|p| grid.voxel_at(*p)).collect();
            let sp_new = border::spans(grid.dims, &f0, &levels[0], |f| {
                fv_new.get(f as usize).copied()
            });
            let sp_old = border::spans(grid.dims, &f0_old, &lev_old[0], |l| match l {
                l if l >= DEAD => fv_old.get((l - DEAD) as usize).copied().flatten(),
                l => fv_new.get(l as usize).copied(),
            });
            let mut moved: HashSet<(u32, u32)> = HashSet::new();
            for (p, v) in &sp_new {
                if sp_old.get(p).map(|x| x.to_bits()) != Some(v.to_bits()) {
                    moved.insert(*p);
                }
            }
            moved.extend(sp_old.keys().filter(|p| !sp_new.contains_key(p)));
            if !moved.is_empty() {
                for i in 0..n {
                    let f = f0.cell[i * k];
                    if f == NONE {
                        continue;
                    }
                    let hit = (1..k)
                        .map(|t| f0.cell[i * k + t])
                        .take_while(|&g| g != NONE)
                        .any(|g| moved.contains(&(f.min(g), f.max(g))));
                    renorm[i] |= hit;
                }
            }
            Some(sp_new)
        }
        _ => None,
    };
    let mut w = Weights {
        frame: s.weights.frame.iter().map(|&l| rl(l)).collect(),
        ..s.weights.clone()
    };
    for i in 0..n {
        let pin_old = rl(s.pins[i]);
        let stale = (i * k..(i + 1) * k).any(|t| w.frame[t] != NONE && w.frame[t] >= DEAD);
        renorm[i] |= pins[i] != pin_old || stale;
    }
    let mut kern = vec![0.0f32; k];
    for i in (0..n).filter(|&i| renorm[i]) {
        for t in i * k..(i + 1) * k {
            w.frame[t] = NONE;
            w.weight[t] = 0.0;
            w.gradient[t] = [0.0; 3];
        }
        match &span {
            Some(sp) => border::kernel_at(&f0, &levels[0], sp, i, &mut kern),
            None => voronoi::kernel_at(&f0, &levels, i, &mut kern),
        }
        normalize::normalize_at(&f0, &kern, pins[i], i, &mut w);
    }

    // 4. Gradients on the face dilation of the re-normalised and removed voxels.
    let material: Vec<bool> = nc.iter().map(|&c| c > 0.0).collect();
    let mut grad = renorm.clone();
    removed.iter().for_each(|&v| grad[v] = true);
    let mut region = vec![false; n];
    let mut g = vec![[0.0f32; 3]; k];
    for i in (0..n).filter(|&i| grad[i]) {
        region[i] = true;
        let c = lat.coords(i);
        for a in 0..3 {
            for o in [-1i64, 1] {
                let mut d = [0i64; 3];
                d[a] = o;
                if let Some(j) = lat.offset(c, d) {
                    region[j] = true;
                }
            }
        }
    }
    for i in (0..n).filter(|&i| region[i] && (material[i] || renorm[i])) {
        gradient::gradient_at(&lat, h, &material, &w, i, &mut g);
        w.gradient[i * k..(i + 1) * k].copy_from_slice(&g);
    }
    let t3 = std::time::Instant::now();
    let unreached = (0..n)
        .filter(|&i| material[i] && w.frame[i * k] == NONE)
        .count();
    let region: Vec<u32> = (0..n as u32).filter(|&i| region[i as usize]).collect();
    Ok(Some(Local {
        shape: ShapeResult {
            weights: w,
            distance: f0,
            levels,
            exact,
            pins,
            level_iterations: iters,
            harmonic_passes: 0,
            axial_voxels: 0,
            unreached,
            seconds: [
                (t1 - t0).as_secs_f64(),
                (t2 - t1).as_secs_f64(),
                (t3 - t2).as_secs_f64(),
            ],
        },
        region,
        distance_region,
    }))
}

/// The frame distance's sources before (old compliance and frames, labels
/// renumbered) and after the cut, as [`super::compute`] builds them.
fn frame_sources(
    grid: &VoxelGrid,
    oc: &[f32],
    nc: &[f32],
    old: &Old,
    frames: &[[f64; 3]],
    params: &ShapeParams,
) -> Result<(Vec<Source>, Vec<Source>)> {
    let rl = |s: Source| Source {
        label: match old.relabel[s.label as usize] {
            NONE => DEAD + s.label,
            l => l,
        },
        ..s
    };
    Ok(match params.kind {
        Kind::Border => {
            for (f, p) in frames.iter().enumerate() {
                distance::frame_voxel(grid, f, *p)?;
            }
            let o = border::point_sources(grid, oc, old.frames);
            (
                o.into_iter().map(rl).collect(),
                border::point_sources(grid, nc, frames),
            )
        }
        _ => {
            let o = old
                .frames
                .iter()
                .enumerate()
                .filter_map(|(f, p)| {
                    let v = grid.voxel_at(*p)?;
                    let c = grid.centre(v);
                    let d = (0..3).map(|a| (c[a] - p[a]).powi(2)).sum::<f64>().sqrt();
                    (oc[v] > 0.0).then_some(Source {
                        voxel: v as u32,
                        label: f as u32,
                        dist: (oc[v] as f64 * d) as f32,
                    })
                })
                .map(rl)
                .collect();
            (o, distance::sources(grid, nc, frames, &params.distance)?)
        }
    })
}

/// Sources only in `a` (removed) and only in `b` (added), compared exactly.
fn diff(a: &[Source], b: &[Source]) -> (Vec<Source>, Vec<Source>) {
    let key = |s: &Source| (s.voxel, s.label, s.dist.to_bits());
    let ka: HashSet<_> = a.iter().map(key).collect();
    let kb: HashSet<_> = b.iter().map(key).collect();
    (
        a.iter()
            .filter(|s| !kb.contains(&key(s)))
            .copied()
            .collect(),
        b.iter()
            .filter(|s| !ka.contains(&key(s)))
            .copied()
            .collect(),
    )
}

/// The voxels marked in `m` and their 26 neighbours, sorted.
fn dilate26(lat: &Lattice, m: &[bool]) -> Vec<usize> {
    let mut d = m.to_vec();
    for i in (0..m.len()).filter(|&i| m[i]) {
        lat.for_26(i, |j, _| d[j] = true);
    }
    (0..m.len()).filter(|&i| d[i]).collect()
}
