//! The `dqgat` command line. Arguments are resolved into a validated plan before SUMO is started;
//! failures print one line naming the problem and the fix, and exit non-zero.

use clap::{Parser, Subcommand};
use dqgat::scenario::Density;
use dqgat::sim::Backend;
use std::path::PathBuf;

mod cli;

/// Rust's allocations go to mimalloc, away from glibc's heap, where libtorch allocates and frees a
/// gradient step's tensors. Mixed in one heap, the replay's small long-lived blocks (compressed
/// observations, replaced one by one once it is full) settle in the holes the freed tensors leave,
/// and the heap's free but unusable part grew with the run: 4 MB a minute with the replay full, the
/// bytes in use flat (docs/BENCHMARKS.md, "Resident memory").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
    /// Drive one episode with a trained model and show why it chose what it chose (Fig. 10): the
    /// ego's attention to each neighbour in both GAT layers drawn on the BEV, the saliency of the
    /// BEV as a heat overlay; a PNG per decision, a contact sheet, explanation.json.
    Explain {
        #[command(flatten)]
        episode: EpisodeArgs,
        /// Checkpoint or model folder (default: the shipped model, models/dqgat-cpu).
        #[arg(long)]
        model: Option<PathBuf>,
        /// 0.1 s steps to drive at most (the model decides every `mdp.decision_steps` of them).
        #[arg(long, default_value_t = 600)]
        steps: usize,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        #[command(flatten)]
        backend: BackendArg,
    },
    /// Evaluate a policy headless: S.R. and C.T. per scenario and density (the paper's Table I).
    Eval(cli::eval::EvalArgs),
    /// Train a DQ-GAT agent: parallel actors with their own SUMO, batched inference, a D3QN learner
    /// with prioritized replay; logs (CSV, TensorBoard), checkpoints, --resume.
    Train(cli::train::TrainArgs),
    /// Behaviour cloning (the paper's IL-Conser / IL-Aggr): a scripted demonstrator drives training
    /// scenarios, the DQ-GAT network learns its choices; writes a model folder `dqgat eval` drives.
    Imitate(cli::imitate::ImitateArgs),
    /// Average the weights of several checkpoints of one network (late checkpoints of one run)
    /// into an inference-only model folder that `dqgat eval` drives and `train --init` starts from.
    Average(cli::average::AverageArgs),
    /// Draw the learning curves of a training run (mean reward and success rate vs env steps) to SVG
    /// and PNG; or, with --out, several runs on one figure (reward mean ± std, success rate).
    Plot(cli::plot::PlotArgs),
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
    /// Draw every scenario's net (lanes, ego route, start, goal) as PNG, one per scenario or, with
    /// --sheet, all of them on one contact sheet.
    Draw {
        /// The folder for the pictures (`<scenario>.png` each, or `sheet.png`).
        #[arg(long, default_value = "docs/scenarios")]
        out: PathBuf,
        /// Draw the square of this half-size around the scenario's junction, m (0: the whole net).
        #[arg(long, default_value_t = 80.0)]
        window: f64,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        /// Write one contact sheet, OUT/sheet.png, instead of a PNG per scenario: every scenario as a
        /// thumbnail labelled with its name, set and description, in catalog order. The sheet is
        /// at most 8000 px on a side: tiles shrink to fit (down to 64 px), and scenarios that still
        /// do not fit are left out, with a warning.
        #[arg(long)]
        sheet: bool,
        /// Tiles per row on the sheet (default: ceil(sqrt(scenarios)), at most 8); never more than
        /// there are scenarios, nor than fit in 8000 px at 64 px tiles (117).
        #[arg(long, requires = "sheet")]
        columns: Option<usize>,
        /// Tile width on the sheet, px (at least 64); its picture is square, its label below.
        #[arg(long, requires = "sheet", default_value_t = dqgat::scenario::sheet::DEFAULT_TILE_PX)]
        tile: u32,
    },
    /// Generate seeded junctions and their traffic as a scenario catalog, every draw checked live.
    Generate {
        /// t, y (skewed T), cross, multi (5-6 arms), merge, roundabout, or mixed (the config's [mix]).
        #[arg(long, value_enum)]
        family: dqgat::scenario::generate::Family,
        /// First generation seed: below 1,000,000,000 training junctions, 1,000,000,000..2,000,000,000 test junctions.
        #[arg(long)]
        seed: u64,
        /// Scenarios to write (seeds seed..seed+count).
        #[arg(long, default_value_t = 1)]
        count: u64,
        /// The catalog folder to write into.
        #[arg(long)]
        out: PathBuf,
        /// Generator config (default: the built-in one, as configs/generator.toml writes it out).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Scenarios generated at once (0: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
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
        /// Visit the scenarios in turn, so every reset loads another net (as training on a pool of
        /// generated junctions does), instead of each scenario's episodes back to back.
        #[arg(long)]
        interleave: bool,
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
        /// A training config; give several to compare them side by side (samples learned/s).
        #[arg(long = "config", default_value = "configs/cpu.toml")]
        configs: Vec<PathBuf>,
        /// Seconds per phase (collection only, then end to end).
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        #[arg(long, help = cli::CATALOG_HELP)]
        catalog: Option<PathBuf>,
        /// Override the config's env.backend.
        #[arg(long, value_enum)]
        backend: Option<Backend>,
    },
    /// Gradient steps/s of the D3QN learner (batch 128 unless --batch), and the replay memory's bytes/transition and sample time.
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
        /// Transitions per gradient step (configs/cpu.toml trains at 64).
        #[arg(long, default_value_t = 128)]
        batch: usize,
        /// Where the learner runs: cpu, cuda, cuda:N or auto (learner.device of a training config).
        #[arg(long, default_value = "cpu", value_parser = parse_device)]
        device: dqgat::agent::device::LearnerDevice,
        /// Instead: the learner each training config builds (its net, batch, bf16, threads,
        /// device), --cpu-steps steps each, side by side in samples learned/s; repeatable.
        #[arg(long = "config")]
        configs: Vec<PathBuf>,
    },
}

