//! The shared solver: CPU PCG against a faer Cholesky solve, GPU PCG against its
//! CPU twin (iterate by iterate and at convergence), failure reporting, implicit
//! Euler against a dense solve of eq. 5.5, Newton statics on a nonlinear spring net.

mod common;

use faer::linalg::solvers::Solve;
use voxframe::gpu::buffer;
use voxframe::solve::*;

/// 3 DOF per node on an `nx×ny×nz` grid: A = (L + D) ⊗ B with L the 6-neighbour
/// graph Laplacian, D a positive node shift (varying, so Jacobi matters) and B a
/// fixed SPD 3×3 coupling. SPD as a Kronecker product of SPD factors.
fn block_laplacian(d: [usize; 3], seed: u64) -> Csr {
    let b = [[2.0, 0.5, 0.0], [0.5, 2.0, 0.3], [0.0, 0.3, 1.5]];
    let mut rng = common::Rng(seed);
    let nn = d[0] * d[1] * d[2];
    let id = |x: usize, y: usize, z: usize| x + d[0] * (y + d[1] * z);
    let mut t = Vec::new();
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let i = id(x, y, z);
                let mut nbr = Vec::new();
                if x > 0 {
                    nbr.push(id(x - 1, y, z));
                }
                if x + 1 < d[0] {
                    nbr.push(id(x + 1, y, z));
                }
                if y > 0 {
                    nbr.push(id(x, y - 1, z));
                }
                if y + 1 < d[1] {
                    nbr.push(id(x, y + 1, z));
                }
                if z > 0 {
                    nbr.push(id(x, y, z - 1));
                }
                if z + 1 < d[2] {
                    nbr.push(id(x, y, z + 1));
                }
                let diag = nbr.len() as f64 + 0.05 + 3.0 * rng.next_f64();
                for r in 0..3 {
                    for c in 0..3 {
                        t.push(((3 * i + r) as u32, (3 * i + c) as u32, diag * b[r][c]));
                        for &j in &nbr {
                            t.push(((3 * i + r) as u32, (3 * j + c) as u32, -b[r][c]));
                        }
                    }
                }
            }
        }
    }
    Csr::from_triplets(3 * nn, t)
}

fn rhs(n: usize, seed: u64) -> Vec<f64> {
    let mut r = common::Rng(seed);
    (0..n).map(|_| r.next_f64() - 0.3).collect()
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let n: f64 = b.iter().map(|y| y * y).sum();
    (d / n).sqrt()
}

#[test]
fn cpu_pcg_matches_faer_cholesky() {
    let a = block_laplacian([5, 4, 3], 1);
    let n = a.n;
    let b = rhs(n, 2);
    let mut dense = faer::Mat::<f64>::zeros(n, n);
    for i in 0..n {
        for e in a.row_ptr[i] as usize..a.row_ptr[i + 1] as usize {
            dense[(i, a.col[e] as usize)] += a.val[e];
        }
    }
    let llt = dense.llt(faer::Side::Lower).expect("SPD");
    let rb = faer::Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
    let xd = llt.solve(&rb);
    let xd: Vec<f64> = (0..n).map(|i| xd[(i, 0)]).collect();
    let pre = BlockJacobi::from_blocks(3, &a.diagonal_blocks(3)).unwrap();
    let p = CgParams {
        tolerance: 1e-12,
        ..Default::default()
    };
    let mut x = vec![0.0; n];
    let r = pcg(&a, &pre, &b, &mut x, &p).unwrap();
    let e = rel(&x, &xd);
    eprintln!(
        "cpu pcg n={n}: {} iterations, residual {:.2e}, error vs Cholesky {e:.2e}",
        r.iterations, r.residual
    );
    assert!(r.converged && r.residual <= 1e-12);
    assert!(e < 1e-9, "error vs faer {e}");
    // The preconditioner must not cost iterations against plain CG.
    let mut x2 = vec![0.0; n];
    let r2 = pcg(&a, &BlockJacobi::identity(n), &b, &mut x2, &p).unwrap();
    assert!(
        r.iterations <= r2.iterations,
        "{} > {}",
        r.iterations,
        r2.iterations
    );
}

#[test]
fn cpu_pcg_reports_nonconvergence() {
    let a = block_laplacian([5, 4, 3], 1);
    let b = rhs(a.n, 2);
    let pre = BlockJacobi::identity(a.n);
    let p = CgParams {
        max_iterations: 3,
        tolerance: 1e-10,
        ..Default::default()
    };
    let mut x = vec![0.0; a.n];
    assert!(pcg(&a, &pre, &b, &mut x, &p).is_err());
    let p = CgParams {
        require_convergence: false,
        ..p
    };
    let r = pcg(&a, &pre, &b, &mut x, &p).unwrap();
    assert!(!r.converged && r.iterations == 3 && r.residual > 1e-10);
}

