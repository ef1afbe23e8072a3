//! The run loop's cutting stage: after each step, every tool's contact is
//! measured on the deformed body; blades above their threshold remove voxels
//! (plus the debris a cut leaves), and the map, the surface (local re-mesh)
//! and the model follow. Bookkeeping goes to report.json's `cut` object.

use super::sim::{CutInput, Simulation};
use super::Prepared;
use crate::cut::select::{self, CutTool, PressureLaw};
use crate::cut::{removal, CutLog, CutParams};
use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::scene::Scene;

/// Per-run cutting state.
#[derive(Debug, Default)]
pub struct CutStage {
    pub params: CutParams,
    /// How a tool's overlap becomes a contact pressure.
    pub law: PressureLaw,
    pub log: CutLog,
    /// Per tool, the contact pressure after each step (Pa).
    pub pressure: Vec<Vec<f64>>,
    /// Per tool, the overlap volume after each step (m³).
    pub volume: Vec<Vec<f64>>,
    /// What each model update reported, per event.
    pub updates: Vec<serde_json::Value>,
    /// Milliseconds of each event's updates: `[debris, map, surface, model]`.
    pub update_ms: Vec<[f64; 4]>,
    /// Per tool, the contact response's pressure for the next
    /// [`Self::apply_step`] (`[collision] enabled`; see [`select::contact`]),
    /// taken by it; `None`: the pressure is estimated from the overlap.
    pub response: Option<Vec<super::contact::ToolPress>>,
    /// `Some(m)`: every component of the map holds at least `m` voxels, so
    /// the debris search may start from the cut ([`crate::cut::debris`]).
    pub components_over: Option<usize>,
}

impl CutStage {
    pub fn new(p: &Prepared, tools: usize, law: PressureLaw, params: CutParams) -> Self {
        let min = params.min_component_voxels;
        let components_over = removal::debris(&p.grid, min).is_empty().then_some(min);
        CutStage {
            params,
            law,
            log: CutLog::new(&p.grid),
            pressure: vec![Vec::new(); tools],
            volume: vec![Vec::new(); tools],
            components_over,
            ..Default::default()
        }
    }

    /// Measures the tools' contacts after step `step` and applies the cuts.
    /// Returns the voxels removed (0 when nothing was cut). `rest` is the
    /// surface's rest positions, replaced when the surface is re-meshed.
    #[allow(clippy::too_many_arguments)]
    pub fn apply_step(
        &mut self,
        step: usize,
        tools: &[&dyn CutTool],
        scene: &Scene,
        exec: &Exec,
        p: &mut Prepared,
        sim: &mut dyn Simulation,
        rest: &mut Vec<[f32; 3]>,
    ) -> Result<usize> {
        let margin = sim.displacement_bound();
        let response = self.response.take();
        let mut cut: Vec<usize> = Vec::new();
        for (k, tool) in tools.iter().enumerate() {
            let grid = &p.grid;
            // The voxels under the surface vertices the response presses.
            let press = response.as_ref().map(|r| {
                let tp = r.get(k).cloned().unwrap_or_default();
                let mut seeds: Vec<usize> = tp
                    .vertices
                    .iter()
                    .filter_map(|&v| rest.get(v))
                    .filter_map(|x| {
                        grid.nearest_voxel(x.map(|c| c as f64), |w| grid.is_material(w))
                    })
                    .collect();
                seeds.sort_unstable();
                seeds.dedup();
                (tp.pressure, seeds)
            });
            let c = select::contact(
                grid,
                *tool,
                |v| {
                    let x = grid.centre(v);
                    let u = sim.embedded_displacement(x).unwrap_or([0.0; 3]);
                    [0, 1, 2].map(|a| x[a] + u[a])
                },
                margin,
                self.law,
                press.as_ref().map(|(p, s)| (*p, s.as_slice())),
            );
            self.pressure[k].push(c.pressure);
            self.volume[k].push(c.volume);
            cut.extend(c.removed);
        }
        cut.sort_unstable();
        cut.dedup();
        if cut.is_empty() {
            return Ok(0);
        }
        let t0 = std::time::Instant::now();
        let left = p.grid.material_count() - cut.iter().filter(|&&v| p.grid.is_material(v)).count();
        if left == 0 {
            return Err(Error::Model(format!(
                "cut at step {step} removed all the material"
            )));
        }
        let debris = self.debris(&p.grid, &cut);
        let t1 = std::time::Instant::now();
        if debris.len() == left {
            return Err(Error::Model(format!(
                "cut at step {step} left only components under {} voxels",
                self.params.min_component_voxels
            )));
        }
        let mut all = cut.clone();
        all.extend(&debris);
        all.sort_unstable();
        self.log.apply(&mut p.grid, step, &cut, &debris);
        // The derived fields are zero at empty voxels (the distance graph
        // takes `compliance > 0` as material); E_ref stays that of the initial map.
        for &v in &all {
            p.lame.lambda[v] = 0.0;
            p.lame.mu[v] = 0.0;
            p.lame.compliance[v] = 0.0;
        }
        let maps = p.surface.maps.as_mut().ok_or_else(|| {
            scene.err_at(
                "surface.file",
                "cutting re-meshes the marching-cubes surface; remove [surface] file",
            )
        })?;
        let t2 = std::time::Instant::now();
        maps.remove_voxels(&all)?;
        p.surface.visual = maps.visual_mesh();
        let before = std::mem::replace(rest, p.surface.visual.positions.clone());
        let t3 = std::time::Instant::now();
        let rep = sim.remove_voxels(&CutInput {
            scene,
            exec,
            grid: &p.grid,
            compliance: &p.lame.compliance,
            removed: &all,
            surface_rest: rest,
            surface_rest_before: &before,
            surface_triangles: &p.surface.visual.triangles,
        })?;
        self.updates.push(rep);
        let ms = |a: std::time::Instant, b: std::time::Instant| (b - a).as_secs_f64() * 1e3;
        let t4 = std::time::Instant::now();
        self.update_ms
            .push([ms(t0, t1), ms(t1, t2), ms(t2, t3), ms(t3, t4)]);
        Ok(all.len())
    }

    /// Debris: what cutting the sorted `cut` from `grid` leaves in components
    /// too small to keep. Local when every component was big enough, and the
    /// floods stay under an eighth of the map; else the global pass.
    fn debris(&mut self, grid: &crate::voxel::VoxelGrid, cut: &[usize]) -> Vec<usize> {
        let min = self.params.min_component_voxels;
        let local = match self.components_over {
            Some(m) if m >= min => crate::cut::debris::local(grid, cut, min, grid.len() / 8),
            _ => None,
        };
        self.components_over = Some(min);
        local.unwrap_or_else(|| {
            let mut after = grid.clone();
            cut.iter().for_each(|&v| after.clear(v));
            removal::debris(&after, min)
        })
    }

    /// report.json's `cut` object, closing the bookkeeping on the final map.
    pub fn report_finish(&mut self, p: &Prepared) -> serde_json::Value {
        self.log.finish(&p.grid);
        let mut v = serde_json::to_value(&self.log).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.insert("pressure_law".into(), serde_json::json!(self.law));
            o.insert("pressure".into(), serde_json::json!(self.pressure));
            o.insert("volume".into(), serde_json::json!(self.volume));
            o.insert("updates".into(), serde_json::json!(self.updates));
            o.insert("update_ms".into(), serde_json::json!(self.update_ms));
        }
        v
    }
}
