//! The headless benchmark of the paper's Sec. V-C: any policy, 300 trials per scenario and
//! density on parallel SUMO instances, success rate (S.R.) and completion time (C.T.) per cell,
//! written as `results.json`, `results.csv`, `trials.csv`, `results.md` and the S.R.–C.T. plot.
//! Each cell also reports its trials' mean discounted return under a training MDP's objective (the
//! objective audit), so that one sees which policy a training objective prefers. Generated
//! scenarios (`dqgat nets generate`) are also reported per family × density ([`families`]).

pub mod families;
pub mod journal;
pub mod plot;
pub mod results;
pub mod run;
pub mod sweep;

pub use families::FamilySummary;
pub use journal::Journal;
pub use results::{CellSummary, EvalResults, TrialRecord};
pub use run::{run, run_journaled};

use crate::env::{EnvConfig, Objective};
use crate::policy::PolicySpec;
use crate::scenario::{Density, Scenario};
use std::path::{Path, PathBuf};

/// A trial that times out is rerun with a fresh seed (the paper's "recount") up to this often.
pub const DEFAULT_MAX_RECOUNTS: u32 = 5;

/// Seeds of attempt `a` of trial `i` are `base + a·RECOUNT_STRIDE + i`: a function of the trial
/// alone, so results do not depend on which worker ran what.
pub const RECOUNT_STRIDE: u64 = 1_000_000;

