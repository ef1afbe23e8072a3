//! Loading triangle meshes: Wavefront OBJ (`v` and `f` lines; polygons are
//! fan-triangulated; `i`, `i/t`, `i/t/n`, `i//n` and negative indices; other
//! statements ignored) and STL, ASCII or binary. Binary is recognised by its exact
//! size `84 + 50 n` (even when its header starts with "solid", as some exporters
//! write), ASCII by a leading `solid` and a `facet` keyword; anything else of 84
//! bytes or more is reported as a truncated binary STL. STL vertices are welded by exact position so
//! that closed meshes come out closed.
//!
//! ```no_run
//! let m = voxframe::mesh::load::load(std::path::Path::new("femur.obj")).unwrap();
//! println!("{} triangles", m.triangles.len());
//! ```

use super::TriMesh;
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// Loads an `.obj` or `.stl` file (by extension, case-insensitive).
pub fn load(path: &Path) -> Result<TriMesh> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let name = path.display().to_string();
    let mesh = match ext.as_str() {
        "obj" => {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            parse_obj(&text, &name)?
        }
        "stl" => {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            parse_stl(&bytes, &name)?
        }
        _ => {
            return Err(Error::Volume(format!(
                "{name}: unknown mesh format \"{ext}\" (use .obj or .stl)"
            )))
        }
    };
    check(&mesh, &name)?;
    Ok(mesh)
}

fn check(m: &TriMesh, name: &str) -> Result<()> {
    if m.triangles.is_empty() {
        return Err(Error::Volume(format!("{name}: the mesh has no triangle")));
    }
    if let Some(p) = m
        .positions
        .iter()
        .find(|p| p.iter().any(|x| !x.is_finite()))
    {
        return Err(Error::Volume(format!("{name}: vertex {p:?} is not finite")));
    }
    Ok(())
}

/// Parses OBJ text; `name` is used in errors (`name:line: ...`).
pub fn parse_obj(text: &str, name: &str) -> Result<TriMesh> {
    let mut m = TriMesh::default();
    for (ln, line) in text.lines().enumerate() {
        let err = |msg: String| Error::Volume(format!("{name}:{}: {msg}", ln + 1));
        let line = line.split('#').next().unwrap_or("");
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let mut p = [0f32; 3];
                for c in &mut p {
                    let t = it
                        .next()
                        .ok_or_else(|| err("vertex needs 3 coordinates".into()))?;
                    *c = t
                        .parse()
                        .map_err(|_| err(format!("bad coordinate \"{t}\"")))?;
                }
                m.positions.push(p);
            }
            Some("f") => {
                let nv = m.positions.len() as i64;
                let mut idx = Vec::new();
                for t in it {
                    let first = t.split('/').next().unwrap_or("");
                    let i: i64 = first
                        .parse()
                        .map_err(|_| err(format!("bad face index \"{t}\"")))?;
                    let j = if i > 0 { i - 1 } else { nv + i };
                    if i == 0 || j < 0 || j >= nv {
                        return Err(err(format!(
                            "face index {i} out of range ({nv} vertices so far)"
                        )));
                    }
                    idx.push(j as u32);
                }
                if idx.len() < 3 {
                    return Err(err(format!("face with {} vertices", idx.len())));
                }
                for k in 1..idx.len() - 1 {
                    m.triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(m)
}

/// Parses an STL file (ASCII or binary, detected as described in the module docs).
pub fn parse_stl(bytes: &[u8], name: &str) -> Result<TriMesh> {
    let binary_size = (bytes.len() >= 84)
        .then(|| 84 + 50 * u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64);
    let soup = if binary_size == Some(bytes.len() as u64) {
        binary_stl(bytes)
    } else if bytes
        .iter()
        .skip_while(|b| b.is_ascii_whitespace())
        .take(5)
        .copied()
        .eq(*b"solid")
        && bytes.windows(5).any(|w| w == b"facet")
    {
        ascii_stl(bytes, name)?
    } else if let Some(s) = binary_size {
        return Err(Error::Volume(format!(
            "{name}: binary STL of {} bytes, but its triangle count needs {s} (truncated?)",
            bytes.len()
        )));
    } else {
        return Err(Error::Volume(format!("{name}: not an STL file")));
    };
    Ok(weld(&soup))
}

fn binary_stl(b: &[u8]) -> Vec<[[f32; 3]; 3]> {
    let n = (b.len() - 84) / 50;
    (0..n)
        .map(|t| {
            let base = 84 + 50 * t + 12;
            let f = |k: usize| {
                let o = base + 4 * k;
                f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
            };
            [0, 1, 2].map(|v| [f(3 * v), f(3 * v + 1), f(3 * v + 2)])
        })
        .collect()
}

fn ascii_stl(b: &[u8], name: &str) -> Result<Vec<[[f32; 3]; 3]>> {
    let text = String::from_utf8_lossy(b);
    let mut out = Vec::new();
    let mut poly: Vec<[f32; 3]> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("vertex") => {
                let mut p = [0f32; 3];
                for c in &mut p {
                    let t = it.next().unwrap_or("");
                    *c = t.parse().map_err(|_| {
                        Error::Volume(format!("{name}:{}: bad vertex coordinate \"{t}\"", ln + 1))
                    })?;
                }
                poly.push(p);
            }
            Some("endloop") => {
                if poly.len() < 3 {
                    return Err(Error::Volume(format!(
                        "{name}:{}: facet with {} vertices",
                        ln + 1,
                        poly.len()
                    )));
                }
                for k in 1..poly.len() - 1 {
                    out.push([poly[0], poly[k], poly[k + 1]]);
                }
                poly.clear();
            }
            _ => {}
        }
    }
    Ok(out)
}

/// Indexed mesh from a triangle soup, merging bit-identical positions.
pub fn weld(soup: &[[[f32; 3]; 3]]) -> TriMesh {
    let mut m = TriMesh::default();
    let mut map: HashMap<[u32; 3], u32> = HashMap::new();
    for tri in soup {
        let t = tri.map(|p| {
            // +0.0 and -0.0 are the same point.
            let key = p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
            *map.entry(key).or_insert_with(|| {
                m.positions.push(p);
                (m.positions.len() - 1) as u32
            })
        });
        m.triangles.push(t);
    }
    m
}
