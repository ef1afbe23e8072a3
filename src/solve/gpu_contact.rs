//! Host of `shaders/solve/contact.wgsl`: a step's linearised penalty terms
//! ([`ContactTerm`], whose [`super::WithContact`] is the CPU twin) on the
//! device, so a GPU implicit step keeps its loop there. The terms are
//! uploaded once per step (after the detection); each force evaluation then
//! adds `a_f (−K V(u)) g` and `a_v (−K (g·v)) g` to a model buffer, and each
//! CG product `kc K g (g·p)` (pressed terms) to the solver's `q`, the dot
//! products reduced on the device. Not in the block-Jacobi preconditioner
//! (CG converges without it; the CPU's blocks carry it).

use super::contact::ContactTerm;
use super::gpu_cg::GpuOperator;
use crate::error::{Error, Result};
use crate::gpu::{buffer, kernel, Gpu};
use std::sync::Arc;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("solve", "contact");
const WG: u32 = 64;
const HELD: u32 = 1 << 31;
/// Byte offset of `a_f, a_v, kc` in [`Params`].
const COEF_BYTE: u64 = 48;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    nt: u32,
    ns: u32,
    o_eidx: u32,
    o_sptr: u32,
    o_sdof: u32,
    o_sterm: u32,
    o_eg: u32,
    o_sg: u32,
    off_u: u32,
    off_v: u32,
    off_f: u32,
    off_kv: u32,
    a_f: f32,
    a_v: f32,
    kc: f32,
    _p: u32,
}

/// Where a force pass reads `u`, `v` and adds its terms: `u_i = u[off_u + i]`,
/// `v_i = v[off_v + i]`, force into `out[off_f + i]`, `K v` into `out[off_kv + i]`
/// (the same offset adds both).
#[derive(Clone, Debug)]
pub struct ForceTarget {
    pub u: wgpu::Buffer,
    pub v: wgpu::Buffer,
    pub out: wgpu::Buffer,
}

/// Offsets (in f32) shared by a model's [`ForceTarget`]s.
#[derive(Clone, Copy, Debug, Default)]
pub struct Offsets {
    pub u: u32,
    pub v: u32,
    pub f: u32,
    pub kv: u32,
}

type Pass = (Arc<wgpu::ComputePipeline>, wgpu::BindGroup);

/// A model's contact terms on the device (one per model, reused every step).
pub struct GpuContact {
    gpu: Arc<Gpu>,
    dim: usize,
    prm: Params,
    uni: wgpu::Buffer,
    /// Capacities (elements) of `idx`, `val` and terms.
    cap: [usize; 3],
    idx: wgpu::Buffer,
    val: wgpu::Buffer,
    coef: wgpu::Buffer,
    targets: Vec<ForceTarget>,
    p: wgpu::Buffer,
    q: wgpu::Buffer,
    /// Per target (dots, scatter); then the CG product's (dots, scatter).
    force: Vec<(Pass, Pass)>,
    op: (Pass, Pass),
}

impl GpuContact {
    /// Terms over `dim` unknowns; force passes for each target, CG products on
    /// `p → q` (a solver's `apply_input` / `apply_output`).
    pub fn new(
        gpu: &Arc<Gpu>,
        dim: usize,
        targets: Vec<ForceTarget>,
        offsets: Offsets,
        p: &wgpu::Buffer,
        q: &wgpu::Buffer,
    ) -> Result<Self> {
        if dim >= HELD as usize {
            return Err(Error::Model(format!("gpu contact: {dim} unknowns")));
        }
        let prm = Params {
            off_u: offsets.u,
            off_v: offsets.v,
            off_f: offsets.f,
            off_kv: offsets.kv,
            ..Default::default()
        };
        let cap = [64, 64, 4];
        let (idx, val, coef) = Self::alloc(gpu, cap);
        let uni = buffer::uniform(gpu, "contact-params", &prm);
        let (force, op) = passes(gpu, [&uni, &idx, &val, &coef], &targets, p, q)?;
        Ok(GpuContact {
            gpu: gpu.clone(),
            dim,
            prm,
            uni,
            cap,
            idx,
            val,
            coef,
            targets,
            p: p.clone(),
            q: q.clone(),
            force,
            op,
        })
    }

