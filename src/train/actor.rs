//! An actor: one thread, one SUMO (one [`AnyEnv`] reused across episodes, in a worker process on
//! libsumo), its own RNG seeded `base_seed + id`. Each episode picks a training scenario and
//! density; every step asks the inference service for an action and sends the transition to the
//! learner. A SUMO (or worker) that dies or hangs is restarted with backoff; only the broken
//! episode is dropped.

use super::config::Demonstrator;
use super::inference::InferenceClient;
use super::{Shared, ToLearner};
use crate::agent::batch::HostInput;
use crate::agent::nets::QNetConfig;
use crate::agent::replay::{BitplaneCodec, ObservationCodec};
use crate::env::{ActError, AnyEnv, EgoStep, EnvConfig, EnvError, Outcome, OutcomeKind};
use crate::scenario::{Density, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::atomic::Ordering;
use std::sync::mpsc::Sender;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The policy an actor's failure to act names: the network being trained, through the inference service.
const LEARNED: &str = "dqgat (the network being trained)";

/// Consecutive SUMO failures an actor survives before training stops with an error.
pub const MAX_SUMO_RESTARTS: u32 = 5;

/// Where an actor's random stream stands at the start of its current episode: a resumed actor
/// replays that episode's draw.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActorState {
    /// ChaCha8 word position (a u128, as a decimal string).
    pub rng_position: String,
    /// Episodes this actor has started (its next traffic seed is `base + id·10⁷ + episode`).
    pub episode: u64,
}

impl ActorState {
    /// An actor that has not started: RNG at its seed, episode 0.
    pub fn fresh() -> ActorState {
        ActorState { rng_position: "0".into(), episode: 0 }
    }
}

/// One finished episode, for the log and the rates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRecord {
    /// The actor that drove it.
    pub actor: usize,
    /// Scenario name.
    pub scenario: String,
    /// Traffic density.
    pub density: Density,
    /// Traffic seed of the episode.
    pub seed: u64,
    /// How it ended (a jam is its own kind here; [`OutcomeKind::Gridlock`] when the actor ended it).
    pub outcome: OutcomeKind,
    /// Env steps (0.1 s) the ego drove.
    pub steps: u32,
    /// Undiscounted sum of its rewards.
    pub reward: f64,
    /// Simulated seconds from the ego's appearance.
    pub time_s: f64,
    /// FSM-TTC drove (a demonstration).
    pub demo: bool,
}

impl EpisodeRecord {
    /// Whether the ego reached its goal.
    pub fn success(&self) -> bool {
        self.outcome == OutcomeKind::Success
    }
}

/// What an actor needs, fixed for the run.
pub struct ActorPlan {
    /// Actor number: its RNG seed is `base_seed + id`.
    pub id: usize,
    /// The run's base seed (`run.base_seed`).
    pub base_seed: u64,
    /// Scenarios the actor draws its episodes from.
    pub scenarios: Arc<Vec<Scenario>>,
    /// Densities the actor draws from.
    pub densities: Vec<Density>,
    /// Or a continuum of traffic levels (`run.density`), which replaces `densities`.
    pub levels: Option<super::config::LevelRange>,
    /// The env it drives (observation, reward, backend).
    pub env: EnvConfig,
    /// The network its inference requests are for.
    pub net: QNetConfig,
    /// How its observations are packed for the replay.
    pub codec: BitplaneCodec,
    /// Where it starts (a resumed run's RNG position and episode count).
    pub start: ActorState,
    /// Decision interval and n-step returns.
    pub mdp: super::config::MdpConfig,
    /// γ per decision (for the n-step sums).
    pub gamma: f64,
    /// Demonstrations: the demonstrators drive this actor's first `demos.episodes_per_actor`
    /// episodes, in turn (`DemoConfig::demonstrator`).
    pub demos: super::config::DemoConfig,
    /// The FSM-TTC driver of its demonstrations.
    pub demo_policy: crate::env::FsmTtcConfig,
    /// `[options]`: the network's action i hands decision to the model in `options[i]`, which
    /// picks the target speed (empty: the action is the target speed).
    pub options: Vec<std::path::PathBuf>,
}

