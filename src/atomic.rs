//! Files that matter are written whole or not at all, and stay written after a power cut: the
//! bytes go to a temporary file beside the target, which is flushed to disk (fsync), renamed over
//! the target, and then the folder itself is flushed so the rename survives a crash too. A kill or
//! a failed write at any moment leaves the previous file (or none) under the target's name, never
//! half a file. Every writer of results, checkpoints, configs and drawings goes through here.
//!
//! The temporary name is derived from the target's (`.tmp-<pid>-<n>-<file name>`): unique per
//! process and call, so two targets in one folder (`results.json`, `results.csv`) or two threads
//! never share one, hidden, and ending in the target's extension for encoders that pick the
//! format from the file name (PNG, SVG).

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The prefix of every temporary name, so leftovers of a killed writer can be recognised.
pub const TEMP_PREFIX: &str = ".tmp-";

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary path in `target`'s folder whose name is derived from `target`'s.
pub fn temp_path(target: &Path) -> PathBuf {
    let name = target.file_name().map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    folder_of(target).join(format!("{TEMP_PREFIX}{}-{n}-{name}", std::process::id()))
}

/// The folder a path lies in (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `contents` to `path` atomically and durably.
pub fn write(path: &Path, contents: &[u8]) -> io::Result<()> {
    write_with(path, |file| file.write_all(contents))
}

/// Writes `path` atomically and durably from `fill`, which writes into the (new, empty)
/// temporary file; if it fails, the temporary file is removed and `path` is untouched.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut File) -> io::Result<()>) -> io::Result<()> {
    let tmp = temp_path(path);
    let result = fill_new(&tmp, fill).and_then(|()| place(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Creates `tmp` (never an existing file), fills it and flushes it to disk.
fn fill_new(tmp: &Path, fill: impl FnOnce(&mut File) -> io::Result<()>) -> io::Result<()> {
    let mut file = File::options().write(true).create_new(true).open(tmp)?;
    fill(&mut file)?;
    file.sync_all()
}

/// Why [`write_via`] failed: the caller's writer, or the file system while placing its file.
#[derive(Debug)]
pub enum ViaError<E> {
    /// The caller's `fill` failed.
    Fill(E),
    /// Flushing or renaming the file failed.
    Io(io::Error),
}

/// For writers that take a path rather than a file (safetensors, image encoders): `fill` writes
/// the temporary path it is given, which is then flushed and renamed onto `path`. On failure the
/// temporary file is removed and `path` is untouched.
pub fn write_via<E>(path: &Path, fill: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), ViaError<E>> {
    let tmp = temp_path(path);
    let result = match fill(&tmp) {
        Err(e) => Err(ViaError::Fill(e)),
        Ok(()) => File::open(&tmp).and_then(|f| f.sync_all()).and_then(|()| place(&tmp, path)).map_err(ViaError::Io),
    };
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Moves the complete folder `tmp` to `dest`, which must not exist: every file in it and the
/// folder's own entries are flushed first, then it is renamed and the parent folder flushed. A
/// kill at any moment leaves either no `dest` or the whole of it.
pub fn publish_dir(tmp: &Path, dest: &Path) -> io::Result<()> {
    if dest.exists() {
        // rename(2) would replace an empty folder and fail on a full one: never replace here.
        return Err(io::Error::new(io::ErrorKind::AlreadyExists, format!("{} already exists", dest.display())));
    }
    for entry in std::fs::read_dir(tmp)? {
        let entry = entry?;
        if entry.file_type()?.is_file() {
            File::open(entry.path())?.sync_all()?;
        }
    }
    sync_dir(tmp)?;
    std::fs::rename(tmp, dest)?;
    sync_dir(folder_of(dest))
}

/// Renames the flushed `tmp` onto `path` and flushes the folder's entry.
fn place(tmp: &Path, path: &Path) -> io::Result<()> {
    std::fs::rename(tmp, path)?;
    sync_dir(folder_of(path))
}

/// Flushes a folder's entries (a rename or a new file in it) to disk.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn two_targets_in_one_folder_get_distinct_temporary_names() {
        // The old helper used `<stem>.tmp` for both: results.json and results.csv shared one.
        let dir = Path::new("/out");
        let (json, csv) = (temp_path(&dir.join("results.json")), temp_path(&dir.join("results.csv")));
        assert_ne!(json, csv);
        assert_ne!(temp_path(&dir.join("results.json")), json, "a second write of the same target: a fresh name");
        for (tmp, ext) in [(&json, "json"), (&csv, "csv")] {
            assert_eq!(tmp.parent(), Some(dir), "beside the target, so the rename stays on one file system");
            let name = tmp.file_name().unwrap().to_string_lossy();
            assert!(name.starts_with(TEMP_PREFIX) && name.contains(&std::process::id().to_string()), "{name}");
            assert_eq!(tmp.extension().unwrap(), ext, "encoders that go by the extension still work");
        }
        assert_eq!(temp_path(Path::new("results.json")).parent(), Some(Path::new(".")));
    }

    #[test]
    fn writes_replace_the_file_and_leave_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("results.json");
        write(&path, b"first").unwrap();
        write(&path, b"second").unwrap();
        write(&dir.path().join("results.csv"), b"a,b\n").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(names(dir.path()), ["results.csv", "results.json"]);
        let png = dir.path().join("plot.png");
        write_via(&png, |tmp| std::fs::write(tmp, b"png")).unwrap();
        assert_eq!(std::fs::read(&png).unwrap(), b"png");
        assert_eq!(names(dir.path()), ["plot.png", "results.csv", "results.json"]);
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_intact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("train.json");
        write(&path, b"old").unwrap();
        let err = write_with(&path, |f| {
            f.write_all(b"half of the n")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "disk full");
        let err = write_via(&path, |tmp| {
            std::fs::write(tmp, b"half")?;
            Err::<(), io::Error>(io::Error::other("encoder failed"))
        });
        assert!(matches!(err, Err(ViaError::Fill(e)) if e.to_string() == "encoder failed"));
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["train.json"], "no temporary file left behind");
        // A folder that does not exist: the error says so and nothing is created.
        let missing = dir.path().join("no-such-folder/results.json");
        assert_eq!(write(&missing, b"x").unwrap_err().kind(), io::ErrorKind::NotFound);
    }

    #[test]
    fn a_folder_is_published_whole_and_never_over_another() {
        let dir = tempfile::tempdir().unwrap();
        let tmp = temp_path(&dir.path().join("step-1"));
        std::fs::create_dir(&tmp).unwrap();
        std::fs::write(tmp.join("a"), b"a").unwrap();
        publish_dir(&tmp, &dir.path().join("step-1")).unwrap();
        assert_eq!(names(dir.path()), ["step-1"]);
        assert_eq!(std::fs::read(dir.path().join("step-1/a")).unwrap(), b"a");
        let again = temp_path(&dir.path().join("step-1"));
        std::fs::create_dir(&again).unwrap();
        let err = publish_dir(&again, &dir.path().join("step-1")).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(std::fs::read(dir.path().join("step-1/a")).unwrap(), b"a", "the existing folder is untouched");
    }
}
