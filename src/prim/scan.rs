//! Exclusive prefix sum of `u32` (`shaders/prim/scan.wgsl`): blocks of 512
//! scanned in shared memory, block totals scanned recursively, offsets added
//! back. The grand total stays on the GPU ([`Scan::total`]) for compaction.
//!
//! ```no_run
//! use voxframe::{gpu::{Gpu, buffer}, prim::scan::Scan};
//! let gpu = Gpu::new().unwrap();
//! let flags = vec![1u32; 1000];
//! let input = buffer::storage(&gpu, "flags", &flags);
//! let s = Scan::new(&gpu, &input, 1000).unwrap();
//! let (offsets, total) = s.run(&gpu).unwrap();
//! assert_eq!(offsets[999], 999);
//! assert_eq!(total, 1000);
//! ```

use super::Params4;
use crate::error::Result;
use crate::gpu::{buffer, kernel, Gpu};
use std::sync::Arc;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("prim", "scan");
const BLOCK: u32 = 512;

/// CPU twin: exclusive prefix sum and total.
pub fn scan_cpu(x: &[u32]) -> (Vec<u32>, u32) {
    let mut acc = 0u32;
    let out = x
        .iter()
        .map(|&v| {
            let o = acc;
            acc = acc.wrapping_add(v);
            o
        })
        .collect();
    (out, acc)
}

struct Level {
    scan_bg: wgpu::BindGroup,
    add_bg: wgpu::BindGroup,
    grid: [u32; 3],
}

/// A prepared scan of a fixed-size input buffer into [`Scan::output`].
pub struct Scan {
    scan: Arc<wgpu::ComputePipeline>,
    add: Arc<wgpu::ComputePipeline>,
    levels: Vec<Level>,
    bufs: Vec<wgpu::Buffer>,
    out: wgpu::Buffer,
    total: usize,
    n: u32,
}

impl Scan {
    pub fn new(gpu: &Gpu, input: &wgpu::Buffer, n: u32) -> Result<Self> {
        let scan = gpu.pipeline(&SOURCE, "scan_blocks")?;
        let add = gpu.pipeline(&SOURCE, "add_offsets")?;
        let mut bufs: Vec<wgpu::Buffer> = Vec::new();
        let mut levels = Vec::new();
        let out = buffer::storage_zeroed(gpu, "scan-out", n.max(1) as usize * 4);
        // Level l scans src_l (input, then the previous level's sums) into dst_l.
        let mut count = n.max(1);
        let mut src_idx: Option<usize> = None;
        let mut dst_idx: Option<usize> = None; // None = out
        let total;
        loop {
            let blocks = count.div_ceil(BLOCK);
            let uni = buffer::uniform(
                gpu,
                "scan-params",
                &Params4 {
                    n: count,
                    ..Default::default()
                },
            );
            let sums = buffer::storage_zeroed(gpu, "scan-sums", blocks as usize * 4);
            // add_offsets reads the *scanned* sums: the next level's dst.
            let scanned_sums =
                buffer::storage_zeroed(gpu, "scan-sums-scanned", blocks as usize * 4);
            let (scan_bg, add_bg) = {
                let src = src_idx.map_or(input, |k| &bufs[k]);
                let dst = dst_idx.map_or(&out, |k| &bufs[k]);
                (
                    kernel::bind(gpu, &scan, 0, &[&uni, src, dst, &sums]),
                    kernel::bind_at(gpu, &add, 0, &[(0, &uni), (2, dst), (3, &scanned_sums)]),
                )
            };
            bufs.push(uni);
            bufs.push(sums);
            let sums_i = bufs.len() - 1;
            bufs.push(scanned_sums);
            let ss_i = bufs.len() - 1;
            levels.push(Level {
                scan_bg,
                add_bg,
                grid: kernel::grid_1d(blocks, 1),
            });
            if blocks == 1 {
                // One block: its total is the grand total and its offset is 0.
                total = sums_i;
                break;
            }
            src_idx = Some(sums_i);
            dst_idx = Some(ss_i);
            count = blocks;
        }
        Ok(Scan {
            scan,
            add,
            levels,
            bufs,
            out,
            total,
            n,
        })
    }

    /// Records the scan into `enc`.
    pub fn encode(&self, enc: &mut wgpu::CommandEncoder) {
        for l in &self.levels {
            kernel::dispatch(enc, &self.scan, &[&l.scan_bg], l.grid, None);
        }
        // Top level needs no offsets (its scanned-sums buffer stays zero).
        for l in self.levels.iter().rev().skip(1) {
            kernel::dispatch(enc, &self.add, &[&l.add_bg], l.grid, None);
        }
    }

    /// The exclusive prefix sums.
    pub fn output(&self) -> &wgpu::Buffer {
        &self.out
    }

    /// Element 0 holds the sum of all inputs.
    pub fn total(&self) -> &wgpu::Buffer {
        &self.bufs[self.total]
    }

    /// Encodes, submits and reads back (offsets, total).
    pub fn run(&self, gpu: &Gpu) -> Result<(Vec<u32>, u32)> {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.encode(&mut enc);
        gpu.queue.submit([enc.finish()]);
        let out = buffer::read::<u32>(gpu, &self.out, self.n as usize)?;
        let total = buffer::read::<u32>(gpu, self.total(), 1)?[0];
        Ok((out, total))
    }
}
