//! `[options]`: hierarchical training over trained low-level policies (H-REIL, Cao et al. 2020;
//! the paper's Sec. V-B baseline). The network `dqgat train` learns then chooses, every decision,
//! which of these models drives, not a target speed: its actions are the options, the chosen
//! model picks the target speed from the same observation, and the replay stores the option.

use super::config::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The most options a high-level network may choose from.
pub const MAX_OPTIONS: usize = 8;

/// The low-level models a hierarchical run chooses between.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptionsConfig {
    /// Model folders (e.g. `models/il-conser` from `dqgat imitate`), option i = `models[i]`. A
    /// relative path is looked for where the default model is: the current folder, beside the
    /// binary, then cargo's checkout; it is kept as written in the resolved config, so a model
    /// folder trained on shipped options runs on any checkout.
    pub models: Vec<String>,
}

impl OptionsConfig {
    /// Checks the count (2 to [`MAX_OPTIONS`]) before anything is read.
    pub fn check(&self) -> Result<(), ConfigError> {
        let n = self.models.len();
        if !(2..=MAX_OPTIONS).contains(&n) {
            return Err(ConfigError(format!(
                "key `options.models`: must name 2 to {MAX_OPTIONS} model folders to choose between, got {n}"
            )));
        }
        Ok(())
    }

    /// Every option's model folder, found (absolute), or a one-line error naming the entry, every
    /// path tried and the fix.
    pub fn resolve(&self) -> Result<Vec<PathBuf>, ConfigError> {
        self.models.iter().enumerate().map(|(i, m)| resolve_model(i, m)).collect()
    }
}

/// `options.models[i]`: an absolute folder as is, a relative one at the first of
/// [`crate::data::candidates_here`] that holds a model manifest.
fn resolve_model(i: usize, model: &str) -> Result<PathBuf, ConfigError> {
    let given = Path::new(model);
    let tried: Vec<PathBuf> =
        if given.is_absolute() { vec![given.to_path_buf()] } else { crate::data::candidates_here(model) };
    let manifest = crate::agent::checkpoint::MANIFEST;
    match tried.iter().find(|p| p.join(manifest).is_file()) {
        Some(found) => Ok(std::fs::canonicalize(found).unwrap_or_else(|_| found.clone())),
        None => {
            let cwd = std::env::current_dir().unwrap_or_default();
            let list: Vec<String> = tried.iter().map(|p| cwd.join(p).display().to_string()).collect();
            Err(ConfigError(format!(
                "key `options.models[{i}]`: no model `{model}` ({manifest} in none of {}); train one with `dqgat imitate` or name its folder",
                list.join(", ")
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_need_two_to_eight_models_and_a_missing_one_names_every_path_tried() {
        let one = OptionsConfig { models: vec!["models/il-aggr".into()] };
        assert!(one.check().unwrap_err().0.contains("2 to 8 model folders"), "{:?}", one.check());
        let two = OptionsConfig { models: vec!["models/il-conser".into(), "/no/such/model".into()] };
        two.check().unwrap();
        let e = two.resolve().unwrap_err().0;
        assert!(e.starts_with("key `options.models[1]`: no model `/no/such/model`"), "{e}");
        assert!(e.contains("/no/such/model/checkpoint.json") || e.contains("/no/such/model"), "{e}");
        assert!(e.contains("dqgat imitate") && !e.contains('\n'), "{e}");
        // Relative names are found through the data candidates: the checkout's models here.
        let shipped = OptionsConfig { models: vec!["models/il-conser".into(), "models/il-aggr".into()] };
        let found = shipped.resolve().unwrap();
        assert!(found.iter().all(|p| p.is_absolute() && p.join("online.safetensors").is_file()), "{found:?}");
    }
}
