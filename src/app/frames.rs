//! `[model] kind = "frames"`: frame placement (§4.3), shape functions (§4.2)
//! and the frame model (§5), from the scene's keys, seen through [`Simulation`].

use super::sim::{SavedState, Simulation, StepInfo};
use crate::distance::{DistanceParams, Method};
use crate::error::Result;
use crate::frames::{self, FrameModel, FrameParams, IntegrationCount};
use crate::gpu::Exec;
use crate::sampling::{self, Placement, SamplingParams};
use crate::scene::{self, Region, Scene, SolverMode};
use crate::shape::{self, PinRegion, ShapeParams, ShapeResult};
use crate::stages::Stages;
use crate::voxel::VoxelGrid;

/// Frame placement and shape functions: what `prepare` inspects and the model uses.
pub struct Shapes {
    pub placement: Placement,
    pub shape: ShapeResult,
    /// The compliance the shape functions were computed on (a cut's local
    /// update needs the removed voxels' old values).
    pub compliance: Vec<f32>,
}

impl Shapes {
    /// `distance.mhd`, `cells.mhd`, `weight_<k>.mhd`, `weight_gradient_norm.mhd` and slices.
    pub fn write(&self, dir: &std::path::Path, grid: &VoxelGrid) -> Result<()> {
        shape::write_inspection(
            dir,
            grid,
            &self.shape.distance,
            &self.shape.weights,
            &self.placement.frames,
        )
    }
    /// The same fields as [`Shapes::write`], in memory (for `maps.vti`).
    pub fn fields(&self, grid: &VoxelGrid) -> Result<Vec<(String, Vec<f32>)>> {
        shape::inspection_fields(
            grid,
            &self.shape.distance,
            &self.shape.weights,
            &self.placement.frames,
        )
    }
    /// `[{"position": [..], "fixed": bool}]` in report order.
    pub fn frames_json(&self) -> serde_json::Value {
        let p = &self.placement;
        p.frames
            .iter()
            .zip(&p.fixed)
            .zip(&p.origin)
            .map(|((x, f), o)| serde_json::json!({"position": x, "fixed": f, "origin": format!("{o:?}")}))
            .collect()
    }
}

fn distance_params(scene: &Scene) -> DistanceParams {
    let method = match scene.shape.distance {
        scene::DistanceMethod::Dijkstra => Method::Dijkstra,
        scene::DistanceMethod::FastMarching => Method::FastMarching { order: 2 },
    };
    DistanceParams {
        method,
        ..Default::default()
    }
}

/// Material voxels each frame's cell must hold, per degree of freedom of the
/// frame type: one voxel is one integration sample of six strain components,
/// and below about 1.5 voxels per DOF the frames' higher modes are no longer
/// controlled. Measured on a 13×3×3-voxel cantilever with affine frames and
/// per-voxel integration: 6 frames (19.5 voxels per cell) deflect like the
/// hexfem reference (3.4 vs 3.0 cm), 7 (16.7 per cell) are 58 % too soft and
/// 12 (9.8) twice too soft, and their static Newton no longer converges.
pub const VOXELS_PER_DOF: f64 = 1.5;

/// The frame count the scene asks for, capped so that every frame's cell holds
/// at least [`VOXELS_PER_DOF`] × its DOFs material voxels on average ("model
/// only what a scene needs"), with a warning saying so when it caps. User
/// frames are kept: the cap never goes below their number.
pub fn frame_budget(scene: &Scene, grid: &VoxelGrid) -> (usize, Option<String>) {
    let asked = scene.model.frames as usize;
    let dofs = match scene.model.frame_type {
        scene::FrameType::Rigid => 6.0,
        scene::FrameType::Affine => 12.0,
        scene::FrameType::Quadratic => 30.0,
    };
    let per_frame = VOXELS_PER_DOF * dofs;
    let cap = ((grid.material_count() as f64 / per_frame).floor() as usize)
        .max(scene.frames.len())
        .max(1);
    if asked > cap {
        (
            cap,
            Some(format!(
                "{asked} {:?} frames would leave {:.1} voxels per cell ({per_frame:.0} needed): using {cap} frames; refine the voxel size for more",
                scene.model.frame_type,
                grid.material_count() as f64 / asked as f64
            )),
        )
    } else {
        (asked, None)
    }
}

