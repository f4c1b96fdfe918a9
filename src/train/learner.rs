//! The learner thread: drains the actors' transitions into the prioritized replay, takes gradient
//! steps at the configured ratio to env steps (after the warm-up), publishes fresh weights to the
//! inference service, logs, and writes checkpoints every K env steps and when training stops.

use super::actor::EpisodeRecord;
use super::checkpoint::{self, TrainState};
use super::inference::{snapshot, InferenceClient};
use super::scalars::ScalarLog;
use super::{Shared, ToLearner, TrainConfig, TrainError};
use crate::agent::checkpoint::TrainingCounters;
use crate::agent::d3qn::D3qn;
use crate::agent::replay::{BitplaneCodec, PrioritizedReplay};
use std::collections::{BTreeMap, VecDeque};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Episodes the moving success rate and mean reward average over.
pub const WINDOW: usize = 100;

/// Where the learner's time went, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LearnerTimes {
    /// Gradient steps (sampling included).
    pub learn_s: f64,
    /// Storing transitions.
    pub push_s: f64,
    /// Waiting for transitions (the update ratio allows no step yet).
    pub idle_s: f64,
    pub checkpoint_s: f64,
}

/// Moving windows of episode results, overall and per scenario.
#[derive(Debug, Default)]
struct Recent {
    all: VecDeque<(bool, f64)>,
    by_scenario: BTreeMap<String, VecDeque<(bool, f64)>>,
}

fn push_window(w: &mut VecDeque<(bool, f64)>, item: (bool, f64)) {
    if w.len() == WINDOW {
        w.pop_front();
    }
    w.push_back(item);
}

fn rates(w: &VecDeque<(bool, f64)>) -> (f64, f64) {
    let n = w.len().max(1) as f64;
    (w.iter().filter(|e| e.0).count() as f64 / n, w.iter().map(|e| e.1).sum::<f64>() / n)
}

pub struct Learner {
    pub cfg: TrainConfig,
    pub out: PathBuf,
    pub d3qn: D3qn,
    pub replay: PrioritizedReplay<BitplaneCodec>,
    /// The protected replay of demonstrations (never overwritten), when `demos` is on.
    pub demos: Option<PrioritizedReplay<BitplaneCodec>>,
    pub shared: Arc<Shared>,
    pub infer: InferenceClient,
    pub state: TrainState,
    /// Set by Ctrl-C / SIGTERM.
    pub signal: Arc<AtomicBool>,
    pub progress: indicatif::ProgressBar,
    pub log: ScalarLog,
    pub episodes_csv: std::io::BufWriter<std::fs::File>,
    pub times: LearnerTimes,
    /// Write a checkpoint when training ends (benchmarks do not).
    pub final_checkpoint: bool,
    recent: Recent,
    started: Instant,
    wall_before: f64,
    /// Sums since the last log: loss, mean Q, gradient norm, steps, margin loss.
    losses: (f64, f64, f64, u64, f64),
    last_log: (Instant, u64, u64),
    last_bar: Instant,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    EnvSteps,
    WallTime,
    Signal,
}

