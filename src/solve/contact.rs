//! Penalty contact inside an implicit step, in a model's own unknowns.
//!
//! A pair's penalty `½ K V²` (see [`crate::collide::penalty`]) is detected
//! once at the step's start `u₀` and linearised there, as SOFA does: with
//! `g = Jᵀ dV/dx` the gradient mapped to the model's unknowns (frames: `Jᵀ` of
//! the skinning; hexfem: the trilinear embedding), the volume during the step
//! is `V(u) = max(0, V₀ + g·(u − u₀))`. The force is `−K V(u) g` and its
//! stiffness the rank-1 `−K g gᵀ` while `V(u) > 0` (zero once the linearised
//! bodies separate: a penalty never pulls). The `V d²V/dx²` term is dropped
//! (Gauss-Newton), so the operator stays semi-definite.

use super::implicit::Mechanical;

/// One pair's linearised penalty, in model unknowns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactTerm {
    /// `K` (N/m⁵).
    pub stiffness: f64,
    /// `V₀` (m³) at the detection.
    pub volume: f64,
    /// `g = Jᵀ dV/dx`, sparse `(unknown, value)` (m²).
    pub gradient: Vec<(usize, f64)>,
    /// `g · u₀`: where the linearisation was taken.
    pub offset: f64,
}

impl ContactTerm {
    /// `g · x`.
    pub fn dot(&self, x: &[f64]) -> f64 {
        self.gradient.iter().map(|&(i, g)| g * x[i]).sum()
    }

    /// The linearised volume at displacement `u`, clamped at 0.
    pub fn volume_at(&self, u: &[f64]) -> f64 {
        (self.volume + self.dot(u) - self.offset).max(0.0)
    }

    /// `½ K V(u)²`.
    pub fn energy_at(&self, u: &[f64]) -> f64 {
        let v = self.volume_at(u);
        0.5 * self.stiffness * v * v
    }
}

/// A model plus the contact terms of one step: a [`Mechanical`] whose force
/// and stiffness carry the penalty.
pub struct WithContact<'a, S: Mechanical + ?Sized> {
    pub sys: &'a mut S,
    pub terms: &'a [ContactTerm],
    /// Which terms are pressed at the last [`Mechanical::force`] point.
    active: Vec<bool>,
}

impl<'a, S: Mechanical + ?Sized> WithContact<'a, S> {
    pub fn new(sys: &'a mut S, terms: &'a [ContactTerm]) -> Self {
        WithContact {
            sys,
            terms,
            active: vec![true; terms.len()],
        }
    }
}

impl<S: Mechanical + ?Sized> Mechanical for WithContact<'_, S> {
    fn dim(&self) -> usize {
        self.sys.dim()
    }
    fn force(&mut self, u: &[f64], load: f64, f: &mut [f64]) {
        self.sys.force(u, load, f);
        for (t, a) in self.terms.iter().zip(&mut self.active) {
            let v = t.volume_at(u);
            *a = v > 0.0;
            let s = -t.stiffness * v;
            for &(i, g) in &t.gradient {
                f[i] += s * g;
            }
        }
    }
    fn df_du(&self, v: &[f64], out: &mut [f64]) {
        self.sys.df_du(v, out);
        for (t, _) in self.terms.iter().zip(&self.active).filter(|(_, a)| **a) {
            let s = -t.stiffness * t.dot(v);
            for &(i, g) in &t.gradient {
                out[i] += s * g;
            }
        }
    }
    fn mass(&self) -> &[f64] {
        self.sys.mass()
    }
    fn fixed(&self) -> &[bool] {
        self.sys.fixed()
    }
    fn block(&self) -> usize {
        self.sys.block()
    }
    fn stiffness_blocks(&self) -> Option<Vec<f64>> {
        // `K̂ = −∂f/∂u` gains `K g gᵀ`: its diagonal blocks for block-Jacobi.
        let mut k = self.sys.stiffness_blocks()?;
        let b = self.sys.block();
        for (t, _) in self.terms.iter().zip(&self.active).filter(|(_, a)| **a) {
            // Entries of one block are grouped by their block index.
            let mut by: std::collections::BTreeMap<usize, Vec<(usize, f64)>> = Default::default();
            for &(i, g) in &t.gradient {
                by.entry(i / b).or_default().push((i % b, g));
            }
            for (blk, e) in by {
                for &(r, gr) in &e {
                    for &(c, gc) in &e {
                        k[blk * b * b + r * b + c] += t.stiffness * gr * gc;
                    }
                }
            }
        }
        Some(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One mass on a spring-free line pressed by a penalty: force and product.
    struct Free(Vec<f64>, Vec<bool>);
    impl Mechanical for Free {
        fn dim(&self) -> usize {
            3
        }
        fn force(&mut self, _u: &[f64], _l: f64, f: &mut [f64]) {
            f.iter_mut().for_each(|x| *x = 0.0);
        }
        fn df_du(&self, _v: &[f64], out: &mut [f64]) {
            out.iter_mut().for_each(|x| *x = 0.0);
        }
        fn mass(&self) -> &[f64] {
            &self.0
        }
        fn fixed(&self) -> &[bool] {
            &self.1
        }
    }

    #[test]
    fn linearised_penalty_pushes_then_releases() {
        let mut s = Free(vec![1.0; 3], vec![false; 3]);
        let t = [ContactTerm {
            stiffness: 10.0,
            volume: 0.5,
            gradient: vec![(0, 2.0)],
            offset: 0.0,
        }];
        let mut w = WithContact::new(&mut s, &t);
        let mut f = [0.0; 3];
        w.force(&[0.0; 3], 1.0, &mut f);
        assert_eq!(f, [-10.0, 0.0, 0.0]);
        let mut k = [0.0; 3];
        w.df_du(&[1.0, 0.0, 0.0], &mut k);
        assert_eq!(k, [-40.0, 0.0, 0.0]);
        // Moved back by more than V₀/|g|: separated, no pull, no stiffness.
        w.force(&[-0.3, 0.0, 0.0], 1.0, &mut f);
        assert_eq!(f, [0.0; 3]);
        w.df_du(&[1.0, 0.0, 0.0], &mut k);
        assert_eq!(k, [0.0; 3]);
    }
}
