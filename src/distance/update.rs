//! Local update of a k-nearest graph-distance field ([`super::dijkstra`])
//! after voxels are removed and sources change (a cut, issue 16).
//!
//! **Why it is exact.** Let `d_f(v)` be the old value of slot `f` at `v`
//! (f64 Dijkstra rounded to f32) and `d'_f(v)` the new one. Removing voxels
//! only removes graph nodes, so distances can only grow, except where a
//! source is added. A slot `(v, f)` keeps its value unless every shortest
//! path from `f`'s sources to `v` crosses a removed voxel or starts at a
//! removed source. Along such a path every voxel keeps `f` among its `k`
//! nearest (see [`super`]: a voxel on the shortest path to `v` is nearer to
//! `f` than `v`, and any frame nearer to it is nearer to `v`), and each step
//! is tight: `d_f(next) = d_f(prev) + w`. So the slots that may change are
//! found by a flood from the removed voxels' slots and the removed sources'
//! slots along the 26-neighbour edges where a neighbour holds the same label
//! with `d_f(v) ≥ d_f(u) + w(u, v) − ε` (ε covers the f32 rounding of the
//! stored values, so the flood takes a superset of the tight edges).
//! `R` is the set of voxels with an invalidated slot. Outside `R` each voxel
//! keeps its `k` labels at the same values and every other label only got
//! farther, so its list stands (bit for bit), unless an added source beats
//! it. Inside `R` the lists are recomputed by Dijkstra restricted to `R`,
//! seeded by the new sources in `R` and by every slot of the voxels just
//! outside `R` (exact values, so `d + w` is a true path length; by the same
//! argument a label nearest-k at `v ∈ R` is nearest-k at the last voxel
//! outside `R` on its path). Added sources propagate by the same Dijkstra
//! into voxels outside `R` while they enter those voxels' `k` best (pruned
//! insertion: where a label does not enter, no voxel behind it can gain it).
//!
//! Every comparison and every boundary value uses the f64 values the f32
//! field was rounded from (`old_exact`, [`super::dijkstra::dijkstra_exact`]),
//! so the new values in `R` are the same f64 sums as a rebuild's, in the same
//! order: bit for bit, and the f64 values are returned for the next update.
//! (Seeding from the f32 values instead gave a few ulps off the rebuild, and
//! the isosurface seeds, which test the sign of a difference of distances,
//! flipped at near-ties: weights off by 7e-2 on a two-level bar notch.)

use super::dijkstra::{Entry, MonoQueue};
use super::graph::{edge_cost, Lattice};
use super::{better, DistanceField, Source, NONE};

/// Labels at or above this one are frames that no longer exist (their slots
/// are invalid wherever they are).
pub const DEAD: u32 = 0x9000_0000;

/// What changed between the old field and the new graph and sources.
pub struct Change<'a> {
    /// Compliance the old field was computed on (removed voxels still > 0).
    pub old_compliance: &'a [f32],
    /// Compliance now (0 at removed voxels).
    pub compliance: &'a [f32],
    /// Voxels removed from the graph.
    pub removed: &'a [usize],
    /// Old sources that are gone (in the old field's labels).
    pub removed_sources: &'a [Source],
    /// New sources that were not there before.
    pub added_sources: &'a [Source],
}

/// The updated field and the voxels whose slots changed (sorted), or may
/// have (the recomputed region `R`, the removed voxels, and voxels outside
/// `R` that an added source entered).
pub struct Updated {
    pub field: DistanceField,
    /// The f64 value of each slot of `field`.
    pub exact: Vec<f64>,
    pub changed: Vec<u32>,
    /// Voxels of `R` (recomputed from scratch).
    pub recomputed: usize,
    pub pops: u64,
}

#[derive(Clone, Copy, PartialEq)]
enum St {
    Free,
    Tentative,
    Done,
    /// An old exact value outside `R`: kept unless beaten, never propagated.
    Held,
}

#[derive(Clone, Copy)]
struct Slot {
    d: f64,
    l: u32,
    st: St,
}

struct Local {
    k: usize,
    at: Vec<u32>,
    voxel: Vec<u32>,
    slots: Vec<Slot>,
}

