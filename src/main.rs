//! The `dqgat` command line. Arguments are resolved into a validated plan before SUMO is started;
//! failures print one line naming the problem and the fix, and exit non-zero.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use dqgat::bench::traci::TraciBench;
use dqgat::demo::Demo;
use dqgat::scenario::Density;
use dqgat::sim::Backend;
use std::path::PathBuf;

mod cli;

#[derive(Parser)]
#[command(name = "dqgat", version, about = "Train and evaluate DQ-GAT driving agents in SUMO")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Drive one vehicle across the bundled junction in seeded traffic and report what was measured.
    Demo {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Ego target speed, km/h.
        #[arg(long, default_value_t = 36.0)]
        target_kmh: f64,
        /// Give up after this many 0.1 s steps.
        #[arg(long, default_value_t = 3000)]
        max_steps: usize,
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<std::path::PathBuf>,
        #[command(flatten)]
        backend: BackendArg,
    },
    /// List the scenario catalog: name, set, description, ego route length, densities.
    Scenarios {
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Run a scenario's background traffic with no ego and measure flows, speeds, types, jams, collisions.
    Traffic {
        #[command(flatten)]
        episode: EpisodeArgs,
        /// Run this many seeds (seed, seed+1, …) and also print the mean.
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Measured simulated seconds after the warm-up.
        #[arg(long, default_value_t = 600.0)]
        duration: f64,
        /// Warm-up before measuring, s (default: the scenario's).
        #[arg(long)]
        warmup: Option<f64>,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        /// Print JSON instead of tables.
        #[arg(long)]
        json: bool,
        /// Only write the route file and a SUMO configuration for `sumo-gui -c …` into this folder.
        #[arg(long)]
        export: Option<PathBuf>,
    },
    /// Run a scenario with SUMO driving the ego; write each step's BEV (PNG) and vehicle graph (JSON)
    /// and a contact sheet.
    Render {
        #[command(flatten)]
        episode: EpisodeArgs,
        /// 0.1 s steps to render (fewer if the episode ends first).
        #[arg(long, default_value_t = 100)]
        steps: usize,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        /// Who drives: sumo (default), fsm-ttc, constant:V, random or dqgat.
        #[arg(long, default_value = "sumo")]
        policy: String,
        /// Checkpoint folder for --policy dqgat.
        #[arg(long)]
        model: Option<PathBuf>,
        #[command(flatten)]
        backend: BackendArg,
    },
    /// Evaluate a policy headless: S.R. and C.T. per scenario and density (the paper's Table I).
    Eval(cli::eval::EvalArgs),
    /// Train a DQ-GAT agent: parallel actors with their own SUMO, batched inference, a D3QN learner
    /// with prioritized replay; logs (CSV, TensorBoard), checkpoints, --resume.
    Train(cli::train::TrainArgs),
    /// Draw the learning curves of a training run (mean reward and success rate vs env steps) to SVG and PNG.
    Plot {
        /// A training output folder (holding scalars.csv).
        dir: PathBuf,
    },
    /// Build, check or draw the scenario nets.
    Nets {
        #[command(subcommand)]
        what: NetsCommand,
    },
    /// Measure performance.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// An env worker process: serves one env to its parent over stdin/stdout (dqgat starts these
    /// itself for the libsumo backend).
    #[command(name = "env-worker", hide = true)]
    EnvWorker,
}

/// Which SUMO an env drives.
#[derive(clap::Args)]
struct BackendArg {
    /// Which SUMO the envs drive: traci (a `sumo` child per env) or libsumo (SUMO inside a
    /// worker process per env).
    #[arg(long, value_enum, default_value_t = Backend::Traci)]
    backend: Backend,
}

/// Which scenario, traffic density and seed.
#[derive(clap::Args)]
struct EpisodeArgs {
    #[arg(long)]
    scenario: String,
    #[arg(long = "traffic", value_enum, default_value_t = Density::Regular)]
    density: Density,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Subcommand)]
