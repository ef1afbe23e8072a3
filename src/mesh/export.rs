//! OBJ and PLY export. OBJ carries positions and faces (1-based); PLY (ASCII,
//! so any viewer and a diff can read it) adds the per-vertex `label` and, when
//! given, a per-vertex `scalar` (strain, stress, ...).

use super::TriMesh;
use crate::error::{Error, Result};
use std::path::Path;

fn check(mesh: &TriMesh) -> Result<()> {
    let nv = mesh.positions.len();
    if let Some(i) = mesh.triangles.iter().flatten().find(|&&i| i as usize >= nv) {
        return Err(Error::Model(format!(
            "mesh export: triangle index {i} >= {nv} vertices"
        )));
    }
    if !mesh.labels.is_empty() && mesh.labels.len() != nv {
        return Err(Error::Model(format!(
            "mesh export: {} labels for {nv} vertices",
            mesh.labels.len()
        )));
    }
    Ok(())
}

/// Writes a Wavefront OBJ (`v x y z`, `f a b c`, 1-based).
pub fn write_obj(path: &Path, mesh: &TriMesh) -> Result<()> {
    check(mesh)?;
    crate::io::write_atomic(path, |w| {
        writeln!(w, "# voxframe marching-cubes surface")?;
        for p in &mesh.positions {
            writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
        }
        for t in &mesh.triangles {
            writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
        }
        Ok(())
    })
}

/// Writes an ASCII PLY with `x y z label [scalar]` per vertex.
pub fn write_ply(path: &Path, mesh: &TriMesh, scalar: Option<&[f32]>) -> Result<()> {
    check(mesh)?;
    let nv = mesh.positions.len();
    if let Some(s) = scalar {
        if s.len() != nv {
            return Err(Error::Model(format!(
                "mesh export: {} scalars for {nv} vertices",
                s.len()
            )));
        }
    }
    let mut head = format!(
        "ply\nformat ascii 1.0\ncomment voxframe marching-cubes surface\nelement vertex {nv}\n\
         property float x\nproperty float y\nproperty float z\nproperty uint label\n"
    );
    if scalar.is_some() {
        head.push_str("property float scalar\n");
    }
    head.push_str(&format!(
        "element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.triangles.len()
    ));
    crate::io::write_atomic(path, |w| {
        w.write_all(head.as_bytes())?;
        for (i, p) in mesh.positions.iter().enumerate() {
            let l = mesh.labels.get(i).copied().unwrap_or(0);
            match scalar {
                Some(s) => writeln!(w, "{} {} {} {l} {}", p[0], p[1], p[2], s[i]),
                None => writeln!(w, "{} {} {} {l}", p[0], p[1], p[2]),
            }?;
        }
        for t in &mesh.triangles {
            writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
        }
        Ok(())
    })
}
