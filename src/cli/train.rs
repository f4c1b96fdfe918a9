//! `dqgat train`: config + flags → a validated [`TrainPlan`] → training with a live progress bar.
//! Ctrl-C or SIGTERM checkpoints and stops; a second one exits at once.

use anyhow::{Context, Result};
use dqgat::sim::Backend;
use dqgat::train::{self, TrainConfig, TrainPlan};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args)]
pub struct TrainArgs {
    /// Training config (configs/paper.toml, configs/cpu.toml, configs/smoke.toml). Default: with
    /// --resume, the config the run resolved (its checkpoint's config.toml), else configs/cpu.toml.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder: logs, TensorBoard events, checkpoints (default: runs/<config name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder (or from this checkpoint); its folder is the output.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Start a new run from the online weights of this checkpoint or model folder (e.g.
    /// models/dqgat-cpu) instead of random ones: fresh optimizer, replay and counters; the
    /// demonstrations' pre-training is skipped. The model must match the config's network and
    /// observation.
    #[arg(long, conflicts_with = "resume")]
    pub init: Option<PathBuf>,
    /// Override the config's run.env_steps (stop after this many env steps in total).
    #[arg(long)]
    pub env_steps: Option<u64>,
    /// Override the config's run.wall_s (stop after this many seconds of this run).
    #[arg(long)]
    pub wall_s: Option<f64>,
    /// Override the config's run.actors.
    #[arg(long)]
    pub actors: Option<usize>,
    #[arg(long, help = super::CATALOG_HELP)]
    pub catalog: Option<PathBuf>,
    /// Override the config's env.backend: traci (a `sumo` child per actor) or libsumo (SUMO inside
    /// a worker process per actor).
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Override a config key, in TOML syntax (repeatable): `--set network.variant=gcn-distance`,
    /// `--set run.wall_s=1200`. The run's resolved config.toml records the result.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Run under `mpirun -np N` (N ≥ 2): rank 0 learns, writes the logs and checkpoints; ranks
    /// 1..N−1 share `run.actors` between them (docs/TRAINING.md, "On several machines").
    #[arg(long)]
    pub distributed: bool,
}

