//! `dqgat bench …`: checks each benchmark's numbers, runs it and prints its markdown report.

use anyhow::{bail, Result};
use dqgat::bench::traci::TraciBench;
use dqgat::scenario::Density;
use dqgat::sim::Backend;
use std::path::PathBuf;

/// `bench bev`: frames/s of the BEV rasterizer and the vehicle graph on one scenario.
pub fn bev(catalog: Option<PathBuf>, scenario: &str, frames: usize, vehicles: usize, seed: u64) -> Result<()> {
    if frames == 0 {
        bail!("--frames must be at least 1");
    }
    let cat = super::scenarios::catalog(catalog)?;
    let plan = dqgat::bench::bev::BevBench { frames, vehicles, seed };
    print!("{}", plan.run(cat.get(scenario)?).markdown());
    Ok(())
}

/// `bench env`: env steps/s of FSM-TTC episodes on every scenario.
pub fn env(
    catalog: Option<PathBuf>,
    episodes: usize,
    density: Density,
    seed: u64,
    backend: Backend,
    interleave: bool,
) -> Result<()> {
    backend.check().map_err(anyhow::Error::msg)?;
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let cat = super::scenarios::catalog(catalog)?;
    let plan = dqgat::bench::env::EnvBench { episodes, density, seed_base: seed, backend, interleave };
    let report = super::runtime()?.block_on(plan.run(&cat.scenarios))?;
    print!("{}", report.markdown());
    Ok(())
}

/// `bench traci`: steps/s of dqgat's TraCI client against SUMO's Python client and SUMO alone.
pub fn traci(steps: usize, warmup: f64, radius: f64, seed: u64) -> Result<()> {
    if steps == 0 || warmup.is_nan() || warmup < 0.0 || radius.is_nan() || radius <= 0.0 {
        bail!("--steps must be ≥ 1, --warmup ≥ 0 and --radius > 0");
    }
    let plan = TraciBench { steps, warmup_s: warmup, radius, seed };
    let report = super::runtime()?.block_on(plan.run())?;
    print!("{}", report.markdown());
    Ok(())
}

// --- agent benchmarks (issue 6) ---

/// `bench infer`: forward passes/s of the DQ-GAT networks per batch size, precision and layout.
pub fn infer(seconds: f64, threads: i32, nets: Vec<String>, batches: Vec<i64>) -> Result<()> {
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

/// `bench train`: env steps/s and gradient steps/s of `dqgat train` with each config, then the
/// configs side by side in samples learned/s when there are several.
pub fn train(configs: Vec<PathBuf>, seconds: f64, catalog: Option<PathBuf>, backend: Option<Backend>) -> Result<()> {
    if seconds.is_nan() || seconds <= 0.0 {
        bail!("--seconds must be positive");
    }
    let catalog = super::scenarios::catalog(catalog)?.dir;
    let mut benches = Vec::new();
    for config in &configs {
        let mut cfg = dqgat::train::TrainConfig::load(config)?;
        if let Some(b) = backend {
            cfg.env.backend = b;
        }
        cfg.env.backend.check().map_err(anyhow::Error::msg)?;
        let config_name = config.display().to_string();
        benches.push(dqgat::bench::train::TrainBench { config: cfg, config_name, catalog: catalog.clone(), seconds });
    }
    let mut reports = Vec::new();
    for bench in &benches {
        let report = bench.run()?;
        print!("{}", report.markdown());
        reports.push(report);
    }
    if reports.len() > 1 {
        print!("\n{}", dqgat::bench::train::side_by_side(&reports));
    }
    Ok(())
}

/// `bench learner --config …`: each config's own learner, side by side in samples learned/s.
pub fn learner_recipes(configs: Vec<PathBuf>, steps: usize) -> Result<()> {
    if steps == 0 {
        bail!("--cpu-steps must be ≥ 1");
    }
    let mut loaded = Vec::new();
    for config in &configs {
        loaded.push((config.display().to_string(), dqgat::train::TrainConfig::load(config)?));
    }
    let rows = dqgat::bench::recipes::measure(&loaded, steps)?;
    println!("learner of each config, {steps} timed gradient steps each (median), synthetic replay\n");
    print!("{}", dqgat::bench::recipes::markdown(&rows));
    Ok(())
}

/// `bench learner`: gradient steps/s of the D3QN learner and the replay memory's figures.
pub fn learner(
    paper_steps: usize,
    cpu_steps: usize,
    replay_transitions: usize,
    threads: i32,
    batch: usize,
    device: dqgat::agent::device::LearnerDevice,
) -> Result<()> {
    if cpu_steps == 0 || threads < 1 || batch == 0 || replay_transitions < batch.max(128) {
        bail!("--cpu-steps must be ≥ 1, --threads ≥ 1, --batch ≥ 1 and --replay-transitions ≥ 128 and ≥ --batch");
    }
    let plan = dqgat::bench::learner::LearnerBench {
        paper_steps,
        cpu_steps,
        replay_transitions,
        threads,
        batch,
        device: device.resolve().map_err(|e| dqgat::train::config::ConfigError(e.to_string()))?,
        ..Default::default()
    };
    print!("{}", plan.run()?.markdown());
    Ok(())
}