/// Places frames and computes the weights (stages "placement" and "shape").
pub fn shapes(
    scene: &Scene,
    exec: &Exec,
    grid: &VoxelGrid,
    compliance: &[f32],
    stages: &mut Stages,
) -> Result<Shapes> {
    let user: Vec<[f64; 3]> = scene.frames.iter().map(|f| f.point).collect();
    for (k, p) in user.iter().enumerate() {
        if !grid.voxel_at(*p).is_some_and(|v| grid.is_material(v)) {
            return Err(scene.err_at(
                &format!("frame[{k}].point"),
                format!("frame at {p:?} is outside the material"),
            ));
        }
    }
    let mut fixed_regions = Vec::new();
    // Fixed boxes take the voxels they meet (see `scene::region`).
    for (k, r) in scene.fixed.iter().enumerate() {
        let v: Vec<u32> = r
            .voxels_meeting(grid)
            .into_iter()
            .map(|i| i as u32)
            .collect();
        if v.is_empty() {
            return Err(scene.err_at(&format!("fixed[{k}]"), "the region holds no material"));
        }
        fixed_regions.push(v);
    }
    let (frames, cap_note) = frame_budget(scene, grid);
    let sp = SamplingParams {
        frames,
        user_frames: user.clone(),
        fixed_regions,
        rigid_ratio: scene.shape.rigid_ratio,
        rigid_labels: scene.material.rigid_labels(),
        lloyd_iterations: scene.shape.lloyd_iterations,
        distance: distance_params(scene),
        ..Default::default()
    };
    let sp = match scene.shape.placement {
        scene::Placement::Cvt => sp,
        scene::Placement::Medial => SamplingParams {
            medial_pull: SamplingParams::MEDIAL_PULL,
            ridge_ratio: SamplingParams::RIDGE_RATIO,
            ..sp
        },
    };
    let mut placement = stages.run("placement", || sampling::place(exec, grid, compliance, &sp))?;
    placement.warnings.extend(cap_note);
    for w in &placement.warnings {
        eprintln!("voxframe: warning: {w}");
    }
    let params = shape_params(scene, pins(scene, grid, &placement));
    let shape = stages.run("shape", || {
        shape::compute(exec, grid, compliance, &placement.frames, &params)
    })?;
    if shape.unreached > 0 {
        eprintln!(
            "voxframe: warning: {} material voxels are reached by no frame and stay still",
            shape.unreached
        );
    }
    Ok(Shapes {
        placement,
        shape,
        compliance: compliance.to_vec(),
    })
}

/// The scene's pins plus one per `[[fixed]]` region, with frame indices into
/// `placement`.
pub(crate) fn pins(
    scene: &Scene,
    grid: &VoxelGrid,
    placement: &Placement,
) -> Vec<(PinRegion, u32)> {
    let mut pins: Vec<(PinRegion, u32)> = scene
        .pins
        .iter()
        .map(|p| {
            let region = match &p.region {
                Region::Label(l) => PinRegion::Label(*l),
                r => PinRegion::Voxels(r.voxels(grid).into_iter().map(|i| i as u32).collect()),
            };
            (region, p.frame as u32)
        })
        .collect();
    // A `[[fixed]]` region is held as a whole, like the clamped nodes of hexfem:
    // its voxels are attached rigidly (weight 1) to the held frame placed in it.
    // Holding only that frame would let the region's other voxels move with
    // neighbouring frames, a softer clamp than the scene states. Added last, so
    // it wins over user pins that overlap a fixed region.
    for (k, r) in scene.fixed.iter().enumerate() {
        let v: Vec<u32> = r
            .voxels_meeting(grid)
            .into_iter()
            .map(|i| i as u32)
            .filter(|&i| grid.is_material(i as usize))
            .collect();
        let frame = (0..placement.frames.len())
            .find(|&f| placement.fixed[f] && v.contains(&placement.voxel[f]));
        match frame {
            Some(f) => pins.push((PinRegion::Voxels(v), f as u32)),
            None => eprintln!(
                "voxframe: warning: fixed[{k}] holds no held frame; its voxels are not pinned"
            ),
        }
    }
    pins
}

/// The scene's shape-function keys.
pub(crate) fn shape_params(scene: &Scene, pins: Vec<(PinRegion, u32)>) -> ShapeParams {
    ShapeParams {
        kind: match scene.shape.kind {
            scene::ShapeKind::Voronoi => shape::Kind::Voronoi,
            scene::ShapeKind::Harmonic => shape::Kind::Harmonic,
            scene::ShapeKind::Border => shape::Kind::Border,
        },
        subdivisions: scene.shape.subdivisions,
        max_influences: scene.shape.max_influences as usize,
        distance: distance_params(scene),
        pins,
        axial: scene.shape.placement == scene::Placement::Medial,
        ..Default::default()
    }
}

