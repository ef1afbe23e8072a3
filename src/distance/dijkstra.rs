//! Exact multi-source, k-nearest Dijkstra on the 26-neighbour compliance graph,
//! in f64: the reference every other distance path is held against.

use super::graph::{edge_cost, Lattice};
use super::{better, DistanceField, Source, NONE};
use crate::voxel::VoxelGrid;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Heap entry ordered as a min-heap on (distance, label).
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct Entry {
    pub d: f64,
    pub label: u32,
    pub voxel: u32,
}
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        o.d.total_cmp(&self.d)
            .then(o.label.cmp(&self.label))
            .then(o.voxel.cmp(&self.voxel))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Monotone priority queue (radix heap on the bits of non-negative f64
/// distances, which order like the values): Dijkstra only pushes keys at least
/// the last popped one, so a push is O(1) and a pop amortised O(log range)
/// instead of the binary heap's O(log n) sift on every operation (the heap was
/// ~30% of the CPU weights' time at 0.6M voxels). Equal keys pop in any order;
/// the slot merge rule (ties to the smaller label) makes the result independent
/// of it.
pub(crate) struct MonoQueue {
    last: u64,
    len: usize,
    buckets: Vec<Vec<(u64, u32, u32)>>,
}

impl MonoQueue {
    pub fn new() -> Self {
        MonoQueue {
            last: 0,
            len: 0,
            buckets: (0..65).map(|_| Vec::new()).collect(),
        }
    }
    #[inline]
    fn bucket(x: u64, last: u64) -> usize {
        if x == last {
            0
        } else {
            64 - (x ^ last).leading_zeros() as usize
        }
    }
    /// Pushes `e` (`e.d >= 0`, not below the last popped distance).
    #[inline]
    pub fn push(&mut self, e: Entry) {
        let key = e.d.to_bits();
        debug_assert!(e.d >= 0.0 && key >= self.last);
        self.buckets[Self::bucket(key, self.last)].push((key, e.label, e.voxel));
        self.len += 1;
    }
    pub fn pop(&mut self) -> Option<Entry> {
        if self.len == 0 {
            return None;
        }
        if self.buckets[0].is_empty() {
            let i = (1..65).find(|&i| !self.buckets[i].is_empty()).unwrap();
            let b = std::mem::take(&mut self.buckets[i]);
            self.last = b.iter().map(|x| x.0).min().unwrap();
            for x in b {
                self.buckets[Self::bucket(x.0, self.last)].push(x);
            }
        }
        self.len -= 1;
        self.buckets[0].pop().map(|(k, label, voxel)| Entry {
            d: f64::from_bits(k),
            label,
            voxel,
        })
    }
}

/// One slot of [`Slots`]: a tentative or final `(distance, label)`.
#[derive(Clone, Copy)]
pub(crate) struct Slot {
    pub dist: f64,
    pub label: u32,
    pub done: bool,
}

/// Per-voxel k best (tentative or final) labels of Dijkstra, a voxel's `k`
/// slots side by side (16 bytes each, one cache line per voxel at `k = 4`).
/// Separate distance, label and done arrays touched three lines per offer,
/// and offers are 45 % of the k = 4 weights' time (`perf`, 1.28M voxels);
/// side by side the weights stage ran 10-35 % faster in alternated runs.
pub(crate) struct Slots {
    pub k: usize,
    pub slot: Vec<Slot>,
}

impl Slots {
    pub fn new(n: usize, k: usize) -> Self {
        Slots {
            k,
            slot: vec![
                Slot {
                    dist: f64::INFINITY,
                    label: NONE,
                    done: false,
                };
                n * k
            ],
        }
    }
    /// Offers a tentative `(d, label)` at `v`; true if it should be pushed.
    #[inline]
    pub fn offer(&mut self, v: usize, d: f64, label: u32) -> bool {
        let r = &mut self.slot[v * self.k..(v + 1) * self.k];
        if let Some(s) = r.iter_mut().find(|s| s.label == label) {
            if s.done || !(d < s.dist) {
                return false;
            }
            s.dist = d;
            return true;
        }
        // Worst non-final slot (free slots first).
        let mut worst: Option<usize> = None;
        for (i, s) in r.iter().enumerate() {
            if s.done {
                continue;
            }
            match worst {
                None => worst = Some(i),
                Some(w) => {
                    let w = &r[w];
                    if s.label == NONE
                        || (w.label != NONE && better(w.dist, w.label, s.dist, s.label))
                    {
                        worst = Some(i)
                    }
                }
            }
        }
        let Some(w) = worst else { return false };
        let w = &mut r[w];
        if w.label != NONE && !better(d, label, w.dist, w.label) {
            return false;
        }
        w.dist = d;
        w.label = label;
        true
    }
    /// Accepts a popped entry if it is still current; true when accepted.
    #[inline]
    pub fn accept(&mut self, e: &Entry) -> bool {
        let v = e.voxel as usize;
        for s in &mut self.slot[v * self.k..(v + 1) * self.k] {
            if s.label == e.label && !s.done && s.dist == e.d {
                s.done = true;
                return true;
            }
        }
        false
    }
    /// Sorted f32 output and the f64 values it was rounded from (same slot
    /// order, `+inf` where unused), which a local update needs to continue
    /// the propagation bit for bit ([`super::update`]).
    pub fn into_field_exact(self, iterations: u64, seconds: f64) -> (DistanceField, Vec<f64>) {
        let mut exact = vec![f64::INFINITY; self.slot.len()];
        let (n, k) = (self.slot.len() / self.k.max(1), self.k);
        let mut f = DistanceField::unreached(n, k);
        let mut idx: Vec<Slot> = Vec::with_capacity(k);
        for v in 0..n {
            idx.clear();
            idx.extend(
                self.slot[v * k..(v + 1) * k]
                    .iter()
                    .copied()
                    .filter(|s| s.label != NONE && s.done),
            );
            idx.sort_by(|a, b| a.dist.total_cmp(&b.dist).then(a.label.cmp(&b.label)));
            for (j, s) in idx.iter().enumerate() {
                f.distance[v * k + j] = s.dist as f32;
                f.cell[v * k + j] = s.label;
                exact[v * k + j] = s.dist;
            }
        }
        f.iterations = iterations;
        f.seconds = seconds;
        (f, exact)
    }
}

/// Exact k-nearest multi-source Dijkstra (f64). Sources keep their initial
/// distance unless another source reaches them sooner.
pub fn dijkstra_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
) -> DistanceField {
    if k == 1 {
        return nearest_cpu(grid, compliance, sources);
    }
    dijkstra_exact(grid, compliance, sources, k).0
}

