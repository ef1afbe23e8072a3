//! The frame model: frames, samples, mass, and the force / stiffness chain
//! `mapping → strain → law` evaluated per sample (eq. 5.18-5.19).
//!
//! ```no_run
//! use voxframe::frames::{FrameModel, FrameParams};
//! # fn demo(grid: &voxframe::voxel::VoxelGrid, w: &voxframe::shape::Weights) -> voxframe::Result<()> {
//! let exec = voxframe::gpu::Exec::Cpu;
//! let mut m = FrameModel::build(&exec, grid, w, &[[0.0; 3], [0.1, 0.0, 0.0]], &[true, false], FrameParams::default())?;
//! let r = m.step()?;
//! println!("{} CG iterations", r.cg.iterations);
//! # Ok(()) }
//! ```

use super::integration::{self, Samples};
use super::linalg::CgReport;
use super::mass::LumpedMass;
use super::state::FrameState;
use super::{basis, dual_quat, mapping, Blending, FrameParams, FrameType};
use crate::error::{Error, Result};
use crate::gpu::Exec;
use crate::material::{ddot, piola_delta, point_stress, PointStress};
use crate::shape::Weights;
use crate::voxel::VoxelGrid;
use glam::{DMat3, DQuat, DVec3};

/// A point force applied at a rest point (eq. 5.21), reaching frames by `Jᵀ`.
#[derive(Clone, Debug, PartialEq)]
pub struct PointLoad {
    pub x: DVec3,
    pub force: DVec3,
    pub influences: Vec<(u32, f64)>,
}

/// Per-vertex skinning weights taken at rest.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkinWeights {
    pub rest: Vec<DVec3>,
    pub influences: Vec<Vec<(u32, f64)>>,
}

/// Diagnostics of one time step.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StepReport {
    pub cg: CgReport,
    /// Elastic energy at the start of the step and kinetic energy at its end.
    /// NaN on a GPU model, whose step reads nothing back: after
    /// [`FrameModel::sync`] use [`FrameModel::elastic_energy`] and
    /// [`FrameModel::kinetic_energy`].
    pub elastic_energy: f64,
    pub kinetic_energy: f64,
    pub seconds: f64,
}

/// Diagnostics of a static solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StaticReport {
    pub newton_iterations: usize,
    pub cg_iterations: usize,
    /// ‖f_int + f_ext‖ on free DOFs, absolute and relative to ‖f_ext‖.
    pub residual: f64,
    pub relative_residual: f64,
    pub converged: bool,
    pub load_steps: usize,
    pub elastic_energy: f64,
}

/// A frame-based deformable model.
pub struct FrameModel {
    pub params: FrameParams,
    pub state: FrameState,
    /// Generalised velocities, `ndof` per frame.
    pub velocity: Vec<f64>,
    pub fixed: Vec<bool>,
    pub samples: Samples,
    pub mass: LumpedMass,
    /// Point loads (world forces at rest points).
    pub loads: Vec<PointLoad>,
    /// Seconds spent in `build`.
    pub init_seconds: f64,
    pub(crate) g: Vec<Vec<Vec<f64>>>,
    pub(crate) rot: Vec<DQuat>,
    pub(crate) cache: Vec<PointStress>,
    pub(crate) dq_df: Vec<Vec<[DMat3; 6]>>,
    pub(crate) exec: Exec,
    pub(crate) gpu: Option<super::gpu::GpuFrames>,
    pub(crate) meshes: Vec<(SkinWeights, Option<super::skin::GpuSkin>)>,
    /// The GPU state is newer than the host's (GPU steps since the last sync).
    pub(crate) gpu_ahead: bool,
    /// Elastic energy of the last force evaluation (CPU, or GPU at sync).
    pub(crate) last_energy: f64,
    pub(crate) enhanced: Option<super::enhanced::Enhanced>,
    /// The last Newton factorisation, reused by the next step (`frames/newton.rs`).
    pub(crate) kept_factor: Option<super::direct::Factor>,
    /// Penalty contact of the next CPU steps, in A-form DOFs (linearised at
    /// detection, see [`crate::solve::contact`]): its force and energy join
    /// [`Self::forces`], its rank-1 stiffness the products and assemblies.
    pub contact: Vec<crate::solve::ContactTerm>,
    grid: VoxelGrid,
    weights: Weights,
}

