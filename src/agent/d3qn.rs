//! The D3QN learner (paper Sec. III): double-DQN targets y = r + γ·Q̂(s′, argmax_a Q(s′, a))·(1 − done)
//! from the online network Q and a target network Q̂ copied from it every T gradient steps
//! (`VarStore::copy`), the importance-weighted squared TD loss of Eq. 4 (Huber optional), global
//! gradient-norm clipping, Adam ([`crate::agent::adam`], whose moments checkpoints save). A
//! non-finite loss or gradient stops training before the step is applied, so the weights stay the
//! last good ones.

use crate::agent::adam::{Adam, AdamConfig};
use crate::agent::nets::bev_encoder::convert_to_channels_last;
use crate::agent::nets::{Mode, NetInput, QNet, QNetConfig};
use crate::agent::replay::{ObservationCodec, PrioritizedReplay, SampledBatch};
use crate::agent::{positive, require, unit, AgentError, OutOfRange};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tch::{nn, Device, Kind, Tensor};

use crate::agent::device::LearnerDevice;

/// The learner's hyperparameters (the `[learner]` section of a training config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct D3qnConfig {
    /// γ, the discount factor of the TD target, in [0, 1] (0.99 in the paper).
    pub gamma: f64,
    /// Adam's learning rate, > 0 (1e-4 in the paper).
    pub learning_rate: f64,
    /// Transitions sampled per gradient step (128 in the paper).
    pub batch_size: usize,
    /// T: gradient steps between target syncs (1500 in the paper).
    pub target_sync_every: u64,
    /// Soft target updates instead: Q̂ ← τ·Q + (1 − τ)·Q̂ after every gradient step (None: the
    /// paper's hard copy every T steps).
    pub target_tau: Option<f64>,
    /// Global L2 norm the gradient is clipped to; None = no clipping (`max_grad_norm = "off"` in a
    /// config: TOML has no null, and a missing key means the default, 10).
    #[serde(with = "number_or_off")]
    pub max_grad_norm: Option<f64>,
    /// Huber loss with this δ instead of the paper's squared TD error.
    pub huber_delta: Option<f64>,
    /// Q̂ reuses the online network's BEV features z(s′) (the paper: "Q and Q̂ share the same CNN
    /// encoder"); saves one ResNet pass per step. False = a fully separate target network.
    pub target_shares_bev_encoder: bool,
    /// Forward passes in bf16 under autocast ([`crate::agent::autocast`]): fp32 weights,
    /// gradients, Adam state and loss; faster on CPUs with AVX-512-BF16 / AMX. Configs may also
    /// say `"auto"`: on where this CPU has them ([`Precision::bf16_is_native`]), off elsewhere,
    /// where bf16 runs slower than fp32. What a run resolved it to is what its config.toml records.
    /// On a CUDA learner the same switch is CUDA autocast.
    ///
    /// [`Precision::bf16_is_native`]: crate::agent::precision::Precision::bf16_is_native
    #[serde(deserialize_with = "bf16_setting")]
    pub bf16: bool,
    /// Where training puts the networks, Adam's state and each sampled batch: `"cpu"` (the
    /// default), `"cuda"`, `"cuda:N"` or `"auto"` ([`LearnerDevice`]). The caller of [`D3qn::new`]
    /// resolves it; acting stays on the CPU.
    pub device: LearnerDevice,
    /// Seeds tch's generator (initialisation, noise) and the learner's replay-sampling RNG.
    pub seed: u64,
    /// Adam's β₁, β₂, ε (PyTorch's defaults).
    pub adam: AdamConfig,
}

impl Default for D3qnConfig {
    fn default() -> Self {
        D3qnConfig {
            gamma: 0.99,
            learning_rate: 1e-4,
            batch_size: 128,
            target_sync_every: 1500,
            target_tau: None,
            max_grad_norm: Some(10.0),
            huber_delta: None,
            target_shares_bev_encoder: true,
            bf16: false,
            device: LearnerDevice::Cpu,
            seed: 0,
            adam: AdamConfig::default(),
        }
    }
}

