//! Counts of what the GPU path costs the host: dispatches recorded, readbacks
//! and their bytes, buffer bytes created. Thread-local, because each driver of
//! a simulation (a run, a test) records and submits on its own thread: a
//! snapshot before and after a step gives that step's counts even while other
//! threads use the GPU.
//!
//! ```
//! use voxframe::gpu::counters;
//! let before = counters::snapshot();
//! // ... record and submit GPU work ...
//! let spent = counters::snapshot().since(&before);
//! assert_eq!(spent.dispatches, 0);
//! ```

use std::cell::Cell;

/// Running totals (or, after [`Counters::since`], a difference).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Compute dispatches recorded through [`super::kernel::dispatch`].
    pub dispatches: u64,
    /// Blocking readbacks through [`super::buffer::read`].
    pub readbacks: u64,
    pub bytes_read: u64,
    /// Bytes of buffers created through [`super::buffer`].
    pub bytes_allocated: u64,
}

impl Counters {
    /// What was counted between `earlier` and `self`.
    pub fn since(&self, earlier: &Counters) -> Counters {
        Counters {
            dispatches: self.dispatches - earlier.dispatches,
            readbacks: self.readbacks - earlier.readbacks,
            bytes_read: self.bytes_read - earlier.bytes_read,
            bytes_allocated: self.bytes_allocated - earlier.bytes_allocated,
        }
    }
}

thread_local! {
    static C: Cell<Counters> = const { Cell::new(Counters {
        dispatches: 0,
        readbacks: 0,
        bytes_read: 0,
        bytes_allocated: 0,
    }) };
}

fn bump(f: impl FnOnce(&mut Counters)) {
    C.with(|c| {
        let mut v = c.get();
        f(&mut v);
        c.set(v);
    });
}

/// This thread's totals so far.
pub fn snapshot() -> Counters {
    C.with(|c| c.get())
}

pub(crate) fn dispatched() {
    bump(|c| c.dispatches += 1);
}

pub(crate) fn read_back(bytes: u64) {
    bump(|c| {
        c.readbacks += 1;
        c.bytes_read += bytes;
    });
}

pub(crate) fn allocated(bytes: u64) {
    bump(|c| c.bytes_allocated += bytes);
}

/// Peak resident memory of this process in bytes (`VmHWM`), where the OS says.
pub fn peak_resident_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
