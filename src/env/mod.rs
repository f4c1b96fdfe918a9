//! The driving environment: one scenario episode at a time on one SUMO process (reused across
//! episodes with TraCI `load`). The agent picks a target speed each 0.1 s step; a PID turns it into
//! the ego's speed, SUMO's lane following steers, and every step returns the observation (BEV and
//! vehicle graph), the reward and, at the end, the outcome.
//!
//! [`AnyEnv`] is what applications drive: an in-process [`Env`] on TraCI, or a [`WorkerEnv`] (an
//! `Env` hosted in its own `dqgat env-worker` process) on libsumo, which holds one simulation per
//! process.

pub mod any;
pub mod episode;
pub mod fsm_ttc;
pub mod junction_check;
pub mod objective;
pub mod outcome;
pub mod pid;
pub mod policy;
pub mod seeds;
pub mod worker;

pub use any::AnyEnv;
// The junction geometry FSM-TTC reads lives with the observation (the map features read it too).
pub use crate::obs::conflicts::ConflictMap;
pub use crate::obs::{conflicts, path};
pub use episode::{Env, EnvTimes, StepResult};
pub use fsm_ttc::{FsmTtc, FsmTtcConfig};
pub use objective::Objective;
pub use outcome::{Outcome, OutcomeKind};
pub use pid::{Pid, PidConfig};
pub use policy::{ActError, Constant, Driver, Hold, Policy, Random, SumoDriver};
pub use worker::{WorkerEnv, WorkerError, WorkerOptions};

use serde::{Deserialize, Serialize};

/// The per-step reward: a collision penalty, a speed term and optional success bonus and time price.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Reward of the step with a collision (the episode ends).
    pub collision: f64,
    /// Reward per km/h of ego speed on every other 0.1 s step.
    pub per_kmh: f64,
    /// Added on the step that reaches the goal (0 in the paper).
    pub success: f64,
    /// Subtracted per simulated second on every step but a collision's (0 in the paper): a price on
    /// time that, unlike the speed term, also charges standing still.
    pub per_second: f64,
    /// Subtracted per simulated second the ego stands (below [`BLOCKING_SPEED_MPS`]) inside a junction,
    /// on one of its internal lanes (0 in the paper): the price of blocking the box. SUMO's drivers
    /// wait for a car standing in their way, so an ego that stops past its stop line and waits for
    /// them locks the junction until the time limit, which the time price alone (discounted, about
    /// `per_second × 0.5 s / (1 − γ)` for waiting forever) cannot outweigh against a collision.
    pub blocking_per_second: f64,
}

/// What the reward sees of a step's end: the ego's speed and whether it is inside a junction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EgoStep {
    /// The ego's speed, m/s.
    pub speed_mps: f64,
    /// On a junction's internal lane (SUMO's lane IDs that start with `:`).
    pub in_junction: bool,
}

impl EgoStep {
    /// The ego stands (below [`BLOCKING_SPEED_MPS`]) on a junction's internal lane: what the
    /// blocking price charges and what a training run's gridlock clock counts.
    pub fn stands_in_junction(&self) -> bool {
        self.in_junction && self.speed_mps < BLOCKING_SPEED_MPS
    }
}

/// Below this speed the ego stands (for [`RewardConfig::blocking_per_second`]), m/s.
pub const BLOCKING_SPEED_MPS: f64 = 1.0;

impl Default for RewardConfig {
    /// The paper: −50 on a collision, `v/40` (km/h) otherwise.
    fn default() -> Self {
        Self { collision: -50.0, per_kmh: 1.0 / 40.0, success: 0.0, per_second: 0.0, blocking_per_second: 0.0 }
    }
}

impl RewardConfig {
    /// The reward of one 0.1 s step that ends with the ego as `ego` says and, on the episode's
    /// last step, `outcome`.
    pub fn step(&self, ego: EgoStep, outcome: Option<&Outcome>) -> f64 {
        let price = self.per_second + if ego.stands_in_junction() { self.blocking_per_second } else { 0.0 };
        let running = self.per_kmh * ego.speed_mps * 3.6 - price * STEP_S;
        match outcome {
            Some(Outcome::Collision { .. }) => self.collision,
            Some(Outcome::Success) => running + self.success,
            _ => running,
        }
    }
}