pub fn plan(a: &TrainArgs) -> Result<TrainPlan> {
    // The resumed run's own config (its checkpoint's resolved config.toml), found once. With
    // --config, a resume point that is not one is reported later, after the config's own checks.
    let resolve = |r: &std::path::Path| train::checkpoint::resolve(r).map(|d| d.join(train::checkpoint::CONFIG));
    let own = match (&a.config, a.resume.as_deref()) {
        (None, Some(resume)) => Some(resolve(resume)?),
        (Some(_), Some(resume)) => resolve(resume).ok(),
        (_, None) => None,
    };
    let config = match (&a.config, &own) {
        (Some(config), _) => config.clone(),
        (None, Some(own)) => own.clone(),
        (None, None) => PathBuf::from(DEFAULT_CONFIG),
    };
    let mut cfg = TrainConfig::load_with(&config, &a.set)?;
    if let (Some(_), Some(own)) = (&a.config, &own) {
        warn_if_not_the_runs_config(&cfg, own);
    }
    if let Some(n) = a.env_steps {
        cfg.run.env_steps = n;
    }
    if let Some(s) = a.wall_s {
        cfg.run.wall_s = s;
    }
    if let Some(n) = a.actors {
        cfg.run.actors = n;
    }
    if let Some(b) = a.backend {
        cfg.env.backend = b;
    }
    cfg.env.backend.check().map_err(anyhow::Error::msg)?;
    // A GPU that is not there is refused before anything starts.
    cfg.learner.device.resolve().map_err(|e| train::config::ConfigError(e.to_string()))?;
    let out = match (&a.out, &a.resume) {
        (Some(out), _) => out.clone(),
        (None, Some(resume)) => run_folder_of(resume),
        (None, None) => {
            let stem = config.file_stem().map_or("run".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from("runs").join(stem)
        }
    };
    let catalog = super::scenarios::catalog(a.catalog.clone())?;
    let mut plan = TrainPlan::new(cfg, out, a.resume.as_deref(), &catalog.dir)?;
    if let Some(model) = &a.init {
        plan = plan.with_init(model)?;
    }
    plan.progress = !a.quiet;
    Ok(plan)
}

/// The config to train with when `--config` is not given and nothing is resumed. A resume
/// without `--config` trains with the run's own config as it resolved it: it continues that run,
/// not today's defaults (its `"auto"` settings and an `--init` run's skipped pre-training stay).
const DEFAULT_CONFIG: &str = "configs/cpu.toml";

/// A `--config` given with `--resume` wins, but the keys where it departs from the run's own
/// config (`own`) are named: a resume with another config is another experiment (e.g. a
/// pre-training length the run never had stalls the actors until the learner has taken those steps).
fn warn_if_not_the_runs_config(cfg: &TrainConfig, own: &std::path::Path) {
    let Ok(own) = TrainConfig::load(own) else { return };
    let (Ok(own), Ok(this)) = (toml::Value::try_from(&own), toml::Value::try_from(cfg)) else { return };
    let keys = differing_keys(&own, &this);
    if !keys.is_empty() {
        tracing::warn!("--config departs from the resumed run's own config in {}", keys.join(", "));
    }
}

/// The dotted keys whose values differ between two TOML documents (either side missing counts).
fn differing_keys(a: &toml::Value, b: &toml::Value) -> Vec<String> {
    fn leaves(prefix: &str, v: &toml::Value, out: &mut std::collections::BTreeMap<String, toml::Value>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    leaves(&if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") }, v, out);
                }
            }
            other => {
                out.insert(prefix.to_string(), other.clone());
            }
        }
    }
    let (mut la, mut lb) = (Default::default(), Default::default());
    leaves("", a, &mut la);
    leaves("", b, &mut lb);
    let keys: std::collections::BTreeSet<&String> =
        la.keys().chain(lb.keys()).filter(|k| la.get(*k) != lb.get(*k)).collect();
    keys.into_iter().cloned().collect()
}

/// `--resume` names a run folder or one of its checkpoints (`RUN/checkpoints/step-…`).
fn run_folder_of(resume: &std::path::Path) -> PathBuf {
    match resume.parent() {
        Some(p) if p.file_name().is_some_and(|n| n == train::checkpoint::FOLDER) => {
            p.parent().map_or_else(|| PathBuf::from("."), |r| r.to_path_buf())
        }
        _ => resume.to_path_buf(),
    }
}

pub fn train(a: TrainArgs) -> Result<()> {
    if a.distributed {
        return distributed(a);
    }
    let plan = plan(&a)?;
    warn_bf16(&plan);
    install_signal_handlers(&plan.signal)?;
    start_line(&plan, None)?;
    let s = train::train(&plan)?;
    report(&plan, &s);
    Ok(())
}

/// `--distributed` on a build without MPI.
#[cfg(not(feature = "mpi"))]
fn distributed(_: TrainArgs) -> Result<()> {
    anyhow::bail!(
        "this dqgat was built without MPI (cargo feature `mpi`): run `.ci/setup` (it installs OpenMPI) and build \
         with the default features"
    )
}

