fn main() {
    for a in voxframe::gpu::list_adapters() {
        println!("{} {} {}", a.name, a.backend, a.device_type);
    }
}
