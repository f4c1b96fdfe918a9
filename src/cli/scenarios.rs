//! `dqgat scenarios`, `dqgat traffic`, `dqgat nets build|draw [--sheet]`: the scenario catalog on the command line.

use super::UsageError;
use anyhow::{bail, Result};
use dqgat::scenario::build::{build_all, NetStatus};
use dqgat::scenario::draw::draw_scenario;
use dqgat::scenario::measure::{measure, TrafficReport, TrafficRun};
use dqgat::scenario::sheet::{check_options, draw_sheet, MAX_SIDE_PX};
use dqgat::scenario::{Catalog, Density, SumoOptions};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub fn catalog(dir: Option<PathBuf>) -> Result<Catalog> {
    Ok(Catalog::load(&catalog_dir(dir)?)?)
}

/// `--catalog`, else the default catalog (an input error naming where it looked).
fn catalog_dir(dir: Option<PathBuf>) -> Result<PathBuf> {
    Ok(match dir {
        Some(dir) => dir,
        None => dqgat::scenario::default_catalog_dir()?,
    })
}

#[derive(Serialize)]
struct ScenarioRow<'a> {
    name: &'a str,
    display: &'a str,
    set: String,
    description: &'a str,
    ego_route: &'a [String],
    ego_route_length_m: f64,
    time_limit_s: f64,
    warmup_s: f64,
    densities: Vec<DensityRow>,
    net: String,
    traffic: String,
}

#[derive(Serialize)]
struct DensityRow {
    density: Density,
    /// Stated demand per approach lane, vehicles/hour (approach name → value).
    vph_per_lane: Vec<(String, f64)>,
}

pub fn list(dir: Option<PathBuf>, json: bool) -> Result<()> {
    let cat = catalog(dir)?;
    let rows: Vec<ScenarioRow> = cat
        .scenarios
        .iter()
        .map(|s| ScenarioRow {
            name: &s.name,
            display: &s.display,
            set: s.set.to_string(),
            description: &s.description,
            ego_route: &s.ego.route,
            ego_route_length_m: s.ego.route_length_m,
            time_limit_s: s.time_limit_s,
            warmup_s: s.warmup_s,
            densities: s
                .densities()
                .iter()
                .map(|&d| DensityRow {
                    density: d,
                    vph_per_lane: s.traffic.approaches.iter().map(|a| (a.name.clone(), a.vph_per_lane[&d])).collect(),
                })
                .collect(),
            net: s.net_file.display().to_string(),
            traffic: s.traffic.file.display().to_string(),
        })
        .collect();
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!("{} scenarios in {}", rows.len(), cat.dir.display());
    // Columns as wide as their longest entry: a user's scenario names can be long.
    let width = |header: &str, cell: &dyn Fn(&ScenarioRow) -> usize| rows.iter().map(cell).chain([header.len()]).max();
    let name_w = width("name", &|r| r.name.chars().count()).unwrap_or(4);
    let display_w = width("display", &|r| r.display.chars().count()).unwrap_or(7);
    let densities: Vec<String> = rows.iter().map(density_ranges).collect();
    let dens_w = densities.iter().map(|d| d.chars().count()).chain([28]).max().unwrap_or(28);
    println!(
        "{:<name_w$} {:<display_w$} {:<7} {:>8}  {:<dens_w$} description",
        "name", "display", "set", "route m", "vehicles/h per approach lane"
    );
    for (r, dens) in rows.iter().zip(&densities) {
        println!(
            "{:<name_w$} {:<display_w$} {:<7} {:>8.1}  {:<dens_w$} {}",
            r.name, r.display, r.set, r.ego_route_length_m, dens, r.description
        );
    }
    Ok(())
}

/// `regular 300-600, dense 560-1100`: each density's lowest and highest approach flow.
fn density_ranges(r: &ScenarioRow) -> String {
    let ranges: Vec<String> = r
        .densities
        .iter()
        .map(|d| {
            let (lo, hi) = d.vph_per_lane.iter().fold((f64::MAX, 0.0f64), |(lo, hi), (_, v)| (lo.min(*v), hi.max(*v)));
            format!("{} {lo:.0}-{hi:.0}", d.density)
        })
        .collect();
    ranges.join(", ")
}

pub struct TrafficArgs {
    pub scenario: String,
    pub density: Density,
    pub seed: u64,
    pub seeds: u64,
    pub duration: f64,
    pub warmup: Option<f64>,
    pub json: bool,
    pub export: Option<PathBuf>,
}