impl D3qnConfig {
    /// The first setting outside its range (keys relative to the `[learner]` section).
    pub fn check(&self) -> Result<(), OutOfRange> {
        require(unit(self.gamma), "gamma", "in [0, 1]", self.gamma)?;
        require(positive(self.learning_rate), "learning_rate", "> 0", self.learning_rate)?;
        require(self.batch_size >= 1, "batch_size", "≥ 1", self.batch_size)?;
        require(self.target_sync_every >= 1, "target_sync_every", "≥ 1", self.target_sync_every)?;
        if let Some(tau) = self.target_tau {
            require(tau > 0.0 && tau <= 1.0, "target_tau", "in (0, 1]", tau)?;
        }
        if let Some(norm) = self.max_grad_norm {
            require(positive(norm), "max_grad_norm", "> 0 (or \"off\": no clipping)", norm)?;
        }
        if let Some(delta) = self.huber_delta {
            require(positive(delta), "huber_delta", "> 0", delta)?;
        }
        self.adam.check()
    }
}

/// `learner.bf16`: `true`, `false` or `"auto"` (this CPU's native bf16 support).
fn bf16_setting<'de, D: serde::Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Setting {
        Bool(bool),
        Word(String),
    }
    match Setting::deserialize(d)? {
        Setting::Bool(b) => Ok(b),
        Setting::Word(w) if w == "auto" => Ok(crate::agent::precision::Precision::bf16_is_native()),
        Setting::Word(w) => Err(serde::de::Error::custom(format!("bf16 is true, false or \"auto\", not {w:?}"))),
    }
}

/// An optional number whose default is `Some`: written and read as the number or `"off"`.
mod number_or_off {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => s.serialize_f64(*x),
            None => s.serialize_str("off"),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Setting {
            Number(f64),
            Word(String),
        }
        match Setting::deserialize(d)? {
            Setting::Number(x) => Ok(Some(x)),
            Setting::Word(w) if w == "off" => Ok(None),
            Setting::Word(w) => Err(serde::de::Error::custom(format!("a number or \"off\", not {w:?}"))),
        }
    }
}

/// DQfD's large-margin loss (Hester et al. 2018) on a batch's demonstration rows: λ·(max_a [Q(s, a)
/// + m·1(a ≠ a_E)] − Q(s, a_E)), which pushes the expert's action above every other by m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginLoss {
    /// The batch's first `rows` samples are demonstrations (a_E = their action).
    pub rows: i64,
    /// m.
    pub margin: f64,
    /// λ.
    pub weight: f64,
}

/// What one gradient step measured.
#[derive(Debug, Clone, PartialEq)]
pub struct StepStats {
    /// The loss minimised: the importance-weighted TD loss plus the margin loss.
    pub loss: f64,
    /// Before clipping.
    pub grad_norm: f64,
    /// Mean Q(s, a) of the batch's taken actions.
    pub mean_q: f64,
    /// δ = y − Q(s, a) per sample, for the replay priorities.
    pub td_errors: Vec<f32>,
    /// True when this step synced the target network.
    pub synced_target: bool,
    /// The margin loss (0 without demonstrations in the batch).
    pub margin_loss: f64,
}

/// The D3QN learner: online and target Q-networks, their Adam optimizer, the sampling RNG.
pub struct D3qn {
    cfg: D3qnConfig,
    online_vs: nn::VarStore,
    online: QNet,
    target_vs: nn::VarStore,
    target: QNet,
    opt: Adam,
    rng: ChaCha8Rng,
    grad_steps: u64,
}

/// Double-DQN targets: a* = argmax_a Q(s′, a) from the online network, evaluated by Q̂, discounted
/// by γ^steps (`steps` per sample: the decisions an n-step transition spans; 1 in the paper).
pub fn double_dqn_targets(
    rewards: &Tensor,
    dones: &Tensor,
    steps: &Tensor,
    next_online_q: &Tensor,
    next_target_q: &Tensor,
    gamma: f64,
) -> Tensor {
    let best = next_online_q.argmax(-1, true);
    let bootstrap = next_target_q.gather(-1, &best, false).squeeze_dim(-1);
    let discount = (steps * gamma.max(f64::MIN_POSITIVE).ln()).exp();
    rewards + bootstrap * (1.0 - dones) * discount
}

