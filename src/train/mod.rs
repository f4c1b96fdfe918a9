//! Asynchronous parallel training (paper Sec. IV-D, Fig. 3): actors ([`actor`]), each with its own
//! SUMO, ask one batching [`inference`] service for actions and send transitions to the
//! [`learner`] thread, which owns the prioritized replay and the D3QN learner, keeps the update
//! ratio, publishes weights and writes [`checkpoint`]s. What a run reports (scalars, episodes, the
//! progress bar, the moving success rates) goes through [`report`]; scalars go to CSV and
//! TensorBoard event files ([`scalars`], [`events`]); [`curves`] draws them. [`run`] wires it
//! together.

pub mod actor;
pub mod checkpoint;
pub mod config;
pub mod curves;
pub mod events;
pub mod inference;
pub mod learner;
pub mod nstep;
pub mod report;
pub mod run;
pub mod scalars;

pub use config::TrainConfig;
pub use run::{train, TrainPlan, TrainSummary};

use crate::agent::replay::PackedInput;
use actor::{ActorState, EpisodeRecord};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Why training stopped early. Every message is one line naming the problem and the fix.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    #[error(transparent)]
    Agent(#[from] crate::agent::AgentError),
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// An actor gave up (SUMO failing repeatedly) or the inference service failed.
    #[error("{0}")]
    Actor(String),
    #[error("{context}: {source}")]
    Io { context: String, source: std::io::Error },
    #[error("cannot resume from {path}: {reason}")]
    Resume { path: String, reason: String },
}

impl TrainError {
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        TrainError::Io { context: context.into(), source }
    }

    /// Bad arguments, config or files given by the user (exit status 2).
    pub fn is_input_error(&self) -> bool {
        matches!(self, TrainError::Config(_) | TrainError::Resume { .. })
            || matches!(self, TrainError::Agent(e) if matches!(e,
                crate::agent::AgentError::MissingCheckpoint { .. }
                | crate::agent::AgentError::CorruptCheckpoint { .. }
                | crate::agent::AgentError::ArchitectureMismatch { .. }
                | crate::agent::AgentError::CorruptReplay { .. }
                | crate::agent::AgentError::InferenceOnly { .. }))
    }
}

/// What actors send the learner.
pub enum ToLearner {
    /// A transition (n-step over decisions, see [`nstep`]).
    Step {
        actor: u32,
        obs: Arc<PackedInput>,
        action: i64,
        reward: f32,
        next: Arc<PackedInput>,
        done: bool,
        /// Decisions from s to s′ (the bootstrap's power of γ).
        steps: u8,
        /// SUMO steps this actor took since its previous message (for the env-step counter).
        env_steps: u32,
        /// FSM-TTC drove (a demonstration for the protected replay).
        demo: bool,
    },
    Episode(EpisodeRecord),
    /// An actor gave up; training stops with this message.
    Failed(String),
}

/// State the threads share: counters, the stop flag, the update-ratio gate, actor states.
pub struct Shared {
    pub stop: AtomicBool,
    /// Env steps (0.1 s SUMO steps) taken, this run and the runs it resumes.
    pub env_steps: AtomicU64,
    /// Agent transitions (decisions) sent, demonstrations excluded: the update ratio counts these.
    pub transitions: AtomicU64,
    /// The demonstration pre-training is done (or there is none): actors may start learning.
    pub pretrained: AtomicBool,
    /// Actors that drove all their demonstration episodes (the pre-training starts at all).
    pub demo_actors_done: AtomicU64,
    /// Gradient steps of the pre-training, outside the update ratio.
    pretrain_steps: u64,
    pub grad_steps: AtomicU64,
    pub sumo_restarts: AtomicU64,
    pub dropped_episodes: AtomicU64,
    actor_states: Mutex<Vec<ActorState>>,
    schedule: config::ScheduleConfig,
    explore: config::ExploreConfig,
}

impl Shared {
    pub fn new(cfg: &TrainConfig, actor_states: Vec<ActorState>, state: &checkpoint::TrainState) -> Shared {
        Shared {
            stop: AtomicBool::new(false),
            env_steps: AtomicU64::new(state.env_steps),
            transitions: AtomicU64::new(state.transitions),
            pretrained: AtomicBool::new(!cfg.demos.enabled() || state.pretrained),
            demo_actors_done: AtomicU64::new(0),
            pretrain_steps: if cfg.demos.enabled() { cfg.demos.pretrain_steps } else { 0 },
            grad_steps: AtomicU64::new(state.grad_steps),
            sumo_restarts: AtomicU64::new(0),
            dropped_episodes: AtomicU64::new(0),
            actor_states: Mutex::new(actor_states),
            schedule: cfg.schedule.clone(),
            explore: cfg.explore.clone(),
        }
    }

    /// Whether actors may take another decision: they keep at most `max_lead` transitions ahead
    /// of what the learner's gradient steps allow at the update ratio (warm-up excluded).
    pub fn gate_open(&self) -> bool {
        let s = &self.schedule;
        if s.max_lead == 0 || s.updates == 0 {
            return true;
        }
        let env = self.transitions.load(Ordering::Relaxed) as f64;
        let grad = self.grad_steps.load(Ordering::Relaxed).saturating_sub(self.pretrain_steps) as f64;
        env < s.warmup as f64 + grad / s.ratio() + s.max_lead as f64
    }

    pub fn epsilon(&self, env_steps: u64) -> f64 {
        self.explore.epsilon(env_steps)
    }

    pub fn set_actor_state(&self, id: usize, state: ActorState) {
        let mut states = self.actor_states.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = states.get_mut(id) {
            *s = state;
        }
    }

    pub fn actor_states(&self) -> Vec<ActorState> {
        self.actor_states.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}