pub fn traffic(dir: Option<PathBuf>, a: TrafficArgs) -> Result<()> {
    if a.duration.is_nan() || a.duration <= 0.0 || a.seeds == 0 || a.warmup.is_some_and(|w| w.is_nan() || w < 0.0) {
        bail!("--duration must be > 0, --seeds >= 1 and --warmup >= 0");
    }
    let cat = catalog(dir)?;
    let scenario = cat.get(&a.scenario)?;
    if let Some(out) = &a.export {
        let horizon_s = dqgat::scenario::measure::traffic_horizon_s(a.warmup.unwrap_or(scenario.warmup_s), a.duration);
        let draw = dqgat::scenario::TrafficDraw { density: a.density, seed: a.seed, horizon_s };
        let files = dqgat::scenario::EpisodeFiles::write(scenario, Some(draw))?;
        let cfg = files.export(scenario, a.seed, &SumoOptions::default(), out)?;
        println!("wrote {}; watch it with: sumo-gui -c {}", cfg.display(), cfg.display());
        return Ok(());
    }
    let rt = super::runtime()?;
    let mut reports = Vec::new();
    for seed in a.seed..a.seed + a.seeds {
        let run = TrafficRun {
            density: a.density,
            seed,
            duration_s: a.duration,
            warmup_s: a.warmup,
            options: SumoOptions::default(),
        };
        let r = rt.block_on(measure(scenario, &run))?;
        if !a.json {
            print_report(&r);
        }
        reports.push(r);
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else if reports.len() > 1 {
        print_mean(&reports);
    }
    Ok(())
}

fn print_report(r: &TrafficReport) {
    println!(
        "{} {} seed {}: {:.0} s measured after {:.0} s warm-up ({:.1} s wall)",
        r.scenario, r.density, r.seed, r.measured_s, r.warmup_s, r.wall_s
    );
    println!(
        "  {:<10} {:<7} {:>5} {:>11} {:>12} {:>8} {:>12}",
        "approach", "edge", "lanes", "stated v/h", "measured v/h", "ratio", "waiting end"
    );
    for f in &r.approaches {
        let ratio = if f.stated_vph > 0.0 { f.measured_vph / f.stated_vph } else { f64::NAN };
        println!(
            "  {:<10} {:<7} {:>5} {:>11.0} {:>12.0} {:>8.2} {:>12}",
            f.name, f.edge, f.lanes, f.stated_vph, f.measured_vph, ratio, f.waiting_at_end
        );
    }
    let total: usize = r.vehicle_types.values().sum();
    let mix: Vec<String> =
        r.vehicle_types.iter().map(|(t, n)| format!("{t} {:.0}%", 100.0 * *n as f64 / total.max(1) as f64)).collect();
    println!(
        "  mean speed {:.1} km/h, vehicles seen {}, max at once {}",
        r.mean_speed_kmh, r.vehicles_seen, r.max_vehicles
    );
    println!("  types: {}", mix.join(", "));
    println!("  teleports {}, vehicles in collisions {}", r.teleports, r.colliding_vehicles);
}

fn print_mean(reports: &[TrafficReport]) {
    let n = reports.len() as f64;
    println!("mean over {} seeds ({}..{}):", reports.len(), reports[0].seed, reports[reports.len() - 1].seed);
    println!("  {:<10} {:>11} {:>12} {:>8}", "approach", "stated v/h", "measured v/h", "ratio");
    for (i, f) in reports[0].approaches.iter().enumerate() {
        let m = reports.iter().map(|r| r.approaches[i].measured_vph).sum::<f64>() / n;
        println!("  {:<10} {:>11.0} {:>12.0} {:>8.2}", f.name, f.stated_vph, m, m / f.stated_vph);
    }
    let speed = reports.iter().map(|r| r.mean_speed_kmh).sum::<f64>() / n;
    let teleports: usize = reports.iter().map(|r| r.teleports).sum();
    let colliding: usize = reports.iter().map(|r| r.colliding_vehicles).sum();
    println!("  mean speed {speed:.1} km/h; teleports {teleports}, vehicles in collisions {colliding} (all seeds)");
}

pub fn nets_build(dir: Option<PathBuf>, check: bool) -> Result<()> {
    let dir = catalog_dir(dir)?;
    let results = build_all(&dir, check)?;
    let mut stale = Vec::new();
    for r in &results {
        let what = match r.status {
            NetStatus::UpToDate => "up to date",
            NetStatus::Rebuilt => "rebuilt",
            NetStatus::Stale => "STALE",
        };
        println!("{:<11} {}", what, r.net.display());
        if r.status == NetStatus::Stale {
            stale.push(r.net.display().to_string());
        }
    }
    if !stale.is_empty() {
        return Err(dqgat::scenario::ScenarioError::Stale(format!(
            "{} differs from what netconvert builds from its sources: run `dqgat nets build` and commit the result",
            stale.join(", ")
        ))
        .into());
    }
    Ok(())
}

/// `dqgat nets draw`: a PNG per scenario in `out`, or with `sheet` one contact sheet `out/sheet.png`.
pub fn nets_draw(dir: Option<PathBuf>, out: &Path, window: f64, sheet: Option<SheetArgs>) -> Result<()> {
    if window.is_nan() || window < 0.0 {
        bail!(UsageError("--window must be >= 0 (0: the whole net)".into()));
    }
    if let Some(a) = &sheet {
        check_options(a.columns, a.tile_px).map_err(UsageError)?;
    }
    let cat = catalog(dir)?;
    std::fs::create_dir_all(out).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    let window = (window > 0.0).then_some(window);
    let Some(a) = sheet else {
        for s in &cat.scenarios {
            let path = out.join(format!("{}.png", s.name));
            draw_scenario(s, &path, window)?;
            println!("{}", path.display());
        }
        return Ok(());
    };
    let path = out.join("sheet.png");
    let l = draw_sheet(&cat.scenarios, &path, window, a.columns, a.tile_px)?;
    let n = cat.scenarios.len();
    let shrunk = if l.tile_px < a.tile_px { format!(" (shrunk from {} px to fit)", a.tile_px) } else { String::new() };
    println!(
        "{}: {} in {} x {} of {} px tiles{shrunk}, {} x {} px",
        path.display(),
        super::count(l.tiles, "scenario"),
        super::count(l.columns, "column"),
        super::count(l.rows, "row"),
        l.tile_px,
        l.size.0,
        l.size.1
    );
    if l.tiles < n {
        eprintln!(
            "warning: only the first {} of {n} scenarios fit on a {MAX_SIDE_PX} px sheet at {} px tiles; pass more \
             --columns, or a --catalog of fewer scenarios",
            l.tiles, l.tile_px
        );
    }
    Ok(())
}

/// `dqgat nets draw --sheet`'s grid: columns (default `ceil(sqrt(n))`, at most 8) and tile width, px.
pub struct SheetArgs {
    /// Tiles per row.
    pub columns: Option<usize>,
    /// Tile width, px.
    pub tile_px: u32,
}
