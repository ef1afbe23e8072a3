//! Buffers and readback: every upload and download goes through here.
//!
//! Readback copies into a `MAP_READ` staging buffer, maps it and waits; callers
//! read back only what the user asked for, never inside a per-step loop.

use super::{counters, Gpu};
use crate::error::{Error, Result};
use wgpu::util::DeviceExt;

/// Usage of every storage buffer: bindable, copyable both ways.
pub const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);

/// wgpu refuses zero-sized bindings; empty inputs get a small dummy buffer.
const MIN_BYTES: usize = 16;

/// A storage buffer initialised with `data`.
pub fn storage<T: bytemuck::Pod>(gpu: &Gpu, label: &str, data: &[T]) -> wgpu::Buffer {
    let bytes: &[u8] = bytemuck::cast_slice(data);
    counters::allocated(bytes.len().max(MIN_BYTES) as u64);
    if bytes.len() < MIN_BYTES {
        let mut padded = bytes.to_vec();
        padded.resize(MIN_BYTES, 0);
        return gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: &padded,
                usage: STORAGE,
            });
    }
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytes,
            usage: STORAGE,
        })
}

/// A zero-filled storage buffer of `bytes` bytes (rounded up to 16).
pub fn storage_zeroed(gpu: &Gpu, label: &str, bytes: usize) -> wgpu::Buffer {
    let size = bytes.max(MIN_BYTES).next_multiple_of(4) as u64;
    counters::allocated(size);
    gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: STORAGE,
        mapped_at_creation: false,
    })
}

/// [`storage_zeroed`] also usable as `extra` (e.g. `VERTEX`, so that a render
/// pass draws a kernel's output without a copy).
pub fn storage_zeroed_with(
    gpu: &Gpu,
    label: &str,
    bytes: usize,
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    let size = bytes.max(MIN_BYTES).next_multiple_of(4) as u64;
    counters::allocated(size);
    gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: STORAGE | extra,
        mapped_at_creation: false,
    })
}

/// A uniform buffer holding one `T` (T must respect WGSL uniform layout).
pub fn uniform<T: bytemuck::Pod>(gpu: &Gpu, label: &str, value: &T) -> wgpu::Buffer {
    let mut bytes = bytemuck::bytes_of(value).to_vec();
    bytes.resize(bytes.len().max(MIN_BYTES).next_multiple_of(16), 0);
    counters::allocated(bytes.len() as u64);
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: &bytes,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        })
}

/// Overwrites the start of `buf` with `data` (queued; ordered before later submits).
pub fn write<T: bytemuck::Pod>(gpu: &Gpu, buf: &wgpu::Buffer, data: &[T]) {
    if !data.is_empty() {
        gpu.queue.write_buffer(buf, 0, bytemuck::cast_slice(data));
    }
}

/// Reads the first `count` elements of `buf` back to the host (blocking).
pub fn read<T: bytemuck::Pod>(gpu: &Gpu, buf: &wgpu::Buffer, count: usize) -> Result<Vec<T>> {
    let bytes = (count * std::mem::size_of::<T>()) as u64;
    if bytes == 0 {
        return Ok(Vec::new());
    }
    if bytes > buf.size() {
        return Err(Error::Gpu(format!(
            "readback of {bytes} bytes from a {}-byte buffer",
            buf.size()
        )));
    }
    let size = bytes.next_multiple_of(4);
    // Reuse the last staging buffer when it is large enough (readbacks are
    // blocking, so one at a time per device; a concurrent one makes its own).
    let cached = gpu
        .staging
        .lock()
        .ok()
        .and_then(|mut s| s.take())
        .filter(|b| b.size() >= size);
    let staging = cached.unwrap_or_else(|| {
        gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size: size.next_power_of_two().max(256),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    });
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(buf, 0, &staging, 0, size);
    gpu.queue.submit([enc.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    staging.map_async(wgpu::MapMode::Read, ..size, move |r| {
        let _ = tx.send(r);
    });
    gpu.wait()?;
    rx.recv()
        .map_err(|e| Error::Gpu(format!("map: {e}")))?
        .map_err(|e| Error::Gpu(format!("map: {e}")))?;
    let out = {
        let view = staging
            .get_mapped_range(..size)
            .map_err(|e| Error::Gpu(format!("map: {e}")))?;
        bytemuck::pod_collect_to_vec::<u8, T>(&view[..bytes as usize])
    };
    staging.unmap();
    if let Ok(mut s) = gpu.staging.lock() {
        *s = Some(staging);
    }
    counters::read_back(bytes);
    Ok(out)
}

/// A buffer initialised with `data` for a non-storage use (vertex buffers of the
/// offscreen renderer), also copyable both ways.
pub fn with_usage<T: bytemuck::Pod>(
    gpu: &Gpu,
    label: &str,
    data: &[T],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    let mut bytes = bytemuck::cast_slice::<T, u8>(data).to_vec();
    bytes.resize(bytes.len().max(MIN_BYTES).next_multiple_of(4), 0);
    counters::allocated(bytes.len() as u64);
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: &bytes,
            usage: usage | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        })
}
