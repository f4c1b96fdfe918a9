//! The policy registry: a policy as named on the command line (`fsm-ttc`, `sumo`, `constant:V`,
//! `random`, `dqgat`) resolved into a [`PolicySpec`], and one [`Policy`] built from it per worker.
//! `dqgat eval` and `dqgat render` both take their `--policy` from here.

use crate::agent::precision::Precision;
use crate::env::{Constant, EnvConfig, FsmTtc, FsmTtcConfig, Policy, Random, SumoDriver};
use std::path::{Path, PathBuf};

/// Why a policy cannot be named or built.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A bad name or setting (`--policy`, `--model`, `--precision`, a constant's speed).
    #[error("{0}")]
    Input(String),
    /// A model that cannot be loaded or does not fit the env.
    #[error(transparent)]
    Agent(#[from] crate::agent::AgentError),
}

impl PolicyError {
    /// Bad arguments or files given by the user (exit status 2): every policy error is one.
    pub fn is_input_error(&self) -> bool {
        matches!(self, PolicyError::Input(_) | PolicyError::Agent(_))
    }
}

/// A policy as named on the command line.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicySpec {
    /// The rule-based FSM-TTC with these thresholds.
    FsmTtc(FsmTtcConfig),
    /// SUMO's own driver.
    Sumo,
    /// Always the action whose target is this speed, km/h.
    Constant(f64),
    /// A uniformly random action every step.
    Random,
    /// A trained network from a checkpoint directory.
    Dqgat {
        /// The checkpoint folder.
        model: PathBuf,
        /// The network's arithmetic.
        precision: Precision,
    },
}

/// The policies `--policy` accepts, for error messages.
pub const POLICY_NAMES: &str = "fsm-ttc, sumo, constant:V (V in km/h), random, dqgat";

