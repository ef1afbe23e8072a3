//! The trilinear hexahedron on a cube: shape functions, 2×2×2 Gauss stiffness,
//! child-to-parent interpolation matrices (Nesme et al. 2006), polar rotation.
//!
//! Corner `k = kx + 2 ky + 4 kz` sits at offset `(kx, ky, kz)` of the cube; DOF
//! `3k + a` is axis `a` of corner `k`. Matrices are row-major 24×24.

/// Offset of corner `k` in the unit cube.
pub fn corner(k: usize) -> [f64; 3] {
    [(k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64]
}

/// Trilinear weights of the 8 corners at local coordinates `p ∈ [0,1]³`.
pub fn weights(p: [f64; 3]) -> [f64; 8] {
    let mut w = [0.0; 8];
    for (k, wk) in w.iter_mut().enumerate() {
        let c = corner(k);
        *wk = (0..3)
            .map(|a| if c[a] == 1.0 { p[a] } else { 1.0 - p[a] })
            .product();
    }
    w
}

/// Gradients of the 8 shape functions of the unit cube at `p`.
pub fn gradients(p: [f64; 3]) -> [[f64; 3]; 8] {
    let mut g = [[0.0; 3]; 8];
    for (k, gk) in g.iter_mut().enumerate() {
        let c = corner(k);
        let f = |a: usize| if c[a] == 1.0 { p[a] } else { 1.0 - p[a] };
        let d = |a: usize| if c[a] == 1.0 { 1.0 } else { -1.0 };
        *gk = [d(0) * f(1) * f(2), f(0) * d(1) * f(2), f(0) * f(1) * d(2)];
    }
    g
}

/// The 2×2×2 Gauss points of the unit cube (weight 1/8 each).
pub fn gauss_points() -> [[f64; 3]; 8] {
    let a = 0.5 - 0.5 / 3f64.sqrt();
    let b = 0.5 + 0.5 / 3f64.sqrt();
    let mut g = [[0.0; 3]; 8];
    for (k, gk) in g.iter_mut().enumerate() {
        let c = corner(k);
        *gk = [0, 1, 2].map(|i| if c[i] == 1.0 { b } else { a });
    }
    g
}

/// Unit-cube stiffness parts: `K = h (λ Kλ + μ Kμ)` for a cube of side `h`
/// (full 2×2×2 integration).
pub struct UnitStiffness {
    pub k_lambda: Vec<f64>,
    pub k_mu: Vec<f64>,
}

impl UnitStiffness {
    pub fn new() -> Self {
        let mut kl = vec![0.0; 576];
        let mut km = vec![0.0; 576];
        for gp in gauss_points() {
            let g = gradients(gp);
            for i in 0..8 {
                for j in 0..8 {
                    let dot: f64 = (0..3).map(|c| g[i][c] * g[j][c]).sum();
                    for a in 0..3 {
                        for b in 0..3 {
                            let r = (3 * i + a) * 24 + 3 * j + b;
                            kl[r] += 0.125 * g[i][a] * g[j][b];
                            km[r] += 0.125 * (if a == b { dot } else { 0.0 } + g[i][b] * g[j][a]);
                        }
                    }
                }
            }
        }
        UnitStiffness {
            k_lambda: kl,
            k_mu: km,
        }
    }

    /// The stiffness of a voxel of side `h` with Lamé parameters λ, μ, added into `out`.
    pub fn add_voxel(&self, h: f64, lambda: f64, mu: f64, out: &mut [f64]) {
        for r in 0..576 {
            out[r] += h * (lambda * self.k_lambda[r] + mu * self.k_mu[r]);
        }
    }
}

impl Default for UnitStiffness {
    fn default() -> Self {
        Self::new()
    }
}

/// Interpolation matrix (8×8, row = fine corner, column = coarse corner) of a
/// sub-cube of relative size `1/n` at integer offset `o` (in sub-cube units)
/// inside the coarse cube: `u_fine[k] = Σ_K H[k][K] u_coarse[K]`. With `n = 2`
/// these are the eight child-to-parent matrices; larger `n` maps a voxel
/// directly to a level-`log2 n` element.
pub fn interpolation(o: [usize; 3], n: usize) -> [[f64; 8]; 8] {
    let mut h = [[0.0; 8]; 8];
    for (k, row) in h.iter_mut().enumerate() {
        let c = corner(k);
        let p = [0, 1, 2].map(|a| (o[a] as f64 + c[a]) / n as f64);
        *row = weights(p);
    }
    h
}

/// `out += (H ⊗ I3)ᵀ K (H ⊗ I3)` for 24×24 `K` (two passes, 2·4608 products).
pub fn condense_add(h: &[[f64; 8]; 8], k: &[f64], out: &mut [f64]) {
    project_add(h, k, out);
}

/// `out += (Q ⊗ I3)ᵀ K (Q ⊗ I3)` for 24×24 `K` and an 8×N `Q` (row = fine
/// corner): `out` is 3N×3N, DOF `3c + a` being axis `a` of column `c`. With
/// N = 8 this is the trilinear condensation; N = 11 adds the three bubble
/// columns of [`super::coarse`].
pub fn project_add<const N: usize>(q: &[[f64; N]; 8], k: &[f64], out: &mut [f64]) {
    let w = 3 * N;
    assert!(N <= 14, "project_add: at most 14 columns");
    // t = K (Q ⊗ I3): t[(k a), (L b)] = Σ_l K[(k a),(l b)] q[l][L]
    let mut t = [0.0; 24 * 42];
    for r in 0..24 {
        for l in 0..8 {
            for b in 0..3 {
                let kv = k[r * 24 + 3 * l + b];
                if kv != 0.0 {
                    for (cl, &hv) in q[l].iter().enumerate() {
                        t[r * w + 3 * cl + b] += kv * hv;
                    }
                }
            }
        }
    }
    for kk in 0..8 {
        for (ck, &hv) in q[kk].iter().enumerate() {
            if hv == 0.0 {
                continue;
            }
            for a in 0..3 {
                let src = (3 * kk + a) * w;
                let dst = (3 * ck + a) * w;
                for c in 0..w {
                    out[dst + c] += hv * t[src + c];
                }
            }
        }
    }
}

/// 3×3 helpers (row-major).
pub type M3 = [f64; 9];

pub fn mul(a: &M3, b: &M3) -> M3 {
    let mut c = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            c[i * 3 + j] = (0..3).map(|k| a[i * 3 + k] * b[k * 3 + j]).sum();
        }
    }
    c
}

