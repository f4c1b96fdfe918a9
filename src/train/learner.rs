//! The learner thread: drains the actors' transitions into the prioritized replay, takes gradient
//! steps at the configured ratio to env steps (after the warm-up and the demonstration
//! pre-training) and publishes fresh weights to the inference service. What it reports (scalars,
//! episodes, the progress bar) goes through a [`Reporter`]; checkpoints, every K env steps and when
//! training stops, through a [`Checkpointer`].

use super::actor::EpisodeRecord;
use super::checkpoint::{Checkpointer, Payload, TrainState};
use super::inference::{snapshot, Publisher};
pub use super::report::LearnerTimes;
use super::report::{Counts, Rates, Reporter, ScenarioRate};
use super::{Shared, ToLearner, TrainConfig, TrainError};
use crate::agent::d3qn::D3qn;
use crate::agent::replay::{BitplaneCodec, PrioritizedReplay};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The learner, its replays and the counters a run starts from: fresh, or a resume checkpoint's.
pub struct StartState {
    /// The D3QN learner.
    pub d3qn: D3qn,
    /// The agent's replay.
    pub replay: PrioritizedReplay<BitplaneCodec>,
    /// The protected replay of demonstrations (never overwritten), when `demos` is on.
    pub demos: Option<PrioritizedReplay<BitplaneCodec>>,
    /// The counters, the actors' positions and the rates' windows.
    pub state: TrainState,
}

/// What [`Learner::new`] builds a learner from.
pub struct LearnerParts {
    /// The run's config.
    pub cfg: TrainConfig,
    /// The run's output folder: the logs and the checkpoints go there.
    pub out: PathBuf,
    /// The learner, the replays and the counters to continue from.
    pub start: StartState,
    /// The state shared with the actors.
    pub shared: Arc<Shared>,
    /// Where fresh weights are published.
    pub infer: Publisher,
    /// Set by Ctrl-C / SIGTERM.
    pub signal: Arc<AtomicBool>,
    /// The progress bar (hidden with `--quiet`).
    pub progress: indicatif::ProgressBar,
    /// Write a checkpoint when training ends (benchmarks do not).
    pub final_checkpoint: bool,
}

/// Wall time of this run and of the runs it resumes.
#[derive(Debug, Clone, Copy)]
struct RunClock {
    started: Instant,
    /// The resumed runs' wall time, s.
    before_s: f64,
}

impl RunClock {
    fn this_run_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn total_s(&self) -> f64 {
        self.before_s + self.this_run_s()
    }
}

/// Owns the D3QN and the replays, keeps the update ratio and the demonstration pre-training.
pub struct Learner {
    cfg: TrainConfig,
    d3qn: D3qn,
    replay: PrioritizedReplay<BitplaneCodec>,
    /// The protected replay of demonstrations (never overwritten), when `demos` is on.
    demos: Option<PrioritizedReplay<BitplaneCodec>>,
    shared: Arc<Shared>,
    infer: Publisher,
    /// The counters, as the next checkpoint stores them.
    pub state: TrainState,
    /// Set by Ctrl-C / SIGTERM.
    signal: Arc<AtomicBool>,
    /// Where the learner's time went.
    pub times: LearnerTimes,
    clock: RunClock,
    report: Reporter,
    checkpoints: Checkpointer,
    /// When the next checkpoint by wall time is due (`run.checkpoint_every_s`).
    next_timed_checkpoint: Option<Instant>,
}

/// What a learner leaves when its run ends, for the run's summary.
pub struct LearnerEnd {
    /// Where its time went.
    pub times: LearnerTimes,
    /// The last episodes' success rate and mean reward.
    pub rates: Rates,
    /// Each scenario's success rate over its last episodes.
    pub per_scenario: Vec<ScenarioRate>,
    /// The counters.
    pub state: TrainState,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// `run.env_steps` reached.
    EnvSteps,
    /// `run.wall_s` reached.
    WallTime,
    /// Ctrl-C or SIGTERM.
    Signal,
}