impl FrameModel {
    /// Builds samples, mass and per-sample blend matrices. `frames` are rest
    /// positions, `fixed[i]` holds frame i (Dirichlet).
    pub fn build(
        exec: &Exec,
        grid: &VoxelGrid,
        weights: &Weights,
        frames: &[[f64; 3]],
        fixed: &[bool],
        params: FrameParams,
    ) -> Result<Self> {
        let t0 = std::time::Instant::now();
        grid.validate()?;
        if frames.is_empty() {
            return Err(Error::Model(
                "the frame model needs at least one frame".into(),
            ));
        }
        if fixed.len() != frames.len() {
            return Err(Error::Model(format!(
                "{} fixed flags for {} frames",
                fixed.len(),
                frames.len()
            )));
        }
        if params.blending == Blending::DualQuaternion && params.frame_type != FrameType::Rigid {
            return Err(Error::Model(
                "dual-quaternion blending needs rigid frames".into(),
            ));
        }
        if !(params.dt > 0.0 && params.dt.is_finite()) {
            return Err(Error::Model(format!("dt must be > 0, got {}", params.dt)));
        }
        let rest: Vec<DVec3> = frames.iter().map(|f| DVec3::from_array(*f)).collect();
        let mut samples = integration::build(
            grid,
            weights,
            frames.len(),
            params.frame_type,
            params.integration_points,
            params.weight_gradients,
            params.voxel_samples,
        )?;
        for s in &mut samples.samples {
            s.law.mr_fraction = params.mr_fraction;
            s.law.extra_kappa = params.volume_factor * s.law.kappa;
        }
        let d = params.frame_type.basis_len();
        let g = samples
            .samples
            .iter()
            .map(|s| {
                s.influences
                    .iter()
                    .map(|&(f, w, gr)| basis::blend_matrix(d, s.x - rest[f as usize], w, gr))
                    .collect()
            })
            .collect();
        let enhanced = if params.enhanced_strain {
            use crate::material::{Law, StrainMeasure};
            let law_ok = match params.strain {
                // Closed-form condensation: Hooke's constant C on the
                // corotational strain (R held in the tangent).
                StrainMeasure::Corotational => {
                    params.law == Law::Hooke && !params.geometric_stiffness
                }
                // Enhanced Green-Lagrange strain: St Venant-Kirchhoff in
                // closed form, the invariant laws by a local Newton.
                StrainMeasure::GreenLagrange => params.law != Law::Volume,
            };
            let ok = law_ok
                && params.blending == Blending::Linear
                && (params.volume_factor == 0.0 || params.law != Law::Hooke);
            if !ok {
                return Err(Error::Model(
                    "enhanced_strain needs linear blending and either corotational Hooke (no volume term or geometric stiffness) or Green-Lagrange strain with hooke (no volume term), neo_hookean or mooney_rivlin".into(),
                ));
            }
            Some(super::enhanced::Enhanced::build(&samples))
        } else {
            None
        };
        let mass = LumpedMass::build(grid, weights, &rest, params.frame_type);
        let n = frames.len() * params.frame_type.dofs();
        let ns = samples.samples.len();
        let mut m = FrameModel {
            state: FrameState::new(params.frame_type, &rest),
            velocity: vec![0.0; n],
            fixed: fixed.to_vec(),
            samples,
            mass,
            loads: Vec::new(),
            init_seconds: 0.0,
            g,
            rot: vec![DQuat::IDENTITY; ns],
            cache: Vec::new(),
            dq_df: Vec::new(),
            exec: exec.clone(),
            gpu: None,
            meshes: Vec::new(),
            gpu_ahead: false,
            last_energy: 0.0,
            enhanced,
            kept_factor: None,
            contact: Vec::new(),
            grid: grid.clone(),
            weights: weights.clone(),
            params,
        };
        m.forces();
        if let Exec::Gpu(gpu) = exec {
            m.gpu = Some(super::gpu::GpuFrames::new(gpu.clone(), &m)?);
        }
        m.init_seconds = t0.elapsed().as_secs_f64();
        Ok(m)
    }

