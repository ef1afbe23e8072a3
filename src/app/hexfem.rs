//! `[model] kind = "hexfem"`: scene keys -> [`HexParams`], and the model seen
//! through [`Simulation`] by the run loop.

use super::sim::{SavedState, Simulation, StepInfo};
use crate::error::Result;
use crate::fem::{HexModel, HexParams, Law, Region};
use crate::gpu::Exec;
use crate::scene::{MaterialLaw, Scene, SolverMode, StrainMeasure};
use crate::solve::{CgParams, EulerParams, StaticParams};
use crate::voxel::VoxelGrid;

/// What [`Simulation::save_state`] keeps of a hexfem model: the state and
/// the CPU step's linearisation caches.
struct HexState {
    u: Vec<f64>,
    v: Vec<f64>,
    rot: Vec<crate::fem::hex::M3>,
    lin_u: Vec<f64>,
}

/// Hexahedral FEM model plus the surface vertices' attachments.
pub struct HexSim {
    pub model: HexModel,
    attach: Vec<crate::fem::gpu_surface::Attachment>,
    /// The surface's index buffer (GPU path, see [`Simulation::surface_indices`]).
    indices: Option<wgpu::Buffer>,
    warnings: Vec<String>,
    /// The last static solve's diagnostics (report.json `model.static`).
    statics: Option<crate::fem::HexStaticReport>,
    /// The viewer's drag `(rest point, force)` and the node forces it added
    /// (taken off again before the next one).
    drag: Option<([f64; 3], [f64; 3])>,
    drag_nodes: Vec<(usize, [f64; 3])>,
}

/// Largest stiffness contrast at which the GPU's f32 dynamic step was measured
/// to keep the energy criterion (`tests/stability.rs`: 1e3 passes, 1e6 rises
/// transiently, 1e9 blows up).
pub const GPU_CONTRAST: f64 = 1e3;

/// Maps the scene's model, solver, fixed and load keys onto hexfem parameters.
pub fn params(scene: &Scene, grid: &VoxelGrid) -> Result<HexParams> {
    let m = &scene.model;
    let law = match (m.strain_or_default(), m.law) {
        (StrainMeasure::Corotational, MaterialLaw::Hooke | MaterialLaw::Svk) => Law::Corotational,
        (StrainMeasure::GreenLagrange, MaterialLaw::Svk | MaterialLaw::Hooke) => {
            Law::StVenantKirchhoff
        }
        (StrainMeasure::GreenLagrange, MaterialLaw::NeoHookean) => Law::NeoHookean,
        (_, other) => {
            return Err(scene.err_at(
                "model.law",
                format!(
                    "hexfem supports hooke/svk (corotational or Green-Lagrange) and neo_hookean (Green-Lagrange), not {other:?}"
                ),
            ))
        }
    };
    if law != Law::Corotational && m.levels > 0 {
        return Err(scene.err_at(
            "model.strain",
            "hexfem coarse levels are corotational; use strain = \"corotational\" with levels > 0",
        ));
    }
    let s = &scene.solver;
    let cg = CgParams {
        max_iterations: s.cg_iterations as usize,
        tolerance: s.cg_tolerance,
        ..Default::default()
    };
    // Boxes select lattice nodes (SOFA's BoxROI): see `scene::region`.
    let mut fixed = Vec::new();
    for (k, r) in scene.fixed.iter().enumerate() {
        let n: Vec<[usize; 3]> = r.nodes(grid).into_iter().map(|n| n.0).collect();
        if n.is_empty() {
            return Err(scene.err_at(&format!("fixed[{k}]"), "the region holds no material node"));
        }
        fixed.push(Region::Nodes(n));
    }
    let mut node_forces = Vec::new();
    for (k, l) in scene.loads.iter().enumerate() {
        node_forces.extend(
            l.node_forces(grid)
                .map_err(|e| scene.err_at(&format!("load[{k}]"), e))?,
        );
    }
    Ok(HexParams {
        levels: m.levels,
        law,
        gravity: s.gravity,
        fixed,
        loads: Vec::new(),
        voxel_forces: Vec::new(),
        node_forces,
        direct_max_dofs: HexParams::default().direct_max_dofs,
        coarse: m.coarse,
        euler: EulerParams {
            dt: s.dt,
            rayleigh_mass: s.rayleigh_mass,
            rayleigh_stiffness: s.rayleigh_stiffness,
            // A dynamic step that stops at its CG budget is reported (run loop
            // warning), never a failed run.
            cg: CgParams {
                require_convergence: false,
                ..cg.clone()
            },
            newton_iterations: s.step_newton_iterations as usize,
            newton_tolerance: s.step_newton_tolerance,
        },
        statics: StaticParams {
            load_steps: s.load_steps as usize,
            max_newton: s.newton_iterations as usize,
            tolerance: s.residual_tolerance,
            // Inexact Newton: an inner CG that stops early is fine, the outer
            // force residual decides convergence.
            cg: CgParams {
                tolerance: s.cg_tolerance.min(1e-6),
                require_convergence: false,
                ..cg
            },
        },
    })
}

