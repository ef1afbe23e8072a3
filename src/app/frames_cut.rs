//! The frame model following a cut (thesis §3.4, "mise à jour des repères"):
//! a frame whose voxel was removed goes away, a component left without a frame
//! gets one (at its voxel nearest its centroid), the shape functions,
//! integration points and mass are rebuilt on the new map with the frames
//! kept where they are (no new placement, so the motion stays continuous),
//! and the state is carried over ([`FrameModel::carry_state_from`]).
//!
//! The shape functions are updated only where the cut can change them
//! ([`shape::local`]: equal to a rebuild bit for bit, the distance fields
//! continued from their f64 values), or rebuilt over the whole map where that is not exact (harmonic
//! weights, fast marching, the GPU path). Integration points and mass are
//! rebuilt: their region splitting is a global greedy order (see
//! docs/cutting.md for the costs).

use super::frames::{params, pins, shape_params, FrameSim};
use super::sim::CutInput;
use crate::cut::removal;
use crate::error::{Error, Result};
use crate::frames::FrameModel;
use crate::sampling::FrameOrigin;
use crate::shape;

/// Environment variable that forces the full rebuild of the shape
/// functions after a cut (`= 1`), the reference the local update must equal.
pub const REBUILD_ENV: &str = "VOXFRAME_SHAPE_REBUILD";

/// What a frame-model cut changed (report.json `cut.models[]`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FrameCutReport {
    pub frames_before: usize,
    pub frames_removed: usize,
    pub frames_added: usize,
    pub integration_points: usize,
    pub unreached_voxels: usize,
    /// Voxels whose weights were recomputed (the whole map on a full rebuild).
    pub shape_updated_voxels: usize,
    /// Why the shape functions were rebuilt over the whole map, if they were.
    pub shape_full_rebuild: Option<String>,
    /// Milliseconds: shape functions, then model (integration points, mass,
    /// state, surface attachment).
    pub ms: [f64; 2],
}

