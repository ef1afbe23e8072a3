//! A hexfem model's deformed surface on the GPU (`shaders/fem/embed.wgsl`):
//! each surface vertex follows the trilinear field of the element it was
//! attached to ([`HexModel::locate_near`]), `x = X + Σ_c w_c u(node_c)`,
//! written into a `VERTEX | STORAGE` buffer (the layout of
//! [`crate::app::sim::SURFACE_VERTEX_LAYOUT`]) so a render pass draws it with
//! no copy. CPU twin: [`deform`]. The weights and nodes are those of the
//! simulated level's corner field, also on coarse levels: the condensed-mode
//! recovery of [`HexModel::probe`] is for probes only (docs/bench/hexfem_coarse.md).
//!
//! The kernel is recorded after every integration of a step (same command
//! buffer, no extra submission) and submitted after every state upload
//! ([`super::gpu::GpuHex::write_state`]: static solves, cuts, set states).

use super::model::HexModel;
use super::topology::Topology;
use crate::error::Result;
use crate::gpu::{buffer, kernel, Gpu};
use std::sync::Arc;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("fem", "embed");

/// Where a surface vertex lies: its element and the 8 trilinear weights of
/// its corners (`None`: outside the material, it keeps its rest position).
pub type Attachment = Option<(usize, [f64; 8])>;

const NONE: u32 = u32::MAX;

/// Surface vertices given at rest, displaced by the nodal field `u` (f64; the
/// CPU path's deform and the GPU kernel's twin).
pub fn deform(
    top: &Topology,
    rest: &[[f32; 3]],
    attach: &[Attachment],
    u: &[f64],
) -> Vec<[f32; 3]> {
    rest.iter()
        .zip(attach)
        .map(|(p, a)| match a {
            None => *p,
            Some((e, w)) => {
                let mut d = [0.0f64; 3];
                for k in 0..8 {
                    let n = top.elements[*e].nodes[k] as usize;
                    for c in 0..3 {
                        d[c] += w[k] * u[3 * n + c];
                    }
                }
                [0, 1, 2].map(|c| (p[c] as f64 + d[c]) as f32)
            }
        })
        .collect()
}

/// The embedding's buffers and its one pass, bound to the model's state.
pub(crate) struct GpuSurface {
    gpu: Arc<Gpu>,
    n: u32,
    pass: (Arc<wgpu::ComputePipeline>, wgpu::BindGroup),
    /// `n × vec4<f32>`, `VERTEX | STORAGE`.
    pub vertices: wgpu::Buffer,
    _keep: Vec<wgpu::Buffer>,
}

impl GpuSurface {
    fn new(
        gpu: &Arc<Gpu>,
        state: &wgpu::Buffer,
        top: &Topology,
        rest: &[[f32; 3]],
        attach: &[Attachment],
    ) -> Result<Self> {
        let n = rest.len();
        // Per vertex: rest, w[0..4], w[4..8] (three vec4), and 8 nodes.
        let mut att = Vec::with_capacity(12 * n);
        let mut nodes = Vec::with_capacity(8 * n);
        for (p, a) in rest.iter().zip(attach) {
            att.extend_from_slice(&[p[0], p[1], p[2], 0.0]);
            match a {
                Some((e, w)) => {
                    att.extend(w.iter().map(|&x| x as f32));
                    nodes.extend_from_slice(&top.elements[*e].nodes);
                }
                None => {
                    att.extend_from_slice(&[0.0; 8]);
                    nodes.extend_from_slice(&[NONE; 8]);
                }
            }
        }
        let prm = buffer::uniform(gpu, "embed-params", &[n as u32, 0, 0, 0]);
        let att_b = buffer::storage(gpu, "embed-attach", &att);
        let nodes_b = buffer::storage(gpu, "embed-nodes", &nodes);
        let vertices =
            buffer::storage_zeroed_with(gpu, "embed-out", n * 16, wgpu::BufferUsages::VERTEX);
        let pipe = gpu.pipeline(&SOURCE, "embed")?;
        let bg = kernel::bind(gpu, &pipe, 0, &[&prm, state, &att_b, &nodes_b, &vertices]);
        Ok(GpuSurface {
            gpu: gpu.clone(),
            n: n as u32,
            pass: (pipe, bg),
            vertices,
            _keep: vec![prm, att_b, nodes_b],
        })
    }

    /// Records the pass (after the state it reads is written).
    pub fn encode(&self, enc: &mut wgpu::CommandEncoder) {
        kernel::dispatch(
            enc,
            &self.pass.0,
            &[&self.pass.1],
            kernel::grid_1d(self.n, 64),
            None,
        );
    }

    /// Submits the pass alone (after a state upload).
    pub fn refresh(&self) {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.encode(&mut enc);
        self.gpu.queue.submit([enc.finish()]);
    }
}

impl HexModel {
    /// GPU path: keeps the surface given at rest (with its attachments, one
    /// per vertex) deformed on the device
    /// from now on, starting from the current GPU state. Replaces the last
    /// one; a cut drops it (attach again, the elements changed). No-op on the CPU.
    pub fn attach_gpu_surface(&mut self, rest: &[[f32; 3]], attach: &[Attachment]) -> Result<()> {
        let Some(g) = self.gpu.as_ref() else {
            return Ok(());
        };
        let top = self.topology();
        let s = GpuSurface::new(&g.gpu, &g.state, top, rest, attach)?;
        s.refresh();
        self.gpu.as_mut().expect("checked").surface = Some(s);
        Ok(())
    }

    /// The vertex buffer of [`Self::attach_gpu_surface`] (`n × vec4<f32>`).
    pub fn gpu_surface(&self) -> Option<&wgpu::Buffer> {
        Some(&self.gpu.as_ref()?.surface.as_ref()?.vertices)
    }
}
