//! What a training run reports while the learner learns: scalars ([`ScalarLog`]: `scalars.csv` and
//! the TensorBoard event file), one `episodes.csv` row per episode, the progress bar, and the
//! moving windows of episode results behind the success rates. The learner hands the [`Reporter`]
//! episodes, gradient-step stats and its [`Counts`]; the reporter owns every file but checkpoints.

use super::actor::EpisodeRecord;
use super::checkpoint::TrainState;
use super::TrainError;
use crate::agent::d3qn::StepStats;
use crate::telemetry::procstat;
use crate::telemetry::scalars::{self, ScalarLog};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// Episodes the moving success rate and mean reward average over.
pub const WINDOW: usize = 100;

const EPISODES_CSV: &str = "episodes.csv";
const EPISODES_HEADER: &str = "env_steps,actor,scenario,density,seed,outcome,steps,reward,time_s";

/// One episode's result as the moving windows keep it. `train.json` stores it as
/// `[success, reward]`, the tuple it was before, so checkpoints of older builds still resume.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "(bool, f64)", into = "(bool, f64)")]
pub struct EpisodeResult {
    /// The ego reached its goal.
    pub success: bool,
    /// The episode's return.
    pub reward: f64,
}

impl From<(bool, f64)> for EpisodeResult {
    fn from((success, reward): (bool, f64)) -> Self {
        EpisodeResult { success, reward }
    }
}

impl From<EpisodeResult> for (bool, f64) {
    fn from(r: EpisodeResult) -> Self {
        (r.success, r.reward)
    }
}

/// The success rate and mean return of the last episodes (both 0 before any episode).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rates {
    /// Fraction of them that succeeded, in [0, 1].
    pub success_rate: f64,
    /// Their mean return.
    pub reward_mean: f64,
}

/// One scenario's success rate over its last episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioRate {
    /// The scenario's name.
    pub scenario: String,
    /// Fraction of its last episodes that succeeded, in [0, 1].
    pub success_rate: f64,
    /// How many episodes that is (at most [`WINDOW`]).
    pub episodes: usize,
}

/// The last [`WINDOW`] episode results.
#[derive(Debug, Clone, Default)]
struct Window(VecDeque<EpisodeResult>);

impl Window {
    fn push(&mut self, result: EpisodeResult) {
        if self.0.len() == WINDOW {
            self.0.pop_front();
        }
        self.0.push_back(result);
    }

    fn rates(&self) -> Rates {
        let n = self.0.len().max(1) as f64;
        Rates {
            success_rate: self.0.iter().filter(|r| r.success).count() as f64 / n,
            reward_mean: self.0.iter().map(|r| r.reward).sum::<f64>() / n,
        }
    }
}

/// Moving windows of episode results, overall and per scenario.
#[derive(Debug, Default)]
struct Recent {
    all: Window,
    by_scenario: BTreeMap<String, Window>,
}

impl Recent {
    /// The per-scenario windows a checkpoint kept (the overall one starts empty, as it always did).
    fn restored(state: &TrainState) -> Recent {
        let mut recent = Recent::default();
        for (name, results) in &state.recent {
            let window = recent.by_scenario.entry(name.clone()).or_default();
            results.iter().for_each(|&r| window.push(r));
        }
        recent
    }
}

/// Sums of the gradient steps' stats since the last log, for their means.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct LossSums {
    loss: f64,
    mean_q: f64,
    grad_norm: f64,
    margin_loss: f64,
    steps: u64,
}

impl LossSums {
    fn add(&mut self, stats: &StepStats) {
        self.loss += stats.loss;
        self.mean_q += stats.mean_q;
        self.grad_norm += stats.grad_norm;
        self.margin_loss += stats.margin_loss;
        self.steps += 1;
    }

    /// `sum` over the steps, `None` before the first step.
    fn mean(&self, sum: f64) -> Option<f64> {
        (self.steps > 0).then(|| sum / self.steps as f64)
    }
}

/// When the scalars were last logged and the counters then, for the rates since.
#[derive(Debug, Clone, Copy)]
struct LastLog {
    at: Instant,
    env_steps: u64,
    grad_steps: u64,
    learner: LearnerTimes,
    actor_gate_s: f64,
    machine: procstat::Snapshot,
}

impl LastLog {
    fn now(c: &Counts) -> LastLog {
        let (env_steps, grad_steps, learner, actor_gate_s) = (c.env_steps, c.grad_steps, c.learner, c.actor_gate_s);
        LastLog { at: Instant::now(), env_steps, grad_steps, learner, actor_gate_s, machine: procstat::Snapshot::now() }
    }
}