fn parse_device(s: &str) -> Result<dqgat::agent::device::LearnerDevice, String> {
    dqgat::agent::device::LearnerDevice::try_from(s.to_string())
}

/// 2 for bad input (an unknown scenario, a missing or malformed file), 1 for everything else.
fn exit_code(e: &anyhow::Error) -> i32 {
    let input = e.chain().any(|c| {
        c.downcast_ref::<dqgat::scenario::ScenarioError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::policy::PolicyError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::eval::EvalError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::train::TrainError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::train::imitate::ImitationError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<dqgat::train::config::ConfigError>().is_some()
            || c.downcast_ref::<dqgat::agent::AgentError>().is_some_and(|s| s.is_input_error())
            || c.downcast_ref::<cli::UsageError>().is_some()
            || c.downcast_ref::<dqgat::scenario::generate::GenerateError>().is_some_and(|s| s.is_input_error())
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

/// `dqgat scenarios | head` closes the pipe early; `println!` then panics. The reader has what it
/// wanted, so exit quietly, as `ls | head` does. (SIGPIPE stays ignored: a worker or SUMO that
/// died must reach us as a write error, not kill dqgat without a word.)
fn exit_quietly_on_a_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info)
    }));
}

fn main() {
    exit_quietly_on_a_closed_stdout();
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
            cli::demo::demo(seed, target_kmh, max_steps, json, backend.backend)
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
        Command::Explain {
            episode: EpisodeArgs { scenario, density, seed },
            model,
            steps,
            out,
            catalog,
            backend: BackendArg { backend },
        } => {
            let args = cli::explain::ExplainArgs { model, scenario, density, seed, steps, out, catalog, backend };
            cli::explain::explain_episode(args)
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
        Command::Imitate(args) => cli::imitate::imitate(args),
        Command::Plot(a) => cli::plot::plot(a),
        Command::Average(a) => cli::average::average(a),
        Command::Nets { what: NetsCommand::Build { check, catalog } } => cli::scenarios::nets_build(catalog, check),
        Command::Nets { what: NetsCommand::Draw { out, window, catalog, sheet, columns, tile } } => {
            let sheet = sheet.then_some(cli::scenarios::SheetArgs { columns, tile_px: tile });
            cli::scenarios::nets_draw(catalog, &out, window, sheet)
        }
        Command::Nets { what: NetsCommand::Generate { family, seed, count, out, config, jobs, quiet } } => {
            cli::generate::generate(cli::generate::GenerateArgs { family, seed, count, out, config, jobs, quiet })
        }
        Command::Bench { what: BenchCommand::Bev { scenario, frames, vehicles, seed, catalog } } => {
            cli::bench::bev(catalog, &scenario, frames, vehicles, seed)
        }
        Command::Bench { what: BenchCommand::Env { episodes, density, seed, catalog, backend, interleave } } => {
            cli::bench::env(catalog, episodes, density, seed, backend.backend, interleave)
        }
        Command::Bench { what: BenchCommand::Traci { steps, warmup, radius, seed } } => {
            cli::bench::traci(steps, warmup, radius, seed)
        }
        Command::Bench { what: BenchCommand::Infer { seconds, threads, nets, batches } } => {
            cli::bench::infer(seconds, threads, nets, batches)
        }
        Command::Bench { what: BenchCommand::Train { configs, seconds, catalog, backend } } => {
            cli::bench::train(configs, seconds, catalog, backend)
        }
        Command::Bench { what: BenchCommand::Learner { cpu_steps, configs, .. } } if !configs.is_empty() => {
            cli::bench::learner_recipes(configs, cpu_steps)
        }
        Command::Bench {
            what: BenchCommand::Learner { paper_steps, cpu_steps, replay_transitions, threads, batch, device, .. },
        } => cli::bench::learner(paper_steps, cpu_steps, replay_transitions, threads, batch, device),
        Command::EnvWorker => dqgat::env::worker::serve().map_err(Into::into),
    };
    if let Err(e) = result {
        eprintln!("error: {}", one_line(&e));
        std::process::exit(exit_code(&e));
    }
}
