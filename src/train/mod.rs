//! Asynchronous parallel training (paper Sec. IV-D, Fig. 3): actors ([`actor`]), each with its own
//! SUMO, ask one batching [`inference`] service for actions and send transitions to the
//! [`learner`] thread, which owns the prioritized replay and the D3QN learner, keeps the update
//! ratio, publishes weights and writes [`checkpoint`]s. What a run reports (scalars, episodes, the
//! progress bar, the moving success rates) goes through [`report`]; scalars go to CSV and
//! TensorBoard event files ([`crate::telemetry`]), which also draws them. [`run`] wires it
//! together.

pub mod actor;
pub mod checkpoint;
pub mod config;
pub mod distributed;
pub mod imitate;
pub mod inference;
pub mod learner;
pub mod nstep;
pub mod options;
pub mod report;
pub mod run;

pub use config::TrainConfig;
pub use run::{train, TrainPlan, TrainSummary};

use crate::agent::replay::PackedInput;
use actor::{ActorState, EpisodeRecord};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// Why training stopped early. Every message is one line naming the problem and the fix.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A config value or key that cannot be used.
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    /// The learner, network, replay or a checkpoint failed.
    #[error(transparent)]
    Agent(#[from] crate::agent::AgentError),
    /// The scenario catalog could not be read or a scenario is unusable.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// An actor gave up (SUMO failing repeatedly) or the inference service failed.
    #[error("{0}")]
    Actor(String),
    /// A log, checkpoint or other file could not be written or read.
    #[error("{context}: {source}")]
    Io {
        /// What was being done, naming the file.
        context: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// `--resume` names no usable run or checkpoint.
    #[error("cannot resume from {path}: {reason}")]
    Resume {
        /// The folder given.
        path: String,
        /// Why it cannot be resumed.
        reason: String,
    },
    /// `--init` names no usable checkpoint or model.
    #[error("cannot start from {path}: {reason}")]
    Init {
        /// The folder given.
        path: String,
        /// Why its weights cannot start this run.
        reason: String,
    },
}

impl TrainError {
    /// An I/O error with what was being done.
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        TrainError::Io { context: context.into(), source }
    }

    /// Bad arguments, config or files given by the user (exit status 2).
    pub fn is_input_error(&self) -> bool {
        matches!(self, TrainError::Config(_) | TrainError::Resume { .. } | TrainError::Init { .. })
            || matches!(self, TrainError::Agent(e) if e.is_input_error())
    }
}

/// What actors send the learner.
pub enum ToLearner {
    /// A transition (n-step over decisions, see [`nstep`]).
    Step {
        /// The actor that drove it.
        actor: u32,
        /// s, packed.
        obs: Arc<PackedInput>,
        /// The decision taken in s (an index into the target speeds).
        action: i64,
        /// The n-step discounted reward sum.
        reward: f32,
        /// s′, packed (the observation n decisions later, or the last one).
        next: Arc<PackedInput>,
        /// The episode ended (collision or goal) inside the window: no bootstrap.
        done: bool,
        /// Decisions from s to s′ (the bootstrap's power of γ).
        steps: u8,
        /// SUMO steps this actor took since its previous message (for the env-step counter).
        env_steps: u32,
        /// FSM-TTC drove (a demonstration for the protected replay).
        demo: bool,
    },
    /// A finished episode, for the logs and the rates.
    Episode(EpisodeRecord),
    /// An actor gave up; training stops with this message.
    Failed(String),
}

/// State the threads share: counters, the stop flag, the update-ratio gate, actor states.
pub struct Shared {
    /// Set to stop every thread (Ctrl-C, SIGTERM, a limit reached, an error): through
    /// [`Shared::request_stop`], which wakes the waiting actors.
    pub stop: AtomicBool,
    /// Env steps (0.1 s SUMO steps) taken, this run and the runs it resumes.
    pub env_steps: AtomicU64,
    /// Agent transitions (decisions) sent, demonstrations excluded: the update ratio counts these.
    pub transitions: AtomicU64,
    /// On an actor rank of a distributed run: the other ranks' env steps, as rank 0 last
    /// reported them (0 otherwise).
    pub env_steps_elsewhere: AtomicU64,
    /// On an actor rank: the transitions rank 0 holds from the other ranks (0 otherwise).
    pub transitions_elsewhere: AtomicU64,
    /// The demonstration pre-training is done (or there is none): actors may start learning.
    pub pretrained: AtomicBool,
    /// Actors that drove all their demonstration episodes (the pre-training starts at all).
    pub demo_actors_done: AtomicU64,
    /// Gradient steps the demonstration pre-training took, outside the update ratio (set when it
    /// ends; on an actor rank, from rank 0's replies).
    pub pretrain_steps: AtomicU64,
    /// Gradient steps taken, this run and the runs it resumes.
    pub grad_steps: AtomicU64,
    /// SUMOs (or env workers) restarted after a crash or hang.
    pub sumo_restarts: AtomicU64,
    /// Episodes cut short by a SUMO failure and left out of the logs.
    pub dropped_episodes: AtomicU64,
    /// Microseconds this process's actors waited at the update-ratio gate, summed over actors.
    pub actor_gate_us: AtomicU64,
    /// Wakes actors waiting at the gate or for the pre-training when a counter moves.
    pub wake: Wake,
    actor_states: Mutex<Vec<ActorState>>,
    schedule: config::ScheduleConfig,
    explore: config::ExploreConfig,
}

