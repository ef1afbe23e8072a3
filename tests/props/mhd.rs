//! MetaImage headers (missing, contradictory, huge or zero dims, bad spacing,
//! unknown types, byte order, header sizes) and data (truncated, too long,
//! NaN/Inf floats, non-integer labels), read directly and as a scene's volume.

use super::{config, one_line, put, scratch, BUDGET};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::select;
use voxframe::scene::Scene;
use voxframe::voxel::mhd_read;

const DIMS: &[&str] = &[
    "1",
    "2",
    "3",
    "4",
    "0",
    "-1",
    "1.5",
    "x",
    "18446744073709551615",
    "4294967296",
    "3037000500",
    "9223372036854775807",
];
const REALS: &[&str] = &[
    "1", "0.5", "0.001", "0", "-1", "nan", "inf", "1e-300", "1e300", "x",
];
const TYPES: &[&str] = &[
    "MET_UCHAR",
    "MET_CHAR",
    "MET_USHORT",
    "MET_SHORT",
    "MET_UINT",
    "MET_INT",
    "MET_FLOAT",
    "MET_DOUBLE",
    "MET_LONG",
    "met_float",
    "",
];
const EXTRA: &[&str] = &[
    "CompressedData = True",
    "BinaryData = False",
    "ElementNumberOfChannels = 3",
    "TransformMatrix = 1 0 0 0 1 0 0 0 1",
    "TransformMatrix = 0 1 0 1 0 0 0 0 1",
    "TransformMatrix = nan",
    "# comment",
    "garbage without equals",
    "\r",
    "ObjectType = Image",
    "ElementSize = 1 1 1",
    "Offset = 1 2",
    "NDims = 3 3",
    "=",
    "DimSize =",
];
const FILES: &[&str] = &[
    "d.raw",
    "d.raw",
    "LOCAL",
    "LOCAL",
    "missing.raw",
    "LIST",
    "a b.raw",
    "d%03d.raw",
    "",
];
const VALUES: &[f64] = &[0.0, 1.0, 2.0, f64::NAN, f64::INFINITY, -1.0, 1.5, 3e9, -0.0];

#[derive(Debug, Clone)]
struct Case {
    lines: Vec<String>,
    data_file: &'static str,
    element: &'static str,
    msb: bool,
    /// Bytes more (or less) than the header asks for.
    delta: i64,
    seed: Vec<u8>,
    special_floats: Vec<prop::sample::Index>,
}

fn reals() -> impl Strategy<Value = String> {
    vec(
        prop_oneof![
            select(REALS).prop_map(String::from),
            any::<f64>().prop_map(|x| x.to_string())
        ],
        0..5,
    )
    .prop_map(|v| v.join(" "))
}

fn case() -> impl Strategy<Value = Case> {
    (
        (
            prop::option::of(select(vec!["2", "3", "1", "4", "0", "x"])),
            prop::option::weighted(0.95, vec(prop_oneof![4 => (1u8..5).prop_map(|d| d.to_string()), 1 => select(DIMS).prop_map(String::from)], 0..5)),
            prop::option::of(reals()),
            prop::option::of(reals()),
            prop::option::weighted(0.95, select(TYPES)),
            prop::option::of((select(vec!["BinaryDataByteOrderMSB", "ElementByteOrderMSB"]), select(vec!["True", "False", "1", "maybe"]))),
            prop::option::of(select(vec!["0", "-1", "1", "8", "9223372036854775807", "-5", "x"])),
        ),
        vec(select(EXTRA), 0..3),
        select(FILES),
        prop_oneof![4 => Just(0i64), 1 => -2i64..3, 1 => -100i64..100],
        vec(any::<u8>(), 0..64),
        vec(any::<prop::sample::Index>(), 0..8),
        any::<prop::sample::Index>(),
    )
        .prop_map(|((nd, dims, sp, off, ty, msb, hs), extra, file, delta, seed, special, at)| {
            let mut lines = vec!["ObjectType = Image".to_string()];
            if let Some(n) = nd {
                lines.push(format!("NDims = {n}"));
            }
            if let Some(d) = &dims {
                lines.push(format!("DimSize = {}", d.join(" ")));
            }
            if let Some(s) = sp {
                lines.push(format!("ElementSpacing = {s}"));
            }
            if let Some(o) = off {
                lines.push(format!("Offset = {o}"));
            }
            if let Some(t) = ty {
                lines.push(format!("ElementType = {t}"));
            }
            let mut big = false;
            if let Some((k, v)) = msb {
                lines.push(format!("{k} = {v}"));
                big = matches!(v, "True" | "1");
            }
            if let Some(h) = hs {
                lines.push(format!("HeaderSize = {h}"));
            }
            for e in extra {
                let i = at.index(lines.len() + 1);
                lines.insert(i, e.to_string());
            }
            Case { lines, data_file: file, element: ty.unwrap_or(""), msb: big, delta, seed, special_floats: special }
        })
}