/// Times one actor spent, s (for `dqgat bench train`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ActorTimes {
    /// Stepping SUMO, s.
    pub sumo_s: f64,
    /// Building observations (BEV and graph), s.
    pub observe_s: f64,
    /// Resetting episodes (traffic files, SUMO load, warm-up), s.
    pub reset_s: f64,
    /// Waiting for the inference service.
    pub infer_s: f64,
    /// Held back by the update ratio (the learner is behind).
    pub gate_s: f64,
    /// Encoding observations for the replay.
    pub encode_s: f64,
}

impl ActorTimes {
    /// Adds the SUMO, observation and reset times of an env this actor is done with.
    fn add_env(&mut self, t: crate::env::EnvTimes) {
        self.sumo_s += t.sumo_s;
        self.observe_s += t.observe_s;
        self.reset_s += t.reset_s;
    }
}

/// Runs until `shared.stop`; returns the actor's times, or why it had to give up.
pub fn run(plan: ActorPlan, shared: Arc<Shared>, infer: InferenceClient, tx: Sender<ToLearner>) -> ActorTimes {
    let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            let _ = tx.send(ToLearner::Failed(format!("actor {}: cannot start an async runtime: {e}", plan.id)));
            return ActorTimes::default();
        }
    };
    let mut actor = Actor::new(plan, shared, infer, tx);
    let result = rt.block_on(actor.run());
    if let Err(e) = result {
        actor.shared.request_stop();
        let _ = actor.tx.send(ToLearner::Failed(e));
    }
    let mut times = actor.times;
    if let Some(env) = actor.env.take() {
        times.add_env(env.times());
        let _ = rt.block_on(env.close());
    }
    times
}

struct Actor {
    plan: ActorPlan,
    shared: Arc<Shared>,
    infer: InferenceClient,
    tx: Sender<ToLearner>,
    rng: ChaCha8Rng,
    episode: u64,
    env: Option<AnyEnv>,
    times: ActorTimes,
    /// This actor counted itself in `demo_actors_done`.
    demos_reported: bool,
    /// The loaded `plan.options`.
    options: Vec<crate::agent::policy::QPolicy>,
}

/// How an episode ended, for the actor's loop.
enum EpisodeEnd {
    Finished(EpisodeRecord),
    /// The ego could not be inserted (its start blocked): take the next episode.
    Skipped,
    Stopped,
}

impl Actor {
    fn new(plan: ActorPlan, shared: Arc<Shared>, infer: InferenceClient, tx: Sender<ToLearner>) -> Actor {
        let mut rng = ChaCha8Rng::seed_from_u64(plan.base_seed + plan.id as u64);
        rng.set_word_pos(plan.start.rng_position.parse().unwrap_or(0));
        let episode = plan.start.episode;
        let times = ActorTimes::default();
        Actor { plan, shared, infer, tx, rng, episode, env: None, times, demos_reported: false, options: Vec::new() }
    }

