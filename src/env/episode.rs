//! `Env::reset` and `Env::step`. Per step the env sends one message (the ego's speed and the step)
//! and reads everything from subscriptions: the observation's context around the ego, the ego's
//! road position, and the simulation's colliding / teleporting / arrived vehicles.

use super::{Driver, EgoStep, EnvConfig, EnvError, Outcome, Pid};
use crate::obs::{Observation, Observer, Scene};
use crate::scenario::{Density, EpisodeFiles, Scenario, SumoOptions, TrafficDraw, EGO_ID};
use crate::sim::{Sim, Simulation};
use crate::traci::constants as c;
use crate::traci::{SubscriptionResponse, VarResults};
use std::collections::HashMap;

/// Where an env's time went since it was created, s (for `dqgat bench env`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnvTimes {
    /// In resets: loading SUMO, the warm-up, inserting the ego.
    pub reset_s: f64,
    /// In steps, waiting for SUMO (the command round trip and the simulation step).
    pub sumo_s: f64,
    /// In steps, building observations (BEV and graph) and outcomes.
    pub observe_s: f64,
    /// SUMO steps taken (0.1 s each).
    pub steps: u64,
}

/// What a step returns.
#[derive(Debug, Clone)]
pub struct StepResult {
    /// The observation after the step (the last one seen when the ego has just left the simulation).
    pub observation: Observation,
    /// The step's reward.
    pub reward: f64,
    /// `Some` on the last step of the episode.
    pub outcome: Option<Outcome>,
    /// The ego ended the step on a junction's internal lane (for the reward's blocking price and
    /// the objective audit of `dqgat eval`).
    pub in_junction: bool,
}

impl StepResult {
    /// The ego at the step's end, as the reward sees it.
    pub fn ego(&self) -> EgoStep {
        EgoStep { speed_mps: self.observation.scene.ego.speed, in_junction: self.in_junction }
    }
}

/// The ego's own variable subscription in a step's results (absent once it has left).
fn ego_vars(subs: &[SubscriptionResponse]) -> Option<&VarResults> {
    subs.iter().filter(|r| r.object_id == EGO_ID).find_map(SubscriptionResponse::variables)
}

/// The edge the ego is on (`:`-prefixed inside a junction).
fn ego_road(subs: &[SubscriptionResponse]) -> Option<String> {
    ego_vars(subs)?.get(c::VAR_ROAD_ID).and_then(Result::ok)
}

/// The simulation settings of every episode: collisions stay observable (`warn`: the ego is not
/// removed before we see it) and nothing teleports (a jam ends in a timeout instead).
fn sumo_options() -> SumoOptions {
    SumoOptions { collision_action: "warn".into(), time_to_teleport: -1.0, ..SumoOptions::default() }
}

const EGO_VARS: [u8; 2] = [c::VAR_ROAD_ID, c::VAR_LANEPOSITION];
const SIM_VARS: [u8; 3] =
    [c::VAR_COLLIDING_VEHICLES_IDS, c::VAR_TELEPORT_STARTING_VEHICLES_IDS, c::VAR_ARRIVED_VEHICLES_IDS];

/// SUMO's speed mode with every check on: safe speed, the acceleration limits, right of way.
const SPEED_MODE_ALL_CHECKS: i32 = 31;
/// Lane-change mode 0: no strategic, cooperative, speed-gain or keep-right changes.
const EGO_KEEPS_ITS_LANE: i32 = 0;

/// Observers (static maps) an env keeps for the scenarios it drives.
pub const OBSERVER_CACHE: usize = 32;

