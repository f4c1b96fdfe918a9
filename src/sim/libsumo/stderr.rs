//! Captures what SUMO writes to this process's stderr during one call (fd 2 pointed at a
//! temporary file, then restored).

use std::io::{Read, Seek, SeekFrom, Write};
use std::os::fd::AsRawFd;

/// Runs `f` with fd 2 redirected; returns its result and the text written meanwhile. Without a
/// temporary file or `dup`, `f` runs uncaptured (an empty text).
pub fn captured<R>(f: impl FnOnce() -> R) -> (R, String) {
    let Ok(mut file) = tempfile::tempfile() else {
        return (f(), String::new());
    };
    let _ = std::io::stderr().flush();
    // SAFETY: plain descriptor calls; fd 2 is restored before returning.
    let saved = unsafe { libc::dup(2) };
    // SAFETY: both descriptors are open (the file's, and fd 2 or the failed `saved`, checked).
    if saved < 0 || unsafe { libc::dup2(file.as_raw_fd(), 2) } < 0 {
        if saved >= 0 {
            // SAFETY: `saved` is the descriptor `dup` just returned, closed once.
            unsafe { libc::close(saved) };
        }
        return (f(), String::new());
    }
    let result = f();
    // SAFETY: as above; C stdio's buffers go to the file before fd 2 is switched back.
    unsafe {
        libc::fflush(std::ptr::null_mut());
        libc::dup2(saved, 2);
        libc::close(saved);
    }
    let mut text = String::new();
    let _ = file.seek(SeekFrom::Start(0)).and_then(|_| file.read_to_string(&mut text));
    (result, text)
}

/// Passes captured text on to stderr.
pub fn forward(text: &str) {
    if !text.is_empty() {
        let _ = std::io::stderr().write_all(text.as_bytes());
    }
}
