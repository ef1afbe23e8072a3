//! OBJ and STL (ASCII and binary): degenerate, open, non-manifold, inverted and
//! empty meshes, NaN coordinates, huge counts, truncated binary; each parsed,
//! then voxelised as a scene's `meshes` volume under a tiny `max_voxels`.

use super::{config, one_line, put, scratch, BUDGET};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::select;
use voxframe::mesh::load::{parse_obj, parse_stl};
use voxframe::mesh::TriMesh;
use voxframe::scene::Scene;

const COORDS: &[&str] = &[
    "0", "1", "2", "0.5", "-1", "nan", "inf", "-inf", "1e38", "1e-38", "x", "3.4e39",
];
const INDICES: &[&str] = &[
    "1",
    "2",
    "3",
    "4",
    "-1",
    "-2",
    "0",
    "99",
    "1/2/3",
    "2//1",
    "3/1",
    "x",
    "-9223372036854775808",
    "4294967297",
];
const OTHER: &[&str] = &[
    "vn 0 0 1", "vt 0 0", "# c", "o name", "", "g group", "s off", "usemtl m", "v 1 2", "f",
];

/// Closed, inverted and non-manifold starting points.
const BASES: &[&str] = &[
    "",
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 4 2\nf 1 3 4\nf 2 4 3\n",
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\nf 2 3 5\nf 2 5 4\nf 3 4 5\n",
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
    "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\nf 1 3 2\n",
];

fn obj_line() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => vec(select(COORDS), 3).prop_map(|c| format!("v {}", c.join(" "))),
        3 => vec(select(INDICES), 0..6).prop_map(|i| format!("f {}", i.join(" "))),
        1 => select(OTHER).prop_map(String::from),
    ]
}

fn obj() -> impl Strategy<Value = String> {
    (select(BASES), vec(obj_line(), 0..12)).prop_map(|(b, l)| format!("{b}{}\n", l.join("\n")))
}

fn coord() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => (0u8..3).prop_map(f32::from),
        1 => select(vec![f32::NAN, f32::INFINITY, -1.0, 1e38, 0.5, -0.0]),
        1 => any::<f32>(),
    ]
}

/// Binary STL: a header, a count that may lie, triangles, maybe truncated.
fn binary_stl() -> impl Strategy<Value = Vec<u8>> {
    (
        any::<bool>(),
        vec(vec(coord(), 12), 0..14),
        prop_oneof![3 => Just(None), 1 => any::<u32>().prop_map(Some), 1 => (0u32..20).prop_map(Some)],
        prop_oneof![3 => Just(0usize), 1 => 0usize..60],
    )
        .prop_map(|(solid, tris, count, cut)| {
            let mut b = vec![0u8; 80];
            if solid {
                b[..5].copy_from_slice(b"solid");
            }
            b.extend(count.unwrap_or(tris.len() as u32).to_le_bytes());
            for t in &tris {
                for c in t {
                    b.extend(c.to_le_bytes());
                }
                b.extend([0, 0]);
            }
            b.truncate(b.len().saturating_sub(cut));
            b
        })
}

fn ascii_stl() -> impl Strategy<Value = Vec<u8>> {
    vec(vec(vec(select(COORDS), 3), 0..5), 0..8).prop_map(|facets| {
        let mut s = String::from("solid s\n");
        for f in facets {
            s.push_str("facet normal 0 0 1\nouter loop\n");
            for v in f {
                s.push_str(&format!("vertex {}\n", v.join(" ")));
            }
            s.push_str("endloop\nendfacet\n");
        }
        s.push_str("endsolid s\n");
        s.into_bytes()
    })
}

fn valid_indices(m: &TriMesh) -> bool {
    m.triangles
        .iter()
        .flatten()
        .all(|&i| (i as usize) < m.positions.len())
}

/// Voxelises `file` as the only mesh of a scene with voxel `h`.
fn voxelise(file: &std::path::Path, h: f64) -> Result<(), TestCaseError> {
    let scene = format!(
        "[volume]\nshape = \"meshes\"\nvoxel = {h}\nmax_voxels = {BUDGET}\n[[volume.mesh]]\npath = {:?}\n",
        file.display().to_string()
    );
    let s = Scene::from_str(&scene, "v.toml").unwrap();
    match s.build_grid() {
        Ok(g) => prop_assert!(g.len() <= BUDGET && g.material_count() > 0),
        Err(e) => one_line(&e, "v.toml")?,
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn obj_meshes(text in obj(), h in select(vec![0.25, 0.5, 1.0, 0.1, 1e-3])) {
        match parse_obj(&text, "m.obj") {
            Ok(m) => prop_assert!(valid_indices(&m)),
            Err(e) => one_line(&e, "m.obj")?,
        }
        let f = scratch("obj").join("m.obj");
        put(&f, text.as_bytes());
        voxelise(&f, h)?;
    }

    #[test]
    fn stl_meshes(
        bytes in prop_oneof![binary_stl(), ascii_stl(), vec(any::<u8>(), 0..200)],
        h in select(vec![0.25, 0.5, 1.0, 1e-3]),
    ) {
        match parse_stl(&bytes, "m.stl") {
            Ok(m) => prop_assert!(valid_indices(&m)),
            Err(e) => one_line(&e, "m.stl")?,
        }
        let f = scratch("stl").join("m.stl");
        put(&f, &bytes);
        voxelise(&f, h)?;
    }
}
