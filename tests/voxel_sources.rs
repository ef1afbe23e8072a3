//! Voxel-map sources: MetaImage files (round trip, byte orders, LOCAL data, errors)
//! and closed meshes (OBJ, ASCII/binary STL) voxelised by ray parity.

use std::path::{Path, PathBuf};
use voxframe::mesh::{load, TriMesh};
use voxframe::scene::Scene;
use voxframe::voxel::{from_mesh, mhd, mhd_read};
use voxframe::Error;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("voxframe-vs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const DIMS: [usize; 3] = [7, 5, 3];
const SPACING: [f64; 3] = [0.5, 0.25, 2.0];
const OFFSET: [f64; 3] = [-1.0, 0.125, 3.5];

fn pattern(i: usize) -> f64 {
    ((i * 37 + 11) % 251) as f64
}

#[test]
fn mhd_round_trip_u8_u16_f32() {
    let dir = tmpdir("roundtrip");
    let n: usize = DIMS.iter().product();
    let u8s: Vec<u8> = (0..n).map(|i| pattern(i) as u8).collect();
    let u16s: Vec<u16> = (0..n).map(|i| (pattern(i) * 250.0) as u16).collect();
    let f32s: Vec<f32> = (0..n).map(|i| (pattern(i) as f32 - 100.0) * 0.37).collect();
    mhd::write(&dir.join("a.mhd"), DIMS, SPACING, OFFSET, &u8s).unwrap();
    mhd::write(&dir.join("b.mhd"), DIMS, SPACING, OFFSET, &u16s).unwrap();
    mhd::write(&dir.join("c.mhd"), DIMS, SPACING, OFFSET, &f32s).unwrap();
    let cases: [(&str, &str, Vec<f32>); 3] = [
        (
            "a.mhd",
            "MET_UCHAR",
            u8s.iter().map(|&v| v as f32).collect(),
        ),
        (
            "b.mhd",
            "MET_USHORT",
            u16s.iter().map(|&v| v as f32).collect(),
        ),
        ("c.mhd", "MET_FLOAT", f32s.clone()),
    ];
    for (file, element, want) in cases {
        let img = mhd_read::read(&dir.join(file)).unwrap();
        assert_eq!(img.dims, DIMS);
        assert_eq!(img.spacing, SPACING);
        assert_eq!(img.offset, OFFSET);
        assert_eq!(img.element, element);
        assert_eq!(img.data, want, "{file}: values differ");
        let h = mhd_read::read_header(&dir.join(file)).unwrap();
        assert_eq!(h.voxel_count(), n);
    }
}

#[test]
fn mhd_local_data_big_endian_and_signed() {
    let dir = tmpdir("local");
    // LOCAL: the data follows the header in the same file; MSB byte order.
    let vals: [u16; 6] = [0, 1, 258, 40000, 7, 65535];
    let mut bytes = b"ObjectType = Image\nNDims = 3\nDimSize = 3 2 1\nElementSpacing = 0.1 0.1 0.1\n\
                      BinaryDataByteOrderMSB = True\nElementType = MET_USHORT\nElementDataFile = LOCAL\n"
        .to_vec();
    for v in vals {
        bytes.extend_from_slice(&v.to_be_bytes());
    }
    std::fs::write(dir.join("l.mhd"), &bytes).unwrap();
    let img = mhd_read::read(&dir.join("l.mhd")).unwrap();
    assert_eq!(img.dims, [3, 2, 1]);
    assert_eq!(img.offset, [0.0; 3], "Offset defaults to 0");
    assert_eq!(img.data, vals.map(|v| v as f32).to_vec());
    // MET_SHORT little endian in a separate file with HeaderSize bytes to skip; 2-D.
    let shorts: [i16; 4] = [-3, 0, 300, -32768];
    let mut raw = vec![0xAAu8; 5];
    for v in shorts {
        raw.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(dir.join("s.raw"), &raw).unwrap();
    std::fs::write(
        dir.join("s.mhd"),
        "NDims = 2\nDimSize = 2 2\nElementSpacing = 0.2 0.2\nHeaderSize = 5\nElementType = MET_SHORT\nElementDataFile = s.raw\n",
    )
    .unwrap();
    let img = mhd_read::read(&dir.join("s.mhd")).unwrap();
    assert_eq!(img.dims, [2, 2, 1]);
    assert_eq!(img.spacing, [0.2, 0.2, 0.2]);
    assert_eq!(img.data, shorts.map(|v| v as f32).to_vec());
}

fn volume_msg(r: voxframe::Result<mhd_read::MetaImage>) -> String {
    let e = r.unwrap_err();
    let s = e.to_string();
    assert!(!s.contains('\n'), "{s:?}");
    s
}

#[test]
fn mhd_errors_are_clear() {
    let dir = tmpdir("errors");
    let data: Vec<u16> = (0..105).map(|i| i as u16).collect();
    let p = dir.join("k.mhd");
    mhd::write(&p, DIMS, [0.1; 3], [0.0; 3], &data).unwrap();
    // Truncated .raw.
    let raw = dir.join("k.raw");
    let full = std::fs::read(&raw).unwrap();
    std::fs::write(&raw, &full[..full.len() - 3]).unwrap();
    let m = volume_msg(mhd_read::read(&p));
    assert!(
        m.contains("k.raw")
            && m.contains("truncated")
            && m.contains("207 bytes")
            && m.contains("210"),
        "{m}"
    );
    // Header dims that do not match the data (too much data).
    std::fs::write(&raw, &full).unwrap();
    let header = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, header.replace("DimSize = 7 5 3", "DimSize = 7 5 2")).unwrap();
    let m = volume_msg(mhd_read::read(&p));
    assert!(
        m.contains("DimSize does not match the data") && m.contains("210 data bytes"),
        "{m}"
    );
    std::fs::write(&p, header.replace("DimSize = 7 5 3", "DimSize = 7 5")).unwrap();
    let m = volume_msg(mhd_read::read(&p));
    assert!(m.contains("DimSize has 2 values for NDims = 3"), "{m}");
    // Unsupported type, compressed data.
    std::fs::write(&p, header.replace("MET_USHORT", "MET_LONG")).unwrap();
    let m = volume_msg(mhd_read::read(&p));
    assert!(m.contains("MET_LONG is not supported"), "{m}");
    std::fs::write(
        &p,
        header.replace("CompressedData = False", "CompressedData = True"),
    )
    .unwrap();
    assert!(volume_msg(mhd_read::read(&p)).contains("compressed"));
    // Missing data file and missing header.
    std::fs::write(&p, &header).unwrap();
    std::fs::remove_file(&raw).unwrap();
    let e = mhd_read::read(&p).unwrap_err();
    assert!(
        matches!(&e, Error::Io { path, .. } if path.ends_with("k.raw")),
        "{e}"
    );
    let e = mhd_read::read(&dir.join("none.mhd")).unwrap_err();
    assert!(e.to_string().contains("none.mhd"), "{e}");
}

/// A scene around an image file, read from disk.
fn file_scene(dir: &Path, extra: &str) -> voxframe::Result<voxframe::voxel::VoxelGrid> {
    let p = dir.join("img.toml");
    std::fs::write(
        &p,
        format!("name = \"img\"\n[volume]\nshape = \"file\"\nfile = \"img.mhd\"\n{extra}"),
    )
    .unwrap();
    Scene::from_file(&p)?.build_grid()
}

#[test]
fn file_scene_maps_values_to_label_materials() {
    let dir = tmpdir("filescene");
    let d = [9usize, 7, 5];
    let n = d[0] * d[1] * d[2];
    // 0 outside a core, then labels 1, 2 and an unmapped 7 in slabs along x.
    let vals: Vec<u8> = (0..n)
        .map(|i| {
            let (x, y, z) = (i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1]));
            if y == 0 || z == 0 {
                0
            } else if x < 3 {
                1
            } else if x < 6 {
                2
            } else {
                7
            }
        })
        .collect();
    let offset = [0.3, -0.1, 0.05];
    mhd::write(&dir.join("img.mhd"), d, [0.02; 3], offset, &vals).unwrap();
    let extra = "[material]\nyoung = 3e4\npoisson = 0.4\ndensity = 900.0\n\
                 [[material.label]]\nvalue = 1\nyoung = 1e5\n\
                 [[material.label]]\nvalue = 2\nyoung = 2e6\npoisson = 0.2\ndensity = 1500.0\n";
    let g = file_scene(&dir, extra).unwrap();
    assert_eq!(g.dims, [11, 9, 7], "padded by one empty voxel per side");
    assert_eq!(g.spacing, 0.02);
    let c = g.centre(g.index(1, 1, 1));
    assert!(
        (0..3).all(|a| (c[a] - offset[a]).abs() < 1e-12),
        "first image voxel's centre is Offset: {c:?}"
    );
    for i in 0..g.len() {
        let [x, y, z] = g.coords(i);
        let inside = (1..=d[0]).contains(&x) && (1..=d[1]).contains(&y) && (1..=d[2]).contains(&z);
        let v = if inside {
            vals[(x - 1) + d[0] * ((y - 1) + d[1] * (z - 1))] as u32
        } else {
            0
        };
        assert_eq!(g.label[i], v, "voxel {:?}", [x, y, z]);
        let (e, nu, rho) = match v {
            0 => (0.0, 0.0, 0.0),
            1 => (1e5, 0.4, 900.0),
            2 => (2e6, 0.2, 1500.0),
            _ => (3e4, 0.4, 900.0), // unmapped: default material, label kept
        };
        assert_eq!(
            (g.young[i], g.poisson[i], g.density[i]),
            (e, nu, rho),
            "voxel {:?}",
            [x, y, z]
        );
    }
    assert_eq!(g.material_count(), 9 * 6 * 4);
}

