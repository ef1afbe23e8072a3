//! Parsers against hostile input (issue 18, item 2): property-based tests of the
//! scene TOML, MetaImage and OBJ/STL readers and of the voxelisation behind
//! them. The property each time: no panic, no hang, no allocation past the
//! memory budget (grids are capped by `max_voxels` before allocating); the
//! result is a valid value or a one-line error that names the file (and line
//! or key where there is one).
//!
//! Each property runs 10,000 cases; `VOXFRAME_PROPTEST_CASES=N` runs longer
//! campaigns. Inputs that ever failed are replayed first from
//! `tests/proptest-regressions/`, and the bugs found have unit tests in
//! `tests/props/regressions.rs`.

mod mesh;
mod mhd;
mod regressions;
mod scene;

use proptest::test_runner::{Config, FileFailurePersistence, TestCaseError};

/// 10,000 cases, or `VOXFRAME_PROPTEST_CASES`.
pub fn config() -> Config {
    let cases = std::env::var("VOXFRAME_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    Config {
        cases,
        max_shrink_iters: 4096,
        failure_persistence: Some(Box::new(FileFailurePersistence::SourceParallel(
            "proptest-regressions",
        ))),
        ..Config::default()
    }
}

/// The error is one line (no line break or carriage return) and names `name`.
pub fn one_line(e: &voxframe::Error, name: &str) -> Result<(), TestCaseError> {
    let s = e.to_string();
    if s.contains(['\n', '\r']) {
        return Err(TestCaseError::fail(format!("not one line: {s:?}")));
    }
    if !s.contains(name) {
        return Err(TestCaseError::fail(format!("does not name {name}: {s:?}")));
    }
    Ok(())
}

/// A scratch directory per test thread, reused across cases.
pub fn scratch(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "voxframe-props-{tag}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a fresh file (removing the old one first: truncating a file in place
/// makes ext4 flush it, 4 ms a case here).
pub fn put(path: &std::path::Path, bytes: &[u8]) {
    let _ = std::fs::remove_file(path);
    std::fs::write(path, bytes).unwrap();
}

/// Grids built in the property loops stay this small (voxels, margin included).
pub const BUDGET: usize = 4096;