/// λ·mean over the first `rows` samples of max_a [Q(s, a) + m·1(a ≠ a_E)] − Q(s, a_E).
pub fn margin_loss(q: &Tensor, actions: &Tensor, m: &MarginLoss) -> Tensor {
    let (q, a) = (q.narrow(0, 0, m.rows), actions.narrow(0, 0, m.rows).unsqueeze(1));
    let margins = q.ones_like().g_mul_scalar(m.margin).scatter_value(1, &a, 0.0);
    let expert = q.gather(1, &a, false).squeeze_dim(1);
    ((&q + margins).amax(&[1i64][..], false) - expert).mean(Kind::Float) * m.weight
}

impl D3qn {
    /// A learner for `net` on `device`, seeded by `cfg.seed`, its target a copy of the online net.
    pub fn new(net: &QNetConfig, cfg: D3qnConfig, device: Device) -> Result<D3qn, AgentError> {
        cfg.check().map_err(|e| AgentError::Config(format!("learner: {e}")))?;
        // tch's generator is process-global: hold a lock from seeding to the last initialisation so
        // learners built concurrently (threads, parallel tests) still get their seed's weights.
        static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _init = INIT.lock().unwrap_or_else(|e| e.into_inner());
        tch::manual_seed(cfg.seed as i64);
        let online_vs = nn::VarStore::new(device);
        let online = QNet::with_noise_seed(&(online_vs.root() / "q"), net, cfg.seed.wrapping_mul(3).wrapping_add(1))?;
        let mut target_vs = nn::VarStore::new(device);
        let target = QNet::with_noise_seed(&(target_vs.root() / "q"), net, cfg.seed.wrapping_mul(3).wrapping_add(2))?;
        // Channels-last convolution kernels make libtorch run every convolution channels-last
        // (oneDNN's faster CPU kernels), forward and backward, with NCHW inputs: the CPU-sized
        // encoder's forward + backward at batch 128 took 86 instead of 107 ms. Copies between the
        // stores and checkpoint files keep each side's layout (safetensors get contiguous data).
        convert_to_channels_last(&online_vs);
        convert_to_channels_last(&target_vs);
        target_vs.copy(&online_vs)?;
        target_vs.freeze();
        let opt = Adam::new(&online_vs, cfg.learning_rate, cfg.adam)?;
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        Ok(D3qn { cfg, online_vs, online, target_vs, target, opt, rng, grad_steps: 0 })
    }

    /// The hyperparameters this learner was built with.
    pub fn config(&self) -> &D3qnConfig {
        &self.cfg
    }

    /// The config both Q-networks were built from.
    pub fn net_config(&self) -> &QNetConfig {
        self.online.config()
    }

    /// The online network Q, the one that acts and learns.
    pub fn online(&self) -> &QNet {
        &self.online
    }

    /// The online network's variables (weights and batch-norm statistics).
    pub fn online_vars(&self) -> &nn::VarStore {
        &self.online_vs
    }

    /// The target network Q̂'s variables: frozen, synced from the online ones.
    pub fn target_vars(&self) -> &nn::VarStore {
        &self.target_vs
    }

    /// Gradient steps taken, including those of the checkpoint resumed from.
    pub fn grad_steps(&self) -> u64 {
        self.grad_steps
    }

    /// The learner's RNG (replay sampling).
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Positions of the learner's random streams (sampling, online noise, target noise).
    pub fn stream_positions(&self) -> [u128; 3] {
        [self.rng.get_word_pos(), self.online.noise().position(), self.target.noise().position()]
    }

    /// The optimizer (its state goes into checkpoints).
    pub fn optimizer(&self) -> &Adam {
        &self.opt
    }

