//! Scenarios as data: the catalog of SUMO nets and ego tasks (`sumo-nets/`), background traffic per
//! density (`routes/`), the SUMO command line for an episode, building nets with netconvert,
//! measuring traffic, and drawing nets.

pub mod build;
pub mod catalog;
pub mod conflict;
pub mod draw;
pub mod measure;
pub mod net;
pub mod sumo;
pub mod traffic;

pub use catalog::{Catalog, EgoTask, EgoVehicle, Scenario, ScenarioSet};
pub use net::Net;
pub use sumo::{EpisodeFiles, SumoOptions, TrafficDraw, EGO_ID};
pub use traffic::{Density, TrafficSpec};

use std::path::{Path, PathBuf};

/// Why a scenario, net or traffic file could not be used. Each names the file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: {message}", path.display())]
    Toml { path: PathBuf, message: String },
    #[error("{}: {message}", path.display())]
    Xml { path: PathBuf, message: String },
    #[error("{}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
    #[error("unknown scenario `{name}`: the catalog {} has {known}", dir.display())]
    Unknown { name: String, known: String, dir: PathBuf },
    #[error("netconvert failed on {}: {message}", path.display())]
    Netconvert { path: PathBuf, message: String },
    #[error("{0}")]
    Stale(String),
    #[error(transparent)]
    Traci(#[from] crate::traci::TraciError),
}

impl ScenarioError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        ScenarioError::Io { path: path.to_path_buf(), source }
    }

    pub(crate) fn toml(path: &Path, e: toml::de::Error) -> Self {
        // toml's message spans several lines (a source excerpt); keep the first, plus the line number.
        let line = e.span().map(|s| {
            1 + std::fs::read_to_string(path).map_or(0, |t| t[..s.start.min(t.len())].lines().count().saturating_sub(1))
        });
        let first = e.message().lines().next().unwrap_or("invalid TOML").to_string();
        let message = match line {
            Some(l) => format!("line {l}: {first}"),
            None => first,
        };
        ScenarioError::Toml { path: path.to_path_buf(), message }
    }

    /// Whether this is a problem with the user's input (a file or a name) rather than with SUMO:
    /// the CLI exits 2 for these.
    pub fn is_input_error(&self) -> bool {
        !matches!(self, ScenarioError::Traci(_) | ScenarioError::Netconvert { .. } | ScenarioError::Stale(_))
    }
}

/// The catalog directory: `$DQGAT_CATALOG`, else the first `sumo-nets` of
/// [`crate::data::candidates`] (the working directory, the data installed with the binary, the
/// checkout of `cargo run`), else `./sumo-nets` (whose absence the loader then reports).
pub fn default_catalog_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("DQGAT_CATALOG") {
        return PathBuf::from(dir);
    }
    let tried = crate::data::candidates_here("sumo-nets");
    tried.iter().find(|d| d.is_dir()).cloned().unwrap_or_else(|| PathBuf::from("sumo-nets"))
}
