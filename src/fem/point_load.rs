//! Runtime point forces on the hexahedral model (the viewer's drag spring):
//! a force at a material point is spread over the nodes of the element that
//! holds it with the trilinear weights there, the path of a scene's
//! `[[load]]` at a voxel centre. The forces add to `f_ext`, so the energy
//! (`−u·f_ext`) and the dynamic and static solves see them, on both backends.
//!
//! ```
//! # use voxframe::{fem::model::{HexModel, HexParams}, gpu::Exec, voxel::{Material, VoxelGrid}};
//! let mut grid = VoxelGrid::empty([5, 3, 3], 0.01, [0.0; 3]);
//! for v in 0..grid.len() {
//!     grid.set(v, Material { density: 1000.0, young: 1e5, poisson: 0.3 }, 1);
//! }
//! let mut m = HexModel::build(&Exec::Cpu, &grid, &HexParams::default()).unwrap();
//! let nodes = m.node_forces_at([0.045, 0.015, 0.015], [0.0, 0.0, 1.0]).unwrap();
//! m.add_node_forces(&nodes).unwrap();
//! let back: Vec<_> = nodes.iter().map(|&(n, f)| (n, f.map(|x| -x))).collect();
//! m.add_node_forces(&back).unwrap(); // removes it again
//! ```

use super::model::HexModel;
use crate::error::{Error, Result};

impl HexModel {
    /// The node forces of a force `f` (N) at the rest point `x`: the trilinear
    /// weights of the simulated level's element that holds `x` (or of the
    /// material voxel nearest it, within one voxel). A query.
    pub fn node_forces_at(&self, x: [f64; 3], f: [f64; 3]) -> Result<Vec<(usize, [f64; 3])>> {
        let (e, w) = self.locate_near(x).ok_or_else(|| {
            Error::Model(format!(
                "hexfem: a point force at {x:?} lies off the material"
            ))
        })?;
        let el = &self.topology().elements[e];
        Ok((0..8)
            .filter(|&k| w[k] != 0.0)
            .map(|k| (el.nodes[k] as usize, f.map(|c| w[k] * c)))
            .collect())
    }

    /// Adds `forces` (node, N) to the external forces, on the host and on the
    /// GPU; the next steps feel them. Changes the simulation.
    pub fn add_node_forces(&mut self, forces: &[(usize, [f64; 3])]) -> Result<()> {
        let nn = self.node_count();
        if let Some(&(n, _)) = forces.iter().find(|(n, _)| *n >= nn) {
            return Err(Error::Model(format!(
                "hexfem: a force at node {n}, past the model's {nn} nodes"
            )));
        }
        for &(n, f) in forces {
            for a in 0..3 {
                self.fext[3 * n + a] += f[a];
            }
        }
        if let Some(g) = &self.gpu {
            let nodes: Vec<usize> = forces.iter().map(|&(n, _)| n).collect();
            g.upload_forces(self, &nodes);
        }
        Ok(())
    }
}