/// The driving environment on one SUMO, in this process: reset to a scenario episode, then step
/// with target-speed actions until an [`Outcome`].
pub struct Env {
    /// Actions, speed control, reward, observations and backend.
    pub config: EnvConfig,
    /// The current episode's scenario (None before the first reset).
    scenario: Option<Scenario>,
    /// One observer (static map) per scenario seen, built on first use; at most
    /// [`OBSERVER_CACHE`], the least recently used dropped first (a pool of generated junctions
    /// holds hundreds of nets, each map a few MB).
    observers: HashMap<String, (Observer, u64)>,
    /// Resets so far: the observers' recency.
    resets: u64,
    driver: Driver,
    sim: Option<Sim>,
    files: Option<EpisodeFiles>,
    pid: Pid,
    /// Simulation time when the ego appeared, s.
    started: f64,
    now: f64,
    speed: f64,
    running: bool,
    last: Option<Observation>,
    times: EnvTimes,
    /// Background vehicles seen in collisions this episode, the ego not involved: SUMO's own
    /// drivers collide now and then in dense traffic (docs/SCENARIOS.md); eval reports the trials.
    background_colliders: std::collections::HashSet<String>,
}

impl Env {
    /// SUMO starts on the first reset; later resets reuse it, whatever the scenario.
    pub fn new(config: EnvConfig) -> Self {
        let pid = Pid::new(config.pid.clone());
        Self {
            config,
            scenario: None,
            observers: HashMap::new(),
            resets: 0,
            driver: Driver::Policy,
            sim: None,
            files: None,
            pid,
            started: 0.0,
            now: 0.0,
            speed: 0.0,
            running: false,
            last: None,
            times: EnvTimes::default(),
            background_colliders: Default::default(),
        }
    }

    /// The SUMO process id (the same across resets); None before the first reset and on libsumo,
    /// where SUMO runs inside this process.
    pub fn sumo_pid(&self) -> Option<u32> {
        self.sim.as_ref().and_then(Simulation::pid)
    }

    /// Which SUMO this env drives (`SUMO 1.15.0 (TraCI API 20)`), once started.
    pub fn sumo_version(&self) -> Option<String> {
        self.sim.as_ref().map(Simulation::describe)
    }

    /// What this env observes each step (its BEV and graph): what a policy's network must take.
    pub fn observation_spec(&self) -> &crate::obs::ObservationSpec {
        &self.config.observation
    }

    /// Who drives the ego from the next reset on.
    pub fn set_driver(&mut self, driver: Driver) {
        self.driver = driver;
    }

    /// The current episode's scenario.
    pub fn scenario(&self) -> Option<&Scenario> {
        self.scenario.as_ref()
    }

    /// A new episode of `scenario` with `density` traffic (or none) drawn from `seed`: background
    /// traffic for the scenario's warm-up, then the ego at its start, standing.
    pub async fn reset(
        &mut self,
        scenario: &Scenario,
        density: Option<Density>,
        seed: u64,
    ) -> Result<Observation, EnvError> {
        let t0 = std::time::Instant::now();
        let obs = self.reset_inner(scenario, density, seed).await;
        self.times.reset_s += t0.elapsed().as_secs_f64();
        obs
    }