#[test]
fn gpu_pcg_matches_cpu_twin() {
    let Some(gpu) = common::gpu() else { return };
    // 693 nodes = 2079 unknowns: 3 workgroups of blocks, 9 of rows.
    let a = block_laplacian([11, 9, 7], 3);
    let n = a.n;
    let b = rhs(n, 4);
    let pre = BlockJacobi::from_blocks(3, &a.diagonal_blocks(3)).unwrap();
    let solver = GpuPcg::new(&gpu.gpu, n as u32, 3).unwrap();
    let op = GpuCsr::new(&gpu, &a, solver.apply_input(), solver.apply_output()).unwrap();
    solver.set_preconditioner(&pre.to_f32()).unwrap();
    let bf: Vec<f32> = b.iter().map(|&v| v as f32).collect();
    buffer::write(&gpu, solver.rhs(), &bf);

    // Iterate by iterate: 6 iterations from x0 = 0 on both. f32 vs f64 rounding
    // (~1e-7 per op, amplified mildly over few iterations) -> 1e-4 relative.
    let fixed = CgParams {
        max_iterations: 6,
        tolerance: 0.0,
        require_convergence: false,
        ..Default::default()
    };
    let rg = solver.solve(&op, &fixed, false).unwrap();
    let xg: Vec<f64> = solver
        .read_solution()
        .unwrap()
        .iter()
        .map(|&v| v as f64)
        .collect();
    let mut xc = vec![0.0; n];
    let rc = pcg(&a, &pre, &b, &mut xc, &fixed).unwrap();
    let e6 = rel(&xg, &xc);
    eprintln!(
        "after 6 its: gpu res {:.3e} cpu res {:.3e}, |xg-xc|/|xc| = {e6:.2e}",
        rg.residual, rc.residual
    );
    assert_eq!(rg.iterations, 6);
    assert!(e6 < 1e-4, "iterate mismatch {e6}");
    assert!((rg.residual - rc.residual).abs() <= 1e-3 * rc.residual);

    // To convergence (f32 reaches ~1e-6 relative residual reliably), vs the f64 solution.
    let p = CgParams {
        tolerance: 1e-5,
        check_every: 10,
        ..Default::default()
    };
    let rg = solver.solve(&op, &p, false).unwrap();
    let xg: Vec<f64> = solver
        .read_solution()
        .unwrap()
        .iter()
        .map(|&v| v as f64)
        .collect();
    let mut xc = vec![0.0; n];
    let rc = pcg(
        &a,
        &pre,
        &b,
        &mut xc,
        &CgParams {
            tolerance: 1e-10,
            ..Default::default()
        },
    )
    .unwrap();
    let e = rel(&xg, &xc);
    let mut xc5 = vec![0.0; n];
    let rc5 = pcg(&a, &pre, &b, &mut xc5, &p).unwrap();
    eprintln!(
        "gpu: {} its res {:.2e}; cpu at same tol: {} its; error vs f64 solution {e:.2e}",
        rg.iterations, rg.residual, rc5.iterations
    );
    assert!(rg.converged && rg.residual <= 1e-5);
    assert!(rg.iterations.abs_diff(rc5.iterations) <= 2 + rc5.iterations / 10);
    // Error ≤ cond(A)·residual; cond of this operator is ~ 60 -> allow 1e-3.
    assert!(
        e < 1e-3,
        "gpu solution error {e} (cpu {} its)",
        rc.iterations
    );

    // Warm start from the converged x: converged at once.
    let rw = solver.solve(&op, &p, true).unwrap();
    assert!(rw.converged && rw.iterations <= 1);

    // Too few iterations is an error, never a silent result.
    let bad = CgParams {
        max_iterations: 3,
        tolerance: 1e-7,
        ..Default::default()
    };
    assert!(solver.solve(&op, &bad, false).is_err());
}

/// A chain of nonlinear springs (3 DOF per node): f_i = Σ_j −k (d + c d³) along
/// each axis separately, d = u_i − u_j, plus an external load; node 0 fixed.
struct Chain {
    n: usize,
    k: f64,
    c: f64,
    load: Vec<f64>,
    mass: Vec<f64>,
    fixed: Vec<bool>,
    lin: Vec<f64>, // tangent spring constant per (edge, axis)
}

