//! Sparse matrix-vector product on the GPU (`shaders/solve/spmv.wgsl`): the GPU
//! twin of [`Csr`]'s [`LinearOperator`](super::LinearOperator) and a ready
//! [`GpuOperator`] for assembled systems (e.g. coarse FEM levels).

use super::cg::Csr;
use super::gpu_cg::GpuOperator;
use crate::error::{Error, Result};
use crate::gpu::{buffer, kernel, Gpu};
use crate::prim::Params4;
use std::sync::Arc;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("solve", "spmv");

/// A CSR matrix on the GPU, bound once to fixed input and output buffers.
pub struct GpuCsr {
    n: u32,
    pipeline: Arc<wgpu::ComputePipeline>,
    bind: wgpu::BindGroup,
    _bufs: [wgpu::Buffer; 4],
}

impl GpuCsr {
    /// Uploads `a` (as f32) and binds `y = A x` to `x`, `y` (e.g. a solver's
    /// `apply_input()` / `apply_output()`).
    pub fn new(gpu: &Gpu, a: &Csr, x: &wgpu::Buffer, y: &wgpu::Buffer) -> Result<Self> {
        if a.row_ptr.len() != a.n + 1 || a.col.len() != a.val.len() {
            return Err(Error::Model("csr: inconsistent arrays".into()));
        }
        let n = a.n as u32;
        let uni = buffer::uniform(
            gpu,
            "spmv-params",
            &Params4 {
                n,
                ..Default::default()
            },
        );
        let rp = buffer::storage(gpu, "csr-rows", &a.row_ptr);
        let col = buffer::storage(gpu, "csr-cols", &a.col);
        let v: Vec<f32> = a.val.iter().map(|&v| v as f32).collect();
        let val = buffer::storage(gpu, "csr-vals", &v);
        let pipeline = gpu.pipeline(&SOURCE, "main")?;
        let bind = kernel::bind(gpu, &pipeline, 0, &[&uni, &rp, &col, &val, x, y]);
        Ok(GpuCsr {
            n,
            pipeline,
            bind,
            _bufs: [uni, rp, col, val],
        })
    }
}

impl GpuOperator for GpuCsr {
    fn dim(&self) -> u32 {
        self.n
    }
    /// Uses the buffers bound at construction (`x`, `y` must be those).
    fn encode_apply(&self, enc: &mut wgpu::CommandEncoder, _x: &wgpu::Buffer, _y: &wgpu::Buffer) {
        kernel::dispatch(
            enc,
            &self.pipeline,
            &[&self.bind],
            kernel::grid_1d(self.n, 256),
            None,
        );
    }
}
