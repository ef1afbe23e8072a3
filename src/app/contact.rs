//! The run loop's collision stage (`[collision] enabled`): the bodies (one
//! per connected component of the material, each with its part of the
//! surface), the `[[obstacle]]`s and `[[tool]]`s, and once per step the detection
//! ([`crate::collide::broad::detect`]) at the step's start configuration whose
//! penalties the model's next step carries ([`Simulation::set_contact`]).
//! Per-step volume, pairs and timing go to report.json's `collision` object.

use super::sim::{SavedState, Simulation, StepInfo, VertexContact};
use crate::collide::ldi::LdiParams;
use crate::collide::penalty::Penalty;
use crate::collide::{broad, Obstacle};
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use crate::scene::Scene;
use crate::voxel::VoxelGrid;

/// One body: a connected component of the material and its surface.
#[derive(Clone, Debug)]
pub struct Body {
    /// The model surface's vertices this body's mesh uses (its local order).
    pub vertices: Vec<usize>,
    /// The body's surface, local indices (positions set per detection).
    pub mesh: TriMesh,
    /// Largest Young's modulus of its voxels (Pa): the default stiffness's
    /// modulus where a vertex has no material voxel beside it.
    pub young: f64,
    /// Per local vertex, the mean Young's modulus of the material voxels
    /// beside it (Pa, 0 where none): the default stiffness takes the
    /// material a contact presses, not the body's stiffest (a bone inside
    /// flesh would make a blade on the flesh 10⁶ times too stiff).
    pub vertex_young: Vec<f64>,
}

impl Body {
    /// The modulus a contact presses: the mean of [`Self::vertex_young`]
    /// weighted by `|dV/dx|` at each vertex (`gradient`, local order), else
    /// [`Self::young`].
    pub fn contact_young(&self, gradient: &[[f64; 3]]) -> f64 {
        let (mut w, mut e) = (0.0, 0.0);
        for (g, &y) in gradient.iter().zip(&self.vertex_young) {
            let a = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            if y > 0.0 && a > 0.0 {
                w += a;
                e += a * y;
            }
        }
        if w > 0.0 {
            e / w
        } else {
            self.young
        }
    }
}

/// Splits `surface` into bodies: triangles joined by shared vertices form
/// shells, and shells whose material lies in the same connected component
/// of the map (`cut::removal::components`, 26-neighbourhood) form one body (a
/// hollow component keeps its cavity's shell). A shell next to no material
/// voxel (a `[surface] file` off the map) is a body of its own.
pub fn bodies(grid: &VoxelGrid, surface: &TriMesh) -> Vec<Body> {
    let n = surface.positions.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for t in &surface.triangles {
        let a = root(&mut parent, t[0] as usize);
        for &v in &t[1..] {
            let b = root(&mut parent, v as usize);
            parent[b] = a;
        }
    }
    let (comp, _) = crate::cut::removal::components(grid);
    let h = grid.spacing;
    // The material voxels around a vertex (marching-cubes vertices lie on
    // the faces between material and empty voxels), at most 8.
    let around = |p: [f32; 3]| -> Vec<usize> {
        let mut out = Vec::new();
        for dx in [-0.25, 0.25] {
            for dy in [-0.25, 0.25] {
                for dz in [-0.25, 0.25] {
                    let q = [
                        p[0] as f64 + dx * h,
                        p[1] as f64 + dy * h,
                        p[2] as f64 + dz * h,
                    ];
                    if let Some(v) = grid.voxel_at(q) {
                        if comp[v] != u32::MAX && !out.contains(&v) {
                            out.push(v);
                        }
                    }
                }
            }
        }
        out
    };
    let vertex_young = |p: [f32; 3]| -> f64 {
        let a = around(p);
        if a.is_empty() {
            0.0
        } else {
            a.iter().map(|&v| grid.young[v] as f64).sum::<f64>() / a.len() as f64
        }
    };
    // Material component next to a vertex.
    let near = |p: [f32; 3]| around(p).first().map(|&v| comp[v]);
    // Body key of each shell: its material component, else the shell itself.
    let mut key_of_root: std::collections::HashMap<usize, (u8, usize)> = Default::default();
    let mut keys: Vec<(u8, usize)> = Vec::new();
    let mut tri_body = Vec::with_capacity(surface.triangles.len());
    for t in &surface.triangles {
        let r = root(&mut parent, t[0] as usize);
        let k = *key_of_root.entry(r).or_insert_with(|| {
            t.iter()
                .find_map(|&v| near(surface.positions[v as usize]))
                .map(|c| (0, c as usize))
                .unwrap_or((1, r))
        });
        let b = match keys.iter().position(|x| *x == k) {
            Some(b) => b,
            None => {
                keys.push(k);
                keys.len() - 1
            }
        };
        tri_body.push(b);
    }
    let emax = grid.young.iter().map(|&y| y as f64).fold(0.0, f64::max);
    let mut comp_young: Vec<f64> = Vec::new();
    for (v, &c) in comp.iter().enumerate() {
        if c != u32::MAX {
            let c = c as usize;
            if comp_young.len() <= c {
                comp_young.resize(c + 1, 0.0);
            }
            comp_young[c] = comp_young[c].max(grid.young[v] as f64);
        }
    }
    let young: Vec<f64> = keys
        .iter()
        .map(|&(kind, c)| match (kind, comp_young.get(c)) {
            (0, Some(&e)) if e > 0.0 => e,
            _ => emax,
        })
        .collect();
    let mut out: Vec<Body> = young
        .into_iter()
        .map(|young| Body {
            vertices: Vec::new(),
            mesh: TriMesh::default(),
            young,
            vertex_young: Vec::new(),
        })
        .collect();
    let mut local = vec![(usize::MAX, 0u32); n];
    for (t, &b) in surface.triangles.iter().zip(&tri_body) {
        let body = &mut out[b];
        let tri = t.map(|v| {
            let v = v as usize;
            if local[v].0 != b {
                local[v] = (b, body.vertices.len() as u32);
                body.vertices.push(v);
                body.mesh.positions.push(surface.positions[v]);
                body.vertex_young.push(vertex_young(surface.positions[v]));
            }
            local[v].1
        });
        body.mesh.triangles.push(tri);
    }
    out
}

