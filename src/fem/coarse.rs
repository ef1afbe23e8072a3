//! Coarse composite elements that bend: incompatible modes per composite
//! cell, condensed statically (Wilson et al. 1973; Taylor et al. 1976).
//!
//! `Σ_v Hᵀ K_v H` with the trilinear prolongation `H` inherits the trilinear
//! hexahedron's shear locking at the coarse scale: a trilinear field cannot
//! bend without shearing, so a beam one coarse cell thick was 33 % (level 2)
//! to 61 % (level 3) too stiff. Here the prolongation of a coarse element to
//! its voxels' fine nodes is extended by modes `e_a φ(x_d)` that depend on one
//! axis `d` and vanish on the cell's two faces across it:
//! - [`CoarseElement::Bubble`]: `φ = 1 − ξ_d²` (Wilson's nine Q6 modes), the
//!   quadratic displacements of pure bending and its Poisson terms;
//! - [`CoarseElement::PlaneHats`]: the hat function of each fine
//!   lattice plane inside the cell, `9 (n − 1)` modes for `n` voxels across.
//!   They span the bubbles' interpolants (same bending figures) and also the
//!   kinks of material layered across an axis (the three-material bar).
//!
//! The stiffness over corners and modes, `Σ_v Qᵀ K_v Q`, is condensed onto the
//! 24 corner DOFs, `K = K_cc − K_cm K_mm⁺ K_mc`, so the rest of the engine
//! (corotational forces, GPU kernels, direct solves) keeps its 24×24 matrices;
//! corotation uses the condensed matrix in the element's rotated frame. The
//! modes carry no mass. Probes add the modes' displacement recovered from the
//! corners ([`recover`], CPU); surface vertices and the GPU read the trilinear
//! corner field.
//!
//! Why it keeps what the trilinear cells had:
//! - **Patch test**: each mode is shifted by the linear field of its mean
//!   gradient over the cell's voxels (Taylor's correction), so `∫ ∇φ = 0`
//!   over the material and a constant stress does no work on a mode: a
//!   homogeneous cell reproduces constant strain exactly, full or partial (on
//!   full cells the shift is zero). Without it, a mode that is linear on a
//!   partial cell's voxels was a mechanism of the corners.
//! - **Rigid motions and positivity**: `K` is a Schur complement of a positive
//!   semi-definite matrix that annihilates rigid motions of the corners (with
//!   zero modes), so it is positive semi-definite and annihilates them too;
//!   and it is softer than the trilinear cell (`K_tri − K ⪰ 0`).
//! - **Heterogeneous cells**: the voxels' own Lamé parameters enter `K_v`;
//!   a cell whose contrast exceeds [`MAX_MODE_CONTRAST`] gets no modes (they
//!   hinged a stiff phase at the cell faces): it is condensed from its fine
//!   voxels instead ([`super::condensed`]), trilinear where that cannot tie
//!   its corners.
//!
//! The default. On the contrast-1e6 thin plate of `tests/fem_plate.rs` at
//! level 3 (2 mm of material in 8 mm cells) the static Newton stalled at a
//! residual of 1.3e-2 in one load step; the direct static solve now cuts a
//! stalling load increment ([`super::direct`]).
//!
//! The condensed matrix is not additive over voxels: a cell that loses voxels
//! must be condensed afresh ([`element_matrices`]), not updated by subtraction.

use super::hex;
use super::model::Material;
use crate::voxel::VoxelGrid;

/// How coarse elements (levels ≥ 1) are condensed from their voxels.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum CoarseElement {
    /// Trilinear prolongation only (Nesme et al. 2009); locks in bending.
    Trilinear,
    /// Plus nine condensed bubbles `e_a (1 − ξ_b²)` (Wilson's Q6 modes).
    Bubble,
    /// Plus, per axis, the `n − 1` hat functions of the fine lattice planes
    /// inside the cell (`n` voxels across), for each displacement component;
    /// they span the bubbles' interpolants and also the kinks of layered
    /// material (`9 (n − 1)` condensed modes). The default.
    #[default]
    PlaneHats,
}

/// The incompatible modes along one axis: values at the lattice planes `0..=n`
/// of the cell, zero at both ends.
fn axis_modes(kind: CoarseElement, n: usize) -> Vec<Vec<f64>> {
    match kind {
        CoarseElement::Trilinear => Vec::new(),
        CoarseElement::Bubble => vec![(0..=n)
            .map(|j| {
                let t = j as f64 / n as f64;
                4.0 * t * (1.0 - t)
            })
            .collect()],
        CoarseElement::PlaneHats => (1..n)
            .map(|j| (0..=n).map(|i| if i == j { 1.0 } else { 0.0 }).collect())
            .collect(),
    }
}