/// Whether `now` reached `next`; if so `next` moves on to `every` past `now`.
fn due(next: &mut u64, now: u64, every: u64) -> bool {
    let reached = now >= *next;
    if reached {
        *next = now + every;
    }
    reached
}

/// Whether a checkpoint by env steps is due (`every` 0: never). The 2-hour recipe checkpoints by
/// wall time only: every 50K env steps was 70 checkpoints of 2.1 GB in a 90-minute run, 10 % of the
/// learner's time.
fn checkpoint_due(next: &mut u64, now: u64, every: u64) -> bool {
    every > 0 && due(next, now, every)
}

/// When a checkpoint by wall time is next due after `from`: none when `every_s` is 0, or in a
/// run that writes no checkpoints of its own (a benchmark).
fn timed_checkpoint_after(from: Instant, every_s: f64, checkpoints: bool) -> Option<Instant> {
    (checkpoints && every_s > 0.0).then(|| from + Duration::from_secs_f64(every_s))
}

fn actors_gone() -> TrainError {
    TrainError::Actor("every actor stopped".into())
}

impl Learner {
    /// Opens the run's logs in `parts.out` and starts where `parts.start` stands.
    pub fn new(parts: LearnerParts) -> Result<Learner, TrainError> {
        let LearnerParts { cfg, out, start, shared, infer, signal, progress, final_checkpoint } = parts;
        let StartState { d3qn, replay, demos, state } = start;
        let report = Reporter::open(&out, &state, demos.is_some(), progress)?;
        let checkpoints = Checkpointer::new(&out, &cfg, final_checkpoint);
        let clock = RunClock { started: Instant::now(), before_s: state.wall_s };
        let next_timed_checkpoint = timed_checkpoint_after(clock.started, cfg.run.checkpoint_every_s, final_checkpoint);
        Ok(Learner {
            cfg,
            d3qn,
            replay,
            demos,
            shared,
            infer,
            state,
            signal,
            times: LearnerTimes::default(),
            clock,
            report,
            checkpoints,
            next_timed_checkpoint,
        })
    }

    /// Runs until a stop condition, then lets the actors finish, drains them and checkpoints.
    pub fn run(&mut self, rx: &Receiver<ToLearner>) -> Result<StopReason, TrainError> {
        let mut next_checkpoint = self.state.env_steps + self.cfg.run.checkpoint_every;
        let mut next_log = self.state.env_steps + self.cfg.run.log_every;
        let reason = loop {
            self.drain(rx)?;
            if let Some(reason) = self.should_stop() {
                break reason;
            }
            if self.demonstrations_complete() {
                self.pretrain()?;
            }
            if self.may_learn() {
                self.learn()?;
            } else {
                self.wait(rx)?;
            }
            if due(&mut next_log, self.state.env_steps, self.cfg.run.log_every) {
                self.log_scalars()?;
            }
            if checkpoint_due(&mut next_checkpoint, self.state.env_steps, self.cfg.run.checkpoint_every) {
                self.checkpoint()?;
            } else {
                self.checkpoint_if_time()?;
            }
            self.report.update_bar(&self.counts());
        };
        self.finish(rx)?;
        Ok(reason)
    }

    /// Handles every message waiting, without blocking.
    fn drain(&mut self, rx: &Receiver<ToLearner>) -> Result<(), TrainError> {
        loop {
            match rx.try_recv() {
                Ok(m) => self.handle(m)?,
                Err(TryRecvError::Empty) => return Ok(()),
                Err(TryRecvError::Disconnected) => return Err(actors_gone()),
            }
        }
    }

