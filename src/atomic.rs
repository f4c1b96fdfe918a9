//! Files that matter are written whole or not at all: a temporary file beside the target, then a
//! rename over it, so a crash never leaves half a file.

use std::path::Path;

/// Writes `contents` to `path` via `<path>.tmp` and a rename.
pub fn write(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}
