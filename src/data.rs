//! Where dqgat's data (the scenario catalog `sumo-nets/` with its `routes/`, the default model) is
//! for a binary that may run from a checkout, from `cargo run`, installed elsewhere, or copied
//! alone anywhere: the places on disk first ([`candidates`]), then the copy built into the binary
//! ([`FILES`]: the catalog and the default model's inference files, about 1.7 MB), unpacked once
//! into a cache folder because SUMO reads nets from files.

use std::io;
use std::path::{Path, PathBuf};

include!(concat!(env!("OUT_DIR"), "/embedded_files.rs"));

/// How a data folder was found, for the lines that say which one a command used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// `$DQGAT_CATALOG`.
    Environment,
    /// The working directory (a checkout).
    WorkingDirectory,
    /// Installed with the binary (`<prefix>/share/dqgat`, or beside it).
    Installed,
    /// The checkout of `cargo run` / `cargo test` (`CARGO_MANIFEST_DIR`).
    SourceTree,
    /// The copy built into the binary, unpacked to the cache.
    Embedded,
}

impl Origin {
    /// A few words for messages: `the working directory's`, `embedded in the binary`.
    pub fn describe(self) -> &'static str {
        match self {
            Origin::Environment => "from $DQGAT_CATALOG",
            Origin::WorkingDirectory => "the working directory's",
            Origin::Installed => "installed with the binary",
            Origin::SourceTree => "the source tree's (CARGO_MANIFEST_DIR)",
            Origin::Embedded => "embedded in the binary",
        }
    }
}

/// A data folder and how it was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Found {
    /// The folder.
    pub path: PathBuf,
    /// Where it came from.
    pub origin: Origin,
}

/// Where `rel` (`models/dqgat-cpu`, `sumo-nets`) may be, in order: the working directory (a
/// checkout), then the data installed with the binary `exe` (`<prefix>/bin/dqgat` beside
/// `<prefix>/share/dqgat/<rel>`, or an unpacked folder holding `dqgat` and `<rel>`), then the
/// checkout of `cargo`, the `CARGO_MANIFEST_DIR` that `cargo run` and `cargo test` set in the
/// environment of what they run. That last one is read at run time, not compiled in (`env!`): a
/// binary copied or installed elsewhere then never uses its builder's checkout unasked, while
/// `cargo run` from a subfolder of the checkout still finds the checkout's data.
pub fn candidates(rel: &str, exe: Option<&Path>, cargo: Option<&Path>) -> Vec<PathBuf> {
    candidates_with_origin(rel, exe, cargo).into_iter().map(|(p, _)| p).collect()
}

fn candidates_with_origin(rel: &str, exe: Option<&Path>, cargo: Option<&Path>) -> Vec<(PathBuf, Origin)> {
    let mut v = vec![(PathBuf::from(rel), Origin::WorkingDirectory)];
    if let Some(bin) = exe.and_then(Path::parent) {
        v.push((bin.join("../share/dqgat").join(rel), Origin::Installed));
        v.push((bin.join(rel), Origin::Installed));
    }
    if let Some(root) = cargo {
        v.push((root.join(rel), Origin::SourceTree));
    }
    v
}

/// [`candidates`] for this process.
pub fn candidates_here(rel: &str) -> Vec<PathBuf> {
    candidates_with_origin_here(rel).into_iter().map(|(p, _)| p).collect()
}

fn candidates_with_origin_here(rel: &str) -> Vec<(PathBuf, Origin)> {
    let exe = std::env::current_exe().ok();
    let cargo = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from);
    candidates_with_origin(rel, exe.as_deref(), cargo.as_deref())
}

/// The first of [`candidates_here`] that is a folder.
pub fn on_disk(rel: &str) -> Option<Found> {
    candidates_with_origin_here(rel).into_iter().find(|(p, _)| p.is_dir()).map(|(path, origin)| Found { path, origin })
}

/// Why no copy of a data folder could be used: every place tried on disk, and why the embedded
/// copy could not be unpacked (or that the binary has none of it).
#[derive(Debug)]
pub struct NotFound {
    /// The places on disk, absolute, in order.
    pub tried: Vec<PathBuf>,
    /// What went wrong with the embedded copy.
    pub embedded: String,
}

/// `rel` on disk ([`on_disk`]), else the embedded copy, unpacked to [`cache_dir`] on first use.
pub fn locate(rel: &str) -> Result<Found, NotFound> {
    if let Some(found) = on_disk(rel) {
        return Ok(found);
    }
    let cwd = std::env::current_dir().unwrap_or_default();
    let tried = candidates_here(rel).iter().map(|p| cwd.join(p)).collect();
    let prefix = format!("{rel}/");
    if !FILES.iter().any(|(name, _)| name.starts_with(&prefix)) {
        return Err(NotFound { tried, embedded: format!("the binary embeds no {rel}") });
    }
    match unpack() {
        Ok(root) => Ok(Found { path: root.join(rel), origin: Origin::Embedded }),
        Err(e) => Err(NotFound {
            tried,
            embedded: format!("cannot unpack the embedded copy to {}: {e}", cache_dir().display()),
        }),
    }
}