/// Where the learner's time went, s. The reporter logs its growth per interval, so a run's
/// scalars show which side a slowdown is on.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LearnerTimes {
    /// Gradient steps (sampling included).
    pub learn_s: f64,
    /// Of `learn_s`: sampling batches from the replays (decoding included).
    pub sample_s: f64,
    /// Storing transitions.
    pub push_s: f64,
    /// Waiting for transitions (the update ratio allows no step yet).
    pub idle_s: f64,
    /// Writing checkpoints.
    pub checkpoint_s: f64,
}

/// The learner's counters, as the reporter reads them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counts {
    /// Env steps, this run and the runs it resumes.
    pub env_steps: u64,
    /// Gradient steps, likewise.
    pub grad_steps: u64,
    /// Agent episodes (demonstrations excluded), likewise.
    pub episodes: u64,
    /// Transitions in the agent's replay.
    pub replay_len: usize,
    /// SUMO restarts, likewise.
    pub sumo_restarts: u64,
    /// Where this run's learner time went so far.
    pub learner: LearnerTimes,
    /// Seconds this process's actors waited at the update-ratio gate so far, summed over actors.
    pub actor_gate_s: f64,
}

/// Writes the scalars, `episodes.csv` and the progress bar, and keeps the moving windows.
pub struct Reporter {
    log: ScalarLog,
    episodes_csv: BufWriter<File>,
    progress: indicatif::ProgressBar,
    recent: Recent,
    losses: LossSums,
    last_log: LastLog,
    last_bar: Instant,
    /// The run has demonstrations, so the margin loss is logged.
    demos: bool,
}

fn scalars_io(e: std::io::Error) -> TrainError {
    TrainError::io("cannot write scalars.csv", e)
}

/// `out/episodes.csv` for appending (a resumed run continues it, after cutting off a row that a
/// crash left half-written), with the header if it is new.
fn open_episodes_csv(out: &Path) -> Result<BufWriter<File>, TrainError> {
    let path = out.join(EPISODES_CSV);
    let (file, empty) = scalars::open_lines_for_append(&path)
        .map_err(|e| TrainError::io(format!("cannot open {}", path.display()), e))?;
    let mut csv = BufWriter::new(file);
    if empty {
        let _ = writeln!(csv, "{EPISODES_HEADER}");
    }
    Ok(csv)
}

impl Reporter {
    /// Opens the logs in `out` for a run starting at `state` (fresh or resumed; a resumed run
    /// marks the resume in the event file and continues its scenarios' windows).
    pub fn open(
        out: &Path,
        state: &TrainState,
        demos: bool,
        progress: indicatif::ProgressBar,
    ) -> Result<Reporter, TrainError> {
        let mut log = ScalarLog::open(out)
            .map_err(|e| TrainError::io(format!("cannot open the logs in {}", out.display()), e))?;
        if state.env_steps > 0 {
            log.resumed_at(state.env_steps).map_err(|e| TrainError::io("cannot write the event file", e))?;
        }
        let episodes_csv = open_episodes_csv(out)?;
        let now = Instant::now();
        Ok(Reporter {
            log,
            episodes_csv,
            progress,
            recent: Recent::restored(state),
            losses: LossSums::default(),
            last_log: LastLog::now(&Counts {
                env_steps: state.env_steps,
                grad_steps: state.grad_steps,
                ..Counts::default()
            }),
            last_bar: now,
            demos,
        })
    }

    /// Records a finished episode at `env_steps`: a demonstration only as `demos/success` (it
    /// stays out of the agent's rates and episode log), an agent episode everywhere.
    pub fn episode(&mut self, env_steps: u64, e: &EpisodeRecord) -> Result<(), TrainError> {
        let success = e.success() as u8 as f64;
        if e.demo {
            return self.log.log(env_steps, scalars::DEMOS_SUCCESS, success).map_err(scalars_io);
        }
        let result = EpisodeResult { success: e.success(), reward: e.reward };
        self.recent.all.push(result);
        let scenario = self.recent.by_scenario.entry(e.scenario.clone()).or_default();
        scenario.push(result);
        let scenario_rate = scenario.rates().success_rate;
        self.write_episode_row(env_steps, e);
        let all = self.recent.all.rates();
        let scenario_tag = scalars::scenario_success_tag(&e.scenario);
        let rows = [
            (scalars::EPISODE_REWARD, e.reward),
            (scalars::EPISODE_SUCCESS, success),
            (scalars::REWARD_MEAN100, all.reward_mean),
            (scalars::SUCCESS_RATE100, all.success_rate),
            (scenario_tag.as_str(), scenario_rate),
        ];
        for (tag, value) in rows {
            self.log.log(env_steps, tag, value).map_err(scalars_io)?;
        }
        Ok(())
    }

