//! Fast marching (heap-based, f64) for the eikonal equation `|∇d| = c` on the
//! 6-neighbour stencil, first or second order upwind, on fixed label supports.
//!
//! ## What a (voxel, frame) slot holds
//! Multi-frame fast marching with k slots per voxel is ill-defined if the
//! frames compete for the slots while they propagate: a label evicted from a
//! voxel stops feeding its neighbours, so the result depends on the order of
//! the updates (heap order on the CPU, Jacobi passes on the GPU). Here the
//! competition is settled first, by a well-defined field, and the eikonal
//! values are then solved per label without any competition:
//! 1. **Support**: the labels of voxel `u` are fixed, `L(u)` (at most `k_s`
//!    labels). For the frame field, `L(u)` = the `k_s = support_slots(k)`
//!    nearest frames in the exact 26-neighbour graph metric (k-nearest
//!    Dijkstra, GPU: relaxation; exact, see [`super::dijkstra`]), one more than
//!    the slots kept so the eikonal order may differ from the graph order at the
//!    k-th slot. For the isosurface levels of the Voronoi kernels, `L(u)` = the
//!    labels of the frame field at `u`.
//! 2. **Per-label eikonal**: label `l` lives on `S_l = {u : l ∈ L(u)}`; its value
//!    is the discrete eikonal solution on `S_l` (neighbours outside `S_l` or
//!    empty are unknown) with the sources of `l` frozen. Labels never interact,
//!    so this is `F` independent single-source problems restricted to supports.
//!    The value is the fixed point `T = U(T)` of the local update [`update`]
//!    (replace, not min), which is causal (a value only depends on strictly
//!    smaller ones), hence unique: this heap (each accepted voxel re-updates its
//!    axis neighbours at distance 1 and 2, so a second-order stencil that
//!    completes later is seen) and the GPU's Jacobi passes compute the same
//!    numbers, up to f32 vs f64 rounding.
//! 3. **Output**: the slots sorted by (value, label), unreached labels dropped,
//!    the first `k` kept.
//!
//! ## The local update
//! Each axis term is `w_a² (T − b_a)²` with `Σ = h²`: `b_a` the neighbour's
//! value (second order, Sethian: `(4a₁ − a₂)/3` and `α = 1.5` where the next voxel
//! on that side is known, monotone (`a₂ < a₁`, ramped in continuously, see
//! [`RAMP`]) and the compliance is smooth along the stencil, [`smooth3`]),
//! `w_a = α / c̄_a` with `c̄_a` the mean compliance of
//! the voxel and that neighbour: the trapezoid rule along each edge, exact in
//! 1-D and equal to the usual `c_u` scheme in homogeneous material. T is the
//! smallest solution over the choice of side per axis. First order this is
//! monotone (T non-decreasing in every neighbour value) and causal, so the
//! Jacobi iteration converges to the heap's result; with one slowness per
//! voxel-neighbour pair instead of a value-dependent choice there is no f32/f64
//! tie flip of the slowness.

use super::dijkstra::{dijkstra_cpu, Entry};
use super::graph::Lattice;
use super::relax::MAX_K;
use super::{DistanceField, Source, NONE};
use crate::voxel::VoxelGrid;
use std::collections::BinaryHeap;

/// Support slots for `k` kept slots: one spare label, at most [`MAX_K`].
pub fn support_slots(k: usize) -> usize {
    (k + 1).min(MAX_K)
}

/// Solves `Σ α_a² (T − b_a)² = rhs²` with the smallest upwind terms that stay
/// below T (terms: (b, α)); `T = b₀ + rhs/α₀` with a single term.
pub fn solve_local(terms: &mut [(f64, f64)], rhs: f64) -> f64 {
    terms.sort_by(|x, y| x.0.total_cmp(&y.0));
    solve_sorted(terms, rhs).0
}