impl Local {
    fn activate(&mut self, v: usize, init: impl Iterator<Item = Slot>) -> usize {
        if self.at[v] != u32::MAX {
            return self.at[v] as usize;
        }
        let id = self.voxel.len();
        self.at[v] = id as u32;
        self.voxel.push(v as u32);
        let start = self.slots.len();
        self.slots.extend(init);
        self.slots.resize(
            start + self.k,
            Slot {
                d: f64::INFINITY,
                l: NONE,
                st: St::Free,
            },
        );
        id
    }
    /// Offers `(d, l)` to local voxel `id` (the rule of
    /// [`super::dijkstra::Slots::offer`], held slots counting as tentative).
    fn offer(&mut self, id: usize, d: f64, l: u32) -> bool {
        let s = &mut self.slots[id * self.k..(id + 1) * self.k];
        if let Some(x) = s.iter_mut().find(|x| x.l == l) {
            if x.st == St::Done || !(d < x.d) {
                return false;
            }
            x.d = d;
            x.st = St::Tentative;
            return true;
        }
        let mut worst: Option<usize> = None;
        for t in 0..s.len() {
            if s[t].st == St::Done {
                continue;
            }
            match worst {
                None => worst = Some(t),
                Some(w) => {
                    if s[t].l == NONE || (s[w].l != NONE && better(s[w].d, s[w].l, s[t].d, s[t].l))
                    {
                        worst = Some(t)
                    }
                }
            }
        }
        let Some(w) = worst else { return false };
        if s[w].l != NONE && !better(d, l, s[w].d, s[w].l) {
            return false;
        }
        s[w] = Slot {
            d,
            l,
            st: St::Tentative,
        };
        true
    }
}

/// Would `(d, l)` enter the old list of voxel `v` (outside `R`)?
fn enters(old: &DistanceField, oe: &[f64], v: usize, d: f64, l: u32) -> bool {
    let k = old.k;
    let s = v * k..(v + 1) * k;
    if let Some(t) = s.clone().find(|&t| old.cell[t] == l) {
        return d < oe[t];
    }
    let last = (v + 1) * k - 1;
    old.cell[last] == NONE || better(d, l, oe[last], old.cell[last])
}

