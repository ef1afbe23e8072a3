//! Von Mises stress for the viewer's "colour by stress", for any model.
//!
//! The models keep their stresses at their own samples (Gauss points, frame
//! integration points), so one picture for all of them is drawn from what
//! every model answers: its displacement field. It is sampled at the voxel
//! lattice's nodes; each material voxel gets the deformation gradient of the
//! trilinear interpolant at its centre, the corotational small strain
//! `sym(RᵀF) − I` and Hooke's stress with the voxel's own λ, μ. A surface
//! vertex shows the voxel that holds it (else the nearest material voxel).
//! On fine hexfem this is the element's own centre stress; on frames and
//! coarse cells it is the voxel-scale picture of their field (coarse hexfem:
//! of the corner field, as its surface).
//!
//! ```
//! # use voxframe::voxel::{Material, VoxelGrid};
//! # use voxframe::view::stress::voxel_von_mises;
//! let mut g = VoxelGrid::empty([3, 2, 2], 0.01, [0.0; 3]);
//! for v in 0..g.len() {
//!     g.set(v, Material { density: 1000.0, young: 1e6, poisson: 0.0 }, 1);
//! }
//! // 1 % stretch along x: σ_xx = E ε = 1e4 Pa, von Mises 1e4 Pa.
//! let s = voxel_von_mises(&g, |p| Some([0.01 * p[0], 0.0, 0.0]));
//! assert!((s[0] - 1e4).abs() < 1e-6 * 1e4);
//! ```

use crate::app::sim::Simulation;
use crate::fem::hex;
use crate::voxel::VoxelGrid;

/// Von Mises stress (Pa) per voxel of `grid` from the displacement field `u`
/// (at rest points); 0 for empty voxels and where `u` has no answer.
pub fn voxel_von_mises(grid: &VoxelGrid, u: impl Fn([f64; 3]) -> Option<[f64; 3]>) -> Vec<f64> {
    let d = grid.dims;
    let nd = [d[0] + 1, d[1] + 1, d[2] + 1];
    let node = |i: usize, j: usize, k: usize| i + nd[0] * (j + nd[1] * k);
    let mut at: Vec<Option<Option<[f64; 3]>>> = vec![None; nd[0] * nd[1] * nd[2]];
    let h = grid.spacing;
    let mut out = vec![0.0; grid.len()];
    for (v, s) in out.iter_mut().enumerate() {
        if !grid.is_material(v) {
            continue;
        }
        let c = grid.coords(v);
        let mut x = [[0.0; 3]; 8];
        let mut ok = true;
        for (k, xk) in x.iter_mut().enumerate() {
            let o = hex::corner(k);
            let n = [0, 1, 2].map(|a| c[a] + o[a] as usize);
            let slot = &mut at[node(n[0], n[1], n[2])];
            let p = [0, 1, 2].map(|a| grid.origin[a] + n[a] as f64 * h);
            let du = *slot.get_or_insert_with(|| u(p));
            match du {
                Some(du) => *xk = [0, 1, 2].map(|a| o[a] * h + du[a]),
                None => ok = false,
            }
        }
        if ok {
            let (l, m) = crate::voxel::lame::lame(grid.young[v] as f64, grid.poisson[v] as f64);
            *s = von_mises(&hex::centre_gradient(&x, h), l, m);
        }
    }
    out
}

/// Von Mises stress of Hooke's law on the corotational strain of `f`.
fn von_mises(f: &hex::M3, lambda: f64, mu: f64) -> f64 {
    let r = hex::polar_rotation(f);
    // RᵀF, symmetrised, less I.
    let mut e = [0.0; 9];
    for a in 0..3 {
        for b in 0..3 {
            e[3 * a + b] = (0..3).map(|k| r[3 * k + a] * f[3 * k + b]).sum();
        }
    }
    let mut eps = [0.0; 9];
    for a in 0..3 {
        for b in 0..3 {
            eps[3 * a + b] = 0.5 * (e[3 * a + b] + e[3 * b + a]) - if a == b { 1.0 } else { 0.0 };
        }
    }
    let tr = eps[0] + eps[4] + eps[8];
    let sig =
        |a: usize, b: usize| 2.0 * mu * eps[3 * a + b] + if a == b { lambda * tr } else { 0.0 };
    let (sx, sy, sz) = (sig(0, 0), sig(1, 1), sig(2, 2));
    let (txy, tyz, tzx) = (sig(0, 1), sig(1, 2), sig(2, 0));
    (0.5 * ((sx - sy).powi(2) + (sy - sz).powi(2) + (sz - sx).powi(2))
        + 3.0 * (txy * txy + tyz * tyz + tzx * tzx))
        .sqrt()
}

