//! The `dqgat` command line. Arguments are resolved into a validated plan before SUMO is started;
//! failures print one line naming the problem and the fix, and exit non-zero.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use dqgat::bench::traci::TraciBench;
use dqgat::demo::Demo;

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
    },
    /// Measure performance.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Steps/s of step + context subscription + setSpeed: dqgat vs SUMO's Python client vs SUMO alone.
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
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread().enable_all().build().context("cannot start the async runtime")
}

fn demo(seed: u64, target_kmh: f64, max_steps: usize, json: Option<std::path::PathBuf>) -> Result<()> {
    if !(target_kmh > 0.0 && target_kmh <= 200.0) {
        bail!("--target-kmh must be in (0, 200], got {target_kmh}");
    }
    if max_steps == 0 {
        bail!("--max-steps must be at least 1");
    }
    let plan = Demo { seed, target_speed: target_kmh / 3.6, max_steps, ..Demo::default() };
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
        write_atomically(&path, &serde_json::to_string_pretty(&r)?)?;
        println!("  report             {}", path.display());
    }
    Ok(())
}

/// Temp file + rename, so a crash never leaves a half-written report.
fn write_atomically(path: &std::path::Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot move {} into place", path.display()))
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

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    let result = match Cli::parse().command {
        Command::Demo { seed, target_kmh, max_steps, json } => demo(seed, target_kmh, max_steps, json),
        Command::Bench { what: BenchCommand::Traci { steps, warmup, radius, seed } } => {
            bench_traci(steps, warmup, radius, seed)
        }
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
