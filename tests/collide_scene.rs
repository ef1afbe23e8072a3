//! `[[obstacle]]` and `[collision]` keys: defaults, shapes built, one-line errors.

use voxframe::scene::{ObstacleShape, Scene};

const BASE: &str = "[volume]\nshape = \"box\"\nsize = [0.04, 0.02, 0.02]\n";

#[test]
fn obstacles_and_collision_parse() {
    let text = format!(
        "{BASE}
[collision]
enabled = true
resolution = 48

[[obstacle]]
shape = \"plane\"
point = [0, -0.01, 0]
normal = [0, 1, 0]
extent = 0.2
[[obstacle.key]]
time = 0
[[obstacle.key]]
time = 1
translate = [0, 0.02, 0]

[[obstacle]]
shape = \"sphere\"
center = [0.1, 0, 0]
radius = 0.02
"
    );
    let s = Scene::from_str(&text, "c.toml").unwrap();
    assert!(s.collision.enabled && s.collision.resolution == 48 && s.collision.slots == 32);
    assert!(s.collision.stiffness.is_none() && !s.collision.self_collision);
    assert_eq!(s.obstacles.len(), 2);
    assert_eq!(s.obstacles[0].shape, ObstacleShape::Plane);
    let o = s.obstacles[0].build(|p| s.resolve(p)).unwrap();
    // Halfway the plane has risen 1 cm: its top face is at y = 0.
    let b = o.aabb_at(0.5);
    assert!(b.max[1].abs() < 1e-6, "{b:?}");
    let sphere = s.obstacles[1].build(|p| s.resolve(p)).unwrap();
    assert_eq!(sphere.rest_surface().triangles.len(), 20 * 64);
    let d = Scene::from_str(BASE, "d.toml").unwrap();
    assert!(!d.collision.enabled && d.collision.resolution == 64 && d.obstacles.is_empty());
}

#[test]
fn bad_obstacles_fail_in_one_line() {
    let cases = [
        ("[[obstacle]]\nshape = \"sphere\"\ncenter = [0,0,0]\n", "obstacle[0].radius", "needs"),
        ("[[obstacle]]\nshape = \"box\"\nbox = [[0,0,0],[1,1,1]]\nradius = 1\n", "obstacle[0].radius", "does not use"),
        ("[[obstacle]]\nshape = \"cone\"\n", "obstacle[0].shape", "unknown variant"),
        ("[[obstacle]]\nshape = \"plane\"\npoint = [0,0,0]\nnormal = [0,0,0]\n", "obstacle[0].normal", "zero"),
        (
            "[[obstacle]]\nshape = \"box\"\nbox = [[0,0,0],[1,1,1]]\n[[obstacle.key]]\ntime = 1\n[[obstacle.key]]\ntime = 0.5\n",
            "obstacle[0].key",
            "after the previous key",
        ),
        ("[collision]\nresolution = 0\n", "collision.resolution", ""),
        ("[collision]\nself = true\n", "collision.self", "not built"),
        ("[collision]\nstiffness = -1\n", "collision.stiffness", ""),
    ];
    for (tail, key, msg) in cases {
        let e = Scene::from_str(&format!("{BASE}{tail}"), "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(key) && e.contains(msg) && !e.contains('\n'),
            "{tail:?}: {e}"
        );
        assert!(
            e.starts_with("bad.toml:") && !e.starts_with("bad.toml:1:"),
            "{e}"
        );
    }
}

#[test]
fn mesh_obstacles_need_their_file() {
    let dir = std::env::temp_dir().join(format!("vf_collide_scene_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("s.toml");
    std::fs::write(
        &scene,
        format!("{BASE}[[obstacle]]\nshape = \"mesh\"\nfile = \"tool.obj\"\n"),
    )
    .unwrap();
    let e = Scene::from_file(&scene).unwrap_err().to_string();
    assert!(
        e.contains("obstacle[0].file") && e.contains("no such file"),
        "{e}"
    );
    let cube = voxframe::collide::Shape::cuboid([0.0; 3], [0.01; 3])
        .unwrap()
        .surface();
    let mut obj = String::new();
    for p in &cube.positions {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for t in &cube.triangles {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    std::fs::write(dir.join("tool.obj"), obj).unwrap();
    let s = Scene::from_file(&scene).unwrap();
    let o = s.obstacles[0].build(|p| s.resolve(p)).unwrap();
    assert!((o.rest_surface().enclosed_volume() - 1e-6).abs() < 1e-9);
    std::fs::remove_dir_all(&dir).ok();
}
