//! A voxel's projected stiffness inside a coarse cell, `Qᵀ K_v Q`, memoised
//! per (element kind, cell size, offset in the cell, λ, μ, h). Why: the
//! projection depends only on where the voxel sits in its cell and on its
//! material, and re-projecting every voxel was 46 % of a hexfem cut's model
//! update (`perf`, the 96k-voxel bench block at level 3: 20 cells of 512
//! voxels re-condensed per cut), and of every build and probe recovery. The
//! memo returns the very matrix the direct computation gives, bit for bit:
//! an algebraically equal `h (λ Qᵀ K_λ Q + μ Qᵀ K_μ Q)` differs in rounding,
//! and the modes' condensation (`coarse::condense_modes`, a pivot test
//! relative to the diagonal) is not robust to that: it moved a level-1
//! block's compression by 35 % (`fem_topology`).

use super::coarse::CoarseElement;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// (kind, n, offset, λ, μ, h bits).
type Key = (CoarseElement, usize, [usize; 3], u64, u64, u64);

/// Entries kept at most (14 KB each at 14 local columns): past it, the
/// projection is computed and not stored.
const MAX_ENTRIES: usize = 4096;

/// The memoised `compute()` for `key`.
pub(crate) fn projected(
    kind: CoarseElement,
    n: usize,
    o: [usize; 3],
    lame_h: [f64; 3],
    compute: impl FnOnce() -> Vec<f64>,
) -> Arc<Vec<f64>> {
    static CACHE: OnceLock<Mutex<HashMap<Key, Arc<Vec<f64>>>>> = OnceLock::new();
    let key = (
        kind,
        n,
        o,
        lame_h[0].to_bits(),
        lame_h[1].to_bits(),
        lame_h[2].to_bits(),
    );
    memoised(
        CACHE.get_or_init(Default::default),
        MAX_ENTRIES,
        key,
        compute,
    )
}

/// `cache[key]`, else `compute()`, stored while the cache holds under `max`
/// entries (the lock is not held while computing).
pub(crate) fn memoised<K: std::hash::Hash + Eq, V>(
    cache: &Mutex<HashMap<K, Arc<V>>>,
    max: usize,
    key: K,
    compute: impl FnOnce() -> V,
) -> Arc<V> {
    if let Some(k) = cache.lock().unwrap().get(&key) {
        return k.clone();
    }
    let k = Arc::new(compute());
    let mut c = cache.lock().unwrap();
    if c.len() < max {
        c.entry(key).or_insert(k).clone()
    } else {
        k
    }
}