impl Chain {
    fn new(nodes: usize, c: f64) -> Self {
        let n = 3 * nodes;
        let mut load = vec![0.0; n];
        for i in 0..nodes {
            load[3 * i] = 0.3;
            load[3 * i + 1] = -0.2 * (i as f64);
            load[3 * i + 2] = 0.1;
        }
        let mut fixed = vec![false; n];
        fixed[..3].iter_mut().for_each(|f| *f = true);
        Chain {
            n,
            k: 50.0,
            c,
            load,
            mass: (0..n).map(|i| 1.0 + (i % 5) as f64 * 0.1).collect(),
            fixed,
            lin: vec![50.0; n],
        }
    }
}

impl Mechanical for Chain {
    fn dim(&self) -> usize {
        self.n
    }
    fn force(&mut self, u: &[f64], load: f64, f: &mut [f64]) {
        for i in 0..self.n {
            f[i] = load * self.load[i];
        }
        for e in 0..self.n / 3 - 1 {
            for a in 0..3 {
                let (i, j) = (3 * e + a, 3 * (e + 1) + a);
                let d = u[j] - u[i];
                let t = self.k * (d + self.c * d * d * d);
                f[i] += t;
                f[j] -= t;
                self.lin[i] = self.k * (1.0 + 3.0 * self.c * d * d);
            }
        }
    }
    fn df_du(&self, v: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for e in 0..self.n / 3 - 1 {
            for a in 0..3 {
                let (i, j) = (3 * e + a, 3 * (e + 1) + a);
                let t = self.lin[i] * (v[j] - v[i]);
                out[i] += t;
                out[j] -= t;
            }
        }
    }
    fn mass(&self) -> &[f64] {
        &self.mass
    }
    fn fixed(&self) -> &[bool] {
        &self.fixed
    }
}

#[test]
fn implicit_euler_matches_dense_solve_of_eq_5_5() {
    let mut s = Chain::new(17, 0.0);
    let n = s.n;
    let mut rng = common::Rng(9);
    let mut u: Vec<f64> = (0..n)
        .map(|i| {
            if i < 3 {
                0.0
            } else {
                0.01 * (rng.next_f64() - 0.5)
            }
        })
        .collect();
    let mut v: Vec<f64> = (0..n)
        .map(|i| if i < 3 { 0.0 } else { rng.next_f64() - 0.5 })
        .collect();
    let p = EulerParams {
        dt: 0.02,
        rayleigh_mass: 0.3,
        rayleigh_stiffness: 0.05,
        cg: CgParams {
            tolerance: 1e-12,
            ..Default::default()
        },
        // Eq. 5.5 itself: one linearisation (the Newton loop is tested below).
        newton_iterations: 1,
        ..Default::default()
    };
    // Dense reference: K columns from df_du.
    let mut f = vec![0.0; n];
    s.force(&u, 1.0, &mut f);
    let free: Vec<usize> = (3..n).collect();
    let mut kd = faer::Mat::<f64>::zeros(n, n);
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        let mut col = vec![0.0; n];
        s.df_du(&e, &mut col);
        for i in 0..n {
            kd[(i, j)] = col[i];
        }
    }
    let h = p.dt;
    let m = free.len();
    // C = −(αM + βK̂) = −αM + βK ; A = M − hC − h²K ; rhs = h(f + C v + h K v)
    let a = faer::Mat::<f64>::from_fn(m, m, |r, c| {
        let (i, j) = (free[r], free[c]);
        let mij = if i == j { s.mass[i] } else { 0.0 };
        let cij = -p.rayleigh_mass * mij + p.rayleigh_stiffness * kd[(i, j)];
        mij - h * cij - h * h * kd[(i, j)]
    });
    let rb = faer::Mat::<f64>::from_fn(m, 1, |r, _| {
        let i = free[r];
        let mut cv = -p.rayleigh_mass * s.mass[i] * v[i];
        let mut kv = 0.0;
        for &j in &free {
            cv += p.rayleigh_stiffness * kd[(i, j)] * v[j];
            kv += kd[(i, j)] * v[j];
        }
        h * (f[i] + cv + h * kv)
    });
    let dv = a.partial_piv_lu().solve(&rb);
    let v_ref: Vec<f64> = (0..n)
        .map(|i| if i < 3 { 0.0 } else { v[i] + dv[(i - 3, 0)] })
        .collect();
    let r = implicit_euler_step(&mut s, &mut u, &mut v, &p).unwrap();
    let e = rel(&v, &v_ref);
    eprintln!(
        "implicit Euler: {} CG its, |v - v_ref|/|v_ref| = {e:.2e}",
        r.cg.iterations
    );
    assert!(r.cg.converged && e < 1e-9);
    assert!(u[..3].iter().all(|&x| x == 0.0));
}

