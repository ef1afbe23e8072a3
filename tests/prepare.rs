//! `voxframe prepare` on a meshes scene and on a MetaImage volume writes maps
//! that match the input (read back through the MetaImage reader).

use std::path::{Path, PathBuf};
use voxframe::app;
use voxframe::gpu::Exec;
use voxframe::scene::Scene;
use voxframe::voxel::{mhd, mhd_read};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("voxframe-prepare-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cube_obj(lo: [f64; 3], hi: [f64; 3]) -> String {
    let mut s = String::new();
    for k in 0..8 {
        let p = [0, 1, 2].map(|a| if k >> a & 1 == 1 { hi[a] } else { lo[a] });
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    // Quads, counter-clockwise seen from outside (1-based).
    for f in [
        "1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6",
    ] {
        s += &format!("f {f}\n");
    }
    s
}

fn inside(p: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> bool {
    (0..3).all(|a| p[a] > lo[a] && p[a] < hi[a])
}

fn centre(img: &mhd_read::MetaImage, x: usize, y: usize, z: usize) -> [f64; 3] {
    let c = [x, y, z];
    [0, 1, 2].map(|a| img.offset[a] + c[a] as f64 * img.spacing[a])
}

#[test]
fn prepare_meshes_scene_matches_meshes() {
    let dir = tmp("meshes");
    let (a_lo, a_hi) = ([0.003, 0.002, 0.001], [0.093, 0.061, 0.052]);
    let (b_lo, b_hi) = ([0.113, 0.012, 0.011], [0.171, 0.047, 0.044]);
    std::fs::write(dir.join("a.obj"), cube_obj(a_lo, a_hi)).unwrap();
    std::fs::write(dir.join("b.obj"), cube_obj(b_lo, b_hi)).unwrap();
    let text = r#"
name = "two-meshes"
[volume]
shape = "meshes"
voxel = 0.01
[[volume.mesh]]
path = "a.obj"
label = 1
[[volume.mesh]]
path = "b.obj"
label = 2
[[material.label]]
value = 2
young = 3e7
poisson = 0.2
density = 1500.0
"#;
    std::fs::write(dir.join("s.toml"), text).unwrap();
    let scene = Scene::from_file(dir.join("s.toml")).unwrap();
    let out = dir.join("out");
    let report = app::prepare(&scene, &out, &Exec::Cpu).unwrap();
    let labels = mhd_read::read(&out.join("label.mhd")).unwrap();
    let young = mhd_read::read(&out.join("young.mhd")).unwrap();
    let d = labels.dims;
    let mut counted = 0;
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let p = centre(&labels, x, y, z);
                let want = if inside(p, a_lo, a_hi) {
                    1.0
                } else if inside(p, b_lo, b_hi) {
                    2.0
                } else {
                    0.0
                };
                let i = x + d[0] * (y + d[1] * z);
                assert_eq!(labels.data[i], want, "voxel ({x},{y},{z}) at {p:?}");
                let e = match want as u32 {
                    1 => scene.material.default_material().young,
                    2 => 3e7,
                    _ => 0.0,
                };
                assert_eq!(
                    young.data[i] as f64, e as f32 as f64,
                    "young at ({x},{y},{z})"
                );
                counted += (want > 0.0) as usize;
            }
        }
    }
    assert_eq!(report.counts.voxels, counted);
    assert!(counted > 100);
    assert!(out.join("report.json").exists() && out.join("label_z.png").exists());
}

#[test]
fn prepare_metaimage_scene_matches_image() {
    let dir = tmp("mhd");
    let dims = [13usize, 9, 7];
    let n: usize = dims.iter().product();
    let data: Vec<u8> = (0..n)
        .map(|i| ((i * 2654435761usize) >> 7) as u8 % 3)
        .collect();
    let offset = [0.1, -0.2, 0.3];
    mhd::write(&dir.join("vol.mhd"), dims, [0.002; 3], offset, &data).unwrap();
    let text = r#"
name = "image"
[volume]
shape = "file"
file = "vol.mhd"
[[material.label]]
value = 1
young = 1e5
poisson = 0.3
density = 1000.0
[[material.label]]
value = 2
young = 4e9
poisson = 0.25
density = 1900.0
"#;
    std::fs::write(dir.join("s.toml"), text).unwrap();
    let scene = Scene::from_file(dir.join("s.toml")).unwrap();
    let out = dir.join("out");
    app::prepare(&scene, &out, &Exec::Cpu).unwrap();
    let labels = mhd_read::read(&out.join("label.mhd")).unwrap();
    let young = mhd_read::read(&out.join("young.mhd")).unwrap();
    let density = mhd_read::read(&out.join("density.mhd")).unwrap();
    // One empty voxel of padding on each side; same spacing, offset one voxel before.
    assert_eq!(labels.dims, dims.map(|d| d + 2));
    assert_eq!(labels.spacing, [0.002; 3]);
    for a in 0..3 {
        assert!((labels.offset[a] + 0.002 - offset[a]).abs() < 1e-12);
    }
    let pd = labels.dims;
    for z in 0..pd[2] {
        for y in 0..pd[1] {
            for x in 0..pd[0] {
                let i = x + pd[0] * (y + pd[1] * z);
                let inner = (1..=dims[0]).contains(&x)
                    && (1..=dims[1]).contains(&y)
                    && (1..=dims[2]).contains(&z);
                let want = if inner {
                    data[(x - 1) + dims[0] * ((y - 1) + dims[1] * (z - 1))]
                } else {
                    0
                };
                assert_eq!(labels.data[i], want as f32, "label ({x},{y},{z})");
                let (e, rho) = match want {
                    1 => (1e5f32, 1000.0f32),
                    2 => (4e9, 1900.0),
                    _ => (0.0, 0.0),
                };
                assert_eq!(
                    (young.data[i], density.data[i]),
                    (e, rho),
                    "material ({x},{y},{z})"
                );
            }
        }
    }
}

#[test]
fn nothing_is_written_for_a_bad_scene() {
    let dir = tmp("bad");
    let out = dir.join("out");
    // A truncated .raw is found before any output exists.
    mhd::write(
        &dir.join("vol.mhd"),
        [5, 5, 5],
        [0.01; 3],
        [0.0; 3],
        &[1u8; 125],
    )
    .unwrap();
    let raw = dir.join("vol.raw");
    std::fs::write(&raw, [1u8; 100]).unwrap();
    std::fs::write(
        dir.join("s.toml"),
        "name = \"t\"\n[volume]\nshape = \"file\"\nfile = \"vol.mhd\"\n",
    )
    .unwrap();
    let err = Scene::from_file(dir.join("s.toml"))
        .and_then(|s| app::prepare(&s, &out, &Exec::Cpu).map(|_| ()));
    let msg = err.expect_err("truncated raw").to_string();
    assert!(msg.contains("volume.file") && !msg.contains('\n'), "{msg}");
    assert!(!Path::new(&out).exists(), "output written for a bad scene");
}
