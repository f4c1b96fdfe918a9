//! `dqgat imitate`: behaviour cloning, the paper's IL-Conser and IL-Aggr baselines (Sec. V-B). A
//! scripted demonstrator (FSM-TTC with the config's thresholds: cautious or aggressive) drives
//! training scenarios on training seeds ([`collect`]); the DQ-GAT network of the config (the same
//! encoder, GAT and head as `dqgat train` builds) learns its choices by cross-entropy, its
//! Q-values read as logits over the target speeds. The output folder is a model folder that
//! `dqgat eval --policy dqgat --model DIR` (and `render`, `explain`) drive: `checkpoint.json` and
//! the weights, the resolved `config.toml`, `scalars.csv` with TensorBoard events, `curves.{svg,png}`
//! ([`curves`]) and `imitation.json` (the demonstrations' outcomes, losses, accuracies, timings).

pub mod collect;
pub mod curves;

use super::config::{ConfigError, TrainConfig};
use super::TrainError;
use crate::agent::d3qn::D3qn;
use crate::agent::replay::{BitplaneCodec, InputShape, ObservationCodec, PackedInput};
use crate::agent::{positive, require, AgentError, OutOfRange};
use crate::env::FsmTtcConfig;
use crate::scenario::Scenario;
use crate::telemetry::scalars;
use collect::{DemoEpisode, DemoStats};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::Tensor;

/// The `[imitation]` section of a training config: what `dqgat imitate` clones and how long.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImitationConfig {
    /// Demonstration episodes each of the `run.actors` envs drives (scenarios and densities in
    /// turn over the whole set).
    pub episodes_per_actor: u64,
    /// Cross-entropy gradient steps (batches of `learner.batch_size`, Adam at `learner.learning_rate`).
    pub steps: u64,
    /// Every this-many-th episode is held out for validation (0: none).
    pub validate_every: u64,
    /// Log (and validate) every this many gradient steps.
    pub log_every: u64,
    /// The demonstrator: FSM-TTC with these thresholds (the keys of configs/fsm-ttc.toml).
    pub demonstrator: FsmTtcConfig,
}

impl Default for ImitationConfig {
    fn default() -> Self {
        ImitationConfig {
            episodes_per_actor: 100,
            steps: 2000,
            validate_every: 10,
            log_every: 100,
            demonstrator: FsmTtcConfig::default(),
        }
    }
}

impl ImitationConfig {
    /// The first setting outside its range (keys relative to `[imitation]`).
    pub fn check(&self) -> Result<(), OutOfRange> {
        require(self.episodes_per_actor >= 1, "episodes_per_actor", "≥ 1", self.episodes_per_actor)?;
        require(self.steps >= 1, "steps", "≥ 1", self.steps)?;
        require(self.log_every >= 1, "log_every", "≥ 1", self.log_every)?;
        require(self.validate_every != 1, "validate_every", "0 (none) or ≥ 2", self.validate_every)?;
        let d = &self.demonstrator;
        require(positive(d.cruise_kmh), "demonstrator.cruise_kmh", "> 0", d.cruise_kmh)?;
        require(positive(d.accept_gap_s), "demonstrator.accept_gap_s", "> 0", d.accept_gap_s)
    }
}

