//! [`WorkerEnv`]: `Env`'s API on an env in a worker process. The worker starts on the first reset
//! (as `Env` starts SUMO on its first reset); a worker lost to a fatal error is replaced on the
//! next reset.

use super::packing::WireObservation;
use super::process::{worker_exe, WorkerProcess};
use super::protocol::{Reply, Request, Status};
use super::{WorkerError, WorkerOptions};
use crate::env::{Driver, EnvConfig, EnvError, EnvTimes, StepResult};
use crate::obs::Observation;
use crate::scenario::{Density, Scenario};
use std::time::{Duration, Instant};

/// An [`Env`](crate::env::Env) in a `dqgat env-worker` process, with `Env`'s API; the worker
/// starts on the first reset and is replaced after a fatal error.
pub struct WorkerEnv {
    /// The hosted env's configuration (actions, reward, observations, backend).
    pub config: EnvConfig,
    options: WorkerOptions,
    driver: Driver,
    /// The current episode's scenario (None before the first reset).
    scenario: Option<Scenario>,
    worker: Option<WorkerProcess>,
    /// As the worker last reported it.
    status: Status,
    /// Accumulated over every worker this env has had.
    times: EnvTimes,
    running: bool,
}

impl WorkerEnv {
    /// A worker env with the default [`WorkerOptions`]; nothing starts until the first reset.
    pub fn new(config: EnvConfig) -> Self {
        Self::with_options(config, WorkerOptions::default())
    }

    /// A worker env run as `options` say; nothing starts until the first reset.
    pub fn with_options(config: EnvConfig, options: WorkerOptions) -> Self {
        Self {
            config,
            options,
            driver: Driver::Policy,
            scenario: None,
            worker: None,
            status: Status::default(),
            times: EnvTimes::default(),
            running: false,
        }
    }

    /// Who drives the ego from the next reset on.
    pub fn set_driver(&mut self, driver: Driver) {
        self.driver = driver;
    }

    /// The current episode's scenario.
    pub fn scenario(&self) -> Option<&Scenario> {
        self.scenario.as_ref()
    }

    /// The worker's SUMO process id (the worker's own under libsumo); None while no worker runs.
    pub fn sumo_pid(&self) -> Option<u32> {
        self.worker.as_ref().and(self.status.sumo_pid)
    }

    /// The worker process id; None while no worker runs.
    pub fn worker_pid(&self) -> Option<u32> {
        self.worker.as_ref().map(WorkerProcess::pid)
    }

    /// Where this env's time went so far, seen from here: a reset's time includes starting the
    /// worker, and a step's SUMO time the round trip to the worker.
    pub fn times(&self) -> EnvTimes {
        self.times
    }

    /// Episode time so far, s.
    pub fn elapsed(&self) -> f64 {
        self.status.elapsed
    }

    /// `Env::background_collisions` of the current episode.
    pub fn background_collisions(&self) -> u32 {
        self.status.background_collisions
    }

    /// A new episode in the worker (a fresh worker if there is none).
    pub async fn reset(
        &mut self,
        scenario: &Scenario,
        density: Option<Density>,
        seed: u64,
    ) -> Result<Observation, EnvError> {
        let t0 = Instant::now();
        self.running = false;
        self.scenario = Some(scenario.clone());
        let request = Request::Reset { scenario: Box::new(scenario.clone()), density, seed, driver: self.driver };
        let result = match self.ensure_worker().await {
            Ok(()) => self.call(&request, self.options.reset_timeout).await,
            Err(e) => Err(e),
        };
        self.times.reset_s += t0.elapsed().as_secs_f64();
        match result? {
            Reply::Reset { observation, .. } => {
                let observation = self.unpack("reset", *observation)?;
                self.running = true;
                tracing::debug!(worker = self.worker_pid(), sumo = self.sumo_pid(), "env worker reset");
                Ok(observation)
            }
            other => Err(self.unexpected("reset", other)),
        }
    }

    /// Applies `action` for one step.
    pub async fn step(&mut self, action: usize) -> Result<StepResult, EnvError> {
        self.step_request(Request::Step { action: action as u64 }).await.map(|(step, _)| step)
    }

    /// Holds `action` for one decision of up to `steps` steps, in one round trip (see
    /// `Env::step_decision`).
    pub async fn step_decision(&mut self, action: usize, steps: u32) -> Result<(StepResult, u32), EnvError> {
        self.step_request(Request::StepDecision { action: action as u64, steps }).await
    }