/// Why an evaluation failed; every message is one line naming the problem and the fix.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A bad argument or input file, the message naming it and the fix.
    #[error("{0}")]
    Input(String),
    /// An env (SUMO) failed in a way the evaluator could not recount.
    #[error(transparent)]
    Env(#[from] crate::env::EnvError),
    /// The policy could not be built or refused the env (a bad name, model or observation).
    #[error(transparent)]
    Policy(#[from] crate::policy::PolicyError),
    /// A results file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A results folder given to `--compare` is missing or unreadable.
    #[error("cannot read the results in {path}: {reason}")]
    BadResults {
        /// The folder.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A plot could not be drawn or written.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}

impl EvalError {
    /// Bad arguments or files given by the user (exit status 2).
    pub fn is_input_error(&self) -> bool {
        matches!(self, EvalError::Input(_) | EvalError::BadResults { .. } | EvalError::Policy(_))
    }
}

/// A validated evaluation: everything resolved before any SUMO or tensor work.
#[derive(Debug, Clone)]
pub struct EvalPlan {
    /// The policy every trial drives with.
    pub policy: PolicySpec,
    /// The scenarios evaluated (the catalog's, checked).
    pub scenarios: Vec<Scenario>,
    /// The traffic densities evaluated.
    pub densities: Vec<Density>,
    /// Trials per scenario and density (the paper: 300).
    pub trials: u32,
    /// Trial t's first seed is `seed_base + t` (inside the evaluation range unless tuning).
    pub seed_base: u64,
    /// How often a trial whose SUMO jammed or failed is run again on a fresh seed.
    pub max_recounts: u32,
    /// Parallel envs (each its own SUMO).
    pub jobs: usize,
    /// The env every trial runs in (a dqgat model's observation spec included).
    pub env: EnvConfig,
    /// The training objective every trial's discounted return is computed under.
    pub objective: Objective,
    /// Where `objective` came from (a config file, or the paper's MDP), for the results.
    pub objective_from: String,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// The policy's name in results and tables instead of its own (`il-conser` for an imitation
    /// model that runs as `dqgat`).
    pub name: Option<String>,
}

impl EvalPlan {
    /// The name results carry: `name`, else the policy's own (`dqgat`, `constant:40`).
    pub fn policy_name(&self) -> String {
        self.name.clone().unwrap_or_else(|| self.policy.name())
    }

    /// The seed of attempt `attempt` of trial `trial`.
    pub fn seed(&self, trial: u32, attempt: u32) -> u64 {
        self.seed_base + attempt as u64 * RECOUNT_STRIDE + trial as u64
    }

    /// Whether `record` is one of the plan's trials (its scenario, density and index).
    pub fn has_trial(&self, record: &TrialRecord) -> bool {
        record.trial < self.trials
            && self.densities.contains(&record.density)
            && self.scenarios.iter().any(|s| s.name == record.scenario)
    }

    /// Whether every seed the plan can use lies in the evaluation range.
    pub fn uses_evaluation_seeds(&self) -> bool {
        let span = (self.max_recounts as u64 + 1) * RECOUNT_STRIDE;
        crate::env::seeds::is_evaluation(self.seed_base, span)
    }

    /// Checks the numbers (the CLI has checked names and paths).
    pub fn validate(&self) -> Result<(), EvalError> {
        let bad = |m: String| Err(EvalError::Input(m));
        if self.trials == 0 || self.trials as u64 > RECOUNT_STRIDE {
            return bad(format!("--trials must be in 1..={RECOUNT_STRIDE}, got {}", self.trials));
        }
        if self.jobs == 0 {
            return bad("--jobs must be at least 1".into());
        }
        if self.scenarios.is_empty() || self.densities.is_empty() {
            return bad("no scenario or no traffic density to evaluate".into());
        }
        if self.seed_base.checked_add((self.max_recounts as u64 + 1) * RECOUNT_STRIDE).is_none() {
            return bad(format!("--seed-base {} is too large", self.seed_base));
        }
        Ok(())
    }
}

/// The objective the trials are audited against, where it came from, and a note when a dqgat
/// model's own objective is unknown. `file` (`--objective`) wins; else a dqgat model's own
/// training config (`config.toml` in its checkpoint folder), so that its trials are scored by
/// what it was trained for; else the paper's MDP.
pub fn audit_objective(
    policy: &PolicySpec,
    file: Option<&Path>,
) -> Result<(Objective, String, Option<String>), EvalError> {
    if let Some(path) = file {
        return Ok((load_objective(path, "--objective")?, path.display().to_string(), None));
    }
    let paper = || (Objective::default(), "the paper's MDP".to_string());
    let PolicySpec::Dqgat { model, .. } = policy else {
        let (objective, from) = paper();
        return Ok((objective, from, None));
    };
    let config = model.join(crate::train::checkpoint::CONFIG);
    if !config.is_file() {
        let (objective, from) = paper();
        let note = format!(
            "{} has no {}: auditing against the paper's MDP (pass --objective CONFIG for the model's own)",
            model.display(),
            crate::train::checkpoint::CONFIG
        );
        return Ok((objective, from, Some(note)));
    }
    Ok((load_objective(&config, "the model's training config")?, config.display().to_string(), None))
}

/// A training config's objective, or a one-line input error naming the file.
fn load_objective(path: &Path, what: &str) -> Result<Objective, EvalError> {
    match crate::train::TrainConfig::load(path) {
        Ok(config) => Ok(config.objective()),
        Err(e) => Err(EvalError::Input(format!("{what}: {e}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::precision::Precision;
    use crate::policy::default_model;

    fn config(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name)
    }

    #[test]
    fn the_audit_objective_is_the_flags_else_the_models_else_the_papers() {
        let (o, from, note) = audit_objective(&PolicySpec::Sumo, None).unwrap();
        assert_eq!((o, from.as_str(), note), (Objective::default(), "the paper's MDP", None));
        let cpu = config("cpu.toml");
        let expected = crate::train::TrainConfig::load(&cpu).unwrap().objective();
        let (o, from, _) = audit_objective(&PolicySpec::Random, Some(&cpu)).unwrap();
        assert_eq!((o, from), (expected, cpu.display().to_string()));

        let model = tempfile::tempdir().unwrap();
        let dqgat = PolicySpec::Dqgat { model: model.path().to_path_buf(), precision: Precision::Fp32 };
        let (o, _, note) = audit_objective(&dqgat, None).unwrap();
        assert_eq!(o, Objective::default());
        assert!(note.unwrap().contains("has no config.toml"));
        let own = "[learner]\ngamma = 0.9\n\n[mdp]\ndecision_steps = 5\n";
        std::fs::write(model.path().join(crate::train::checkpoint::CONFIG), own).unwrap();
        let (o, _, note) = audit_objective(&dqgat, None).unwrap();
        assert_eq!((o.gamma, o.decision_steps, note), (0.9, 5, None));
        let (o, ..) = audit_objective(&dqgat, Some(&config("paper.toml"))).unwrap();
        assert_eq!(o, Objective::default(), "--objective wins over the model's own");

        let shipped = PolicySpec::Dqgat { model: default_model().unwrap(), precision: Precision::Fp32 };
        let (_, from, note) = audit_objective(&shipped, None).unwrap();
        assert!(from.ends_with("config.toml") && note.is_none(), "{from}");
    }

    #[test]
    fn a_bad_objective_file_is_an_input_error_naming_it() {
        let e = audit_objective(&PolicySpec::Sumo, Some(Path::new("/nonexistent/o.toml"))).unwrap_err();
        assert!(e.is_input_error() && e.to_string().contains("/nonexistent/o.toml"), "{e}");
        let bad = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(bad.path(), "[learner]\ngama = 0.9\n").unwrap();
        let e = audit_objective(&PolicySpec::Sumo, Some(bad.path())).unwrap_err();
        assert!(e.is_input_error() && e.to_string().contains("gama") && !e.to_string().contains('\n'), "{e}");
    }
}