/// Per-run collision state.
pub struct ContactStage {
    pub bodies: Vec<Body>,
    pub obstacles: Vec<Obstacle>,
    pub params: LdiParams,
    /// `[collision] stiffness`, else per pair [`crate::scene::default_stiffness`].
    pub stiffness: Option<f64>,
    pub voxel: f64,
    /// Per detection (one before the first step, one after each): summed
    /// volume (m³), pairs in contact (`V > 0`), milliseconds.
    pub volume: Vec<f64>,
    pub pairs: Vec<usize>,
    pub ms: Vec<f64>,
    /// Penalty energy `Σ ½ K V²` of the last detection (J).
    pub energy: f64,
    /// Fragments dropped with their pixels, over the run.
    pub overflow: u64,
    /// `obstacles[first_tool..]` are the scene's `[[tool]]`s, in order.
    pub first_tool: usize,
    /// Per contact handed to the model, in order: what it presses.
    pub terms: Vec<TermSource>,
    /// `[collision] rounds`: redos of a step allowed by [`Self::settle`].
    pub rounds: usize,
    /// The (body or obstacle) pair of each term set on the model, in order.
    set_pairs: Vec<(usize, usize)>,
    /// Per step, the times [`Self::settle`] redid it.
    pub redone: Vec<usize>,
    /// Per step, the milliseconds of its end-state detections.
    pub settle_ms: Vec<f64>,
}

/// Where one contact handed to the model comes from.
#[derive(Clone, Debug, Default)]
pub struct TermSource {
    /// The obstacle it presses (`None`: two bodies).
    pub obstacle: Option<usize>,
    /// `K` (N/m⁵).
    pub stiffness: f64,
    /// The bodies' surface vertices in it.
    pub vertices: Vec<usize>,
}

/// A tool's contact through the response at the model's current state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ToolPress {
    /// The largest `K V(u)` over its contacts (Pa; 0 out of contact).
    pub pressure: f64,
    /// The surface vertices it presses (those of its contacts with `V(u) > 0`).
    pub vertices: Vec<usize>,
}

/// What one detection found, per pair in contact (in order).
#[derive(Default)]
struct Found {
    pairs: Vec<(usize, usize)>,
    contacts: Vec<VertexContact>,
    sources: Vec<TermSource>,
    volume: f64,
    overflow: u64,
    energy: f64,
}

/// How far (relative) a step's linearised volume of a pair may sit from the
/// volume found at its end state before [`ContactStage::settle`] redoes it.
pub const SETTLE_TOL: f64 = 0.25;

