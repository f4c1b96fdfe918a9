//! The headless benchmark of the paper's Sec. V-C: any policy, 300 trials per scenario and
//! density on parallel SUMO instances, success rate (S.R.) and completion time (C.T.) per cell,
//! written as `results.json`, `results.csv`, `trials.csv`, `results.md` and the S.R.–C.T. plot.
//! Each cell also reports its trials' mean discounted return under a training MDP's objective (the
//! objective audit), so that one sees which policy a training objective prefers.

pub mod plot;
pub mod results;
pub mod run;

pub use results::{CellSummary, EvalResults, TrialRecord};
pub use run::run;

use crate::agent::policy::Precision;
use crate::env::{Constant, EnvConfig, FsmTtc, FsmTtcConfig, Objective, Policy, Random, SumoDriver};
use crate::scenario::{Density, Scenario};
use std::path::{Path, PathBuf};

/// A trial that times out is rerun with a fresh seed (the paper's "recount") up to this often.
pub const DEFAULT_MAX_RECOUNTS: u32 = 5;

/// Seeds of attempt `a` of trial `i` are `base + a·RECOUNT_STRIDE + i`: a function of the trial
/// alone, so results do not depend on which worker ran what.
pub const RECOUNT_STRIDE: u64 = 1_000_000;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Env(#[from] crate::env::EnvError),
    #[error(transparent)]
    Agent(#[from] crate::agent::AgentError),
    #[error("cannot write {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("cannot read the results in {path}: {reason}")]
    BadResults { path: PathBuf, reason: String },
    #[error("cannot draw {path}: {reason}")]
    Plot { path: PathBuf, reason: String },
}

impl EvalError {
    /// Bad arguments or files given by the user (exit status 2).
    pub fn is_input_error(&self) -> bool {
        matches!(self, EvalError::Input(_) | EvalError::BadResults { .. } | EvalError::Agent(_))
    }
}

/// A policy as named on the command line.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicySpec {
    FsmTtc(FsmTtcConfig),
    Sumo,
    Constant(f64),
    Random,
    /// A trained network from a checkpoint directory.
    Dqgat {
        model: PathBuf,
        precision: Precision,
    },
}

/// The policies `--policy` accepts, for error messages.
pub const POLICY_NAMES: &str = "fsm-ttc, sumo, constant:V (V in km/h), random, dqgat";

impl PolicySpec {
    /// `fsm-ttc`, `sumo`, `constant:40`, `random` or `dqgat` (with `model`).
    pub fn parse(name: &str, model: Option<PathBuf>, fsm: FsmTtcConfig) -> Result<PolicySpec, EvalError> {
        let spec = match name {
            "fsm-ttc" => PolicySpec::FsmTtc(fsm),
            "sumo" => PolicySpec::Sumo,
            "random" => PolicySpec::Random,
            "dqgat" => {
                let model = match &model {
                    Some(m) => m.clone(),
                    None => default_model()?,
                };
                PolicySpec::Dqgat { model, precision: Precision::Fp32 }
            }
            other => match other.strip_prefix("constant:").map(str::parse::<f64>) {
                Some(Ok(v)) => PolicySpec::Constant(v),
                _ => return Err(EvalError::Input(format!("unknown policy `{other}`: choose from {POLICY_NAMES}"))),
            },
        };
        if model.is_some() && !matches!(spec, PolicySpec::Dqgat { .. }) {
            return Err(EvalError::Input(format!("--model is only for --policy dqgat, not `{name}`")));
        }
        Ok(spec)
    }

    /// The network's arithmetic (`--precision`); only a dqgat policy has one.
    pub fn with_precision(self, precision: Precision) -> Result<PolicySpec, EvalError> {
        match self {
            PolicySpec::Dqgat { model, .. } => Ok(PolicySpec::Dqgat { model, precision }),
            other if precision == Precision::Fp32 => Ok(other),
            other => Err(EvalError::Input(format!("--precision is only for --policy dqgat, not `{}`", other.name()))),
        }
    }

    /// The env settings the policy needs (a network fixes the BEV's resolution).
    pub fn env_config(&self) -> Result<EnvConfig, EvalError> {
        let config = EnvConfig::default();
        match self {
            PolicySpec::Dqgat { model, .. } => dqgat_env(model, config),
            _ => Ok(config),
        }
    }

    /// A fresh policy (one per worker).
    pub fn build(&self, env: &EnvConfig) -> Result<Box<dyn Policy>, EvalError> {
        Ok(match self {
            PolicySpec::FsmTtc(c) => Box::new(FsmTtc::new(c.clone(), &env.actions_kmh)),
            PolicySpec::Sumo => Box::new(SumoDriver),
            PolicySpec::Constant(v) => Box::new(Constant::new(*v, &env.actions_kmh).map_err(EvalError::Input)?),
            PolicySpec::Random => Box::new(Random::new(env.actions_kmh.len())),
            PolicySpec::Dqgat { model, precision } => dqgat_policy(model, *precision, env)?,
        })
    }

