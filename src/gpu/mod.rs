//! GPU context: adapter choice, device creation, feature detection.
//!
//! This is the one place (with [`buffer`] and [`kernel`]) that touches wgpu's
//! device/queue API, which changes between wgpu versions.
//!
//! Adapter choice: `WGPU_BACKEND` (e.g. `vulkan`, `gl`) restricts the backends,
//! `WGPU_ADAPTER_NAME` picks an adapter whose name contains the string; otherwise
//! hardware adapters (discrete, then integrated) are preferred over software ones
//! (lavapipe, llvmpipe).
//!
//! ```no_run
//! let gpu = voxframe::gpu::Gpu::new().expect("no adapter");
//! println!("{} on {}", gpu.info.name, gpu.backend_name());
//! ```

pub mod buffer;
pub mod compose;
pub mod counters;
pub mod kernel;
pub mod slab;
pub mod timing;

use crate::error::{Error, Result};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Optional capabilities, detected and used when present, never required.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Capabilities {
    pub timestamps: bool,
    pub f64: bool,
    pub subgroups: bool,
}

/// A device and queue with the adapter's description and a pipeline cache.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pub caps: Capabilities,
    pipelines: Mutex<HashMap<String, Arc<wgpu::ComputePipeline>>>,
    /// The readback staging buffer, reused while large enough.
    pub(crate) staging: Mutex<Option<wgpu::Buffer>>,
    /// First uncaptured error (see [`Gpu::take_error`]).
    errors: Arc<Mutex<Option<String>>>,
}

/// One adapter as `voxframe info` lists it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    /// A rasteriser on the CPU (lavapipe, llvmpipe, ...).
    pub software: bool,
}

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::from_env().unwrap_or(
        wgpu::Backends::VULKAN | wgpu::Backends::GL | wgpu::Backends::METAL | wgpu::Backends::DX12,
    );
    desc.flags = wgpu::InstanceFlags::empty().with_env();
    wgpu::Instance::new(desc)
}

fn rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// Vulkan before GL at equal device type: lavapipe has f64 and subgroups.
fn backend_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    }
}

/// Lists every adapter wgpu finds, honouring `WGPU_BACKEND`.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let inst = instance();
    pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()))
        .into_iter()
        .map(|a| summarize(&a.get_info()))
        .collect()
}

/// The least a device must allow for every voxframe kernel to run: the most
/// storage buffers one kernel binds (15, `shaders/frames/euler.wgsl`), 256
/// invocations and 16 KiB of memory per workgroup (the tiled distance
/// kernels), 65535 workgroups per dimension, 4 bind groups. Storage-binding
/// and buffer sizes are the adapter's own: larger maps bind in z-slabs.
pub fn minimum_limits() -> wgpu::Limits {
    let mut l = wgpu::Limits::downlevel_defaults();
    l.max_storage_buffers_per_shader_stage = 15;
    l.max_compute_invocations_per_workgroup = 256;
    l.max_compute_workgroup_size_x = 256;
    l.max_compute_workgroup_storage_size = 16384;
    l.max_compute_workgroups_per_dimension = 65535;
    l.max_bind_groups = 4;
    // Sizes are checked where buffers are made: large maps bind in z-slabs
    // (`slab`) and the rest fail with one line (`Gpu::check_binding`).
    l.max_storage_buffer_binding_size = 1024;
    l.max_buffer_size = 1024;
    l
}

/// The limits voxframe asks for when it creates a device on an adapter with
/// limits `adapter` (what an embedding application should request too): the
/// adapter's own storage-binding and buffer sizes (capped at `max_binding`
/// when given), up to 16 storage buffers per stage, and [`minimum_limits`]
/// elsewhere.
pub fn required_limits(adapter: &wgpu::Limits, max_binding: Option<u64>) -> wgpu::Limits {
    let alim = adapter;
    let mut limits = wgpu::Limits::downlevel_defaults();
    limits.max_storage_buffers_per_shader_stage = alim.max_storage_buffers_per_shader_stage.min(16);
    limits.max_storage_buffer_binding_size = match max_binding {
        Some(m) => alim.max_storage_buffer_binding_size.min(m),
        None => alim.max_storage_buffer_binding_size,
    };
    limits.max_buffer_size = alim.max_buffer_size;
    limits.max_compute_workgroup_storage_size = alim.max_compute_workgroup_storage_size.min(32768);
    limits.max_compute_invocations_per_workgroup =
        alim.max_compute_invocations_per_workgroup.min(256);
    limits.max_compute_workgroup_size_x = alim.max_compute_workgroup_size_x.min(256);
    limits.max_compute_workgroup_size_y = alim.max_compute_workgroup_size_y.min(256);
    limits.max_compute_workgroups_per_dimension =
        alim.max_compute_workgroups_per_dimension.min(65535);
    limits.max_texture_dimension_2d = alim.max_texture_dimension_2d.min(8192);
    limits.max_storage_textures_per_shader_stage =
        alim.max_storage_textures_per_shader_stage.min(4);
    limits.max_bind_groups = alim.max_bind_groups.min(4);
    limits
}

