//! [`QPolicy`]: drives with a trained network (`dqgat eval --policy dqgat --model DIR`). It loads a
//! checkpoint folder's online network, acts greedily — argmax_a Q(s, a) in evaluation mode (batch
//! norm running statistics, noisy layers at their mean weights), without autograd, through the
//! fused inference copy of the network ([`InferenceNet`]) — and converts each environment
//! observation with [`NetInput::from_env`].

use crate::agent::checkpoint;
use crate::agent::nets::{InferenceNet, InferenceOptions, NetInput, QNet, QNetConfig};
use crate::agent::precision::Precision;
use crate::agent::AgentError;
use crate::obs::ObservationSpec;
use std::path::{Path, PathBuf};
use tch::{nn, Device};

/// What the model in `dir` was trained to observe (read from its manifest only): what an
/// evaluator configures the env with before loading policies.
pub fn model_observation_spec(dir: &Path) -> Result<ObservationSpec, AgentError> {
    Ok(checkpoint::read_manifest(dir)?.observation)
}

/// Greedy actions from a trained Q-network.
#[derive(Debug)]
pub struct QPolicy {
    net: InferenceNet,
    /// What the network was trained to observe (its manifest's record).
    observation: ObservationSpec,
    dir: PathBuf,
}

impl QPolicy {
    /// Loads the online network of the checkpoint folder `dir`, in the fastest fp32 execution at
    /// batch 1 ([`InferenceOptions::fp32_for`]). A missing folder, a corrupt file or weights of
    /// another architecture are one-line errors.
    pub fn load(dir: &Path) -> Result<QPolicy, AgentError> {
        let (vars, net) = checkpoint::load_network(dir, Device::Cpu)?;
        let options = InferenceOptions::fp32_for(net.config(), 1);
        QPolicy::from_network(dir, vars, net, options)
    }

    /// [`QPolicy::load`] in `precision`.
    pub fn load_in(dir: &Path, precision: Precision) -> Result<QPolicy, AgentError> {
        match precision {
            Precision::Fp32 => QPolicy::load(dir),
            Precision::Bf16 => QPolicy::load_with(dir, InferenceOptions::bf16()),
        }
    }

    /// [`QPolicy::load`] with another layout or dtype (e.g. [`InferenceOptions::bf16`] on CPUs with
    /// AVX-512-BF16: about 3× faster, |ΔQ| ≈ 1e-2, which can flip near ties).
    pub fn load_with(dir: &Path, options: InferenceOptions) -> Result<QPolicy, AgentError> {
        let (vars, net) = checkpoint::load_network(dir, Device::Cpu)?;
        QPolicy::from_network(dir, vars, net, options)
    }

    fn from_network(
        dir: &Path,
        vars: nn::VarStore,
        net: QNet,
        options: InferenceOptions,
    ) -> Result<QPolicy, AgentError> {
        let observation = model_observation_spec(dir)?;
        let net = InferenceNet::new(vars, net, options)?;
        Ok(QPolicy { net, observation, dir: dir.to_path_buf() })
    }

    /// The checkpoint folder the network was loaded from.
    pub fn model_dir(&self) -> &Path {
        &self.dir
    }

    /// The loaded network's config.
    pub fn config(&self) -> &QNetConfig {
        self.net.config()
    }

    /// The number of actions the network chooses from.
    pub fn actions(&self) -> usize {
        self.net.config().actions as usize
    }

    /// What the network was trained to observe: the env it drives must observe exactly this.
    pub fn observation_spec(&self) -> &ObservationSpec {
        &self.observation
    }

    /// Checks an environment's observation spec and action count against what the model was
    /// trained on.
    pub fn check_env(&self, observation: &ObservationSpec, actions: usize) -> Result<(), AgentError> {
        let model = format!("the model in {}", self.dir.display());
        self.observation.check_env(observation, &model).map_err(AgentError::Shape)?;
        if actions != self.actions() {
            return Err(AgentError::Shape(format!(
                "the environment has {actions} actions, the network chooses from {}",
                self.actions()
            )));
        }
        Ok(())
    }

    /// Q(s, ·) for one environment observation.
    pub fn q_values(&self, obs: &crate::obs::Observation) -> Result<Vec<f32>, AgentError> {
        let input = NetInput::from_env(&[obs], self.net.config())?;
        Ok(Vec::<f32>::try_from(self.net.q_values(&input)?.squeeze_dim(0))?)
    }

    /// argmax_a Q(s, a) (the lowest index among ties), or why the observation does not fit.
    pub fn try_act(&self, obs: &crate::obs::Observation) -> Result<usize, AgentError> {
        Ok(self.decide(obs)?.0)
    }

    /// The greedy action and the Q-values it was chosen from, from one forward pass.
    pub fn decide(&self, obs: &crate::obs::Observation) -> Result<(usize, Vec<f32>), AgentError> {
        let q = self.q_values(obs)?;
        let best = q.iter().enumerate().fold((0, f32::NEG_INFINITY), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
        if !best.1.is_finite() {
            return Err(AgentError::NonFinite { step: 0, what: "Q-value of the greedy action", value: best.1 as f64 });
        }
        Ok((best.0, q))
    }
}

/// `reset` keeps the trait's default: the policy is deterministic, there is nothing to reseed.
impl crate::env::Policy for QPolicy {
    fn name(&self) -> String {
        "dqgat".into()
    }

    /// The greedy action; an observation that does not fit the network (check the env first with
    /// [`QPolicy::check_env`]) is an error naming the model folder.
    fn act(&mut self, observation: &crate::obs::Observation) -> Result<usize, crate::env::ActError> {
        self.try_act(observation).map_err(|e| crate::env::ActError::new(format!("dqgat ({})", self.dir.display()), e))
    }
}