/// Backward-Euler residual `G(v) = M(v − v₀) − h (f(u₀ + h v) − αMv)` relative
/// to `‖h f(u₀)‖`, on the free DOFs.
fn euler_residual(s: &mut Chain, u0: &[f64], v0: &[f64], v: &[f64], h: f64, alpha: f64) -> f64 {
    let n = s.n;
    let x: Vec<f64> = (0..n).map(|i| u0[i] + h * v[i]).collect();
    let mut f = vec![0.0; n];
    s.force(&x, 1.0, &mut f);
    let mut f0 = vec![0.0; n];
    s.force(u0, 1.0, &mut f0);
    let (mut g, mut scale) = (0.0, 0.0);
    for i in 3..n {
        let r = s.mass[i] * (v[i] - v0[i]) - h * (f[i] - alpha * s.mass[i] * v[i]);
        g += r * r;
        scale += (h * f0[i]).powi(2);
    }
    (g / scale).sqrt()
}

#[test]
fn newton_step_solves_nonlinear_backward_euler() {
    let n = 3 * 15;
    let mut rng = common::Rng(4);
    let u0: Vec<f64> = (0..n)
        .map(|i| {
            if i < 3 {
                0.0
            } else {
                0.05 * (rng.next_f64() - 0.5)
            }
        })
        .collect();
    let v0: Vec<f64> = (0..n)
        .map(|i| {
            if i < 3 {
                0.0
            } else {
                2.0 * (rng.next_f64() - 0.5)
            }
        })
        .collect();
    let p = |iters: usize| EulerParams {
        dt: 0.05,
        rayleigh_mass: 0.2,
        rayleigh_stiffness: 0.0,
        cg: CgParams {
            tolerance: 1e-12,
            ..Default::default()
        },
        newton_iterations: iters,
        newton_tolerance: 1e-11,
    };
    let mut res = Vec::new();
    for iters in [1, 20] {
        let mut s = Chain::new(15, 40.0);
        let (mut u, mut v) = (u0.clone(), v0.clone());
        let r = implicit_euler_step(&mut s, &mut u, &mut v, &p(iters)).unwrap();
        let g = euler_residual(&mut s, &u0, &v0, &v, 0.05, 0.2);
        eprintln!(
            "newton_iterations {iters}: {} solves, last relative residual {:.1e}, |G| {g:.2e}",
            r.newton_iterations, r.newton_residual
        );
        // u follows v exactly: u = u0 + h v.
        assert!((3..n).all(|i| (u[i] - u0[i] - 0.05 * v[i]).abs() < 1e-12));
        res.push((g, r.newton_iterations));
    }
    // The linearised step leaves a clear residual on this stiff cubic chain;
    // Newton removes it, in a few iterations, not the 20 allowed.
    assert!(res[0].0 > 1e-4, "linear step already exact: {res:?}");
    assert!(res[1].0 < 1e-9 && res[1].1 > 1 && res[1].1 < 20, "{res:?}");
}

#[test]
fn newton_static_solves_nonlinear_springs() {
    let mut s = Chain::new(12, 4.0);
    let n = s.n;
    let mut u = vec![0.0; n];
    let p = StaticParams {
        load_steps: 3,
        tolerance: 1e-9,
        ..Default::default()
    };
    let r = solve_static(&mut s, &mut u, &p).unwrap();
    let mut f = vec![0.0; n];
    s.force(&u, 1.0, &mut f);
    let res: f64 = f[3..].iter().map(|x| x * x).sum::<f64>().sqrt();
    eprintln!(
        "newton: {} its, {} cg its, residual {:.2e}, |f| {res:.2e}",
        r.newton_iterations, r.cg_iterations, r.residual
    );
    assert!(r.converged && r.residual <= 1e-9 && res < 1e-6);
    // Nonlinear: the cubic term matters (a linear solve would be far off).
    let mut lin = Chain::new(12, 0.0);
    let mut ul = vec![0.0; n];
    solve_static(&mut lin, &mut ul, &p).unwrap();
    assert!(rel(&u, &ul) > 0.05, "cubic term had no effect");
    // One Newton iteration per load step is not enough: the solver must iterate.
    assert!(r.newton_iterations > p.load_steps);
    // And failing to converge is an error.
    let mut s2 = Chain::new(12, 4.0);
    let mut u2 = vec![0.0; n];
    assert!(solve_static(&mut s2, &mut u2, &StaticParams { max_newton: 1, ..p }).is_err());
}
