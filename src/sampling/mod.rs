//! Frame placement (thesis §4.3): farthest-point insertion in compliance
//! distance, then Lloyd relaxation of the compliance-space Voronoi cells.
//!
//! Order of placement, every one of them *locked* (never moved by Lloyd):
//! 1. user frames, where given (an error if one lies outside material);
//! 2. one frame per fixed region without a user frame in it, at the region's
//!    material voxel nearest its centroid; these frames are `fixed` (held by a
//!    Dirichlet condition in the dynamics), like user frames inside a region;
//! 3. one frame per near-rigid component (26-connected voxels with
//!    `E > rigid_ratio · E_min`, or a label in `rigid_labels`) that has none yet:
//!    a rigid part is a point in compliance space and moves rigidly (§4.3).
//!
//! 4. when the material has several connected components, one frame per
//!    component that has none yet (at its central voxel, not locked): every
//!    body moves. A single body is seeded by the insertion below.
//!
//! The rest (up to `frames` in total) are inserted one at a time at the voxel
//! farthest from all frames (finite distances only: components no frame reaches
//! get no frame unless a rule above puts one there; they are reported in
//! `warnings`). With no frame at all the first goes to the centre of the largest
//! component.
//!
//! **Medial placement** (`ridge_ratio > 0`) inserts frames on the ridge of the
//! depth below the surface ([`medial`]), and in a straight elongated part with
//! a flat section (a plate, a beam of rectangular section, whose ridge is a
//! sheet) or a wide one (five voxels across or more) on its principal line
//! ([`axis`]), two voxels apart. The frame whose cell holds an end of the
//! axis (a free end: held voxels are not on it) moves to that end and stays;
//! Lloyd then moves the others along it.
//!
//! **Lloyd** minimises the compliance-space CVT energy
//! `E = Σ_material d_c(p, frame(p))² · h³`. Each iteration moves every unlocked
//! frame to the voxel of its cell nearest the cell's *compliance-space
//! centroid*: the centroid of the voxel centres weighted by `c³` (a voxel's volume
//! in compliance space, so near-rigid voxels weigh nothing). The move is kept only
//! if E decreases; otherwise Lloyd stops. `lloyd_energy` lists E before the first
//! and after each accepted iteration, so it is strictly decreasing.

pub mod axis;
pub mod local;
pub mod medial;
pub mod rigid;

use crate::distance::{self, DistanceField, DistanceParams, Method, Source};
use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::voxel::VoxelGrid;

/// Placement parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SamplingParams {
    /// Total number of frames, counting user frames and the required ones.
    pub frames: usize,
    /// Frames the user placed (kept where they are).
    pub user_frames: Vec<[f64; 3]>,
    /// Regions (voxel indices) that each get a held frame.
    pub fixed_regions: Vec<Vec<u32>>,
    /// A voxel is near-rigid when `E > rigid_ratio · E_min`.
    pub rigid_ratio: f64,
    /// Labels treated as rigid regardless of E.
    pub rigid_labels: Vec<u32>,
    /// Rigid components smaller than this get no frame of their own.
    pub min_rigid_voxels: usize,
    pub lloyd_iterations: u32,
    /// Lloyd moves a frame to the voxel of its cell maximising
    /// `medial_pull · depth − |x − centroid|` ([`medial`]): towards the medial
    /// axis of thick parts (0: the voxel nearest the centroid).
    pub medial_pull: f64,
    /// Insertion takes the farthest ridge voxel ([`medial::ridge`]: the
    /// medial axis of beams, mid-surface of plates) while its distance is at
    /// least `ridge_ratio` times that of the farthest voxel (0: off).
    pub ridge_ratio: f64,
    pub distance: DistanceParams,
}

impl SamplingParams {
    /// `[shape] placement = "medial"`: Lloyd's pull and the ridge ratio measured
    /// on thick cantilevers (docs/bench/frames_accuracy.md).
    /// (0.3 before: on a 25 × 5 × 5-voxel beam the farthest free axis voxel fell
    /// under 0.3 of the farthest corner's distance once 9 frames were on the
    /// axis, and frames 10-16 went to the end faces' corners: −18% at 16 frames;
    /// with 0.15 the axis fills: +1.7%.)
    pub const MEDIAL_PULL: f64 = 0.5;
    pub const RIDGE_RATIO: f64 = 0.15;
}

impl Default for SamplingParams {
    fn default() -> Self {
        SamplingParams {
            frames: 8,
            user_frames: Vec::new(),
            fixed_regions: Vec::new(),
            rigid_ratio: 1e3,
            rigid_labels: Vec::new(),
            min_rigid_voxels: 8,
            lloyd_iterations: 10,
            medial_pull: 0.0,
            ridge_ratio: 0.0,
            distance: DistanceParams::default(),
        }
    }
}

