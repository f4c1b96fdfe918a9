//! `dqgat demo`: one ego across the bundled junction in seeded traffic, and what was measured.

use anyhow::{bail, Result};
use dqgat::demo::{Demo, DemoReport};
use dqgat::sim::Backend;
use std::path::PathBuf;

/// Checks the numbers, drives the demo, prints its report and writes it as JSON to `json` if given.
pub fn demo(seed: u64, target_kmh: f64, max_steps: usize, json: Option<PathBuf>, backend: Backend) -> Result<()> {
    backend.check().map_err(anyhow::Error::msg)?;
    if !(target_kmh > 0.0 && target_kmh <= 200.0) {
        bail!("--target-kmh must be in (0, 200], got {target_kmh}");
    }
    if max_steps == 0 {
        bail!("--max-steps must be at least 1");
    }
    let plan = Demo { seed, target_speed: target_kmh / 3.6, max_steps, backend, ..Demo::default() };
    let r = super::runtime()?.block_on(plan.run())?;
    print_report(&r, target_kmh);
    if let Some(path) = json {
        super::write_atomically(&path, &serde_json::to_string_pretty(&r)?)?;
        println!("  report             {}", path.display());
    }
    Ok(())
}

/// The report as a table on stdout.
fn print_report(r: &DemoReport, target_kmh: f64) {
    println!("dqgat demo on the bundled junction ({}, seed {})", r.sumo_version, r.seed);
    println!("  ego: minor road south -> north across a two-lane-each-way major road, target {target_kmh} km/h");
    println!("  outcome            {}", if r.arrived { "arrived" } else { "did not arrive (step limit)" });
    println!("  collisions         {}", r.collisions);
    println!("  time on road       {:.1} s (waited {:.1} s at < 0.1 m/s)", r.ego_time_s, r.ego_waited_s);
    println!("  distance           {:.1} m, mean speed {:.1} km/h", r.ego_distance_m, r.ego_mean_speed_kmh);
    println!("  vehicles in 50 m   mean {:.1}, max {}", r.mean_in_view, r.max_in_view);
    println!("  nearest vehicle    {:.1} m (front bumpers)", r.nearest_vehicle_m);
    println!("  simulation         {} steps in {:.2} s wall = {:.0} steps/s", r.steps, r.wall_s, r.steps_per_s);
}
