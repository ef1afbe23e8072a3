//! Taubin λ|μ smoothing (`shaders/mesh/taubin.wgsl`) of the visual mesh: the
//! marching-cubes staircase is smoothed without the shrinkage of plain Laplacian
//! smoothing. The thesis (§3.2.3, §3.5) keeps the unsmoothed *rest* positions
//! for stitching, so smoothing returns new positions and never edits the input.
//!
//! One step moves each free vertex by `f · (mean of its neighbours − x)`, with
//! `f = λ` then `f = μ` (μ < −λ < 0) per iteration; fixed vertices stay put.
//! Neighbours come from a CSR adjacency ([`Adjacency`]); the GPU pass is a gather
//! (one thread per vertex, ping-pong buffers, all iterations in one submit).
//! The CPU twin sums neighbours in the same order in f32.

use super::TriMesh;
use crate::error::{Error, Result};
use crate::gpu::{buffer, kernel, Exec, Gpu};
use std::collections::HashMap;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("mesh", "taubin");

/// Taubin parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TaubinParams {
    /// λ|μ iteration pairs.
    pub iterations: usize,
    pub lambda: f32,
    pub mu: f32,
}

impl Default for TaubinParams {
    /// λ = 0.5, μ = −0.53 (pass-band k ≈ 0.1), 10 iterations.
    fn default() -> Self {
        TaubinParams {
            iterations: 10,
            lambda: 0.5,
            mu: -0.53,
        }
    }
}

impl TaubinParams {
    pub fn validate(&self) -> Result<()> {
        let ok = self.lambda.is_finite()
            && self.mu.is_finite()
            && self.lambda > 0.0
            && self.lambda < 1.0
            && self.mu < -self.lambda
            && self.mu > -1.0;
        if !ok {
            return Err(Error::Model(format!(
                "Taubin smoothing needs 0 < lambda < 1 and -1 < mu < -lambda, got {} / {}",
                self.lambda, self.mu
            )));
        }
        Ok(())
    }
}

/// Vertex adjacency in CSR form: neighbours of `v` are
/// `neighbours[offsets[v]..offsets[v + 1]]`, sorted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Adjacency {
    pub offsets: Vec<u32>,
    pub neighbours: Vec<u32>,
}

impl Adjacency {
    /// From the edges of `triangles` over `nv` vertices.
    pub fn from_triangles(nv: usize, triangles: &[[u32; 3]]) -> Self {
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(triangles.len() * 6);
        for t in triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                pairs.push((a, b));
                pairs.push((b, a));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut offsets = vec![0u32; nv + 1];
        for &(a, _) in &pairs {
            offsets[a as usize + 1] += 1;
        }
        for v in 0..nv {
            offsets[v + 1] += offsets[v];
        }
        Adjacency {
            offsets,
            neighbours: pairs.into_iter().map(|(_, b)| b).collect(),
        }
    }
}

/// Smooths `mesh` on `exec`; `fixed[v]` (if given, one per vertex) holds vertex v.
pub fn taubin(
    exec: &Exec,
    mesh: &TriMesh,
    fixed: Option<&[bool]>,
    p: &TaubinParams,
) -> Result<Vec<[f32; 3]>> {
    p.validate()?;
    let nv = mesh.positions.len();
    if fixed.is_some_and(|f| f.len() != nv) {
        return Err(Error::Model(format!(
            "Taubin smoothing: {} fixed flags for {nv} vertices",
            fixed.map_or(0, |f| f.len())
        )));
    }
    if let Some(t) = mesh.triangles.iter().flatten().find(|&&i| i as usize >= nv) {
        return Err(Error::Model(format!(
            "Taubin smoothing: triangle index {t} >= {nv} vertices"
        )));
    }
    let adj = Adjacency::from_triangles(nv, &mesh.triangles);
    let fixed: Vec<bool> = fixed.map_or_else(|| vec![false; nv], |f| f.to_vec());
    match exec {
        Exec::Cpu => Ok(taubin_cpu(&mesh.positions, &adj, &fixed, p)),
        Exec::Gpu(g) => taubin_gpu(g, &mesh.positions, &adj, &fixed, p),
    }
}

/// One umbrella step (CPU), the GPU kernel's twin.
fn step(src: &[[f32; 3]], dst: &mut [[f32; 3]], adj: &Adjacency, fixed: &[bool], f: f32) {
    for v in 0..src.len() {
        let (a, b) = (adj.offsets[v] as usize, adj.offsets[v + 1] as usize);
        let x = src[v];
        if fixed[v] || a == b {
            dst[v] = x;
            continue;
        }
        let mut s = [0.0f32; 3];
        for &u in &adj.neighbours[a..b] {
            for k in 0..3 {
                s[k] += src[u as usize][k];
            }
        }
        let inv = 1.0 / (b - a) as f32;
        dst[v] = [0, 1, 2].map(|k| x[k] + f * (s[k] * inv - x[k]));
    }
}