/// Rank 0 learns and reports; every other rank acts and prints one line of what it sent.
#[cfg(feature = "mpi")]
fn distributed(a: TrainArgs) -> Result<()> {
    use dqgat::train::distributed::{act, lead, transport::Mpi};
    let mpi = Mpi::init().map_err(anyhow::Error::msg)?;
    if mpi.rank() != 0 {
        let catalog = super::scenarios::catalog(a.catalog.clone()).map_err(|e| format!("{e:#}"));
        let result = act::act(&mpi, catalog.as_ref().map(|c| c.dir.as_path()).map_err(Clone::clone));
        drop(mpi);
        return match result? {
            Some(s) => {
                say(format!(
                    "rank {}: actors {}..{}, sent {} transitions, {} episodes, {} env steps, {} bytes",
                    s.rank, s.actors.start, s.actors.end, s.transitions, s.episodes, s.env_steps, s.bytes
                ));
                Ok(())
            }
            // Rank 0 printed why it could not start.
            None => std::process::exit(2),
        };
    }
    let (plan, partition) = match plan(&a).and_then(|p| {
        let partition = dqgat::train::distributed::Partition::new(p.cfg.run.actors, mpi.size())
            .map_err(dqgat::train::config::ConfigError)?;
        Ok((p, partition))
    }) {
        Ok(p) => p,
        Err(e) => {
            lead::refuse(&mpi);
            return Err(e);
        }
    };
    warn_bf16(&plan);
    install_signal_handlers(&plan.signal)?;
    if let Err(e) = start_line(&plan, Some(mpi.size())) {
        lead::refuse(&mpi);
        return Err(e);
    }
    let s = lead::lead(&plan, partition, &mpi)?;
    for (i, r) in s.ranks.iter().enumerate() {
        say(format!(
            "rank 0: from rank {}: {} transitions, {} episodes, {} env steps, {} bytes ({:.0} bytes per transition)",
            i + 1,
            r.transitions,
            r.episodes,
            r.env_steps,
            r.bytes,
            r.bytes as f64 / (r.transitions + r.demo_transitions).max(1) as f64
        ));
    }
    let transitions: u64 = s.ranks.iter().map(|r| r.transitions + r.demo_transitions).sum();
    say(format!(
        "rank 0: {:.1} s handling updates ({:.0} µs per transition)",
        s.busy_s,
        1e6 * s.busy_s / transitions.max(1) as f64
    ));
    report(&plan, &s.train);
    Ok(())
}

/// One line to stderr in one write: mpirun interleaves the ranks' output at write boundaries.
#[cfg(feature = "mpi")]
fn say(line: String) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{line}\n").as_bytes());
}

fn warn_bf16(plan: &TrainPlan) {
    if plan.cfg.learner.bf16 && !dqgat::agent::precision::Precision::bf16_is_native() {
        // Measured on a Xeon without them: 1.43 s against 0.82 s per CPU-net step (docs/BENCHMARKS.md).
        tracing::warn!(
            "learner.bf16 = true: this CPU has no AVX-512-BF16/AMX, so the bf16 learner runs about 1.7x slower than \
             fp32 here; set `learner.bf16 = false` in the config"
        );
    }
}

/// What runs where: the network, the actors (and ranks), the scenarios, SUMO, the output.
fn start_line(plan: &TrainPlan, ranks: Option<usize>) -> Result<()> {
    let cfg = &plan.cfg;
    // An H-REIL run's network picks options, not speeds: say which.
    let options: Vec<String> = plan.options.iter().map(|d| d.display().to_string()).collect();
    let choosing = match options.is_empty() {
        true => String::new(),
        false => format!(" choosing between {}", options.join(" and ")),
    };
    let device = dqgat::agent::device::describe(cfg.learner.device.resolve()?);
    eprintln!(
        "dqgat train: {} {} net{choosing}, {}{} on {}, learner on {device}, {} -> {}{}",
        cfg.network.variant.name(),
        if cfg.network.size == train::config::NetSize::Cpu { "cpu-sized" } else { "paper-sized" },
        super::count(cfg.run.actors, "actor"),
        ranks.map_or(String::new(), |n| format!(" on MPI ranks 1..{} (rank 0 learns)", n - 1)),
        scenario_list(&plan.scenarios),
        dqgat::traci::describe_sumo()?,
        plan.out.display(),
        match (&plan.resume, &plan.init) {
            (Some(r), _) => format!(" (resuming {})", r.display()),
            (None, Some(m)) => format!(" (starting from the weights of {})", m.display()),
            (None, None) => String::new(),
        },
    );
    Ok(())
}

