//! Where dqgat's data (the scenario catalog `sumo-nets/`, the shipped `models/`) is for a binary
//! that may run from a checkout, from `cargo run`, or installed elsewhere.

use std::path::{Path, PathBuf};

/// Where `rel` (`models/dqgat-cpu`, `sumo-nets`) may be, in order: the working directory (a
/// checkout), then the data installed with the binary `exe` (`<prefix>/bin/dqgat` beside
/// `<prefix>/share/dqgat/<rel>`, or an unpacked folder holding `dqgat` and `<rel>`), then the
/// checkout of `cargo`, the `CARGO_MANIFEST_DIR` that `cargo run` and `cargo test` set in the
/// environment of what they run. That last one is read at run time, not compiled in (`env!`): a
/// binary copied or installed elsewhere then never uses its builder's checkout unasked, while
/// `cargo run` from a subfolder of the checkout still finds the checkout's data.
pub fn candidates(rel: &str, exe: Option<&Path>, cargo: Option<&Path>) -> Vec<PathBuf> {
    let mut v = vec![PathBuf::from(rel)];
    if let Some(bin) = exe.and_then(Path::parent) {
        v.push(bin.join("../share/dqgat").join(rel));
        v.push(bin.join(rel));
    }
    if let Some(root) = cargo {
        v.push(root.join(rel));
    }
    v
}

/// [`candidates`] for this process.
pub fn candidates_here(rel: &str) -> Vec<PathBuf> {
    let exe = std::env::current_exe().ok();
    let cargo = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from);
    candidates(rel, exe.as_deref(), cargo.as_deref())
}