impl FrameSim {
    /// Rebuilds weights, samples and mass on `cut.grid` with the surviving
    /// frames plus one per frameless component, carrying the motion over.
    pub fn follow_cut(&mut self, cut: &CutInput) -> Result<FrameCutReport> {
        let grid = cut.grid;
        let old = &self.shapes.placement;
        let mut rep = FrameCutReport {
            frames_before: old.frames.len(),
            ..Default::default()
        };
        let (id, sizes) = removal::components(grid);
        let mut has = vec![false; sizes.len()];
        let mut from = Vec::new();
        let mut p = old.clone();
        p.frames.clear();
        p.voxel.clear();
        p.fixed.clear();
        p.locked.clear();
        p.origin.clear();
        for f in 0..old.frames.len() {
            let v = old.voxel[f] as usize;
            // The shape stage finds a frame's voxel from its position (which
            // medial placement may snap off its voxel's centre): both must stay.
            let at = grid.voxel_at(old.frames[f]);
            if !grid.is_material(v) || !at.is_some_and(|a| grid.is_material(a)) {
                rep.frames_removed += 1;
                continue;
            }
            has[id[v] as usize] = true;
            from.push(Some(f));
            p.frames.push(old.frames[f]);
            p.voxel.push(old.voxel[f]);
            p.fixed.push(old.fixed[f]);
            p.locked.push(old.locked[f]);
            p.origin.push(old.origin[f]);
        }
        // Frameless components: a frame at the voxel nearest the centroid.
        let mut sum = vec![[0.0f64; 4]; sizes.len()];
        for v in 0..grid.len() {
            if id[v] != u32::MAX {
                let c = grid.centre(v);
                let s = &mut sum[id[v] as usize];
                (0..3).for_each(|a| s[a] += c[a]);
                s[3] += 1.0;
            }
        }
        let mut best = vec![(f64::INFINITY, usize::MAX); sizes.len()];
        for v in 0..grid.len() {
            let k = id[v];
            if k == u32::MAX || has[k as usize] {
                continue;
            }
            let s = sum[k as usize];
            let c = grid.centre(v);
            let d: f64 = (0..3).map(|a| (c[a] - s[a] / s[3]).powi(2)).sum();
            if d < best[k as usize].0 {
                best[k as usize] = (d, v);
            }
        }
        for (k, &(_, v)) in best.iter().enumerate() {
            if has[k] || v == usize::MAX {
                continue;
            }
            rep.frames_added += 1;
            from.push(None);
            p.frames.push(grid.centre(v));
            p.voxel.push(v as u32);
            p.fixed.push(false);
            p.locked.push(true);
            p.origin.push(FrameOrigin::Sampled);
        }
        if p.frames.is_empty() {
            return Err(Error::Model("frames: the cut left no material".into()));
        }
        // User pins (first, indexed into the old placement) follow their
        // frame's new index, or go with it; fixed-region pins index `p` already.
        let new_index = |f: u32| from.iter().position(|s| *s == Some(f as usize));
        let n_user = cut.scene.pins.len();
        let mut sp = shape_params(cut.scene, Vec::new());
        for (k, (r, f)) in pins(cut.scene, grid, &p).into_iter().enumerate() {
            match (k < n_user, new_index(f)) {
                (true, Some(j)) => sp.pins.push((r, j as u32)),
                (true, None) => {}
                (false, _) => sp.pins.push((r, f)),
            }
        }
        let t0 = std::time::Instant::now();
        let mut relabel = vec![crate::distance::NONE; old.frames.len()];
        for (j, f) in from.iter().enumerate() {
            if let Some(f) = *f {
                relabel[f] = j as u32;
            }
        }
        let prev = shape::local::Old {
            shape: &self.shapes.shape,
            compliance: &self.shapes.compliance,
            frames: &old.frames,
            relabel: &relabel,
        };
        // `VOXFRAME_SHAPE_REBUILD=1`: the reference path (a full rebuild
        // after every cut), for tests and benches that compare the two.
        let forced = std::env::var_os(REBUILD_ENV).is_some_and(|v| v == "1");
        let local = match forced {
            true => None,
            false => shape::local::update(
                cut.exec,
                grid,
                cut.compliance,
                cut.removed,
                &prev,
                &p.frames,
                &sp,
            )?,
        };
        let shape = match local {
            Some(l) => {
                rep.shape_updated_voxels = l.region.len();
                l.shape
            }
            None => {
                rep.shape_updated_voxels = grid.len();
                rep.shape_full_rebuild = Some(
                    match forced {
                        true => "VOXFRAME_SHAPE_REBUILD=1",
                        false => shape::local::unsupported(cut.exec, &sp)
                            .or((prev.shape.axial_voxels > 0).then_some(
                                "axial weights of a straight part with an axis (shape::axial)",
                            ))
                            .unwrap_or(
                                "no level fields or pin map kept, or a part that became straight and flat",
                            ),
                    }
                    .into(),
                );
                shape::compute(cut.exec, grid, cut.compliance, &p.frames, &sp)?
            }
        };
        let t1 = std::time::Instant::now();
        let mut model = FrameModel::build(
            cut.exec,
            grid,
            &shape.weights,
            &p.frames,
            &p.fixed,
            params(cut.scene),
        )?;
        for (k, l) in cut.scene.loads.iter().enumerate() {
            for (v, f) in l
                .voxel_forces(grid)
                .map_err(|e| cut.scene.err_at(&format!("load[{k}]"), e))?
            {
                model.add_load(grid.centre(v), f)?;
            }
        }
        model.carry_state_from(&self.model, &from)?;
        self.mesh = model.attach_mesh(cut.surface_rest)?;
        rep.integration_points = model.samples.points.len();
        rep.unreached_voxels = shape.unreached;
        p.distance = shape.distance.clone();
        self.model = model;
        self.shapes.placement = p;
        self.shapes.shape = shape;
        self.shapes.compliance = cut.compliance.to_vec();
        rep.ms = [
            (t1 - t0).as_secs_f64() * 1e3,
            t1.elapsed().as_secs_f64() * 1e3,
        ];
        Ok(rep)
    }
}
