//! Where a SUMO installation keeps libsumo. Shared by build.rs (which includes this file to build a
//! shim per SUMO) and `traci::install` (which picks the shim at run time), so the two searches
//! cannot drift apart. Uses std only.

use std::path::{Path, PathBuf};

/// The installations to look in, first match wins: `$SUMO_HOME`, then Debian's `/usr`.
pub fn sumo_roots() -> Vec<PathBuf> {
    let mut roots: Vec<PathBuf> = std::env::var_os("SUMO_HOME").map(PathBuf::from).into_iter().collect();
    roots.push(PathBuf::from("/usr"));
    roots
}

/// `root`'s folder with `libsumocpp.so`, when `root` also has libsumo's headers
/// (`include/libsumo/libsumo.h`), canonical where it can be.
pub fn libsumo_lib_dir(root: &Path) -> Option<PathBuf> {
    if !root.join("include/libsumo/libsumo.h").is_file() {
        return None;
    }
    let libs = ["lib64", "lib", "lib/x86_64-linux-gnu", "lib/aarch64-linux-gnu"];
    let dir = libs.iter().map(|l| root.join(l)).find(|d| d.join("libsumocpp.so").is_file())?;
    Some(std::fs::canonicalize(&dir).unwrap_or(dir))
}