/// [`dijkstra_cpu`] with the f64 values of every slot (the slot path for
/// every `k`: `nearest_cpu` gives the same field for `k = 1`).
pub fn dijkstra_exact(
    grid: &VoxelGrid,
    compliance: &[f32],
    sources: &[Source],
    k: usize,
) -> (DistanceField, Vec<f64>) {
    let t0 = std::time::Instant::now();
    let lat = Lattice::new(grid.dims);
    let h = grid.spacing;
    let mut slots = Slots::new(grid.len(), k);
    let mut heap = MonoQueue::new();
    for s in sources {
        if slots.offer(s.voxel as usize, s.dist as f64, s.label) {
            heap.push(Entry {
                d: s.dist as f64,
                label: s.label,
                voxel: s.voxel,
            });
        }
    }
    let mut pops = 0u64;
    while let Some(e) = heap.pop() {
        if !slots.accept(&e) {
            continue;
        }
        pops += 1;
        let v = e.voxel as usize;
        let cv = compliance[v] as f64;
        lat.for_26(v, |u, l2| {
            let cu = compliance[u] as f64;
            if cu <= 0.0 {
                return;
            }
            let d = e.d + edge_cost(h, cv, cu, l2);
            if slots.offer(u, d, e.label) {
                heap.push(Entry {
                    d,
                    label: e.label,
                    voxel: u as u32,
                });
            }
        });
    }
    slots.into_field_exact(pops, t0.elapsed().as_secs_f64())
}