    /// Number of generalised DOFs.
    pub fn ndof(&self) -> usize {
        self.state.len() * self.params.frame_type.dofs()
    }
    /// DOFs that are free (not held).
    pub fn free_mask(&self) -> Vec<bool> {
        let nd = self.params.frame_type.dofs();
        (0..self.ndof()).map(|k| !self.fixed[k / nd]).collect()
    }
    /// The executor the model was built for.
    pub fn exec(&self) -> &Exec {
        &self.exec
    }

    /// Elastic forces `f = −∂W/∂q` at the current state (and refreshes the
    /// per-sample tangent cache used by [`Self::stiffness_product`]), with the
    /// elastic energy W.
    pub fn forces(&mut self) -> (Vec<f64>, f64) {
        let nd = self.params.frame_type.dofs();
        let d = self.state.d();
        let mut f = vec![0.0; self.ndof()];
        let mut energy = 0.0;
        let dq = self.params.blending == Blending::DualQuaternion;
        let (cache, dq_df, condensed) = self.sample_stresses(dq);
        if let (Some(en), Some(c)) = (&mut self.enhanced, condensed) {
            en.state = c;
        }
        for (r, ps) in self.rot.iter_mut().zip(&cache) {
            *r = ps.strain.rot;
        }
        self.cache = cache;
        self.dq_df = dq_df;
        let mut fa = vec![0.0; 3 * d];
        let mut pr = vec![0.0; nd];
        for (si, s) in self.samples.samples.iter().enumerate() {
            let ps = &self.cache[si];
            energy += s.volume * ps.energy;
            for (j, &(fr, _, _)) in s.influences.iter().enumerate() {
                let fr = fr as usize;
                if dq {
                    for k in 0..6 {
                        f[fr * nd + k] -= s.volume * ddot(ps.piola, self.dq_df[si][j][k]);
                    }
                } else if self.state.ty != FrameType::Rigid {
                    // A-form DOFs: the projection is the identity.
                    let out = &mut f[fr * nd..(fr + 1) * nd];
                    mapping::add_p_gt(ps.piola, &self.g[si][j], d, -s.volume, out);
                } else {
                    fa.fill(0.0);
                    mapping::add_p_gt(ps.piola, &self.g[si][j], d, -s.volume, &mut fa);
                    self.state.project(fr, &fa, &mut pr);
                    for k in 0..nd {
                        f[fr * nd + k] += pr[k];
                    }
                }
            }
        }
        self.last_energy = energy;
        // Contact: `−K V(q) g` and `½ K V(q)²` at the A-form state.
        for t in &self.contact {
            let v = t.volume_at(&self.state.a);
            energy += 0.5 * t.stiffness * v * v;
            for &(i, g) in &t.gradient {
                f[i] -= t.stiffness * v * g;
            }
        }
        (f, energy)
    }

    /// `out += −K g (g·v)` of each contact pressed at the current state.
    fn add_contact_product(&self, v: &[f64], out: &mut [f64]) {
        for t in &self.contact {
            if t.volume_at(&self.state.a) > 0.0 {
                let s = -t.stiffness * t.dot(v);
                for &(i, g) in &t.gradient {
                    out[i] += s * g;
                }
            }
        }
    }

    /// `K_s += K g gᵀ` (dense, row-major) of each pressed contact.
    pub(crate) fn add_contact_dense(&self, k: &mut [f64]) {
        let n = self.ndof();
        for t in &self.contact {
            if t.volume_at(&self.state.a) > 0.0 {
                for &(r, gr) in &t.gradient {
                    for &(c, gc) in &t.gradient {
                        k[r * n + c] += t.stiffness * gr * gc;
                    }
                }
            }
        }
    }

    /// Elastic energy W at the current host state, recomputed; a query (no
    /// tangent cache or rotation warm start is touched, unlike [`Self::forces`]).
    /// After GPU steps call [`Self::sync`] first.
    pub fn strain_energy(&self) -> f64 {
        let (cache, _, _) = self.sample_stresses(false);
        self.samples
            .samples
            .iter()
            .zip(&cache)
            .map(|(s, ps)| s.volume * ps.energy)
            .sum()
    }

