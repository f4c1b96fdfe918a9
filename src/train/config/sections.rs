//! The training config's own sections: the run, the SUMO backend, the MDP, demonstrations, the
//! network preset, the schedule and exploration. The others (observation, learner, replay, reward,
//! imitation, options) live with the code they configure. Re-exported by `train::config`, so
//! their paths there stay as they were.

use crate::agent::nets::{QNetConfig, Variant};
use crate::scenario::Density;
use serde::{Deserialize, Serialize};

/// The simulation the actors drive.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvSection {
    /// `traci` (a `sumo` child per actor) or `libsumo` (SUMO inside a worker process per actor).
    pub backend: crate::sim::Backend,
}

/// The decision process the agent learns, beyond the reward: how often it decides and how far
/// its targets look ahead.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MdpConfig {
    /// The agent picks a target speed every this many 0.1 s SUMO steps (the paper: 1); the
    /// interval's rewards are summed into one transition and `learner.gamma` is per decision.
    pub decision_steps: u32,
    /// n of n-step returns: a transition's target sums n decisions' rewards, discounted, then
    /// bootstraps with γⁿ (cut at a terminal, bootstrapped early at a time limit; the paper: 1).
    pub n_step: u32,
    /// In training only, end an episode as a failure (terminal: no bootstrap) once the ego has
    /// stood, below [`crate::env::BLOCKING_SPEED_MPS`], on a junction's internal lane for this
    /// long, s (0: never; not in the paper). Such a standstill is a gridlock: SUMO's drivers wait
    /// for the car in their way and the ego yields to them, until the time limit truncates the
    /// episode at the small discounted cost of waiting. Evaluation keeps the time limit.
    pub gridlock_after_s: f64,
    /// Added to the reward of the decision that ends a gridlocked episode (e.g. half a collision's).
    pub gridlock_reward: f64,
}

impl Default for MdpConfig {
    fn default() -> Self {
        MdpConfig { decision_steps: 1, n_step: 1, gridlock_after_s: 0.0, gridlock_reward: 0.0 }
    }
}

/// Demonstrations (DQfD, Hester et al. 2018): each actor first drives `episodes_per_actor`
/// episodes with the `demonstrators` in turn; their transitions go to a protected replay that is
/// never overwritten, the learner pre-trains on them alone for `pretrain_steps`, then every batch
/// takes `batch_fraction` of its samples from them (falling linearly to `batch_fraction_end` over
/// `decay_steps` gradient steps, when set), with the large-margin loss
/// λ·(max_a [Q(s, a) + m·1(a ≠ a_E)] − Q(s, a_E)) added on those. Off by default (the paper has none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DemoConfig {
    /// Episodes the demonstrators drive first on each actor (0: no demonstrations).
    pub episodes_per_actor: u64,
    /// Who drives them, in turn (actor a's episode e: `demonstrators[(a + e) % n]`).
    pub demonstrators: Vec<Demonstrator>,
    /// Gradient steps on the demonstrations alone before the first on the agent's own transitions.
    pub pretrain_steps: u64,
    /// Share of every later batch drawn from the demonstrations, in [0, 1].
    pub batch_fraction: f64,
    /// The share `decay_steps` gradient steps after the pre-training (and from then on); absent:
    /// `batch_fraction` throughout.
    pub batch_fraction_end: Option<f64>,
    /// Gradient steps after the pre-training over which the share falls to `batch_fraction_end`.
    pub decay_steps: u64,
    /// m, the margin of the expert's action.
    pub margin: f64,
    /// λ, the margin loss's weight.
    pub weight: f64,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig {
            episodes_per_actor: 0,
            demonstrators: vec![Demonstrator::FsmTtc],
            pretrain_steps: 0,
            batch_fraction: 0.25,
            batch_fraction_end: None,
            decay_steps: 0,
            margin: 0.8,
            weight: 1.0,
        }
    }
}

impl DemoConfig {
    /// Whether demonstrations are collected at all.
    pub fn enabled(&self) -> bool {
        self.episodes_per_actor > 0
    }

    /// The demonstrations' share of a batch `steps` gradient steps after the pre-training ended.
    pub fn batch_fraction_after(&self, steps: u64) -> f64 {
        match self.batch_fraction_end {
            Some(end) if steps < self.decay_steps => {
                let t = steps as f64 / self.decay_steps as f64;
                self.batch_fraction + (end - self.batch_fraction) * t
            }
            Some(end) => end,
            None => self.batch_fraction,
        }
    }

