//! Scene TOML: structured documents (known and unknown keys, wrong types,
//! out-of-range numbers, NaN, huge arrays, deep nesting) and raw-byte mutations
//! of a valid scene. Valid procedural scenes are voxelised under a tiny
//! `max_voxels`, which must be refused before allocating.

use super::{config, one_line, BUDGET};
use proptest::collection::vec;
use proptest::prelude::*;
use voxframe::scene::{Scene, VolumeShape};

const VALID: &str = "name = \"p\"\n[volume]\nshape = \"box\"\nsize = [0.04, 0.02, 0.02]\nvoxel = 0.01\n\
[material]\nyoung = 1e6\npoisson = 0.3\n[[material.region]]\nbox = [[0.0, 0.0, 0.0], [0.02, 0.02, 0.02]]\nyoung = 2e6\n\
[model]\nkind = \"hexfem\"\n[solver]\nmode = \"static\"\n[[fixed]]\nbox = [[0.0, 0.0, 0.0], [0.01, 0.02, 0.02]]\n\
[[load]]\nbox = [[0.03, 0.0, 0.0], [0.04, 0.02, 0.02]]\nforce = [0.0, -1.0, 0.0]\n[[probe]]\nname = \"tip\"\npoint = [0.035, 0.01, 0.01]\n";

const KEYS: &[&str] = &[
    "name",
    "shape",
    "size",
    "voxel",
    "center",
    "radius",
    "height",
    "axis",
    "file",
    "mesh",
    "max_voxels",
    "young",
    "poisson",
    "density",
    "label",
    "value",
    "rigid",
    "region",
    "box",
    "sphere",
    "empty",
    "kind",
    "frames",
    "frame_type",
    "blending",
    "integration_points",
    "strain",
    "law",
    "levels",
    "budget_ms",
    "target_error",
    "volume_stiffness",
    "enhanced_strain",
    "subdivisions",
    "max_influences",
    "distance",
    "lloyd_iterations",
    "rigid_ratio",
    "point",
    "frame",
    "mode",
    "dt",
    "steps",
    "gravity",
    "rayleigh_mass",
    "cg_iterations",
    "cg_tolerance",
    "newton_iterations",
    "load_steps",
    "every",
    "force",
    "smooth_iterations",
    "path",
    "unknown_key",
    "\"a\\nb\"",
    "\"\\r\"",
    "\"é\"",
    "a.b",
];

const WORDS: &[&str] = &[
    "box",
    "sphere",
    "cylinder",
    "file",
    "meshes",
    "frames",
    "hexfem",
    "affine",
    "rigid",
    "quadratic",
    "linear",
    "dual_quaternion",
    "voxels",
    "green_lagrange",
    "corotational",
    "hooke",
    "svk",
    "neo_hookean",
    "mooney_rivlin",
    "voronoi",
    "harmonic",
    "dijkstra",
    "fast_marching",
    "dynamic",
    "static",
    "x",
    "y",
    "z",
    "",
    "nope.mhd",
    "a\\nb",
    "\\u0000",
];

const SECTIONS: &[&str] = &[
    "volume",
    "material",
    "model",
    "shape",
    "solver",
    "surface",
    "[fixed]",
    "[load]",
    "[probe]",
    "[frame]",
    "[pin]",
    "[material.region]",
    "[material.label]",
    "[volume.mesh]",
    "extra",
    "volume.deep.er",
    "[volume]",
];

fn float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:e}")
    }
}

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0",
            "-1",
            "1",
            "2",
            "0.3",
            "0.5",
            "-0.999",
            "0.01",
            "1e6",
            "nan",
            "-nan",
            "inf",
            "-inf",
            "1e308",
            "-0.0",
            "5e-324",
            "9223372036854775807",
            "-9223372036854775808",
            "4294967295",
            "4294967296",
            "64_000_000",
            "200",
            "13",
            "17",
        ])
        .prop_map(String::from),
        any::<i64>().prop_map(|i| i.to_string()),
        any::<f64>().prop_map(float),
        (0u32..20).prop_map(|i| i.to_string()),
        (-0.1f64..0.1).prop_map(float),
    ]
}

