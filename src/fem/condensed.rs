//! Coarse cells condensed from their fine voxels, for cells whose stiffness
//! contrast exceeds [`super::coarse::MAX_MODE_CONTRAST`] (issue 14: "a
//! coarse stiffness from condensing the fine cells inside each coarse cell").
//!
//! The element's fine field is the fine trilinear voxels' own: every fine
//! node of its voxels is a DOF, except those that must follow the corners'
//! trilinear field so that the element stays conforming: the cell's corners,
//! the nodes on the cell's boundary that a voxel of another element also
//! touches (where the neighbour reads the same trilinear face), and the
//! nodes a clamp holds ([`Policy::Shared`]). `Σ K_v` of the cell's voxels on
//! that space is condensed statically onto the 24 corner DOFs, so the
//! element keeps the 24×24 layout (corotational forces, GPU kernels, direct
//! solve unchanged).
//!
//! Why: the plane hats are not continuous across cell faces, and a stiff
//! phase that does not span a cell hinged at every cell face (the steak's
//! bone cross bar); the trilinear prolongation instead makes every cell that
//! holds a rigid layer rigid as a whole (the rigid-middle plate's level 3).
//! Here the space holds the trilinear one (softer than the trilinear cell)
//! and is conforming, so its energy is never below the fine model's on the
//! same corner motion and nothing hinges. Probes recover the condensed fine
//! field by the same back-substitution ([`recover`]).

use super::coarse::Cell;
use super::hex;
use super::model::Material;
use crate::voxel::VoxelGrid;

/// Which boundary nodes of a mixed cell follow the corner field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Policy {
    /// Every node on the cell's faces and edges.
    AllFaces,
    /// Only those shared with another element or held by a clamp (the cell's
    /// exterior faces are free); [`Policy::AllFaces`] where that leaves the
    /// corners under-determined.
    Shared,
}

/// The element's fine space: per local lattice node `(n+1)³` of the cell, its
/// free-node index, or `u32::MAX` (follows the corners, or no node here).
struct Space {
    n: usize,
    free: Vec<u32>,
    nf: usize,
}

impl Space {
    /// DOFs of the condensed block.
    fn m(&self) -> usize {
        3 * self.nf
    }
    /// Local node `o`'s field, component-wise: `(in corner block, base DOF, weight)`.
    fn terms(&self, o: [usize; 3]) -> Vec<(bool, usize, f64)> {
        let n = self.n;
        let i = local_index(o, n);
        if self.free[i] != u32::MAX {
            return vec![(false, 3 * self.free[i] as usize, 1.0)];
        }
        let w = hex::weights(o.map(|x| x as f64 / n as f64));
        (0..8)
            .filter(|&k| w[k] != 0.0)
            .map(|k| (true, 3 * k, w[k]))
            .collect()
    }
}

fn local_index(o: [usize; 3], n: usize) -> usize {
    o[0] + (n + 1) * (o[1] + (n + 1) * o[2])
}

/// Rank of the trilinear weights at `pts` (local coordinates in `[0, n]`) is 8.
fn corners_determined(pts: &[[usize; 3]], n: usize) -> bool {
    let mut g = [[0.0f64; 8]; 8];
    for o in pts {
        let w = hex::weights(o.map(|x| x as f64 / n as f64));
        for i in 0..8 {
            for j in 0..8 {
                g[i][j] += w[i] * w[j];
            }
        }
    }
    let scale = (0..8).map(|i| g[i][i]).fold(0.0, f64::max);
    for k in 0..8 {
        let p = g[k][k];
        if !(p > 1e-10 * scale) {
            return false;
        }
        for r in k + 1..8 {
            let f = g[r][k] / p;
            for c in k..8 {
                g[r][c] -= f * g[k][c];
            }
        }
    }
    true
}