/// Why imitation stopped. Every message is one line naming the problem and the fix.
#[derive(Debug, thiserror::Error)]
pub enum ImitationError {
    /// The config, the scenarios or the output folder.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The network, the learner or writing the model.
    #[error(transparent)]
    Agent(#[from] AgentError),
    /// The simulation failed (fatal ones are retried with a fresh SUMO first).
    #[error(transparent)]
    Sim(crate::env::EnvError),
    /// An env gave up.
    #[error("{0}")]
    Env(String),
    /// The demonstrations cannot train a network (none, or fewer than a batch).
    #[error("{0}")]
    Data(String),
    /// A file could not be written.
    #[error("{context}: {source}")]
    Io {
        /// What was being done, naming the file.
        context: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The curves could not be drawn.
    #[error("{0}")]
    Plot(crate::telemetry::curves::PlotError),
    /// A demonstration thread panicked (a bug).
    #[error("a demonstration thread panicked")]
    Panicked,
}

impl From<ConfigError> for ImitationError {
    fn from(e: ConfigError) -> Self {
        ImitationError::Train(TrainError::Config(e))
    }
}

impl ImitationError {
    fn from_env(e: crate::env::EnvError) -> Self {
        ImitationError::Sim(e)
    }

    fn is_fatal(&self) -> bool {
        matches!(self, ImitationError::Sim(e) if e.is_fatal())
    }

    /// Bad arguments, config or files given by the user (exit status 2).
    pub fn is_input_error(&self) -> bool {
        match self {
            ImitationError::Train(e) => e.is_input_error(),
            ImitationError::Data(_) => true,
            _ => false,
        }
    }
}

/// A validated imitation run: everything checked before any SUMO or tensor work.
#[derive(Debug, Clone)]
pub struct ImitationPlan {
    /// The config (validated, with an `[imitation]` section).
    pub cfg: TrainConfig,
    /// The scenarios the demonstrator drives.
    pub scenarios: Vec<Scenario>,
    /// The output (model) folder.
    pub out: PathBuf,
    /// A live progress bar on stderr.
    pub progress: bool,
}

impl TrainConfig {
    /// The `[imitation]` section; only [`ImitationPlan`]s (which check it is there) call this.
    pub(crate) fn imitation(&self) -> &ImitationConfig {
        self.imitation.as_ref().expect("an imitation plan's config has an [imitation] section")
    }
}

impl ImitationPlan {
    /// Checks the config (it must have `[imitation]`), the scenarios and that `out` holds no model yet.
    pub fn new(cfg: TrainConfig, out: PathBuf, catalog_dir: &Path) -> Result<ImitationPlan, ImitationError> {
        cfg.validate()?;
        if cfg.imitation.is_none() {
            return Err(ConfigError(
                "no [imitation] section: `dqgat imitate` needs one (see configs/il-conser.toml); train RL with `dqgat train`"
                    .into(),
            )
            .into());
        }
        let scenarios = super::run::training_scenarios(&cfg, catalog_dir)?;
        if out.join(crate::agent::checkpoint::MANIFEST).exists() {
            return Err(ConfigError(format!("{} already holds a model: pass another --out", out.display())).into());
        }
        Ok(ImitationPlan { cfg, scenarios, out, progress: true })
    }
}

/// Loss and accuracy over some samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Fit {
    /// Mean cross-entropy, nats.
    pub loss: f64,
    /// Share of samples whose argmax is the demonstrator's action.
    pub accuracy: f64,
}

/// What a run did (also written to `imitation.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ImitationSummary {
    /// The training episodes' outcomes and labels.
    pub train: DemoStats,
    /// The held-out episodes'.
    pub validation: DemoStats,
    /// Gradient steps taken.
    pub steps: u64,
    /// The last `log_every` steps' training fit (batch statistics).
    pub train_fit: Fit,
    /// The validation fit of the final network (evaluation mode); None without a validation set.
    pub validation_fit: Option<Fit>,
    /// Wall time driving the demonstrations, s.
    pub collect_s: f64,
    /// Wall time of the gradient steps (validation included), s.
    pub train_s: f64,
}

