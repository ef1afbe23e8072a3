//! Carrying the motion across a cut: the model rebuilt on the new map takes
//! the surviving frames' transforms and velocities, and a frame added for a
//! newly separated component starts where the old model had moved its point,
//! so the motion stays continuous.

use super::model::FrameModel;
use crate::error::{Error, Result};
use glam::{DMat3, DVec3};

impl FrameModel {
    /// Copies the state of `old` into this (freshly built) model: frame `j`
    /// takes old frame `from[j]`'s transform and velocity; a frame with no
    /// old one (`None`) is translated by the old model's displacement at its
    /// rest point, at rest velocity. Then the forces are refreshed and, on
    /// the GPU path, the state is uploaded.
    pub fn carry_state_from(&mut self, old: &FrameModel, from: &[Option<usize>]) -> Result<()> {
        if from.len() != self.state.len() || self.params.frame_type != old.params.frame_type {
            return Err(Error::Model(format!(
                "carry_state_from: {} sources for {} frames (or another frame type)",
                from.len(),
                self.state.len()
            )));
        }
        let na = 3 * self.state.d();
        let nd = self.params.frame_type.dofs();
        for (j, src) in from.iter().enumerate() {
            match *src {
                Some(i) if i < old.state.len() => {
                    self.state.a[j * na..(j + 1) * na].copy_from_slice(old.state.a_of(i));
                    self.state.t[j] = old.state.t[i];
                    self.state.rot[j] = old.state.rot[i];
                    self.velocity[j * nd..(j + 1) * nd]
                        .copy_from_slice(&old.velocity[i * nd..(i + 1) * nd]);
                }
                Some(i) => return Err(Error::Model(format!("carry_state_from: no old frame {i}"))),
                None => {
                    let x = self.state.rest[j];
                    let to = old.probe(x.to_array()).map(DVec3::from_array);
                    let u = to.map(|p| p - x).unwrap_or(DVec3::ZERO);
                    self.state.set_frame_affine(j, DMat3::IDENTITY, u);
                }
            }
        }
        self.gpu_ahead = false;
        self.forces();
        if self.gpu.is_some() {
            self.push_state()?;
        }
        Ok(())
    }

    /// An upper bound of any material point's displacement: with convex
    /// weights, the largest `|o_i − x̄_i| + ‖M_i − I‖ r + ‖Q_i‖ r²` over
    /// frames, `r` the grid's diagonal (no material point is farther from a frame).
    pub fn displacement_bound(&self) -> f64 {
        let g = self.grid();
        let reach = (0..3)
            .map(|a| (g.dims[a] as f64 * g.spacing).powi(2))
            .sum::<f64>()
            .sqrt();
        let d = self.state.d();
        (0..self.state.len())
            .map(|i| {
                let a = self.state.a_of(i);
                let mut t2 = 0.0;
                let mut m2 = 0.0;
                let mut q2 = 0.0;
                for r in 0..3 {
                    let o = a[r * d] - self.state.rest[i][r];
                    t2 += o * o;
                    for c in 1..d {
                        let id = if c == r + 1 { 1.0 } else { 0.0 };
                        let e = a[r * d + c] - id;
                        if c <= 3 {
                            m2 += e * e;
                        } else {
                            q2 += e * e;
                        }
                    }
                }
                let qn = (q2 * (d.saturating_sub(4)) as f64).sqrt();
                t2.sqrt() + m2.sqrt() * reach + qn * reach * reach
            })
            .fold(0.0, f64::max)
    }
}