pub fn det(a: &M3) -> f64 {
    a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6])
        + a[2] * (a[3] * a[7] - a[4] * a[6])
}

/// Rotation of the polar decomposition `F = R S` (Higham's iteration
/// `R ← (R + R⁻ᵀ)/2`); identity when `F` is degenerate or inverted.
pub fn polar_rotation(f: &M3) -> M3 {
    let mut r = *f;
    for _ in 0..30 {
        let d = det(&r);
        if !(d > 1e-12) {
            return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        }
        // R⁻ᵀ = cofactor(R) / det
        let cof = [
            r[4] * r[8] - r[5] * r[7],
            r[5] * r[6] - r[3] * r[8],
            r[3] * r[7] - r[4] * r[6],
            r[2] * r[7] - r[1] * r[8],
            r[0] * r[8] - r[2] * r[6],
            r[1] * r[6] - r[0] * r[7],
            r[1] * r[5] - r[2] * r[4],
            r[2] * r[3] - r[0] * r[5],
            r[0] * r[4] - r[1] * r[3],
        ];
        let mut change = 0.0;
        for i in 0..9 {
            let n = 0.5 * (r[i] + cof[i] / d);
            change += (n - r[i]).abs();
            r[i] = n;
        }
        if change < 1e-15 {
            break;
        }
    }
    r
}

/// Deformation gradient at the centre of a cube of side `size` whose corners
/// sit at `x[k]` (any common translation).
pub fn centre_gradient(x: &[[f64; 3]; 8], size: f64) -> M3 {
    let g = gradients([0.5; 3]);
    let mut f = [0.0; 9];
    for k in 0..8 {
        for a in 0..3 {
            for b in 0..3 {
                f[a * 3 + b] += x[k][a] * g[k][b] / size;
            }
        }
    }
    f
}