/// Columns of a voxel's local prolongation: 8 trilinear, and at most two
/// modes per axis are non-zero on one voxel.
const LOCAL: usize = 14;

/// Where an element lies: its voxels, cell, level and the lattice anchor.
pub(crate) struct Cell<'a> {
    pub voxels: &'a [u32],
    pub cell: [usize; 3],
    pub level: u32,
    pub anchor: [usize; 3],
    /// Fine lattice nodes a clamp holds ([`super::model::pinned_nodes`]):
    /// mixed cells keep them on the corner field ([`super::condensed`]).
    pub pinned: &'a std::collections::HashSet<[usize; 3]>,
    /// Forces at fine nodes of the element (local lattice `0..=2^level`, the
    /// element's rotated frame), which the recovery's back-substitution
    /// takes as the condensed DOFs' loads ([`recover`]); empty for matrices.
    pub loads: &'a [([usize; 3], [f64; 3])],
}

impl<'a> Cell<'a> {
    /// Element `el` of `top` with the clamp's nodes `pinned`, no loads.
    pub fn of(
        el: &'a super::topology::TopoElement,
        top: &super::topology::Topology,
        pinned: &'a std::collections::HashSet<[usize; 3]>,
    ) -> Self {
        Cell {
            voxels: &el.voxels,
            cell: el.cell,
            level: top.level,
            anchor: top.anchor,
            pinned,
            loads: &[],
        }
    }
}

/// The element's stiffness over corners and modes, before condensation.
struct System {
    /// `w`×`w`, row-major: corner DOFs 0-23, then mode DOFs `24 + 3 s + a`.
    big: Vec<f64>,
    w: usize,
    modes: Vec<Vec<f64>>,
    /// Taylor's correction per scalar mode `s = d m1 + r`.
    g: Vec<f64>,
}

/// Stiffness (24×24, added into `kout`) and lumped corner masses (added into
/// `mout`) of the level-`at.level` element at `at.cell` holding `at.voxels`.
pub(crate) fn element_matrices(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    kind: CoarseElement,
    kout: &mut [f64],
    mout: &mut [f64; 8],
) {
    if let Some(policy) = mixed_policy(mat, at, kind) {
        let sys = system(mat, grid, at, CoarseElement::Trilinear, Some(mout));
        if super::condensed::element(mat, grid, at, policy, kout) {
            return;
        }
        let mut big = sys.big;
        condense_modes(&mut big, sys.w, kout);
        return;
    }
    let key = super::element_memo::key(mat, grid, at, kind);
    let m = super::element_memo::matrices(key, || condensed(mat, grid, at, kind));
    kout.iter_mut().zip(&m.0).for_each(|(o, x)| *o += x);
    mout.iter_mut().zip(&m.1).for_each(|(o, x)| *o += x);
}

/// The incompatible-mode element's stiffness and lumped masses, condensed
/// from its voxels (what [`element_matrices`] memoises).
pub(crate) fn condensed(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    kind: CoarseElement,
) -> (Vec<f64>, [f64; 8]) {
    let (mut k, mut m) = (vec![0.0; 576], [0.0; 8]);
    let mut sys = system(mat, grid, at, kind, Some(&mut m));
    condense_modes(&mut sys.big, sys.w, &mut k);
    (k, m)
}

/// The policy of the fine space where the cell is condensed from its fine
/// voxels ([`super::condensed`]): cells over [`MAX_MODE_CONTRAST`] with
/// incompatible modes requested. `Shared` measured best on the steak
/// (docs/bench/hexfem_coarse.md).
fn mixed_policy(
    mat: &Material,
    at: &Cell,
    kind: CoarseElement,
) -> Option<super::condensed::Policy> {
    if kind == CoarseElement::Trilinear || cell_contrast(mat, at.voxels) <= MAX_MODE_CONTRAST {
        return None;
    }
    Some(super::condensed::Policy::Shared)
}

