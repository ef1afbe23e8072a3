//! Inputs are never written: the files a run reads (scene, image, meshes) are
//! registered with [`protect`], and [`super::write_atomic`] refuses to replace
//! any of them, whatever path spells it (`--out` pointing at the input folder,
//! symbolic links, `..`).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

static PROTECTED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// `p` with its directory resolved (the file itself may not exist yet).
fn canonical(p: &Path) -> Option<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Some(c);
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Some(parent.canonicalize().ok()?.join(p.file_name()?))
}

/// Marks `inputs` as read-only for the rest of the process: writing any of
/// them is an error. Paths that do not exist are skipped.
pub fn protect<P: AsRef<Path>>(inputs: impl IntoIterator<Item = P>) {
    let mut list = PROTECTED.lock().unwrap_or_else(|e| e.into_inner());
    for p in inputs {
        if let Ok(c) = p.as_ref().canonicalize() {
            if !list.contains(&c) {
                list.push(c);
            }
        }
    }
}

/// True when `path` names a protected input.
pub fn is_input(path: &Path) -> bool {
    let list = PROTECTED.lock().unwrap_or_else(|e| e.into_inner());
    !list.is_empty() && canonical(path).is_some_and(|c| list.contains(&c))
}