    /// Overwrites weights, optimizer state (None: fresh moments), counters and stream positions
    /// from a checkpoint.
    pub(crate) fn restore(
        &mut self,
        online: &nn::VarStore,
        target: &nn::VarStore,
        optimizer: Option<&BTreeMap<String, Tensor>>,
        grad_steps: u64,
        streams: [u128; 3],
    ) -> Result<(), AgentError> {
        self.online_vs.copy(online)?;
        self.target_vs.copy(target)?;
        self.opt = Adam::new(&self.online_vs, self.cfg.learning_rate, self.cfg.adam)?;
        if let Some(state) = optimizer {
            self.opt.load_state(state).map_err(AgentError::Config)?;
        }
        self.grad_steps = grad_steps;
        self.rng.set_word_pos(streams[0]);
        self.online.noise().set_position(streams[1]);
        self.target.noise().set_position(streams[2]);
        Ok(())
    }

    /// Starts from trained weights (`--init`): both networks become `online`'s copy; Adam's
    /// moments, the counters and the random streams stay fresh.
    pub(crate) fn start_from(&mut self, online: &nn::VarStore) -> Result<(), AgentError> {
        self.online_vs.copy(online)?;
        self.target_vs.copy(online)?;
        Ok(())
    }

    /// Greedy actions for a batch (with `Mode::EXPLORE` the noisy layers explore).
    pub fn act(&self, obs: &NetInput, mode: Mode) -> Result<Vec<i64>, AgentError> {
        let obs = obs.to_device(self.online_vs.device());
        let q = tch::no_grad(|| self.online.q_values(&obs, mode))?;
        Ok(Vec::<i64>::try_from(q.argmax(-1, false))?)
    }

    /// y for a batch, without gradients.
    fn targets(&self, b: &SampledBatch) -> Result<Tensor, AgentError> {
        tch::no_grad(|| {
            let z = self.online.encode_bev(&b.next_obs.bev, Mode::TRAIN)?;
            let online_q = self.online.forward_from_bev_features(&z, &b.next_obs, Mode::TRAIN)?.q;
            let target_q = if self.cfg.target_shares_bev_encoder {
                self.target.forward_from_bev_features(&z, &b.next_obs, Mode::TRAIN)?.q
            } else {
                self.target.q_values(&b.next_obs, Mode::TRAIN)?
            };
            Ok(double_dqn_targets(&b.rewards, &b.dones, &b.steps, &online_q, &target_q, self.cfg.gamma))
        })
    }

    /// One gradient step on a sampled batch.
    pub fn learn(&mut self, b: &SampledBatch) -> Result<StepStats, AgentError> {
        self.learn_with(b, None)
    }

    /// One gradient step, with the margin loss on the batch's leading demonstration rows.
    pub fn learn_with(&mut self, b: &SampledBatch, demos: Option<MarginLoss>) -> Result<StepStats, AgentError> {
        self.guard_finite_batch(b)?;
        // Batches are sampled (and checked) in host memory; a GPU learner takes them over, the BEV
        // still packed to bits (the unpacking runs on the GPU).
        let device = self.online_vs.device();
        let b = &b.to_device(device);
        let (y, q) = if self.cfg.bf16 {
            crate::agent::autocast::bf16_on(device, || {
                Ok::<_, AgentError>((self.targets(b)?, self.online.q_values(&b.obs, Mode::TRAIN)?))
            })??
        } else {
            (self.targets(b)?, self.online.q_values(&b.obs, Mode::TRAIN)?)
        };
        let (y, q) = (y.to_kind(Kind::Float), q.to_kind(Kind::Float));
        let q_taken = q.gather(1, &b.actions.unsqueeze(1), false).squeeze_dim(1);
        let td = &y - &q_taken;
        let per_sample = match self.cfg.huber_delta {
            None => td.square(),
            Some(delta) => q_taken.huber_loss(&y, tch::Reduction::None, delta),
        };
        let mut loss = (&b.weights * per_sample).mean(Kind::Float);
        let mut margin_value = 0.0;
        if let Some(m) = demos.filter(|m| m.rows > 0 && m.weight > 0.0) {
            let margin = margin_loss(&q, &b.actions, &m);
            margin_value = margin.double_value(&[]);
            // Out of place, as before: `loss += margin` would be libtorch's in-place `add_`.
            loss = &loss + margin;
        }
        let loss_value = loss.double_value(&[]);
        self.guard_finite("loss", loss_value)?;
        self.opt.zero_grad();
        loss.backward();
        let grad_norm = self.clip_gradients()?;
        self.opt.step();
        self.grad_steps += 1;
        let synced_target = match self.cfg.target_tau {
            Some(tau) => {
                self.soft_update(tau);
                false
            }
            None => self.grad_steps % self.cfg.target_sync_every == 0,
        };
        if synced_target {
            self.target_vs.copy(&self.online_vs)?;
        }
        Ok(StepStats {
            loss: loss_value,
            grad_norm,
            mean_q: q_taken.mean(Kind::Float).double_value(&[]),
            td_errors: Vec::<f32>::try_from(td.detach())?,
            synced_target,
            margin_loss: margin_value,
        })
    }