/// Maps the scene's model and solver keys onto [`FrameParams`].
pub fn params(scene: &Scene) -> FrameParams {
    let m = &scene.model;
    let s = &scene.solver;
    FrameParams {
        frame_type: match m.frame_type {
            scene::FrameType::Rigid => frames::FrameType::Rigid,
            scene::FrameType::Affine => frames::FrameType::Affine,
            scene::FrameType::Quadratic => frames::FrameType::Quadratic,
        },
        blending: match m.blending {
            scene::Blending::Linear => frames::Blending::Linear,
            scene::Blending::DualQuaternion => frames::Blending::DualQuaternion,
        },
        strain: match m.strain_or_default() {
            scene::StrainMeasure::GreenLagrange => crate::material::StrainMeasure::GreenLagrange,
            scene::StrainMeasure::Corotational => crate::material::StrainMeasure::Corotational,
        },
        law: match m.law {
            scene::MaterialLaw::Hooke | scene::MaterialLaw::Svk => crate::material::Law::Hooke,
            scene::MaterialLaw::NeoHookean => crate::material::Law::NeoHookean,
            scene::MaterialLaw::MooneyRivlin => crate::material::Law::MooneyRivlin,
        },
        integration_points: match m.integration_points {
            scene::IntegrationPoints::Count(n) => IntegrationCount::Count(n as usize),
            scene::IntegrationPoints::Voxels => IntegrationCount::Voxels,
        },
        voxel_samples: m.voxel_samples_or_default() as usize,
        volume_factor: m.volume_stiffness.unwrap_or(0.0),
        dt: s.dt,
        rayleigh_mass: s.rayleigh_mass,
        rayleigh_stiffness: s.rayleigh_stiffness,
        gravity: s.gravity,
        cg_tolerance: s.cg_tolerance,
        cg_max_iterations: s.cg_iterations as usize,
        static_tolerance: s.residual_tolerance,
        newton_iterations: s.newton_iterations as usize,
        load_steps: s.load_steps as usize,
        enhanced_strain: m.enhanced_or_default(),
        newton_steps: s.step_newton_iterations as usize,
        newton_tolerance: s.step_newton_tolerance,
        // `cg_tolerance = 0` asks for a fixed CG budget (SOFA's benchmarks):
        // then CG it is, whatever the size; otherwise the size decides.
        linear_solver: if s.cg_tolerance == 0.0 {
            frames::LinearSolver::Cg
        } else {
            frames::LinearSolver::Auto
        },
        ..Default::default()
    }
}

/// The frame model, its attached surface, and a voxel sample for the centre of mass.
pub struct FrameSim {
    pub model: FrameModel,
    pub shapes: Shapes,
    pub(crate) mesh: usize,
    /// The surface's index buffer (GPU path, see [`Simulation::surface_indices`]).
    indices: Option<wgpu::Buffer>,
    /// Number of the scene's own point loads (a drag load comes after them).
    scene_loads: usize,
}

impl FrameSim {
    pub fn build(
        scene: &Scene,
        exec: &Exec,
        grid: &VoxelGrid,
        shapes: Shapes,
        surface_rest: &[[f32; 3]],
    ) -> Result<FrameSim> {
        let p = &shapes.placement;
        let mut model = FrameModel::build(
            exec,
            grid,
            &shapes.shape.weights,
            &p.frames,
            &p.fixed,
            params(scene),
        )?;
        for (k, l) in scene.loads.iter().enumerate() {
            for (v, f) in l
                .voxel_forces(grid)
                .map_err(|e| scene.err_at(&format!("load[{k}]"), e))?
            {
                model.add_load(grid.centre(v), f)?;
            }
        }
        let mesh = model.attach_mesh(surface_rest)?;
        let scene_loads = model.loads.len();
        Ok(FrameSim {
            model,
            shapes,
            mesh,
            indices: None,
            scene_loads,
        })
    }

    /// The state one step ahead along the velocity, `q + h v` (A-form).
    fn predicted_state(&self) -> frames::FrameState {
        let mut st = self.model.state.clone();
        st.apply(&self.model.velocity, self.model.params.dt);
        st
    }