/// Sorted terms -> (T, number of active terms). The discriminant is
/// `Σw² rhs² − Σ_{i<j} wᵢ²wⱼ²(bᵢ − bⱼ)²` (Lagrange's identity) rather than
/// `b² − ac`: with stiff and soft neighbours the weights differ by up to 1e6 and
/// the textbook form cancels catastrophically in f32 (the GPU's precision).
fn solve_sorted(terms: &[(f64, f64)], rhs: f64) -> (f64, usize) {
    // Solve for τ = T − b₀ (shifted terms) to avoid cancellation when T ≫ rhs.
    let b0 = terms[0].0;
    if !b0.is_finite() {
        return (f64::INFINITY, 0);
    }
    let mut t = f64::INFINITY;
    let mut m = 0;
    let (mut a, mut b, mut s) = (0.0, 0.0, 0.0);
    for (q, &(bm, am)) in terms.iter().enumerate() {
        let bm = bm - b0;
        if !bm.is_finite() || bm >= t {
            break;
        }
        let w = am * am;
        let pair: f64 = terms[..q]
            .iter()
            .map(|&(br, ar)| {
                let d = bm - (br - b0);
                ar * ar * d * d
            })
            .sum();
        let (a2, b2, s2) = (a + w, b + w * bm, s + w * pair);
        let disc = a2 * rhs * rhs - s2;
        if disc < 0.0 {
            break;
        }
        t = (b2 + disc.sqrt()) / a2;
        m += 1;
        (a, b, s) = (a2, b2, s2);
    }
    (b0 + t, m)
}

/// The upwind eikonal update at voxel `u` from the values `val(j)` (None =
/// unknown) of one label at its neighbours (rule in the module docs; the GPU's
/// `solve` in `shaders/distance/eikonal.wgsl` is the same in f32).
pub fn update(
    lat: &Lattice,
    u: usize,
    comp: &[f32],
    h: f64,
    order: u32,
    mut val: impl FnMut(usize) -> Option<f64>,
) -> f64 {
    let c_u = comp[u] as f64;
    let cu = lat.coords(u);
    // Per axis up to two candidates (b, w): w = α / c̄ with c̄ the mean
    // compliance of the voxel and that neighbour (trapezoid along the edge).
    let mut cand = [[(f64::INFINITY, 0.0); 2]; 3];
    let mut cnt = [0usize; 3];
    for a in 0..3 {
        for sgn in [-1i64, 1] {
            let mut o = [0i64; 3];
            o[a] = sgn;
            let Some(j) = lat.offset(cu, o) else { continue };
            let Some(a1) = val(j) else { continue };
            let (mut b, mut al) = (a1, 1.0);
            let cbar = 0.5 * (c_u + comp[j] as f64);
            if order >= 2 {
                o[a] = 2 * sgn;
                if let Some(a2) = lat
                    .offset(cu, o)
                    .filter(|&j2| smooth3(comp[u], comp[j], comp[j2]))
                    .and_then(&mut val)
                {
                    let th = ((a1 - a2) / (RAMP * cbar * h)).clamp(0.0, 1.0);
                    if th > 0.0 {
                        al = 1.0 + 0.5 * th;
                        b = ((1.0 + th) * a1 - 0.5 * th * a2) / al;
                    }
                }
            }
            let w = al / cbar;
            add_candidate(&mut cand[a], &mut cnt[a], b, w);
        }
    }
    let mut best = f64::INFINITY;
    for i0 in 0..cnt[0].max(1) {
        for i1 in 0..cnt[1].max(1) {
            for i2 in 0..cnt[2].max(1) {
                let mut t = [cand[0][i0], cand[1][i1], cand[2][i2]];
                t.sort_by(|x, y| x.0.total_cmp(&y.0));
                best = best.min(solve_sorted(&t, h).0);
            }
        }
    }
    best
}

/// Second order ramps in over `a₁ − a₂ ∈ [0, RAMP·c̄h]`: the difference
/// `(1 + θ/2)T − (1 + θ)a₁ + (θ/2)a₂` is first order at θ = 0 and Sethian's
/// `(3T − 4a₁ + a₂)/2` at θ = 1. A hard switch at `a₂ ≤ a₁` makes the update
/// jump by a third of a step when `a₂ ≈ a₁` (fronts across the axis, common
/// next to symmetric seeds), and f32 vs f64 rounding then picks different sides.
pub const RAMP: f64 = 0.25;

