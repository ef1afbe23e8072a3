//! Kernel harness: one WGSL file per kernel, pipelines built once (cached in
//! [`Gpu`]), bind groups from a list of buffers, and dispatch sizes that stay
//! within 65535 workgroups per dimension.
//!
//! Linear kernels are dispatched on a 2-D grid of workgroups when the item count
//! needs more than 65535 groups. In WGSL the item index is then
//! `gid.x + gid.y * nwg.x * WG` (with `@builtin(num_workgroups) nwg`), and threads
//! past the item count return.

use super::timing::GpuTimer;
use super::Gpu;
use crate::error::Result;

/// A kernel's source, embedded at build time from `shaders/<stage>/<name>.wgsl`.
#[derive(Clone, Copy, Debug)]
pub struct KernelSource {
    /// `"<stage>/<name>"`, also the pipeline cache key.
    pub name: &'static str,
    pub wgsl: &'static str,
}

/// `kernel_source!("prim", "reduce")` embeds `shaders/prim/reduce.wgsl`.
#[macro_export]
macro_rules! kernel_source {
    ($stage:literal, $name:literal) => {
        $crate::gpu::kernel::KernelSource {
            name: concat!($stage, "/", $name),
            wgsl: include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/shaders/",
                $stage,
                "/",
                $name,
                ".wgsl"
            )),
        }
    };
}

/// Largest workgroup count per dimension (WebGPU default limit).
pub const MAX_GROUPS: u32 = 65535;

/// Workgroup grid covering `items` threads with workgroups of `wg` threads.
pub fn grid_1d(items: u32, wg: u32) -> [u32; 3] {
    let groups = items.div_ceil(wg).max(1);
    if groups <= MAX_GROUPS {
        [groups, 1, 1]
    } else {
        [MAX_GROUPS, groups.div_ceil(MAX_GROUPS), 1]
    }
}

/// A bind group whose binding `k` is `buffers[k]`, for group `group` of `pipeline`.
///
/// Pipelines use automatic layouts, which contain only the bindings the entry
/// point actually uses: for entry points that skip some, use [`bind_at`].
pub fn bind(
    gpu: &Gpu,
    pipeline: &wgpu::ComputePipeline,
    group: u32,
    buffers: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    let list: Vec<(u32, &wgpu::Buffer)> = buffers
        .iter()
        .enumerate()
        .map(|(k, b)| (k as u32, *b))
        .collect();
    bind_at(gpu, pipeline, group, &list)
}

/// A bind group from explicit `(binding, buffer)` pairs.
pub fn bind_at(
    gpu: &Gpu,
    pipeline: &wgpu::ComputePipeline,
    group: u32,
    buffers: &[(u32, &wgpu::Buffer)],
) -> wgpu::BindGroup {
    let layout = pipeline.get_bind_group_layout(group);
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .map(|(k, b)| wgpu::BindGroupEntry {
            binding: *k,
            resource: b.as_entire_binding(),
        })
        .collect();
    gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &layout,
        entries: &entries,
    })
}

/// One binding of [`bind_slab`].
#[derive(Clone, Copy)]
pub enum Slot<'a> {
    /// The whole buffer (uniforms, counters, 4-byte per-voxel buffers).
    Whole(&'a wgpu::Buffer),
    /// The slab's range of a per-voxel buffer of this many bytes per voxel.
    Voxels(&'a wgpu::Buffer, u64),
}

/// A bind group of `(binding, slot)` pairs for one z-slab ([`super::slab`]).
pub fn bind_slab(
    gpu: &Gpu,
    pipeline: &wgpu::ComputePipeline,
    group: u32,
    slots: &[(u32, Slot)],
    slab: &super::slab::Slab,
) -> wgpu::BindGroup {
    let layout = pipeline.get_bind_group_layout(group);
    let entries: Vec<wgpu::BindGroupEntry> = slots
        .iter()
        .map(|(k, s)| {
            let resource = match s {
                Slot::Whole(b) => b.as_entire_binding(),
                Slot::Voxels(b, stride) => {
                    let (off, len) = slab.bytes(*stride);
                    // Tiny maps round their buffers up (16 bytes); never past the end.
                    let len = len.min(b.size().saturating_sub(off));
                    match std::num::NonZeroU64::new(len) {
                        Some(size) if off > 0 || len < b.size() => {
                            wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                                buffer: b,
                                offset: off,
                                size: Some(size),
                            })
                        }
                        _ => b.as_entire_binding(),
                    }
                }
            };
            wgpu::BindGroupEntry {
                binding: *k,
                resource,
            }
        })
        .collect();
    gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &layout,
        entries: &entries,
    })
}

/// Records one compute pass with one dispatch into `enc`; timed if `timer` is given
/// and the adapter has timestamps.
pub fn dispatch(
    enc: &mut wgpu::CommandEncoder,
    pipeline: &wgpu::ComputePipeline,
    groups: &[&wgpu::BindGroup],
    grid: [u32; 3],
    timer: Option<(&mut GpuTimer, &str)>,
) {
    let writes = timer.and_then(|(t, label)| t.pass_writes(label));
    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: None,
        timestamp_writes: writes,
    });
    pass.set_pipeline(pipeline);
    for (i, g) in groups.iter().enumerate() {
        pass.set_bind_group(i as u32, *g, &[]);
    }
    pass.dispatch_workgroups(grid[0], grid[1], grid[2]);
    super::counters::dispatched();
}

/// Convenience: build-or-fetch the pipeline, bind `buffers` as group 0, dispatch
/// over `items` threads of `wg`, submit and return (does not wait).
pub fn run_1d(
    gpu: &Gpu,
    src: &KernelSource,
    entry: &str,
    buffers: &[&wgpu::Buffer],
    items: u32,
    wg: u32,
) -> Result<()> {
    let p = gpu.pipeline(src, entry)?;
    let bg = bind(gpu, &p, 0, buffers);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    dispatch(&mut enc, &p, &[&bg], grid_1d(items, wg), None);
    gpu.queue.submit([enc.finish()]);
    Ok(())
}