/// Why a frame is where it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum FrameOrigin {
    User,
    FixedRegion,
    Rigid,
    Sampled,
}

/// Frame positions and diagnostics.
#[derive(Clone, Debug, Default)]
pub struct Placement {
    pub frames: Vec<[f64; 3]>,
    /// Voxel holding each frame.
    pub voxel: Vec<u32>,
    /// Held (Dirichlet) in the dynamics: frames of fixed regions.
    pub fixed: Vec<bool>,
    /// Not moved by Lloyd (user, fixed-region and rigid frames).
    pub locked: Vec<bool>,
    pub origin: Vec<FrameOrigin>,
    /// CVT energy before Lloyd and after each accepted iteration (m⁵).
    pub lloyd_energy: Vec<f64>,
    /// Nearest-frame distance and cells of the final frames.
    pub distance: DistanceField,
    /// Material voxels no frame reaches.
    pub unreachable_voxels: usize,
    pub warnings: Vec<String>,
    /// Distance propagations run (insertion + Lloyd).
    pub propagations: u32,
    pub seconds: f64,
}

/// The centroid of `region`'s voxel centres and the region voxel holding it,
/// when `on` and it lies in the region.
fn held_at_centroid(grid: &VoxelGrid, region: &[u32], on: bool) -> Option<([f64; 3], u32)> {
    if !on || region.is_empty() {
        return None;
    }
    let mut c = [0.0; 3];
    for &v in region {
        let x = grid.centre(v as usize);
        (0..3).for_each(|a| c[a] += x[a] / region.len() as f64);
    }
    let v = grid.voxel_at(c)? as u32;
    region.contains(&v).then_some((c, v))
}

/// CVT energy `Σ d² h³` over reachable material voxels.
pub fn energy(grid: &VoxelGrid, d: &DistanceField) -> f64 {
    let h3 = grid.spacing.powi(3);
    d.nearest()
        .iter()
        .filter(|x| x.is_finite())
        .map(|&x| (x as f64) * (x as f64) * h3)
        .sum()
}

