//! [`AnyEnv`]: the env applications drive, on the backend its config names: TraCI in this process
//! ([`Env`], one `sumo` child per env), or libsumo in a worker process ([`WorkerEnv`]: libsumo
//! holds one simulation per process, so envs that run side by side each need their own).

use super::worker::{WorkerEnv, WorkerOptions};
use super::{Driver, Env, EnvConfig, EnvError, EnvTimes, StepResult};
use crate::obs::Observation;
use crate::scenario::{Density, Scenario};
use crate::sim::Backend;

// Both variants hold a config of several hundred bytes; an env is made once per thread.
/// An env on the backend its config names: in this process, or in a worker process.
#[allow(clippy::large_enum_variant)]
pub enum AnyEnv {
    /// An env in this process, with a `sumo` child over TraCI.
    Local(Env),
    /// An env hosted in a `dqgat env-worker` process (libsumo, or TraCI on request).
    Worker(WorkerEnv),
}

impl AnyEnv {
    /// A worker for `Backend::Libsumo`, an in-process env for `Backend::Traci`; SUMO (and the
    /// worker) start on the first reset.
    pub fn new(config: EnvConfig) -> Self {
        match config.backend {
            Backend::Traci => AnyEnv::Local(Env::new(config)),
            Backend::Libsumo => AnyEnv::Worker(WorkerEnv::new(config)),
        }
    }

    /// An env in a worker process whatever the backend (a TraCI env in a worker behaves exactly
    /// as one in this process).
    pub fn worker(config: EnvConfig, options: WorkerOptions) -> Self {
        AnyEnv::Worker(WorkerEnv::with_options(config, options))
    }

    /// The env's settings.
    pub fn config(&self) -> &EnvConfig {
        match self {
            AnyEnv::Local(e) => &e.config,
            AnyEnv::Worker(e) => &e.config,
        }
    }

    /// What the env observes each step (its BEV and graph).
    pub fn observation_spec(&self) -> &crate::obs::ObservationSpec {
        &self.config().observation
    }

    /// Who drives the ego from the next reset on.
    pub fn set_driver(&mut self, driver: Driver) {
        match self {
            AnyEnv::Local(e) => e.set_driver(driver),
            AnyEnv::Worker(e) => e.set_driver(driver),
        }
    }

    /// The current episode's scenario.
    pub fn scenario(&self) -> Option<&Scenario> {
        match self {
            AnyEnv::Local(e) => e.scenario(),
            AnyEnv::Worker(e) => e.scenario(),
        }
    }

    /// A new episode of `scenario` with `density` traffic (or none) drawn from `seed` ([`Env::reset`]).
    pub async fn reset(
        &mut self,
        scenario: &Scenario,
        density: Option<Density>,
        seed: u64,
    ) -> Result<Observation, EnvError> {
        match self {
            AnyEnv::Local(e) => e.reset(scenario, density, seed).await,
            AnyEnv::Worker(e) => e.reset(scenario, density, seed).await,
        }
    }

    /// Applies `action` (an index into the target speeds) for one 0.1 s step ([`Env::step`]).
    pub async fn step(&mut self, action: usize) -> Result<StepResult, EnvError> {
        match self {
            AnyEnv::Local(e) => e.step(action).await,
            AnyEnv::Worker(e) => e.step(action).await,
        }
    }

    /// One decision of up to `steps` steps holding `action` (one round trip to a worker).
    pub async fn step_decision(&mut self, action: usize, steps: u32) -> Result<(StepResult, u32), EnvError> {
        match self {
            AnyEnv::Local(e) => e.step_decision(action, steps).await,
            AnyEnv::Worker(e) => e.step_decision(action, steps).await,
        }
    }

    /// Episode time so far, s.
    pub fn elapsed(&self) -> f64 {
        match self {
            AnyEnv::Local(e) => e.elapsed(),
            AnyEnv::Worker(e) => e.elapsed(),
        }
    }

    /// Where the env's time went so far ([`EnvTimes`]).
    pub fn times(&self) -> EnvTimes {
        match self {
            AnyEnv::Local(e) => e.times(),
            AnyEnv::Worker(e) => e.times(),
        }
    }

    /// Background vehicles in collisions this episode, the ego not involved (`Env::background_collisions`).
    pub fn background_collisions(&self) -> u32 {
        match self {
            AnyEnv::Local(e) => e.background_collisions(),
            AnyEnv::Worker(e) => e.background_collisions(),
        }
    }

    /// SUMO's process id (a worker's own under libsumo).
    pub fn sumo_pid(&self) -> Option<u32> {
        match self {
            AnyEnv::Local(e) => e.sumo_pid(),
            AnyEnv::Worker(e) => e.sumo_pid(),
        }
    }

    /// Ends SUMO (and the worker).
    pub async fn close(self) -> Result<(), EnvError> {
        match self {
            AnyEnv::Local(e) => e.close().await,
            AnyEnv::Worker(e) => e.close().await,
        }
    }
}