impl ContactStage {
    /// `None` unless `[collision] enabled`.
    pub fn new(scene: &Scene, grid: &VoxelGrid, surface: &TriMesh) -> Result<Option<Self>> {
        if !scene.collision.enabled {
            return Ok(None);
        }
        let obstacles = scene
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                o.build(|f| scene.resolve(f))
                    .map_err(|e| scene.err_at(&format!("obstacle[{i}]"), e))
            })
            .collect::<Result<Vec<_>>>()?;
        // `[[tool]]`s are kinematic obstacles too: they push through the
        // contact response (blades then cut after the step, `app::cut`).
        let mut obstacles = obstacles;
        let first_tool = obstacles.len();
        obstacles.extend(
            crate::cut::tool::Tool::from_scene(scene)?
                .into_iter()
                .map(|t| t.obstacle),
        );
        Ok(Some(ContactStage {
            bodies: bodies(grid, surface),
            obstacles,
            params: scene.collision.ldi(),
            stiffness: scene.collision.stiffness,
            voxel: grid.spacing,
            volume: Vec::new(),
            pairs: Vec::new(),
            ms: Vec::new(),
            energy: 0.0,
            overflow: 0,
            first_tool,
            terms: Vec::new(),
            rounds: scene.collision.rounds as usize,
            set_pairs: Vec::new(),
            redone: Vec::new(),
            settle_ms: Vec::new(),
        }))
    }

    /// Re-splits the bodies after a cut changed the map and the surface.
    pub fn rebuild(&mut self, grid: &VoxelGrid, surface: &TriMesh) {
        self.bodies = bodies(grid, surface);
    }

    /// Finds the pairs in contact (`V > 0`) of the model surface placed at
    /// `x`, the obstacles at time `t`: their penalties at the surface
    /// vertices, the summed volume and the fragments dropped.
    fn find(&mut self, x: &[[f32; 3]], t: f64) -> Result<Found> {
        for b in &mut self.bodies {
            for (p, &v) in b.mesh.positions.iter_mut().zip(&b.vertices) {
                *p = *x.get(v).ok_or_else(|| {
                    Error::Model("collision: the surface changed under the bodies".into())
                })?;
            }
        }
        let placed: Vec<TriMesh> = self.obstacles.iter().map(|o| o.surface_at(t)).collect();
        let bodies = &self.bodies;
        let nb = bodies.len();
        let meshes: Vec<&TriMesh> = bodies
            .iter()
            .map(|b| &b.mesh)
            .chain(placed.iter())
            .collect();
        let found = broad::detect(None, &meshes, &self.params, |i, j| i >= nb && j >= nb)?;
        let mut out = Found {
            volume: found.volume,
            overflow: found.overflow,
            ..Default::default()
        };
        for (i, j, c) in &found.pairs {
            if c.volume.is_nan() || c.volume <= 0.0 {
                continue;
            }
            let young = [*i, *j]
                .iter()
                .enumerate()
                .filter(|&(_, &k)| k < nb)
                .map(|(side, &k)| bodies[k].contact_young(&c.gradient[side]))
                .fold(0.0, f64::max);
            let pen = Penalty::new(c, self.stiffness, young, self.voxel);
            out.energy += pen.energy();
            let mut gradient = Vec::new();
            for (side, &k) in [*i, *j].iter().enumerate() {
                if k < nb {
                    let b = &bodies[k];
                    gradient.extend(
                        b.vertices
                            .iter()
                            .copied()
                            .zip(pen.gradient[side].iter().copied()),
                    );
                }
            }
            out.sources.push(TermSource {
                obstacle: [*i, *j].iter().find(|&&k| k >= nb).map(|&k| k - nb),
                stiffness: pen.stiffness,
                // The gradient is dense over the body: the pressed vertices
                // are those it moves.
                vertices: gradient
                    .iter()
                    .filter(|(_, g)| g.iter().any(|&c| c != 0.0))
                    .map(|&(v, _)| v)
                    .collect(),
            });
            out.pairs.push((*i, *j));
            out.contacts.push(VertexContact {
                stiffness: pen.stiffness,
                volume: pen.volume,
                gradient,
            });
        }
        Ok(out)
    }

    /// Detects the contacts of the surface one step ahead,
    /// `sim.deform_predicted(rest)` (the state `u + h v` the next step starts
    /// its linearisation from, so a contact is caught in the step it starts),
    /// with the obstacles placed at time `t` (the next step's end), and hands
    /// their penalties to the model for its next step. Returns the penalty
    /// energy at the predicted state.
    pub fn detect(&mut self, sim: &mut dyn Simulation, rest: &[[f32; 3]], t: f64) -> Result<f64> {
        let t0 = std::time::Instant::now();
        let found = self.find(&sim.deform_predicted(rest), t)?;
        sim.set_contact(&found.contacts)?;
        self.set_pairs = found.pairs.clone();
        self.terms = found.sources;
        self.volume.push(found.volume);
        self.pairs.push(found.pairs.len());
        self.overflow += found.overflow;
        self.energy = found.energy;
        self.ms.push(t0.elapsed().as_secs_f64() * 1e3);
        Ok(found.energy)
    }

    /// Detection inside the step: after `sim` stepped from `saved` with the
    /// terms [`Self::detect`] set (linearised at `u + h v`), detects again at
    /// its end state (obstacles at `t`, the step's end). When a pair found
    /// there was not pressed by the step as found (no term, or its linearised
    /// volume at the end off the found one by more than [`SETTLE_TOL`]), the
    /// step is redone from `saved` with the terms found there (linearised at
    /// that end state; pairs not found keep theirs), up to `rounds` times.
    /// This catches the contact a detection at `u + h v` misses (the box
    /// moving up out of contact, then falling back into it: the period-two
    /// chatter, docs/collision.md). `step` runs one step and syncs; returns
    /// the last step's (info, energy) with the CG and Newton counts of all.
    pub fn settle(
        &mut self,
        sim: &mut dyn Simulation,
        rest: &[[f32; 3]],
        t: f64,
        saved: &SavedState,
        first: (StepInfo, f64),
        mut step: impl FnMut(&mut dyn Simulation) -> Result<(StepInfo, f64)>,
    ) -> Result<(StepInfo, f64)> {
        let (mut info, mut e) = first;
        let mut redone = 0;
        let mut ms = 0.0;
        while redone < self.rounds {
            let t0 = std::time::Instant::now();
            let found = self.find(&sim.deform_now(rest), t)?;
            self.overflow += found.overflow;
            let pressed = sim.contact_volumes();
            let missed = found.pairs.iter().zip(&found.contacts).any(|(p, c)| {
                !self.set_pairs.iter().zip(&pressed).any(|(q, &v)| {
                    q == p && v > 0.0 && (v - c.volume).abs() <= SETTLE_TOL * c.volume
                })
            });
            ms += t0.elapsed().as_secs_f64() * 1e3;
            if !missed {
                break;
            }
            let mut terms = sim.contact_terms(&found.contacts, false)?;
            let (mut pairs, mut sources) = (found.pairs, found.sources);
            let kept = self.set_pairs.iter().zip(sim.contact_terms_set());
            for ((q, term), src) in kept.zip(&self.terms) {
                if !pairs.contains(q) {
                    pairs.push(*q);
                    terms.push(term.clone());
                    sources.push(src.clone());
                }
            }
            sim.restore_state(saved)?;
            sim.set_contact_terms(terms)?;
            self.set_pairs = pairs;
            self.terms = sources;
            let (i, x) = step(sim)?;
            info = StepInfo {
                cg_iterations: info.cg_iterations + i.cg_iterations,
                newton_iterations: info.newton_iterations + i.newton_iterations,
                factorizations: info.factorizations + i.factorizations,
                ..i
            };
            e = x;
            redone += 1;
        }
        self.redone.push(redone);
        self.settle_ms.push(ms);
        Ok((info, e))
    }

    /// Per tool, the largest pressure `K V(u)` the contact response presses
    /// it with at the model's current state (Pa; 0 out of contact): the
    /// penalty force `K V |dV/dx|` over the contact area `|dV/dx|`. The
    /// cutting stage reads it when the response is on ([`super::cut`]).
    pub fn tool_pressures(&self, sim: &dyn Simulation, tools: usize) -> Vec<ToolPress> {
        let mut p = vec![ToolPress::default(); tools];
        for (s, v) in self.terms.iter().zip(sim.contact_volumes()) {
            let t = s.obstacle.and_then(|o| o.checked_sub(self.first_tool));
            if let Some(tp) = t.and_then(|t| p.get_mut(t)) {
                if v > 0.0 {
                    tp.pressure = tp.pressure.max(s.stiffness * v);
                    tp.vertices.extend(&s.vertices);
                }
            }
        }
        p
    }

    /// report.json's `collision` object.
    pub fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "resolution": self.params.resolution,
            "slots": self.params.slots,
            "bodies": self.bodies.len(),
            "obstacles": self.obstacles.len(),
            "volume": self.volume,
            "pairs": self.pairs,
            "overflow": self.overflow,
            "rounds": self.rounds,
            "redone": self.redone,
            "settle_ms": self.settle_ms.iter().sum::<f64>() / self.settle_ms.len().max(1) as f64,
        })
    }
}