/// Places frames on `grid` (compliance from [`crate::voxel::lame`]).
pub fn place(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    params: &SamplingParams,
) -> Result<Placement> {
    let t0 = std::time::Instant::now();
    grid.validate()?;
    let n = grid.len();
    let dp = params.distance.clone();
    let mut pl = Placement::default();
    let push =
        |pl: &mut Placement, p: [f64; 3], v: u32, fixed: bool, locked: bool, o: FrameOrigin| {
            pl.frames.push(p);
            pl.voxel.push(v);
            pl.fixed.push(fixed);
            pl.locked.push(locked);
            pl.origin.push(o);
        };
    let in_region: Vec<std::collections::HashSet<u32>> = params
        .fixed_regions
        .iter()
        .map(|r| r.iter().copied().collect())
        .collect();
    let mut region_done = vec![false; params.fixed_regions.len()];
    for (f, p) in params.user_frames.iter().enumerate() {
        let v = distance::frame_voxel(grid, f, *p)? as u32;
        let mut fixed = false;
        for (r, set) in in_region.iter().enumerate() {
            if set.contains(&v) {
                region_done[r] = true;
                fixed = true;
            }
        }
        push(&mut pl, *p, v, fixed, true, FrameOrigin::User);
    }
    for (r, region) in params.fixed_regions.iter().enumerate() {
        if region_done[r] {
            continue;
        }
        let mat: Vec<u32> = region
            .iter()
            .copied()
            .filter(|&v| (v as usize) < n && grid.is_material(v as usize))
            .collect();
        let v = rigid::central_voxel(grid, &mat, |_| 1.0)
            .ok_or_else(|| Error::Model(format!("fixed region {r} holds no material voxel")))?;
        // Medial placement: at the region's centroid itself where that lies
        // in the region (a clamp across a beam: on its axis, like the frames
        // the ridge insertion puts there), not at the voxel centre nearest it,
        // half a voxel off the axis when the beam is an even number of voxels
        // thick: the held frame's cell border with the next frame then tilts
        // and the weights near the clamp vary across the section.
        let (at, v) = match held_at_centroid(grid, &mat, params.ridge_ratio > 0.0) {
            Some(c) => c,
            None => (grid.centre(v as usize), v),
        };
        push(&mut pl, at, v, true, true, FrameOrigin::FixedRegion);
    }
    let emin = grid.min_young().unwrap_or(0.0) as f64;
    let mask: Vec<bool> = (0..n)
        .map(|i| {
            grid.is_material(i)
                && (grid.young[i] as f64 > params.rigid_ratio * emin
                    || params.rigid_labels.contains(&grid.label[i]))
        })
        .collect();
    for comp in rigid::components(grid.dims, &mask) {
        if comp.len() < params.min_rigid_voxels.max(1) {
            continue;
        }
        if let Some(v) = unseeded_centre(&pl.voxel, grid, &comp) {
            push(
                &mut pl,
                grid.centre(v as usize),
                v,
                false,
                true,
                FrameOrigin::Rigid,
            );
        }
    }
    // Every connected component of the material is a body of its own (the
    // compliance distance never crosses empty space): one that no rule above
    // reached gets a frame at its centre, so none is left without weights.
    // A single body is left to the farthest-point insertion below, which
    // always seeds it (and puts that frame on the medial axis).
    let material: Vec<bool> = (0..n).map(|i| grid.is_material(i)).collect();
    let comps = rigid::components(grid.dims, &material);
    if params.frames > 0 && comps.len() > 1 {
        for comp in comps {
            if let Some(v) = unseeded_centre(&pl.voxel, grid, &comp) {
                push(
                    &mut pl,
                    grid.centre(v as usize),
                    v,
                    false,
                    false,
                    FrameOrigin::Sampled,
                );
            }
        }
    }
    if pl.frames.len() > params.frames {
        return Err(Error::Model(format!(
            "frames = {} but {} are required (user frames, fixed regions, rigid parts, one per material component)",
            params.frames,
            pl.frames.len()
        )));
    }
    let material: Vec<bool> = (0..n).map(|i| grid.is_material(i)).collect();
    let depth =
        if (params.medial_pull > 0.0 && params.lloyd_iterations > 0) || params.ridge_ratio > 0.0 {
            medial::depth(grid)?
        } else {
            Vec::new()
        };
    // Straight parts with an axis put their frames on their principal line
    // (`axis`), other parts on the ridge of their depth.
    let axes = if params.ridge_ratio > 0.0 {
        let held: std::collections::HashSet<u32> =
            params.fixed_regions.iter().flatten().copied().collect();
        let excluded: Vec<bool> = (0..n)
            .map(|i| mask[i] || held.contains(&(i as u32)))
            .collect();
        axis::Axes::find(grid, &rigid::components(grid.dims, &material), &excluded)
    } else {
        axis::Axes::default()
    };
    let on_ridge: Vec<bool> = if params.ridge_ratio > 0.0 {
        let r = medial::ridge(grid, &depth);
        (0..n)
            .map(|i| match axes.of(i) {
                Some(_) => axes.on_axis(i),
                None => r[i],
            })
            .collect()
    } else {
        vec![false; n]
    };
    let snap = |i: usize| match axes.of(i) {
        Some(a) => a.project(grid.centre(i)),
        None => medial::snap(grid, &depth, &on_ridge, i),
    };
    // Frames on an axis stay two voxels apart: one voxel apart, each owned a
    // whole section at weight 1, its weights had no gradient there, and the
    // translations of such frames cost no energy (a singular system).
    let taken = |frames: &mut dyn Iterator<Item = &[f64; 3]>, i: usize, p: [f64; 3]| {
        let r = if axes.of(i).is_some() {
            axis::SPACING
        } else {
            1.0
        };
        medial::taken_within(grid, frames, p, r)
    };
    // Whether a frame of `moved` other than `f` is too near `p` (on voxel `i`).
    let taken_by_others = |moved: &Placement, f: usize, i: usize, p: [f64; 3]| {
        let mut others = moved
            .frames
            .iter()
            .enumerate()
            .filter(|&(g, _)| g != f)
            .map(|x| x.1);
        taken(&mut others, i, p)
    };
    if pl.frames.is_empty() && params.frames > 0 {
        let comps = rigid::components(grid.dims, &material);
        let Some(big) = comps.first() else {
            return Err(Error::Model("the voxel map holds no material".into()));
        };
        let v = rigid::central_voxel(grid, big, |_| 1.0).unwrap();
        let at = if on_ridge[v as usize] {
            snap(v as usize)
        } else {
            grid.centre(v as usize)
        };
        push(&mut pl, at, v, false, false, FrameOrigin::Sampled);
    }
    // CPU graph metric: one f64 nearest-frame state updated locally (insertion:
    // Dijkstra from the new frame pruned where it does not improve; Lloyd: only
    // the cells of moved frames are recomputed), exact like a full run.
    let mut local = match (exec, dp.method) {
        (Exec::Cpu, Method::Dijkstra) => Some(local::Nearest::new(
            grid,
            compliance,
            &distance::sources(grid, compliance, &pl.frames, &dp)?,
        )),
        _ => None,
    };
    let mut field = match &local {
        Some(l) => l.field(),
        None => distance::compute(exec, grid, compliance, &pl.frames, 1, &dp)?,
    };
    pl.propagations += 1;
    while pl.frames.len() < params.frames {
        let d = field.nearest();
        let farthest = |keep: &dyn Fn(usize) -> bool| {
            (0..n)
                .filter(|&i| material[i] && d[i].is_finite() && keep(i))
                .max_by(|&a, &b| d[a].total_cmp(&d[b]).then(b.cmp(&a)))
        };
        // A ridge voxel whose snapped position lies within a voxel of a frame
        // is no candidate: on the plateau of depth near a beam's end many ridge
        // voxels snap to one point, and stacked frames made singular systems.
        // An axis point is a candidate only where the new frame would own its
        // voxel: a frame on the line runs along voxel edges, `0.7 h` from its
        // voxels' centres, and next to a near-rigid part (a distance of
        // almost nothing) the rigid frame's cell swallowed it (no weight
        // anywhere, a singular system).
        let owns = |i: usize, p: [f64; 3]| {
            let c = grid.centre(i);
            let r = (0..3).map(|a| (c[a] - p[a]).powi(2)).sum::<f64>().sqrt();
            axes.of(i).is_none() || d[i] as f64 > compliance[i] as f64 * r
        };
        let free_ridge = |i: usize| {
            on_ridge[i] && {
                let p = snap(i);
                !taken(&mut pl.frames.iter(), i, p) && owns(i, p)
            }
        };
        // A part with an axis takes frames on its axis only.
        let any = farthest(&|i| axes.of(i).is_none() || free_ridge(i));
        let best = match (farthest(&free_ridge), any) {
            (Some(r), Some(a)) if d[r] as f64 >= params.ridge_ratio * d[a] as f64 && d[r] > 0.0 => {
                Some(r)
            }
            _ => any,
        };
        let Some(v) = best.filter(|&v| d[v] > 0.0) else {
            pl.warnings.push(format!(
                "only {} frames could be placed: every reachable voxel holds one \
                 (a straight part's axis holds one every two voxels)",
                pl.frames.len()
            ));
            break;
        };
        let f = pl.frames.len();
        let at = if on_ridge[v] { snap(v) } else { grid.centre(v) };
        push(&mut pl, at, v as u32, false, false, FrameOrigin::Sampled);
        let src = distance::sources(grid, compliance, &pl.frames[f..], &dp)?
            .into_iter()
            .map(|s| Source {
                label: f as u32,
                ..s
            })
            .collect::<Vec<_>>();
        field = match &mut local {
            Some(l) => {
                l.add(grid, compliance, &src);
                l.field()
            }
            None => distance::add_sources(exec, grid, compliance, &field, &src, &dp)?,
        };
        pl.propagations += 1;
    }
    // The frame whose cell holds an end of an axis goes to that end, and
    // Lloyd leaves it there. Lloyd's centroid would put it half a cell short
    // of the end, and the part behind it would move with that one affine
    // frame at weight 1: a blend of hats bends only with frame gradients off
    // the field's true slope, so such a tail sheared and held its frame like a
    // spring (a 0.8 × 0.08² m cantilever at 9 frames: −22 % at the tip with
    // the last frame three voxels short of the end, −0.1 % at the end).
    let mut at_end = vec![false; pl.frames.len()];
    let ends = axes.ends(grid);
    if !ends.is_empty() {
        let cells = field.cells();
        let mut moved = pl.clone();
        // A part's only frame stays where insertion put it.
        let same = |a: Option<&axis::Axis>, b: Option<&axis::Axis>| match (a, b) {
            (Some(a), Some(b)) => std::ptr::eq(a, b),
            _ => false,
        };
        let several = |v: u32| {
            let a = axes.of(v as usize);
            (0..pl.frames.len())
                .filter(|&g| same(axes.of(pl.voxel[g] as usize), a))
                .count()
                >= 2
        };
        for &v in ends.iter().flatten().filter(|&&v| several(v)) {
            let Some(&f) = cells.get(v as usize).filter(|&&f| f != distance::NONE) else {
                continue;
            };
            let f = f as usize;
            if pl.locked[f] || at_end[f] || axes.of(pl.voxel[f] as usize).is_none() {
                continue;
            }
            at_end[f] = true;
            let p = snap(v as usize);
            if moved.voxel[f] != v && !taken_by_others(&moved, f, v as usize, p) {
                moved.voxel[f] = v;
                moved.frames[f] = p;
            }
        }
        if moved.voxel != pl.voxel {
            (field, local) = moved_field(exec, grid, compliance, &dp, &local, &pl, &moved)?;
            pl.propagations += 1;
            moved.propagations = pl.propagations;
            pl = moved;
        }
    }
    // Lloyd relaxation.
    let mut e = energy(grid, &field);
    pl.lloyd_energy.push(e);
    for _ in 0..params.lloyd_iterations {
        if pl.locked.iter().all(|&l| l) {
            break;
        }
        let cells = field.cells();
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); pl.frames.len()];
        for i in 0..n {
            if material[i] && cells[i] != distance::NONE {
                members[cells[i] as usize].push(i as u32);
            }
        }
        let mut moved = pl.clone();
        let mut any = false;
        for f in 0..pl.frames.len() {
            if pl.locked[f] || at_end[f] || members[f].is_empty() {
                continue;
            }
            let wc = |i: usize| (compliance[i] as f64).powi(3);
            let on_line = axes.of(pl.voxel[f] as usize).is_some();
            let v = if on_line {
                axes.lloyd(grid, &members[f], wc).or(Some(pl.voxel[f]))
            } else if depth.is_empty() || params.medial_pull <= 0.0 {
                rigid::central_voxel(grid, &members[f], wc)
            } else {
                medial::pulled_voxel(grid, &members[f], wc, &depth, params.medial_pull)
            }
            .unwrap();
            if v != pl.voxel[f] {
                let at = on_ridge[v as usize]
                    .then(|| snap(v as usize))
                    .filter(|&p| !taken_by_others(&moved, f, v as usize, p));
                // A ridge voxel whose snapped point is taken: the frame stays
                // (its voxel centre would put it half a voxel off the axis of
                // an even section, tilting its cell borders).
                if on_ridge[v as usize] && at.is_none() {
                    continue;
                }
                moved.voxel[f] = v;
                moved.frames[f] = at.unwrap_or_else(|| grid.centre(v as usize));
                any = true;
            }
        }
        if !any {
            break;
        }
        let (nf, trial) = moved_field(exec, grid, compliance, &dp, &local, &pl, &moved)?;
        pl.propagations += 1;
        let e2 = energy(grid, &nf);
        if !(e2 < e) {
            break;
        }
        local = trial;
        moved.lloyd_energy.push(e2);
        moved.propagations = pl.propagations;
        pl = moved;
        field = nf;
        e = e2;
    }
    pl.unreachable_voxels = (0..n)
        .filter(|&i| material[i] && !field.distance[i].is_finite())
        .count();
    if pl.unreachable_voxels > 0 {
        pl.warnings.push(format!(
            "{} material voxels lie in components no frame reaches: they get no weights",
            pl.unreachable_voxels
        ));
    }
    pl.distance = field;
    pl.seconds = t0.elapsed().as_secs_f64();
    Ok(pl)
}

