//! Shared test helpers: a GPU when one can be had.
#![allow(dead_code)]

pub mod beam;
pub mod drop;

use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use voxframe::gpu::Gpu;

/// The test GPU plus a lock held for the test's duration: the GL backend has one
/// context per adapter and panics when threads wait on it too long, so GPU tests
/// of one binary take turns.
pub struct TestGpu {
    pub gpu: Arc<Gpu>,
    _lock: MutexGuard<'static, ()>,
}

impl std::ops::Deref for TestGpu {
    type Target = Gpu;
    fn deref(&self) -> &Gpu {
        &self.gpu
    }
}

/// The test GPU (honours WGPU_BACKEND). GPU-vs-CPU tests need an adapter: on a
/// machine without one they fail unless `VOXFRAME_ALLOW_NO_GPU=1`, so CI cannot
/// silently skip them.
pub fn gpu() -> Option<TestGpu> {
    static G: OnceLock<Option<Arc<Gpu>>> = OnceLock::new();
    static L: Mutex<()> = Mutex::new(());
    let lock = L.lock().unwrap_or_else(|e| e.into_inner());
    let g = G
        .get_or_init(|| match Gpu::new() {
            Ok(g) => {
                eprintln!("test adapter: {} ({:?})", g.info.name, g.info.backend);
                Some(Arc::new(g))
            }
            Err(e) => {
                if std::env::var("VOXFRAME_ALLOW_NO_GPU").as_deref() == Ok("1") {
                    eprintln!("no adapter ({e}); GPU test skipped");
                    None
                } else {
                    panic!("no GPU adapter: {e} (set VOXFRAME_ALLOW_NO_GPU=1 to skip)");
                }
            }
        })
        .clone()?;
    Some(TestGpu {
        gpu: g,
        _lock: lock,
    })
}

/// Deterministic pseudo-random numbers in [0, 1) (xorshift), no dependency.
pub struct Rng(pub u64);
impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A second device on the test adapter that binds at most `bytes` per storage
/// buffer, so small maps take the z-slab path (`voxframe::gpu::slab`). Taken
/// while holding `t`, so the test keeps its turn.
pub fn limited(t: &TestGpu, bytes: u64) -> Arc<Gpu> {
    let g = Gpu::with_binding_limit(Some(bytes)).expect("a binding-limited device");
    assert_eq!(g.info.name, t.gpu.info.name, "same adapter");
    assert_eq!(g.limits.max_storage_buffer_binding_size, bytes);
    Arc::new(g)
}