/// The fine displacement at `p` (a point of voxel `v`, in the element's
/// frame, relative to the trilinear corner field) that the condensed modes
/// add for the corner vector `wc` (24, the element's rotated frame): the
/// static condensation's back-substitution `α = −K_mm⁺ K_mc wc`, evaluated
/// through the modes (Taylor-shifted) at `p`. The trilinear corner field
/// cannot show a kink inside a coarse cell (at a material interface,
/// interpolating even the exact corner values was 9 % off).
pub(crate) fn recover(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    kind: CoarseElement,
    wc: &[f64; 24],
    v: usize,
    p: [f64; 3],
) -> [f64; 3] {
    if let Some(policy) = mixed_policy(mat, at, kind) {
        return super::condensed::recover(mat, grid, at, policy, wc, v, p).unwrap_or([0.0; 3]);
    }
    let sys = system(mat, grid, at, kind, None);
    let (w, nm) = (sys.w, sys.w - 24);
    if nm == 0 {
        return [0.0; 3];
    }
    let n = 1usize << at.level;
    let m1 = sys.modes.len();
    // K_mm α = −K_mc wc (the modes carry no load, see `node_map`).
    let mut b: Vec<f64> = (0..nm)
        .map(|i| {
            -(0..24)
                .map(|c| sys.big[(24 + i) * w + c] * wc[c])
                .sum::<f64>()
        })
        .collect();
    mode_solve(&sys, std::slice::from_mut(&mut b));
    let alpha = b;
    // ψ_s(p) = φ_s(p) − g_s p_d, φ linear along axis d inside voxel v.
    let o = super::topology::cell_offset(grid, v, at.cell, at.level, at.anchor);
    let h = grid.spacing;
    let c0 = grid.coords(v);
    let t = [0, 1, 2].map(|d| ((p[d] - grid.origin[d]) / h - c0[d] as f64).clamp(0.0, 1.0));
    let mut out = [0.0; 3];
    for d in 0..3 {
        let pd = (o[d] as f64 + t[d]) / n as f64;
        for (r, f) in sys.modes.iter().enumerate() {
            let s = d * m1 + r;
            let phi = f[o[d]] * (1.0 - t[d]) + f[o[d] + 1] * t[d];
            let psi = phi - sys.g[s] * pd;
            for (k, x) in out.iter_mut().enumerate() {
                *x += psi * alpha[3 * s + k];
            }
        }
    }
    out
}

/// `K_mm⁺ b` for each right-hand side `b` (in place), by Gauss-Jordan,
/// dropping pivots as [`condense_modes`] does.
fn mode_solve(sys: &System, rhs: &mut [Vec<f64>]) {
    let (w, nm) = (sys.w, sys.w - 24);
    let mut a: Vec<f64> = (0..nm * nm)
        .map(|i| sys.big[(24 + i / nm) * w + 24 + i % nm])
        .collect();
    let diag: Vec<f64> = (0..nm).map(|i| a[i * nm + i]).collect();
    // A mode the Taylor shift makes constant on every voxel of the element
    // (e.g. the hat of a cell's last plane when the element is one layer
    // thick there) has no energy: its pivot is round-off, and so is its
    // right-hand side, so their ratio is noise of the size of `wc`. Such
    // pivots are dropped against the element's largest diagonal, not only
    // against their own (which a zero-energy mode passes). The condensation
    // keeps them: there their round-off enters only as a product of two
    // round-offs over one.
    let scale = (0..w).map(|i| sys.big[i * w + i]).fold(0.0, f64::max);
    let mut used = vec![false; nm];
    for i in 0..nm {
        let piv = a[i * nm + i];
        if !(piv > 1e-12 * diag[i] && piv > 1e-12 * scale) {
            continue;
        }
        used[i] = true;
        for r in 0..nm {
            if r == i {
                continue;
            }
            let f = a[r * nm + i] / piv;
            if f == 0.0 {
                continue;
            }
            for c in 0..nm {
                a[r * nm + c] -= f * a[i * nm + c];
            }
            for b in rhs.iter_mut() {
                b[r] -= f * b[i];
            }
        }
    }
    for b in rhs.iter_mut() {
        for i in 0..nm {
            b[i] = if used[i] { b[i] / a[i * nm + i] } else { 0.0 };
        }
    }
}