/// CPU twin of the GPU pass.
pub fn taubin_cpu(
    positions: &[[f32; 3]],
    adj: &Adjacency,
    fixed: &[bool],
    p: &TaubinParams,
) -> Vec<[f32; 3]> {
    let mut a = positions.to_vec();
    let mut b = a.clone();
    for _ in 0..p.iterations {
        step(&a, &mut b, adj, fixed, p.lambda);
        step(&b, &mut a, adj, fixed, p.mu);
    }
    a
}

/// Smooths only the vertices of `triangles` (a patch of a larger mesh) that
/// `fixed` does not hold, in place. Neighbours are taken from the patch alone,
/// so every free vertex must have all its triangles in the patch (true for the
/// interior of a re-meshed region; its border is held).
pub fn taubin_patch(
    positions: &mut [[f32; 3]],
    triangles: &[[u32; 3]],
    fixed: impl Fn(u32) -> bool,
    p: &TaubinParams,
) {
    let mut local: HashMap<u32, u32> = HashMap::new();
    let mut global = Vec::new();
    let lt: Vec<[u32; 3]> = triangles
        .iter()
        .map(|t| {
            t.map(|v| {
                *local.entry(v).or_insert_with(|| {
                    global.push(v);
                    (global.len() - 1) as u32
                })
            })
        })
        .collect();
    let adj = Adjacency::from_triangles(global.len(), &lt);
    let pos: Vec<[f32; 3]> = global.iter().map(|&g| positions[g as usize]).collect();
    let fx: Vec<bool> = global.iter().map(|&g| fixed(g)).collect();
    let out = taubin_cpu(&pos, &adj, &fx, p);
    for (l, &g) in global.iter().enumerate() {
        positions[g as usize] = out[l];
    }
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct StepParams {
    n: u32,
    factor: f32,
    _pad: [u32; 2],
}

/// GPU pass: all `2 * iterations` steps in one submit, ping-pong buffers.
pub fn taubin_gpu(
    gpu: &Gpu,
    positions: &[[f32; 3]],
    adj: &Adjacency,
    fixed: &[bool],
    p: &TaubinParams,
) -> Result<Vec<[f32; 3]>> {
    let nv = positions.len();
    if nv == 0 || p.iterations == 0 {
        return Ok(positions.to_vec());
    }
    // Offsets carry the fixed flag in their top bit (one buffer fewer).
    let offs: Vec<u32> = (0..=nv)
        .map(|v| adj.offsets[v] | if v < nv && fixed[v] { 1 << 31 } else { 0 })
        .collect();
    if adj.neighbours.len() >= 1 << 31 {
        return Err(Error::Gpu("Taubin smoothing: adjacency too large".into()));
    }
    let v4: Vec<[f32; 4]> = positions.iter().map(|x| [x[0], x[1], x[2], 0.0]).collect();
    let off_b = buffer::storage(gpu, "taubin-offsets", &offs);
    let nbr_b = buffer::storage(gpu, "taubin-neighbours", &adj.neighbours);
    let a = buffer::storage(gpu, "taubin-a", &v4);
    let b = buffer::storage_zeroed(gpu, "taubin-b", nv * 16);
    let mk = |f: f32| {
        buffer::uniform(
            gpu,
            "taubin-params",
            &StepParams {
                n: nv as u32,
                factor: f,
                _pad: [0; 2],
            },
        )
    };
    let (ul, um) = (mk(p.lambda), mk(p.mu));
    let pipe = gpu.pipeline(&SOURCE, "step")?;
    let bg_l = kernel::bind(gpu, &pipe, 0, &[&ul, &off_b, &nbr_b, &a, &b]);
    let bg_m = kernel::bind(gpu, &pipe, 0, &[&um, &off_b, &nbr_b, &b, &a]);
    let grid = kernel::grid_1d(nv as u32, 256);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    for _ in 0..p.iterations {
        kernel::dispatch(&mut enc, &pipe, &[&bg_l], grid, None);
        kernel::dispatch(&mut enc, &pipe, &[&bg_m], grid, None);
    }
    gpu.queue.submit([enc.finish()]);
    let out = buffer::read::<[f32; 4]>(gpu, &a, nv)?;
    Ok(out.into_iter().map(|x| [x[0], x[1], x[2]]).collect())
}
