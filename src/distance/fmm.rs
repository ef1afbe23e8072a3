//! Fast marching (heap-based) for the eikonal equation `|∇d| = c` on the
//! 6-neighbour stencil, first or second order upwind, k nearest labels per voxel.
//!
//! First order solves `Σ_a max(T − a_a, 0)² = (c̄ h)²` (c̄: mean compliance of the
//! voxel and its nearest upwind neighbour) over the axes whose upwind
//! neighbour is known. Second order (Sethian) uses `(3T − 4a₁ + a₂)/2` on an axis
//! whose two upwind voxels are known and monotone (`a₂ ≤ a₁`) and where the
//! compliance is smooth along the stencil ([`smooth3`]), else first order.
//! Source voxels (the exact Euclidean ball around each frame) are frozen.

use super::dijkstra::{Entry, Slots};
use super::graph::Lattice;
use super::{DistanceField, Source};
use crate::voxel::VoxelGrid;
use std::collections::BinaryHeap;

/// Solves `Σ α_a² (T − b_a)² = rhs²` with the smallest upwind terms that stay
/// below T (terms: (b, α)); `T = b₀ + rhs/α₀` with a single term.
pub fn solve_local(terms: &mut [(f64, f64)], rhs: f64) -> f64 {
    terms.sort_by(|x, y| x.0.total_cmp(&y.0));
    solve_sorted(terms, rhs)
}

fn solve_sorted(terms: &[(f64, f64)], rhs: f64) -> f64 {
    // Solve for τ = T − b₀ (shifted terms) to avoid cancellation when T ≫ rhs.
    let b0 = terms[0].0;
    if !b0.is_finite() {
        return f64::INFINITY;
    }
    let mut t = f64::INFINITY;
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for &(bm, am) in terms {
        let bm = bm - b0;
        if !bm.is_finite() || bm >= t {
            break;
        }
        let w = am * am;
        let (a2, b2, c2) = (a + w, b + w * bm, c + w * bm * bm);
        let disc = b2 * b2 - a2 * (c2 - rhs * rhs);
        if disc < 0.0 {
            break;
        }
        t = (b2 + disc.sqrt()) / a2;
        (a, b, c) = (a2, b2, c2);
    }
    b0 + t
}

/// The upwind eikonal update of `label` at voxel `u` from the values `val(j)`
/// (None = unknown) of its neighbours.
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
    let mut terms = [(f64::INFINITY, 1.0); 3];
    let mut cnb = [c_u; 3];
    for (a, term) in terms.iter_mut().enumerate() {
        for sgn in [-1i64, 1] {
            let mut o = [0i64; 3];
            o[a] = sgn;
            let Some(j) = lat.offset(cu, o) else { continue };
            let Some(a1) = val(j) else { continue };
            let mut cand = (a1, 1.0);
            if order >= 2 {
                o[a] = 2 * sgn;
                let j2 = lat.offset(cu, o);
                if let Some(a2) = j2
                    .filter(|&j2| smooth3(comp[u], comp[j], comp[j2]))
                    .and_then(&mut val)
                {
                    if a2 <= a1 {
                        cand = ((4.0 * a1 - a2) / 3.0, 1.5);
                    }
                }
            }
            // The smaller resulting T: compare by one-term solution b + rhs/α.
            if cand.0 + c_u * h / cand.1 < term.0 + c_u * h / term.1 {
                *term = cand;
                cnb[a] = comp[j] as f64;
            }
        }
    }
    // Slowness: mean of the voxel's and its nearest upwind neighbour's (the
    // trapezoid rule of the graph metric, exact in 1-D for voxel-wise c).
    let first = (0..3)
        .min_by(|&x, &y| terms[x].0.total_cmp(&terms[y].0))
        .unwrap();
    let rhs = 0.5 * (c_u + cnb[first]) * h;
    terms.sort_by(|x, y| x.0.total_cmp(&y.0));
    solve_sorted(&terms, rhs)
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

/// Heap-based k-nearest fast marching (f64).
pub fn fmm_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
    order: u32,
) -> DistanceField {
    let t0 = std::time::Instant::now();
    let lat = Lattice::new(grid.dims);
    let h = grid.spacing;
    let mut slots = Slots::new(grid.len(), k);
    let mut heap = BinaryHeap::new();
    // Sources are frozen for their label but still give way to a nearer label.
    for s in sources {
        if slots.offer_frozen(s.voxel as usize, s.dist as f64, s.label) {
            heap.push(Entry {
                d: s.dist as f64,
                label: s.label,
                voxel: s.voxel,
            });
        }
    }
    let mut pops = 0u64;
    let relax_from = |v: usize, label: u32, slots: &mut Slots, heap: &mut BinaryHeap<Entry>| {
        let cv = lat.coords(v);
        for a in 0..3 {
            for sgn in [-1i64, 1] {
                let mut o = [0i64; 3];
                o[a] = sgn;
                let Some(u) = lat.offset(cv, o) else { continue };
                let cu = compliance[u] as f64;
                if cu <= 0.0 || slots.final_of(u, label).is_some() {
                    continue;
                }
                let t = update(&lat, u, compliance, h, order, |j| {
                    if compliance[j] > 0.0 {
                        slots.final_of(j, label)
                    } else {
                        None
                    }
                });
                if t.is_finite() && slots.offer(u, t, label) {
                    heap.push(Entry {
                        d: t,
                        label,
                        voxel: u as u32,
                    });
                }
            }
        }
    };
    while let Some(e) = heap.pop() {
        if !slots.accept(&e) {
            continue;
        }
        pops += 1;
        relax_from(e.voxel as usize, e.label, &mut slots, &mut heap);
    }
    slots.into_field(pops, t0.elapsed().as_secs_f64())
}