    /// Who drives actor `actor`'s demonstration episode `episode` (1-based).
    pub fn demonstrator(&self, actor: usize, episode: u64) -> Demonstrator {
        let n = self.demonstrators.len().max(1);
        self.demonstrators.get((actor + episode as usize) % n).copied().unwrap_or(Demonstrator::FsmTtc)
    }
}

/// A driver whose episodes become demonstrations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Demonstrator {
    /// FSM-TTC with its default thresholds: its target speed is the recorded action.
    #[serde(rename = "fsm-ttc")]
    FsmTtc,
    /// SUMO's own driver (`--policy sumo`): it drives the ego, and the recorded action is the
    /// target speed whose speed controller comes closest to where SUMO took the ego in that
    /// decision (`env::pid::action_reaching`).
    #[serde(rename = "sumo")]
    Sumo,
}

impl Demonstrator {
    /// Its name in configs and logs.
    pub fn name(self) -> &'static str {
        match self {
            Demonstrator::FsmTtc => "fsm-ttc",
            Demonstrator::Sumo => "sumo",
        }
    }
}

/// Actors, seeds, when to stop, checkpoints and logging.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Experience-collection threads, each with its own SUMO.
    pub actors: usize,
    /// Actor a's RNG is seeded with `base_seed + a`; its traffic seeds start at
    /// `base_seed + a·10⁷` (never in the evaluation range).
    pub base_seed: u64,
    /// Stop after this many env steps (0: run until Ctrl-C / SIGTERM).
    pub env_steps: u64,
    /// Stop after this much wall time, s (0: no limit).
    pub wall_s: f64,
    /// Scenario names; empty = the catalog's training set (or none, when `catalogs` is set).
    pub scenarios: Vec<String>,
    /// More catalogs to train on (folders, relative to the working directory), e.g. written by
    /// `dqgat nets generate`: every scenario of theirs joins the pool, and each episode draws one
    /// with the actor's RNG.
    pub catalogs: Vec<std::path::PathBuf>,
    /// Only the generated scenarios of these families (`t`, `y`, `cross`, `multi`, `merge`,
    /// `roundabout`) join from `catalogs`; empty: all of them.
    pub families: Vec<String>,
    /// Train on junctions generated from test seeds (1,000,000,000 and above) too; refused otherwise.
    pub allow_test_junctions: bool,
    /// Traffic densities the actors draw from (default: regular and dense).
    pub densities: Vec<Density>,
    /// A continuum of traffic instead: each episode's level drawn uniformly from this range with
    /// the actor's RNG (1 = regular, 2 = dense, linear between them; 0.5 = half regular, 2.3 = 1.3×
    /// dense: `scenario::traffic::level_vph`). Replaces `densities` when set.
    pub density: Option<LevelRange>,
    /// Shortens every scenario's time limit to this, s (0: the scenario's own, 60 s).
    pub episode_time_limit_s: f64,
    /// A checkpoint every this many env steps (0: none by env steps), and at the end, and on
    /// Ctrl-C / SIGTERM.
    pub checkpoint_every: u64,
    /// And one at least every this many seconds of wall time, during the demonstrations and the
    /// pre-training too (0: none by time), so a lost machine costs at most this much.
    pub checkpoint_every_s: f64,
    /// Checkpoints kept on disk (the newest ones).
    pub keep_checkpoints: usize,
    /// Scalars (loss, rates, speeds) every this many env steps.
    pub log_every: u64,
    /// libtorch threads of the learner (0: the number of cores).
    pub torch_threads: usize,
    /// libtorch threads of the inference service's forward passes.
    pub inference_threads: usize,
    /// Tell glibc's allocator to keep what a gradient step frees for the next one instead of
    /// returning it to the OS and faulting it in again (`telemetry::heap`; docs/BENCHMARKS.md).
    pub keep_freed_memory: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            actors: 6,
            base_seed: 1,
            env_steps: 0,
            wall_s: 0.0,
            scenarios: Vec::new(),
            catalogs: Vec::new(),
            families: Vec::new(),
            allow_test_junctions: false,
            densities: Density::ALL.to_vec(),
            density: None,
            episode_time_limit_s: 0.0,
            checkpoint_every: 50_000,
            checkpoint_every_s: 900.0,
            keep_checkpoints: 2,
            log_every: 2_000,
            torch_threads: 0,
            inference_threads: 1,
            keep_freed_memory: true,
        }
    }
}