fn element_size(t: &str) -> usize {
    match t {
        "MET_UCHAR" | "MET_CHAR" => 1,
        "MET_USHORT" | "MET_SHORT" => 2,
        "MET_DOUBLE" => 8,
        _ => 4,
    }
}

/// The data bytes: what the header asks for (when small), plus `delta`.
fn data(c: &Case) -> Vec<u8> {
    let dims: Option<Vec<usize>> = c
        .lines
        .iter()
        .find_map(|l| l.strip_prefix("DimSize = "))
        .map(|v| {
            v.split_whitespace()
                .map(|t| t.parse::<usize>().ok().filter(|&d| d <= 8))
                .collect()
        })
        .and_then(|v: Option<Vec<usize>>| v);
    let es = element_size(c.element);
    let need = dims.map_or(c.seed.len(), |d| d.iter().product::<usize>() * es);
    let len = (need as i64 + c.delta).max(0) as usize;
    let mut b: Vec<u8> = (0..len)
        .map(|i| c.seed.get(i % c.seed.len().max(1)).copied().unwrap_or(0))
        .collect();
    // Some exact NaN/Inf/non-integer values at random elements.
    for ix in &c.special_floats {
        let n = len / es;
        if n == 0 {
            break;
        }
        let i = ix.index(n);
        let v = VALUES[i % VALUES.len()];
        let bytes: Vec<u8> = match (c.element, c.msb) {
            ("MET_FLOAT", false) => (v as f32).to_le_bytes().to_vec(),
            ("MET_FLOAT", true) => (v as f32).to_be_bytes().to_vec(),
            ("MET_DOUBLE", false) => v.to_le_bytes().to_vec(),
            ("MET_DOUBLE", true) => v.to_be_bytes().to_vec(),
            _ => continue,
        };
        b[i * es..(i + 1) * es].copy_from_slice(&bytes);
    }
    b
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn metaimage_header_and_data(c in case()) {
        let dir = scratch("mhd");
        let head = dir.join("h.mhd");
        let mut text = c.lines.join("\n");
        text.push_str(&format!("\nElementDataFile = {}\n", c.data_file));
        let mut bytes = text.into_bytes();
        let body = data(&c);
        match c.data_file {
            "LOCAL" => bytes.extend(&body),
            "d.raw" => put(&dir.join("d.raw"), &body),
            _ => {}
        }
        put(&head, &bytes);
        let name = dir.display().to_string();
        let header = mhd_read::read_header(&head);
        match mhd_read::read(&head) {
            Ok(img) => {
                let h = header.as_ref().expect("read succeeded but read_header failed");
                prop_assert_eq!(img.dims, h.dims);
                prop_assert_eq!(img.data.len(), h.dims.iter().product::<usize>());
            }
            Err(e) => one_line(&e, &name)?,
        }
        if let Err(e) = &header {
            one_line(e, &name)?;
        }
        // As a scene's volume: labels must be integers >= 0, grids within budget.
        let scene = format!(
            "[volume]\nshape = \"file\"\nfile = {:?}\nmax_voxels = {BUDGET}\n",
            head.display().to_string()
        );
        let s = Scene::from_str(&scene, "m.toml").unwrap();
        match s.build_grid() {
            Ok(g) => prop_assert!(g.len() <= BUDGET),
            Err(e) => one_line(&e, "m.toml")?,
        }
    }
}
