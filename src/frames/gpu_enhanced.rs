//! Host of `shaders/frames/enhanced.wgsl`: enhanced assumed strain on the GPU
//! frame path (CPU twin [`super::enhanced::Enhanced`]). The static data of
//! each group (transverse directions, `K_αα⁻¹`, each sample's `n_b · d_s`) is
//! built in f64 on the host by [`super::enhanced::Enhanced::build`] and
//! uploaded once; a force pass or a stiffness product then adds two passes
//! (the per-group condensation, one workgroup per group, then the per-sample
//! finish) between the per-sample kernel and the gather.

use super::enhanced::Enhanced;
use super::gpu::Pass;
use crate::error::Result;
use crate::gpu::buffer::{storage, storage_zeroed, uniform};
use crate::gpu::kernel::{bind_at, dispatch, grid_1d, KernelSource};
use crate::gpu::Gpu;

/// `shaders/frames/enhanced.wgsl`.
pub const ENHANCED: KernelSource = crate::kernel_source!("frames", "enhanced");

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    k: u32,
    d: u32,
    ngroups: u32,
}

/// Buffers of the frame passes the enhancement reads or writes.
pub(super) struct Shared<'a> {
    pub mat: &'a wgpu::Buffer,
    pub slots: &'a wgpu::Buffer,
    pub gmat: &'a wgpu::Buffer,
    pub pstate: &'a wgpu::Buffer,
    /// Compatible strain (or its change) per sample, written by the first pass.
    pub eps: &'a wgpu::Buffer,
    pub contrib: &'a wgpu::Buffer,
    pub energy: &'a wgpu::Buffer,
}

/// The enhancement's passes of one model.
pub(super) struct GpuEnhanced {
    ngroups: u32,
    n: u32,
    condense: Pass,
    finish_force: Pass,
    finish_kv: Pass,
}

impl GpuEnhanced {
    /// Uploads the groups of `en` (samples `n`, `k` slots, basis length `d`).
    pub(super) fn new(
        gpu: &Gpu,
        en: &Enhanced,
        n: usize,
        k: usize,
        d: usize,
        b: Shared,
    ) -> Result<Self> {
        let mut gdata: Vec<[f32; 4]> = Vec::new();
        let mut goff = vec![0u32];
        let mut glist: Vec<u32> = Vec::new();
        let mut sgroup = vec![u32::MAX; n];
        let mut tsmp = vec![[0f32; 2]; n];
        for (g, grp) in en.groups().enumerate() {
            for a in 0..2 {
                gdata.push(super::gpu::v4(grp.n[a], 0.0));
            }
            for r in 0..4 {
                gdata.push(std::array::from_fn(|c| grp.kinv[r * 4 + c] as f32));
            }
            for (&s, t) in grp.samples.iter().zip(grp.t) {
                glist.push(s as u32);
                sgroup[s] = g as u32;
                tsmp[s] = [t[0] as f32, t[1] as f32];
            }
            goff.push(glist.len() as u32);
        }
        let ngroups = goff.len() - 1;
        // Empty storage bindings are invalid: pad the per-group arrays.
        gdata.resize(gdata.len().max(6), [0.0; 4]);
        glist.resize(glist.len().max(1), 0);
        let params = uniform(
            gpu,
            "enhanced params",
            &Params {
                n: n as u32,
                k: k as u32,
                d: d as u32,
                ngroups: ngroups as u32,
            },
        );
        let gdata_b = storage(gpu, "enhanced group data", &gdata);
        let goff_b = storage(gpu, "enhanced group offsets", &goff);
        let glist_b = storage(gpu, "enhanced group samples", &glist);
        let sgroup_b = storage(gpu, "enhanced sample group", &sgroup);
        let tsmp_b = storage(gpu, "enhanced sample offsets", &tsmp);
        let alpha = storage_zeroed(gpu, "enhanced alpha", ngroups.max(1) * 16);
        let mk = |entry: &str, list: &[(u32, &wgpu::Buffer)]| -> Result<Pass> {
            let p = gpu.pipeline(&ENHANCED, entry)?;
            let bg = bind_at(gpu, &p, 0, list);
            Ok((p, bg))
        };
        let condense = mk(
            "condense",
            &[
                (0, &params),
                (1, b.mat),
                (5, b.eps),
                (6, &alpha),
                (7, &gdata_b),
                (8, &goff_b),
                (9, &glist_b),
                (11, &tsmp_b),
            ],
        )?;
        let finish = |entry: &str, energy: bool| {
            let mut list = vec![
                (0, &params),
                (1, b.mat),
                (2, b.slots),
                (3, b.gmat),
                (4, b.pstate),
                (5, b.eps),
                (6, &alpha),
                (7, &gdata_b),
                (10, &sgroup_b),
                (11, &tsmp_b),
                (12, b.contrib),
            ];
            if energy {
                list.push((13, b.energy));
            }
            mk(entry, &list)
        };
        Ok(GpuEnhanced {
            ngroups: ngroups as u32,
            n: n as u32,
            finish_force: finish("finish_force", true)?,
            finish_kv: finish("finish_kv", false)?,
            condense,
        })
    }

    fn encode(&self, enc: &mut wgpu::CommandEncoder, finish: &Pass) {
        if self.ngroups > 0 {
            let (p, bg) = &self.condense;
            dispatch(enc, p, &[bg], grid_1d(self.ngroups * 64, 64), None);
        }
        dispatch(enc, &finish.0, &[&finish.1], grid_1d(self.n, 64), None);
    }

    /// Condense then finish the force pass (after `point_force.wgsl`).
    pub(super) fn encode_force(&self, enc: &mut wgpu::CommandEncoder) {
        self.encode(enc, &self.finish_force);
    }

    /// Condense then finish the stiffness product (after `point_kv.wgsl`).
    pub(super) fn encode_kv(&self, enc: &mut wgpu::CommandEncoder) {
        self.encode(enc, &self.finish_kv);
    }
}
