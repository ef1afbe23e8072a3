//! Sum / max / min reductions of `f32` arrays by workgroup trees
//! (`shaders/prim/reduce.wgsl`), repeated until one value is left. The result
//! stays in a GPU buffer so solvers never read back inside a loop.
//!
//! ```no_run
//! use voxframe::{gpu::{Gpu, buffer}, prim::reduce::{Reduce, Op}};
//! let gpu = Gpu::new().unwrap();
//! let data: Vec<f32> = (0..1000).map(|i| i as f32).collect();
//! let input = buffer::storage(&gpu, "x", &data);
//! let r = Reduce::new(&gpu, &input, data.len() as u32, Op::Sum).unwrap();
//! assert_eq!(r.run(&gpu).unwrap(), 499500.0);
//! ```

use super::Params4;
use crate::error::Result;
use crate::gpu::{buffer, kernel, Gpu};

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("prim", "reduce");
const PER_GROUP: u32 = 512;

/// Which reduction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    Sum,
    Max,
    Min,
    /// Min over values > 0 (ignores empty voxels); +inf if there is none.
    MinPositive,
}

impl Op {
    fn code(self) -> u32 {
        match self {
            Op::Sum => 0,
            Op::Max => 1,
            Op::Min => 2,
            Op::MinPositive => 3,
        }
    }
}

/// CPU twin, in f64 (the GPU sums pairwise in f32).
pub fn reduce_cpu(x: &[f32], op: Op) -> f64 {
    match op {
        Op::Sum => x.iter().map(|&v| v as f64).sum(),
        Op::Max => x.iter().fold(f64::NEG_INFINITY, |a, &v| a.max(v as f64)),
        Op::Min => x.iter().fold(f64::INFINITY, |a, &v| a.min(v as f64)),
        Op::MinPositive => x
            .iter()
            .filter(|&&v| v > 0.0)
            .fold(f64::INFINITY, |a, &v| a.min(v as f64)),
    }
}

/// A reduction of a fixed-size input buffer, with every pass bound in advance
/// so it can be re-encoded each step at no host cost.
pub struct Reduce {
    pipeline: std::sync::Arc<wgpu::ComputePipeline>,
    passes: Vec<(wgpu::BindGroup, [u32; 3])>,
    _buffers: Vec<wgpu::Buffer>,
    out: wgpu::Buffer,
}

impl Reduce {
    pub fn new(gpu: &Gpu, input: &wgpu::Buffer, n: u32, op: Op) -> Result<Self> {
        let pipeline = gpu.pipeline(&SOURCE, "main")?;
        let mut passes = Vec::new();
        let mut bufs = Vec::new();
        let mut count = n;
        let mut src: Option<usize> = None; // index into bufs, None = input
                                           // After the first pass, min-positive continues as plain min.
        let mut code = op.code();
        loop {
            let groups = count.div_ceil(PER_GROUP).max(1);
            let uni = buffer::uniform(
                gpu,
                "reduce-params",
                &Params4 {
                    n: count,
                    a: code,
                    b: 0,
                    c: 0,
                },
            );
            let dst = buffer::storage_zeroed(gpu, "reduce-partial", groups as usize * 4);
            let s = match src {
                None => input,
                Some(k) => &bufs[k],
            };
            let bg = kernel::bind(gpu, &pipeline, 0, &[&uni, s, &dst]);
            let grid = kernel::grid_1d(groups, 1);
            passes.push((bg, grid));
            bufs.push(uni);
            bufs.push(dst);
            src = Some(bufs.len() - 1);
            if code == 3 {
                code = 2;
            }
            if groups == 1 {
                break;
            }
            count = groups;
        }
        let out = bufs.pop().unwrap();
        Ok(Reduce {
            pipeline,
            passes,
            _buffers: bufs,
            out,
        })
    }

    /// Records the passes; the result lands in element 0 of [`Self::output`].
    pub fn encode(&self, enc: &mut wgpu::CommandEncoder) {
        for (bg, grid) in &self.passes {
            kernel::dispatch(enc, &self.pipeline, &[bg], *grid, None);
        }
    }

    /// The one-element result buffer.
    pub fn output(&self) -> &wgpu::Buffer {
        &self.out
    }

    /// Encodes, submits and reads back the result.
    pub fn run(&self, gpu: &Gpu) -> Result<f32> {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.encode(&mut enc);
        gpu.queue.submit([enc.finish()]);
        Ok(buffer::read::<f32>(gpu, &self.out, 1)?[0])
    }
}