    /// One behaviour-cloning step (`dqgat imitate`): cross-entropy between the online network's
    /// Q-values, read as logits over the actions, and the demonstrator's `labels` `[B]` (int64).
    /// Batch statistics on, noise off: the noisy layers' mean weights, which drive, learn.
    /// Returns the batch's loss and the share of its argmax that matches the labels.
    pub fn imitation_step(&mut self, obs: &NetInput, labels: &Tensor) -> Result<(f64, f64), AgentError> {
        let mode = Mode { batch_stats: true, noise: false, per_sample_noise: false };
        let logits = self.online.q_values(obs, mode)?.to_kind(Kind::Float);
        let loss = logits.cross_entropy_for_logits(labels);
        let value = loss.double_value(&[]);
        self.guard_finite("loss", value)?;
        let accuracy = logits.argmax(-1, false).eq_tensor(labels).to_kind(Kind::Float).mean(Kind::Float);
        self.opt.zero_grad();
        loss.backward();
        self.clip_gradients()?;
        self.opt.step();
        self.grad_steps += 1;
        Ok((value, accuracy.double_value(&[])))
    }

    /// [`D3qn::imitation_step`]'s loss and accuracy without a step, in evaluation mode (how the
    /// network drives): for validation.
    pub fn imitation_fit(&self, obs: &NetInput, labels: &Tensor) -> Result<(f64, f64), AgentError> {
        tch::no_grad(|| {
            let logits = self.online.q_values(obs, Mode::EVAL)?.to_kind(Kind::Float);
            let loss = logits.cross_entropy_for_logits(labels).double_value(&[]);
            let accuracy = logits.argmax(-1, false).eq_tensor(labels).to_kind(Kind::Float).mean(Kind::Float);
            Ok((loss, accuracy.double_value(&[])))
        })
    }

    /// Q̂ ← Q: the target network becomes a copy of the online one.
    pub fn sync_target(&mut self) -> Result<(), AgentError> {
        self.target_vs.copy(&self.online_vs)?;
        Ok(())
    }

    /// Q̂ ← τ·Q + (1 − τ)·Q̂ for every variable (batch-norm running statistics included).
    fn soft_update(&mut self, tau: f64) {
        let online = self.online_vs.variables();
        tch::no_grad(|| {
            for (name, mut t) in self.target_vs.variables() {
                if let Some(o) = online.get(&name) {
                    if t.is_floating_point() {
                        let _ = t.g_mul_scalar_(1.0 - tau);
                        let _ = t.g_add_(&(o * tau));
                    } else {
                        t.copy_(o);
                    }
                }
            }
        });
    }

    /// Samples from `replay` with the learner's RNG, learns, and updates the priorities.
    pub fn train_step<C: ObservationCodec>(
        &mut self,
        replay: &mut PrioritizedReplay<C>,
    ) -> Result<StepStats, AgentError> {
        let batch = replay.sample(self.cfg.batch_size, &mut self.rng)?;
        let stats = self.learn(&batch)?;
        replay.update_priorities(&batch.indices, &stats.td_errors);
        Ok(stats)
    }