/// The displacement of the element's fine nodes `nodes` (local lattice) as
/// linear maps of its corner vector (3×24, row = component). A force `f`
/// there does the work of the corner forces `Pᵀ f`. On a mixed cell
/// ([`super::condensed`]) the free fine nodes are real DOFs and `P` is the
/// static condensation's back-substitution (its consistent load). The plane
/// hats are incompatible modes, loaded through the corner field only
/// (Taylor et al.): a load on them breaks the patch test (tried: the
/// three-material bar's level 1 went from 1e-11 to 5e-4, the plate's level 3
/// from 5 % to 61 %).
pub(crate) fn node_map(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    kind: CoarseElement,
    nodes: &[[usize; 3]],
) -> Vec<[[f64; 24]; 3]> {
    let n = 1usize << at.level;
    let mut out: Vec<[[f64; 24]; 3]> = nodes
        .iter()
        .map(|o| {
            let wt = hex::weights(o.map(|x| x as f64 / n as f64));
            let mut p = [[0.0; 24]; 3];
            for k in 0..8 {
                for a in 0..3 {
                    p[a][3 * k + a] = wt[k];
                }
            }
            p
        })
        .collect();
    if let Some(policy) = mixed_policy(mat, at, kind) {
        super::condensed::node_map(mat, grid, at, policy, nodes, &mut out);
        return out;
    }
    out
}

/// Shear-modulus contrast (largest over smallest) above which a cell gets no
/// incompatible modes. The modes are incompatible: they are not
/// continuous across cell faces. Where a stiff phase lies inside a cell
/// without spanning it between its corner planes (the steak's bone cross bar,
/// two voxels of a four-voxel cell, touching only its top node plane), the
/// modes let the stiff voxels follow their own field, and the stiff phase is
/// joined from cell to cell only through the node plane it touches: a hinge
/// line at every cell face, resisted by the soft phase alone. The steak's
/// cross bar (1.5e10 Pa in 2e4 Pa flesh) sagged 13 mm at level 2 where level
/// 0 gives 0.002 mm, and the flesh hanging from it 6x too far. Above this
/// contrast a cell is condensed from its fine voxels ([`super::condensed`],
/// conforming on shared faces); below it (the three-material bar, 10) the
/// modes capture the kinks of layered material.
pub(crate) const MAX_MODE_CONTRAST: f64 = 100.0;

/// Largest over smallest shear modulus of a cell's voxels (1 when homogeneous).
pub(crate) fn cell_contrast(mat: &Material, voxels: &[u32]) -> f64 {
    let (lo, hi) = voxels
        .iter()
        .map(|&v| mat.mu[v as usize])
        .filter(|&m| m > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), m| (a.min(m), b.max(m)));
    if lo.is_finite() && hi > 0.0 {
        hi / lo
    } else {
        1.0
    }
}

