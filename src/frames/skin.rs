//! Skinning of mesh vertices on the GPU (`shaders/frames/skin.wgsl`, §5.6.2):
//! per-vertex weights are taken once at rest ([`FrameModel::skin_weights`]),
//! then every step each vertex is `Σ w_j A_j y_j*`. CPU twin:
//! [`FrameModel::skin_cpu`]. Dual-quaternion models use the `skin_dq` entry
//! (blend of the frames' unit dual quaternions, eq. 5.2-5.3). A mesh
//! attached to a GPU model reads the model's GPU frame buffer directly, so
//! GPU steps skin it without any transfer.

use super::model::{FrameModel, SkinWeights};
use crate::error::{Error, Result};
use crate::gpu::buffer::{read, storage, storage_zeroed, uniform, write};
use crate::gpu::kernel::{bind, bind_at, dispatch, grid_1d, KernelSource};
use crate::gpu::{Exec, Gpu};
use std::sync::Arc;

/// `shaders/frames/skin.wgsl`.
pub const SKIN: KernelSource = crate::kernel_source!("frames", "skin");

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SkinParams {
    n: u32,
    k: u32,
    d: u32,
    pad: u32,
}

/// A mesh attached to a model, skinned on the GPU.
pub struct GpuSkin {
    gpu: Arc<Gpu>,
    n: usize,
    /// Own frame buffer (written from the host state), or `None` when bound
    /// to the model's GPU frames.
    frames: Option<wgpu::Buffer>,
    /// Dual-quaternion skinning (frames as `t`, quaternion pairs).
    dq: bool,
    out: wgpu::Buffer,
    pipe: Arc<wgpu::ComputePipeline>,
    bg: wgpu::BindGroup,
}

impl GpuSkin {
    /// Skins from the model's host state (uploaded at each [`Self::encode`]).
    pub fn new(gpu: Arc<Gpu>, m: &FrameModel, sw: &SkinWeights) -> Result<Self> {
        Self::build(gpu, m, sw, None)
    }

    fn build(
        gpu: Arc<Gpu>,
        m: &FrameModel,
        sw: &SkinWeights,
        bound: Option<&wgpu::Buffer>,
    ) -> Result<Self> {
        let dq = m.params.blending == super::Blending::DualQuaternion;
        let n = sw.rest.len();
        let k = sw
            .influences
            .iter()
            .map(|v| v.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let d = m.state.d();
        let mut slot = vec![u32::MAX; n * k];
        let mut wt = vec![0f32; n * k];
        for (v, inf) in sw.influences.iter().enumerate() {
            for (j, &(f, w)) in inf.iter().enumerate() {
                slot[v * k + j] = f;
                wt[v * k + j] = w as f32;
            }
        }
        let rest: Vec<[f32; 4]> = sw
            .rest
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32, 1.0])
            .collect();
        let frest: Vec<[f32; 4]> = m
            .state
            .rest
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32, 1.0])
            .collect();
        let prm = uniform(
            &gpu,
            "skin params",
            &SkinParams {
                n: n as u32,
                k: k as u32,
                d: d as u32,
                pad: 0,
            },
        );
        let own = match bound {
            Some(_) => None,
            None if dq => Some(storage_zeroed(&gpu, "skin frames t q", m.state.len() * 32)),
            None => Some(storage_zeroed(&gpu, "skin frames", m.state.a.len() * 4)),
        };
        let frames = bound.or(own.as_ref()).expect("one of the two");
        let fr = storage(&gpu, "skin frame rest", &frest);
        let rb = storage(&gpu, "skin rest", &rest);
        let sb = storage(&gpu, "skin slots", &slot);
        let wb = storage(&gpu, "skin weights", &wt);
        // Also a vertex buffer: an embedding renderer draws it in place
        // (`Simulation::surface_vertices`).
        let out = crate::gpu::buffer::storage_zeroed_with(
            &gpu,
            "skin out",
            n * 16,
            wgpu::BufferUsages::VERTEX,
        );
        let (pipe, bg) = if dq {
            let pipe = gpu.pipeline(&SKIN, "skin_dq")?;
            let bg = bind_at(
                &gpu,
                &pipe,
                0,
                &[
                    (0, &prm),
                    (2, &fr),
                    (3, &rb),
                    (4, &sb),
                    (5, &wb),
                    (6, &out),
                    (7, frames),
                ],
            );
            (pipe, bg)
        } else {
            let pipe = gpu.pipeline(&SKIN, "skin")?;
            let bg = bind(&gpu, &pipe, 0, &[&prm, frames, &fr, &rb, &sb, &wb, &out]);
            (pipe, bg)
        };
        Ok(GpuSkin {
            gpu,
            n,
            dq,
            frames: own,
            out,
            pipe,
            bg,
        })
    }

    /// Encodes the skinning pass for the model's current frames (host state
    /// for an own buffer, else the model's GPU frames).
    pub fn encode(&self, m: &FrameModel, enc: &mut wgpu::CommandEncoder) {
        if let Some(f) = &self.frames {
            if self.dq {
                let tq: Vec<[f32; 4]> = (0..m.state.len())
                    .flat_map(|i| {
                        let (t, q) = (m.state.t[i], m.state.rot[i]);
                        [
                            [t.x as f32, t.y as f32, t.z as f32, 0.0],
                            [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
                        ]
                    })
                    .collect();
                write(&self.gpu, f, &tq);
            } else {
                let a32: Vec<f32> = m.state.a.iter().map(|v| *v as f32).collect();
                write(&self.gpu, f, &a32);
            }
        }
        dispatch(
            enc,
            &self.pipe,
            &[&self.bg],
            grid_1d(self.n as u32, 64),
            None,
        );
    }

    /// Skins and reads the positions back.
    pub fn run(&self, m: &FrameModel) -> Result<Vec<[f32; 3]>> {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.encode(m, &mut enc);
        self.gpu.queue.submit([enc.finish()]);
        let v = read::<[f32; 4]>(&self.gpu, &self.out, self.n)?;
        Ok(v.iter().map(|p| [p[0], p[1], p[2]]).collect())
    }

    /// Output buffer (vec4 per vertex), for renderers.
    pub fn output(&self) -> &wgpu::Buffer {
        &self.out
    }
}