    /// The surface skinned on the host at frame state `st` (linear blending,
    /// host state current; else [`Simulation::deform`]).
    fn skin_host(&self, rest: &[[f32; 3]], st: &frames::FrameState) -> Vec<[f32; 3]> {
        let m = &self.model;
        if m.params.blending != frames::Blending::Linear || m.gpu_state_ahead() {
            return self.deform(rest);
        }
        let sw = &m.meshes[self.mesh].0;
        sw.rest
            .iter()
            .zip(&sw.influences)
            .map(|(&x, inf)| frames::mapping::position(st, x, inf).as_vec3().to_array())
            .collect()
    }

    /// Uploads the surface's triangles as an index buffer (GPU path only).
    pub fn with_indices(mut self, exec: &Exec, triangles: &[[u32; 3]]) -> FrameSim {
        if let (Exec::Gpu(g), false) = (exec, triangles.is_empty()) {
            let usage = wgpu::BufferUsages::INDEX;
            self.indices = Some(crate::gpu::buffer::with_usage(
                g,
                "surface-indices",
                triangles,
                usage,
            ));
        }
        self
    }
}

impl Simulation for FrameSim {
    fn frames(&self) -> usize {
        self.shapes.placement.frames.len()
    }
    fn integration_points(&self) -> usize {
        self.model.samples.points.len()
    }
    fn extra(&self) -> serde_json::Value {
        serde_json::json!({
            "frames": self.shapes.frames_json(),
            "lloyd_energy": self.shapes.placement.lloyd_energy,
            "placement_warnings": self.shapes.placement.warnings,
            "unreached_voxels": self.shapes.shape.unreached,
            // Voxels of straight parts that took their axis's weights.
            "axial_voxels": self.shapes.shape.axial_voxels,
            "integration_fit_residual": self.model.samples.mean_fit_residual,
        })
    }
    fn inspect(&self, dir: &std::path::Path, grid: &VoxelGrid) -> Result<()> {
        self.shapes.write(dir, grid)
    }
    fn fields(&self, grid: &VoxelGrid) -> Result<Vec<(String, Vec<f32>)>> {
        self.shapes.fields(grid)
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
                    residual: r.cg.relative_residual,
                    converged: r.cg.converged,
                    newton_iterations: r.cg.newton_iterations,
                    factorizations: r.cg.factorizations,
                }
            }
            SolverMode::Static => {
                let r = self.model.solve_static()?;
                StepInfo {
                    cg_iterations: r.cg_iterations,
                    residual: r.relative_residual,
                    converged: r.converged,
                    newton_iterations: r.newton_iterations,
                    factorizations: 0,
                }
            }
        })
    }
    fn sync(&mut self) -> Result<()> {
        if self.model.gpu_state_ahead() {
            self.model.sync()?;
        }
        Ok(())
    }
    fn displacement(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        let x = self.model.probe(p).ok()?;
        Some([0, 1, 2].map(|a| x[a] - p[a]))
    }
    fn surface_vertices(&self) -> Option<&wgpu::Buffer> {
        self.model.mesh_vertex_buffer(self.mesh)
    }
    fn surface_indices(&self) -> Option<&wgpu::Buffer> {
        self.surface_vertices().and(self.indices.as_ref())
    }
    fn set_drag_load(&mut self, drag: Option<([f64; 3], [f64; 3])>) -> Result<()> {
        self.model.truncate_loads(self.scene_loads);
        match drag {
            Some((x, f)) => self.model.add_load(x, f),
            None => Ok(()),
        }
    }
    fn set_time_step(&mut self, dt: f64) -> Result<()> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(crate::error::Error::Model(format!(
                "dt must be > 0, got {dt}"
            )));
        }
        self.model.params.dt = dt;
        Ok(())
    }
    fn deform(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.model
            .mesh_positions(self.mesh)
            .unwrap_or_else(|_| rest.to_vec())
    }
    fn deform_predicted(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.skin_host(rest, &self.predicted_state())
    }
    fn deform_now(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.skin_host(rest, &self.model.state)
    }
    fn contact_energy(&self) -> f64 {
        let a = &self.model.state.a;
        self.model.contact.iter().map(|t| t.energy_at(a)).sum()
    }
    fn contact_volumes(&self) -> Vec<f64> {
        let a = &self.model.state.a;
        self.model.contact.iter().map(|t| t.volume_at(a)).collect()
    }
    fn energy(&self) -> Result<f64> {
        // Kinetic, elastic (recomputed on the host in f64 after `sync`) and the
        // exact potential of the generalised external forces.
        Ok(
            self.model.kinetic_energy()
                + self.model.strain_energy()
                + self.model.potential_energy(),
        )
    }
    fn remove_voxels(&mut self, cut: &super::sim::CutInput) -> Result<serde_json::Value> {
        let r = self.follow_cut(cut)?;
        Ok(serde_json::to_value(r).unwrap_or_default())
    }
    fn contact_terms(
        &self,
        contacts: &[super::sim::VertexContact],
        ahead: bool,
    ) -> Result<Vec<crate::solve::ContactTerm>> {
        use crate::frames::{Blending, FrameType};
        let m = &self.model;
        if contacts.is_empty() {
            return Ok(Vec::new());
        }
        // A-form DOFs are what the linearised volume `V₀ + g·(q − q₀)` needs;
        // rigid frames' rotations are not linear in their DOFs.
        if m.params.frame_type == FrameType::Rigid || m.params.blending != Blending::Linear {
            return Err(crate::error::Error::Model(
                "collision: frames contact needs affine or quadratic frames with linear blending"
                    .into(),
            ));
        }
        // The terms are linearised at the host state (GPU: read back by `sync`).
        if m.gpu_state_ahead() {
            return Err(crate::error::Error::Model(
                "collision: the GPU state was not synced before the detection".into(),
            ));
        }
        let sw = &m.meshes[self.mesh].0;
        let at = if ahead {
            self.predicted_state().a
        } else {
            m.state.a.clone()
        };
        let n = m.ndof();
        let mut terms = Vec::with_capacity(contacts.len());
        for c in contacts {
            // g = Jᵀ dV/dx through the skinning (constant in A-form).
            let mut g = vec![0.0; n];
            for &(v, d) in &c.gradient {
                let (Some(&x), Some(inf)) = (sw.rest.get(v), sw.influences.get(v)) else {
                    continue;
                };
                let add = m.point_force(x, inf, glam::DVec3::from_array(d));
                for (a, b) in g.iter_mut().zip(&add) {
                    *a += b;
                }
            }
            let mut t = crate::solve::ContactTerm {
                stiffness: c.stiffness,
                volume: c.volume,
                gradient: g
                    .into_iter()
                    .enumerate()
                    .filter(|(_, x)| *x != 0.0)
                    .collect(),
                offset: 0.0,
            };
            t.offset = t.dot(&at);
            terms.push(t);
        }
        Ok(terms)
    }
    fn set_contact_terms(&mut self, terms: Vec<crate::solve::ContactTerm>) -> Result<()> {
        if terms.is_empty() && self.model.contact.is_empty() {
            return Ok(());
        }
        // A kept factorisation lacks the new rank-1 terms.
        self.model.kept_factor = None;
        self.model.contact = terms;
        Ok(())
    }
    fn contact_terms_set(&self) -> &[crate::solve::ContactTerm] {
        &self.model.contact
    }
    fn save_state(&self) -> Result<SavedState> {
        let m = &self.model;
        if m.gpu_state_ahead() {
            return Err(crate::error::Error::Model(
                "frames: the GPU state was not synced before saving it".into(),
            ));
        }
        Ok(SavedState(Box::new((
            m.state.clone(),
            m.velocity.clone(),
            m.rot.clone(),
        ))))
    }
    fn restore_state(&mut self, saved: &SavedState) -> Result<()> {
        type S = (frames::FrameState, Vec<f64>, Vec<glam::DQuat>);
        let m = &mut self.model;
        match saved.0.downcast_ref::<S>() {
            Some((st, v, rot)) if v.len() == m.velocity.len() && !m.gpu_state_ahead() => {
                m.state.clone_from(st);
                m.velocity.clone_from(v);
                m.rot.clone_from(rot);
                m.kept_factor = None;
                // GPU: the host state goes up, and the skinned surface follows.
                if m.gpu.is_some() {
                    m.push_state()?;
                    m.skin_attached();
                }
                Ok(())
            }
            _ => Err(crate::error::Error::Model(
                "frames: the saved state does not fit the model (cut since?)".into(),
            )),
        }
    }
    fn displacement_bound(&self) -> f64 {
        self.model.displacement_bound()
    }
}
