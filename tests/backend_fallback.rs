//! Without an adapter, `auto` falls back to the CPU path and `gpu` is a clear
//! one-line error. (Its own test binary: it sets WGPU_BACKEND for the process.)

use voxframe::gpu::{BackendChoice, Exec};
use voxframe::voxel::{lame, Material, VoxelGrid};

#[test]
fn no_adapter_means_cpu_path() {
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