/// lavapipe, llvmpipe, SwiftShader, WARP: rasterisers on the CPU, slower here
/// than the plain Rust path.
pub fn is_software_adapter(i: &wgpu::AdapterInfo) -> bool {
    let n = i.name.to_lowercase();
    i.device_type == wgpu::DeviceType::Cpu
        || ["llvmpipe", "lavapipe", "swiftshader", "warp"]
            .iter()
            .any(|s| n.contains(s))
}

fn summarize(i: &wgpu::AdapterInfo) -> AdapterSummary {
    AdapterSummary {
        name: i.name.clone(),
        backend: format!("{:?}", i.backend),
        device_type: format!("{:?}", i.device_type),
        driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
        software: is_software_adapter(i),
    }
}

impl Gpu {
    /// Picks an adapter (see module docs) and creates a device on it.
    pub fn new() -> Result<Self> {
        Self::with_binding_limit(None)
    }

    /// [`Gpu::new`] whose device binds at most `max_binding` bytes per storage
    /// buffer (capped at the adapter's own limit): wgpu then enforces it, so
    /// tests run the z-slab path ([`slab`]) on small maps.
    pub fn with_binding_limit(max_binding: Option<u64>) -> Result<Self> {
        Self::pick(max_binding, false)
    }

    /// [`Gpu::new`] restricted to hardware adapters (what `--backend auto` takes).
    pub fn hardware() -> Result<Self> {
        Self::pick(None, true)
    }