#[test]
fn file_scene_errors_name_the_key_and_line() {
    let dir = tmpdir("filescene_err");
    let data: Vec<u8> = vec![1; 24];
    mhd::write(&dir.join("img.mhd"), [4, 3, 2], [0.01; 3], [0.0; 3], &data).unwrap();
    assert_eq!(file_scene(&dir, "").unwrap().material_count(), 24);
    let toml = dir.join("img.toml").display().to_string();
    // Truncated raw.
    std::fs::write(dir.join("img.raw"), [1u8; 20]).unwrap();
    let e = file_scene(&dir, "").unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{toml}:4: volume.file: ")) && e.contains("truncated"),
        "{e}"
    );
    // Wrong dims in the header.
    mhd::write(&dir.join("img.mhd"), [4, 3, 2], [0.01; 3], [0.0; 3], &data).unwrap();
    let h = std::fs::read_to_string(dir.join("img.mhd")).unwrap();
    std::fs::write(
        dir.join("img.mhd"),
        h.replace("DimSize = 4 3 2", "DimSize = 4 3 1"),
    )
    .unwrap();
    let e = file_scene(&dir, "").unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{toml}:4: volume.file: ")) && e.contains("DimSize does not match"),
        "{e}"
    );
    // Anisotropic spacing.
    std::fs::write(
        dir.join("img.mhd"),
        h.replace(
            "ElementSpacing = 0.01 0.01 0.01",
            "ElementSpacing = 0.01 0.01 0.02",
        ),
    )
    .unwrap();
    let e = file_scene(&dir, "").unwrap_err().to_string();
    assert!(
        e.contains("volume.file") && e.contains("cubic voxels"),
        "{e}"
    );
    // Missing data file.
    std::fs::write(dir.join("img.mhd"), &h).unwrap();
    std::fs::remove_file(dir.join("img.raw")).unwrap();
    let e = file_scene(&dir, "").unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{toml}:4: volume.file: ")) && e.contains("img.raw"),
        "{e}"
    );
    // Non-label values.
    mhd::write(
        &dir.join("img.mhd"),
        [2, 1, 1],
        [0.01; 3],
        [0.0; 3],
        &[1.0f32, 0.4],
    )
    .unwrap();
    let e = file_scene(&dir, "").unwrap_err().to_string();
    assert!(
        e.contains("value 0.4 at voxel (1, 0, 0) is not a label"),
        "{e}"
    );
    // Budget checked from the header, before reading data.
    mhd::write(&dir.join("img.mhd"), [4, 3, 2], [0.01; 3], [0.0; 3], &data).unwrap();
    let e = file_scene(&dir, "max_voxels = 100\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("6x5x4") && e.contains("max_voxels"), "{e}");
}