/// Keeps the candidates of one axis that no other dominates (smaller or equal
/// b and larger or equal w gives a smaller or equal T whatever the other axes).
#[inline]
fn add_candidate(c: &mut [(f64, f64); 2], n: &mut usize, b: f64, w: f64) {
    if *n == 1 {
        let (b0, w0) = c[0];
        if b0 <= b && w0 >= w {
            return;
        }
        if b <= b0 && w >= w0 {
            c[0] = (b, w);
            return;
        }
    }
    c[*n] = (b, w);
    *n += 1;
}

/// Second order only where the slowness is smooth along the stencil (within 1%):
/// across a material jump the one-sided extrapolation overshoots, so the
/// update falls back to first order there.
#[inline]
pub fn smooth3(a: f32, b: f32, c: f32) -> bool {
    let lo = a.min(b).min(c);
    let hi = a.max(b).max(c);
    hi <= 1.01 * lo
}

/// k-nearest fast marching: graph support of `support_slots(k)` labels from
/// the same `sources`, per-label eikonal on it, the `k` best kept.
pub fn fmm_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    order: u32,
) -> DistanceField {
    let t0 = std::time::Instant::now();
    let support = dijkstra_cpu(grid, compliance, sources, support_slots(k));
    let mut f = fmm_support_cpu(grid, compliance, &support, sources, order);
    f = truncate(&f, k);
    f.seconds = t0.elapsed().as_secs_f64();
    f
}

/// The per-label eikonal solution on the fixed supports `support.cell` (its
/// distances are ignored): slot labels stay where they are, `sources` of a
/// label outside a voxel's support are dropped. Output sorted, unreached
/// labels removed, same slot count as `support`.
///
/// Labels never interact (module docs), so each runs as its own problem on
/// its own support, in parallel (rayon). The result is bit-identical for any
/// thread count, and to one heap over all labels: the pops of label `l` in a
/// shared heap are the minima among `l`'s entries, which only `l`'s pops
/// create, so they come in the same order as in `l`'s own heap; likewise for
/// the polish's FIFO.
pub fn fmm_support_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    support: &DistanceField,
    sources: &[Source],
    order: u32,
) -> DistanceField {
    use rayon::prelude::*;
    let t0 = std::time::Instant::now();
    let n = grid.len();
    let k = support.k;
    let sets = Supports::new(&support.cell, k);
    // Sources merged per voxel into k slots by the shared rule (as the GPU's
    // source state), then frozen where their label is in the support.
    let mut seeds: Vec<Vec<(u32, f64)>> = vec![Vec::new(); sets.slots.len()];
    for (s, e) in super::relax::initial_state(n, k, None, sources)
        .iter()
        .enumerate()
    {
        if e[1] == NONE {
            continue;
        }
        if let Some(q) = sets.slot(s / k, e[1]) {
            seeds[e[1] as usize].push((sets.loc[q], f32::from_bits(e[0]) as f64));
        }
    }
    let env = Env {
        lat: Lattice::new(grid.dims),
        h: grid.spacing,
        compliance,
        sets: &sets,
        order,
    };
    let solved: Vec<(Vec<f64>, u64)> = (0..sets.slots.len())
        .into_par_iter()
        .map(|l| env.label(l as u32, &seeds[l]))
        .collect();
    let mut dist = vec![f64::INFINITY; n * k];
    let mut pops = 0u64;
    for (l, (d, p)) in solved.into_iter().enumerate() {
        pops += p;
        for (&q, d) in sets.slots[l].iter().zip(d) {
            dist[q as usize] = d;
        }
    }
    let mut f = DistanceField::unreached(n, k);
    let label = &support.cell;
    f.distance
        .par_chunks_mut(k.max(1) * 4096)
        .zip(f.cell.par_chunks_mut(k.max(1) * 4096))
        .enumerate()
        .for_each(|(c, (fd, fc))| {
            for (i, (fd, fc)) in fd.chunks_mut(k).zip(fc.chunks_mut(k)).enumerate() {
                let v = c * 4096 + i;
                let mut idx: Vec<usize> = (v * k..(v + 1) * k)
                    .filter(|&s| label[s] != NONE && dist[s].is_finite())
                    .collect();
                idx.sort_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(label[a].cmp(&label[b])));
                for (j, &s) in idx.iter().enumerate() {
                    fd[j] = dist[s] as f32;
                    fc[j] = label[s];
                }
            }
        });
    f.iterations = pops;
    f.seconds = t0.elapsed().as_secs_f64();
    f
}