    async fn reset_inner(
        &mut self,
        scenario: &Scenario,
        density: Option<Density>,
        seed: u64,
    ) -> Result<Observation, EnvError> {
        self.running = false;
        self.resets += 1;
        if !self.observers.contains_key(&scenario.name) {
            if self.observers.len() >= OBSERVER_CACHE {
                let oldest = self.observers.iter().min_by_key(|(_, (_, used))| *used).map(|(k, _)| k.clone());
                oldest.map(|k| self.observers.remove(&k));
            }
            let observer =
                Observer::new(scenario, self.config.observation.bev.clone(), self.config.observation.graph.clone());
            self.observers.insert(scenario.name.clone(), (observer, 0));
        }
        if let Some(entry) = self.observers.get_mut(&scenario.name) {
            entry.1 = self.resets;
        }
        self.scenario = Some(scenario.clone());
        let s = scenario;
        let horizon_s = s.warmup_s + s.time_limit_s + self.config.insert_timeout_s + 10.0;
        let files = EpisodeFiles::write(s, density.map(|density| TrafficDraw { density, seed, horizon_s }))?;
        let args = s.sumo_args(&files, seed, &sumo_options());
        match &mut self.sim {
            Some(sim) => sim.load(&args).await?,
            None => self.sim = Some(Sim::start(self.config.backend, &args).await?),
        }
        self.files = Some(files);
        let client = self.sim.as_mut().expect("started above");
        client.step_to(s.warmup_s).await?;
        let max_steps = (self.config.insert_timeout_s / 0.1).round() as usize;
        if s.insert_ego(client, max_steps).await?.is_none() {
            return Err(EnvError::EgoNotInserted {
                scenario: s.name.clone(),
                seed,
                seconds: self.config.insert_timeout_s,
            });
        }
        // The ego keeps the lane it was inserted on, the one its map follows (`Scenario::start_lane`).
        client.set_lane_change_mode(EGO_ID, EGO_KEEPS_ITS_LANE).await?;
        let observer = &mut self.observers.get_mut(&s.name).expect("inserted above").0;
        match self.driver {
            Driver::Policy => {
                client.set_speed_mode(EGO_ID, self.config.speed_mode).await?;
                client.set_speed(EGO_ID, 0.0).await?;
            }
            Driver::Sumo => {
                client.set_speed_mode(EGO_ID, SPEED_MODE_ALL_CHECKS).await?;
                let top = self.config.actions_kmh.iter().copied().fold(0.0, f64::max) / 3.6;
                client.set_max_speed(EGO_ID, top).await?;
            }
        }
        let graph_radius = self.config.observation.graph.radius_m.unwrap_or(0.0);
        let radius = crate::obs::context_radius(&self.config.observation.bev)
            .max(self.config.sensing_radius_m)
            .max(graph_radius);
        let vehicles = c::CMD_GET_VEHICLE_VARIABLE;
        client.subscribe_context(vehicles, EGO_ID, vehicles, radius, &crate::obs::CONTEXT_VARS).await?;
        client.subscribe(vehicles, EGO_ID, &EGO_VARS).await?;
        client.subscribe(c::CMD_GET_SIM_VARIABLE, "", &SIM_VARS).await?;
        self.started = client.time().await?;
        self.background_colliders.clear();
        observer.reset();
        self.pid.reset();
        let subs = client.step().await?;
        self.now = self.started + 0.1;
        let scene = Scene::from_context(self.now, EGO_ID, &subs).ok_or(EnvError::NotRunning)?;
        self.speed = scene.ego.speed;
        let obs = observer.observe(scene);
        self.last = Some(obs.clone());
        self.running = true;
        Ok(obs)
    }

