//! GPU context: adapter choice, embedding an existing device, timestamps.

mod common;
use voxframe::gpu::{buffer, kernel, timing::GpuTimer, Gpu};
use voxframe::prim::reduce::{Op, Reduce};

#[test]
fn adapter_is_reported() {
    let Some(gpu) = common::gpu() else { return };
    assert!(!gpu.info.name.is_empty());
    assert!(gpu.limits.max_compute_workgroups_per_dimension >= 65535);
    // WGPU_BACKEND is honoured.
    if let Ok(b) = std::env::var("WGPU_BACKEND") {
        assert!(
            gpu.backend_name()
                .to_lowercase()
                .starts_with(&b.to_lowercase()[..2]),
            "{} vs {b}",
            gpu.backend_name()
        );
    }
}

#[test]
fn from_device_wraps_an_embedders_device() {
    let Some(ours) = common::gpu() else { return };
    // An embedding application creates its own device; voxframe wraps it.
    let inst =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle().with_env());
    let adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
    let adapter = adapters
        .into_iter()
        .find(|a| a.get_info().name == ours.info.name)
        .expect("same adapter");
    let info = adapter.get_info();
    // Default limits (8 storage buffers per stage) are too few for voxframe's
    // kernels: refused with one line naming the limit.
    let (device, queue) = pollster::block_on(adapter.request_device(&Default::default())).unwrap();
    let e = Gpu::from_device(device, queue, info.clone())
        .err()
        .expect("refused");
    let msg = e.to_string();
    assert!(
        msg.contains("max_storage_buffers_per_shader_stage") && !msg.contains('\n'),
        "{msg}"
    );
    // With the documented limits it is taken, and the application's own
    // uncaptured-error handler stays in place.
    let desc = wgpu::DeviceDescriptor {
        required_limits: voxframe::gpu::required_limits(&adapter.limits(), None),
        ..Default::default()
    };
    let (device, queue) = pollster::block_on(adapter.request_device(&desc)).unwrap();
    let seen = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let s2 = seen.clone();
    device.on_uncaptured_error(std::sync::Arc::new(move |_e: wgpu::Error| {
        s2.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    }));
    drop(ours);
    let gpu = Gpu::from_device(device, queue, info).unwrap();
    // A deliberate validation error (a binding past the buffer) reaches the
    // application's handler, not voxframe's.
    let small = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 4,
        usage: wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(&small, 0, &small, 0, 64);
    gpu.queue.submit([enc.finish()]);
    gpu.wait().unwrap();
    assert!(
        seen.load(std::sync::atomic::Ordering::SeqCst) >= 1,
        "handler replaced"
    );
    assert!(gpu.take_error().is_none());
    let x: Vec<f32> = (0..777).map(|i| i as f32).collect();
    let b = buffer::storage(&gpu, "x", &x);
    let r = Reduce::new(&gpu, &b, 777, Op::Max)
        .unwrap()
        .run(&gpu)
        .unwrap();
    assert_eq!(r, 776.0);
}

#[test]
fn timestamps_time_passes_when_available() {
    let Some(gpu) = common::gpu() else { return };
    let mut timer = GpuTimer::new(&gpu, 4);
    let x = vec![1.0f32; 300_001];
    let b = buffer::storage(&gpu, "x", &x);
    let red = Reduce::new(&gpu, &b, x.len() as u32, Op::Sum).unwrap();
    let p = gpu
        .pipeline(&voxframe::prim::reduce::SOURCE, "main")
        .unwrap();
    let uni = buffer::uniform(
        &gpu,
        "p",
        &voxframe::prim::Params4 {
            n: 300_001,
            ..Default::default()
        },
    );
    let out = buffer::storage_zeroed(&gpu, "o", 4 * 600);
    let bg = kernel::bind(&gpu, &p, 0, &[&uni, &b, &out]);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    kernel::dispatch(
        &mut enc,
        &p,
        &[&bg],
        kernel::grid_1d(586, 1),
        Some((&mut timer, "reduce-pass")),
    );
    red.encode(&mut enc);
    gpu.queue.submit([enc.finish()]);
    let t = timer.read(&gpu).unwrap();
    if gpu.caps.timestamps {
        assert_eq!(t.len(), 1);
        assert!(t[0].1 >= 0.0 && t[0].1 < 10_000.0, "{t:?}");
    } else {
        assert!(t.is_empty());
    }
    assert_eq!(
        buffer::read::<f32>(&gpu, red.output(), 1).unwrap()[0],
        300_001.0
    );
}