/// Each label's support: its slots in voxel order, and every slot's index in
/// its label's list.
struct Supports<'a> {
    label: &'a [u32],
    k: usize,
    /// `slots[l]`: the slots holding label `l`, by voxel.
    slots: Vec<Vec<u32>>,
    /// `loc[s]`: slot `s`'s index in `slots[label[s]]`.
    loc: Vec<u32>,
}

impl<'a> Supports<'a> {
    fn new(label: &'a [u32], k: usize) -> Self {
        let labels = label
            .iter()
            .filter(|&&l| l != NONE)
            .map(|&l| l as usize + 1)
            .max()
            .unwrap_or(0);
        let mut slots = vec![Vec::new(); labels];
        let mut loc = vec![u32::MAX; label.len()];
        for (s, &l) in label.iter().enumerate() {
            if l != NONE {
                loc[s] = slots[l as usize].len() as u32;
                slots[l as usize].push(s as u32);
            }
        }
        Supports {
            label,
            k,
            slots,
            loc,
        }
    }
    /// The slot of label `l` at voxel `v`, if `l` is in its support.
    #[inline]
    fn slot(&self, v: usize, l: u32) -> Option<usize> {
        (v * self.k..(v + 1) * self.k).find(|&s| self.label[s] == l)
    }
    /// The index in `l`'s list of its slot at voxel `v`.
    #[inline]
    fn local(&self, v: usize, l: u32) -> Option<usize> {
        self.slot(v, l).map(|s| self.loc[s] as usize)
    }
}

/// What every label's problem reads.
struct Env<'a> {
    lat: Lattice,
    h: f64,
    compliance: &'a [f32],
    sets: &'a Supports<'a>,
    order: u32,
}

