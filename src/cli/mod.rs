//! Command handlers of the `dqgat` binary, grouped by subject.

pub mod scenarios;

/// The single-threaded async runtime every SUMO-driving command runs on.
pub fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    use anyhow::Context;
    tokio::runtime::Builder::new_current_thread().enable_all().build().context("cannot start the async runtime")
}