    fn alloc(gpu: &Gpu, cap: [usize; 3]) -> (wgpu::Buffer, wgpu::Buffer, wgpu::Buffer) {
        (
            buffer::storage_zeroed(gpu, "contact-idx", 4 * cap[0]),
            buffer::storage_zeroed(gpu, "contact-val", 4 * cap[1]),
            buffer::storage_zeroed(gpu, "contact-coef", 16 * cap[2]),
        )
    }

    /// Rebuilds the bind groups on the current buffers.
    fn bind(&mut self) -> Result<()> {
        let own = [&self.uni, &self.idx, &self.val, &self.coef];
        (self.force, self.op) = passes(&self.gpu, own, &self.targets, &self.p, &self.q)?;
        Ok(())
    }

    /// Terms uploaded (0: the passes record nothing).
    pub fn len(&self) -> usize {
        self.prm.nt as usize
    }
    pub fn is_empty(&self) -> bool {
        self.prm.nt == 0
    }

    /// Uploads one step's terms; `fixed` marks held unknowns (dropped from
    /// the scatter and from `g·v`, `g·p`).
    pub fn upload(&mut self, terms: &[ContactTerm], fixed: &[bool]) -> Result<()> {
        if fixed.len() != self.dim {
            return Err(Error::Model(format!(
                "gpu contact: {} held flags for {} unknowns",
                fixed.len(),
                self.dim
            )));
        }
        if terms.len() > kernel::MAX_GROUPS as usize {
            return Err(Error::Model(format!(
                "gpu contact: {} terms (at most {})",
                terms.len(),
                kernel::MAX_GROUPS
            )));
        }
        let nt = terms.len();
        // Terms by entry (CSR), and the transpose over free unknowns.
        let mut tptr = Vec::with_capacity(nt + 1);
        let mut eidx = Vec::new();
        let mut eg = Vec::new();
        let mut by_dof: std::collections::BTreeMap<usize, Vec<(u32, f32)>> = Default::default();
        let mut head = Vec::with_capacity(3 * nt);
        tptr.push(0u32);
        for (t, term) in terms.iter().enumerate() {
            head.extend([
                term.stiffness as f32,
                term.volume as f32,
                term.offset as f32,
            ]);
            for &(i, g) in &term.gradient {
                if i >= self.dim {
                    return Err(Error::Model(format!(
                        "gpu contact: unknown {i} of {}",
                        self.dim
                    )));
                }
                let held = fixed[i];
                eidx.push(i as u32 | if held { HELD } else { 0 });
                eg.push(g as f32);
                if !held {
                    by_dof.entry(i).or_default().push((t as u32, g as f32));
                }
            }
            tptr.push(eidx.len() as u32);
        }
        let ns = by_dof.len();
        let mut sptr = vec![0u32];
        let mut sdof = Vec::with_capacity(ns);
        let mut sterm = Vec::new();
        let mut sg = Vec::new();
        for (i, list) in by_dof {
            sdof.push(i as u32);
            for (t, g) in list {
                sterm.push(t);
                sg.push(g);
            }
            sptr.push(sterm.len() as u32);
        }
        let o_eidx = tptr.len();
        let o_sptr = o_eidx + eidx.len();
        let o_sdof = o_sptr + sptr.len();
        let o_sterm = o_sdof + sdof.len();
        let mut idx = tptr;
        idx.extend(eidx);
        idx.extend(sptr);
        idx.extend(sdof);
        idx.extend(sterm);
        let o_eg = head.len();
        let o_sg = o_eg + eg.len();
        let mut val = head;
        val.extend(eg);
        val.extend(sg);
        let need = [idx.len(), val.len(), nt];
        if (0..3).any(|k| need[k] > self.cap[k]) {
            let cap = [0, 1, 2].map(|k| need[k].max(self.cap[k]).next_power_of_two());
            (self.idx, self.val, self.coef) = Self::alloc(&self.gpu, cap);
            self.cap = cap;
            self.bind()?;
        }
        buffer::write(&self.gpu, &self.idx, &idx);
        buffer::write(&self.gpu, &self.val, &val);
        self.prm = Params {
            nt: nt as u32,
            ns: ns as u32,
            o_eidx: o_eidx as u32,
            o_sptr: o_sptr as u32,
            o_sdof: o_sdof as u32,
            o_sterm: o_sterm as u32,
            o_eg: o_eg as u32,
            o_sg: o_sg as u32,
            ..self.prm
        };
        self.write_params();
        Ok(())
    }