/// [`dijkstra_cpu`] for `k = 1` (the placement's field): plain arrays instead
/// of slot lists, same merge rule and tie-break, identical output.
fn nearest_cpu(grid: &VoxelGrid, compliance: &[f32], sources: &[Source]) -> DistanceField {
    let t0 = std::time::Instant::now();
    let n = grid.len();
    let mut field = DistanceField::unreached(n, 1);
    let mut dist = vec![f64::INFINITY; n];
    let mut label = vec![NONE; n];
    let mut heap = MonoQueue::new();
    for s in sources {
        let v = s.voxel as usize;
        let d = s.dist as f64;
        if label[v] == NONE || better(d, s.label, dist[v], label[v]) {
            dist[v] = d;
            label[v] = s.label;
            heap.push(Entry {
                d,
                label: s.label,
                voxel: s.voxel,
            });
        }
    }
    let pops = propagate_nearest(grid, compliance, &mut dist, &mut label, &mut heap);
    for v in 0..n {
        if label[v] != NONE {
            field.distance[v] = dist[v] as f32;
            field.cell[v] = label[v];
        }
    }
    field.iterations = pops;
    field.seconds = t0.elapsed().as_secs_f64();
    field
}

/// Nearest-source Dijkstra from the entries in `heap` over `dist`/`label`
/// (which hold the pushed values): a popped entry that no longer matches is
/// stale; a voxel improves only if strictly better (ties: smaller label).
/// Returns the pops. Used from scratch and for local updates (insertion, moved
/// frames), where it stops wherever nothing improves.
pub(crate) fn propagate_nearest(
    grid: &VoxelGrid,
    compliance: &[f32],
    dist: &mut [f64],
    label: &mut [u32],
    heap: &mut MonoQueue,
) -> u64 {
    let lat = Lattice::new(grid.dims);
    let h = grid.spacing;
    let hl = [0.0, h, h * 2f64.sqrt(), h * 3f64.sqrt()];
    let mut pops = 0u64;
    while let Some(e) = heap.pop() {
        let v = e.voxel as usize;
        if dist[v] != e.d || label[v] != e.label {
            continue;
        }
        pops += 1;
        let cv = compliance[v] as f64;
        lat.for_26(v, |u, l2| {
            let cu = compliance[u] as f64;
            if cu <= 0.0 {
                return;
            }
            let d = e.d + hl[l2 as usize] * 0.5 * (cv + cu);
            if label[u] == NONE || better(d, e.label, dist[u], label[u]) {
                dist[u] = d;
                label[u] = e.label;
                heap.push(Entry {
                    d,
                    label: e.label,
                    voxel: u as u32,
                });
            }
        });
    }
    pops
}

/// Nearest-source field `field` (k = 1) updated in place with `new` sources:
/// Dijkstra from the new sources only, pruned wherever it does not beat the
/// existing distance (frame insertion touches only the new cell). Returns pops.
pub fn insert_sources_cpu(
    grid: &VoxelGrid,
    compliance: &[f32],
    field: &mut DistanceField,
    new: &[Source],
) -> u64 {
    let lat = Lattice::new(grid.dims);
    let h = grid.spacing;
    let mut heap = BinaryHeap::new();
    let beats = |d: f64, l: u32, v: usize, field: &DistanceField| {
        better(d, l, field.distance[v] as f64, field.cell[v]) || field.cell[v] == NONE
    };
    for s in new {
        if beats(s.dist as f64, s.label, s.voxel as usize, field) {
            heap.push(Entry {
                d: s.dist as f64,
                label: s.label,
                voxel: s.voxel,
            });
        }
    }
    let mut pops = 0;
    while let Some(e) = heap.pop() {
        let v = e.voxel as usize;
        if !beats(e.d, e.label, v, field) {
            continue;
        }
        field.distance[v] = e.d as f32;
        field.cell[v] = e.label;
        pops += 1;
        let cv = compliance[v] as f64;
        lat.for_26(v, |u, l2| {
            let cu = compliance[u] as f64;
            if cu <= 0.0 {
                return;
            }
            let d = e.d + edge_cost(h, cv, cu, l2);
            if beats(d, e.label, u, field) {
                heap.push(Entry {
                    d,
                    label: e.label,
                    voxel: u as u32,
                });
            }
        });
    }
    pops
}