enum NetsCommand {
    /// Regenerate every net from its netconvert sources (`*/*.netccfg`).
    Build {
        /// Only check: fail if a committed net differs from what netconvert builds.
        #[arg(long)]
        check: bool,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
    },
    /// Draw every scenario's net (lanes, ego route, start, goal) as PNG.
    Draw {
        #[arg(long, default_value = "docs/scenarios")]
        out: PathBuf,
        /// Draw the square of this half-size around the scenario's junction, m (0: the whole net).
        #[arg(long, default_value_t = 80.0)]
        window: f64,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Frames/s of the BEV rasterizer and the vehicle graph on one core, with a crowd in view.
    Bev {
        #[arg(long, default_value = "int-left")]
        scenario: String,
        #[arg(long, default_value_t = 20_000)]
        frames: usize,
        #[arg(long, default_value_t = 40)]
        vehicles: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
    },
    /// Steps/s of step + context subscription + setSpeed: dqgat vs SUMO's Python client vs SUMO alone.
    /// Env steps/s of FSM-TTC episodes, observations included, with the time per part.
    Env {
        /// Episodes per scenario.
        #[arg(long, default_value_t = 5)]
        episodes: usize,
        #[arg(long = "traffic", value_enum, default_value_t = Density::Dense)]
        density: Density,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        #[command(flatten)]
        backend: BackendArg,
    },
    Traci {
        #[arg(long, default_value_t = 3000)]
        steps: usize,
        /// Simulated seconds of warm-up before measuring.
        #[arg(long, default_value_t = 120.0)]
        warmup: f64,
        /// Context subscription radius, m.
        #[arg(long, default_value_t = 50.0)]
        radius: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    // --- agent benchmarks (issue 6) ---
    /// Forward passes/s of the paper-sized and CPU-sized DQ-GAT at batch 1, 8, 32 (fp32/bf16, NCHW/channels-last).
    Infer {
        /// Seconds measured per cell.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
        #[arg(long, default_value_t = 2)]
        threads: i32,
        /// Networks to measure: paper, cpu.
        #[arg(long, value_delimiter = ',', default_value = "paper,cpu")]
        nets: Vec<String>,
        /// Batch sizes.
        #[arg(long, value_delimiter = ',', default_value = "1,8,32")]
        batches: Vec<i64>,
    },
    /// Env steps/s and gradient steps/s of `dqgat train` with a config, and where the time goes.
    Train {
        #[arg(long, default_value = "configs/cpu.toml")]
        config: PathBuf,
        /// Seconds per phase (collection only, then end to end).
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        /// Override the config's env.backend.
        #[arg(long, value_enum)]
        backend: Option<Backend>,
    },
    /// Gradient steps/s of the D3QN learner at batch 128, and the replay memory's bytes/transition and sample time.
    Learner {
        /// Timed gradient steps of the paper-sized net (each takes tens of seconds on 2 cores).
        #[arg(long, default_value_t = 2)]
        paper_steps: usize,
        #[arg(long, default_value_t = 20)]
        cpu_steps: usize,
        /// Transitions stored for the replay-memory figures.
        #[arg(long, default_value_t = 20_000)]
        replay_transitions: usize,
        #[arg(long, default_value_t = 2)]
        threads: i32,
    },
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread().enable_all().build().context("cannot start the async runtime")
}

fn demo(seed: u64, target_kmh: f64, max_steps: usize, json: Option<PathBuf>, backend: Backend) -> Result<()> {
    backend.check().map_err(anyhow::Error::msg)?;
    if !(target_kmh > 0.0 && target_kmh <= 200.0) {
        bail!("--target-kmh must be in (0, 200], got {target_kmh}");
    }
    if max_steps == 0 {
        bail!("--max-steps must be at least 1");
    }
    let plan = Demo { seed, target_speed: target_kmh / 3.6, max_steps, backend, ..Demo::default() };
    let r = runtime()?.block_on(plan.run())?;
    println!("dqgat demo on the bundled junction ({}, seed {})", r.sumo_version, r.seed);
    println!("  ego: minor road south -> north across a two-lane-each-way major road, target {target_kmh} km/h");
    println!("  outcome            {}", if r.arrived { "arrived" } else { "did not arrive (step limit)" });
    println!("  collisions         {}", r.collisions);
    println!("  time on road       {:.1} s (waited {:.1} s at < 0.1 m/s)", r.ego_time_s, r.ego_waited_s);
    println!("  distance           {:.1} m, mean speed {:.1} km/h", r.ego_distance_m, r.ego_mean_speed_kmh);
    println!("  vehicles in 50 m   mean {:.1}, max {}", r.mean_in_view, r.max_in_view);
    println!("  nearest vehicle    {:.1} m (front bumpers)", r.nearest_vehicle_m);
    println!("  simulation         {} steps in {:.2} s wall = {:.0} steps/s", r.steps, r.wall_s, r.steps_per_s);
    if let Some(path) = json {
        cli::write_atomically(&path, &serde_json::to_string_pretty(&r)?)?;
        println!("  report             {}", path.display());
    }
    Ok(())
}

fn bench_bev(catalog: Option<PathBuf>, scenario: &str, frames: usize, vehicles: usize, seed: u64) -> Result<()> {
    if frames == 0 {
        bail!("--frames must be at least 1");
    }
    let cat = cli::scenarios::catalog(catalog)?;
    let plan = dqgat::bench::bev::BevBench { frames, vehicles, seed };
    print!("{}", plan.run(cat.get(scenario)?).markdown());
    Ok(())
}

fn bench_env(catalog: Option<PathBuf>, episodes: usize, density: Density, seed: u64, backend: Backend) -> Result<()> {
    backend.check().map_err(anyhow::Error::msg)?;
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let cat = cli::scenarios::catalog(catalog)?;
    let plan = dqgat::bench::env::EnvBench { episodes, density, seed_base: seed, backend };
    let report = runtime()?.block_on(plan.run(&cat.scenarios))?;
    print!("{}", report.markdown());
    Ok(())
}

fn bench_traci(steps: usize, warmup: f64, radius: f64, seed: u64) -> Result<()> {
    if steps == 0 || !(warmup >= 0.0) || !(radius > 0.0) {
        bail!("--steps must be ≥ 1, --warmup ≥ 0 and --radius > 0");
    }
    let plan = TraciBench { steps, warmup_s: warmup, radius, seed };
    let report = runtime()?.block_on(plan.run())?;
    print!("{}", report.markdown());
    Ok(())
}

// --- agent benchmarks (issue 6) ---
fn bench_infer(seconds: f64, threads: i32, nets: Vec<String>, batches: Vec<i64>) -> Result<()> {
    if seconds.is_nan() || seconds <= 0.0 || threads < 1 || batches.iter().any(|&b| b < 1) {
        bail!("--seconds must be > 0, --threads ≥ 1 and every --batches entry ≥ 1");
    }
    if let Some(bad) = nets.iter().find(|n| !["paper", "cpu"].contains(&n.as_str())) {
        bail!("unknown --nets entry `{bad}`: choose from paper, cpu");
    }
    let plan = dqgat::bench::infer::InferBench { seconds, threads, nets, batches, ..Default::default() };
    print!("{}", plan.run()?.markdown());
    Ok(())
}

fn bench_train(config: PathBuf, seconds: f64, catalog: Option<PathBuf>, backend: Option<Backend>) -> Result<()> {
    if !(seconds > 0.0) {
        bail!("--seconds must be positive");
    }
    let mut cfg = dqgat::train::TrainConfig::load(&config)?;
    if let Some(b) = backend {
        cfg.env.backend = b;
    }
    cfg.env.backend.check().map_err(anyhow::Error::msg)?;
    let bench = dqgat::bench::train::TrainBench {
        config: cfg,
        config_name: config.display().to_string(),
        catalog: cli::scenarios::catalog(catalog)?.dir,
        seconds,
    };
    print!("{}", bench.run()?.markdown());
    Ok(())
}

fn bench_learner(paper_steps: usize, cpu_steps: usize, replay_transitions: usize, threads: i32) -> Result<()> {
    if cpu_steps == 0 || threads < 1 || replay_transitions < 128 {
        bail!("--cpu-steps must be ≥ 1, --threads ≥ 1 and --replay-transitions ≥ 128");
    }
    let plan = dqgat::bench::learner::LearnerBench {
        paper_steps,
        cpu_steps,
        replay_transitions,
        threads,
        ..Default::default()
    };
    print!("{}", plan.run()?.markdown());
    Ok(())
}

/// 2 for bad input (an unknown scenario, a missing or malformed file), 1 for everything else.
fn exit_code(e: &anyhow::Error) -> i32 {
    let input = e.chain().any(|c| {
        c.downcast_ref::<dqgat::scenario::ScenarioError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::eval::EvalError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::train::TrainError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::train::config::ConfigError>().is_some()
    });
    if input {
        2
    } else {
        1
    }
}

/// The error and its causes joined on one line, as `{:#}` does, but each only once: many errors
/// quote their source in their own message (`cannot read DIR: <os error>`) and also expose it as
/// their cause, which `{:#}` would print a second time.
fn one_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    // clap's own --version would print dqgat's version only; users also need to know which SUMO runs.
    if matches!(std::env::args().nth(1).as_deref(), Some("--version" | "-V")) {
        println!("{}", cli::version_text());
        return;
    }
    let result = match Cli::parse().command {
        Command::Demo { seed, target_kmh, max_steps, json, backend } => {
            demo(seed, target_kmh, max_steps, json, backend.backend)
        }
        Command::Render {
            episode: EpisodeArgs { scenario, density, seed },
            steps,
            out,
            catalog,
            policy,
            model,
            backend: BackendArg { backend },
        } => {
            let args = cli::render::RenderArgs { scenario, density, seed, steps, out, catalog, policy, model, backend };
            cli::render::render(args)
        }
        Command::Scenarios { catalog, json } => cli::scenarios::list(catalog, json),
        Command::Traffic {
            episode: EpisodeArgs { scenario, density, seed },
            seeds,
            duration,
            warmup,
            catalog,
            json,
            export,
        } => {
            let args = cli::scenarios::TrafficArgs { scenario, density, seed, seeds, duration, warmup, json, export };
            cli::scenarios::traffic(catalog, args)
        }
        Command::Eval(args) => cli::eval::eval(args),
        Command::Train(args) => cli::train::train(args),
        Command::Plot { dir } => cli::plot::plot(dir),
        Command::Nets { what: NetsCommand::Build { check, catalog } } => cli::scenarios::nets_build(catalog, check),
        Command::Nets { what: NetsCommand::Draw { out, window, catalog } } => {
            cli::scenarios::nets_draw(catalog, &out, window)
        }
        Command::Bench { what: BenchCommand::Bev { scenario, frames, vehicles, seed, catalog } } => {
            bench_bev(catalog, &scenario, frames, vehicles, seed)
        }
        Command::Bench { what: BenchCommand::Env { episodes, density, seed, catalog, backend } } => {
            bench_env(catalog, episodes, density, seed, backend.backend)
        }
        Command::Bench { what: BenchCommand::Traci { steps, warmup, radius, seed } } => {
            bench_traci(steps, warmup, radius, seed)
        }
        Command::Bench { what: BenchCommand::Infer { seconds, threads, nets, batches } } => {
            bench_infer(seconds, threads, nets, batches)
        }
        Command::Bench { what: BenchCommand::Train { config, seconds, catalog, backend } } => {
            bench_train(config, seconds, catalog, backend)
        }
        Command::Bench { what: BenchCommand::Learner { paper_steps, cpu_steps, replay_transitions, threads } } => {
            bench_learner(paper_steps, cpu_steps, replay_transitions, threads)
        }
        Command::EnvWorker => dqgat::env::worker::serve().map_err(Into::into),
    };
    if let Err(e) = result {
        eprintln!("error: {}", one_line(&e));
        std::process::exit(exit_code(&e));
    }
}