    /// A failed write of a row is not worth stopping training for; the scalars still have it.
    fn write_episode_row(&mut self, env_steps: u64, e: &EpisodeRecord) {
        let row = crate::csv_line::line([
            env_steps.to_string(),
            e.actor.to_string(),
            e.scenario.clone(),
            e.density.name().to_string(),
            e.seed.to_string(),
            e.outcome.to_string(),
            e.steps.to_string(),
            format!("{:.3}", e.reward),
            format!("{:.1}", e.time_s),
        ]);
        let _ = self.episodes_csv.write_all(row.as_bytes());
    }

    /// Adds a gradient step's loss, mean Q, gradient norm and margin loss to the next log's means.
    pub fn add_step(&mut self, stats: &StepStats) {
        self.losses.add(stats);
    }

    /// Logs the rates since the last log, the replay's size, faults, memory and the mean losses,
    /// and hands every file its buffered rows.
    pub fn log_scalars(&mut self, c: &Counts) -> Result<(), TrainError> {
        let dt = self.last_log.at.elapsed().as_secs_f64().max(1e-9);
        let mut rows: Vec<(&str, f64)> = vec![
            (scalars::ENV_STEPS_PER_S, (c.env_steps - self.last_log.env_steps) as f64 / dt),
            (scalars::GRAD_STEPS_PER_S, (c.grad_steps - self.last_log.grad_steps) as f64 / dt),
            (scalars::REPLAY_TRANSITIONS, c.replay_len as f64),
            (scalars::SUMO_RESTARTS, c.sumo_restarts as f64),
        ];
        rows.extend(procstat::resident_mb().map(|rss| (scalars::RSS_MB, rss)));
        let heap = crate::telemetry::heap::heap_mb();
        rows.extend([(scalars::HEAP_IN_USE_MB, heap.in_use_mb), (scalars::HEAP_FREE_MB, heap.free_mb)]);
        rows.extend(self.loss_rows());
        rows.extend(self.timing_rows(c, dt));
        rows.extend(procstat::Snapshot::now().rows_since(&self.last_log.machine, dt, procstat::ticks_per_s()));
        let (alu_us, memory_us) = procstat::canary_us();
        rows.extend([(scalars::CANARY_ALU_US, alu_us), (scalars::CANARY_MEMORY_US, memory_us)]);
        for (tag, value) in rows {
            self.log.log(c.env_steps, tag, value).map_err(scalars_io)?;
        }
        self.log.flush().map_err(scalars_io)?;
        let _ = self.episodes_csv.flush();
        self.losses = LossSums::default();
        self.last_log = LastLog::now(c);
        Ok(())
    }

    /// The mean losses since the last log (none before a gradient step).
    fn loss_rows(&self) -> Vec<(&'static str, f64)> {
        let s = &self.losses;
        let mut rows = vec![
            (scalars::TRAIN_LOSS, s.mean(s.loss)),
            (scalars::TRAIN_MEAN_Q, s.mean(s.mean_q)),
            (scalars::TRAIN_GRAD_NORM, s.mean(s.grad_norm)),
        ];
        if self.demos {
            rows.push((scalars::TRAIN_MARGIN_LOSS, s.mean(s.margin_loss)));
        }
        rows.into_iter().filter_map(|(tag, mean)| Some((tag, mean?))).collect()
    }

    /// Since the last log: the learner's milliseconds per gradient step and of them sampling's
    /// (none without a step), the share of wall time it waited for transitions, and the actors'
    /// seconds at the gate per second (up to the number of actors).
    fn timing_rows(&self, c: &Counts, dt: f64) -> Vec<(&'static str, f64)> {
        let (now, then) = (c.learner, self.last_log.learner);
        let mut rows = vec![
            (scalars::LEARNER_IDLE_SHARE, (now.idle_s - then.idle_s) / dt),
            (scalars::ACTOR_GATE_S_PER_S, (c.actor_gate_s - self.last_log.actor_gate_s) / dt),
        ];
        let steps = c.grad_steps.saturating_sub(self.last_log.grad_steps);
        if steps > 0 {
            rows.push((scalars::LEARN_MS_PER_STEP, 1e3 * (now.learn_s - then.learn_s) / steps as f64));
            rows.push((scalars::SAMPLE_MS_PER_STEP, 1e3 * (now.sample_s - then.sample_s) / steps as f64));
        }
        rows
    }