/// Skins `sw` with the model's current frames on `exec`.
pub fn skin(exec: &Exec, m: &FrameModel, sw: &SkinWeights) -> Result<Vec<[f32; 3]>> {
    match exec {
        Exec::Cpu => Ok(m.skin_cpu(sw).iter().map(|p| p.map(|v| v as f32)).collect()),
        Exec::Gpu(g) => GpuSkin::new(g.clone(), m, sw)?.run(m),
    }
}

impl FrameModel {
    /// Attaches a mesh (its rest vertices): weights are taken now, at rest; on
    /// the GPU its vertices are re-skinned at the end of every step (one
    /// fused pass, no readback). Returns the mesh id.
    pub fn attach_mesh(&mut self, vertices: &[[f32; 3]]) -> Result<usize> {
        let sw = self.skin_weights(vertices)?;
        let gs = match (self.exec(), &self.gpu) {
            (Exec::Gpu(g), Some(gf)) => {
                let src = match self.params.blending {
                    super::Blending::Linear => &gf.frames,
                    super::Blending::DualQuaternion => &gf.tq,
                };
                Some(GpuSkin::build(g.clone(), self, &sw, Some(src))?)
            }
            _ => None,
        };
        if gs.is_some() {
            self.push_state()?;
        }
        if let Some(g) = &gs {
            let mut enc = g.gpu.device.create_command_encoder(&Default::default());
            g.encode(self, &mut enc);
            g.gpu.queue.submit([enc.finish()]);
        }
        self.meshes.push((sw, gs));
        Ok(self.meshes.len() - 1)
    }

    /// The GPU buffer holding attached mesh `id`'s skinned vertices, updated
    /// at the end of every GPU step: `n × vec4<f32>` (xyz, w unused), stride
    /// 16 bytes, usable as a vertex buffer. `None` on the CPU path.
    pub fn mesh_vertex_buffer(&self, id: usize) -> Option<&wgpu::Buffer> {
        self.meshes.get(id)?.1.as_ref().map(|g| &g.out)
    }

    /// Current vertex positions of attached mesh `id` (reads back on the GPU).
    pub fn mesh_positions(&self, id: usize) -> Result<Vec<[f32; 3]>> {
        let (sw, gs) = self
            .meshes
            .get(id)
            .ok_or_else(|| Error::Model(format!("no attached mesh {id}")))?;
        match gs {
            Some(g) => {
                let v = read::<[f32; 4]>(&g.gpu, &g.out, g.n)?;
                Ok(v.iter().map(|p| [p[0], p[1], p[2]]).collect())
            }
            None => Ok(self
                .skin_cpu(sw)
                .iter()
                .map(|p| p.map(|v| v as f32))
                .collect()),
        }
    }

    /// Encodes the skinning of every GPU-attached mesh (end of a step).
    pub(crate) fn skin_attached(&self) {
        for (_, gs) in &self.meshes {
            if let Some(g) = gs {
                let mut enc = g.gpu.device.create_command_encoder(&Default::default());
                g.encode(self, &mut enc);
                g.gpu.queue.submit([enc.finish()]);
            }
        }
    }
}