    async fn run(&mut self) -> Result<(), String> {
        // Each actor drives its own copy of the options (batch 1, no autograd), in its thread.
        for dir in &self.plan.options {
            let option =
                crate::agent::policy::QPolicy::load(dir).map_err(|e| format!("actor {}: {e}", self.plan.id))?;
            self.options.push(option);
        }
        let mut failures = 0u32;
        while !self.shared.stop.load(Ordering::Relaxed) {
            let state = ActorState { rng_position: self.rng.get_word_pos().to_string(), episode: self.episode };
            self.shared.set_actor_state(self.plan.id, state);
            let scenario = self.rng.gen_range(0..self.plan.scenarios.len());
            let (density, level) = match self.plan.levels {
                Some(range) => {
                    let level = range.draw(&mut self.rng);
                    (super::config::LevelRange::nearest(level), Some(level))
                }
                None => (self.plan.densities[self.rng.gen_range(0..self.plan.densities.len())], None),
            };
            let seed = self.plan.base_seed + self.plan.id as u64 * super::config::SEED_STRIDE + self.episode;
            self.episode += 1;
            match self.episode_of(scenario, density, level, seed).await {
                Ok(EpisodeEnd::Finished(record)) => {
                    failures = 0;
                    if self.tx.send(ToLearner::Episode(record)).is_err() {
                        return Ok(());
                    }
                }
                Ok(EpisodeEnd::Skipped) => {}
                Ok(EpisodeEnd::Stopped) => return Ok(()),
                Err(e) if e.is_fatal() => {
                    failures += 1;
                    self.shared.sumo_restarts.fetch_add(1, Ordering::Relaxed);
                    self.shared.dropped_episodes.fetch_add(1, Ordering::Relaxed);
                    let name = &self.plan.scenarios[scenario].name;
                    if failures > MAX_SUMO_RESTARTS {
                        return Err(format!(
                            "actor {}: SUMO failed {failures} times in a row, last in {name} seed {seed}: {e}",
                            self.plan.id
                        ));
                    }
                    tracing::warn!("actor {}: SUMO failed in {name} seed {seed}: {e}; restarting it", self.plan.id);
                    self.drop_env();
                    tokio::time::sleep(Duration::from_millis(250 << failures.min(4))).await;
                }
                Err(e) => return Err(format!("actor {}: {e}", self.plan.id)),
            }
        }
        Ok(())
    }

    /// Ends a broken SUMO (the process is killed on drop) and keeps its times.
    fn drop_env(&mut self) {
        if let Some(env) = self.env.take() {
            self.times.add_env(env.times());
        }
    }

    fn encode(&mut self, obs: &crate::obs::Observation) -> Result<Arc<crate::agent::replay::PackedInput>, EnvError> {
        let t0 = Instant::now();
        let host = HostInput::from_env(obs, &self.plan.net).map_err(|e| ActError::new(LEARNED, e))?;
        let stored = self.plan.codec.encode(&host).map_err(|e| ActError::new(LEARNED, e))?;
        self.times.encode_s += t0.elapsed().as_secs_f64();
        Ok(Arc::new(stored))
    }

