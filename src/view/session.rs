//! What the viewer drives, without a window: a scene's simulation with play,
//! single step, reset and time step, and the drag spring applied through the
//! model's load path ([`Simulation::set_drag_load`], the path of `[[load]]`).
//!
//! ```no_run
//! # use voxframe::{gpu::Exec, scene::Scene, view::session::Session};
//! let scene = Scene::from_file("assets/steak.toml").unwrap();
//! let mut s = Session::open(&scene, &Exec::Cpu).unwrap();
//! s.step_once().unwrap();
//! println!("{} steps, {:.2} ms/step", s.steps, s.step_ms);
//! ```

use crate::app::sim::Simulation;
use crate::app::{build_model, init};
use crate::error::Result;
use crate::gpu::Exec;
use crate::mesh::TriMesh;
use crate::scene::Scene;
use crate::view::pick::{pick, Drag};
use glam::{DVec3, Vec3};
use std::time::Instant;

/// Spring stiffness per kilogram of body (1/s²): a pull of g / 400 ≈ 2.5 cm
/// weighs as much as the body.
const SPRING_PER_KG: f64 = 400.0;

/// A simulation the viewer steps and drags.
pub struct Session {
    scene: Scene,
    exec: Exec,
    /// The rest surface (positions, labels, triangles), in the model's vertex order.
    pub rest: TriMesh,
    pub sim: Box<dyn Simulation>,
    /// Steps taken since the last reset, and the last step's wall time (ms).
    pub steps: usize,
    pub step_ms: f64,
    pub dt: f64,
    /// Drag spring stiffness (N/m).
    pub spring: f64,
    pub drag: Option<Drag>,
    /// The body's mass (kg), for the default spring.
    pub mass: f64,
    /// The voxel map the model was built on (materials for the stress picture).
    pub grid: crate::voxel::VoxelGrid,
}

impl Session {
    /// Builds the scene's model on `exec` (voxelize, surface, model).
    pub fn open(scene: &Scene, exec: &Exec) -> Result<Session> {
        let mut p = init(scene, exec)?;
        let rest = p.surface.visual.clone();
        let sim = build_model(scene, exec, &mut p, &rest.positions)?;
        let h3 = p.grid.spacing.powi(3);
        let mass = p.grid.density.iter().map(|&d| d as f64 * h3).sum::<f64>();
        Ok(Session {
            scene: scene.clone(),
            exec: exec.clone(),
            rest,
            sim,
            steps: 0,
            step_ms: 0.0,
            dt: scene.solver.dt,
            spring: SPRING_PER_KG * mass,
            drag: None,
            mass,
            grid: p.grid,
        })
    }

    /// The scene being simulated.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Rebuilds the model at rest (the time step set stays).
    pub fn reset(&mut self) -> Result<()> {
        let dt = self.dt;
        *self = Session::open(&self.scene, &self.exec)?;
        self.set_time_step(dt)
    }

    /// Changes the time step of the next steps.
    pub fn set_time_step(&mut self, dt: f64) -> Result<()> {
        if dt != self.dt {
            self.sim.set_time_step(dt)?;
        }
        self.dt = dt;
        Ok(())
    }

    /// Where the held material point is now (a small state readback on the GPU).
    fn held_now(&mut self, rest: DVec3) -> Result<DVec3> {
        self.sim.sync()?;
        let d = self.sim.displacement(rest.to_array()).unwrap_or([0.0; 3]);
        Ok(rest + DVec3::from_array(d))
    }

    /// One step, with the drag spring's force (if any) updated first.
    pub fn step_once(&mut self) -> Result<()> {
        if let Some(d) = self.drag {
            let f = d.force(self.held_now(d.rest)?, self.spring);
            self.sim
                .set_drag_load(Some((d.rest.to_array(), f.to_array())))?;
        }
        let t = Instant::now();
        self.sim.step(self.scene.solver.mode)?;
        self.step_ms = t.elapsed().as_secs_f64() * 1e3;
        self.steps += 1;
        Ok(())
    }

    /// The deformed surface on the host (a vertex readback on the GPU path:
    /// for picking, or the CPU path's upload).
    pub fn sync_positions(&mut self) -> Result<Vec<[f32; 3]>> {
        self.sim.sync()?;
        Ok(self.sim.deform(&self.rest.positions))
    }

    /// Starts a drag where the ray `o + t d` meets the deformed surface;
    /// false (nothing held) when it misses.
    /// Refused (one line) by a model that takes no runtime loads.
    pub fn start_drag(&mut self, o: Vec3, d: Vec3) -> Result<bool> {
        self.sim.set_drag_load(None)?;
        let now = self.sync_positions()?;
        let Some(hit) = pick(&now, &self.rest.triangles, o, d) else {
            return Ok(false);
        };
        let rest = hit
            .point(&self.rest.positions, &self.rest.triangles)
            .as_dvec3();
        self.drag = Some(Drag::start(rest, hit.point(&now, &self.rest.triangles), d));
        Ok(true)
    }

    /// Moves the drag target to the ray `o + t d` (no-op without a drag).
    pub fn move_drag(&mut self, o: Vec3, d: Vec3) {
        if let Some(g) = &mut self.drag {
            g.move_to(o, d);
        }
    }

    /// Lets go: the drag force is removed at the next step.
    pub fn end_drag(&mut self) -> Result<()> {
        if self.drag.take().is_some() {
            self.sim.set_drag_load(None)?;
        }
        Ok(())
    }

    /// Per-vertex von Mises stress (Pa, [`crate::view::stress`]; a state readback on the GPU path).
    pub fn sync_stress(&mut self) -> Result<Vec<f32>> {
        self.sim.sync()?;
        Ok(crate::view::stress::vertex_von_mises(
            &*self.sim,
            &self.grid,
            &self.rest.positions,
        ))
    }

    /// Per-vertex surface stretch: the mean `|l / l₀ − 1|` of each vertex's
    /// edges (a host readback of the vertices).
    pub fn sync_stretch(&mut self) -> Result<Vec<f32>> {
        let now = self.sync_positions()?;
        let r = &self.rest.positions;
        let mut sum = vec![0f32; r.len()];
        let mut n = vec![0u32; r.len()];
        for t in &self.rest.triangles {
            for k in 0..3 {
                let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
                let l0 = Vec3::from(r[a]).distance(Vec3::from(r[b])).max(1e-12);
                let s = (Vec3::from(now[a]).distance(Vec3::from(now[b])) / l0 - 1.0).abs();
                for v in [a, b] {
                    sum[v] += s;
                    n[v] += 1;
                }
            }
        }
        Ok(sum
            .iter()
            .zip(&n)
            .map(|(s, &n)| s / n.max(1) as f32)
            .collect())
    }
}