// ---- meshes -------------------------------------------------------------

/// Closed box [lo, hi] as OBJ text: quads, `v/vt/vn` and negative indices.
fn box_obj(lo: [f64; 3], hi: [f64; 3]) -> String {
    let mut s = String::from("# box\no box\n");
    for k in 0..8 {
        let p = [0, 1, 2].map(|a| if k >> a & 1 == 1 { hi[a] } else { lo[a] });
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    s += "vt 0 0\nvn 0 0 1\n";
    // Corner k has bit a set when at hi on axis a. Faces CCW from outside.
    let faces = [
        [0, 2, 3, 1], // z = lo
        [4, 5, 7, 6], // z = hi
        [0, 1, 5, 4], // y = lo
        [2, 6, 7, 3], // y = hi
        [0, 4, 6, 2], // x = lo
        [1, 3, 7, 5], // x = hi
    ];
    for (i, f) in faces.iter().enumerate() {
        let idx: Vec<String> = f
            .iter()
            .map(|&k| match i % 3 {
                0 => format!("{}", k + 1),
                1 => format!("{}/1/1", k + 1),
                _ => format!("{}//1", k as i64 - 8), // relative to the 8 vertices so far
            })
            .collect();
        s += &format!("f {}\n", idx.join(" "));
    }
    s
}

/// Icosphere triangle soup (outward CCW).
fn icosphere(center: [f64; 3], r: f64, levels: usize) -> Vec<[[f64; 3]; 3]> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = vec![
        [-1., t, 0.],
        [1., t, 0.],
        [-1., -t, 0.],
        [1., -t, 0.],
        [0., -1., t],
        [0., 1., t],
        [0., -1., -t],
        [0., 1., -t],
        [t, 0., -1.],
        [t, 0., 1.],
        [-t, 0., -1.],
        [-t, 0., 1.],
    ];
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let norm = |p: [f64; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        p.map(|c| c / l)
    };
    for p in &mut v {
        *p = norm(*p);
    }
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut nf = Vec::new();
        for [a, b, c] in f {
            let mut m = |i: usize, j: usize| {
                *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                    v.push(norm([0, 1, 2].map(|k| (v[i][k] + v[j][k]) / 2.0)));
                    v.len() - 1
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
            nf.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = nf;
    }
    f.iter()
        .map(|t| t.map(|i| [0, 1, 2].map(|k| center[k] + r * v[i][k])))
        .collect()
}

fn soup_volume(soup: &[[[f64; 3]; 3]]) -> f64 {
    soup.iter()
        .map(|[a, b, c]| {
            let cr = [
                b[1] * c[2] - b[2] * c[1],
                b[2] * c[0] - b[0] * c[2],
                b[0] * c[1] - b[1] * c[0],
            ];
            (a[0] * cr[0] + a[1] * cr[1] + a[2] * cr[2]) / 6.0
        })
        .sum()
}

fn stl_ascii(soup: &[[[f64; 3]; 3]]) -> String {
    let mut s = String::from("solid ball\n");
    for t in soup {
        s += "  facet normal 0 0 0\n    outer loop\n";
        for p in t {
            s += &format!(
                "      vertex {:e} {:e} {:e}\n",
                p[0] as f32, p[1] as f32, p[2] as f32
            );
        }
        s += "    endloop\n  endfacet\n";
    }
    s + "endsolid ball\n"
}

/// Binary STL whose 80-byte header starts with "solid" (as some exporters write).
fn stl_binary(soup: &[[[f64; 3]; 3]]) -> Vec<u8> {
    let mut b = b"solid but binary".to_vec();
    b.resize(80, b' ');
    b.extend_from_slice(&(soup.len() as u32).to_le_bytes());
    for t in soup {
        b.extend_from_slice(&[0u8; 12]);
        for p in t {
            for c in p {
                b.extend_from_slice(&(*c as f32).to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

fn mesh_scene(
    dir: &Path,
    voxel: f64,
    meshes: &[(&str, u32)],
    extra: &str,
) -> voxframe::Result<voxframe::voxel::VoxelGrid> {
    let mut t = format!("[volume]\nshape = \"meshes\"\nvoxel = {voxel}\n");
    for (p, l) in meshes {
        t += &format!("[[volume.mesh]]\npath = \"{p}\"\nlabel = {l}\n");
    }
    t += extra;
    let p = dir.join("m.toml");
    std::fs::write(&p, t).unwrap();
    Scene::from_file(&p)?.build_grid()
}

#[test]
fn obj_cube_voxelises_exactly() {
    let dir = tmpdir("cube");
    std::fs::write(
        dir.join("cube.obj"),
        box_obj([0.1, -0.2, 0.3], [0.8, 0.3, 0.6]),
    )
    .unwrap();
    let m = load::load(&dir.join("cube.obj")).unwrap();
    assert_eq!((m.positions.len(), m.triangles.len()), (8, 12));
    assert_eq!(from_mesh::boundary_edges(&m), 0);
    // Faces on voxel boundaries, diagonals through voxel centres: the grazing
    // rays that break naive parity. 7 x 5 x 3 voxels, exactly.
    let g = mesh_scene(&dir, 0.1, &[("cube.obj", 3)], "").unwrap();
    assert_eq!(g.dims, [9, 7, 5]);
    assert_eq!(g.material_count(), 7 * 5 * 3);
    assert!(g.label.iter().all(|&l| l == 0 || l == 3));
    // Off-grid box: exactly the voxel centres inside, counted axis by axis.
    let (lo, hi) = ([0.013, 0.0, 0.0], [0.5, 0.331, 0.277]);
    std::fs::write(dir.join("cube.obj"), box_obj(lo, hi)).unwrap();
    let g = mesh_scene(&dir, 0.02, &[("cube.obj", 1)], "").unwrap();
    let per_axis = |a: usize| {
        (0..g.dims[a])
            .filter(|&i| {
                let c = g.origin[a] + (i as f64 + 0.5) * 0.02;
                c >= lo[a] && c <= hi[a]
            })
            .count()
    };
    let expect = per_axis(0) * per_axis(1) * per_axis(2);
    let analytic = (0..3).map(|a| (hi[a] - lo[a]) / 0.02).product::<f64>();
    println!(
        "off-grid box: {} voxels, {expect} centres inside, {analytic:.1} analytic",
        g.material_count()
    );
    assert_eq!(g.material_count(), expect);
}

#[test]
fn stl_spheres_ascii_and_binary_match_volume() {
    let dir = tmpdir("sphere");
    let soup = icosphere([0.31, -0.12, 0.05], 0.1, 3);
    let vol = soup_volume(&soup);
    std::fs::write(dir.join("ball.stl"), stl_ascii(&soup)).unwrap();
    std::fs::write(dir.join("ballb.stl"), stl_binary(&soup)).unwrap();
    let a = load::load(&dir.join("ball.stl")).unwrap();
    let b = load::load(&dir.join("ballb.stl")).unwrap();
    assert_eq!(a.triangles.len(), 1280);
    assert_eq!(a.positions.len(), 642, "welded: V = F/2 + 2");
    assert_eq!(b.triangles.len(), 1280);
    assert_eq!(from_mesh::boundary_edges(&b), 0);
    for f in ["ball.stl", "ballb.stl"] {
        // r = 10.5 voxels; stated tolerance 2 % (surface effect, as for procedural spheres).
        let g = mesh_scene(&dir, 0.2 / 21.0, &[(f, 1)], "").unwrap();
        let n = g.material_count() as f64;
        let exact = vol / (0.2f64 / 21.0).powi(3);
        let rel = (n - exact).abs() / exact;
        println!("{f}: {n} voxels vs {exact:.1} (polyhedron), rel err {rel:.4}");
        assert!(rel < 0.02, "{f}: rel err {rel}");
        // 21 voxels of diameter (+1 where f32 rounding nudges the extent) + margin.
        assert!(g.dims.iter().all(|d| (23..=24).contains(d)), "{:?}", g.dims);
    }
    // The same soup read both ways voxelises identically.
    let ga = mesh_scene(&dir, 0.013, &[("ball.stl", 1)], "").unwrap();
    let gb = mesh_scene(&dir, 0.013, &[("ballb.stl", 1)], "").unwrap();
    assert_eq!(ga.density, gb.density);
}

#[test]
fn two_meshes_land_with_their_labels() {
    let dir = tmpdir("two");
    std::fs::write(dir.join("a.obj"), box_obj([0.0; 3], [0.06, 0.06, 0.06])).unwrap();
    std::fs::write(
        dir.join("b.stl"),
        stl_ascii(&box_soup([0.04, 0.0, 0.0], [0.1, 0.06, 0.06])),
    )
    .unwrap();
    let extra = "[[material.label]]\nvalue = 2\nyoung = 7e6\n";
    let g = mesh_scene(&dir, 0.01, &[("a.obj", 1), ("b.stl", 2)], extra).unwrap();
    let count = |l: u32| g.label.iter().filter(|&&x| x == l).count();
    assert_eq!(count(1), 4 * 6 * 6, "a minus the overlap");
    assert_eq!(count(2), 6 * 6 * 6, "the later mesh wins the overlap");
    let i = g.voxel_at([0.045, 0.03, 0.03]).unwrap();
    assert_eq!((g.label[i], g.young[i]), (2, 7e6));
    let i = g.voxel_at([0.015, 0.03, 0.03]).unwrap();
    assert_eq!((g.label[i], g.young[i]), (1, 1e6));
    // Default labels are list positions + 1.
    let p = dir.join("d.toml");
    std::fs::write(&p, "[volume]\nshape = \"meshes\"\nvoxel = 0.01\n[[volume.mesh]]\npath = \"b.stl\"\n[[volume.mesh]]\npath = \"a.obj\"\n").unwrap();
    let g = Scene::from_file(&p).unwrap().build_grid().unwrap();
    assert_eq!(g.label.iter().filter(|&&x| x == 2).count(), 6 * 6 * 6);
    assert_eq!(g.label.iter().filter(|&&x| x == 1).count(), 4 * 6 * 6);
}

fn box_soup(lo: [f64; 3], hi: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
    let m = load::parse_obj(&box_obj(lo, hi), "box").unwrap();
    let p = |i: u32| m.positions[i as usize].map(f64::from);
    m.triangles.iter().map(|t| t.map(p)).collect()
}

#[test]
fn mesh_errors_are_clear() {
    let dir = tmpdir("mesh_err");
    // Open mesh: a cube missing a face.
    let obj = box_obj([0.0; 3], [0.05; 3]);
    let open: String = obj
        .lines()
        .filter(|l| !l.starts_with("f 1 3 4 2"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(open, obj);
    std::fs::write(dir.join("open.obj"), &open).unwrap();
    let e = mesh_scene(&dir, 0.01, &[("open.obj", 1)], "")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(":5: volume.mesh[0].path: ") && e.contains("not closed: 4 boundary edges"),
        "{e}"
    );
    // Bad OBJ index, truncated binary STL, unknown format.
    std::fs::write(dir.join("bad.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    let e = load::load(&dir.join("bad.obj")).unwrap_err().to_string();
    assert!(e.contains("bad.obj:4: face index 9 out of range"), "{e}");
    let mut b = stl_binary(&icosphere([0.0; 3], 1.0, 0));
    b.truncate(b.len() - 10);
    std::fs::write(dir.join("t.stl"), &b).unwrap();
    let e = load::load(&dir.join("t.stl")).unwrap_err().to_string();
    assert!(e.contains("t.stl") && e.contains("truncated"), "{e}");
    std::fs::write(dir.join("x.ply"), "ply\n").unwrap();
    let e = load::load(&dir.join("x.ply")).unwrap_err().to_string();
    assert!(e.contains("unknown mesh format"), "{e}");
    let e = load::parse_obj("v 0 0 0\nf 1 1\n", "tiny.obj")
        .unwrap_err()
        .to_string();
    assert!(e.contains("tiny.obj:2:"), "{e}");
    let _ = TriMesh::default();
}