    /// Applies `action` (an index into the target speeds) for one step.
    pub async fn step(&mut self, action: usize) -> Result<StepResult, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        let n = self.config.actions_kmh.len();
        let target = *self.config.actions_kmh.get(action).ok_or(EnvError::BadAction { action, n })? / 3.6;
        let v = self.pid.next_speed(target, self.speed, 0.1);
        let sim = self.sim.as_mut().ok_or(EnvError::NotRunning)?;
        let t0 = std::time::Instant::now();
        let subs = match self.driver {
            Driver::Policy => sim.set_speed_and_step(EGO_ID, v).await?,
            Driver::Sumo => sim.step().await?,
        };
        let t1 = std::time::Instant::now();
        self.times.sumo_s += (t1 - t0).as_secs_f64();
        self.times.steps += 1;
        self.now += 0.1;
        let scene = Scene::from_context(self.now, EGO_ID, &subs);
        let observer = self.scenario.as_ref().and_then(|s| self.observers.get_mut(&s.name)).map(|e| &mut e.0);
        let observation = match (scene, observer) {
            (Some(scene), Some(observer)) => {
                self.speed = scene.ego.speed;
                observer.observe(scene)
            }
            _ => self.last.clone().ok_or(EnvError::NotRunning)?,
        };
        // The ego's edge, read once: the goal check and the blocking price both need it.
        let road = ego_road(&subs);
        let outcome = self.outcome(&subs, road.as_deref(), &observation.scene).await?;
        let in_junction = road.is_some_and(|road| road.starts_with(':'));
        let reward = self.config.reward.step(EgoStep { speed_mps: self.speed, in_junction }, outcome.as_ref());
        if outcome.is_some() {
            self.running = false;
        }
        self.last = Some(observation.clone());
        self.times.observe_s += t1.elapsed().as_secs_f64();
        Ok(StepResult { observation, reward, outcome, in_junction })
    }

    /// Holds `action` for one decision of up to `steps` SUMO steps (fewer if the episode ends):
    /// the last step's observation and outcome with the decision's summed reward, and the steps
    /// taken.
    pub async fn step_decision(&mut self, action: usize, steps: u32) -> Result<(StepResult, u32), EnvError> {
        let mut reward = 0.0;
        let mut taken = 0;
        loop {
            let step = self.step(action).await?;
            reward += step.reward;
            taken += 1;
            if step.outcome.is_some() || taken >= steps.max(1) {
                return Ok((StepResult { reward, ..step }, taken));
            }
        }
    }

    /// Collision first, then success, then the ego's disappearance, then the time limit.
    /// `scene` is this step's (for telling a jam from a frozen policy at the time limit).
    /// `road` is the ego's edge this step ([`ego_road`]).
    async fn outcome(
        &mut self,
        subs: &[SubscriptionResponse],
        road: Option<&str>,
        scene: &Scene,
    ) -> Result<Option<Outcome>, EnvError> {
        let sim = subs.iter().find(|r| r.object_id.is_empty()).and_then(|r| r.variables());
        let ids = |var: u8| -> Vec<String> { sim.and_then(|v| v.get(var)).and_then(Result::ok).unwrap_or_default() };
        let colliding = ids(c::VAR_COLLIDING_VEHICLES_IDS);
        if !colliding.iter().any(|id| id == EGO_ID) {
            self.background_colliders.extend(colliding);
        } else {
            let sim = self.sim.as_mut().ok_or(EnvError::NotRunning)?;
            let collisions = sim.collisions().await?;
            let col = collisions.into_iter().find(|c| c.collider == EGO_ID || c.victim == EGO_ID);
            let (other, kind, lane) = match col {
                Some(c) => (if c.collider == EGO_ID { c.victim } else { c.collider }, c.kind, c.lane),
                None => (String::new(), String::new(), String::new()),
            };
            return Ok(Some(Outcome::Collision { other, kind, lane }));
        }
        let scenario = self.scenario.as_ref().ok_or(EnvError::NotRunning)?;
        if let Some(vars) = ego_vars(subs) {
            let pos: f64 = vars.get(c::VAR_LANEPOSITION).and_then(Result::ok).unwrap_or(0.0);
            if scenario.ego.reached_goal(road.unwrap_or_default(), pos) {
                return Ok(Some(Outcome::Success));
            }
        } else {
            let reason = if ids(c::VAR_TELEPORT_STARTING_VEHICLES_IDS).iter().any(|id| id == EGO_ID) {
                "the ego was teleported"
            } else if ids(c::VAR_ARRIVED_VEHICLES_IDS).iter().any(|id| id == EGO_ID) {
                "the ego left its route's end before the goal"
            } else {
                "the ego vanished from the simulation"
            };
            return Ok(Some(Outcome::Error { reason: reason.into() }));
        }
        if self.now - self.started >= scenario.time_limit_s - 1e-9 {
            return Ok(Some(Outcome::Timeout { jammed: super::is_queued(scene) }));
        }
        Ok(None)
    }

    /// The simulation, for tools and tests that stage situations (policies never get it).
    pub fn sumo(&mut self) -> Option<&mut Sim> {
        self.sim.as_mut()
    }

    /// Where this env's time went so far.
    pub fn times(&self) -> EnvTimes {
        self.times
    }

    /// Episode time so far, s.
    pub fn elapsed(&self) -> f64 {
        self.now - self.started
    }

    /// How many background vehicles were in collisions (the ego not among them) this episode.
    pub fn background_collisions(&self) -> u32 {
        self.background_colliders.len() as u32
    }

    /// Ends SUMO.
    pub async fn close(mut self) -> Result<(), EnvError> {
        if let Some(sim) = self.sim.take() {
            sim.close().await?;
        }
        Ok(())
    }
}