/// A range of traffic levels, `{ from = 0.5, to = 2.3 }` (see `RunConfig::density`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LevelRange {
    /// The lowest level drawn.
    pub from: f64,
    /// The highest level drawn.
    pub to: f64,
}

impl LevelRange {
    /// The highest level `run.density` may reach: 4 is three times dense, about six times regular.
    pub const MAX: f64 = 4.0;

    /// A level drawn uniformly from the range.
    pub fn draw(&self, rng: &mut impl rand::Rng) -> f64 {
        if self.to > self.from {
            rng.gen_range(self.from..=self.to)
        } else {
            self.from
        }
    }

    /// The named density an episode at `level` is logged under: the nearer one.
    pub fn nearest(level: f64) -> Density {
        if level < 1.5 {
            Density::Regular
        } else {
            Density::Dense
        }
    }
}

impl RunConfig {
    /// libtorch threads of the learner's thread: `torch_threads`, or every core when it is 0.
    pub fn learner_threads(&self) -> usize {
        if self.torch_threads > 0 {
            self.torch_threads
        } else {
            cores()
        }
    }
}

/// The cores this process may run on.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(2, |n| n.get())
}

/// Which network to train: a preset size and a variant, built for the config's observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    /// `paper` (ResNet-18, GAT F = 256) or `cpu` (the CPU-sized net: light ResNet, GAT F = 32).
    pub size: NetSize,
    /// `dq-gat`, `gcn-u`, `gcn-d` or `dense-bev`.
    pub variant: Variant,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig { size: NetSize::Paper, variant: Variant::DqGat }
    }
}

/// The preset network sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NetSize {
    /// The paper's: ResNet-18 BEV encoder, GAT with S = 4 heads of F = 256.
    Paper,
    /// Sized for 2 CPU cores: a light ResNet, GAT S = 4, F = 32.
    Cpu,
}

impl NetworkConfig {
    /// The preset network taking `observation`'s BEV and graph.
    pub fn build(&self, observation: &crate::obs::ObservationSpec) -> Result<QNetConfig, crate::agent::AgentError> {
        let preset = match self.size {
            NetSize::Paper => QNetConfig::paper(self.variant),
            NetSize::Cpu => QNetConfig::cpu(self.variant),
        };
        preset.with_observation(observation)
    }
}

/// When the learner steps relative to the actors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleConfig {
    /// `updates` gradient steps per `per_env_steps` env steps (the paper: 300 per 4000).
    pub updates: u64,
    /// The env steps (decisions with `mdp.decision_steps` > 1) that `updates` gradient steps go with.
    pub per_env_steps: u64,
    /// Transitions in the replay before the first gradient step.
    pub warmup: usize,
    /// Actors wait when they run this many env steps ahead of the update ratio, so the ratio
    /// holds whatever the learner's speed (0: never wait; the learner then falls behind).
    pub max_lead: u64,
    /// Fresh weights go to the inference service every this many gradient steps.
    pub publish_every: u64,
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        ScheduleConfig { updates: 300, per_env_steps: 4000, warmup: 10_000, max_lead: 4000, publish_every: 100 }
    }
}

impl ScheduleConfig {
    /// Gradient steps per env step.
    pub fn ratio(&self) -> f64 {
        self.updates as f64 / self.per_env_steps as f64
    }
}

/// Exploration besides the noisy layers (off by default, as in the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExploreConfig {
    /// ε of ε-greedy at the start, decayed linearly to `epsilon_end` over `epsilon_decay` env steps.
    pub epsilon_start: f64,
    /// ε after the decay.
    pub epsilon_end: f64,
    /// Env steps over which ε falls linearly from `epsilon_start` to `epsilon_end`.
    pub epsilon_decay: u64,
    /// Each actor's decision draws its own noisy-layer noise (instead of one draw shared by the
    /// inference service's whole batch, which makes the batched actors explore in lockstep).
    pub noise_per_actor: bool,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        ExploreConfig { epsilon_start: 0.0, epsilon_end: 0.0, epsilon_decay: 1, noise_per_actor: false }
    }
}

impl ExploreConfig {
    /// ε after `env_steps` env steps.
    pub fn epsilon(&self, env_steps: u64) -> f64 {
        let t = (env_steps as f64 / self.epsilon_decay.max(1) as f64).min(1.0);
        self.epsilon_start + (self.epsilon_end - self.epsilon_start) * t
    }
}