/// Where the embedded files are unpacked: `$XDG_CACHE_HOME/dqgat` (else `~/.cache/dqgat`, else
/// the temporary folder's `dqgat-cache`), one folder per content (`data-<version>-<hash>`), so two
/// builds never share one and an unchanged binary unpacks once.
pub fn cache_dir() -> PathBuf {
    let base = match (std::env::var_os("XDG_CACHE_HOME"), std::env::var_os("HOME")) {
        (Some(xdg), _) if !xdg.is_empty() => PathBuf::from(xdg).join("dqgat"),
        (_, Some(home)) if !home.is_empty() => PathBuf::from(home).join(".cache/dqgat"),
        _ => std::env::temp_dir().join("dqgat-cache"),
    };
    cache_dir_in(&base)
}

fn cache_dir_in(base: &Path) -> PathBuf {
    base.join(format!("data-{}-{:016x}", env!("CARGO_PKG_VERSION"), content_hash()))
}

/// FNV-1a over every embedded file's name and bytes (1.7 MB), computed once per process.
fn content_hash() -> u64 {
    static HASH: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *HASH.get_or_init(|| {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for (name, bytes) in FILES {
            for b in name.bytes().chain([0]).chain(bytes.iter().copied()) {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    })
}

/// The marker that an unpacked folder is whole (written last, before the folder is renamed into place).
const COMPLETE: &str = ".complete";

/// Unpacks [`FILES`] into [`cache_dir`] unless a whole copy is there, and returns the folder.
pub fn unpack() -> io::Result<PathBuf> {
    unpack_to(&cache_dir())
}

/// Unpacks [`FILES`] into `dir` unless a whole copy is there. The files go to a temporary folder
/// beside it that is renamed into place, so a reader never sees half a copy and two processes
/// unpacking at once both end with the same whole one.
fn unpack_to(dir: &Path) -> io::Result<PathBuf> {
    if dir.join(COMPLETE).is_file() {
        return Ok(dir.to_path_buf());
    }
    let parent = dir.parent().expect("the cache folder has a parent");
    std::fs::create_dir_all(parent)?;
    let tmp = tempfile::Builder::new().prefix(".unpacking-").tempdir_in(parent)?;
    for (name, bytes) in FILES {
        let path = tmp.path().join(name);
        std::fs::create_dir_all(path.parent().expect("a file's folder"))?;
        std::fs::write(path, bytes)?;
    }
    std::fs::write(tmp.path().join(COMPLETE), b"")?;
    let tmp = tmp.keep();
    if let Err(e) = std::fs::rename(&tmp, dir) {
        let _ = std::fs::remove_dir_all(&tmp);
        // Another process put its whole copy there first.
        if !dir.join(COMPLETE).is_file() {
            return Err(e);
        }
    }
    Ok(dir.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_binary_embeds_the_catalog_and_the_default_models_inference_files() {
        let names: Vec<&str> = FILES.iter().map(|(n, _)| *n).collect();
        for needed in
            ["sumo-nets/int-left/scenario.toml", "routes/intersection.toml", "models/dqgat-cpu/online.safetensors"]
        {
            assert!(names.contains(&needed), "{needed} not in {names:?}");
        }
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        for (name, bytes) in FILES {
            assert_eq!(std::fs::read(root.join(name)).unwrap(), *bytes, "{name} differs from the checkout's");
        }
    }

    #[test]
    fn unpacking_twice_gives_one_whole_copy_with_the_checkouts_bytes() {
        let cache = tempfile::tempdir().unwrap();
        let dir = cache_dir_in(cache.path());
        let first = unpack_to(&dir).unwrap();
        let again = unpack_to(&dir).unwrap();
        assert_eq!((&first, &again), (&dir, &dir));
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let routes = std::fs::read(first.join("routes/intersection.toml")).unwrap();
        assert_eq!(routes, std::fs::read(root.join("routes/intersection.toml")).unwrap());
        let left: Vec<_> = std::fs::read_dir(cache.path()).unwrap().flatten().map(|e| e.file_name()).collect();
        assert_eq!(left.len(), 1, "no temporary folder left: {left:?}");
        let catalog = crate::scenario::Catalog::load(&first.join("sumo-nets")).unwrap();
        assert_eq!(catalog.scenarios.len(), 6, "the unpacked catalog loads, its routes beside it");
    }

    #[test]
    fn a_cache_that_cannot_be_written_is_an_error_not_a_half_copy() {
        let file = tempfile::NamedTempFile::new().unwrap();
        assert!(unpack_to(&cache_dir_in(&file.path().join("dqgat"))).is_err());
    }
}