/// The scenarios by name, or for a large pool their count per generated family (hand-written
/// scenarios count as `hand-written`).
fn scenario_list(scenarios: &[dqgat::scenario::Scenario]) -> String {
    const NAMED_UP_TO: usize = 12;
    if scenarios.len() <= NAMED_UP_TO {
        return scenarios.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ");
    }
    let mut families: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for s in scenarios {
        let family = s.generated.as_ref().map_or("hand-written", |g| g.family.name());
        *families.entry(family).or_default() += 1;
    }
    let counts: Vec<String> = families.iter().map(|(f, n)| format!("{n} {f}")).collect();
    format!("{} scenarios ({})", scenarios.len(), counts.join(", "))
}

/// Which side held the run back: the learner's shares of wall time, and the actors' seconds at
/// the update-ratio gate per second (near the number of actors: the learner is the bottleneck).
fn time_shares(s: &train::TrainSummary) -> String {
    let wall = s.wall_s.max(1e-9);
    let t = &s.learner;
    let share = |x: f64| 100.0 * x / wall;
    let gate: f64 = s.actors.iter().map(|a| a.gate_s).sum();
    let mut line = format!(
        "learner: {:.0} % learning ({:.0} % sampling), {:.0} % storing, {:.0} % idle, {:.0} % checkpoints",
        share(t.learn_s),
        share(t.sample_s),
        share(t.push_s),
        share(t.idle_s),
        share(t.checkpoint_s),
    );
    if !s.actors.is_empty() {
        line += &format!("; {} actors waited at the update-ratio gate {:.2} s per s", s.actors.len(), gate / wall);
    }
    line
}

/// The end of a run: counters, rates, curves, the checkpoint.
fn report(plan: &TrainPlan, s: &train::TrainSummary) {
    println!(
        "stopped ({:?}) at {} env steps, {} gradient steps, {} episodes; this run: {:.0} s, {:.0} env steps/s, {:.2} gradient steps/s",
        s.stop,
        s.env_steps,
        s.grad_steps,
        s.episodes,
        s.wall_s,
        s.env_steps_this_run as f64 / s.wall_s.max(1e-9),
        s.grad_steps_this_run as f64 / s.wall_s.max(1e-9)
    );
    println!("{}", time_shares(s));
    let per: Vec<String> = s
        .per_scenario
        .iter()
        .map(|r| format!("{} {:.0} % of {}", r.scenario, 100.0 * r.success_rate, r.episodes))
        .collect();
    println!(
        "last 100 episodes: success {:.1} %, mean reward {:.1}; per scenario: {}",
        100.0 * s.success_rate100,
        s.reward_mean100,
        per.join(", ")
    );
    if s.sumo_restarts > 0 {
        println!("SUMO restarts: {}", s.sumo_restarts);
    }
    match dqgat::telemetry::curves::plot_dir(&plan.out) {
        Ok(paths) => println!(
            "learning curves: {}",
            paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        ),
        Err(e) => eprintln!("warning: no learning curves: {e}"),
    }
    if let Some(c) = &s.checkpoint {
        println!("checkpoint: {} (evaluate: dqgat eval --policy dqgat --model {})", c.display(), c.display());
    }
}

/// First Ctrl-C / SIGTERM: set the flag (the learner checkpoints and stops). Second: exit now.
fn install_signal_handlers(flag: &Arc<std::sync::atomic::AtomicBool>) -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, flag.clone())
            .context("cannot install a signal handler")?;
        signal_hook::flag::register(sig, flag.clone()).context("cannot install a signal handler")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::differing_keys;

    #[test]
    fn differing_keys_names_changed_added_and_removed_leaves_once() {
        let a = "[run]\nactors = 6\nwall_s = 1.0\n[demos]\npretrain_steps = 0\n";
        let b = "[run]\nactors = 6\nwall_s = 2.0\n[demos]\npretrain_steps = 2000\nmargin = 0.8\n";
        let (a, b): (toml::Value, toml::Value) = (a.parse().unwrap(), b.parse().unwrap());
        assert_eq!(differing_keys(&a, &b), ["demos.margin", "demos.pretrain_steps", "run.wall_s"]);
        assert!(differing_keys(&a, &a).is_empty());
    }
}