impl Learner {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        cfg: TrainConfig,
        out: &Path,
        d3qn: D3qn,
        replay: PrioritizedReplay<BitplaneCodec>,
        demos: Option<PrioritizedReplay<BitplaneCodec>>,
        shared: Arc<Shared>,
        infer: InferenceClient,
        state: TrainState,
        signal: Arc<AtomicBool>,
        progress: indicatif::ProgressBar,
    ) -> Result<Learner, TrainError> {
        let mut log = ScalarLog::open(out)
            .map_err(|e| TrainError::io(format!("cannot open the logs in {}", out.display()), e))?;
        if state.env_steps > 0 {
            log.resumed_at(state.env_steps).map_err(|e| TrainError::io("cannot write the event file", e))?;
        }
        let path = out.join("episodes.csv");
        let fresh = !path.exists();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| TrainError::io(format!("cannot open {}", path.display()), e))?;
        let mut episodes_csv = std::io::BufWriter::new(file);
        if fresh {
            let _ = writeln!(episodes_csv, "env_steps,actor,scenario,density,seed,outcome,steps,reward,time_s");
        }
        let mut recent = Recent::default();
        for (name, items) in &state.recent {
            for &item in items {
                push_window(recent.by_scenario.entry(name.clone()).or_default(), item);
            }
        }
        let now = Instant::now();
        let wall_before = state.wall_s;
        let (env, grad) = (state.env_steps, state.grad_steps);
        Ok(Learner {
            cfg,
            out: out.to_path_buf(),
            d3qn,
            replay,
            demos,
            shared,
            infer,
            state,
            signal,
            progress,
            log,
            episodes_csv,
            times: LearnerTimes::default(),
            final_checkpoint: true,
            recent,
            started: now,
            wall_before,
            losses: (0.0, 0.0, 0.0, 0, 0.0),
            last_log: (now, env, grad),
            last_bar: now,
        })
    }

    /// Runs until a stop condition, then lets the actors finish, drains them and checkpoints.
    pub fn run(&mut self, rx: &Receiver<ToLearner>) -> Result<StopReason, TrainError> {
        let mut next_checkpoint = self.state.env_steps + self.cfg.run.checkpoint_every;
        let mut next_log = self.state.env_steps + self.cfg.run.log_every;
        let reason = loop {
            loop {
                match rx.try_recv() {
                    Ok(m) => self.handle(m)?,
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => return Err(TrainError::Actor("every actor stopped".into())),
                }
            }
            if let Some(reason) = self.should_stop() {
                break reason;
            }
            if self.demonstrations_complete() {
                self.pretrain()?;
            }
            if self.may_learn() {
                self.learn()?;
            } else {
                let t0 = Instant::now();
                match rx.recv_timeout(Duration::from_millis(5)) {
                    Ok(m) => self.handle(m)?,
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return Err(TrainError::Actor("every actor stopped".into())),
                }
                self.times.idle_s += t0.elapsed().as_secs_f64();
            }
            if self.state.env_steps >= next_log {
                next_log = self.state.env_steps + self.cfg.run.log_every;
                self.log_scalars()?;
            }
            if self.state.env_steps >= next_checkpoint {
                next_checkpoint = self.state.env_steps + self.cfg.run.checkpoint_every;
                self.checkpoint()?;
            }
            self.update_bar();
        };
        self.shared.stop.store(true, Ordering::SeqCst);
        // The actors finish their step and exit; what they sent is still stored.
        loop {
            match rx.recv_timeout(Duration::from_secs(120)) {
                Ok(ToLearner::Failed(_)) => {}
                Ok(m) => self.handle(m)?,
                Err(_) => break,
            }
        }
        self.log_scalars()?;
        if self.final_checkpoint {
            self.checkpoint()?;
        }
        self.progress.finish_and_clear();
        Ok(reason)
    }

    fn should_stop(&self) -> Option<StopReason> {
        let run = &self.cfg.run;
        if self.signal.load(Ordering::Relaxed) {
            Some(StopReason::Signal)
        } else if run.env_steps > 0 && self.state.env_steps >= run.env_steps {
            Some(StopReason::EnvSteps)
        } else if run.wall_s > 0.0 && self.started.elapsed().as_secs_f64() >= run.wall_s {
            Some(StopReason::WallTime)
        } else {
            None
        }
    }

    /// After the warm-up (and the demonstration pre-training), while gradient steps lag
    /// `ratio · (transitions − warm-up)` plus the pre-training's steps.
    fn may_learn(&self) -> bool {
        let s = &self.cfg.schedule;
        if s.updates == 0 || self.replay.len() < s.warmup || !self.shared.pretrained.load(Ordering::Relaxed) {
            return false;
        }
        let pretrain = if self.demos.is_some() { self.cfg.demos.pretrain_steps } else { 0 };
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
            self.update_bar();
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
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        tch::set_num_threads(cores as i32);
        let result = self.pretrain_steps(n);
        let threads = if self.cfg.run.torch_threads > 0 { self.cfg.run.torch_threads } else { cores };
        tch::set_num_threads(threads as i32);
        result?;
        if self.signal.load(Ordering::Relaxed) {
            return Ok(());
        }
        self.infer.publish(snapshot(self.d3qn.online_vars()));
        self.state.pretrained = true;
        self.shared.pretrained.store(true, Ordering::SeqCst);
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
            ToLearner::Episode(e) => self.episode(e)?,
            ToLearner::Failed(why) => return Err(TrainError::Actor(why)),
        }
        Ok(())
    }

    fn episode(&mut self, e: EpisodeRecord) -> Result<(), TrainError> {
        let steps = self.state.env_steps;
        if e.demo {
            // Demonstrations stay out of the agent's rates and episode log.
            let io = |e| TrainError::io("cannot write scalars.csv", e);
            return self.log.log(steps, "demos/success", e.success() as u8 as f64).map_err(io);
        }
        self.state.episodes += 1;
        let item = (e.success(), e.reward);
        push_window(&mut self.recent.all, item);
        push_window(self.recent.by_scenario.entry(e.scenario.clone()).or_default(), item);
        let _ = writeln!(
            self.episodes_csv,
            "{steps},{},{},{},{},{},{},{:.3},{:.1}",
            e.actor,
            e.scenario,
            e.density.name(),
            e.seed,
            e.outcome,
            e.steps,
            e.reward,
            e.time_s
        );
        let (rate, mean) = rates(&self.recent.all);
        let (scenario_rate, _) = rates(&self.recent.by_scenario[&e.scenario]);
        let io = |e| TrainError::io("cannot write scalars.csv", e);
        self.log.log(steps, "episode/reward", e.reward).map_err(io)?;
        self.log.log(steps, "episode/success", e.success() as u8 as f64).map_err(io)?;
        self.log.log(steps, "episode/reward_mean100", mean).map_err(io)?;
        self.log.log(steps, "episode/success_rate100", rate).map_err(io)?;
        self.log.log(steps, &super::scalars::scenario_success_tag(&e.scenario), scenario_rate).map_err(io)?;
        Ok(())
    }

    fn learn(&mut self) -> Result<(), TrainError> {
        let t0 = Instant::now();
        let stats = match self.demos.as_mut() {
            None => self.d3qn.train_step(&mut self.replay)?,
            Some(demos) => {
                let pretraining = !self.shared.pretrained.load(Ordering::Relaxed);
                mixed_step(&mut self.d3qn, &mut self.replay, demos, &self.cfg.demos, pretraining)?
            }
        };
        self.losses.4 += stats.margin_loss;
        self.times.learn_s += t0.elapsed().as_secs_f64();
        let grad = self.d3qn.grad_steps();
        self.shared.grad_steps.store(grad, Ordering::Relaxed);
        self.state.grad_steps = grad;
        self.losses.0 += stats.loss;
        self.losses.1 += stats.mean_q;
        self.losses.2 += stats.grad_norm;
        self.losses.3 += 1;
        if grad % self.cfg.schedule.publish_every == 0 {
            self.infer.publish(snapshot(self.d3qn.online_vars()));
        }
        Ok(())
    }

    fn log_scalars(&mut self) -> Result<(), TrainError> {
        let (t, env0, grad0) = self.last_log;
        let dt = t.elapsed().as_secs_f64().max(1e-9);
        let steps = self.state.env_steps;
        let mut rows: Vec<(&str, f64)> = vec![
            ("perf/env_steps_per_s", (steps - env0) as f64 / dt),
            ("perf/grad_steps_per_s", (self.state.grad_steps - grad0) as f64 / dt),
            ("replay/transitions", self.replay.len() as f64),
            (
                "faults/sumo_restarts",
                (self.state.sumo_restarts + self.shared.sumo_restarts.load(Ordering::Relaxed)) as f64,
            ),
        ];
        if let Some(rss) = resident_mb() {
            rows.push(("perf/rss_mb", rss));
        }
        let (loss, q, norm, n, margin) = self.losses;
        if n > 0 {
            rows.extend([
                ("train/loss", loss / n as f64),
                ("train/mean_q", q / n as f64),
                ("train/grad_norm", norm / n as f64),
            ]);
            if self.demos.is_some() {
                rows.push(("train/margin_loss", margin / n as f64));
            }
        }
        for (tag, value) in rows {
            self.log.log(steps, tag, value).map_err(|e| TrainError::io("cannot write scalars.csv", e))?;
        }
        self.log.flush().map_err(|e| TrainError::io("cannot write scalars.csv", e))?;
        let _ = self.episodes_csv.flush();
        self.losses = (0.0, 0.0, 0.0, 0, 0.0);
        self.last_log = (Instant::now(), steps, self.state.grad_steps);
        Ok(())
    }

    fn update_bar(&mut self) {
        if self.last_bar.elapsed() < Duration::from_millis(500) {
            return;
        }
        self.last_bar = Instant::now();
        self.progress.set_position(self.state.env_steps);
        let (rate, _) = rates(&self.recent.all);
        let per: Vec<String> =
            self.recent.by_scenario.iter().map(|(name, w)| format!("{} {:.0}%", name, 100.0 * rates(w).0)).collect();
        self.progress.set_message(format!(
            "ep {} | SR100 {:.0}% ({}) | grad {} | loss {:.3} | {:.0} env/s",
            self.state.episodes,
            100.0 * rate,
            per.join(", "),
            self.state.grad_steps,
            if self.losses.3 > 0 { self.losses.0 / self.losses.3 as f64 } else { f64::NAN },
            // Since the last logged scalars: the current rate, not the whole run's.
            (self.state.env_steps - self.last_log.1) as f64 / self.last_log.0.elapsed().as_secs_f64().max(1e-3),
        ));
    }

    /// The current state, as a checkpoint stores it.
    fn snapshot_state(&self) -> TrainState {
        let mut s = self.state.clone();
        s.wall_s = self.wall_before + self.started.elapsed().as_secs_f64();
        s.actors = self.shared.actor_states();
        s.sumo_restarts += self.shared.sumo_restarts.load(Ordering::Relaxed);
        s.dropped_episodes += self.shared.dropped_episodes.load(Ordering::Relaxed);
        s.recent = self.recent.by_scenario.iter().map(|(k, v)| (k.clone(), v.iter().copied().collect())).collect();
        s
    }

    pub fn checkpoint(&mut self) -> Result<PathBuf, TrainError> {
        let t0 = Instant::now();
        let state = self.snapshot_state();
        let counters =
            TrainingCounters { grad_steps: state.grad_steps, env_steps: state.env_steps, episodes: state.episodes };
        let (d3qn, replay, demos, observation) = (&self.d3qn, &self.replay, &self.demos, &self.cfg.observation);
        let dir = checkpoint::save(&self.out, &state, &self.cfg.to_toml(), self.cfg.run.keep_checkpoints, |dir| {
            crate::agent::checkpoint::save(dir, d3qn, observation, counters)?;
            replay.save(&dir.join(checkpoint::REPLAY))?;
            if let Some(demos) = demos {
                demos.save(&dir.join(checkpoint::DEMOS))?;
            }
            Ok(())
        })?;
        self.times.checkpoint_s += t0.elapsed().as_secs_f64();
        tracing::info!("checkpoint {} ({:.1} s)", dir.display(), t0.elapsed().as_secs_f64());
        Ok(dir)
    }

    /// The success rate and mean reward of the last episodes.
    pub fn recent_rates(&self) -> (f64, f64) {
        rates(&self.recent.all)
    }

    pub fn per_scenario_rates(&self) -> Vec<(String, f64, usize)> {
        self.recent.by_scenario.iter().map(|(k, w)| (k.clone(), rates(w).0, w.len())).collect()
    }
}

