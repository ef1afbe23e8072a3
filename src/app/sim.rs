//! The run loop's view of a physics model, so frames and hexfem share one loop.

use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::scene::{Scene, SolverMode};
use crate::voxel::VoxelGrid;

/// What a model needs to follow a cut ([`Simulation::remove_voxels`]).
pub struct CutInput<'a> {
    pub scene: &'a Scene,
    pub exec: &'a Exec,
    /// The map after the cut (removed voxels already cleared).
    pub grid: &'a VoxelGrid,
    /// Compliance `E_ref / E` (`E_ref` of the initial map), zero at removed voxels.
    pub compliance: &'a [f32],
    /// The voxels removed, sorted.
    pub removed: &'a [usize],
    /// Rest positions of the surface after the local re-mesh, to re-attach.
    pub surface_rest: &'a [[f32; 3]],
    /// The rest positions before the re-mesh: a vertex at the same index and
    /// position may keep its attachment where the model did not change.
    pub surface_rest_before: &'a [[f32; 3]],
    /// Its triangles (hexfem rebuilds its GPU index buffer from them).
    pub surface_triangles: &'a [[u32; 3]],
}

/// One pair's penalty at the surface vertices the model was built with (see
/// [`crate::collide::penalty`]), frozen for a step: the model maps `dV/dx`
/// to its unknowns (`g = Jᵀ dV/dx`) and linearises `V` at its state.
#[derive(Clone, Debug, Default)]
pub struct VertexContact {
    /// `K` (N/m⁵).
    pub stiffness: f64,
    /// `V₀` (m³).
    pub volume: f64,
    /// `(surface vertex, dV/dx)` (m²); obstacles' vertices are left out.
    pub gradient: Vec<(usize, [f64; 3])>,
}

/// A model's dynamic state (host copy, after [`Simulation::sync`]), saved
/// before a step so the run loop can redo it with other contact terms
/// ([`Simulation::save_state`]); opaque, each model keeps what it needs.
pub struct SavedState(pub Box<dyn std::any::Any>);

/// What one step (dynamic) or one solve (static) did.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct StepInfo {
    pub cg_iterations: usize,
    pub residual: f64,
    pub converged: bool,
    pub newton_iterations: usize,
    /// Dense factorisations (frames' direct solve; 0 for CG).
    pub factorizations: usize,
}

/// How a render pipeline reads [`Simulation::surface_vertices`]: one
/// `vec4<f32>` per vertex (stride 16), xyz at `@location(0)` as `vec3<f32>`.
pub const SURFACE_VERTEX_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 16,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &[wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x3,
        offset: 0,
        shader_location: 0,
    }],
};