impl HexSim {
    pub fn build(
        scene: &Scene,
        exec: &Exec,
        grid: &VoxelGrid,
        surface_rest: &[[f32; 3]],
    ) -> Result<HexSim> {
        let model = HexModel::build(exec, grid, &params(scene, grid)?)?;
        let mut model = model;
        let attach: Vec<_> = surface_rest
            .iter()
            .map(|p| model.locate_near(p.map(|x| x as f64)))
            .collect();
        model.attach_gpu_surface(surface_rest, &attach)?;
        let mut warnings = Vec::new();
        let c = model.stiffness_contrast();
        if matches!(exec, Exec::Gpu(_))
            && scene.solver.mode == SolverMode::Dynamic
            && c > GPU_CONTRAST
        {
            warnings.push(format!(
                "hexfem on the GPU (f32) at stiffness contrast {c:.1e}: dynamic steps may gain energy above ~{GPU_CONTRAST:.0e}; the CPU path (f64) holds to 1e9 (--backend cpu)"
            ));
        }
        for w in &warnings {
            eprintln!("voxframe: warning: {w}");
        }
        Ok(HexSim {
            model,
            attach,
            indices: None,
            warnings,
            statics: None,
            drag: None,
            drag_nodes: Vec::new(),
        })
    }

    /// GPU path: the surface's triangles as an index buffer, for
    /// [`Simulation::surface_indices`] (none given: no index buffer).
    pub fn with_indices(mut self, exec: &Exec, triangles: &[[u32; 3]]) -> HexSim {
        self.set_indices(exec, triangles);
        self
    }

    fn set_indices(&mut self, exec: &Exec, triangles: &[[u32; 3]]) {
        self.indices = match (exec, triangles.is_empty()) {
            (Exec::Gpu(g), false) => Some(crate::gpu::buffer::with_usage(
                g,
                "surface-indices",
                triangles,
                wgpu::BufferUsages::INDEX,
            )),
            _ => None,
        };
    }
}

impl HexSim {
    /// `u + h v`: the state one step ahead along the velocity.
    fn predicted(&self) -> Vec<f64> {
        let h = self.model.params.euler.dt;
        self.model
            .u
            .iter()
            .zip(&self.model.v)
            .map(|(u, v)| u + h * v)
            .collect()
    }

    /// Surface vertices given at rest, displaced by the nodal field `u`.
    fn deform_at(&self, rest: &[[f32; 3]], u: &[f64]) -> Vec<[f32; 3]> {
        crate::fem::gpu_surface::deform(self.model.topology(), rest, &self.attach, u)
    }
}

