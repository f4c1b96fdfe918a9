//! `dqgat train`: a validated [`TrainPlan`] (config, scenarios, output folder, resume point, all
//! checked before any SUMO or tensor work), then [`train`]: the learner (new or resumed), the
//! inference service, N actor threads, and the learner loop on the calling thread.

use super::actor::{self, ActorPlan, ActorTimes};
use super::checkpoint::{self, TrainState};
use super::inference::{snapshot, InferenceService, InferenceStats};
use super::learner::{Learner, LearnerEnd, LearnerParts, LearnerTimes, StartState, StopReason};
use super::report::ScenarioRate;
use super::{Shared, TrainConfig, TrainError};
use crate::agent::d3qn::D3qn;
use crate::agent::replay::{BitplaneCodec, InputShape, PrioritizedReplay};
use crate::scenario::generate::{Family, Split, TEST_SEEDS};
use crate::scenario::{Catalog, Scenario, ScenarioSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{mpsc, Arc};
use std::time::Instant;

/// A validated training run: resolved before any SUMO or tensor work.
pub struct TrainPlan {
    /// The config (validated).
    pub cfg: TrainConfig,
    /// The output folder: logs, TensorBoard events, checkpoints.
    pub out: PathBuf,
    /// The checkpoint folder to continue from.
    pub resume: Option<PathBuf>,
    /// The checkpoint or model whose online weights a fresh run starts from (`--init`).
    pub init: Option<PathBuf>,
    /// The scenarios the actors drive (from the catalog, checked).
    pub scenarios: Vec<Scenario>,
    /// `[options]`: the low-level models' folders, found and checked (empty: no options).
    pub options: Vec<PathBuf>,
    /// A live progress bar on stderr.
    pub progress: bool,
    /// Set by Ctrl-C / SIGTERM: checkpoint and stop.
    pub signal: Arc<AtomicBool>,
    /// Write a checkpoint when training stops (benchmarks do not).
    pub final_checkpoint: bool,
}

impl TrainPlan {
    /// Checks everything a run needs up front: the scenarios exist, the output folder is new (or
    /// the one being resumed), the resume point is a complete checkpoint of the same network.
    pub fn new(
        cfg: TrainConfig,
        out: PathBuf,
        resume: Option<&Path>,
        catalog_dir: &Path,
    ) -> Result<TrainPlan, TrainError> {
        cfg.validate()?;
        if cfg.imitation.is_some() {
            return Err(config_error(
                "this config has an [imitation] section: it configures `dqgat imitate`, not `dqgat train`".into(),
            ));
        }
        // The resume point first: a shipped model's config names a pool the user may not have,
        // and "this folder cannot be resumed" is the error that saves them generating it.
        let resume = match resume {
            Some(path) => {
                let dir = checkpoint::resolve(path)?;
                let state = checkpoint::read_state(&dir)?;
                let manifest = crate::agent::checkpoint::read_manifest(&dir)?;
                // A model shipped for evaluation keeps only the online network: say so now, not
                // after the start line when the learner's files turn out to be missing.
                let mut missing = crate::agent::checkpoint::missing_for_training(&dir, &manifest);
                missing.extend([checkpoint::REPLAY.to_string()].into_iter().filter(|f| !dir.join(f).is_file()));
                if !missing.is_empty() {
                    let path = dir.display().to_string();
                    return Err(crate::agent::AgentError::InferenceOnly { path, missing: missing.join(", ") }.into());
                }
                if manifest.network != cfg.net() {
                    return Err(TrainError::Resume {
                        path: dir.display().to_string(),
                        reason: format!("it trained a {} network of another size or kind than this config's; resume with the config in {}", manifest.network.variant.name(), dir.join(checkpoint::CONFIG).display()),
                    });
                }
                if state.actors.len() != cfg.run.actors {
                    return Err(config_error(format!(
                        "key `run.actors`: the checkpoint has {} actors, the config {}",
                        state.actors.len(),
                        cfg.run.actors
                    )));
                }
                Some(dir)
            }
            None => {
                if out.join(checkpoint::FOLDER).exists() {
                    return Err(config_error(format!(
                        "{} already holds a training run: pass --resume {} to continue it, or another --out",
                        out.display(),
                        out.display()
                    )));
                }
                None
            }
        };
        let scenarios = training_scenarios(&cfg, catalog_dir)?;
        let options = option_models(&cfg)?;
        Ok(TrainPlan {
            cfg,
            out,
            resume,
            init: None,
            scenarios,
            options,
            progress: true,
            signal: Arc::new(AtomicBool::new(false)),
            final_checkpoint: true,
        })
    }
}

impl TrainPlan {
    /// A fresh run that starts from the online weights of `model` (a checkpoint or a shipped
    /// model's folder) instead of random ones: fine-tuning, or more time for a run whose resume
    /// state was not kept. The model must hold this config's network for this config's
    /// observation. The demonstrations are still collected (batches keep drawing from them) but
    /// their pre-training phase is skipped: it exists to initialise weights, and these are trained.
    pub fn with_init(mut self, model: &Path) -> Result<TrainPlan, TrainError> {
        if self.resume.is_some() {
            return Err(config_error("--init starts a new run and --resume continues one: pass one of them".into()));
        }
        let dir = checkpoint::resolve(model).map_err(|e| match e {
            TrainError::Resume { path, reason } => TrainError::Init { path, reason },
            other => other,
        })?;
        let manifest = crate::agent::checkpoint::read_manifest(&dir)?;
        let fail = |reason: String| TrainError::Init { path: dir.display().to_string(), reason };
        if manifest.network != self.cfg.net() {
            return Err(fail(format!(
                "it holds a {} network of another size or kind than this config's; train with its config {}",
                manifest.network.variant.name(),
                dir.join(checkpoint::CONFIG).display()
            )));
        }
        if manifest.observation != self.cfg.observation {
            return Err(fail(format!(
                "its network observes {}, this config {}; train with its config {}",
                manifest.observation.describe(),
                self.cfg.observation.describe(),
                dir.join(checkpoint::CONFIG).display()
            )));
        }
        self.cfg.demos.pretrain_steps = 0;
        self.init = Some(dir);
        Ok(self)
    }
}

/// The junction count a missing pool's folder names (`gen/train-64`: 64), else 16: the size of the
/// command the refusal suggests.
fn pool_size_hint(dir: &Path) -> u32 {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    name.rsplit('-').next().and_then(|n| n.parse().ok()).filter(|&n| n > 0).unwrap_or(16)
}

/// The scenarios a config trains on (`run.scenarios`, default the catalog's training set), with
/// `run.episode_time_limit_s` applied.
pub fn training_scenarios(cfg: &TrainConfig, catalog_dir: &Path) -> Result<Vec<Scenario>, TrainError> {
    let run = &cfg.run;
    let mut scenarios = Vec::new();
    if run.catalogs.is_empty() || !run.scenarios.is_empty() {
        let catalog = Catalog::load(catalog_dir)?;
        refuse_test_junctions(&catalog, run.allow_test_junctions)?;
        let names: Vec<String> = if run.scenarios.is_empty() {
            catalog.scenarios.iter().filter(|s| s.set == ScenarioSet::Train).map(|s| s.name.clone()).collect()
        } else {
            run.scenarios.clone()
        };
        for name in &names {
            scenarios.push(catalog.get(name).map_err(|e| config_error(format!("key `run.scenarios`: {e}")))?.clone());
        }
    }
    let families = families(&run.families)?;
    for dir in &run.catalogs {
        if !dir.is_dir() {
            return Err(config_error(format!(
                "key `run.catalogs`: {} does not exist; write the pool first, e.g. `dqgat nets generate --family mixed \
                 --seed 1 --count {} --out {}`",
                dir.display(),
                pool_size_hint(dir),
                dir.display()
            )));
        }
        let catalog = Catalog::load(dir).map_err(|e| config_error(format!("key `run.catalogs`: {e}")))?;
        refuse_test_junctions(&catalog, run.allow_test_junctions)?;
        let of_family =
            |s: &Scenario| families.is_empty() || s.generated.as_ref().is_some_and(|g| families.contains(&g.family));
        scenarios.extend(catalog.scenarios.iter().filter(|s| of_family(s)).cloned());
    }
    // Envs and policies cache per-net work by scenario name: two catalogs' `t-5` must not share it.
    let mut seen: std::collections::BTreeMap<&str, &Path> = std::collections::BTreeMap::new();
    for s in &scenarios {
        if let Some(other) = seen.insert(&s.name, &s.file).filter(|f| *f != s.file.as_path()) {
            return Err(config_error(format!(
                "keys `run.scenarios` and `run.catalogs`: two scenarios are named `{}` ({} and {}); rename one folder",
                s.name,
                other.display(),
                s.file.display()
            )));
        }
    }
    if cfg.run.episode_time_limit_s > 0.0 {
        for s in &mut scenarios {
            s.time_limit_s = cfg.run.episode_time_limit_s;
        }
    }
    if scenarios.is_empty() {
        return Err(config_error(
            "keys `run.scenarios`, `run.catalogs`, `run.families`: no scenario to train on".into(),
        ));
    }
    Ok(scenarios)
}

fn families(names: &[String]) -> Result<Vec<Family>, TrainError> {
    names
        .iter()
        .map(|n| {
            Family::parse(n).filter(|f| *f != Family::Mixed).ok_or_else(|| {
                let known: Vec<&str> = Family::DRAWN.iter().map(|f| f.name()).collect();
                config_error(format!("key `run.families`: `{n}` is not a family; choose from {}", known.join(", ")))
            })
        })
        .collect()
}

/// Junctions generated from test seeds are for evaluation: training on them is refused unless the
/// config says it means it.
fn refuse_test_junctions(catalog: &Catalog, allowed: bool) -> Result<(), TrainError> {
    if allowed {
        return Ok(());
    }
    let test: Vec<&str> = catalog
        .scenarios
        .iter()
        .filter(|s| s.generated.as_ref().is_some_and(|g| g.split == Split::Test))
        .map(|s| s.name.as_str())
        .collect();
    if let Some(first) = test.first() {
        return Err(config_error(format!(
            "the catalog {} holds {} junctions generated from test seeds (e.g. {first}): train on junctions generated \
             from seeds below {}, or set run.allow_test_junctions = true if you mean it",
            catalog.dir.display(),
            test.len(),
            TEST_SEEDS.start
        )));
    }
    Ok(())
}

/// The folders of `[options]`, each checked from its manifest to act in this config's env.
pub(crate) fn option_models(cfg: &TrainConfig) -> Result<Vec<PathBuf>, TrainError> {
    let Some(options) = &cfg.options else { return Ok(Vec::new()) };
    let dirs = options.resolve()?;
    let actions = cfg.env()?.actions_kmh.len();
    for (i, dir) in dirs.iter().enumerate() {
        crate::agent::options::check_option(i, dir, &cfg.observation, actions)
            .map_err(|e| config_error(format!("key `options.models[{i}]`: {e}")))?;
    }
    Ok(dirs)
}

fn config_error(message: String) -> TrainError {
    TrainError::Config(super::config::ConfigError(message))
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Why the run ended.
    pub stop: StopReason,
    /// Env steps (0.1 s) of all runs so far.
    pub env_steps: u64,
    /// Gradient steps of all runs so far.
    pub grad_steps: u64,
    /// Episodes of all runs so far.
    pub episodes: u64,
    /// Of this run (not the ones it resumed), s.
    pub wall_s: f64,
    /// Env steps of this run.
    pub env_steps_this_run: u64,
    /// Gradient steps of this run.
    pub grad_steps_this_run: u64,
    /// Success fraction of the last 100 episodes.
    pub success_rate100: f64,
    /// Mean undiscounted reward of the last 100 episodes.
    pub reward_mean100: f64,
    /// Each scenario's success rate over its last episodes.
    pub per_scenario: Vec<ScenarioRate>,
    /// SUMOs (or env workers) restarted after a crash or hang.
    pub sumo_restarts: u64,
    /// The last checkpoint written, if any.
    pub checkpoint: Option<PathBuf>,
    /// Where each actor's time went.
    pub actors: Vec<ActorTimes>,
    /// Where the learner's time went.
    pub learner: LearnerTimes,
    /// What the inference service did.
    pub inference: InferenceStats,
}

pub(crate) fn codec_for(cfg: &TrainConfig) -> Result<BitplaneCodec, TrainError> {
    Ok(BitplaneCodec::new(InputShape::of_net(&cfg.net()))?)
}

/// The learner, the replay, the demonstrations' replay and the counters: fresh, or from the
/// resume checkpoint.
pub(crate) fn start_state(plan: &TrainPlan, codec: &BitplaneCodec) -> Result<StartState, TrainError> {
    let cfg = &plan.cfg;
    let mut d3qn = D3qn::new(&cfg.net(), cfg.learner.clone(), cfg.learner.device.resolve()?)?;
    let demo_capacity = demo_capacity(cfg, &plan.scenarios);
    let demo_cfg = crate::agent::replay::ReplayConfig { capacity: demo_capacity.max(1), ..cfg.replay.clone() };
    match &plan.resume {
        None => {
            let demos = match cfg.demos.enabled() {
                true => Some(PrioritizedReplay::new(demo_cfg, codec.clone())?),
                false => None,
            };
            let replay = PrioritizedReplay::new(cfg.replay.clone(), codec.clone())?;
            let mut state = TrainState::new(cfg.run.actors);
            if let Some(model) = &plan.init {
                crate::agent::checkpoint::init_from(model, &mut d3qn)?;
                state.initialised_from = Some(model.display().to_string());
            }
            Ok(StartState { d3qn, replay, demos, state })
        }
        Some(dir) => {
            crate::agent::checkpoint::load_into(dir, &mut d3qn)?;
            let replay = PrioritizedReplay::load(&dir.join(checkpoint::REPLAY), codec.clone())?;
            let demos_path = dir.join(checkpoint::DEMOS);
            let demos = match (cfg.demos.enabled(), demos_path.exists()) {
                (false, _) => None,
                (true, true) => Some(PrioritizedReplay::load(&demos_path, codec.clone())?),
                (true, false) => Some(PrioritizedReplay::new(demo_cfg, codec.clone())?),
            };
            let state = checkpoint::read_state(dir)?;
            Ok(StartState { d3qn, replay, demos, state })
        }
    }
}

/// Room for every demonstration (a protected replay is never overwritten): each episode ends at
/// its time limit at the latest, one decision per `mdp.decision_steps` steps of 0.1 s.
fn demo_capacity(cfg: &TrainConfig, scenarios: &[Scenario]) -> usize {
    let longest_s = scenarios.iter().map(|s| s.time_limit_s).fold(60.0, f64::max);
    let decisions = (longest_s / (0.1 * cfg.mdp.decision_steps as f64)).ceil() as usize + 2;
    cfg.demos.episodes_per_actor as usize * cfg.run.actors * decisions
}

pub(crate) fn progress_bar(plan: &TrainPlan, position: u64) -> indicatif::ProgressBar {
    if !plan.progress {
        return indicatif::ProgressBar::hidden();
    }
    let total = plan.cfg.run.env_steps;
    let bar = if total > 0 { indicatif::ProgressBar::new(total) } else { indicatif::ProgressBar::no_length() };
    let template = if total > 0 {
        "train [{elapsed_precise}] {bar:24} {pos}/{len} env steps {msg}"
    } else {
        "train [{elapsed_precise}] {pos} env steps {msg}"
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(template).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(position);
    bar
}

/// Creates the output folder and writes the resolved config into it.
pub(crate) fn write_config(plan: &TrainPlan) -> Result<(), TrainError> {
    std::fs::create_dir_all(&plan.out)
        .map_err(|e| TrainError::io(format!("cannot create {}", plan.out.display()), e))?;
    let path = plan.out.join(checkpoint::CONFIG);
    crate::atomic::write(&path, plan.cfg.to_toml().as_bytes())
        .map_err(|e| TrainError::io(format!("cannot write {}", path.display()), e))
}

/// Starts actors `ids` (global numbers), each from its state in `starts`, asking `service` for
/// actions and sending to `tx`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn spawn_actors(
    cfg: &TrainConfig,
    scenarios: &Arc<Vec<Scenario>>,
    options: &[PathBuf],
    codec: &BitplaneCodec,
    ids: std::ops::Range<usize>,
    starts: &[actor::ActorState],
    shared: &Arc<Shared>,
    service: &InferenceService,
    tx: &mpsc::Sender<super::ToLearner>,
) -> Result<Vec<std::thread::JoinHandle<ActorTimes>>, TrainError> {
    let env = cfg.env()?;
    let mut handles = Vec::new();
    for id in ids {
        let actor_plan = ActorPlan {
            id,
            base_seed: cfg.run.base_seed,
            scenarios: scenarios.clone(),
            densities: cfg.run.densities.clone(),
            levels: cfg.run.density,
            env: env.clone(),
            net: cfg.net(),
            codec: codec.clone(),
            start: starts.get(id).cloned().unwrap_or_else(actor::ActorState::fresh),
            mdp: cfg.mdp.clone(),
            gamma: cfg.learner.gamma,
            demos: cfg.demos.clone(),
            demo_policy: crate::env::FsmTtcConfig::default(),
            options: options.to_vec(),
        };
        let (shared, infer, tx) = (shared.clone(), service.client(), tx.clone());
        let handle = std::thread::Builder::new()
            .name(format!("actor-{id}"))
            .spawn(move || actor::run(actor_plan, shared, infer, tx))
            .map_err(|e| TrainError::io("cannot start an actor thread", e))?;
        handles.push(handle);
    }
    Ok(handles)
}

/// `run.keep_freed_memory`: fixed glibc allocator thresholds, set before the first tensor.
pub(crate) fn tune_allocator(cfg: &TrainConfig) {
    if cfg.run.keep_freed_memory && !crate::telemetry::heap::keep_freed_memory() {
        tracing::warn!(
            "glibc refused the allocator thresholds of run.keep_freed_memory; training goes on without them"
        );
    }
}

/// The acting mode of a config's inference service.
pub(crate) fn acting_mode(cfg: &TrainConfig) -> crate::agent::nets::Mode {
    if cfg.explore.noise_per_actor {
        crate::agent::nets::Mode::EXPLORE_PER_SAMPLE
    } else {
        crate::agent::nets::Mode::EXPLORE
    }
}

/// Runs training to its stop condition (env steps, wall time, or the signal flag).
pub fn train(plan: &TrainPlan) -> Result<TrainSummary, TrainError> {
    let cfg = &plan.cfg;
    tune_allocator(cfg);
    write_config(plan)?;
    let codec = codec_for(cfg)?;
    let start = start_state(plan, &codec)?;
    let state = &start.state;
    let run = &cfg.run;
    let service = InferenceService::start(
        &cfg.net(),
        codec.clone(),
        snapshot(start.d3qn.online_vars()),
        cfg.learner.seed ^ 0x5eed,
        run.actors,
        run.inference_threads,
        acting_mode(cfg),
    )?;
    // After the service set its own: this thread (the learner's) takes `torch_threads`.
    tch::set_num_threads(run.learner_threads() as i32);
    let shared = Arc::new(Shared::new(cfg, state.actors.clone(), state));
    let (env0, grad0) = (state.env_steps, state.grad_steps);
    let scenarios = Arc::new(plan.scenarios.clone());
    let (tx, rx) = mpsc::channel();
    let started = Instant::now();
    let ids = 0..cfg.run.actors;
    let handles = spawn_actors(cfg, &scenarios, &plan.options, &codec, ids, &state.actors, &shared, &service, &tx)?;
    drop(tx);
    let progress = progress_bar(plan, state.env_steps);
    let mut learner = Learner::new(LearnerParts {
        cfg: cfg.clone(),
        out: plan.out.clone(),
        start,
        shared: shared.clone(),
        infer: super::inference::Publisher::Local(service.client()),
        signal: plan.signal.clone(),
        progress,
        final_checkpoint: plan.final_checkpoint,
    })?;
    let result = learner.run(&rx);
    shared.request_stop();
    drop(rx);
    let actors: Vec<ActorTimes> = handles.into_iter().map(|h| h.join().unwrap_or_default()).collect();
    let end = learner.end();
    drop(learner);
    let inference = service.stop();
    let stop = result?;
    let restarts = shared.sumo_restarts.load(std::sync::atomic::Ordering::Relaxed);
    Ok(summarize(
        plan,
        stop,
        end,
        RunStart { at: started, env_steps: env0, grad_steps: grad0 },
        restarts,
        actors,
        inference,
    ))
}

/// Where a run started, for its summary.
pub(crate) struct RunStart {
    /// When.
    pub at: Instant,
    /// The env steps of the runs it resumes.
    pub env_steps: u64,
    /// Their gradient steps.
    pub grad_steps: u64,
}

/// The summary of a run that ended in `stop` with the learner's `end`.
pub(crate) fn summarize(
    plan: &TrainPlan,
    stop: StopReason,
    end: LearnerEnd,
    start: RunStart,
    sumo_restarts: u64,
    actors: Vec<ActorTimes>,
    inference: InferenceStats,
) -> TrainSummary {
    let (st, rates) = (end.state, end.rates);
    let checkpoint = plan.final_checkpoint.then(|| checkpoint::resolve(&plan.out).ok()).flatten();
    TrainSummary {
        stop,
        env_steps: st.env_steps,
        grad_steps: st.grad_steps,
        episodes: st.episodes,
        wall_s: start.at.elapsed().as_secs_f64(),
        env_steps_this_run: st.env_steps - start.env_steps,
        grad_steps_this_run: st.grad_steps - start.grad_steps,
        success_rate100: rates.success_rate,
        reward_mean100: rates.reward_mean,
        per_scenario: end.per_scenario,
        sumo_restarts,
        checkpoint,
        actors,
        learner: end.times,
        inference,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_pools_suggested_command_writes_as_many_junctions_as_its_name_says() {
        assert_eq!(pool_size_hint(Path::new("gen/train-64")), 64);
        assert_eq!(pool_size_hint(Path::new("gen/train-256/")), 256);
        assert_eq!(pool_size_hint(Path::new("gen/pool")), 16);
        assert_eq!(pool_size_hint(Path::new("gen/train-0")), 16);
    }
}