/// SUMO's step, s: the env always simulates at 0.1 s (a decision interval repeats steps).
pub const STEP_S: f64 = 0.1;

/// Everything an env needs besides the scenario: actions, speed control, reward, observations, backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// The discrete action space: target speeds, km/h.
    pub actions_kmh: Vec<f64>,
    /// The speed controller that tracks the chosen target speed.
    pub pid: PidConfig,
    /// The per-step reward.
    pub reward: RewardConfig,
    /// SUMO speed mode of the ego: 38 = keep the acceleration and deceleration limits (bits 1, 2),
    /// drop the safe-speed and right-of-way checks (bits 0, 3) and disregard right of way inside
    /// junctions (bit 5), so that the agent can collide.
    pub speed_mode: i32,
    /// What the env observes each step (its BEV and vehicle graph): declared here, and a network
    /// is built from it.
    pub observation: crate::obs::ObservationSpec,
    /// Give up inserting the ego after this long, s (its start must be free).
    pub insert_timeout_s: f64,
    /// The observation's scene holds every vehicle within this distance of the ego, m (at least
    /// the BEV's farthest corner). The BEV and the graph keep only their own region of it; a
    /// policy that reads the scene (FSM-TTC) sees this far: 100 m is 7 s at 50 km/h.
    pub sensing_radius_m: f64,
    /// Which SUMO the env drives: `traci` (a `sumo` child over TCP) or `libsumo` (SUMO inside a
    /// worker process per env).
    pub backend: crate::sim::Backend,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            actions_kmh: vec![0.0, 10.0, 20.0, 30.0, 40.0],
            pid: PidConfig::default(),
            reward: RewardConfig::default(),
            speed_mode: 38,
            observation: crate::obs::ObservationSpec::default(),
            insert_timeout_s: 60.0,
            sensing_radius_m: 100.0,
            backend: crate::sim::Backend::Traci,
        }
    }
}

/// Whether the ego stands in a queue: a standing vehicle just ahead of it in its direction.
pub fn is_queued(scene: &crate::obs::Scene) -> bool {
    const AHEAD_M: f64 = 12.0;
    let frame = scene.ego_frame();
    let ego = &scene.ego;
    ego.speed < 0.5
        && scene.others.iter().any(|v| {
            let p = frame.point(v.centre());
            let rear_x = p[0] - v.length / 2.0;
            let along = crate::env::path::angle_between(v.yaw(), ego.yaw()) < 0.6;
            v.speed < 0.5 && along && p[1].abs() < 1.6 && rear_x > 0.0 && rear_x - ego.length / 2.0 < AHEAD_M
        })
}

/// Why the environment could not go on.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// SUMO failed or refused a command.
    #[error(transparent)]
    Traci(#[from] crate::traci::TraciError),
    /// The episode's route file could not be written.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The ego's start stayed blocked for `insert_timeout_s`.
    #[error("SUMO could not insert the ego at its start in {scenario} within {seconds} s (seed {seed}): its start is blocked")]
    EgoNotInserted {
        /// The scenario's name.
        scenario: String,
        /// The episode seed.
        seed: u64,
        /// How long SUMO tried, s.
        seconds: f64,
    },
    /// An action index outside the action space.
    #[error("action {action} is not one of the {n} actions")]
    BadAction {
        /// The index asked for.
        action: usize,
        /// Number of actions.
        n: usize,
    },
    /// `step` with no episode running.
    #[error("step before reset, or after the episode ended: call reset first")]
    NotRunning,
    /// The policy could not choose an action (a model that does not fit the observation).
    #[error(transparent)]
    Policy(#[from] ActError),
    /// The env's worker process failed (see [`WorkerError`]).
    #[error(transparent)]
    Worker(#[from] WorkerError),
}

impl EnvError {
    /// True when the env's simulation is gone (SUMO or its worker crashed, hung or broke the
    /// protocol): drop the env, or reset it, to start a fresh one. Callers restart on these.
    pub fn is_fatal(&self) -> bool {
        match self {
            EnvError::Traci(e) | EnvError::Scenario(crate::scenario::ScenarioError::Traci(e)) => e.is_fatal(),
            EnvError::Worker(e) => e.is_fatal(),
            _ => false,
        }
    }
}
