use voxframe::app::{self, contact::bodies};
use voxframe::gpu::Exec;
use voxframe::scene::Scene;
use voxframe::collide::ldi;
#[test]
fn dbg() {
    let text = std::fs::read_to_string("/tmp/drop.toml").unwrap();
    let sc = Scene::from_str(&text, "d.toml").unwrap();
    let p = app::init(&sc, &Exec::Cpu).unwrap();
    let b = bodies(&p.grid, &p.surface.visual);
    eprintln!("bodies {} verts {:?} vol {:?}", b.len(), b.iter().map(|x| x.vertices.len()).collect::<Vec<_>>(), b.iter().map(|x| x.mesh.enclosed_volume()).collect::<Vec<_>>());
    for d in [0.049, 0.051, 0.055, 0.06, 0.07, 0.09, 0.12] {
        let mut up = b[1].mesh.clone();
        for q in &mut up.positions { q[1] -= d as f32; }
        let c = ldi::pair_cpu(&b[0].mesh, &up, &Default::default());
        let g: f64 = c.gradient[0].iter().map(|v| v[1]).sum();
        eprintln!("d {d} V {:.3e} axes {:?} frag {} over {} gy0 {g:.3e}", c.volume, c.axis_volume, c.fragments, c.overflow);
    }
}
