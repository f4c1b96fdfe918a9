//! `dqgat train`: config + flags → a validated [`TrainPlan`] → training with a live progress bar.
//! Ctrl-C or SIGTERM checkpoints and stops; a second one exits at once.

use anyhow::{Context, Result};
use dqgat::sim::Backend;
use dqgat::train::{self, TrainConfig, TrainPlan};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args)]
pub struct TrainArgs {
    /// Training config (configs/paper.toml, configs/cpu.toml, configs/smoke.toml).
    #[arg(long, default_value = "configs/cpu.toml")]
    pub config: PathBuf,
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
}

pub fn plan(a: &TrainArgs) -> Result<TrainPlan> {
    let mut cfg = TrainConfig::load_with(&a.config, &a.set)?;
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
    let out = match (&a.out, &a.resume) {
        (Some(out), _) => out.clone(),
        (None, Some(resume)) => run_folder_of(resume),
        (None, None) => {
            let stem = a.config.file_stem().map_or("run".into(), |s| s.to_string_lossy().into_owned());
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
    let plan = plan(&a)?;
    if plan.cfg.learner.bf16 && !dqgat::agent::policy::Precision::bf16_is_native() {
        // Measured on a Xeon without them: 1.43 s against 0.82 s per CPU-net step (docs/BENCHMARKS.md).
        tracing::warn!(
            "learner.bf16 = true: this CPU has no AVX-512-BF16/AMX, so the bf16 learner runs about 1.7x slower than \
             fp32 here; set `learner.bf16 = false` in the config"
        );
    }
    install_signal_handlers(&plan.signal)?;
    let cfg = &plan.cfg;
    // An H-REIL run's network picks options, not speeds: say which.
    let options: Vec<String> = plan.options.iter().map(|d| d.display().to_string()).collect();
    let choosing = match options.is_empty() {
        true => String::new(),
        false => format!(" choosing between {}", options.join(" and ")),
    };
    eprintln!(
        "dqgat train: {} {} net{choosing}, {} actors on {}, {} -> {}{}",
        cfg.network.variant.name(),
        if cfg.network.size == train::config::NetSize::Cpu { "cpu-sized" } else { "paper-sized" },
        cfg.run.actors,
        plan.scenarios.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
        dqgat::traci::describe_sumo()?,
        plan.out.display(),
        match (&plan.resume, &plan.init) {
            (Some(r), _) => format!(" (resuming {})", r.display()),
            (None, Some(m)) => format!(" (starting from the weights of {})", m.display()),
            (None, None) => String::new(),
        },
    );
    let s = train::train(&plan)?;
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
    match train::curves::plot_dir(&plan.out) {
        Ok(paths) => println!(
            "learning curves: {}",
            paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        ),
        Err(e) => eprintln!("warning: no learning curves: {e}"),
    }
    if let Some(c) = &s.checkpoint {
        println!("checkpoint: {} (evaluate: dqgat eval --policy dqgat --model {})", c.display(), c.display());
    }
    Ok(())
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
