//! GPU state of a [`HexModel`] (`shaders/fem/corot.wgsl`): the simulated level's
//! topology (node → element incidences in CSR), condensed stiffness (f32),
//! rotations and state, with bind groups made once; the CG operator binds the
//! solver's fixed `p`/`q` buffers. Corotational (`corot.wgsl`, all levels) or
//! St Venant-Kirchhoff (`stvk.wgsl`, fine level).

use super::model::{HexModel, Law};
use crate::error::{Error, Result};
use crate::gpu::{buffer, kernel, Gpu};
use crate::solve::{GpuOperator, GpuPcg};
use std::sync::Arc;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("fem", "corot");
pub const SOURCE_STVK: kernel::KernelSource = crate::kernel_source!("fem", "stvk");

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Params {
    pub nn: u32,
    pub ne: u32,
    pub elem_off: u32,
    pub mode: u32,
    pub size: f32,
    pub s_f: f32,
    pub c_m: f32,
    pub c_k: f32,
    pub mc: f32,
    pub kc: f32,
    pub load: f32,
    pub h: f32,
    /// Newton iterations of a step: `rhs −= c_d M (v − v_start)`.
    pub c_d: f32,
    pub _pad: [u32; 3],
}

type Pass = (Arc<wgpu::ComputePipeline>, wgpu::BindGroup);

/// The CG operator `mc M + kc K̂` on the solver's `p → q`.
pub(crate) struct ApplyOp {
    nn: u32,
    pass: Pass,
}

impl GpuOperator for ApplyOp {
    fn dim(&self) -> u32 {
        3 * self.nn
    }
    fn encode_apply(&self, enc: &mut wgpu::CommandEncoder, _x: &wgpu::Buffer, _y: &wgpu::Buffer) {
        kernel::dispatch(
            enc,
            &self.pass.0,
            &[&self.pass.1],
            kernel::grid_1d(self.nn, 256),
            None,
        );
    }
}

pub(crate) struct GpuHex {
    pub gpu: Arc<Gpu>,
    pub nn: u32,
    pub ne: u32,
    pub base: Params,
    pub uni: wgpu::Buffer,
    pub state: wgpu::Buffer,
    pub _rot: wgpu::Buffer,
    pub solver: GpuPcg,
    pub op: ApplyOp,
    rotations: Pass,
    rhs: Pass,
    integrate: Pass,
    stvk: bool,
    /// The step's penalty terms (built at the first contact).
    pub contact: Option<crate::solve::GpuContact>,
    /// The deformed surface, kept up to date after each integration and upload.
    pub surface: Option<super::gpu_surface::GpuSurface>,
    /// Per node `(f_ext, ±mass)` (negative mass: fixed), see [`node_data`].
    node: wgpu::Buffer,
    _keep: Vec<wgpu::Buffer>,
}

/// The node buffer's contents: external force and mass, the mass negated at
/// fixed nodes (the kernels' fixed flag).
fn node_data(m: &HexModel) -> Vec<[f32; 4]> {
    (0..m.mass.len() / 3).map(|n| node_entry(m, n)).collect()
}

fn node_entry(m: &HexModel, n: usize) -> [f32; 4] {
    let mass = m.mass[3 * n] as f32;
    let w = if m.fixed[3 * n] {
        -mass.max(f32::MIN_POSITIVE)
    } else {
        mass
    };
    [
        m.fext[3 * n] as f32,
        m.fext[3 * n + 1] as f32,
        m.fext[3 * n + 2] as f32,
        w,
    ]
}