    async fn episode_of(
        &mut self,
        scenario: usize,
        density: Density,
        level: Option<f64>,
        seed: u64,
    ) -> Result<EpisodeEnd, EnvError> {
        let scenarios = self.plan.scenarios.clone();
        // At a drawn traffic level the scenario's demand is that level's under both names.
        let leveled = level.map(|l| {
            let mut s = scenarios[scenario].clone();
            s.traffic = std::sync::Arc::new(s.traffic.at_level(l));
            s
        });
        let s = leveled.as_ref().unwrap_or(&scenarios[scenario]);
        // The episode number was advanced for this one already.
        let demo = self.episode <= self.plan.demos.episodes_per_actor;
        if !demo && !self.wait_for_pretraining() {
            return Ok(EpisodeEnd::Stopped);
        }
        let demonstrator = demo.then(|| self.plan.demos.demonstrator(self.plan.id, self.episode));
        let mut expert = (demonstrator == Some(Demonstrator::FsmTtc)).then(|| {
            let mut p = crate::env::FsmTtc::new(self.plan.demo_policy.clone(), &self.plan.env.actions_kmh);
            crate::env::Policy::reset(&mut p, s, seed);
            p
        });
        let sumo_drives = demonstrator == Some(Demonstrator::Sumo);
        let env = self.env.get_or_insert_with(|| AnyEnv::new(self.plan.env.clone()));
        env.set_driver(if sumo_drives { crate::env::Driver::Sumo } else { crate::env::Driver::Policy });
        let mut raw = match env.reset(s, Some(density), seed).await {
            Err(EnvError::EgoNotInserted { .. }) => return Ok(EpisodeEnd::Skipped),
            other => other?,
        };
        let mut obs = self.encode(&raw)?;
        let mut nstep = super::nstep::NStep::new(self.plan.mdp.n_step, self.plan.gamma);
        let (mut total, mut steps, mut unsent) = (0.0, 0u32, 0u32);
        let mut gridlock = GridlockClock::default();
        loop {
            if !demo && !self.wait_for_gate() {
                return Ok(EpisodeEnd::Stopped);
            }
            // The network's choice (what the replay stores) and the target speed it drives.
            let action = match expert.as_mut() {
                Some(p) => crate::env::Policy::act(p, &raw)? as i64,
                // SUMO drives; the action is labelled from where it took the ego, below.
                None if sumo_drives => 0,
                None => self.explore(obs.clone())?,
            };
            let speed = match self.options.get(action as usize) {
                Some(option) => option.try_act(&raw).map_err(|e| ActError::new(format!("option {action}"), e))?,
                None => action as usize,
            };
            let env = self.env.as_mut().expect("reset above");
            let (step, k) = env.step_decision(speed, self.plan.mdp.decision_steps).await?;
            let gridlocked = step.outcome.is_none() && gridlock.tick(step.ego(), k, self.plan.mdp.gridlock_after_s);
            let penalty = if gridlocked { self.plan.mdp.gridlock_reward } else { 0.0 };
            let (reward, outcome, last) = (step.reward + penalty, step.outcome, step.observation);
            let action = match sumo_drives {
                true => self.label_sumo_decision(&raw, &last, k) as i64,
                false => action,
            };
            let next = self.encode(&last)?;
            total += reward;
            steps += k;
            unsent += k;
            self.shared.env_steps.fetch_add(k as u64, Ordering::Relaxed);
            // Only collisions, arrivals and gridlocks end the MDP; a time limit truncates it (bootstrap).
            let done = gridlocked || matches!(outcome, Some(Outcome::Success) | Some(Outcome::Collision { .. }));
            for t in nstep.push(obs, action, reward, &next, done, outcome.is_some() || gridlocked) {
                let msg = ToLearner::Step {
                    actor: self.plan.id as u32,
                    obs: t.obs,
                    action: t.action,
                    reward: t.reward as f32,
                    next: t.next,
                    done: t.done,
                    steps: t.steps,
                    env_steps: std::mem::take(&mut unsent),
                    demo,
                };
                if self.tx.send(msg).is_err() {
                    return Ok(EpisodeEnd::Stopped);
                }
                if !demo {
                    self.shared.transitions.fetch_add(1, Ordering::Relaxed);
                }
            }
            (obs, raw) = (next, last);
            let ended = match (&outcome, gridlocked) {
                (Some(outcome), _) => Some(outcome.kind()),
                (None, true) => Some(OutcomeKind::Gridlock),
                (None, false) => None,
            };
            if let Some(outcome) = ended {
                let env = self.env.as_ref().expect("reset above");
                let record = EpisodeRecord {
                    actor: self.plan.id,
                    scenario: s.name.clone(),
                    density,
                    seed,
                    outcome,
                    steps,
                    reward: total,
                    time_s: env.elapsed(),
                    demo,
                };
                return Ok(EpisodeEnd::Finished(record));
            }
        }
    }

    /// The target speed whose speed controller would have taken the ego where SUMO's driver did
    /// in the `steps` steps from `before` to `after`.
    fn label_sumo_decision(
        &self,
        before: &crate::obs::Observation,
        after: &crate::obs::Observation,
        steps: u32,
    ) -> usize {
        let (from, to) = (before.scene.ego.speed, after.scene.ego.speed);
        crate::env::pid::action_reaching(&self.plan.env.pid, &self.plan.env.actions_kmh, from, to, steps, 0.1)
    }

