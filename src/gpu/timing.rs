//! Per-pass GPU timing with timestamp queries, when the adapter has them.
//! Without them every call is a no-op and [`GpuTimer::read`] returns nothing,
//! so callers time on the host instead.

use super::{buffer, Gpu};
use crate::error::Result;

/// Collects begin/end timestamps of labelled compute passes.
pub struct GpuTimer {
    set: Option<wgpu::QuerySet>,
    resolve: Option<wgpu::Buffer>,
    capacity: u32,
    labels: Vec<String>,
    period_ns: f32,
}

impl GpuTimer {
    /// A timer for up to `passes` passes; inert when timestamps are unavailable.
    pub fn new(gpu: &Gpu, passes: u32) -> Self {
        let capacity = passes.clamp(1, 2048);
        let (set, resolve) = if gpu.caps.timestamps {
            let set = gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("timer"),
                ty: wgpu::QueryType::Timestamp,
                count: capacity * 2,
            });
            let resolve = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timer-resolve"),
                size: capacity as u64 * 16,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            (Some(set), Some(resolve))
        } else {
            (None, None)
        };
        GpuTimer {
            set,
            resolve,
            capacity,
            labels: Vec::new(),
            period_ns: gpu.queue.get_timestamp_period(),
        }
    }

    pub fn enabled(&self) -> bool {
        self.set.is_some()
    }

    /// Timestamp writes for the next pass, or `None` when disabled or full.
    pub fn pass_writes(&mut self, label: &str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let set = self.set.as_ref()?;
        let k = self.labels.len() as u32;
        if k >= self.capacity {
            return None;
        }
        self.labels.push(label.to_string());
        Some(wgpu::ComputePassTimestampWrites {
            query_set: set,
            beginning_of_pass_write_index: Some(2 * k),
            end_of_pass_write_index: Some(2 * k + 1),
        })
    }

    /// Resolves and reads the timings, in milliseconds per pass, then resets.
    pub fn read(&mut self, gpu: &Gpu) -> Result<Vec<(String, f64)>> {
        let (Some(set), Some(resolve)) = (&self.set, &self.resolve) else {
            return Ok(Vec::new());
        };
        let n = self.labels.len() as u32;
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.resolve_query_set(set, 0..2 * n, resolve, 0);
        gpu.queue.submit([enc.finish()]);
        let ticks: Vec<u64> = buffer::read(gpu, resolve, 2 * n as usize)?;
        let out = self
            .labels
            .drain(..)
            .enumerate()
            .map(|(k, l)| {
                let dt = ticks[2 * k + 1].saturating_sub(ticks[2 * k]);
                (l, dt as f64 * self.period_ns as f64 * 1e-6)
            })
            .collect();
        Ok(out)
    }
}