impl Simulation for HexSim {
    fn frames(&self) -> usize {
        0
    }
    fn integration_points(&self) -> usize {
        // Gauss points of the simulated level's elements.
        8 * self.model.element_count()
    }
    fn extra(&self) -> serde_json::Value {
        serde_json::json!({
            "levels": self.model.levels.len() - 1,
            "elements": self.model.element_count(),
            "nodes": self.model.node_count(),
            "stiffness_contrast": self.model.stiffness_contrast(),
            "warnings": self.warnings,
            "static": self.statics,
        })
    }
    fn encode_step(&mut self, enc: &mut wgpu::CommandEncoder) -> Result<()> {
        self.model.encode_step(enc)
    }
    fn step(&mut self, mode: SolverMode) -> Result<StepInfo> {
        Ok(match mode {
            SolverMode::Dynamic => {
                let r = self.model.step()?;
                StepInfo {
                    cg_iterations: r.cg.iterations,
                    residual: r.cg.residual,
                    converged: r.cg.converged,
                    newton_iterations: r.newton_iterations,
                    factorizations: 0,
                }
            }
            SolverMode::Static => {
                let r = self.model.solve_static()?;
                self.statics = Some(r.clone());
                StepInfo {
                    cg_iterations: r.cg_iterations,
                    residual: r.residual,
                    converged: true,
                    newton_iterations: r.newton_iterations,
                    factorizations: 0,
                }
            }
        })
    }
    fn sync(&mut self) -> Result<()> {
        self.model.sync()
    }
    /// The trilinear corner field of the simulated level, also on coarse
    /// levels (the condensed-mode recovery of probes is not applied).
    fn surface_vertices(&self) -> Option<&wgpu::Buffer> {
        self.model.gpu_surface()
    }
    fn surface_indices(&self) -> Option<&wgpu::Buffer> {
        self.surface_vertices().and(self.indices.as_ref())
    }
    fn hex_model(&self) -> Option<&crate::fem::model::HexModel> {
        Some(&self.model)
    }
    fn displacement(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        self.model.probe_near(p)
    }
    fn embedded_displacement(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        // The recovery solves the coarse cell's modes per call: 13 s a step
        // over the 96k-voxel bench block's candidates.
        self.model.corner_displacement(p)
    }
    fn deform(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.deform_at(rest, &self.model.u)
    }
    fn deform_predicted(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.deform_at(rest, &self.predicted())
    }
    fn contact_energy(&self) -> f64 {
        self.model
            .contact
            .iter()
            .map(|t| t.energy_at(&self.model.u))
            .sum()
    }
    fn contact_volumes(&self) -> Vec<f64> {
        let u = &self.model.u;
        self.model.contact.iter().map(|t| t.volume_at(u)).collect()
    }
    fn set_drag_load(&mut self, drag: Option<([f64; 3], [f64; 3])>) -> Result<()> {
        // Validate the new point before the old force is taken off, so a
        // refused drag leaves the loads as they were.
        let add = match drag {
            Some((x, f)) => self.model.node_forces_at(x, f)?,
            None => Vec::new(),
        };
        let undo: Vec<_> = self
            .drag_nodes
            .iter()
            .map(|&(n, f)| (n, f.map(|c| -c)))
            .collect();
        self.model.add_node_forces(&undo)?;
        self.model.add_node_forces(&add)?;
        self.drag_nodes = add;
        self.drag = drag;
        Ok(())
    }
    fn energy(&self) -> Result<f64> {
        // A query on the host state (after `sync`), exact for both laws; it
        // never touches the GPU state (it once wrote (u, 0) there, so every GPU
        // dynamic run restarted from rest after each step).
        Ok(self.model.energy())
    }
    fn remove_voxels(&mut self, cut: &super::sim::CutInput) -> Result<serde_json::Value> {
        let rep = self.model.remove_voxels(cut.removed)?;
        // New cut faces' vertices, and those whose element changed, are
        // located again; the others keep theirs under the element's new index.
        let old = std::mem::take(&mut self.attach);
        self.attach = cut
            .surface_rest
            .iter()
            .enumerate()
            .map(|(v, p)| {
                let kept = cut.surface_rest_before.get(v) == Some(p);
                crate::fem::cutting::kept_attachment(kept, old.get(v), &rep.element_map)
                    .unwrap_or_else(|| self.model.locate_near(p.map(|x| x as f64)))
            })
            .collect();
        // The cut rebuilt the model's GPU state: bind the surface to it again.
        self.model
            .attach_gpu_surface(cut.surface_rest, &self.attach)?;
        self.set_indices(cut.exec, cut.surface_triangles);
        // The cut renumbered the nodes and rebuilt f_ext without the drag.
        self.drag_nodes.clear();
        let drag = self.drag.take();
        self.set_drag_load(drag)?;
        Ok(serde_json::to_value(rep).unwrap_or_default())
    }
    #[allow(clippy::needless_range_loop)]
    fn contact_terms(
        &self,
        contacts: &[super::sim::VertexContact],
        ahead: bool,
    ) -> Result<Vec<crate::solve::ContactTerm>> {
        // g = Jᵀ dV/dx through the trilinear embedding of each vertex.
        let top = self.model.topology();
        let at = if ahead {
            self.predicted()
        } else {
            self.model.u.clone()
        };
        Ok(contacts
            .iter()
            .map(|c| {
                let mut g: std::collections::BTreeMap<usize, f64> = Default::default();
                for &(v, d) in &c.gradient {
                    let Some(Some((e, w))) = self.attach.get(v) else {
                        continue;
                    };
                    for k in 0..8 {
                        let n = top.elements[*e].nodes[k] as usize;
                        for a in 0..3 {
                            *g.entry(3 * n + a).or_default() += w[k] * d[a];
                        }
                    }
                }
                let mut t = crate::solve::ContactTerm {
                    stiffness: c.stiffness,
                    volume: c.volume,
                    gradient: g.into_iter().filter(|(_, x)| *x != 0.0).collect(),
                    offset: 0.0,
                };
                t.offset = t.dot(&at);
                t
            })
            .collect())
    }
    fn set_contact_terms(&mut self, terms: Vec<crate::solve::ContactTerm>) -> Result<()> {
        self.model.contact = terms;
        Ok(())
    }
    fn contact_terms_set(&self) -> &[crate::solve::ContactTerm] {
        &self.model.contact
    }
    fn save_state(&self) -> Result<SavedState> {
        let m = &self.model;
        Ok(SavedState(Box::new(HexState {
            u: m.u.clone(),
            v: m.v.clone(),
            rot: m.rot.clone(),
            lin_u: m.lin_u.clone(),
        })))
    }
    fn restore_state(&mut self, saved: &SavedState) -> Result<()> {
        let m = &mut self.model;
        match saved.0.downcast_ref::<HexState>() {
            Some(s) if s.u.len() == m.u.len() => {
                m.u.clone_from(&s.u);
                m.v.clone_from(&s.v);
                m.rot.clone_from(&s.rot);
                m.lin_u.clone_from(&s.lin_u);
                if let Some(g) = &m.gpu {
                    g.write_state(&m.u, &m.v);
                }
                Ok(())
            }
            _ => Err(crate::error::Error::Model(
                "hexfem: the saved state does not fit the model (cut since?)".into(),
            )),
        }
    }
    fn displacement_bound(&self) -> f64 {
        // Trilinear interpolation is a convex combination of nodal values.
        self.model
            .u
            .chunks_exact(3)
            .map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
#[path = "hexfem_attach_test.rs"]
mod attach_test;