/// Updates `old` (labels already in the new numbering, gone frames at
/// [`DEAD`] and above; `oe` its f64 slot values) for `change`;
/// `sources_at(v, out)` appends the new sources at voxel `v`.
pub fn update(
    dims: [usize; 3],
    h: f64,
    old: &DistanceField,
    oe: &[f64],
    change: &Change,
    mut sources_at: impl FnMut(usize, &mut Vec<Source>),
) -> Updated {
    let k = old.k;
    let n = change.compliance.len();
    let lat = Lattice::new(dims);
    let (oc, nc) = (change.old_compliance, change.compliance);
    let eps = |d: f64| 1e-6 * d.abs() + 1e-30;
    // 1. Invalidated slots.
    let mut bad = vec![false; n * k];
    let mut stack: Vec<usize> = Vec::new();
    let mark = |s: usize, bad: &mut Vec<bool>, stack: &mut Vec<usize>| {
        if old.cell[s] != NONE && !bad[s] {
            bad[s] = true;
            stack.push(s);
        }
    };
    for &v in change.removed {
        for s in v * k..(v + 1) * k {
            mark(s, &mut bad, &mut stack);
        }
    }
    for s in 0..n * k {
        if old.cell[s] != NONE && old.cell[s] >= DEAD {
            mark(s, &mut bad, &mut stack);
        }
    }
    for src in change.removed_sources {
        let v = src.voxel as usize;
        if let Some(s) = (v * k..(v + 1) * k).find(|&s| old.cell[s] == src.label) {
            if oe[s] >= src.dist as f64 - eps(src.dist as f64) {
                mark(s, &mut bad, &mut stack);
            }
        }
    }
    while let Some(s) = stack.pop() {
        let (u, l, du) = (s / k, old.cell[s], oe[s]);
        let cu = oc[u] as f64;
        lat.for_26(u, |v, l2| {
            if !(oc[v] > 0.0) {
                return;
            }
            if let Some(t) = (v * k..(v + 1) * k).find(|&t| old.cell[t] == l) {
                let dv = oe[t];
                if !bad[t] && dv >= du + edge_cost(h, cu, oc[v] as f64, l2) - eps(dv) {
                    bad[t] = true;
                    stack.push(t);
                }
            }
        });
    }
    // 2. R: material voxels with an invalid slot.
    let mut loc = Local {
        k,
        at: vec![u32::MAX; n],
        voxel: Vec::new(),
        slots: Vec::new(),
    };
    let mut region = Vec::new();
    for v in 0..n {
        if nc[v] > 0.0 && (v * k..(v + 1) * k).any(|s| bad[s]) {
            loc.activate(v, std::iter::empty());
            region.push(v);
        }
    }
    let in_r = |v: usize, loc: &Local| loc.at[v] != u32::MAX && (loc.at[v] as usize) < region.len();
    let held = |v: usize| {
        (v * k..(v + 1) * k)
            .filter(|&s| old.cell[s] != NONE)
            .map(|s| Slot {
                d: oe[s],
                l: old.cell[s],
                st: St::Held,
            })
            .collect::<Vec<_>>()
    };
    // 3. Seeds: the new sources in R, every slot just outside R, added sources.
    let mut heap = MonoQueue::new();
    let mut buf = Vec::new();
    for &v in &region {
        buf.clear();
        sources_at(v, &mut buf);
        let id = loc.at[v] as usize;
        for s in &buf {
            if loc.offer(id, s.dist as f64, s.label) {
                heap.push(Entry {
                    d: s.dist as f64,
                    label: s.label,
                    voxel: v as u32,
                });
            }
        }
        let cv = nc[v] as f64;
        lat.for_26(v, |u, l2| {
            if !(nc[u] > 0.0) || in_r(u, &loc) {
                return;
            }
            let w = edge_cost(h, nc[u] as f64, cv, l2);
            for s in u * k..(u + 1) * k {
                if old.cell[s] == NONE {
                    break;
                }
                let d = oe[s] + w;
                if loc.offer(id, d, old.cell[s]) {
                    heap.push(Entry {
                        d,
                        label: old.cell[s],
                        voxel: v as u32,
                    });
                }
            }
        });
    }
    for s in change.added_sources {
        let v = s.voxel as usize;
        if in_r(v, &loc) {
            continue; // offered through `sources_at`
        }
        if loc.at[v] == u32::MAX && !enters(old, oe, v, s.dist as f64, s.label) {
            continue;
        }
        let init = held(v);
        let id = loc.activate(v, init.into_iter());
        if loc.offer(id, s.dist as f64, s.label) {
            heap.push(Entry {
                d: s.dist as f64,
                label: s.label,
                voxel: s.voxel,
            });
        }
    }
    // 4. Dijkstra over R and wherever added labels enter.
    let mut pops = 0u64;
    while let Some(e) = heap.pop() {
        let v = e.voxel as usize;
        let id = loc.at[v] as usize;
        let Some(x) = loc.slots[id * k..(id + 1) * k]
            .iter_mut()
            .find(|x| x.l == e.label && x.st == St::Tentative && x.d == e.d)
        else {
            continue;
        };
        x.st = St::Done;
        pops += 1;
        let cv = nc[v] as f64;
        lat.for_26(v, |u, l2| {
            let cu = nc[u] as f64;
            if cu <= 0.0 {
                return;
            }
            let d = e.d + edge_cost(h, cv, cu, l2);
            let id = if loc.at[u] != u32::MAX {
                loc.at[u] as usize
            } else if enters(old, oe, u, d, e.label) {
                let init = held(u);
                loc.activate(u, init.into_iter())
            } else {
                return;
            };
            if loc.offer(id, d, e.label) {
                heap.push(Entry {
                    d,
                    label: e.label,
                    voxel: u as u32,
                });
            }
        });
    }
    // 5. Write back.
    let mut field = old.clone();
    let mut exact = oe.to_vec();
    let mut changed: Vec<u32> = change.removed.iter().map(|&v| v as u32).collect();
    for &v in change.removed {
        for s in v * k..(v + 1) * k {
            field.distance[s] = f32::INFINITY;
            field.cell[s] = NONE;
            exact[s] = f64::INFINITY;
        }
    }
    for (id, &v) in loc.voxel.iter().enumerate() {
        let v = v as usize;
        let mut s: Vec<Slot> = loc.slots[id * k..(id + 1) * k]
            .iter()
            .copied()
            .filter(|x| x.l != NONE && (x.st == St::Done || x.st == St::Held))
            .collect();
        s.sort_by(|a, b| a.d.total_cmp(&b.d).then(a.l.cmp(&b.l)));
        let mut diff = id < region.len();
        for j in 0..k {
            let (e, l) = s.get(j).map_or((f64::INFINITY, NONE), |x| (x.d, x.l));
            let d = e as f32;
            let t = v * k + j;
            exact[t] = e;
            if field.cell[t] != l || field.distance[t].to_bits() != d.to_bits() {
                diff = true;
            }
            field.distance[t] = d;
            field.cell[t] = l;
        }
        if diff {
            changed.push(v as u32);
        }
    }
    changed.sort_unstable();
    changed.dedup();
    field.iterations = pops;
    Updated {
        field,
        exact,
        changed,
        recomputed: region.len(),
        pops,
    }
}