    /// Global gradient L2 norm (returned before clipping), scaled down to `max_grad_norm`.
    fn clip_gradients(&mut self) -> Result<f64, AgentError> {
        let grads: Vec<Tensor> =
            self.online_vs.trainable_variables().iter().map(|v| v.grad()).filter(|g| g.defined()).collect();
        let squares: Vec<Tensor> = grads.iter().map(|g| g.square().sum(Kind::Float)).collect();
        let norm = Tensor::stack(&squares, 0).sum(Kind::Float).sqrt().double_value(&[]);
        if let Err(e) = self.guard_finite("gradient norm", norm) {
            self.opt.zero_grad();
            return Err(e);
        }
        if let Some(max) = self.cfg.max_grad_norm.filter(|&m| norm > m) {
            tch::no_grad(|| grads.iter().for_each(|g| drop(g.shallow_clone().g_mul_scalar_(max / (norm + 1e-6)))));
        }
        Ok(norm)
    }

    /// Rejects a batch with non-finite inputs before any forward pass, so that batch-norm running
    /// statistics never see them either.
    fn guard_finite_batch(&self, b: &SampledBatch) -> Result<(), AgentError> {
        let mut fields = vec![&b.rewards, &b.weights, &b.dones, &b.obs.nodes, &b.next_obs.nodes];
        if b.obs.bev.is_floating_point() {
            fields.extend([&b.obs.bev, &b.next_obs.bev]);
        }
        for t in fields {
            if !bool::try_from(t.isfinite().all())? {
                return Err(AgentError::NonFinite {
                    step: self.grad_steps,
                    what: "batch (rewards, weights or observations)",
                    value: f64::NAN,
                });
            }
        }
        Ok(())
    }

    fn guard_finite(&self, what: &'static str, value: f64) -> Result<(), AgentError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(AgentError::NonFinite { step: self.grad_steps, what, value })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_dqn_target_on_a_hand_computed_batch() {
        let rewards = Tensor::from_slice(&[1.0f32, 0.5, -1.0]);
        let dones = Tensor::from_slice(&[0.0f32, 1.0, 0.0]);
        // The online net picks a* = 2, 0, 1; the target net's values at those actions: 4, (done), −2.
        let online = Tensor::from_slice(&[0.1f32, 0.2, 0.9, 5.0, 1.0, 1.0, 0.0, 3.0, 2.0]).view([3, 3]);
        let target = Tensor::from_slice(&[9.0f32, 9.0, 4.0, 7.0, 7.0, 7.0, 8.0, -2.0, 8.0]).view([3, 3]);
        let steps = Tensor::from_slice(&[1.0f32, 1.0, 1.0]);
        let y = double_dqn_targets(&rewards, &dones, &steps, &online, &target, 0.5);
        let expected = Tensor::from_slice(&[1.0f32 + 0.5 * 4.0, 0.5, -1.0 + 0.5 * -2.0]);
        assert!(y.allclose(&expected, 1e-6, 1e-6, false), "{y}");
        // An n-step transition bootstraps with γ^steps: 3 decisions → 0.125.
        let steps = Tensor::from_slice(&[3.0f32, 2.0, 2.0]);
        let y = double_dqn_targets(&rewards, &dones, &steps, &online, &target, 0.5);
        let expected = Tensor::from_slice(&[1.0f32 + 0.125 * 4.0, 0.5, -1.0 + 0.25 * -2.0]);
        assert!(y.allclose(&expected, 1e-6, 1e-6, false), "{y}");
    }

    #[test]
    fn margin_loss_on_a_hand_computed_batch() {
        // Row 0: expert a=1 (Q 2), best other 3 → max(3+0.5, 2) − 2 = 1.5. Row 1: expert a=0 (Q 5),
        // others 1, 4.7 → max(5, 5.2) − 5 = 0.2. Row 2 is not a demonstration.
        let q = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 5.0, 1.0, 4.7, 9.0, 0.0, 0.0]).view([3, 3]);
        let actions = Tensor::from_slice(&[1i64, 0, 2]);
        let m = MarginLoss { rows: 2, margin: 0.5, weight: 2.0 };
        let loss = margin_loss(&q, &actions, &m).double_value(&[]);
        assert!((loss - 2.0 * (1.5 + 0.2) / 2.0).abs() < 1e-5, "{loss}");
    }
}