    /// The inference service's action for `obs`, or with probability ε a uniformly random one
    /// (of the network's actions: target speeds, or options).
    fn explore(&mut self, obs: Arc<crate::agent::replay::PackedInput>) -> Result<i64, EnvError> {
        let t0 = Instant::now();
        let mut action = self.infer.act(obs).map_err(|e| ActError::new(LEARNED, e))?;
        self.times.infer_s += t0.elapsed().as_secs_f64();
        let epsilon = self.shared.epsilon();
        if epsilon > 0.0 && self.rng.gen::<f64>() < epsilon {
            action = self.rng.gen_range(0..self.plan.net.actions);
        }
        Ok(action)
    }

    /// Waits until the learner has pre-trained on the demonstrations; false when training stops.
    fn wait_for_pretraining(&mut self) -> bool {
        if self.plan.demos.enabled() && !self.demos_reported {
            self.demos_reported = true;
            self.shared.demo_actors_done.fetch_add(1, Ordering::SeqCst);
        }
        let t0 = Instant::now();
        let shared = &self.shared;
        shared.wake.wait_until(|| shared.pretrained.load(Ordering::Relaxed) || shared.stop.load(Ordering::Relaxed));
        if !shared.pretrained.load(Ordering::Relaxed) {
            return false;
        }
        self.times.gate_s += t0.elapsed().as_secs_f64();
        true
    }

    /// Waits while the actors are ahead of the update ratio; false when training stops.
    fn wait_for_gate(&mut self) -> bool {
        let t0 = Instant::now();
        let shared = &self.shared;
        shared.wake.wait_until(|| shared.gate_open() || shared.stop.load(Ordering::Relaxed));
        let waited = t0.elapsed();
        self.times.gate_s += waited.as_secs_f64();
        self.shared.actor_gate_us.fetch_add(waited.as_micros() as u64, Ordering::Relaxed);
        !self.shared.stop.load(Ordering::Relaxed)
    }
}

/// How long the ego has stood inside a junction, decision by decision (`mdp.gridlock_after_s`).
#[derive(Debug, Default)]
struct GridlockClock {
    stood_s: f64,
}

impl GridlockClock {
    /// Adds a decision of `steps` SUMO steps that ended with the ego as `ego` says: true once it
    /// has stood inside the junction for `after_s` (never when `after_s` is 0). A decision that
    /// ends moving, or outside, restarts the clock.
    fn tick(&mut self, ego: EgoStep, steps: u32, after_s: f64) -> bool {
        self.stood_s =
            if ego.stands_in_junction() { self.stood_s + f64::from(steps) * crate::env::STEP_S } else { 0.0 };
        after_s > 0.0 && self.stood_s >= after_s - 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ego(speed_mps: f64, in_junction: bool) -> EgoStep {
        EgoStep { speed_mps, in_junction }
    }

    #[test]
    fn the_gridlock_clock_counts_only_an_unbroken_standstill_inside_the_junction() {
        let mut clock = GridlockClock::default();
        // 5 decisions of 5 steps standing inside: 2.5 s, under a 3 s limit.
        assert!((0..5).all(|_| !clock.tick(ego(0.2, true), 5, 3.0)));
        // Moving once restarts it; standing outside the junction never counts.
        assert!(!clock.tick(ego(2.0, true), 5, 3.0));
        assert!((0..20).all(|_| !clock.tick(ego(0.0, false), 5, 3.0)));
        assert!((0..5).all(|_| !clock.tick(ego(0.0, true), 5, 3.0)));
        assert!(clock.tick(ego(0.0, true), 5, 3.0), "the sixth half second inside reaches 3 s");
        let mut off = GridlockClock::default();
        assert!((0..1000).all(|_| !off.tick(ego(0.0, true), 5, 0.0)), "0 s: never");
    }
}