    fn pick(max_binding: Option<u64>, hardware_only: bool) -> Result<Self> {
        let inst = instance();
        let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
            let want = want.to_lowercase();
            adapters.retain(|a| a.get_info().name.to_lowercase().contains(&want));
            if adapters.is_empty() {
                return Err(Error::Gpu(format!(
                    "no adapter matches WGPU_ADAPTER_NAME={want}"
                )));
            }
        }
        if hardware_only {
            adapters.retain(|a| !is_software_adapter(&a.get_info()));
            if adapters.is_empty() {
                return Err(Error::Gpu("no hardware adapter".into()));
            }
        }
        adapters.sort_by_key(|a| {
            let i = a.get_info();
            (rank(i.device_type), backend_rank(i.backend))
        });
        let mut last_err =
            String::from("no adapter found (install mesa-vulkan-drivers for lavapipe)");
        for adapter in adapters {
            match Self::open(&adapter, max_binding) {
                Ok(g) => return Ok(g),
                Err(e) => last_err = e.to_string(),
            }
        }
        Err(Error::Gpu(last_err))
    }

    fn open(adapter: &wgpu::Adapter, max_binding: Option<u64>) -> Result<Self> {
        let info = adapter.get_info();
        let feats = adapter.features();
        let mut want = wgpu::Features::empty();
        for f in [
            wgpu::Features::TIMESTAMP_QUERY,
            wgpu::Features::SHADER_F64,
            wgpu::Features::SUBGROUP,
        ] {
            if feats.contains(f) {
                want |= f;
            }
        }
        let limits = required_limits(&adapter.limits(), max_binding);
        let desc = wgpu::DeviceDescriptor {
            label: Some("voxframe"),
            required_features: want,
            required_limits: limits,
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| Error::Gpu(format!("{}: {e}", info.name)))?;
        // Our own device: its errors are ours to catch. The first one is kept
        // for `take_error`, so a run ends with one line instead of going on.
        let errors: Arc<Mutex<Option<String>>> = Arc::default();
        let slot = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let msg = one_line(&e);
            eprintln!("voxframe: gpu error: {msg}");
            if let Ok(mut s) = slot.lock() {
                s.get_or_insert(msg);
            }
        }));
        let mut g = Self::from_device(device, queue, info)?;
        g.errors = errors;
        Ok(g)
    }

    /// Wraps an embedding application's device and queue. `info` describes the
    /// adapter they came from (`adapter.get_info()`); features are read from the
    /// device. The application's error handling is left alone (no uncaptured-
    /// error handler is installed; [`Gpu::take_error`] then reports nothing).
    ///
    /// The device must have been created with at least [`required_limits`]
    /// (15 storage buffers per stage, 256 invocations per workgroup, 16 KiB of
    /// workgroup memory, ...); one that lacks them is refused with one line.
    /// Optional features (`TIMESTAMP_QUERY`, `SHADER_F64`, `SUBGROUP`) are used
    /// when the device has them.
    ///
    /// ```no_run
    /// fn wrap(adapter: &wgpu::Adapter) -> voxframe::error::Result<voxframe::gpu::Gpu> {
    ///     let desc = wgpu::DeviceDescriptor {
    ///         required_limits: voxframe::gpu::required_limits(&adapter.limits(), None),
    ///         ..Default::default()
    ///     };
    ///     let (device, queue) = pollster::block_on(adapter.request_device(&desc)).unwrap();
    ///     voxframe::gpu::Gpu::from_device(device, queue, adapter.get_info())
    /// }
    /// ```
    pub fn from_device(
        device: wgpu::Device,
        queue: wgpu::Queue,
        info: wgpu::AdapterInfo,
    ) -> Result<Self> {
        let have = device.limits();
        let mut fails = Vec::new();
        minimum_limits().check_limits_with_fail_fn(&have, false, |name, need, got| {
            fails.push(format!("{name} {got} < {need}"));
        });
        if !fails.is_empty() {
            return Err(Error::Gpu(format!(
                "{}: the device lacks limits voxframe needs: {} (create it with voxframe::gpu::required_limits)",
                info.name,
                fails.join(", ")
            )));
        }
        let f = device.features();
        let caps = Capabilities {
            timestamps: f.contains(wgpu::Features::TIMESTAMP_QUERY),
            f64: f.contains(wgpu::Features::SHADER_F64),
            subgroups: f.contains(wgpu::Features::SUBGROUP),
        };
        Ok(Gpu {
            limits: have,
            device,
            queue,
            info,
            caps,
            pipelines: Mutex::new(HashMap::new()),
            staging: Mutex::new(None),
            errors: Arc::default(),
        })
    }

    /// The first uncaptured GPU error since the last call (validation, out of
    /// memory, device lost), on devices voxframe created itself.
    pub fn take_error(&self) -> Option<String> {
        self.errors.lock().ok().and_then(|mut s| s.take())
    }

    /// "Vulkan", "Gl", ...
    pub fn backend_name(&self) -> String {
        format!("{:?}", self.info.backend)
    }

    /// True on CPU-emulated adapters (lavapipe, llvmpipe): their timings are not GPU timings.
    pub fn is_software(&self) -> bool {
        is_software_adapter(&self.info)
    }

    pub fn summary(&self) -> AdapterSummary {
        summarize(&self.info)
    }

    /// A clear error when a buffer of `bytes` cannot be bound as storage on
    /// this adapter (lavapipe: 128 MiB), instead of a validation error and
    /// garbage results. `what` names the buffer in the message.
    pub fn check_binding(&self, bytes: u64, what: &str) -> Result<()> {
        let max = self.limits.max_storage_buffer_binding_size;
        if bytes > max {
            return Err(Error::Gpu(format!(
                "{what}: a {} storage buffer is needed and this adapter binds at most \
                 {} (use the CPU path, --backend cpu, or a smaller map)",
                size(bytes),
                size(max)
            )));
        }
        Ok(())
    }

    /// Z-slabs ([`slab::plan`]) for a stage over a `dims` grid whose sliced
    /// per-voxel buffers take at most `stride` bytes per voxel; a one-line
    /// error (naming `what`) when the buffers or one slab cannot be had here.
    pub fn slabs(&self, dims: [usize; 3], stride: u64, what: &str) -> Result<Vec<slab::Slab>> {
        let n = (dims[0] * dims[1] * dims[2]) as u64;
        let max_buf = self.limits.max_buffer_size;
        if n * stride > max_buf {
            return Err(Error::Gpu(format!(
                "{what}: a {} buffer is needed and this adapter allocates at most {} \
                 (use the CPU path, --backend cpu, or a smaller map)",
                size(n * stride),
                size(max_buf)
            )));
        }
        // The 4-byte per-voxel buffers (compliance, flags, pins) are bound whole.
        self.check_binding(n * 4, "the per-voxel flags")?;
        let d = [dims[0] as u32, dims[1] as u32, dims[2] as u32];
        slab::plan(
            d,
            stride,
            self.limits.max_storage_buffer_binding_size,
            self.limits.min_storage_buffer_offset_alignment as u64,
        )
        .map_err(|e| {
            Error::Gpu(format!(
                "{what}: {e}, and this adapter binds at most {} (use the CPU path, --backend cpu)",
                size(self.limits.max_storage_buffer_binding_size)
            ))
        })
    }

    /// Builds a compute pipeline once per `(name, entry)` and returns the cached one after.
    pub fn pipeline(
        &self,
        k: &kernel::KernelSource,
        entry: &str,
    ) -> Result<Arc<wgpu::ComputePipeline>> {
        let key = format!("{}::{entry}", k.name);
        if let Some(p) = self.pipelines.lock().unwrap().get(&key) {
            return Ok(p.clone());
        }
        let wgsl = compose::compose(k.name, k.wgsl)?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(k.name),
                source: wgpu::ShaderSource::Wgsl(wgsl.into()),
            });
        let p = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&key),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!("pipeline {key}: {}", one_line(&e))));
        }
        let p = Arc::new(p);
        self.pipelines.lock().unwrap().insert(key, p.clone());
        Ok(p)
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Gpu(format!("poll: {e}")))
    }
}