    /// Waits a little for a message (the update ratio allows no step yet), counted as idle time.
    fn wait(&mut self, rx: &Receiver<ToLearner>) -> Result<(), TrainError> {
        let t0 = Instant::now();
        match rx.recv_timeout(Duration::from_millis(5)) {
            Ok(m) => self.handle(m)?,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return Err(actors_gone()),
        }
        self.times.idle_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Stops the actors, stores what they still send, then logs and checkpoints a last time.
    fn finish(&mut self, rx: &Receiver<ToLearner>) -> Result<(), TrainError> {
        self.shared.request_stop();
        // The actors finish their step and exit; what they sent is still stored.
        loop {
            match rx.recv_timeout(Duration::from_secs(120)) {
                Ok(ToLearner::Failed(_)) => {}
                Ok(m) => self.handle(m)?,
                Err(_) => break,
            }
        }
        self.log_scalars()?;
        if self.checkpoints.at_end {
            self.checkpoint()?;
        }
        self.report.finish();
        Ok(())
    }

    fn should_stop(&self) -> Option<StopReason> {
        let run = &self.cfg.run;
        if self.signal.load(Ordering::Relaxed) {
            Some(StopReason::Signal)
        } else if run.env_steps > 0 && self.state.env_steps >= run.env_steps {
            Some(StopReason::EnvSteps)
        } else if run.wall_s > 0.0 && self.clock.this_run_s() >= run.wall_s {
            Some(StopReason::WallTime)
        } else {
            None
        }
    }

    /// After the warm-up (and the demonstration pre-training), while gradient steps lag
    /// `ratio · (transitions − warm-up)` plus the steps the pre-training took (not the config's
    /// `demos.pretrain_steps`: a resumed run's config may say otherwise, and too few
    /// demonstrations end the pre-training early).
    fn may_learn(&self) -> bool {
        let s = &self.cfg.schedule;
        if s.updates == 0 || self.replay.len() < s.warmup || !self.shared.pretrained.load(Ordering::Relaxed) {
            return false;
        }
        let pretrain = self.shared.pretrain_steps.load(Ordering::Relaxed);
        let allowed = self.state.transitions.saturating_sub(s.warmup as u64) as f64 * s.ratio() + pretrain as f64;
        (self.d3qn.grad_steps() as f64) < allowed
    }

    fn pretrain_steps(&mut self, demos: usize) -> Result<(), TrainError> {
        while self.d3qn.grad_steps() < self.cfg.demos.pretrain_steps && demos >= self.cfg.learner.batch_size {
            if self.signal.load(Ordering::Relaxed) {
                return Ok(());
            }
            self.learn()?;
            if self.d3qn.grad_steps() % 250 == 0 {
                self.log_scalars()?;
            }
            self.checkpoint_if_time()?;
            self.report.update_bar(&self.counts());
        }
        Ok(())
    }

    /// Every actor has driven its demonstration episodes and the pre-training has not run yet.
    fn demonstrations_complete(&self) -> bool {
        let done = self.shared.demo_actors_done.load(Ordering::SeqCst) >= self.cfg.run.actors as u64;
        self.demos.is_some() && !self.shared.pretrained.load(Ordering::Relaxed) && done
    }

    /// `demos.pretrain_steps` gradient steps on the demonstrations alone, then the actors go.
    fn pretrain(&mut self) -> Result<(), TrainError> {
        let n = self.demos.as_ref().map_or(0, |d| d.len());
        tracing::info!("pre-training on {n} demonstration transitions for {} steps", self.cfg.demos.pretrain_steps);
        // The actors wait meanwhile: the learner may take every core.
        tch::set_num_threads(super::config::cores() as i32);
        let result = self.pretrain_steps(n);
        tch::set_num_threads(self.cfg.run.learner_threads() as i32);
        result?;
        if self.signal.load(Ordering::Relaxed) {
            return Ok(());
        }
        self.infer.publish(snapshot(self.d3qn.online_vars()));
        // The pre-training is a run's first gradient steps (a resume continues an interrupted one).
        let taken = self.d3qn.grad_steps();
        self.state.pretrain_steps = Some(taken);
        self.shared.pretrain_steps.store(taken, Ordering::SeqCst);
        self.state.pretrained = true;
        self.shared.pretrained.store(true, Ordering::SeqCst);
        self.shared.counters_changed();
        Ok(())
    }

    fn handle(&mut self, m: ToLearner) -> Result<(), TrainError> {
        match m {
            ToLearner::Step { actor, obs, action, reward, next, done, steps, env_steps, demo } => {
                let t0 = Instant::now();
                let unwrap =
                    |a: Arc<crate::agent::replay::PackedInput>| Arc::try_unwrap(a).unwrap_or_else(|a| (*a).clone());
                let (obs, next) = (unwrap(obs), unwrap(next));
                match self.demos.as_mut().filter(|_| demo) {
                    Some(demos) => demos.push_stored_n(actor, obs, action, reward, next, done, steps),
                    None => {
                        self.replay.push_stored_n(actor, obs, action, reward, next, done, steps);
                        self.state.transitions += 1;
                    }
                }
                self.state.env_steps += env_steps as u64;
                self.times.push_s += t0.elapsed().as_secs_f64();
            }
            ToLearner::Episode(e) => self.episode(&e)?,
            ToLearner::Failed(why) => return Err(TrainError::Actor(why)),
        }
        Ok(())
    }

    fn episode(&mut self, e: &EpisodeRecord) -> Result<(), TrainError> {
        if !e.demo {
            self.state.episodes += 1;
        }
        self.report.episode(self.state.env_steps, e)
    }

    fn learn(&mut self) -> Result<(), TrainError> {
        let t0 = Instant::now();
        let pretraining = !self.shared.pretrained.load(Ordering::Relaxed);
        let after = self.d3qn.grad_steps().saturating_sub(self.shared.pretrain_steps.load(Ordering::Relaxed));
        let share = if pretraining { 1.0 } else { self.cfg.demos.batch_fraction_after(after) };
        let demos = self.demos.as_mut().map(|d| (d, &self.cfg.demos));
        let (stats, sample_s) = step(&mut self.d3qn, &mut self.replay, demos, share)?;
        self.times.sample_s += sample_s;
        self.times.learn_s += t0.elapsed().as_secs_f64();
        let grad = self.d3qn.grad_steps();
        self.shared.grad_steps.store(grad, Ordering::Relaxed);
        self.shared.counters_changed();
        self.state.grad_steps = grad;
        self.report.add_step(&stats);
        if grad % self.cfg.schedule.publish_every == 0 {
            self.infer.publish(snapshot(self.d3qn.online_vars()));
        }
        Ok(())
    }

    /// The counters the reporter reads, the actors' SUMO restarts of this run included.
    fn counts(&self) -> Counts {
        Counts {
            env_steps: self.state.env_steps,
            grad_steps: self.state.grad_steps,
            episodes: self.state.episodes,
            replay_len: self.replay.len(),
            sumo_restarts: self.state.sumo_restarts + self.shared.sumo_restarts.load(Ordering::Relaxed),
            learner: self.times,
            actor_gate_s: self.shared.actor_gate_us.load(Ordering::Relaxed) as f64 * 1e-6,
        }
    }

    fn log_scalars(&mut self) -> Result<(), TrainError> {
        self.report.log_scalars(&self.counts())
    }

    /// The current state, as a checkpoint stores it.
    fn snapshot_state(&self) -> TrainState {
        let mut s = self.state.clone();
        s.wall_s = self.clock.total_s();
        s.actors = self.shared.actor_states();
        s.sumo_restarts += self.shared.sumo_restarts.load(Ordering::Relaxed);
        s.dropped_episodes += self.shared.dropped_episodes.load(Ordering::Relaxed);
        s.recent = self.report.windows_by_scenario();
        s
    }

    /// A checkpoint when `run.checkpoint_every_s` has passed since the last one.
    fn checkpoint_if_time(&mut self) -> Result<(), TrainError> {
        match self.next_timed_checkpoint {
            Some(at) if Instant::now() >= at => self.checkpoint().map(drop),
            _ => Ok(()),
        }
    }

    /// Writes a checkpoint of the learner, the replays and the current state; returns its folder.
    pub fn checkpoint(&mut self) -> Result<PathBuf, TrainError> {
        let t0 = Instant::now();
        self.next_timed_checkpoint =
            timed_checkpoint_after(t0, self.cfg.run.checkpoint_every_s, self.checkpoints.at_end);
        let payload = Payload { d3qn: &self.d3qn, replay: &self.replay, demos: self.demos.as_ref() };
        let dir = self.checkpoints.save(&self.snapshot_state(), payload)?;
        self.times.checkpoint_s += t0.elapsed().as_secs_f64();
        tracing::info!("checkpoint {} ({:.1} s)", dir.display(), t0.elapsed().as_secs_f64());
        Ok(dir)
    }

    /// What the run's summary reports of this learner.
    pub fn end(&self) -> LearnerEnd {
        LearnerEnd {
            times: self.times,
            rates: self.report.recent_rates(),
            per_scenario: self.report.per_scenario_rates(),
            state: self.state.clone(),
        }
    }
}

/// One gradient step. With demonstrations, the batch's leading rows come from them (all of it
/// while pre-training, else `share` of it, as `DemoConfig::batch_fraction_after` decays it), with
/// the margin loss on those rows; each replay gets its own rows' new priorities. Also returns the
/// seconds sampling took.
fn step(
    d3qn: &mut D3qn,
    replay: &mut PrioritizedReplay<BitplaneCodec>,
    demos: Option<(&mut PrioritizedReplay<BitplaneCodec>, &super::config::DemoConfig)>,
    share: f64,
) -> Result<(crate::agent::d3qn::StepStats, f64), TrainError> {
    let t0 = Instant::now();
    let b = d3qn.config().batch_size;
    let Some((demos, cfg)) = demos else {
        let batch = replay.sample(b, d3qn.rng())?;
        let sample_s = t0.elapsed().as_secs_f64();
        let stats = d3qn.learn(&batch)?;
        replay.update_priorities(&batch.indices, &stats.td_errors);
        return Ok((stats, sample_s));
    };
    let from_demos = ((b as f64 * share).round() as usize).min(b);
    let from_demos = from_demos.min(demos.len());
    let batch = if from_demos == 0 {
        replay.sample(b, d3qn.rng())?
    } else if from_demos == b {
        demos.sample(b, d3qn.rng())?
    } else {
        let head = demos.sample(from_demos, d3qn.rng())?;
        head.cat(&replay.sample(b - from_demos, d3qn.rng())?)
    };
    let sample_s = t0.elapsed().as_secs_f64();
    let margin = crate::agent::d3qn::MarginLoss { rows: from_demos as i64, margin: cfg.margin, weight: cfg.weight };
    let stats = d3qn.learn_with(&batch, Some(margin))?;
    let (demo_rows, agent_rows) = batch.indices.split_at(from_demos);
    let (demo_td, agent_td) = stats.td_errors.split_at(from_demos);
    demos.update_priorities(demo_rows, demo_td);
    replay.update_priorities(agent_rows, agent_td);
    Ok((stats, sample_s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_by_env_steps_come_every_n_steps_and_never_at_zero() {
        let mut next = 100;
        let fired: Vec<u64> = (0..=350).step_by(50).filter(|&now| checkpoint_due(&mut next, now, 100)).collect();
        assert_eq!(fired, vec![100, 200, 300]);
        let mut next = 0;
        assert!((0..1000).all(|now| !checkpoint_due(&mut next, now, 0)), "0 writes none by env steps");
    }
}
