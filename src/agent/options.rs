//! [`OptionsPolicy`]: a hierarchical driver (H-REIL, Cao et al. 2020). A high-level Q-network
//! picks, per decision, which of several trained low-level models (e.g. IL-Conser and IL-Aggr
//! from `dqgat imitate`) drives; that model picks the target speed from the same observation.
//! Both levels act greedily, as [`QPolicy`] does.

use super::checkpoint;
use super::policy::QPolicy;
use super::precision::Precision;
use super::AgentError;
use crate::obs::ObservationSpec;
use std::path::{Path, PathBuf};

/// Checks, from its manifest alone (no tensors), that the model in `dir` can be option `i` of a
/// network observing `observation` in an env of `actions` target speeds.
pub fn check_option(i: usize, dir: &Path, observation: &ObservationSpec, actions: usize) -> Result<(), AgentError> {
    let manifest = checkpoint::read_manifest(dir)?;
    let what = format!("option {i} ({})", dir.display());
    manifest.observation.check_env(observation, &what).map_err(AgentError::Shape)?;
    if manifest.network.actions != actions as i64 {
        return Err(AgentError::Shape(format!(
            "{what} chooses from {} actions, the environment has {actions} target speeds",
            manifest.network.actions
        )));
    }
    Ok(())
}

/// A high-level network over low-level models.
#[derive(Debug)]
pub struct OptionsPolicy {
    high: QPolicy,
    options: Vec<QPolicy>,
    /// The option of the last decision (for traces).
    last: Option<usize>,
}

impl OptionsPolicy {
    /// Loads the high-level network in `high` and the models of `options` (option i =
    /// `options[i]`): the network must have one action per option, and every option must observe
    /// what it observes.
    pub fn load(high: &Path, options: &[PathBuf], precision: Precision) -> Result<OptionsPolicy, AgentError> {
        let high = QPolicy::load_in(high, precision)?;
        if high.actions() != options.len() {
            return Err(AgentError::Shape(format!(
                "the network in {} chooses from {} options, its config names {}",
                high.model_dir().display(),
                high.actions(),
                options.len()
            )));
        }
        let options = options.iter().map(|dir| QPolicy::load_in(dir, precision)).collect::<Result<Vec<_>, _>>()?;
        for (i, option) in options.iter().enumerate() {
            let what = format!("option {i} ({})", option.model_dir().display());
            option.observation_spec().check_env(high.observation_spec(), &what).map_err(AgentError::Shape)?;
        }
        Ok(OptionsPolicy { high, options, last: None })
    }

    /// Checks an env's observation and target speeds against both levels.
    pub fn check_env(&self, observation: &ObservationSpec, actions: usize) -> Result<(), AgentError> {
        self.high.check_env(observation, self.options.len())?;
        self.options.iter().try_for_each(|o| o.check_env(observation, actions))
    }

    /// The high-level network.
    pub fn high(&self) -> &QPolicy {
        &self.high
    }

    /// The option the high-level network picks and the target-speed action that option takes.
    pub fn decide(&self, obs: &crate::obs::Observation) -> Result<(usize, usize), AgentError> {
        let option = self.high.try_act(obs)?;
        Ok((option, self.options[option].try_act(obs)?))
    }
}

impl crate::env::Policy for OptionsPolicy {
    fn name(&self) -> String {
        "dqgat".into()
    }

    /// As [`QPolicy`]'s `act`: an observation that does not fit is an error naming the model folder.
    fn act(&mut self, observation: &crate::obs::Observation) -> Result<usize, crate::env::ActError> {
        let (option, action) = self
            .decide(observation)
            .map_err(|e| crate::env::ActError::new(format!("dqgat ({})", self.high.model_dir().display()), e))?;
        self.last = Some(option);
        Ok(action)
    }

    /// `option i (folder)` of the last decision.
    fn explain(&self) -> String {
        let Some(i) = self.last else { return String::new() };
        let name = self.options[i].model_dir().file_name().map(|n| n.to_string_lossy().into_owned());
        format!("option {i} ({})", name.unwrap_or_default())
    }
}