/// `bytes` in MiB (rounded up), or KiB below 1 MiB.
fn size(bytes: u64) -> String {
    if bytes >= 1 << 20 {
        format!("{} MiB", bytes.div_ceil(1 << 20))
    } else {
        format!("{} KiB", bytes.div_ceil(1 << 10))
    }
}

/// A wgpu error with its source chain, folded onto one line.
fn one_line(e: &wgpu::Error) -> String {
    use std::error::Error as _;
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(x) = src {
        s.push_str(": ");
        s.push_str(&x.to_string());
        src = x.source();
    }
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Where a stage runs: the plain Rust reference or a GPU.
#[derive(Clone)]
pub enum Exec {
    Cpu,
    Gpu(Arc<Gpu>),
}

/// The user's choice (`--backend`).
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Deserialize,
    serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A hardware adapter when one exists, else the CPU path (see [`Exec::choose`]).
    #[default]
    Auto,
    Gpu,
    Cpu,
}

/// The executor a [`BackendChoice`] resolved to, and why (for report.json and
/// the one-line summary).
pub struct Chosen {
    pub exec: Exec,
    pub reason: String,
}

/// True when the environment names an adapter or backend (`WGPU_ADAPTER_NAME`,
/// `WGPU_BACKEND`): then `auto` takes what it names, software or not.
fn adapter_named_by_env() -> Option<String> {
    ["WGPU_ADAPTER_NAME", "WGPU_BACKEND"]
        .into_iter()
        .find_map(|k| match std::env::var(k) {
            Ok(v) if !v.trim().is_empty() => Some(format!("{k}={v}")),
            _ => None,
        })
}

impl Exec {
    /// Resolves a choice: `Gpu` takes the best adapter, software ones included,
    /// and fails without one; `Cpu` is the plain Rust path; `Auto` takes a
    /// hardware adapter (discrete or integrated), else the CPU path, since a
    /// software rasteriser (lavapipe, llvmpipe) is 3-1000x slower than it. A
    /// software adapter is used by `Auto` only when `WGPU_ADAPTER_NAME` or
    /// `WGPU_BACKEND` names it.
    ///
    /// ```no_run
    /// use voxframe::gpu::{BackendChoice, Exec};
    /// let c = Exec::choose(BackendChoice::Auto).unwrap();
    /// println!("{}", c.reason);
    /// ```
    pub fn choose(c: BackendChoice) -> Result<Chosen> {
        let gpu = |g: Gpu, why: String| Chosen {
            reason: format!("{why}: {} ({})", g.info.name, g.backend_name()),
            exec: Exec::Gpu(Arc::new(g)),
        };
        match c {
            BackendChoice::Cpu => Ok(Chosen {
                exec: Exec::Cpu,
                reason: "--backend cpu".into(),
            }),
            BackendChoice::Gpu => Ok(gpu(Gpu::new()?, "--backend gpu".into())),
            BackendChoice::Auto => {
                let found = match adapter_named_by_env() {
                    Some(env) => Gpu::new().map(|g| (g, format!("auto, {env}"))),
                    None => Gpu::hardware().map(|g| (g, "auto, hardware adapter".into())),
                };
                match found {
                    Ok((g, why)) => Ok(gpu(g, why)),
                    Err(e) => {
                        let software = list_adapters().iter().any(|a| a.software);
                        let reason = if software && adapter_named_by_env().is_none() {
                            "auto: no hardware adapter, only software ones (the CPU path is faster; --backend gpu uses them)".to_string()
                        } else {
                            format!("auto: {e}")
                        };
                        Ok(Chosen {
                            exec: Exec::Cpu,
                            reason,
                        })
                    }
                }
            }
        }
    }

    /// [`Exec::choose`] without the reason.
    pub fn from_choice(c: BackendChoice) -> Result<Exec> {
        Ok(Self::choose(c)?.exec)
    }
    pub fn gpu(&self) -> Option<&Arc<Gpu>> {
        match self {
            Exec::Gpu(g) => Some(g),
            Exec::Cpu => None,
        }
    }
}
