//! Command handlers of the `dqgat` binary, grouped by subject.

pub mod eval;
pub mod plot;
pub mod render;
pub mod scenarios;
pub mod train;

/// The single-threaded async runtime every SUMO-driving command runs on.
pub fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    use anyhow::Context;
    tokio::runtime::Builder::new_current_thread().enable_all().build().context("cannot start the async runtime")
}

/// Written atomically and durably ([`dqgat::atomic`]), so a crash never leaves a half-written file.
pub fn write_atomically(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    use anyhow::Context;
    dqgat::atomic::write(path, text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))
}