    /// `F → ε → σ → P` at every sample (enhanced strain relaxed), and with
    /// `dq_derivatives` the dual-quaternion `∂F/∂q` per influence; the
    /// groups' condensed state for laws condensed by Newton.
    #[allow(clippy::type_complexity)]
    fn sample_stresses(
        &self,
        dq_derivatives: bool,
    ) -> (
        Vec<crate::material::PointStress>,
        Vec<Vec<[DMat3; 6]>>,
        Option<super::enhanced::Condensed>,
    ) {
        let dq = self.params.blending == Blending::DualQuaternion;
        let d = self.state.d();
        let mut cache = Vec::with_capacity(self.samples.samples.len());
        let mut dq_df = Vec::new();
        for (si, s) in self.samples.samples.iter().enumerate() {
            let fm = if dq {
                let (fm, dfs) = dual_quat::deformation(&self.state, s.x, &s.influences);
                if dq_derivatives {
                    dq_df.push(dfs);
                }
                fm
            } else {
                let mut fm = DMat3::ZERO;
                for (j, &(fr, _, _)) in s.influences.iter().enumerate() {
                    fm += mapping::a_times_g(self.state.a_of(fr as usize), &self.g[si][j], d);
                }
                fm
            };
            cache.push(point_stress(
                self.params.strain,
                self.params.law,
                &s.law,
                fm,
                self.rot[si],
            ));
        }
        let mut condensed = None;
        if let Some(en) = &self.enhanced {
            if self.params.law == crate::material::Law::Hooke {
                let eps: Vec<DMat3> = cache.iter().map(|c| c.strain.eps).collect();
                let et = en.relax(&self.samples, &eps);
                for ((ps, s), e) in cache.iter_mut().zip(&self.samples.samples).zip(et) {
                    let full = ps.strain.eps + e;
                    ps.sigma = super::enhanced::Enhanced::stress(&s.law, full);
                    ps.energy = 0.5 * ddot(ps.sigma, full);
                    ps.piola = ps.strain.pull(ps.sigma);
                }
            } else {
                // The cache holds the enhanced strain: the tangent
                // (`piola_delta`, `enhanced_tangent`) is taken there.
                let mut st: Vec<_> = cache.iter().map(|c| c.strain).collect();
                condensed = Some(en.condense(&self.samples, self.params.law, &mut st));
                for ((ps, s), se) in cache.iter_mut().zip(&self.samples.samples).zip(st) {
                    ps.strain = se;
                    ps.sigma = crate::material::law::stress(self.params.law, &s.law, &se);
                    ps.energy = crate::material::law::energy(self.params.law, &s.law, &se);
                    ps.piola = se.pull(ps.sigma);
                }
            }
        }
        (cache, dq_df, condensed)
    }

    /// `δF` at sample `si` for a DOF direction `v` (all frames).
    fn delta_f(&self, si: usize, v: &[f64], lifted: &[Vec<f64>]) -> DMat3 {
        let s = &self.samples.samples[si];
        let nd = self.params.frame_type.dofs();
        let d = self.state.d();
        let mut df = DMat3::ZERO;
        for (j, &(fr, _, _)) in s.influences.iter().enumerate() {
            let fr = fr as usize;
            if self.params.blending == Blending::DualQuaternion {
                for k in 0..6 {
                    df += self.dq_df[si][j][k] * v[fr * nd + k];
                }
            } else {
                df += mapping::a_times_g(&lifted[fr], &self.g[si][j], d);
            }
        }
        df
    }

    fn lift_all(&self, v: &[f64]) -> Vec<Vec<f64>> {
        let nd = self.params.frame_type.dofs();
        let d = self.state.d();
        (0..self.state.len())
            .map(|i| {
                let mut out = vec![0.0; 3 * d];
                if self.params.blending == Blending::Linear {
                    self.state.lift(i, &v[i * nd..(i + 1) * nd], &mut out);
                }
                out
            })
            .collect()
    }

