//! The files of one `--vtk` run: each output step's surface (and hexfem mesh),
//! and `series.pvd` listing them by time (rewritten after every step, so a run
//! stopped midway still leaves a series that opens).

use crate::error::Result;
use crate::fem::HexModel;
use crate::mesh::TriMesh;
use std::path::{Path, PathBuf};

/// Collects `(time, file)` entries and writes `series.pvd` in `dir`.
pub struct Series {
    dir: PathBuf,
    entries: Vec<(f64, String)>,
}

impl Series {
    pub fn new(dir: &Path) -> Self {
        Series {
            dir: dir.to_path_buf(),
            entries: Vec::new(),
        }
    }

    /// Writes `surface_<step>.vtp` (and `mesh_<step>.vtu` when `hex` is given)
    /// for time `t`, then `series.pvd`.
    pub fn step(
        &mut self,
        step: usize,
        t: f64,
        mesh: &TriMesh,
        rest: &[[f32; 3]],
        hex: Option<&HexModel>,
    ) -> Result<()> {
        let surf = format!("surface_{step:05}.vtp");
        super::write_vtp(&self.dir.join(&surf), mesh, rest)?;
        self.entries.push((t, surf));
        if let Some(m) = hex {
            let vol = format!("mesh_{step:05}.vtu");
            super::hex::write_vtu(&self.dir.join(&vol), m)?;
            self.entries.push((t, vol));
        }
        self.write()
    }

    /// `series.pvd`: one DataSet per file; a step's surface and mesh share its
    /// time as parts 0 and 1.
    fn write(&self) -> Result<()> {
        super::write_pvd(&self.dir.join("series.pvd"), &self.entries)
    }
}
