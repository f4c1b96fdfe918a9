//! Scenarios as data: the catalog of SUMO nets and ego tasks (`sumo-nets/`), background traffic per
//! density (`routes/`), the SUMO command line for an episode, building nets with netconvert,
//! measuring traffic, and drawing nets.

pub mod build;
pub mod catalog;
pub mod conflict;
pub mod draw;
pub mod generate;
pub mod measure;
pub mod net;
pub mod sheet;
pub mod sumo;
pub mod traffic;

pub use catalog::{Catalog, EgoTask, EgoVehicle, Origin, Scenario, ScenarioSet};
pub use net::Net;
pub use sumo::{EpisodeFiles, SumoOptions, TrafficDraw, EGO_ID};
pub use traffic::{Density, TrafficSpec};

use std::path::{Path, PathBuf};

/// Why a scenario, net or traffic file could not be used. Each names the file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why reading failed.
        source: std::io::Error,
    },
    /// A scenario or traffic file is not valid TOML or has fields of the wrong kind.
    #[error("{}: {message}", path.display())]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parser's first line, with the line number.
        message: String,
    },
    /// A SUMO net file is not well-formed XML or lacks what a net must have.
    #[error("{}: {message}", path.display())]
    Xml {
        /// The file.
        path: PathBuf,
        /// What is wrong, where.
        message: String,
    },
    /// A file parsed but does not fit the net or the rules (unknown edge, negative time, ...).
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file (or the catalog directory).
        path: PathBuf,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// No scenario of that name in the catalog.
    #[error("unknown scenario `{name}`: the catalog {} has {known}", dir.display())]
    Unknown {
        /// The name asked for.
        name: String,
        /// The catalog's scenario names, comma-separated.
        known: String,
        /// The catalog directory.
        dir: PathBuf,
    },
    /// `netconvert` could not build a net from its recipe.
    #[error("netconvert failed on {}: {message}", path.display())]
    Netconvert {
        /// The recipe (`*.netccfg`).
        path: PathBuf,
        /// Why it could not run, or its first error and where it is.
        message: String,
    },
    /// `dqgat nets build --check`: committed nets differ from what netconvert builds (which ones).
    #[error("{0}")]
    Stale(String),
    /// SUMO failed or refused a command while running a scenario (measuring its traffic, say).
    #[error(transparent)]
    Traci(#[from] crate::traci::TraciError),
    /// No `--catalog`, no `sumo-nets` folder where a checkout or an installed dqgat keeps it, and
    /// the copy embedded in the binary could not be unpacked.
    #[error(
        "no scenario catalog: none of {} is a folder, and {embedded}; pass --catalog DIR or set DQGAT_CATALOG=DIR",
        tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    NoCatalog {
        /// Every place looked in, as absolute paths, in order.
        tried: Vec<PathBuf>,
        /// Why the embedded copy could not be used.
        embedded: String,
    },
    /// `$DQGAT_CATALOG` names no folder.
    #[error("DQGAT_CATALOG={}: no such folder; point it at a scenario catalog or unset it for the default", .0.display())]
    BadCatalogEnv(PathBuf),
}

impl ScenarioError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        ScenarioError::Io { path: path.to_path_buf(), source }
    }

    pub(crate) fn toml(path: &Path, e: toml::de::Error) -> Self {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        ScenarioError::Toml { path: path.to_path_buf(), message: toml_message(&text, &e) }
    }

    /// Whether this is a problem with the user's input (a file or a name) rather than with SUMO:
    /// the CLI exits 2 for these.
    pub fn is_input_error(&self) -> bool {
        !matches!(self, ScenarioError::Traci(_) | ScenarioError::Netconvert { .. } | ScenarioError::Stale(_))
    }
}

/// A TOML error as one line: toml's message spans several lines (a source excerpt); keep the
/// first, with the line number in `text`.
pub(crate) fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let first = e.message().lines().next().unwrap_or("invalid TOML").to_string();
    match e.span() {
        Some(s) => format!("line {}: {first}", 1 + text[..s.start.min(text.len())].lines().count().saturating_sub(1)),
        None => first,
    }
}

/// The catalog directory: `$DQGAT_CATALOG`, else the first `sumo-nets` of
/// [`crate::data::candidates`] (the working directory, the data installed with the binary, the
/// checkout of `cargo run`), else the copy embedded in the binary ([`crate::data::locate`]), else
/// [`ScenarioError::NoCatalog`] naming every place tried and the fix.
pub fn default_catalog_dir() -> Result<PathBuf, ScenarioError> {
    default_catalog().map(|found| found.path)
}

/// [`default_catalog_dir`] and how it was found.
pub fn default_catalog() -> Result<crate::data::Found, ScenarioError> {
    if let Some(found) = catalog_from_env()? {
        return Ok(found);
    }
    crate::data::locate("sumo-nets").map_err(|e| ScenarioError::NoCatalog { tried: e.tried, embedded: e.embedded })
}

/// The default catalog if one is on disk (`$DQGAT_CATALOG` first), without unpacking the embedded
/// copy: `None` means the embedded one would be used (what `dqgat --version` reports).
pub fn default_catalog_on_disk() -> Result<Option<crate::data::Found>, ScenarioError> {
    Ok(catalog_from_env()?.or_else(|| crate::data::on_disk("sumo-nets")))
}

/// `$DQGAT_CATALOG`, when set: the folder it names, or an error if it names none.
fn catalog_from_env() -> Result<Option<crate::data::Found>, ScenarioError> {
    let Some(dir) = std::env::var_os("DQGAT_CATALOG").map(PathBuf::from) else { return Ok(None) };
    if !dir.is_dir() {
        return Err(ScenarioError::BadCatalogEnv(dir));
    }
    Ok(Some(crate::data::Found { path: dir, origin: crate::data::Origin::Environment }))
}