fn leaf() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => number(),
        2 => prop::sample::select(WORDS).prop_map(|w| format!("\"{w}\"")),
        1 => prop::sample::select(vec!["true", "false", "1979-05-27", "'lit'"]).prop_map(String::from),
        2 => vec(number(), 3).prop_map(|v| format!("[{}]", v.join(", "))),
        1 => (vec(number(), 3), vec(number(), 3))
            .prop_map(|(a, b)| format!("[[{}], [{}]]", a.join(", "), b.join(", "))),
        // Huge arrays and deep nesting.
        1 => (1usize..2_000).prop_map(|n| format!("[{}]", vec!["0.5"; n].join(","))),
        1 => (1usize..400).prop_map(|d| format!("{}{}", "[".repeat(d), "]".repeat(d))),
        1 => (1usize..400).prop_map(|d| format!("{}1{}", "{a = ".repeat(d), "}".repeat(d))),
    ]
}

fn value() -> impl Strategy<Value = String> {
    leaf().prop_recursive(4, 32, 5, |inner| {
        prop_oneof![
            vec(inner.clone(), 0..5).prop_map(|v| format!("[{}]", v.join(", "))),
            vec((prop::sample::select(KEYS), inner), 0..4).prop_map(|kv| {
                let kv: Vec<String> = kv.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                format!("{{ {} }}", kv.join(", "))
            }),
        ]
    })
}

fn section() -> impl Strategy<Value = String> {
    (
        prop::sample::select(SECTIONS),
        vec((prop::sample::select(KEYS), value()), 0..6),
    )
        .prop_map(|(h, kv)| {
            let mut s = format!("[{h}]\n");
            for (k, v) in kv {
                s.push_str(&format!("{k} = {v}\n"));
            }
            s
        })
}

fn document() -> impl Strategy<Value = String> {
    (any::<bool>(), vec(section(), 0..6)).prop_map(|(base, secs)| {
        let mut s = if base {
            "[volume]\nshape = \"box\"\nsize = [0.04, 0.02, 0.02]\nvoxel = 0.01\n".to_string()
        } else {
            String::new()
        };
        s.extend(secs);
        s
    })
}

/// Parses `text`; on success voxelises procedural volumes under [`BUDGET`].
fn check(text: &str) -> Result<(), TestCaseError> {
    match Scene::from_str(text, "p.toml") {
        Err(e) => {
            one_line(&e, "p.toml")?;
            if let voxframe::Error::Scene { line, .. } = e {
                prop_assert!(line >= 1 && line <= text.lines().count() + 1, "line {line}");
            }
        }
        Ok(mut s) => {
            if matches!(s.volume.shape, VolumeShape::File | VolumeShape::Meshes) {
                return Ok(());
            }
            s.volume.max_voxels = s.volume.max_voxels.min(BUDGET);
            match s.build_grid() {
                Ok(g) => prop_assert!(g.len() <= BUDGET && g.material_count() > 0),
                Err(e) => one_line(&e, "p.toml")?,
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn structured_scene_toml(text in document()) {
        check(&text)?;
    }

    #[test]
    fn mutated_scene_bytes(
        edits in vec((any::<prop::sample::Index>(), 0u8..3, any::<u8>()), 0..8),
        from_scratch in vec(any::<u8>(), 0..64),
        scratch in any::<bool>(),
    ) {
        let mut b: Vec<u8> = if scratch { from_scratch } else { VALID.as_bytes().to_vec() };
        for (at, op, byte) in edits {
            let i = at.index(b.len() + 1);
            match op {
                0 => b.insert(i, byte),
                1 if i < b.len() => b[i] = byte,
                _ if i < b.len() => { b.remove(i); }
                _ => {}
            }
        }
        check(&String::from_utf8_lossy(&b))?;
    }
}

#[test]
fn the_valid_scene_is_valid() {
    let s = Scene::from_str(VALID, "p.toml").unwrap();
    assert!(s.build_grid().unwrap().len() <= BUDGET);
}