/// The nearest-frame field after the frames of `old` moved to `moved`: the
/// CPU graph metric updates only the moved frames' cells (its new state
/// returned), other metrics recompute the field.
fn moved_field(
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    dp: &DistanceParams,
    local: &Option<local::Nearest>,
    old: &Placement,
    moved: &Placement,
) -> Result<(DistanceField, Option<local::Nearest>)> {
    let Some(l) = local else {
        let f = distance::compute(exec, grid, compliance, &moved.frames, 1, dp)?;
        return Ok((f, None));
    };
    let mut t = l.clone();
    let labels: Vec<u32> = (0..old.frames.len())
        .filter(|&f| moved.voxel[f] != old.voxel[f])
        .map(|f| f as u32)
        .collect();
    let mut src = Vec::new();
    for &f in &labels {
        let fr = [moved.frames[f as usize]];
        for s in distance::sources(grid, compliance, &fr, dp)? {
            src.push(Source { label: f, ..s });
        }
    }
    t.moved(grid, compliance, &labels, &src);
    Ok((t.field(), Some(t)))
}

/// The central voxel of `comp` when none of the frames placed so far (their
/// voxels `placed`) lies in it: the seed of a component no rule reached yet.
fn unseeded_centre(placed: &[u32], grid: &VoxelGrid, comp: &[u32]) -> Option<u32> {
    let set: std::collections::HashSet<u32> = comp.iter().copied().collect();
    if placed.iter().any(|v| set.contains(v)) {
        return None;
    }
    rigid::central_voxel(grid, comp, |_| 1.0)
}