fn system(
    mat: &Material,
    grid: &VoxelGrid,
    at: &Cell,
    kind: CoarseElement,
    mut mout: Option<&mut [f64; 8]>,
) -> System {
    let (voxels, cell, level, anchor) = (at.voxels, at.cell, at.level, at.anchor);
    let n = 1usize << level;
    let kind = if cell_contrast(mat, voxels) > MAX_MODE_CONTRAST {
        CoarseElement::Trilinear
    } else {
        kind
    };
    let modes = axis_modes(kind, n);
    let m1 = modes.len();
    // Scalar mode `s = d m1 + r` (axis d, mode r), its DOFs `24 + 3 s + a`.
    let w = 24 + 9 * m1;
    let offset = |v: usize| super::topology::cell_offset(grid, v, cell, level, anchor);
    // Taylor's correction: the mean of each mode's gradient over the voxels.
    let mut g = vec![0.0; 3 * m1];
    for &v in voxels {
        let o = offset(v as usize);
        for d in 0..3 {
            for (r, f) in modes.iter().enumerate() {
                g[d * m1 + r] += n as f64 * (f[o[d] + 1] - f[o[d]]) / voxels.len() as f64;
            }
        }
    }
    let mut big = vec![0.0; w * w];
    let mut kv = vec![0.0; 576];
    let lw = 3 * LOCAL;
    for &v in voxels {
        let v = v as usize;
        let o = offset(v);
        // Local prolongation: trilinear columns, then the modes non-zero here.
        let mut q = [[0.0; LOCAL]; 8];
        let mut node = [0usize; LOCAL];
        for k in 0..8 {
            let c = hex::corner(k);
            let p = [0, 1, 2].map(|a| (o[a] as f64 + c[a]) / n as f64);
            q[k][..8].copy_from_slice(&hex::weights(p));
            node[k] = k;
        }
        let mut cols = 8;
        for d in 0..3 {
            for (r, f) in modes.iter().enumerate() {
                if f[o[d]] == 0.0 && f[o[d] + 1] == 0.0 {
                    continue;
                }
                for k in 0..8 {
                    q[k][cols] = f[o[d] + ((k >> d) & 1)];
                }
                node[cols] = 8 + d * m1 + r;
                cols += 1;
            }
        }
        // Row-sum lumping of Hᵀ diag(m) H is Hᵀ m (trilinear part only).
        let mv = mat.voxel_mass(v) / 8.0;
        if let Some(mout) = mout.as_deref_mut() {
            for row in &q {
                for kk in 0..8 {
                    mout[kk] += row[kk] * mv;
                }
            }
        }
        let lame_h = [mat.lambda[v], mat.mu[v], mat.h];
        let kl = super::prolong::projected(kind, n, o, lame_h, || {
            kv.iter_mut().for_each(|x| *x = 0.0);
            mat.voxel_stiffness(v, &mut kv);
            let mut kl = vec![0.0; lw * lw];
            hex::project_add(&q, &kv, &mut kl);
            kl
        });
        // Columns in runs of consecutive nodes (the trilinear eight, then
        // at most two adjacent modes per axis), added as slices.
        let mut runs: Vec<(usize, usize, usize)> = Vec::with_capacity(4);
        for cj in 0..cols {
            match runs.last_mut() {
                Some((s, d, len)) if node[cj] == *d / 3 + *len / 3 && cj == *s / 3 + *len / 3 => {
                    *len += 3
                }
                _ => runs.push((3 * cj, 3 * node[cj], 3)),
            }
        }
        for ci in 0..cols {
            for a in 0..3 {
                let (src, dst) = ((3 * ci + a) * lw, (3 * node[ci] + a) * w);
                for &(s, d, len) in &runs {
                    let out = &mut big[dst + d..dst + d + len];
                    out.iter_mut()
                        .zip(&kl[src + s..src + s + len])
                        .for_each(|(o, x)| *o += x);
                }
            }
        }
    }
    // ψ_s = φ_s − g_s p_d, where p_d = Σ_K corner_K[d] N_K: K ← Tᵀ K T.
    let lin = |s: usize, a: usize, at: &dyn Fn(usize) -> f64| -> f64 {
        let d = s / m1;
        g[s] * (0..8)
            .map(|k| hex::corner(k)[d] * at(3 * k + a))
            .sum::<f64>()
    };
    for r in 0..w {
        for s in 0..3 * m1 {
            for a in 0..3 {
                big[r * w + 24 + 3 * s + a] -= lin(s, a, &|c| big[r * w + c]);
            }
        }
    }
    for s in 0..3 * m1 {
        for a in 0..3 {
            for c in 0..w {
                big[(24 + 3 * s + a) * w + c] -= lin(s, a, &|r| big[r * w + c]);
            }
        }
    }
    System { big, w, modes, g }
}

/// `kout += K_cc − K_cb K_bb⁺ K_bc` of the `w`×`w` `k` (corner DOFs 0-23, mode
/// DOFs after), by eliminating the modes one by one. A pivot that falls below
/// 1e-12 of the largest diagonal is a bubble combination without energy on
/// these voxels (e.g. a rotation of a single voxel); its row and column vanish
/// with it, so it is dropped (the pseudo-inverse).
fn condense_modes(k: &mut [f64], w: usize, kout: &mut [f64]) {
    let diag: Vec<f64> = (0..w).map(|i| k[i * w + i]).collect();
    // Against the element's largest diagonal, not the mode's own: a mode
    // without energy on these voxels has a diagonal of round-off (5.7e-14
    // against 5.4e3 on a level-1 block), which passed a test relative to
    // itself and was condensed through a noise pivot. The result then hung on
    // the rounding: summing a voxel's λ and μ parts separately moved the
    // block's compression by 35 % (`fem_topology::stiff_inclusions…`).
    let dmax = diag.iter().cloned().fold(0.0, f64::max);
    for i in 24..w {
        let piv = k[i * w + i];
        if !(piv > 1e-12 * dmax) {
            continue;
        }
        let col: Vec<f64> = (0..w).map(|r| k[r * w + i] / piv).collect();
        for r in 0..w {
            if r == i || col[r] == 0.0 {
                continue;
            }
            for c in 0..w {
                k[r * w + c] -= col[r] * k[i * w + c];
            }
        }
        for r in 0..w {
            k[r * w + i] = 0.0;
            k[i * w + r] = 0.0;
        }
    }
    for r in 0..24 {
        for c in 0..24 {
            kout[r * 24 + c] += 0.5 * (k[r * w + c] + k[c * w + r]);
        }
    }
}
