//! Voronoi kernels with recursive isosurface subdivisions (thesis §4.2.2, fig. 4.7).
//!
//! For frame `f` at voxel `p`, with `d_f` its compliance distance and `d_g` the
//! distance of the nearest *other* frame (both from the k-nearest field
//! `level 0`), the kernel is 1 at `f`, 0.5 on the cell border `d_f = d_g`, and 0 at
//! the neighbour frame. Isosurfaces are refined recursively: level 1 is the border
//! (value 1/2, midway between the frame, value 1, and the neighbour frame, value 0);
//! level `ℓ` adds the isosurfaces midway (in compliance distance) between the two
//! isosurfaces that bracket each voxel after level `ℓ−1` (3/4 and 1/4, then 7/8 …).
//! Each level is a k-nearest distance field propagated (same method as the frame
//! distance) from the voxels on either side of the level's isosurfaces, seeded
//! with half the difference of the two bracketing distances (first-order exact at
//! the crossing). The kernel value interpolates the two bracketing isosurfaces by
//! distance: `v = (v_hi·d_lo + v_lo·d_hi)/(d_lo + d_hi)`; below the lowest
//! positive isosurface it extrapolates linearly from the two lowest (as the
//! thesis does), which reaches 0 at the neighbour frame and stays 0 beyond it:
//! that is what keeps flesh on both sides of a bone (a point in compliance space)
//! from sharing frames.
//!
//! `subdivisions = 0` skips the isosurface fields: `v = d_g/(d_f + d_g)`, exact in
//! 1-D (eq. 4.3) between two frames but without the cut-off beyond the neighbour
//! frame. Memory: one k-slot field (8·k bytes/voxel) per level.

use crate::distance::{DistanceField, NONE};

/// Largest subdivision count (GPU binding budget: level fields + pins + output).
pub const MAX_SUBDIVISIONS: u32 = 4;

/// Bracket of label slot `s` at voxel `i` after `levels.len()` refinements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bracket {
    pub lo: f64,
    pub d_lo: f64,
    pub hi: f64,
    pub d_hi: f64,
    /// The isosurface just above `hi` (for extrapolation below the lowest one).
    pub above: f64,
    pub d_above: f64,
    /// Path of the bisection (1, then 2·id or 2·id+1 per level).
    pub id: u32,
}

/// Brackets voxel `i` between two known isosurfaces of the frame in slot `s`:
/// starting from the frame (value 1, distance `d_f`) and the nearest other frame
/// (value 0, `d_g`), each level's isosurface (midway between the two bracketing
/// ones) decides the side by `d_hi < d_lo`.
pub fn bracket(f0: &DistanceField, levels: &[DistanceField], i: usize, s: usize) -> Bracket {
    let k = f0.k;
    let f = f0.cell[i * k + s];
    let d_f = f0.distance[i * k + s] as f64;
    let d_g = (i * k..(i + 1) * k)
        .find(|&t| f0.cell[t] != NONE && f0.cell[t] != f)
        .map(|t| f0.distance[t] as f64)
        .unwrap_or(f64::INFINITY);
    let mut b = Bracket {
        lo: 0.0,
        d_lo: d_g,
        hi: 1.0,
        d_hi: d_f,
        above: 1.0,
        d_above: d_f,
        id: 1,
    };
    for lv in levels {
        let mid = 0.5 * (b.lo + b.hi);
        let dm = lv.of(i, f).map(|x| x as f64).unwrap_or(f64::INFINITY);
        if b.d_hi < b.d_lo {
            b.lo = mid;
            b.d_lo = dm;
            b.id = 2 * b.id + 1;
        } else {
            b.above = b.hi;
            b.d_above = b.d_hi;
            b.hi = mid;
            b.d_hi = dm;
            b.id *= 2;
        }
    }
    b
}

/// Kernel value of a bracket: interpolation between the two bracketing
/// isosurfaces; below the lowest positive one (`lo == 0`, with at least one
/// level) linear extrapolation from the two lowest, `v_hi − slope·d_hi`, clamped
/// to [0, 1] — zero at and beyond the neighbour frame (thesis §4.2.2).
pub fn evaluate(b: &Bracket, levels: usize) -> f64 {
    let v = if levels > 0 && b.lo == 0.0 {
        let gap = b.d_above - b.d_hi;
        if !b.d_hi.is_finite() {
            0.0
        } else if !(gap > 0.0) || !gap.is_finite() {
            if b.d_hi == 0.0 {
                b.hi
            } else {
                0.0
            }
        } else {
            b.hi - (b.above - b.hi) * b.d_hi / gap
        }
    } else {
        interpolate(b.lo, b.d_lo, b.hi, b.d_hi)
    };
    v.clamp(0.0, 1.0)
}

/// Interpolation between isosurfaces `lo` and `hi` by distance to each.
#[inline]
pub fn interpolate(lo: f64, dlo: f64, hi: f64, dhi: f64) -> f64 {
    match (dlo.is_finite(), dhi.is_finite()) {
        (false, true) => hi,
        (true, false) => lo,
        (false, false) => lo,
        (true, true) => {
            let s = dlo + dhi;
            if s > 0.0 {
                (hi * dlo + lo * dhi) / s
            } else {
                0.5 * (lo + hi)
            }
        }
    }
}

/// Unnormalised kernel values per slot of `f0` (CPU twin of the `kernel` entry of
/// `shaders/shape/weights.wgsl`); 0 in unused slots.
pub fn kernels_cpu(f0: &DistanceField, levels: &[DistanceField]) -> Vec<f32> {
    let k = f0.k;
    let n = f0.distance.len() / k;
    let mut out = vec![0.0f32; n * k];
    for i in 0..n {
        kernel_at(f0, levels, i, &mut out[i * k..(i + 1) * k]);
    }
    out
}

/// The kernels of voxel `i` into `out` (its `k` slots).
pub fn kernel_at(f0: &DistanceField, levels: &[DistanceField], i: usize, out: &mut [f32]) {
    let k = f0.k;
    out.fill(0.0);
    for s in 0..k {
        if f0.cell[i * k + s] == NONE {
            break;
        }
        out[s] = evaluate(&bracket(f0, levels, i, s), levels.len()) as f32;
    }
}