    async fn step_request(&mut self, request: Request) -> Result<(StepResult, u32), EnvError> {
        if !self.running || self.worker.is_none() {
            return Err(EnvError::NotRunning);
        }
        let (t0, before) = (Instant::now(), self.status.times);
        let reply = self.call(&request, self.options.timeout).await;
        self.account_step(t0.elapsed(), before);
        match reply? {
            Reply::Step { step, taken, .. } => {
                let step = *step;
                if step.outcome.is_some() {
                    self.running = false;
                }
                let outcome = step.outcome.map(Into::into);
                let observation = self.unpack("step", step.observation)?;
                Ok((StepResult { observation, reward: step.reward, outcome, in_junction: step.in_junction }, taken))
            }
            other => Err(self.unexpected("step", other)),
        }
    }

    /// The worker's step and observation times, and the round trip's overhead counted as SUMO's
    /// (waiting for the simulation), so that the parts add up to the wall time seen here.
    fn account_step(&mut self, wall: Duration, before: super::wire::WireTimes) {
        let now = self.status.times;
        let observe = (now.observe_s - before.observe_s).max(0.0);
        self.times.steps += now.steps.saturating_sub(before.steps);
        self.times.observe_s += observe;
        self.times.sumo_s += (wall.as_secs_f64() - observe).max(now.sumo_s - before.sumo_s);
    }

    /// Ends the worker and its SUMO in order.
    pub async fn close(mut self) -> Result<(), EnvError> {
        let Some(mut worker) = self.worker.take() else { return Ok(()) };
        let reply = worker.call(&Request::Close, self.options.timeout).await;
        // The worker exits right after its reply; it is killed if it lingers.
        worker.finish(Duration::from_secs(5)).await;
        match reply? {
            Reply::Done => Ok(()),
            Reply::Failed { error, .. } => Err(error.into()),
            other => Err(self.unexpected("close", other)),
        }
    }

    async fn ensure_worker(&mut self) -> Result<(), EnvError> {
        if self.worker.is_some() {
            return Ok(());
        }
        let exe = worker_exe(self.options.exe.as_deref())?;
        // Part of a reset, under its deadline: loading the binary (libtorch with it) can take seconds.
        let deadline = self.options.reset_timeout;
        let mut worker = WorkerProcess::spawn(&exe, deadline).await?;
        match worker.call(&Request::Init { config: Box::new(self.config.clone()) }, deadline).await? {
            Reply::Done => {}
            Reply::Failed { error, .. } => return Err(error.into()),
            other => return Err(self.unexpected("init", other)),
        }
        tracing::debug!(worker = worker.pid(), exe = %exe.display(), "env worker started");
        self.status = Status::default();
        self.worker = Some(worker);
        Ok(())
    }

    /// One request: the reply, with the worker's status taken in; a failure reported by the env in
    /// the worker as the env's error; a lost worker dropped (the next reset starts another).
    async fn call(&mut self, request: &Request, timeout: Duration) -> Result<Reply, EnvError> {
        let worker = self.worker.as_mut().ok_or(EnvError::NotRunning)?;
        match worker.call(request, timeout).await {
            Ok(Reply::Failed { error, status }) => {
                self.status = status;
                let e = EnvError::from(error);
                if e.is_fatal() {
                    // The hosted env's SUMO is gone: this worker is done (it exits at EOF).
                    self.worker = None;
                    self.running = false;
                }
                Err(e)
            }
            Ok(reply) => {
                if let Reply::Reset { status, .. } | Reply::Step { status, .. } = &reply {
                    self.status = *status;
                }
                Ok(reply)
            }
            Err(e) => {
                tracing::debug!("env worker lost: {e}");
                self.worker = None;
                self.running = false;
                Err(e.into())
            }
        }
    }

    fn unpack(&mut self, request: &'static str, wire: WireObservation) -> Result<Observation, EnvError> {
        wire.into_observation().map_err(|reason| self.broken(request, reason))
    }

    /// A reply that does not answer the request: the protocol is broken, the worker is dropped.
    fn unexpected(&mut self, request: &'static str, reply: Reply) -> EnvError {
        self.broken(request, format!("answered with {}", reply_name(&reply)))
    }

    fn broken(&mut self, request: &'static str, reason: String) -> EnvError {
        let pid = self.worker.take().map_or(0, |w| w.pid());
        self.running = false;
        EnvError::Worker(WorkerError::Protocol { pid, request, reason })
    }
}

fn reply_name(reply: &Reply) -> &'static str {
    match reply {
        Reply::Hello { .. } => "a greeting",
        Reply::Done => "done",
        Reply::Reset { .. } => "a reset's observation",
        Reply::Step { .. } => "a step",
        Reply::Failed { .. } => "a failure",
    }
}