/// A model the run loop can drive.
pub trait Simulation {
    fn frames(&self) -> usize;
    fn integration_points(&self) -> usize;
    /// Model-specific facts for report.json.
    fn extra(&self) -> serde_json::Value;
    /// One implicit Euler step, or (static) a solve to equilibrium. On the GPU
    /// path the step records and submits its own command buffers on the
    /// queue voxframe was given ([`crate::gpu::Gpu::from_device`]: the
    /// application's), so work the application submits afterwards sees the
    /// new state in queue order. It cannot record into the application's
    /// encoder: the CG solve reads a few residual scalars back every
    /// `check_every` iterations to decide when to stop ([`Self::encode_step`]
    /// records into it, with a fixed CG budget).
    fn step(&mut self, mode: SolverMode) -> Result<StepInfo>;
    /// Records one dynamic step into the application's command encoder
    /// instead of submitting it (no submission, no readback): the step runs
    /// when the application submits, in its command order. GPU path only,
    /// with a fixed CG budget (`[solver] cg_tolerance = 0`), no collision, and
    /// for hexfem one linearisation per step (`step_newton_iterations = 1`);
    /// anything else is a one-line error (use [`Self::step`]). Read results
    /// with [`Self::sync`] after the submission.
    fn encode_step(&mut self, _enc: &mut wgpu::CommandEncoder) -> Result<()> {
        Err(Error::Model(
            "this model cannot record its steps into an encoder".into(),
        ))
    }
    /// Brings GPU-resident state to the host (no-op on the CPU path).
    fn sync(&mut self) -> Result<()>;
    /// Displacement of a material point given at rest (after `sync`).
    fn displacement(&self, p: [f64; 3]) -> Option<[f64; 3]>;
    /// Deformed positions of surface vertices given at rest (after `sync`).
    fn deform(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]>;
    /// On the GPU path, the buffer the deformed surface (the mesh given to
    /// the model at build, same vertex order) lives in: `n × vec4<f32>`, xyz
    /// then an unused w, stride 16, with `VERTEX` usage, so a render pass
    /// draws it with no copy. `None` on the CPU path, or where the model
    /// deforms the surface on the host (use [`Self::deform`]).
    fn surface_vertices(&self) -> Option<&wgpu::Buffer> {
        None
    }
    /// With [`Self::surface_vertices`], the surface's triangles as an index
    /// buffer: `3 × triangles` `u32` (`wgpu::IndexFormat::Uint32`), in the
    /// mesh's triangle order, with `INDEX` usage; draw with
    /// `draw_indexed(0..3 * triangles, 0, 0..1)`. `None` where the vertices are not
    /// on the GPU.
    fn surface_indices(&self) -> Option<&wgpu::Buffer> {
        None
    }
    /// Sets (or, with `None`, removes) one extra world force `(rest point,
    /// force N)` on top of the scene's `[[load]]`s, through the same path (the
    /// viewer's drag spring). Takes effect at the next step.
    fn set_drag_load(&mut self, _drag: Option<([f64; 3], [f64; 3])>) -> Result<()> {
        Err(crate::error::Error::Model(
            "drag: this model takes no runtime loads (frames and hexfem models do)".into(),
        ))
    }
    /// Changes the time step of the following dynamic steps.
    fn set_time_step(&mut self, _dt: f64) -> Result<()> {
        Err(crate::error::Error::Model(
            "this model's time step is fixed at build (edit [solver] dt)".into(),
        ))
    }
    /// Writes the model's own fields for inspection (frames: distance, cells, weights).
    fn inspect(&self, _dir: &std::path::Path, _grid: &crate::voxel::VoxelGrid) -> Result<()> {
        Ok(())
    }
    /// The model's own per-voxel fields, for `maps.vti` (frames: as [`Self::inspect`]).
    fn fields(&self, _grid: &crate::voxel::VoxelGrid) -> Result<Vec<(String, Vec<f32>)>> {
        Ok(Vec::new())
    }
    /// The hexahedral model, for `mesh_<step>.vtu` (hexfem only).
    fn hex_model(&self) -> Option<&crate::fem::model::HexModel> {
        None
    }
    /// Total energy: kinetic + elastic + potential of gravity and loads, of the
    /// host state (after `sync`). A query: it changes nothing (`&self`).
    fn energy(&self) -> Result<f64>;
    /// Follows a cut: drops the removed voxels from the model, carries the
    /// state over and re-attaches the surface. Returns what changed, for the report.
    fn remove_voxels(&mut self, _cut: &CutInput) -> Result<serde_json::Value> {
        Err(Error::Model("this model cannot be cut".into()))
    }
    /// Surface vertices given at rest at the state one step ahead along the
    /// current velocity, `u + h v`: where the contact of the next step is
    /// detected (and linearised, by [`Self::set_contact`]).
    fn deform_predicted(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.deform(rest)
    }
    /// Penalty energy `Σ ½ K V(u)²` of the contacts set, at the host state.
    fn contact_energy(&self) -> f64 {
        0.0
    }
    /// `V(u)` of each contact of the last [`Self::set_contact`], in its order,
    /// at the host state (m³): what the response presses with, so the
    /// cutting reads its pressure `K V` (empty without contacts).
    fn contact_volumes(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Sets the penalty contacts of the following dynamic steps (replacing
    /// the last ones; empty: no contact), detected at
    /// [`Self::deform_predicted`] and linearised there.
    fn set_contact(&mut self, contacts: &[VertexContact]) -> Result<()> {
        let terms = self.contact_terms(contacts, true)?;
        self.set_contact_terms(terms)
    }
    /// Surface vertices given at rest at the host state, computed on the
    /// host as [`Self::deform_predicted`] is (the detection at a step's end).
    fn deform_now(&self, rest: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.deform(rest)
    }
    /// The penalties mapped to the model's unknowns (`g = Jᵀ dV/dx`) and
    /// linearised where they were detected: at `u + h v` (`ahead`) or at the
    /// host state. A query.
    fn contact_terms(
        &self,
        contacts: &[VertexContact],
        _ahead: bool,
    ) -> Result<Vec<crate::solve::ContactTerm>> {
        if contacts.is_empty() {
            return Ok(Vec::new());
        }
        Err(Error::Model("this model has no contact response".into()))
    }
    /// Sets the contact terms of the following dynamic steps.
    fn set_contact_terms(&mut self, terms: Vec<crate::solve::ContactTerm>) -> Result<()> {
        if terms.is_empty() {
            return Ok(());
        }
        Err(Error::Model("this model has no contact response".into()))
    }
    /// The contact terms set for the next step.
    fn contact_terms_set(&self) -> &[crate::solve::ContactTerm] {
        &[]
    }
    /// The dynamic state at the host (after [`Self::sync`]), to redo a step from.
    fn save_state(&self) -> Result<SavedState> {
        Err(Error::Model("this model cannot save its state".into()))
    }
    /// Puts back a state from [`Self::save_state`] (host and GPU alike).
    fn restore_state(&mut self, _saved: &SavedState) -> Result<()> {
        Err(Error::Model("this model cannot restore a state".into()))
    }
    /// The displacement at `p` of the field the surface and the collision
    /// move by (hexfem: the trilinear corner field, without the condensed
    /// modes' recovery that [`Self::displacement`] adds): what the cutting
    /// stage reads at every voxel centre near a tool, each step. A query.
    fn embedded_displacement(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        self.displacement(p)
    }
    /// An upper bound of the displacement of any material point (m), which
    /// bounds where the deformed body can meet a tool.
    fn displacement_bound(&self) -> f64;
}
