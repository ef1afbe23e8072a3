//! Output files that never corrupt: every writer of the engine (report.json,
//! OBJ/PLY, MHD/RAW, PNG, VTK, bench files) goes through [`write_atomic`], which
//! writes a temporary file in the target's own directory, flushes it to disk and
//! renames it over the target. A run that fails or is killed midway therefore
//! leaves each output either as it was before or complete, never half written;
//! other files in the directory are untouched.
//!
//! ```
//! use std::io::Write;
//! let dir = std::env::temp_dir().join(format!("voxframe-io-doc-{}", std::process::id()));
//! voxframe::io::ensure_dir(&dir).unwrap();
//! let path = dir.join("hello.txt");
//! voxframe::io::write_atomic(&path, |w| writeln!(w, "hello")).unwrap();
//! assert_eq!(std::fs::read_to_string(&path).unwrap(), "hello\n");
//! // A path under a regular file is one line of error, not a panic.
//! assert!(voxframe::io::write_bytes(&path.join("x"), b"1").is_err());
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use crate::error::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

mod guard;
pub use guard::{is_input, protect};

/// Creates `dir` and its parents (a file in the way is a one-line error), and
/// removes the temporaries that killed runs left there.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(Error::io(dir, "exists and is not a directory"));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    sweep(dir);
    Ok(())
}

/// Removes `.<name>.<pid>-<k>.tmp` files of processes that no longer run
/// (where `/proc` tells); anything else, hidden or not, is left alone.
fn sweep(dir: &Path) {
    let proc = Path::new("/proc/self");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    if !proc.exists() {
        return;
    }
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let Some(stem) = name.strip_prefix('.').and_then(|s| s.strip_suffix(".tmp")) else {
            continue;
        };
        let Some((pid, k)) = stem.rsplit_once('.').and_then(|(_, t)| t.split_once('-')) else {
            continue;
        };
        let (Ok(pid), Ok(_)) = (pid.parse::<u32>(), k.parse::<u64>()) else {
            continue;
        };
        let gone = !Path::new(&format!("/proc/{pid}")).exists();
        if pid != std::process::id() && gone && e.path().is_file() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// A temporary name beside `path` (same directory, so the rename is atomic),
/// unique per process and call; hidden, so a listing of DIR does not show it.
fn temp_name(path: &Path) -> Result<PathBuf> {
    static N: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .ok_or_else(|| Error::io(path, "not a file name"))?;
    let k = N.fetch_add(1, Ordering::Relaxed);
    let tmp = format!(".{}.{}-{k}.tmp", name.to_string_lossy(), std::process::id());
    Ok(path.with_file_name(tmp))
}

/// Writes `path` through `fill` atomically: a temporary file in the same
/// directory, synced, then renamed over `path`. On any error the temporary file
/// is removed and `path` keeps its previous content.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    if is_input(path) {
        return Err(Error::io(
            path,
            "is an input of this run and is never overwritten: choose another output directory",
        ));
    }
    if path.is_dir() {
        return Err(Error::io(path, "is a directory, cannot write a file there"));
    }
    let tmp = temp_name(path)?;
    let res = (|| -> std::io::Result<()> {
        let f = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::new(f);
        fill(&mut w)?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// [`write_atomic`] of a byte slice.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}