fn space(grid: &VoxelGrid, at: &Cell, policy: Policy) -> Option<Space> {
    let n = 1usize << at.level;
    let n1 = n + 1;
    let mut used = vec![false; n1 * n1 * n1];
    let base = [0, 1, 2].map(|a| (at.cell[a] << at.level) as i64 - at.anchor[a] as i64);
    for &v in at.voxels {
        let o = super::topology::cell_offset(grid, v as usize, at.cell, at.level, at.anchor);
        for k in 0..8 {
            let c = hex::corner(k);
            used[local_index([0, 1, 2].map(|a| o[a] + c[a] as usize), n)] = true;
        }
    }
    let in_cell = |g: [i64; 3]| (0..3).all(|a| g[a] >= base[a] && g[a] < base[a] + n as i64);
    // A voxel of another cell touches the fine node at global lattice `g`.
    let shared = |g: [usize; 3]| {
        (0..8).any(|k| {
            let c = hex::corner(k);
            let q = [0, 1, 2].map(|a| g[a] as i64 - c[a] as i64);
            if (0..3).any(|a| q[a] < 0 || q[a] >= grid.dims[a] as i64) || in_cell(q) {
                return false;
            }
            grid.is_material(grid.index(q[0] as usize, q[1] as usize, q[2] as usize))
        })
    };
    for pass in [policy, Policy::AllFaces] {
        let mut free = vec![u32::MAX; n1 * n1 * n1];
        let mut tied = Vec::new();
        let mut nf = 0;
        for o2 in 0..n1 {
            for o1 in 0..n1 {
                for o0 in 0..n1 {
                    let o = [o0, o1, o2];
                    let i = local_index(o, n);
                    if !used[i] {
                        continue;
                    }
                    let on = |a: usize| o[a] == 0 || o[a] == n;
                    let boundary = on(0) || on(1) || on(2);
                    let g = [0, 1, 2].map(|a| (base[a] + o[a] as i64) as usize);
                    let corner = on(0) && on(1) && on(2);
                    let keep = boundary
                        && (corner
                            || pass == Policy::AllFaces
                            || shared(g)
                            || at.pinned.contains(&g));
                    if keep {
                        tied.push(o);
                    } else {
                        free[i] = nf as u32;
                        nf += 1;
                    }
                }
            }
        }
        if corners_determined(&tied, n) {
            return Some(Space { n, free, nf });
        }
    }
    None
}

/// The element's stiffness on (corners, free nodes), the free block banded.
struct System {
    kcc: Vec<f64>,
    /// `m`×24, `m = 3 nf`.
    kfc: Vec<f64>,
    /// `m`×`m`, row-major (lower triangle after [`factor`]).
    kff: Vec<f64>,
    m: usize,
    /// Half-bandwidth of rows `0..mb`; rows `mb..m` would be a dense border
    /// (none here: `mb = m`).
    band: usize,
    mb: usize,
}

