//! Without an adapter, `auto` falls back to the CPU path and `gpu` is a clear
//! one-line error. (Its own test binary: it sets WGPU_BACKEND for the process.)

use voxframe::gpu::{BackendChoice, Exec};
use voxframe::voxel::{lame, Material, VoxelGrid};

/// Both tests set the process's environment: one at a time.
static ENV: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn no_adapter_means_cpu_path() {
    let _env = ENV.lock().unwrap_or_else(|e| e.into_inner());
    // DX12 does not exist on Linux: wgpu then finds no adapter at all.
    std::env::set_var("WGPU_BACKEND", "dx12");
    let e = Exec::from_choice(BackendChoice::Gpu)
        .err()
        .expect("no adapter");
    let msg = e.to_string();
    assert!(msg.starts_with("gpu: ") && !msg.contains('\n'), "{msg}");
    let exec = Exec::from_choice(BackendChoice::Auto).unwrap();
    assert!(matches!(exec, Exec::Cpu));
    let mut g = VoxelGrid::empty([5, 6, 7], 0.1, [0.0; 3]);
    g.set(3, Material::default(), 1);
    let f = lame::compute(&exec, &g).unwrap();
    assert_eq!(f.compliance[3], 1.0);
}

/// `auto` never picks a software rasteriser by itself: on a machine whose only
/// adapters are lavapipe/llvmpipe it runs the CPU path and says why; `gpu`
/// still takes them.
#[test]
fn auto_skips_software_adapters() {
    let _env = ENV.lock().unwrap_or_else(|e| e.into_inner());
    std::env::remove_var("WGPU_BACKEND");
    std::env::remove_var("WGPU_ADAPTER_NAME");
    let list = voxframe::gpu::list_adapters();
    let hardware = list.iter().any(|a| !a.software);
    let c = Exec::choose(BackendChoice::Auto).unwrap();
    assert!(!c.reason.is_empty() && !c.reason.contains('\n'));
    match &c.exec {
        Exec::Gpu(g) => assert!(hardware && !g.is_software(), "{}", c.reason),
        Exec::Cpu => {
            assert!(!hardware, "a hardware adapter exists: {list:?}");
            if list.iter().any(|a| a.software) {
                assert!(c.reason.contains("software"), "{}", c.reason);
            }
        }
    }
}
