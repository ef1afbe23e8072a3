//! Nearest-frame field with local updates for placement on the CPU graph
//! metric: f64 distances and labels kept between steps, so frame insertion
//! and Lloyd moves re-run Dijkstra only where the field changes, with results
//! identical to a full run (same merge rule and tie-break, see
//! [`crate::distance::dijkstra`]).
//!
//! A moved frame's old cell is cleared; the material voxels bordering the
//! cleared region keep their (still exact) values and seed the propagation
//! together with the moved frames' new sources: a voxel outside the cleared
//! cells kept an unmoved frame as nearest, whose distance did not change, and
//! inside them the shortest path from any unmoved frame enters through that
//! border. Cost: the cleared cells plus the region the new positions win.

use crate::distance::dijkstra::{propagate_nearest, Entry, MonoQueue};
use crate::distance::graph::Lattice;
use crate::distance::{better, DistanceField, Source, NONE};
use crate::voxel::VoxelGrid;

/// f64 nearest-source state (k = 1).
#[derive(Clone, Debug)]
pub struct Nearest {
    pub dist: Vec<f64>,
    pub label: Vec<u32>,
    /// Heap pops of the last update.
    pub pops: u64,
}

impl Nearest {
    /// Full Dijkstra from `sources`.
    pub fn new(grid: &VoxelGrid, compliance: &[f32], sources: &[Source]) -> Self {
        let n = grid.len();
        let mut s = Nearest {
            dist: vec![f64::INFINITY; n],
            label: vec![NONE; n],
            pops: 0,
        };
        s.add(grid, compliance, sources);
        s
    }

    /// Adds sources (new frames): propagation pruned where nothing improves.
    pub fn add(&mut self, grid: &VoxelGrid, compliance: &[f32], sources: &[Source]) {
        let mut heap = MonoQueue::new();
        for s in sources {
            self.offer(s.voxel as usize, s.dist as f64, s.label, &mut heap);
        }
        self.pops = propagate_nearest(grid, compliance, &mut self.dist, &mut self.label, &mut heap);
    }

    /// Frames `labels` moved to the positions of `sources` (their labels).
    pub fn moved(
        &mut self,
        grid: &VoxelGrid,
        compliance: &[f32],
        labels: &[u32],
        sources: &[Source],
    ) {
        let n = grid.len();
        let mut gone = vec![false; labels.iter().map(|&l| l as usize + 1).max().unwrap_or(0)];
        for &l in labels {
            gone[l as usize] = true;
        }
        let cleared: Vec<bool> = (0..n)
            .map(|i| {
                self.label[i] != NONE
                    && (self.label[i] as usize) < gone.len()
                    && gone[self.label[i] as usize]
            })
            .collect();
        for i in 0..n {
            if cleared[i] {
                self.dist[i] = f64::INFINITY;
                self.label[i] = NONE;
            }
        }
        let lat = Lattice::new(grid.dims);
        let mut heap = MonoQueue::new();
        let mut seeded = vec![false; n];
        for i in 0..n {
            if !cleared[i] || !(compliance[i] > 0.0) {
                continue;
            }
            lat.for_26(i, |j, _| {
                if !cleared[j] && self.label[j] != NONE && !seeded[j] {
                    seeded[j] = true;
                    heap.push(Entry {
                        d: self.dist[j],
                        label: self.label[j],
                        voxel: j as u32,
                    });
                }
            });
        }
        for s in sources {
            self.offer(s.voxel as usize, s.dist as f64, s.label, &mut heap);
        }
        self.pops = propagate_nearest(grid, compliance, &mut self.dist, &mut self.label, &mut heap);
    }

    fn offer(&mut self, v: usize, d: f64, l: u32, heap: &mut MonoQueue) {
        if self.label[v] == NONE || better(d, l, self.dist[v], self.label[v]) {
            self.dist[v] = d;
            self.label[v] = l;
            heap.push(Entry {
                d,
                label: l,
                voxel: v as u32,
            });
        }
    }

    /// As a k = 1 field (f32).
    pub fn field(&self) -> DistanceField {
        let n = self.dist.len();
        let mut f = DistanceField::unreached(n, 1);
        for v in 0..n {
            if self.label[v] != NONE {
                f.distance[v] = self.dist[v] as f32;
                f.cell[v] = self.label[v];
            }
        }
        f.iterations = self.pops;
        f
    }
}