fn assemble(mat: &Material, grid: &VoxelGrid, at: &Cell, sp: &Space) -> System {
    let m = sp.m();
    let mut s = System {
        kcc: vec![0.0; 576],
        kfc: vec![0.0; m * 24],
        kff: vec![0.0; m * m],
        m,
        band: 0,
        mb: 3 * sp.nf,
    };
    let mut kv = vec![0.0; 576];
    for &v in at.voxels {
        let v = v as usize;
        let o = super::topology::cell_offset(grid, v, at.cell, at.level, at.anchor);
        let nodes: Vec<Vec<(bool, usize, f64)>> = (0..8)
            .map(|k| {
                let c = hex::corner(k);
                sp.terms([0, 1, 2].map(|a| o[a] + c[a] as usize))
            })
            .collect();
        kv.iter_mut().for_each(|x| *x = 0.0);
        mat.voxel_stiffness(v, &mut kv);
        for (i, ti) in nodes.iter().enumerate() {
            for (j, tj) in nodes.iter().enumerate() {
                for a in 0..3 {
                    for b in 0..3 {
                        let x = kv[(3 * i + a) * 24 + 3 * j + b];
                        if x == 0.0 {
                            continue;
                        }
                        for &(ci, bi, wi) in ti {
                            for &(cj, bj, wj) in tj {
                                let (r, c, y) = (bi + a, bj + b, wi * wj * x);
                                match (ci, cj) {
                                    (true, true) => s.kcc[r * 24 + c] += y,
                                    (false, true) => s.kfc[r * 24 + c] += y,
                                    (true, false) => {}
                                    (false, false) => {
                                        s.kff[r * m + c] += y;
                                        if r < s.mb && c < s.mb {
                                            s.band = s.band.max(r.abs_diff(c));
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    s
}

/// In-place banded Cholesky of `kff` (lower triangle). A pivot below 1e-12 of
/// its diagonal is a free-node combination without energy (a voxel joined to
/// the rest by an edge only): for a positive semi-definite matrix its
/// coupling vanishes with it, so it is dropped (the pseudo-inverse). Returns
/// the dropped pivots.
fn factor(s: &mut System) -> Vec<bool> {
    let (m, b, mb) = (s.m, s.band, s.mb);
    let a = &mut s.kff;
    let diag: Vec<f64> = (0..m).map(|i| a[i * m + i]).collect();
    let mut dropped = vec![false; m];
    let mut rows = Vec::with_capacity(m);
    for k in 0..m {
        rows.clear();
        if k < mb {
            rows.extend(k..(k + b + 1).min(mb));
            rows.extend(mb..m);
        } else {
            rows.extend(k..m);
        }
        let p = a[k * m + k];
        if !(p > 1e-12 * diag[k]) {
            dropped[k] = true;
            for &r in &rows {
                a[r * m + k] = 0.0;
            }
            continue;
        }
        let l = p.sqrt();
        for &r in &rows {
            a[r * m + k] /= l;
        }
        for (ri, &r) in rows.iter().enumerate().skip(1) {
            let lr = a[r * m + k];
            if lr == 0.0 {
                continue;
            }
            for &c in &rows[1..=ri] {
                a[r * m + c] -= lr * a[c * m + k];
            }
        }
    }
    dropped
}

/// `x = K_ff⁺ y` with the factor of [`factor`].
fn solve(s: &System, dropped: &[bool], x: &mut [f64]) {
    let (m, b, mb, a) = (s.m, s.band, s.mb, &s.kff);
    // Row k of L has entries at columns in the band (k < mb) or everywhere (k ≥ mb).
    let lo = |k: usize| if k < mb { k.saturating_sub(b) } else { 0 };
    for k in 0..m {
        if dropped[k] {
            x[k] = 0.0;
            continue;
        }
        let t: f64 = (lo(k)..k).map(|j| a[k * m + j] * x[j]).sum();
        x[k] = (x[k] - t) / a[k * m + k];
    }
    for k in (0..m).rev() {
        if dropped[k] {
            x[k] = 0.0;
            continue;
        }
        let t: f64 = if k < mb {
            (k + 1..(k + b + 1).min(mb))
                .chain(mb..m)
                .map(|j| a[j * m + k] * x[j])
                .sum()
        } else {
            (k + 1..m).map(|j| a[j * m + k] * x[j]).sum()
        };
        x[k] = (x[k] - t) / a[k * m + k];
    }
}

/// Adds the condensed 24×24 stiffness of the mixed cell `at` into `kout`;
/// `false` (nothing added) where the tied nodes cannot determine the corners
/// (the caller keeps the trilinear cell).
pub(crate) fn element(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    policy: Policy,
    kout: &mut [f64],
) -> bool {
    let Some(sp) = space(grid, at, policy) else {
        return false;
    };
    let mut s = assemble(mat, grid, at, &sp);
    let dropped = factor(&mut s);
    let m = s.m;
    let mut x = vec![0.0; m];
    for c in 0..24 {
        for r in 0..m {
            x[r] = s.kfc[r * 24 + c];
        }
        solve(&s, &dropped, &mut x);
        // K_cc − K_cf K_ff⁺ K_fc, column c.
        for r in 0..24 {
            let t: f64 = (0..m).map(|i| s.kfc[i * 24 + r] * x[i]).sum();
            s.kcc[r * 24 + c] -= t;
        }
    }
    for r in 0..24 {
        for c in 0..24 {
            kout[r * 24 + c] += 0.5 * (s.kcc[r * 24 + c] + s.kcc[c * 24 + r]);
        }
    }
    true
}

/// The fine displacement at `p` (a point of voxel `v`) relative to the
/// corners' trilinear field, for the corner vector `wc` (24, the element's
/// rotated frame): the free nodes' `−K_ff⁺ K_fc wc` less the corner field
/// there, interpolated in the voxel. `None` where [`element`] kept the
/// trilinear cell.
pub(crate) fn recover(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    policy: Policy,
    wc: &[f64; 24],
    v: usize,
    p: [f64; 3],
) -> Option<[f64; 3]> {
    let sp = space(grid, at, policy)?;
    let mut s = assemble(mat, grid, at, &sp);
    let dropped = factor(&mut s);
    let m = s.m;
    let mut x: Vec<f64> = (0..m)
        .map(|r| -(0..24).map(|c| s.kfc[r * 24 + c] * wc[c]).sum::<f64>())
        .collect();
    for (o, f) in at.loads {
        let i = sp.free[local_index(*o, sp.n)];
        if i != u32::MAX {
            for a in 0..3 {
                x[3 * i as usize + a] += f[a];
            }
        }
    }
    solve(&s, &dropped, &mut x);
    let o = super::topology::cell_offset(grid, v, at.cell, at.level, at.anchor);
    let h = grid.spacing;
    let c0 = grid.coords(v);
    let t = [0, 1, 2].map(|d| ((p[d] - grid.origin[d]) / h - c0[d] as f64).clamp(0.0, 1.0));
    let wv = hex::weights(t);
    let mut out = [0.0; 3];
    for k in 0..8 {
        let c = hex::corner(k);
        let q = [0, 1, 2].map(|a| o[a] + c[a] as usize);
        let wq = hex::weights(q.map(|z| z as f64 / sp.n as f64));
        for a in 0..3 {
            let tri: f64 = (0..8).map(|kk| wq[kk] * wc[3 * kk + a]).sum();
            let u: f64 = sp
                .terms(q)
                .iter()
                .map(|&(ci, base, w)| w * if ci { wc[base + a] } else { x[base + a] })
                .sum();
            out[a] += wv[k] * (u - tri);
        }
    }
    Some(out)
}

/// [`super::coarse::node_map`] of a mixed cell: `−K_ff⁺ K_fc` on a free
/// node; `out` (the corner field) is kept on tied nodes, and everywhere
/// where [`element`] kept the trilinear cell.
pub(crate) fn node_map(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    policy: Policy,
    nodes: &[[usize; 3]],
    out: &mut [[[f64; 24]; 3]],
) {
    let Some(sp) = space(grid, at, policy) else {
        return;
    };
    let free: Vec<u32> = nodes
        .iter()
        .map(|o| sp.free[local_index(*o, sp.n)])
        .collect();
    if free.iter().all(|&f| f == u32::MAX) {
        return;
    }
    let mut s = assemble(mat, grid, at, &sp);
    let dropped = factor(&mut s);
    let mut x = vec![0.0; s.m];
    for c in 0..24 {
        for r in 0..s.m {
            x[r] = -s.kfc[r * 24 + c];
        }
        solve(&s, &dropped, &mut x);
        for (&f, p) in free.iter().zip(out.iter_mut()) {
            if f != u32::MAX {
                for a in 0..3 {
                    p[a][c] = x[3 * f as usize + a];
                }
            }
        }
    }
}
