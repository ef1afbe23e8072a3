//! VTK XML files for ParaView (`--vtk`): `maps.vti` (ImageData, every voxel map
//! and shape field as cell data), `surface_<step>.vtp` (PolyData with labels and
//! displacement), `mesh_<step>.vtu` (hexfem: UnstructuredGrid of hexahedra with
//! displacement and von Mises stress) and `series.pvd` (a Collection tying each
//! step's files to its time). ASCII, VTK file format version 1.0 as specified at
//! <https://docs.vtk.org/en/latest/design_documents/VTKFileFormats.html>, written
//! through [`crate::io::write_atomic`]. [`read_array`] reads an array back.
//!
//! ```
//! use voxframe::vtk;
//! let dir = std::env::temp_dir().join(format!("voxframe-vtk-doc-{}", std::process::id()));
//! voxframe::io::ensure_dir(&dir).unwrap();
//! let p = dir.join("maps.vti");
//! let f = vec![1.0f32, 2.0];
//! vtk::write_vti(&p, [2, 1, 1], 0.5, [0.0; 3], &[("young", &f[..])]).unwrap();
//! let text = std::fs::read_to_string(&p).unwrap();
//! assert_eq!(vtk::read_array(&text, "young").unwrap(), vec![1.0, 2.0]);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

pub mod hex;
mod series;

pub use series::Series;

use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use std::fmt::Write as _;
use std::path::Path;

/// One `<DataArray>` of ASCII values, `n` components each.
fn array<T: std::fmt::Display>(out: &mut String, ty: &str, name: &str, n: usize, v: &[T]) {
    let _ = write!(
        out,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{n}\" format=\"ascii\">\n"
    );
    for (i, x) in v.iter().enumerate() {
        let _ = write!(out, "{x}{}", if (i + 1) % 12 == 0 { "\n" } else { " " });
    }
    out.push_str("\n</DataArray>\n");
}

/// Non-finite values (empty voxels' distance) written as a large finite
/// sentinel would lie; VTK's ASCII reader accepts `nan` and `inf`, so keep them.
fn f32s(v: &[f32]) -> Vec<String> {
    v.iter()
        .map(|x| match x {
            x if x.is_nan() => "nan".to_string(),
            x if x.is_infinite() => if *x > 0.0 { "inf" } else { "-inf" }.to_string(),
            x => x.to_string(),
        })
        .collect()
}

fn head(kind: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n")
}

fn write(path: &Path, text: String) -> Result<()> {
    crate::io::write_bytes(path, text.as_bytes())
}

/// `maps.vti`: a `dims` grid of cubic voxels of side `spacing` whose min corner
/// is `origin`; each field holds one value per voxel, x fastest.
pub fn write_vti(
    path: &Path,
    dims: [usize; 3],
    spacing: f64,
    origin: [f64; 3],
    fields: &[(&str, &[f32])],
) -> Result<()> {
    let n: usize = dims.iter().product();
    if let Some((name, f)) = fields.iter().find(|(_, f)| f.len() != n) {
        return Err(Error::Model(format!(
            "vtk: field {name} has {} values for {n} voxels",
            f.len()
        )));
    }
    let ext = format!("0 {} 0 {} 0 {}", dims[0], dims[1], dims[2]);
    let mut s = head("ImageData");
    let _ = write!(
        s,
        "<ImageData WholeExtent=\"{ext}\" Origin=\"{} {} {}\" Spacing=\"{spacing} {spacing} {spacing}\">\n<Piece Extent=\"{ext}\">\n<PointData>\n</PointData>\n<CellData>\n",
        origin[0], origin[1], origin[2]
    );
    for (name, f) in fields {
        array(&mut s, "Float32", name, 1, &f32s(f));
    }
    s.push_str("</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    write(path, s)
}

/// `surface_<step>.vtp`: the mesh at `mesh.positions` (deformed), with point data
/// `label` and `displacement` (position − `rest`).
pub fn write_vtp(path: &Path, mesh: &TriMesh, rest: &[[f32; 3]]) -> Result<()> {
    let nv = mesh.positions.len();
    if rest.len() != nv || (!mesh.labels.is_empty() && mesh.labels.len() != nv) {
        return Err(Error::Model(format!(
            "vtk: {} rest positions and {} labels for {nv} vertices",
            rest.len(),
            mesh.labels.len()
        )));
    }
    if let Some(i) = mesh.triangles.iter().flatten().find(|&&i| i as usize >= nv) {
        return Err(Error::Model(format!(
            "vtk: triangle index {i} >= {nv} vertices"
        )));
    }
    let mut s = head("PolyData");
    let _ = write!(
        s,
        "<PolyData>\n<Piece NumberOfPoints=\"{nv}\" NumberOfPolys=\"{}\">\n<PointData>\n",
        mesh.triangles.len()
    );
    let labels: Vec<u32> = (0..nv)
        .map(|i| mesh.labels.get(i).copied().unwrap_or(0))
        .collect();
    array(&mut s, "UInt32", "label", 1, &labels);
    let disp: Vec<f32> = mesh
        .positions
        .iter()
        .zip(rest)
        .flat_map(|(p, r)| [0, 1, 2].map(|a| p[a] - r[a]))
        .collect();
    array(&mut s, "Float32", "displacement", 3, &f32s(&disp));
    s.push_str("</PointData>\n<Points>\n");
    let pos: Vec<f32> = mesh.positions.iter().flatten().copied().collect();
    array(&mut s, "Float32", "Points", 3, &f32s(&pos));
    s.push_str("</Points>\n<Polys>\n");
    let conn: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    array(&mut s, "Int64", "connectivity", 1, &conn);
    let offs: Vec<usize> = (1..=mesh.triangles.len()).map(|t| 3 * t).collect();
    array(&mut s, "Int64", "offsets", 1, &offs);
    s.push_str("</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    write(path, s)
}

/// `series.pvd`: `(time, file)` pairs, files relative to the .pvd's directory.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<()> {
    let mut s = head("Collection");
    s.push_str("<Collection>\n");
    for (i, (t, f)) in entries.iter().enumerate() {
        // Files sharing a time are parts of one step.
        let part = entries[..i].iter().filter(|(u, _)| u == t).count();
        let _ = writeln!(
            s,
            "<DataSet timestep=\"{t}\" group=\"\" part=\"{part}\" file=\"{f}\"/>"
        );
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    write(path, s)
}

/// The values of the `<DataArray Name="name">` in VTK XML `text` (ASCII), as f64
/// (`nan`/`inf` included); `None` when there is no such array.
pub fn read_array(text: &str, name: &str) -> Option<Vec<f64>> {
    let tag = format!("Name=\"{name}\"");
    let at = text.find(&tag)?;
    let body = &text[at..];
    let start = body.find('>')? + 1;
    let end = body.find("</DataArray>")?;
    body[start..end]
        .split_whitespace()
        .map(|t| t.parse::<f64>().ok())
        .collect()
}