/// One gradient step on a batch whose leading rows come from the demonstrations (all of it while
/// pre-training, else `batch_fraction`), with the margin loss on those rows; each replay gets its
/// own rows' new priorities.
fn mixed_step(
    d3qn: &mut D3qn,
    replay: &mut PrioritizedReplay<BitplaneCodec>,
    demos: &mut PrioritizedReplay<BitplaneCodec>,
    cfg: &super::config::DemoConfig,
    pretraining: bool,
) -> Result<crate::agent::d3qn::StepStats, TrainError> {
    let b = d3qn.config().batch_size;
    let from_demos = if pretraining { b } else { ((b as f64 * cfg.batch_fraction).round() as usize).min(b) };
    let from_demos = from_demos.min(demos.len());
    let batch = if from_demos == 0 {
        replay.sample(b, d3qn.rng())?
    } else if from_demos == b {
        demos.sample(b, d3qn.rng())?
    } else {
        let head = demos.sample(from_demos, d3qn.rng())?;
        head.cat(&replay.sample(b - from_demos, d3qn.rng())?)
    };
    let margin = crate::agent::d3qn::MarginLoss { rows: from_demos as i64, margin: cfg.margin, weight: cfg.weight };
    let stats = d3qn.learn_with(&batch, Some(margin))?;
    let (demo_rows, agent_rows) = batch.indices.split_at(from_demos);
    let (demo_td, agent_td) = stats.td_errors.split_at(from_demos);
    demos.update_priorities(demo_rows, demo_td);
    replay.update_priorities(agent_rows, agent_td);
    Ok(stats)
}

/// This process's resident memory, MB (Linux `/proc/self/statm`).
fn resident_mb() -> Option<f64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: f64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096.0 / 1e6)
}
