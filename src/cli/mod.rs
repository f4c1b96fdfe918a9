//! Command handlers of the `dqgat` binary, grouped by subject.

pub mod average;
pub mod bench;
pub mod demo;
pub mod eval;
pub mod explain;
mod explain_roles;
pub mod generate;
pub mod imitate;
pub mod plot;
pub mod render;
pub mod scenarios;
pub mod train;

/// A bad argument or input file that only the binary checks (exit status 2, as the library's
/// input errors).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// `actors` with its count: `1 actor`, `6 actors`.
pub fn count(n: usize, noun: &str) -> String {
    format!("{n} {noun}{}", if n == 1 { "" } else { "s" })
}

/// `--catalog`'s help, the same on every command that reads scenarios.
pub const CATALOG_HELP: &str =
    "Scenario catalog directory: scenario folders with scenario.toml and nets, and their routes/ beside it \
     (default: $DQGAT_CATALOG, else ./sumo-nets, else the installed or source tree's, else the copy built into \
     the binary)";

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

/// The checkpoint folder `--model m` names: `m` itself when it holds a manifest, else a training
/// run's latest checkpoint; absolute, so that results say which folder ran. A path that is
/// neither stays as given, for the loader's one-line error.
pub fn model_folder(m: &std::path::Path) -> std::path::PathBuf {
    let dir = match m.join("checkpoint.json").is_file() {
        true => m.to_path_buf(),
        false => dqgat::train::checkpoint::resolve(m).unwrap_or_else(|_| m.to_path_buf()),
    };
    std::fs::canonicalize(&dir).unwrap_or(dir)
}

/// `dqgat --version`: dqgat's version and the SUMO it would run (SUMO_HOME first, then PATH).
pub fn version_text() -> String {
    let sumo = dqgat::traci::describe_sumo().unwrap_or_else(|e| format!("SUMO: {e}"));
    let home =
        std::env::var("SUMO_HOME").map(|h| format!("SUMO_HOME={h}")).unwrap_or_else(|_| "SUMO_HOME unset".into());
    let libsumo = match (dqgat::sim::Backend::Libsumo.check(), dqgat::traci::install::libsumo_dir()) {
        (Ok(()), Some(dir)) => format!("libsumo backend: {}/libsumocpp.so", dir.display()),
        (Ok(()), None) => "libsumo backend: DQGAT_LIBSUMO_SHIM".into(),
        (Err(e), _) => format!("libsumo backend unavailable: {e}"),
    };
    format!(
        "dqgat {}\n{sumo}, {home}\n{libsumo}\n{}\n{}",
        env!("CARGO_PKG_VERSION"),
        data_line("catalog", "sumo-nets", dqgat::scenario::default_catalog_on_disk().map_err(|e| e.to_string())),
        data_line(
            "default model",
            dqgat::policy::DEFAULT_MODEL,
            Ok(dqgat::data::on_disk(dqgat::policy::DEFAULT_MODEL))
        )
    )
}

/// Which copy of data folder `rel` a command would use (`on_disk`: the copy found on disk, if
/// any), without unpacking anything: `catalog: /src/dqgat/sumo-nets (the working directory's)`,
/// or the embedded copy and where it unpacks.
fn data_line(what: &str, rel: &str, on_disk: Result<Option<dqgat::data::Found>, String>) -> String {
    match on_disk {
        Ok(Some(found)) => format!("{what}: {} ({})", found.path.display(), found.origin.describe()),
        Ok(None) => format!(
            "{what}: embedded in the binary (unpacked to {} on first use)",
            dqgat::data::cache_dir().join(rel).display()
        ),
        Err(e) => format!("{what}: {e}"),
    }
}