    /// Adds `−vol · δP : ∂F/∂q_j` of sample `si` to `out`, for frames in `only`
    /// (all when `None`).
    pub(crate) fn scatter(&self, si: usize, dp: DMat3, out: &mut [f64], only: Option<usize>) {
        let s = &self.samples.samples[si];
        let nd = self.params.frame_type.dofs();
        let d = self.state.d();
        // No allocation: this runs per sample and influence in every product.
        let (mut fa_buf, mut pr_buf) = ([0.0; 30], [0.0; 30]);
        let (fa, pr) = (&mut fa_buf[..3 * d], &mut pr_buf[..nd]);
        for (j, &(fr, _, _)) in s.influences.iter().enumerate() {
            let fr = fr as usize;
            if only.is_some_and(|o| o != fr) {
                continue;
            }
            if self.params.blending == Blending::DualQuaternion {
                for k in 0..6 {
                    out[fr * nd + k] -= s.volume * ddot(dp, self.dq_df[si][j][k]);
                }
            } else if self.state.ty != FrameType::Rigid {
                let out = &mut out[fr * nd..(fr + 1) * nd];
                mapping::add_p_gt(dp, &self.g[si][j], d, -s.volume, out);
            } else {
                fa.fill(0.0);
                mapping::add_p_gt(dp, &self.g[si][j], d, -s.volume, fa);
                self.state.project(fr, fa, pr);
                for k in 0..nd {
                    out[fr * nd + k] += pr[k];
                }
            }
        }
    }