impl Env<'_> {
    /// Label `l`'s eikonal values on its support (in `slots[l]`'s order) from
    /// its frozen `seeds` (local index, value), and the updates it took.
    fn label(&self, l: u32, seeds: &[(u32, f64)]) -> (Vec<f64>, u64) {
        let (lat, comp) = (&self.lat, self.compliance);
        let vox = &self.sets.slots[l as usize];
        let m = vox.len();
        let k = self.sets.k;
        let voxel = |i: usize| vox[i] as usize / k;
        let mut dist = vec![f64::INFINITY; m];
        let mut done = vec![false; m];
        let mut frozen = vec![false; m];
        let mut heap = BinaryHeap::new();
        for &(i, d) in seeds {
            dist[i as usize] = d;
            frozen[i as usize] = true;
            heap.push(Entry {
                d,
                label: l,
                voxel: voxel(i as usize) as u32,
            });
        }
        let reach = if self.order >= 2 { 2 } else { 1 };
        let mut pops = 0u64;
        while let Some(e) = heap.pop() {
            let v = e.voxel as usize;
            let Some(q) = self.sets.local(v, l) else {
                continue;
            };
            if done[q] || dist[q] != e.d {
                continue;
            }
            done[q] = true;
            pops += 1;
            let cv = lat.coords(v);
            for a in 0..3 {
                for step in 1..=reach {
                    for sgn in [-1i64, 1] {
                        let mut o = [0i64; 3];
                        o[a] = sgn * step;
                        let Some(u) = lat.offset(cv, o) else { continue };
                        if !(comp[u] > 0.0) {
                            continue;
                        }
                        let Some(qu) = self.sets.local(u, l) else {
                            continue;
                        };
                        if done[qu] || frozen[qu] {
                            continue;
                        }
                        // Two voxels away, `v` enters `u`'s stencil only
                        // through a done middle voxel: otherwise `u`'s update
                        // is the one it had (it is redone whenever a voxel of
                        // its stencil is accepted), so it is skipped.
                        if step == 2 {
                            o[a] = sgn;
                            let mid = lat.offset(cv, o).filter(|&j| comp[j] > 0.0);
                            if !mid
                                .and_then(|j| self.sets.local(j, l))
                                .is_some_and(|q| done[q])
                            {
                                continue;
                            }
                        }
                        let t = update(lat, u, comp, self.h, self.order, |j| {
                            if comp[j] > 0.0 {
                                self.sets.local(j, l).filter(|&s| done[s]).map(|s| dist[s])
                            } else {
                                None
                            }
                        });
                        if t != dist[qu] {
                            dist[qu] = t;
                            if t.is_finite() {
                                heap.push(Entry {
                                    d: t,
                                    label: l,
                                    voxel: u as u32,
                                });
                            }
                        }
                    }
                }
            }
        }
        if self.order >= 2 {
            pops += self.polish(l, &frozen, &mut dist);
        }
        (dist, pops)
    }

    /// Second order is not monotone: a stencil that completes late can lower
    /// a value below one the heap already accepted, so the heap's result is
    /// not exactly a fixed point of [`update`]. Worklist sweeps (replace, f64,
    /// every neighbour value known so far) take it to the fixed point
    /// `T = U(T)` that the GPU's Jacobi passes reach; a change of a slot
    /// requeues its axis neighbours at distance 1 and 2. Returns the updates.
    fn polish(&self, l: u32, frozen: &[bool], dist: &mut [f64]) -> u64 {
        let (lat, comp) = (&self.lat, self.compliance);
        let vox = &self.sets.slots[l as usize];
        let k = self.sets.k;
        let mut queue: std::collections::VecDeque<usize> = (0..vox.len())
            .filter(|&i| !frozen[i] && comp[vox[i] as usize / k] > 0.0)
            .collect();
        let mut queued = vec![false; vox.len()];
        for &i in &queue {
            queued[i] = true;
        }
        let mut updates = 0u64;
        let budget = 200 * self.sets.label.len() as u64;
        while let Some(i) = queue.pop_front() {
            queued[i] = false;
            let u = vox[i] as usize / k;
            let t = update(lat, u, comp, self.h, self.order, |j| {
                if comp[j] > 0.0 {
                    self.sets
                        .local(j, l)
                        .map(|q| dist[q])
                        .filter(|d| d.is_finite())
                } else {
                    None
                }
            });
            let old = dist[i];
            // Same hysteresis as the GPU: rounding-level increases are dropped.
            if !(t < old || t - old > 1e-12 * old) {
                continue;
            }
            dist[i] = t;
            updates += 1;
            if updates > budget {
                break;
            }
            let cu = lat.coords(u);
            for a in 0..3 {
                for step in 1..=2i64 {
                    for sgn in [-1i64, 1] {
                        let mut o = [0i64; 3];
                        o[a] = sgn * step;
                        let Some(v) = lat.offset(cu, o) else { continue };
                        if let Some(q) = self.sets.local(v, l) {
                            if !frozen[q] && !queued[q] && comp[v] > 0.0 {
                                queued[q] = true;
                                queue.push_back(q);
                            }
                        }
                    }
                }
            }
        }
        updates
    }
}

/// The first `k` slots of a sorted field.
pub fn truncate(f: &DistanceField, k: usize) -> DistanceField {
    if f.k == k {
        return f.clone();
    }
    let n = f.distance.len() / f.k.max(1);
    let mut out = DistanceField::unreached(n, k);
    for v in 0..n {
        for s in 0..k.min(f.k) {
            out.distance[v * k + s] = f.distance[v * f.k + s];
            out.cell[v * k + s] = f.cell[v * f.k + s];
        }
    }
    out.passes = f.passes;
    out.iterations = f.iterations;
    out.converged = f.converged;
    out.seconds = f.seconds;
    out
}