    /// Redraws the progress bar, at most twice a second (drawing it every step costs).
    pub fn update_bar(&mut self, c: &Counts) {
        if self.last_bar.elapsed() < Duration::from_millis(500) {
            return;
        }
        self.last_bar = Instant::now();
        self.progress.set_position(c.env_steps);
        let per: Vec<String> = self
            .recent
            .by_scenario
            .iter()
            .map(|(name, w)| format!("{} {:.0}%", name, 100.0 * w.rates().success_rate))
            .collect();
        // Since the last logged scalars: the current rate, not the whole run's.
        let env_per_s =
            (c.env_steps - self.last_log.env_steps) as f64 / self.last_log.at.elapsed().as_secs_f64().max(1e-3);
        self.progress.set_message(format!(
            "ep {} | SR100 {:.0}% ({}) | grad {} | loss {:.3} | {:.0} env/s",
            c.episodes,
            100.0 * self.recent.all.rates().success_rate,
            per.join(", "),
            c.grad_steps,
            self.losses.mean(self.losses.loss).unwrap_or(f64::NAN),
            env_per_s,
        ));
    }

    /// Clears the progress bar (training ended).
    pub fn finish(&self) {
        self.progress.finish_and_clear();
    }

    /// The success rate and mean return of the last [`WINDOW`] episodes, all scenarios.
    pub fn recent_rates(&self) -> Rates {
        self.recent.all.rates()
    }

    /// Each scenario's success rate over its last [`WINDOW`] episodes, by name.
    pub fn per_scenario_rates(&self) -> Vec<ScenarioRate> {
        let rate = |(name, w): (&String, &Window)| ScenarioRate {
            scenario: name.clone(),
            success_rate: w.rates().success_rate,
            episodes: w.0.len(),
        };
        self.recent.by_scenario.iter().map(rate).collect()
    }