/// Von Mises stress (Pa) at each surface vertex (given at rest) of `sim`'s
/// host state (call `sync` first): the value of the voxel holding it.
pub fn vertex_von_mises(sim: &dyn Simulation, grid: &VoxelGrid, rest: &[[f32; 3]]) -> Vec<f32> {
    // Hexfem: the corner field (what its surface shows); its probes recover
    // the condensed modes per call, too slow to sample every node per frame.
    let s = match sim.hex_model() {
        Some(m) => voxel_von_mises(grid, |p| m.corner_displacement(p)),
        None => voxel_von_mises(grid, |p| sim.displacement(p)),
    };
    rest.iter()
        .map(|p| {
            let p = p.map(|x| x as f64);
            holding_voxel(grid, p).map_or(0.0, |v| s[v] as f32)
        })
        .collect()
}

/// The material voxel that holds `p`, else the material voxel of the 27
/// around it whose centre is nearest.
fn holding_voxel(grid: &VoxelGrid, p: [f64; 3]) -> Option<usize> {
    grid.voxel_at(p)
        .filter(|&v| grid.is_material(v))
        .or_else(|| grid.nearest_voxel(p, |v| grid.is_material(v)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::voxel::Material;

    fn block(poisson: f64) -> VoxelGrid {
        let mut g = VoxelGrid::empty([3, 2, 5], 0.02, [0.1, 0.0, -0.03]);
        for v in 0..g.len() {
            let m = Material {
                density: 1000.0,
                young: 2e6,
                poisson,
            };
            g.set(v, m, 1);
        }
        g
    }

    /// Pure shear u = (γ y, 0, 0): τ = μ γ, von Mises √3 τ; a rotation on
    /// top of a stretch changes nothing (corotational strain).
    #[test]
    fn shear_and_rotated_stretch_give_the_analytic_von_mises() {
        let g = block(0.25);
        let (l, m) = crate::voxel::lame::lame(2e6, 0.25);
        let gamma = 1e-3;
        let s = voxel_von_mises(&g, |p| Some([gamma * p[1], 0.0, 0.0]));
        let want = 3f64.sqrt() * m * gamma;
        assert!(
            s.iter().all(|&x| (x - want).abs() < 1e-3 * want),
            "{s:?} vs {want}"
        );
        // Stretch ε along x, then a 0.7 rad turn about z: uniaxial strain,
        // σ_xx = (λ + 2μ) ε, σ_yy = σ_zz = λ ε, von Mises 2 μ ε.
        let eps = 2e-3;
        let (c, sn) = (0.7f64.cos(), 0.7f64.sin());
        let s = voxel_von_mises(&g, |p| {
            let x = [(1.0 + eps) * p[0], p[1], p[2]];
            let y = [c * x[0] - sn * x[1], sn * x[0] + c * x[1], x[2]];
            Some([0, 1, 2].map(|a| y[a] - p[a]))
        });
        let want = 2.0 * m * eps;
        assert!(l > 0.0);
        assert!(
            s.iter().all(|&x| (x - want).abs() < 1e-2 * want),
            "{s:?} vs {want}"
        );
    }

    #[test]
    fn empty_voxels_and_missing_displacements_read_zero() {
        let mut g = block(0.3);
        g.clear(4);
        let s = voxel_von_mises(&g, |p| (p[0] < 0.13).then_some([1e-3 * p[0], 0.0, 0.0]));
        assert_eq!(s[4], 0.0);
        // Voxels whose far corners have no answer read zero; the others stress.
        assert!(s.iter().all(|&x| x == 0.0 || x > 0.0));
        assert!(s.iter().any(|&x| x == 0.0) && s.iter().any(|&x| x > 0.0));
        assert!(holding_voxel(&g, [0.1 - 0.005, 0.01, -0.02]).is_some());
        assert!(holding_voxel(&g, [5.0, 5.0, 5.0]).is_none());
    }
}