/// How long a waiter sleeps at most without a notification: only a backstop for a flag stored
/// without [`Wake::notify`] (every store in this crate notifies).
const WAKE_BACKSTOP: Duration = Duration::from_millis(100);

/// Wakes the threads that wait for [`Shared`]'s counters to change: the actors at the update-ratio
/// gate and before the pre-training ends. A waiter checks its condition under the lock and a
/// notifier changes the counters before it takes the lock, so no change is missed.
#[derive(Debug, Default)]
pub struct Wake {
    notifications: Mutex<u64>,
    changed: Condvar,
}

impl Wake {
    /// Tells every waiter that the counters changed: each checks its condition again.
    pub fn notify(&self) {
        let mut n = self.notifications.lock().unwrap_or_else(|e| e.into_inner());
        *n += 1;
        self.changed.notify_all();
    }

    /// Blocks until `ready()` holds.
    pub fn wait_until(&self, mut ready: impl FnMut() -> bool) {
        let mut guard = self.notifications.lock().unwrap_or_else(|e| e.into_inner());
        while !ready() {
            guard = self.changed.wait_timeout(guard, WAKE_BACKSTOP).unwrap_or_else(|e| e.into_inner()).0;
        }
    }
}

/// The pre-training steps `cfg` asks for (0 without demonstrations): what a training state from
/// before the steps taken were recorded pre-trained for.
fn configured_pretraining(cfg: &TrainConfig) -> u64 {
    if cfg.demos.enabled() {
        cfg.demos.pretrain_steps
    } else {
        0
    }
}

impl Shared {
    /// The shared state of a run with `cfg`, resuming `state` (fresh: zero counters).
    pub fn new(cfg: &TrainConfig, actor_states: Vec<ActorState>, state: &checkpoint::TrainState) -> Shared {
        Shared {
            stop: AtomicBool::new(false),
            env_steps: AtomicU64::new(state.env_steps),
            transitions: AtomicU64::new(state.transitions),
            env_steps_elsewhere: AtomicU64::new(0),
            transitions_elsewhere: AtomicU64::new(0),
            pretrained: AtomicBool::new(!cfg.demos.enabled() || state.pretrained),
            demo_actors_done: AtomicU64::new(0),
            pretrain_steps: AtomicU64::new(state.pretrain_steps_taken(configured_pretraining(cfg))),
            grad_steps: AtomicU64::new(state.grad_steps),
            sumo_restarts: AtomicU64::new(0),
            dropped_episodes: AtomicU64::new(0),
            actor_gate_us: AtomicU64::new(0),
            wake: Wake::default(),
            actor_states: Mutex::new(actor_states),
            schedule: cfg.schedule.clone(),
            explore: cfg.explore.clone(),
        }
    }