    /// The per-scenario windows, as [`TrainState::recent`] keeps them across a resume.
    pub fn windows_by_scenario(&self) -> Vec<(String, Vec<EpisodeResult>)> {
        self.recent.by_scenario.iter().map(|(name, w)| (name.clone(), w.0.iter().copied().collect())).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::OutcomeKind;
    use crate::scenario::Density;

    fn record(scenario: &str, outcome: OutcomeKind, reward: f64, demo: bool) -> EpisodeRecord {
        EpisodeRecord {
            actor: 1,
            scenario: scenario.into(),
            density: Density::Regular,
            seed: 7,
            outcome,
            steps: 30,
            reward,
            time_s: 3.0,
            demo,
        }
    }

    fn stats(loss: f64, margin_loss: f64) -> StepStats {
        StepStats { loss, grad_norm: 2.0, mean_q: 1.0, td_errors: vec![], synced_target: false, margin_loss }
    }

    #[test]
    fn a_row_half_written_by_a_crash_is_cut_off_when_episodes_csv_is_reopened() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(EPISODES_CSV);
        std::fs::write(&path, format!("{EPISODES_HEADER}\nfirst row\nhalf a r")).unwrap();
        let mut csv = open_episodes_csv(dir.path()).unwrap();
        writeln!(csv, "next row").unwrap();
        drop(csv);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), format!("{EPISODES_HEADER}\nfirst row\nnext row\n"));
        // A new file gets its header.
        let fresh = tempfile::tempdir().unwrap();
        drop(open_episodes_csv(fresh.path()).unwrap());
        assert_eq!(std::fs::read_to_string(fresh.path().join(EPISODES_CSV)).unwrap(), format!("{EPISODES_HEADER}\n"));
    }

    #[test]
    fn windows_keep_the_last_hundred_and_start_empty_at_zero() {
        let mut w = Window::default();
        assert_eq!(w.rates(), Rates { success_rate: 0.0, reward_mean: 0.0 });
        for i in 0..WINDOW + 50 {
            // The first 50 (dropped) fail; of the last 100, every other one succeeds.
            w.push(EpisodeResult { success: i >= 50 && i % 2 == 0, reward: i as f64 });
        }
        assert_eq!(w.0.len(), WINDOW);
        let r = w.rates();
        assert_eq!(r.success_rate, 0.5);
        assert_eq!(r.reward_mean, (50..150).sum::<usize>() as f64 / 100.0);
    }

    #[test]
    fn episode_results_keep_the_tuple_format_of_train_json() {
        let r = EpisodeResult { success: true, reward: -1.5 };
        assert_eq!(serde_json::to_string(&r).unwrap(), "[true,-1.5]");
        assert_eq!(serde_json::from_str::<EpisodeResult>("[false,2.0]").unwrap(), (false, 2.0).into());
    }

    #[test]
    fn loss_means_cover_the_steps_since_the_last_log() {
        let mut s = LossSums::default();
        assert_eq!(s.mean(s.loss), None);
        s.add(&stats(1.0, 0.5));
        s.add(&stats(3.0, 1.5));
        assert_eq!((s.mean(s.loss), s.mean(s.margin_loss), s.mean(s.grad_norm)), (Some(2.0), Some(1.0), Some(2.0)));
    }

    #[test]
    fn a_reporter_logs_episodes_rates_and_losses_and_resumes_its_windows() {
        let dir = tempfile::tempdir().unwrap();
        let mut state = TrainState::new(2);
        let mut report = Reporter::open(dir.path(), &state, true, indicatif::ProgressBar::hidden()).unwrap();
        report.episode(10, &record("int-cross", OutcomeKind::Success, 4.0, false)).unwrap();
        report.episode(20, &record("t-left", OutcomeKind::Collision, -2.0, false)).unwrap();
        report.episode(30, &record("t-left", OutcomeKind::Success, 9.0, true)).unwrap();
        report.add_step(&stats(0.5, 0.25));
        let learner = LearnerTimes { learn_s: 0.25, sample_s: 0.05, ..LearnerTimes::default() };
        let counts = Counts {
            env_steps: 30,
            grad_steps: 1,
            episodes: 2,
            replay_len: 5,
            sumo_restarts: 0,
            learner,
            actor_gate_s: 0.0,
        };
        report.log_scalars(&counts).unwrap();
        assert_eq!(report.recent_rates(), Rates { success_rate: 0.5, reward_mean: 1.0 });
        let per = report.per_scenario_rates();
        assert_eq!(
            per.iter().map(|r| (r.scenario.as_str(), r.success_rate, r.episodes)).collect::<Vec<_>>(),
            [("int-cross", 1.0, 1), ("t-left", 0.0, 1)]
        );
        let csv = std::fs::read_to_string(dir.path().join(EPISODES_CSV)).unwrap();
        assert_eq!(
            csv.lines().collect::<Vec<_>>(),
            [
                EPISODES_HEADER,
                "10,1,int-cross,regular,7,success,30,4.000,3.0",
                "20,1,t-left,regular,7,collision,30,-2.000,3.0"
            ]
        );
        let rows = scalars::read_csv(&dir.path().join(scalars::CSV_NAME)).unwrap();
        let value = |tag: &str| rows.iter().rev().find(|r| r.tag == tag).map(|r| r.value);
        assert_eq!(value(scalars::DEMOS_SUCCESS), Some(1.0));
        assert_eq!(value(scalars::SUCCESS_RATE100), Some(0.5));
        assert_eq!(value(scalars::TRAIN_LOSS), Some(0.5));
        assert_eq!(value(scalars::TRAIN_MARGIN_LOSS), Some(0.25));
        // One gradient step of 0.25 s, 0.05 s of it sampling, since the reporter opened.
        assert_eq!(value(scalars::LEARN_MS_PER_STEP), Some(250.0));
        assert_eq!(value(scalars::SAMPLE_MS_PER_STEP), Some(50.0));
        assert_eq!(value(scalars::LEARNER_IDLE_SHARE), Some(0.0));
        // A resumed run continues its scenarios' windows (not the overall one) and its CSV.
        state.env_steps = 30;
        state.recent = report.windows_by_scenario();
        drop(report);
        let resumed = Reporter::open(dir.path(), &state, true, indicatif::ProgressBar::hidden()).unwrap();
        assert_eq!(resumed.per_scenario_rates(), per);
        assert_eq!(resumed.recent_rates(), Rates::default());
        let csv = std::fs::read_to_string(dir.path().join(EPISODES_CSV)).unwrap();
        assert_eq!(csv.matches(EPISODES_HEADER).count(), 1);
    }
}