impl GpuHex {
    pub fn new(gpu: &Arc<Gpu>, m: &HexModel) -> Result<Self> {
        let stvk = m.params.law == Law::StVenantKirchhoff;
        if stvk && m.params.levels > 0 {
            return Err(Error::Model(
                "hexfem: St Venant-Kirchhoff needs levels = 0".into(),
            ));
        }
        let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = Self::create(gpu, m, stvk);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!(
                "hexfem upload: {}",
                e.to_string()
                    .split_whitespace()
                    .collect::<Vec<_>>()
                    .join(" ")
            )));
        }
        out
    }

    fn create(gpu: &Arc<Gpu>, m: &HexModel, stvk: bool) -> Result<Self> {
        let top = m.topology();
        let (nn, ne) = (top.node_count as u32, top.elements.len() as u32);
        // topo = [inc_ptr | incidences | element nodes]
        let mut count = vec![0u32; nn as usize + 1];
        for el in &top.elements {
            for &n in &el.nodes {
                count[n as usize + 1] += 1;
            }
        }
        for i in 0..nn as usize {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut inc = vec![0u32; 8 * ne as usize];
        for (e, el) in top.elements.iter().enumerate() {
            for (k, &n) in el.nodes.iter().enumerate() {
                inc[fill[n as usize] as usize] = (8 * e + k) as u32;
                fill[n as usize] += 1;
            }
        }
        let mut topo = count;
        topo.extend_from_slice(&inc);
        let elem_off = topo.len() as u32;
        for el in &top.elements {
            topo.extend_from_slice(&el.nodes);
        }
        let node = node_data(m);
        let k: Vec<f32> = m.matrices.stiffness.iter().map(|&v| v as f32).collect();
        // state = [u | v | v at the start of the step]
        let mut st: Vec<f32> = m.u.iter().map(|&v| v as f32).collect();
        st.extend(m.v.iter().map(|&v| v as f32));
        st.extend(m.v.iter().map(|&v| v as f32));
        let base = Params {
            nn,
            ne,
            elem_off,
            size: m.size as f32,
            load: 1.0,
            ..Default::default()
        };
        let uni = buffer::uniform(gpu, "hex-params", &base);
        let topo_b = buffer::storage(gpu, "hex-topo", &topo);
        let rot_init: Vec<[f32; 4]> = (0..ne)
            .flat_map(|_| {
                [
                    [1.0, 0.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0, 0.0],
                    [0.0, 0.0, 1.0, 0.0],
                ]
            })
            .collect();
        let rot = buffer::storage(gpu, "hex-rot", &rot_init);
        let state = buffer::storage(gpu, "hex-state", &st);
        let node_b = buffer::storage(gpu, "hex-node", &node);
        let kmat = buffer::storage(gpu, "hex-k", &k);
        let solver = GpuPcg::new(gpu, 3 * nn, 3)?;
        let lame: Vec<[f32; 2]> = top
            .elements
            .iter()
            .map(|el| {
                let v = el.voxels[0] as usize;
                if stvk {
                    [m.material.lambda[v] as f32, m.material.mu[v] as f32]
                } else {
                    [0.0, 0.0]
                }
            })
            .collect();
        let lame_b = buffer::storage(gpu, "hex-lame", &lame);
        let mk_src = |src: &kernel::KernelSource,
                      entry: &str,
                      list: &[(u32, &wgpu::Buffer)]|
         -> Result<Pass> {
            let p = gpu.pipeline(src, entry)?;
            let bg = kernel::bind_at(gpu, &p, 0, list);
            Ok((p, bg))
        };
        let mk = |entry: &str, list: &[(u32, &wgpu::Buffer)]| -> Result<Pass> {
            let p = gpu.pipeline(&SOURCE, entry)?;
            let bg = kernel::bind_at(gpu, &p, 0, list);
            Ok((p, bg))
        };
        let rotations = mk(
            "rotations",
            &[(0, &uni), (1, &topo_b), (2, &rot), (3, &state)],
        )?;
        let (rhs, apply) = if stvk {
            (
                mk_src(
                    &SOURCE_STVK,
                    "rhs",
                    &[
                        (0, &uni),
                        (1, &topo_b),
                        (3, &state),
                        (4, &node_b),
                        (5, &kmat),
                        (6, solver.rhs()),
                        (7, solver.preconditioner()),
                        (8, solver.apply_input()),
                        (10, &lame_b),
                    ],
                )?,
                mk_src(
                    &SOURCE_STVK,
                    "apply",
                    &[
                        (0, &uni),
                        (1, &topo_b),
                        (3, &state),
                        (4, &node_b),
                        (6, solver.apply_output()),
                        (8, solver.apply_input()),
                        (10, &lame_b),
                    ],
                )?,
            )
        } else {
            let rhs = mk(
                "rhs",
                &[
                    (0, &uni),
                    (1, &topo_b),
                    (2, &rot),
                    (3, &state),
                    (4, &node_b),
                    (5, &kmat),
                    (6, solver.rhs()),
                    (7, solver.preconditioner()),
                ],
            )?;
            let apply = mk(
                "apply",
                &[
                    (0, &uni),
                    (1, &topo_b),
                    (2, &rot),
                    (4, &node_b),
                    (5, &kmat),
                    (6, solver.apply_output()),
                    (8, solver.apply_input()),
                ],
            )?;
            (rhs, apply)
        };
        let integrate = mk(
            "integrate",
            &[(0, &uni), (3, &state), (4, &node_b), (9, solver.solution())],
        )?;
        Ok(GpuHex {
            gpu: gpu.clone(),
            nn,
            ne,
            base,
            uni,
            state,
            _rot: rot,
            solver,
            op: ApplyOp { nn, pass: apply },
            rotations,
            rhs,
            integrate,
            stvk,
            contact: None,
            surface: None,
            node: node_b,
            _keep: vec![topo_b, kmat, lame_b],
        })
    }

    /// Writes the host's external forces of `nodes` into the node buffer
    /// (a runtime load changed them; masses and fixed flags are rewritten as they are).
    pub fn upload_forces(&self, m: &HexModel, nodes: &[usize]) {
        for &n in nodes {
            let e = node_entry(m, n);
            self.gpu
                .queue
                .write_buffer(&self.node, 16 * n as u64, bytemuck::cast_slice(&e));
        }
    }

    pub fn set_params(&self, p: &Params) {
        self.gpu
            .queue
            .write_buffer(&self.uni, 0, bytemuck::bytes_of(p));
    }

    /// Records rotations then the right-hand side and preconditioner.
    pub fn encode_linearise(&self, enc: &mut wgpu::CommandEncoder) {
        if !self.stvk {
            kernel::dispatch(
                enc,
                &self.rotations.0,
                &[&self.rotations.1],
                kernel::grid_1d(self.ne, 256),
                None,
            );
        }
        kernel::dispatch(
            enc,
            &self.rhs.0,
            &[&self.rhs.1],
            kernel::grid_1d(self.nn, 256),
            None,
        );
    }

    pub fn encode_integrate(&self, enc: &mut wgpu::CommandEncoder) {
        kernel::dispatch(
            enc,
            &self.integrate.0,
            &[&self.integrate.1],
            kernel::grid_1d(self.nn, 256),
            None,
        );
        // In the step's own command buffer: the surface follows the new `u`.
        if let Some(s) = &self.surface {
            s.encode(enc);
        }
    }

    /// Uploads the step's contact terms (see [`crate::solve::gpu_contact`]):
    /// they read `u`, `v` from the state and add to the right-hand side.
    pub fn upload_contact(
        &mut self,
        terms: &[crate::solve::ContactTerm],
        fixed: &[bool],
    ) -> Result<()> {
        if terms.is_empty() && self.contact.as_ref().is_none_or(|c| c.is_empty()) {
            return Ok(());
        }
        if self.contact.is_none() {
            let target = crate::solve::gpu_contact::ForceTarget {
                u: self.state.clone(),
                v: self.state.clone(),
                out: self.solver.rhs().clone(),
            };
            let off = crate::solve::gpu_contact::Offsets {
                v: 3 * self.nn,
                ..Default::default()
            };
            self.contact = Some(crate::solve::GpuContact::new(
                &self.gpu,
                3 * self.nn as usize,
                vec![target],
                off,
                self.solver.apply_input(),
                self.solver.apply_output(),
            )?);
        }
        self.contact.as_mut().expect("built").upload(terms, fixed)
    }

    /// The contact terms' force pass (after [`Self::encode_linearise`]).
    pub fn encode_contact(&self, enc: &mut wgpu::CommandEncoder) {
        if let Some(c) = &self.contact {
            c.encode_force(enc, 0);
        }
    }

    /// Reads `(u, v)` back.
    pub fn read_state(&self) -> Result<(Vec<f64>, Vec<f64>)> {
        let s: Vec<f32> = buffer::read(&self.gpu, &self.state, 6 * self.nn as usize)?;
        let n = 3 * self.nn as usize;
        Ok((
            s[..n].iter().map(|&v| v as f64).collect(),
            s[n..].iter().map(|&v| v as f64).collect(),
        ))
    }

    pub fn write_state(&self, u: &[f64], v: &[f64]) {
        let mut st: Vec<f32> = u.iter().map(|&x| x as f32).collect();
        st.extend(v.iter().map(|&x| x as f32));
        buffer::write(&self.gpu, &self.state, &st);
        if let Some(s) = &self.surface {
            s.refresh();
        }
    }
}