    /// Stops every thread: sets [`Shared::stop`] and wakes the waiting actors.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
        self.wake.notify();
    }

    /// Wakes the waiting actors after the learner's counters moved (a gradient step, the end of
    /// the pre-training, rank 0's reply).
    pub fn counters_changed(&self) {
        self.wake.notify();
    }

    /// Whether actors may take another decision: they keep at most `max_lead` transitions ahead
    /// of what the learner's gradient steps allow at the update ratio (warm-up excluded).
    pub fn gate_open(&self) -> bool {
        let s = &self.schedule;
        if s.max_lead == 0 || s.updates == 0 {
            return true;
        }
        let env =
            (self.transitions.load(Ordering::Relaxed) + self.transitions_elsewhere.load(Ordering::Relaxed)) as f64;
        let pretraining = self.pretrain_steps.load(Ordering::Relaxed);
        let grad = self.grad_steps.load(Ordering::Relaxed).saturating_sub(pretraining) as f64;
        env < s.warmup as f64 + grad / s.ratio() + s.max_lead as f64
    }

    /// ε of ε-greedy now (0 unless `[explore]` sets it): its schedule counts every rank's env steps.
    pub fn epsilon(&self) -> f64 {
        let env_steps = self.env_steps.load(Ordering::Relaxed) + self.env_steps_elsewhere.load(Ordering::Relaxed);
        self.explore.epsilon(env_steps)
    }

    /// Records actor `id`'s RNG position and episode count (for the next checkpoint).
    pub fn set_actor_state(&self, id: usize, state: ActorState) {
        let mut states = self.actor_states.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = states.get_mut(id) {
            *s = state;
        }
    }

    /// Every actor's recorded state, by actor number.
    pub fn actor_states(&self) -> Vec<ActorState> {
        self.actor_states.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Demonstrations with 2,000 configured pre-training steps; updates 300 per 4,000, warm-up 200,
    /// max_lead 1: the gate is open while transitions < 200 + (grad − pre-training)/0.075 + 1.
    fn config() -> TrainConfig {
        TrainConfig::parse(
            "[run]\nactors = 1\n[demos]\nepisodes_per_actor = 2\npretrain_steps = 2000\n\
             [learner]\nbatch_size = 32\n[schedule]\nupdates = 300\nper_env_steps = 4000\nwarmup = 200\nmax_lead = 1\n",
        )
        .expect("a valid config")
    }

    fn shared_at(state: &checkpoint::TrainState, transitions: u64) -> Shared {
        let shared = Shared::new(&config(), state.actors.clone(), state);
        shared.transitions.store(transitions, Ordering::Relaxed);
        shared
    }

    #[test]
    fn gate_leaves_out_the_pretraining_steps_taken_not_the_configs() {
        // Resumed after a pre-training that took 0 steps (an --init run) with 150 gradient steps since.
        let mut state = checkpoint::TrainState::new(1);
        (state.pretrained, state.pretrain_steps, state.grad_steps) = (true, Some(0), 150);
        // 150 steps allow 200 + 150/0.075 = 2,200 transitions, and 1 of lead.
        assert!(shared_at(&state, 2_200).gate_open());
        assert!(!shared_at(&state, 2_202).gate_open());
        // With 2,000 left out (the config's, as the gate did whatever the run took), the actors wait
        // at the warm-up.
        state.pretrain_steps = Some(2000);
        assert!(!shared_at(&state, 201).gate_open());
    }

    #[test]
    fn a_state_from_before_the_steps_were_recorded_counts_the_configs() {
        let mut state = checkpoint::TrainState::new(1);
        (state.pretrained, state.grad_steps) = (true, 2_150);
        assert_eq!(state.pretrain_steps_taken(configured_pretraining(&config())), 2000);
        assert!(shared_at(&state, 2_200).gate_open());
        assert!(!shared_at(&state, 2_202).gate_open());
        // Not yet pre-trained: nothing to leave out (and the actors wait for the pre-training anyway).
        state.pretrained = false;
        assert_eq!(state.pretrain_steps_taken(2000), 0);
    }

    #[test]
    fn an_actor_waiting_at_the_gate_goes_on_after_the_gradient_step_that_opens_it() {
        let mut state = checkpoint::TrainState::new(1);
        (state.pretrained, state.pretrain_steps, state.grad_steps) = (true, Some(0), 150);
        let shared = Arc::new(shared_at(&state, 2_202));
        assert!(!shared.gate_open());
        let waiter = {
            let shared = shared.clone();
            std::thread::spawn(move || shared.wake.wait_until(|| shared.gate_open()))
        };
        // 15 more steps allow 200 more transitions.
        shared.grad_steps.store(165, Ordering::Relaxed);
        shared.counters_changed();
        waiter.join().expect("the waiter returns once the gate is open");
        assert!(shared.gate_open());
    }

    #[test]
    fn a_stop_wakes_an_actor_at_a_gate_that_stays_shut() {
        let state = checkpoint::TrainState::new(1);
        let shared = Arc::new(shared_at(&state, 1_000_000));
        let waiter = {
            let shared = shared.clone();
            std::thread::spawn(move || {
                shared.wake.wait_until(|| shared.gate_open() || shared.stop.load(Ordering::Relaxed));
                shared.gate_open()
            })
        };
        shared.request_stop();
        assert!(!waiter.join().unwrap(), "it woke for the stop, the gate still shut");
    }
}