    /// The multipliers of the next passes: force `a_f`, `K v` `a_v`, CG
    /// product `kc` (queued: ordered before the next submission).
    pub fn set_coefficients(&self, a_f: f64, a_v: f64, kc: f64) {
        let c = [a_f as f32, a_v as f32, kc as f32];
        self.gpu
            .queue
            .write_buffer(&self.uni, COEF_BYTE, bytemuck::cast_slice(&c));
    }

    /// Writes the counts and offsets (the coefficients are left as set).
    fn write_params(&self) {
        let b = bytemuck::bytes_of(&self.prm);
        self.gpu
            .queue
            .write_buffer(&self.uni, 0, &b[..COEF_BYTE as usize]);
    }

    /// Records the force pass on target `target` (after the model filled
    /// `out`); also sets which terms are pressed for the following products.
    pub fn encode_force(&self, enc: &mut wgpu::CommandEncoder, target: usize) {
        if self.is_empty() {
            return;
        }
        let (dots, scatter) = &self.force[target];
        kernel::dispatch(enc, &dots.0, &[&dots.1], [self.prm.nt, 1, 1], None);
        let g = kernel::grid_1d(self.prm.ns, WG);
        kernel::dispatch(enc, &scatter.0, &[&scatter.1], g, None);
    }

    /// Records `q += kc K g (g·p)` of the pressed terms (after the model's product).
    pub fn encode_apply(&self, enc: &mut wgpu::CommandEncoder) {
        if self.is_empty() {
            return;
        }
        let (dots, scatter) = &self.op;
        kernel::dispatch(enc, &dots.0, &[&dots.1], [self.prm.nt, 1, 1], None);
        let g = kernel::grid_1d(self.prm.ns, WG);
        kernel::dispatch(enc, &scatter.0, &[&scatter.1], g, None);
    }

    /// Per term `(−K V, −K_on (g·v), K_on, kc K_on (g·p))` of the last passes
    /// (a readback, for tests).
    pub fn read_coefficients(&self) -> Result<Vec<[f32; 4]>> {
        buffer::read(&self.gpu, &self.coef, self.len())
    }
}

/// Force passes per target and the CG product's, on `own` = (params, idx, val, coef).
#[allow(clippy::type_complexity)]
fn passes(
    g: &Arc<Gpu>,
    own: [&wgpu::Buffer; 4],
    targets: &[ForceTarget],
    p: &wgpu::Buffer,
    q: &wgpu::Buffer,
) -> Result<(Vec<(Pass, Pass)>, (Pass, Pass))> {
    let mk = |entry: &str, extra: &[(u32, &wgpu::Buffer)]| -> Result<Pass> {
        let pl = g.pipeline(&SOURCE, entry)?;
        let mut list: Vec<(u32, &wgpu::Buffer)> = own
            .iter()
            .enumerate()
            .map(|(k, b)| (k as u32, *b))
            .collect();
        list.extend_from_slice(extra);
        let bg = kernel::bind_at(g, &pl, 0, &list);
        Ok((pl, bg))
    };
    let mut force = Vec::with_capacity(targets.len());
    for t in targets {
        force.push((
            mk("force_dots", &[(4, &t.u), (5, &t.v)])?,
            mk("force_scatter", &[(6, &t.out)])?,
        ));
    }
    let op = (mk("op_dots", &[(7, p)])?, mk("op_scatter", &[(8, q)])?);
    Ok((force, op))
}

/// A model's CG operator plus its contact terms' rank-1 products.
pub struct WithContactOp<'a> {
    pub inner: &'a dyn GpuOperator,
    pub contact: &'a GpuContact,
}

impl GpuOperator for WithContactOp<'_> {
    fn dim(&self) -> u32 {
        self.inner.dim()
    }
    fn encode_apply(&self, enc: &mut wgpu::CommandEncoder, x: &wgpu::Buffer, y: &wgpu::Buffer) {
        self.inner.encode_apply(enc, x, y);
        self.contact.encode_apply(enc);
    }
}