    /// Matrix-free `K v` (eq. 5.19) at the state of the last [`Self::forces`]
    /// call; `K = ∂f/∂q` is negative semi-definite.
    pub fn stiffness_product(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.ndof()];
        let lifted = self.lift_all(v);
        if let Some(en) = &self.enhanced {
            // δε per sample, its condensed enhancement, then δP = R C(δε + δε̃)
            // (corotational, R held) or δF S + F δS (Green-Lagrange).
            let df: Vec<DMat3> = (0..self.samples.samples.len())
                .map(|si| self.delta_f(si, v, &lifted))
                .collect();
            let de: Vec<DMat3> = (0..df.len())
                .map(|si| self.cache[si].strain.push(df[si]))
                .collect();
            let det = if self.params.law == crate::material::Law::Hooke {
                en.relax(&self.samples, &de)
            } else {
                en.relax_tangent(&self.samples, |si, e| self.enhanced_tangent(si, e), &de)
            };
            let green = self.params.strain == crate::material::StrainMeasure::GreenLagrange;
            for si in 0..self.samples.samples.len() {
                let ds = self.enhanced_tangent(si, de[si] + det[si]);
                let mut dp = self.cache[si].strain.pull(ds);
                if green {
                    dp += df[si] * self.cache[si].sigma;
                }
                self.scatter(si, dp, &mut out, None);
            }
            self.add_contact_product(v, &mut out);
            return out;
        }
        for si in 0..self.samples.samples.len() {
            let df = self.delta_f(si, v, &lifted);
            let s = &self.samples.samples[si];
            let dp = piola_delta(
                self.params.law,
                &s.law,
                &self.cache[si],
                df,
                self.params.geometric_stiffness,
            );
            self.scatter(si, dp, &mut out, None);
        }
        self.add_contact_product(v, &mut out);
        out
    }

    /// Diagonal blocks of the positive stiffness `−K` (block-Jacobi), `nd×nd` each.
    pub fn stiffness_blocks(&self) -> Vec<Vec<f64>> {
        let nd = self.params.frame_type.dofs();
        let nf = self.state.len();
        let mut blocks = vec![vec![0.0; nd * nd]; nf];
        let mut e = vec![0.0; self.ndof()];
        let mut col = vec![0.0; self.ndof()];
        for si in 0..self.samples.samples.len() {
            let s = &self.samples.samples[si];
            for &(fr, _, _) in &s.influences {
                let fr = fr as usize;
                for k in 0..nd {
                    e[fr * nd + k] = 1.0;
                    let lifted = self.lift_one(fr, &e);
                    let df = self.delta_f_one(si, fr, &e, &lifted);
                    let dp = piola_delta(
                        self.params.law,
                        &s.law,
                        &self.cache[si],
                        df,
                        self.params.geometric_stiffness,
                    );
                    col[fr * nd..(fr + 1) * nd].fill(0.0);
                    self.scatter(si, dp, &mut col, Some(fr));
                    for r in 0..nd {
                        blocks[fr][r * nd + k] -= col[fr * nd + r];
                    }
                    e[fr * nd + k] = 0.0;
                }
            }
        }
        for t in &self.contact {
            if t.volume_at(&self.state.a) > 0.0 {
                for &(r, gr) in &t.gradient {
                    for &(c, gc) in t.gradient.iter().filter(|(c, _)| c / nd == r / nd) {
                        blocks[r / nd][(r % nd) * nd + c % nd] += t.stiffness * gr * gc;
                    }
                }
            }
        }
        blocks
    }

    pub(crate) fn lift_one(&self, fr: usize, v: &[f64]) -> Vec<f64> {
        let nd = self.params.frame_type.dofs();
        let mut out = vec![0.0; 3 * self.state.d()];
        if self.params.blending == Blending::Linear {
            self.state.lift(fr, &v[fr * nd..(fr + 1) * nd], &mut out);
        }
        out
    }

    pub(crate) fn delta_f_one(&self, si: usize, fr: usize, v: &[f64], lifted: &[f64]) -> DMat3 {
        let s = &self.samples.samples[si];
        let nd = self.params.frame_type.dofs();
        let Some(j) = s.influences.iter().position(|x| x.0 as usize == fr) else {
            return DMat3::ZERO;
        };
        if self.params.blending == Blending::DualQuaternion {
            (0..6).fold(DMat3::ZERO, |acc, k| {
                acc + self.dq_df[si][j][k] * v[fr * nd + k]
            })
        } else {
            mapping::a_times_g(lifted, &self.g[si][j], self.state.d())
        }
    }

    /// Dense `K` (ndof × ndof, row-major) by columns of the matrix-free product
    /// (reference for tests and the direct solve).
    pub fn assemble_stiffness(&self) -> Vec<f64> {
        let n = self.ndof();
        let mut k = vec![0.0; n * n];
        let mut e = vec![0.0; n];
        for c in 0..n {
            e[c] = 1.0;
            let col = self.stiffness_product(&e);
            for r in 0..n {
                k[r * n + c] = col[r];
            }
            e[c] = 0.0;
        }
        k
    }

    /// Lumped mass blocks at the current orientations.
    pub fn mass_blocks(&self) -> Vec<Vec<f64>> {
        (0..self.state.len())
            .map(|i| self.mass.block(i, self.state.rotation(i)))
            .collect()
    }

    /// `M v`.
    pub fn mass_product(&self, v: &[f64]) -> Vec<f64> {
        let nd = self.params.frame_type.dofs();
        let mut out = vec![0.0; v.len()];
        for (i, b) in self.mass_blocks().iter().enumerate() {
            super::linalg::matvec(b, &v[i * nd..(i + 1) * nd], &mut out[i * nd..(i + 1) * nd]);
        }
        out
    }

    /// Velocity DOFs of a uniform translation `u` of every frame.
    pub fn translation_dofs(&self, u: DVec3) -> Vec<f64> {
        let nd = self.params.frame_type.dofs();
        let d = self.state.d();
        let mut v = vec![0.0; self.ndof()];
        for i in 0..self.state.len() {
            match self.params.frame_type {
                FrameType::Rigid => v[i * nd..i * nd + 3].copy_from_slice(&u.to_array()),
                _ => {
                    for r in 0..3 {
                        v[i * nd + r * d] = u[r];
                    }
                }
            }
        }
        v
    }

    /// External forces: gravity `M [g; 0]` (= ∫ρ Jᵀ g) plus point loads `Jᵀ f`,
    /// scaled by `scale`.
    pub fn external_forces(&self, scale: f64) -> Vec<f64> {
        let g = DVec3::from_array(self.params.gravity);
        let mut f = self.mass_product(&self.translation_dofs(g));
        let nd = self.params.frame_type.dofs();
        for l in &self.loads {
            let add = self.point_force(l.x, &l.influences, l.force);
            for (k, v) in add.iter().enumerate() {
                f[k] += v;
            }
        }
        let _ = nd;
        f.iter_mut().for_each(|v| *v *= scale);
        f
    }

    /// Generalised force `Jᵀ f` of a world force `f` at rest point `x` (eq. 5.21).
    pub fn point_force(&self, x: DVec3, infl: &[(u32, f64)], f: DVec3) -> Vec<f64> {
        let nd = self.params.frame_type.dofs();
        let mut out = vec![0.0; self.ndof()];
        if self.params.blending == Blending::DualQuaternion {
            let j = dual_quat::jacobian(&self.state, x, infl);
            for (k, &(fr, _)) in infl.iter().enumerate() {
                for c in 0..6 {
                    out[fr as usize * nd + c] += j[k][c].dot(f);
                }
            }
        } else {
            let blocks = mapping::point_force_a(&self.state, x, infl, f);
            let mut pr = vec![0.0; nd];
            for (k, &(fr, _)) in infl.iter().enumerate() {
                self.state.project(fr as usize, &blocks[k], &mut pr);
                for c in 0..nd {
                    out[fr as usize * nd + c] += pr[c];
                }
            }
        }
        out
    }

    /// Influences at a rest point from the weight map (nearest material voxel,
    /// extrapolated linearly with its gradient, clamped ≥ 0, renormalised).
    pub fn weights_at(&self, x: DVec3) -> Result<Vec<(u32, f64)>> {
        let g = &self.grid;
        let mut best: Option<(f64, usize)> = None;
        let h = g.spacing;
        let c = [0, 1, 2].map(|a| ((x[a] - g.origin[a]) / h - 0.5).round() as i64);
        for r in 0..4i64 {
            for dz in -r..=r {
                for dy in -r..=r {
                    for dx in -r..=r {
                        let p = [c[0] + dx, c[1] + dy, c[2] + dz];
                        if (0..3).any(|a| p[a] < 0 || p[a] >= g.dims[a] as i64) {
                            continue;
                        }
                        let i = g.index(p[0] as usize, p[1] as usize, p[2] as usize);
                        if g.density[i] <= 0.0 {
                            continue;
                        }
                        let dd = (DVec3::from_array(g.centre(i)) - x).length_squared();
                        if best.is_none_or(|b| dd < b.0) {
                            best = Some((dd, i));
                        }
                    }
                }
            }
            if best.is_some() {
                break;
            }
        }
        let Some((_, i)) = best else {
            return Err(Error::Model(format!(
                "point {x:?} is not near any material voxel"
            )));
        };
        let cv = DVec3::from_array(g.centre(i));
        let mut v: Vec<(u32, f64)> =
            integration::influences(&self.grid, &self.weights, i, self.params.weight_gradients)
                .into_iter()
                .map(|(f, w, gr)| (f, (w + gr.dot(x - cv)).max(0.0)))
                .collect();
        let s: f64 = v.iter().map(|a| a.1).sum();
        if s <= 0.0 {
            return Err(Error::Model(format!("point {x:?} has no frame influence")));
        }
        v.iter_mut().for_each(|a| a.1 /= s);
        v.retain(|a| a.1 > 0.0);
        Ok(v)
    }

    /// Adds a world point force at rest point `x`.
    pub fn add_load(&mut self, x: [f64; 3], force: [f64; 3]) -> Result<()> {
        let x = DVec3::from_array(x);
        let influences = self.weights_at(x)?;
        self.loads.push(PointLoad {
            x,
            force: DVec3::from_array(force),
            influences,
        });
        Ok(())
    }

    /// Keeps the first `keep` point loads and drops the rest (how a changing
    /// force, the viewer's drag, is replaced); the GPU's external force is
    /// rebuilt at the next step.
    pub fn truncate_loads(&mut self, keep: usize) {
        self.loads.truncate(keep);
        if let Some(g) = &mut self.gpu {
            g.loads_uploaded = None;
        }
    }

    /// Per-vertex weights of rest points (e.g. a surface mesh).
    pub fn skin_weights(&self, points: &[[f32; 3]]) -> Result<SkinWeights> {
        let rest: Vec<DVec3> = points
            .iter()
            .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
            .collect();
        let influences = rest
            .iter()
            .map(|&x| self.weights_at(x))
            .collect::<Result<Vec<_>>>()?;
        Ok(SkinWeights { rest, influences })
    }

    /// Skinned positions (CPU, f64).
    pub fn skin_cpu(&self, sw: &SkinWeights) -> Vec<[f64; 3]> {
        sw.rest
            .iter()
            .zip(&sw.influences)
            .map(|(&x, inf)| self.position(x, inf).to_array())
            .collect()
    }

    /// Current position of rest point `x` with influences `inf`.
    pub fn position(&self, x: DVec3, inf: &[(u32, f64)]) -> DVec3 {
        match self.params.blending {
            Blending::Linear => mapping::position(&self.state, x, inf),
            Blending::DualQuaternion => dual_quat::position(&self.state, x, inf),
        }
    }

    /// Current position of rest point `x` (a probe).
    pub fn probe(&self, x: [f64; 3]) -> Result<[f64; 3]> {
        let x = DVec3::from_array(x);
        let inf = self.weights_at(x)?;
        Ok(self.position(x, &inf).to_array())
    }

    /// Elastic energy of the last force evaluation (on a GPU model: of the
    /// last GPU force pass, as of the last [`Self::sync`]).
    pub fn elastic_energy(&self) -> f64 {
        self.last_energy
    }

    /// Potential energy of gravity and point loads at the host state, the
    /// exact potential of the generalised forces the step applies
    /// ([`Self::external_forces`]): `−∫ρ g·u dV` over the lumped blocks
    /// (affine / quadratic: `−f_ext·(q − q̄)`, linear in `q`; rigid:
    /// `−g·Σ(m_i δt_i + (R_i − I) s_i)`) and `−f·u(x)` per load. A sampled
    /// centre of mass is not: its error changes with the shape and reads as
    /// energy gained or lost.
    pub fn potential_energy(&self) -> f64 {
        let g = DVec3::from_array(self.params.gravity);
        let mut e = 0.0;
        if self.params.frame_type == FrameType::Rigid {
            for i in 0..self.state.len() {
                let r = self.state.rotation(i);
                let du = (self.state.t[i] - self.state.rest[i]) * self.mass.mass[i]
                    + (r * self.mass.first[i] - self.mass.first[i]);
                e -= g.dot(du);
            }
        } else {
            let fg = self.mass_product(&self.translation_dofs(g));
            let rest = self.build_rest_a();
            e -= fg
                .iter()
                .zip(self.state.a.iter().zip(&rest))
                .map(|(f, (a, a0))| f * (a - a0))
                .sum::<f64>();
        }
        for l in &self.loads {
            e -= l.force.dot(self.position(l.x, &l.influences) - l.x);
        }
        e
    }

    /// Kinetic energy `½ vᵀ M v` of the host state (call [`Self::sync`]
    /// first after GPU steps).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * super::linalg::dot(&self.velocity, &self.mass_product(&self.velocity))
    }

    /// Largest strain norm `‖ε‖_F` over samples whose Young's modulus is ≥ `young_min`.
    pub fn max_strain(&self, young_min: f64) -> f64 {
        self.samples
            .samples
            .iter()
            .zip(&self.cache)
            .filter(|(s, _)| {
                let e =
                    s.law.mu * (3.0 * s.law.lambda + 2.0 * s.law.mu) / (s.law.lambda + s.law.mu);
                e >= young_min
            })
            .map(|(_, c)| c.strain.norm2().sqrt())
            .fold(0.0, f64::max)
    }

    /// A-form matrices of the rest state (for displacement diagnostics).
    pub fn build_rest_a(&self) -> Vec<f64> {
        FrameState::new(self.params.frame_type, &self.state.rest).a
    }

    /// Deformation gradient of every sample at the last force evaluation.
    pub fn deformation_gradients(&self) -> Vec<DMat3> {
        self.cache.iter().map(|c| c.strain.f).collect()
    }

    /// The voxel map the model was built on.
    pub fn grid(&self) -> &VoxelGrid {
        &self.grid
    }

    /// Resets frames to rest, zero velocity.
    pub fn reset(&mut self) {
        self.state = FrameState::new(self.params.frame_type, &self.state.rest.clone());
        self.velocity.fill(0.0);
        self.rot.fill(DQuat::IDENTITY);
        self.gpu_ahead = false;
        self.kept_factor = None;
        self.forces();
    }
}