impl PolicySpec {
    /// `fsm-ttc`, `sumo`, `constant:40`, `random` or `dqgat` (with `model`).
    pub fn parse(name: &str, model: Option<PathBuf>, fsm: FsmTtcConfig) -> Result<PolicySpec, PolicyError> {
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
                _ => return Err(PolicyError::Input(format!("unknown policy `{other}`: choose from {POLICY_NAMES}"))),
            },
        };
        if model.is_some() && !matches!(spec, PolicySpec::Dqgat { .. }) {
            return Err(PolicyError::Input(format!("--model is only for --policy dqgat, not `{name}`")));
        }
        Ok(spec)
    }

    /// The network's arithmetic (`--precision`); only a dqgat policy has one.
    pub fn with_precision(self, precision: Precision) -> Result<PolicySpec, PolicyError> {
        match self {
            PolicySpec::Dqgat { .. }
                if precision == Precision::Bf16 && !crate::agent::nets::bf16_kernels_available() =>
            {
                Err(PolicyError::Input(format!("--precision bf16: {}", crate::agent::nets::BF16_UNSUPPORTED)))
            }
            PolicySpec::Dqgat { model, .. } => Ok(PolicySpec::Dqgat { model, precision }),
            other if precision == Precision::Fp32 => Ok(other),
            other => Err(PolicyError::Input(format!("--precision is only for --policy dqgat, not `{}`", other.name()))),
        }
    }

    /// The env settings the policy needs (a network fixes the BEV's resolution).
    pub fn env_config(&self) -> Result<EnvConfig, PolicyError> {
        let config = EnvConfig::default();
        match self {
            PolicySpec::Dqgat { model, .. } => dqgat_env(model, config),
            _ => Ok(config),
        }
    }

    /// A fresh policy (one per worker).
    pub fn build(&self, env: &EnvConfig) -> Result<Box<dyn Policy>, PolicyError> {
        Ok(match self {
            PolicySpec::FsmTtc(c) => Box::new(FsmTtc::new(c.clone(), &env.actions_kmh)),
            PolicySpec::Sumo => Box::new(SumoDriver),
            PolicySpec::Constant(v) => Box::new(Constant::new(*v, &env.actions_kmh).map_err(PolicyError::Input)?),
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
/// that exists, else the copy embedded in the binary (its inference files, unpacked to the cache),
/// as an absolute path (so results say which one ran); else an input error naming every path
/// tried and the fix.
pub fn default_model() -> Result<PathBuf, PolicyError> {
    default_model_found().map(|found| found.path)
}

/// [`default_model`] and how it was found.
pub fn default_model_found() -> Result<crate::data::Found, PolicyError> {
    match crate::data::locate(DEFAULT_MODEL) {
        Ok(found) => Ok(crate::data::Found {
            path: std::fs::canonicalize(&found.path).unwrap_or_else(|_| found.path.clone()),
            origin: found.origin,
        }),
        Err(e) => {
            let list: Vec<String> = e.tried.iter().map(|p| p.display().to_string()).collect();
            Err(PolicyError::Input(format!(
                "no default model: none of {} exists, and {}; pass --model DIR (a checkpoint folder or a training \
                 run's --out)",
                list.join(", "),
                e.embedded
            )))
        }
    }
}

/// Where the default model may be, in order ([`crate::data::candidates`]).
pub fn default_model_candidates(exe: Option<&Path>, cargo: Option<&Path>) -> Vec<PathBuf> {
    crate::data::candidates(DEFAULT_MODEL, exe, cargo)
}

/// The env a trained model drives: the observation spec it was trained on (its manifest's record).
fn dqgat_env(model: &Path, mut config: EnvConfig) -> Result<EnvConfig, PolicyError> {
    config.observation = crate::agent::policy::model_observation_spec(model)?;
    Ok(config)
}

/// The model's greedy policy, checked against the env it will see: a hierarchical one (H-REIL)
/// when its training config has `[options]`.
fn dqgat_policy(model: &Path, precision: Precision, env: &EnvConfig) -> Result<Box<dyn Policy>, PolicyError> {
    let config = model_training_config(model)?;
    let policy: Box<dyn Policy> = match option_models(config.as_ref())? {
        Some(dirs) => {
            let policy = crate::agent::options::OptionsPolicy::load(model, &dirs, precision)?;
            policy.check_env(&env.observation, env.actions_kmh.len())?;
            Box::new(policy)
        }
        None => {
            let policy = crate::agent::policy::QPolicy::load_in(model, precision)?;
            policy.check_env(&env.observation, env.actions_kmh.len())?;
            Box::new(policy)
        }
    };
    match config.map_or(1, |c| c.mdp.decision_steps.max(1)) {
        1 => Ok(policy),
        k => Ok(Box::new(crate::env::Hold::new(policy, k))),
    }
}

/// The `config.toml` beside a model's weights, if it has one.
pub fn model_training_config(model: &Path) -> Result<Option<crate::train::TrainConfig>, PolicyError> {
    let config = model.join(crate::train::checkpoint::CONFIG);
    if !config.is_file() {
        return Ok(None);
    }
    crate::train::TrainConfig::load(&config)
        .map(Some)
        .map_err(|e| PolicyError::Input(format!("the model's training config: {e}")))
}

/// The option models' folders of a model trained with `[options]` (H-REIL), found; `None` for a
/// model that picks target speeds itself.
pub fn option_models(config: Option<&crate::train::TrainConfig>) -> Result<Option<Vec<PathBuf>>, PolicyError> {
    let Some(options) = config.and_then(|c| c.options.as_ref()) else { return Ok(None) };
    let dirs = options.resolve().map_err(|e| PolicyError::Input(format!("the model's training config: {e}")))?;
    Ok(Some(dirs))
}

/// How often the model in `model` was trained to decide (`mdp.decision_steps` of the
/// `config.toml` beside its weights; 1 without one): it drives holding each choice that long.
pub fn model_decision_steps(model: &Path) -> Result<u32, PolicyError> {
    Ok(model_training_config(model)?.map_or(1, |c| c.mdp.decision_steps.max(1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_parses_to_its_policy_and_back_and_a_bad_one_names_the_choices() {
        let fsm = FsmTtcConfig::default();
        for name in ["fsm-ttc", "sumo", "constant:40", "random"] {
            assert_eq!(PolicySpec::parse(name, None, fsm.clone()).unwrap().name(), name);
        }
        let model = PathBuf::from("/some/model");
        let dqgat = PolicySpec::parse("dqgat", Some(model.clone()), fsm.clone()).unwrap();
        assert_eq!(dqgat, PolicySpec::Dqgat { model: model.clone(), precision: Precision::Fp32 });
        match dqgat.with_precision(Precision::Bf16) {
            Ok(bf16) => assert_eq!(bf16, PolicySpec::Dqgat { model: model.clone(), precision: Precision::Bf16 }),
            Err(e) => assert!(
                !crate::agent::nets::bf16_kernels_available() && e.is_input_error() && e.to_string().contains("fp32"),
                "{e}"
            ),
        }

        let unknown = PolicySpec::parse("constant:fast", None, fsm.clone()).unwrap_err();
        assert!(unknown.is_input_error() && unknown.to_string().contains(POLICY_NAMES), "{unknown}");
        let stray = PolicySpec::parse("sumo", Some(model), fsm).unwrap_err();
        assert_eq!(stray.to_string(), "--model is only for --policy dqgat, not `sumo`");
        let not_a_network = PolicySpec::Random.with_precision(Precision::Bf16).unwrap_err();
        assert_eq!(not_a_network.to_string(), "--precision is only for --policy dqgat, not `random`");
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
}