/// Drives the demonstrations, clones them, writes the model folder.
pub fn imitate(plan: &ImitationPlan) -> Result<ImitationSummary, ImitationError> {
    let cfg = &plan.cfg;
    let il = cfg.imitation();
    std::fs::create_dir_all(&plan.out)
        .map_err(|e| ImitationError::Io { context: format!("cannot create {}", plan.out.display()), source: e })?;
    write(&plan.out.join(super::checkpoint::CONFIG), cfg.to_toml().as_bytes())?;
    let started = Instant::now();
    let bar = progress_bar(plan, il.episodes_per_actor * cfg.run.actors as u64, "demonstrations");
    let episodes = collect::collect(plan, &bar)?;
    bar.finish_and_clear();
    let collect_s = started.elapsed().as_secs_f64();
    let held_out = |e: &DemoEpisode| il.validate_every > 0 && (e.index + 1) % il.validate_every == 0;
    let (val, train): (Vec<DemoEpisode>, Vec<DemoEpisode>) = episodes.into_iter().partition(held_out);
    let actions = cfg.env()?.actions_kmh.len();
    let (train_stats, val_stats) = (DemoStats::of(&train, actions), DemoStats::of(&val, actions));
    let samples: Vec<(PackedInput, i64)> = train.into_iter().flat_map(|e| e.samples).collect();
    let val_samples: Vec<(PackedInput, i64)> = val.into_iter().flat_map(|e| e.samples).collect();
    if samples.len() < cfg.learner.batch_size {
        return Err(ImitationError::Data(format!(
            "the demonstrations gave {} training samples, fewer than a batch of {}: raise imitation.episodes_per_actor",
            samples.len(),
            cfg.learner.batch_size
        )));
    }
    let started = Instant::now();
    let codec = BitplaneCodec::new(InputShape::of_net(&cfg.net()))?;
    let mut d3qn = D3qn::new(&cfg.net(), cfg.learner.clone(), tch::Device::Cpu)?;
    let mut log = scalars::ScalarLog::open(&plan.out).map_err(|e| ImitationError::Io {
        context: format!("cannot open the logs in {}", plan.out.display()),
        source: e,
    })?;
    let bar = progress_bar(plan, il.steps, "imitation steps");
    let (mut window, mut train_fit) = (Vec::new(), Fit::default());
    let csv = log.csv_path().display().to_string();
    let io = |e| ImitationError::Io { context: format!("cannot write {csv}"), source: e };
    for step in 1..=il.steps {
        let picks: Vec<usize> = (0..cfg.learner.batch_size).map(|_| d3qn.rng().gen_range(0..samples.len())).collect();
        let (input, labels) = batch(&codec, &samples, &picks);
        window.push(d3qn.imitation_step(&input, &labels)?);
        bar.inc(1);
        if step % il.log_every == 0 || step == il.steps {
            train_fit = mean_fit(&window);
            window.clear();
            log.log(step, scalars::IMITATE_LOSS, train_fit.loss).map_err(io)?;
            log.log(step, scalars::IMITATE_ACCURACY, train_fit.accuracy).map_err(io)?;
            if !val_samples.is_empty() {
                let v = validate(&d3qn, &codec, &val_samples)?;
                log.log(step, scalars::IMITATE_VAL_LOSS, v.loss).map_err(io)?;
                log.log(step, scalars::IMITATE_VAL_ACCURACY, v.accuracy).map_err(io)?;
                bar.set_message(format!("loss {:.3}, validation accuracy {:.1} %", train_fit.loss, 100.0 * v.accuracy));
            }
            log.flush().map_err(io)?;
        }
    }
    bar.finish_and_clear();
    let validation_fit = if val_samples.is_empty() { None } else { Some(validate(&d3qn, &codec, &val_samples)?) };
    d3qn.sync_target()?;
    let counters = crate::agent::checkpoint::TrainingCounters {
        grad_steps: d3qn.grad_steps(),
        env_steps: (train_stats.samples + val_stats.samples) * cfg.mdp.decision_steps as u64,
        episodes: train_stats.episodes + val_stats.episodes,
    };
    crate::agent::checkpoint::save(&plan.out, &d3qn, &cfg.observation, counters)?;
    let summary = ImitationSummary {
        train: train_stats,
        validation: val_stats,
        steps: il.steps,
        train_fit,
        validation_fit,
        collect_s,
        train_s: started.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&summary).expect("the summary serialises");
    write(&plan.out.join(SUMMARY), json.as_bytes())?;
    curves::plot(&plan.out).map_err(ImitationError::Plot)?;
    Ok(summary)
}

/// `imitation.json`.
pub const SUMMARY: &str = "imitation.json";

fn write(path: &Path, bytes: &[u8]) -> Result<(), ImitationError> {
    crate::atomic::write(path, bytes)
        .map_err(|e| ImitationError::Io { context: format!("cannot write {}", path.display()), source: e })
}

fn progress_bar(plan: &ImitationPlan, total: u64, what: &str) -> indicatif::ProgressBar {
    if !plan.progress {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    let template = format!("imitate [{{elapsed_precise}}] {{bar:24}} {{pos}}/{{len}} {what} {{msg}}");
    bar.set_style(
        indicatif::ProgressStyle::with_template(&template).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

fn batch(codec: &BitplaneCodec, samples: &[(PackedInput, i64)], picks: &[usize]) -> (crate::agent::NetInput, Tensor) {
    let items: Vec<&PackedInput> = picks.iter().map(|&i| &samples[i].0).collect();
    let labels: Vec<i64> = picks.iter().map(|&i| samples[i].1).collect();
    (codec.decode_batch(&items), Tensor::from_slice(&labels))
}

fn mean_fit(fits: &[(f64, f64)]) -> Fit {
    let n = fits.len().max(1) as f64;
    Fit { loss: fits.iter().map(|f| f.0).sum::<f64>() / n, accuracy: fits.iter().map(|f| f.1).sum::<f64>() / n }
}

/// The fit of the network as it drives (evaluation mode) on every held-out sample.
fn validate(d3qn: &D3qn, codec: &BitplaneCodec, samples: &[(PackedInput, i64)]) -> Result<Fit, ImitationError> {
    let (mut loss, mut correct) = (0.0, 0.0);
    let indices: Vec<usize> = (0..samples.len()).collect();
    for chunk in indices.chunks(256) {
        let (input, labels) = batch(codec, samples, chunk);
        let (l, a) = d3qn.imitation_fit(&input, &labels)?;
        loss += l * chunk.len() as f64;
        correct += a * chunk.len() as f64;
    }
    let n = samples.len() as f64;
    Ok(Fit { loss: loss / n, accuracy: correct / n })
}