    /// The name results carry (`constant:40`, `dqgat`).
    pub fn name(&self) -> String {
        match self {
            PolicySpec::FsmTtc(_) => "fsm-ttc".into(),
            PolicySpec::Sumo => "sumo".into(),
            PolicySpec::Constant(v) => format!("constant:{v}"),
            PolicySpec::Random => "random".into(),
            PolicySpec::Dqgat { .. } => "dqgat".into(),
        }
    }
}

/// The folder of the model shipped in `models/`, the default of `--policy dqgat`.
pub const DEFAULT_MODEL: &str = "models/dqgat-cpu";

/// The model `--policy dqgat` uses without `--model`: the first of [`default_model_candidates`]
/// that exists, as an absolute path (so results say which one ran); else an input error naming
/// every path tried and the fix.
pub fn default_model() -> Result<PathBuf, EvalError> {
    let tried = crate::data::candidates_here(DEFAULT_MODEL);
    match tried.iter().find(|p| p.is_dir()) {
        Some(found) => Ok(std::fs::canonicalize(found).unwrap_or_else(|_| found.clone())),
        None => {
            let cwd = std::env::current_dir().unwrap_or_default();
            let list: Vec<String> = tried.iter().map(|p| cwd.join(p).display().to_string()).collect();
            Err(EvalError::Input(format!(
                "no default model: none of {} exists; pass --model DIR (a checkpoint folder or a training run's --out)",
                list.join(", ")
            )))
        }
    }
}

/// Where the default model may be, in order ([`crate::data::candidates`]).
pub fn default_model_candidates(exe: Option<&Path>, cargo: Option<&Path>) -> Vec<PathBuf> {
    crate::data::candidates(DEFAULT_MODEL, exe, cargo)
}

/// A validated evaluation: everything resolved before any SUMO or tensor work.
#[derive(Debug, Clone)]
pub struct EvalPlan {
    pub policy: PolicySpec,
    pub scenarios: Vec<Scenario>,
    pub densities: Vec<Density>,
    pub trials: u32,
    pub seed_base: u64,
    pub max_recounts: u32,
    pub jobs: usize,
    pub env: EnvConfig,
    /// The training objective every trial's discounted return is computed under.
    pub objective: Objective,
    /// Where `objective` came from (a config file, or the paper's MDP), for the results.
    pub objective_from: String,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

impl EvalPlan {
    /// The seed of attempt `attempt` of trial `trial`.
    pub fn seed(&self, trial: u32, attempt: u32) -> u64 {
        self.seed_base + attempt as u64 * RECOUNT_STRIDE + trial as u64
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

/// The env a trained model drives: the observation spec it was trained on (its manifest's record).
fn dqgat_env(model: &std::path::Path, mut config: EnvConfig) -> Result<EnvConfig, EvalError> {
    config.observation = crate::agent::policy::model_observation_spec(model)?;
    Ok(config)
}

/// The model's greedy policy, checked against the env it will see.
fn dqgat_policy(model: &std::path::Path, precision: Precision, env: &EnvConfig) -> Result<Box<dyn Policy>, EvalError> {
    let policy = crate::agent::policy::QPolicy::load_in(model, precision)?;
    policy.check_env(&env.observation, env.actions_kmh.len())?;
    match model_decision_steps(model)? {
        1 => Ok(Box::new(policy)),
        k => Ok(Box::new(crate::env::Hold::new(Box::new(policy), k))),
    }
}

/// How often the model in `model` was trained to decide (`mdp.decision_steps` of the
/// `config.toml` beside its weights; 1 without one): it drives holding each choice that long.
pub fn model_decision_steps(model: &Path) -> Result<u32, EvalError> {
    let config = model.join(crate::train::checkpoint::CONFIG);
    if !config.is_file() {
        return Ok(1);
    }
    let cfg = crate::train::TrainConfig::load(&config)
        .map_err(|e| EvalError::Input(format!("the model's training config: {e}")))?;
    Ok(cfg.mdp.decision_steps.max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn the_default_model_is_looked_for_here_then_beside_the_binary_then_in_cargos_checkout() {
        let exe = Path::new("/opt/dqgat/bin/dqgat");
        let tried = default_model_candidates(Some(exe), Some(Path::new("/src/dqgat")));
        let expected = [
            "models/dqgat-cpu",
            "/opt/dqgat/bin/../share/dqgat/models/dqgat-cpu",
            "/opt/dqgat/bin/models/dqgat-cpu",
            "/src/dqgat/models/dqgat-cpu",
        ];
        assert_eq!(tried, expected.map(PathBuf::from));
        // A binary run by itself (no cargo) never looks into the checkout it was built from.
        let alone = default_model_candidates(Some(exe), None);
        assert!(alone.iter().all(|p| !p.starts_with(env!("CARGO_MANIFEST_DIR"))), "{alone:?}");
        assert_eq!(alone.len(), 3);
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
