//! The penalty response of one pair: the energy `½ K V²`, the vertex forces
//! `f = −K V dV/dx` and the rank-1 implicit stiffness `−K (dV/dx)(dV/dx)ᵀ`
//! (the Gauss-Newton part of the Hessian: the `V d²V/dx²` term is dropped,
//! which keeps the matrix negative semi-definite for the CG of implicit Euler).
//! Models map vertex forces to their DOFs through `Jᵀ` and displacements to
//! vertices through `J` (frames: the skinning; hexfem: the trilinear embedding).

use super::ldi::PairContact;

/// One pair's penalty, frozen for a step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Penalty {
    /// `K` (N/m⁵).
    pub stiffness: f64,
    pub volume: f64,
    /// `dV/dx` at each body's vertices.
    pub gradient: [Vec<[f64; 3]>; 2],
}

impl Penalty {
    /// `stiffness` when given, else [`crate::scene::default_stiffness`] from the
    /// stiffer body's `young`, the `voxel` edge and the contact area `|dV/dx|`.
    ///
    /// ```
    /// use voxframe::collide::{ldi, penalty::Penalty, Shape};
    /// let a = Shape::cuboid([0.0; 3], [1.0; 3]).unwrap().surface();
    /// let b = Shape::cuboid([0.99, 0.0, 0.0], [2.0, 1.0, 1.0]).unwrap().surface();
    /// let c = ldi::pair_cpu(&a, &b, &Default::default());
    /// let p = Penalty::new(&c, None, 1e5, 0.01);
    /// let f = p.forces();
    /// let fx: f64 = f[0].iter().map(|v| v[0]).sum();
    /// // 1 cm into a 1 m² face at E = 1e5 Pa and 1 cm voxels: E · A · δ / v = 1e5 N back.
    /// assert!((fx + 1e5).abs() < 2e3, "{fx}");
    /// ```
    pub fn new(c: &PairContact, stiffness: Option<f64>, young: f64, voxel: f64) -> Self {
        let mut p = Penalty {
            stiffness: 0.0,
            volume: c.volume,
            gradient: c.gradient.clone(),
        };
        p.stiffness = stiffness
            .unwrap_or_else(|| crate::scene::default_stiffness(young, voxel, p.gradient_norm(0)));
        p
    }

    /// `|dV/dx|` over body `b`'s vertices summed per component (the contact
    /// area when the pair is pressed along one direction).
    pub fn gradient_norm(&self, b: usize) -> f64 {
        let s = self.gradient[b]
            .iter()
            .fold([0.0; 3], |s, g| [0, 1, 2].map(|k| s[k] + g[k]));
        (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt()
    }

    pub fn energy(&self) -> f64 {
        0.5 * self.stiffness * self.volume * self.volume
    }

    /// `−K V dV/dx` at each body's vertices.
    pub fn forces(&self) -> [Vec<[f64; 3]>; 2] {
        let s = -self.stiffness * self.volume;
        self.gradient
            .clone()
            .map(|g| g.iter().map(|v| v.map(|x| s * x)).collect())
    }

    /// `−K g (gᵀ dx)`: the implicit stiffness applied to vertex displacements
    /// `dx` of both bodies (obstacles pass zeros).
    pub fn stiffness_product(&self, dx: [&[[f64; 3]]; 2]) -> [Vec<[f64; 3]>; 2] {
        let dot: f64 = (0..2)
            .flat_map(|b| self.gradient[b].iter().zip(dx[b]))
            .map(|(g, d)| g[0] * d[0] + g[1] * d[1] + g[2] * d[2])
            .sum();
        let s = -self.stiffness * dot;
        self.gradient
            .clone()
            .map(|g| g.iter().map(|v| v.map(|x| s * x)).collect())
    }
}
