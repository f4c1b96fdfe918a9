//! `dqgat nets generate`: seeded unsignalized junctions and their traffic, written as catalog
//! folders. Scenario `k` of a request is drawn from generation seed `seed + k`; each seed tries
//! draws (sub-seeds 0, 1, …) until one passes every check, and the rejected draws' reasons are
//! kept in the scenario's `[generated]` table. Seeds below 1,000,000,000 are training junctions,
//! 1,000,000,000..2,000,000,000 test junctions (the evaluation seed range of `env::seeds`).
//!
//! This layer draws, writes and builds (netconvert) and checks what the net alone can tell; the
//! checks that need traffic and drivers come from above through a [`Validator`].

pub mod config;
pub mod draw;
pub mod likeness;
pub mod write;

pub use config::GeneratorConfig;
pub use draw::JunctionDraw;

use super::{Scenario, ScenarioError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// A family of junctions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// Three arms, the major road straight through and a stem at about 90°.
    T,
    /// A skewed T: the stem meets the major road at 35–65°.
    Y,
    /// Four arms at about 90°.
    Cross,
    /// Five or six arms.
    Multi,
    /// A ramp joining a one-way major road at a shallow angle.
    Merge,
    /// A roundabout of 3–6 arms.
    Roundabout,
    /// Each scenario's family drawn from the config's `[mix]`.
    Mixed,
}

impl Family {
    /// The families a draw can produce (all but `mixed`).
    pub const DRAWN: [Family; 6] =
        [Family::T, Family::Y, Family::Cross, Family::Multi, Family::Merge, Family::Roundabout];

    /// The name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Family::T => "t",
            Family::Y => "y",
            Family::Cross => "cross",
            Family::Multi => "multi",
            Family::Merge => "merge",
            Family::Roundabout => "roundabout",
            Family::Mixed => "mixed",
        }
    }

    /// The family named `name`.
    pub fn parse(name: &str) -> Option<Family> {
        Family::DRAWN.into_iter().chain([Family::Mixed]).find(|f| f.name() == name)
    }

    /// "T", "Y", "Cross", … for display names.
    pub fn title(self) -> &'static str {
        match self {
            Family::T => "T",
            Family::Y => "Y",
            Family::Cross => "Cross",
            Family::Multi => "Multi",
            Family::Merge => "Merge",
            Family::Roundabout => "Roundabout",
            Family::Mixed => "Mixed",
        }
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Training or test junctions, by generation seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Seeds below 1,000,000,000.
    Train,
    /// Seeds 1,000,000,000..2,000,000,000.
    Test,
}

/// Generation seeds of test junctions (the same range as evaluation's trial seeds).
pub const TEST_SEEDS: std::ops::Range<u64> = 1_000_000_000..2_000_000_000;

impl Split {
    /// The split of generation seed `seed`; `None` above the test range.
    pub fn of(seed: u64) -> Option<Split> {
        if seed < TEST_SEEDS.start {
            Some(Split::Train)
        } else if TEST_SEEDS.contains(&seed) {
            Some(Split::Test)
        } else {
            None
        }
    }
}

/// What the checks measured on the draw that passed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checks {
    /// Foe movements whose paths cross or merge with the ego's.
    pub conflicts: usize,
    /// Dense background traffic ran this long with no teleport and no collision, s.
    pub dense_traffic_s: f64,
    /// Vehicles that drove in it.
    pub dense_vehicles: usize,
    /// FSM-TTC's first success in regular traffic came on this try (1-based).
    pub fsm_ttc_try: u32,
    /// SUMO's driver's first success in regular traffic came on this try.
    pub sumo_try: u32,
}

/// The `[generated]` table of a generated scenario's `scenario.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratedMeta {
    /// What wrote it (`dqgat <version>`).
    pub generator: String,
    /// The family asked for (`mixed` for a mix).
    pub requested: Family,
    /// The generation seed.
    pub seed: u64,
    /// Training or test junction.
    pub split: Split,
    /// The sub-seed whose draw passed (the draws before it were rejected).
    pub draw_index: u32,
    /// Why each earlier draw was rejected.
    pub rejected: Vec<String>,
    /// What the checks measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checks: Option<Checks>,
    /// Every drawn value.
    pub draw: JunctionDraw,
}

impl GeneratedMeta {
    /// `Cross 17`: the family and seed.
    pub fn display(&self) -> String {
        format!("{} {}", self.draw.family.title(), self.seed)
    }

    /// The folder name: `cross-17`.
    pub fn folder(&self) -> String {
        format!("{}-{}", self.draw.family.name(), self.seed)
    }
}

/// The checks of a built draw that need SUMO traffic and drivers (dense traffic without jams or
/// collisions, FSM-TTC and SUMO's driver each succeeding once): supplied by the env layer.
pub trait Validator: Sync {
    /// The checks' measurements, or why the draw is rejected; adds its time to `times`.
    fn check(&self, scenario: &Scenario, seed: u64, times: &mut Timings) -> Result<Checks, String>;
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct Request {
    /// The family (or `mixed`).
    pub family: Family,
    /// The first generation seed.
    pub seed: u64,
    /// Scenarios to write.
    pub count: u64,
    /// The catalog folder to write them into.
    pub out: PathBuf,
    /// The parameter space.
    pub config: GeneratorConfig,
    /// Scenarios generated at once (threads).
    pub jobs: usize,
}

/// One scenario written.
#[derive(Debug, Clone, Serialize)]
pub struct Generated {
    /// Its folder.
    pub folder: PathBuf,
    /// Its generation seed.
    pub seed: u64,
    /// The family drawn.
    pub family: Family,
    /// Draws rejected before it.
    pub rejected: Vec<String>,
}

/// Where the time went, summed over threads, s.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    /// Drawing and writing files.
    pub draw_s: f64,
    /// netconvert.
    pub netconvert_s: f64,
    /// Loading the built net as a scenario.
    pub load_s: f64,
    /// The dense-traffic check (SUMO alone).
    pub traffic_s: f64,
    /// The drivers' episodes (FSM-TTC, SUMO's driver).
    pub drivers_s: f64,
}

/// What a request did.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Every scenario written, by seed.
    pub scenarios: Vec<Generated>,
    /// Wall time, s.
    pub wall_s: f64,
    /// Where the time went.
    pub timings: Timings,
}

impl Report {
    /// Rejected draws in all.
    pub fn rejects(&self) -> usize {
        self.scenarios.iter().map(|g| g.rejected.len()).sum()
    }
}

/// Why a request failed.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// The request itself cannot be met (seeds out of range, an existing folder, …).
    #[error("{0}")]
    Input(String),
    /// A seed ran out of draws.
    #[error("generation seed {seed}: no valid draw in {draws} tries; the last rejects: {last}")]
    Exhausted {
        /// The seed.
        seed: u64,
        /// Draws tried.
        draws: u32,
        /// The last reasons.
        last: String,
    },
    /// Writing or building failed outside any draw's fault.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

impl GenerateError {
    /// Whether the user's request is at fault (exit 2).
    pub fn is_input_error(&self) -> bool {
        matches!(self, GenerateError::Input(_))
    }
}

/// Checks a request before anything is drawn: the seed range lies in one split, no target folder
/// exists.
pub fn check_request(req: &Request) -> Result<Split, GenerateError> {
    if req.count == 0 {
        return Err(GenerateError::Input("--count must be at least 1".into()));
    }
    let last =
        req.seed.checked_add(req.count - 1).ok_or_else(|| GenerateError::Input("--seed + --count overflows".into()))?;
    let (first, end) = (Split::of(req.seed), Split::of(last));
    match (first, end) {
        (Some(a), Some(b)) if a == b => {}
        (Some(_), Some(_)) => {
            return Err(GenerateError::Input(format!(
                "seeds {}..={last} cross from training seeds into test seeds (from {}): generate each split separately",
                req.seed, TEST_SEEDS.start
            )))
        }
        _ => {
            return Err(GenerateError::Input(format!(
                "seeds {}..={last} reach beyond the test seeds {}..{}: training junctions take seeds below {}, test \
                 junctions seeds in that range",
                req.seed, TEST_SEEDS.start, TEST_SEEDS.end, TEST_SEEDS.start
            )))
        }
    }
    req.config.validate().map_err(|m| GenerateError::Input(format!("generator config: {m}")))?;
    if req.out.exists() && !req.out.is_dir() {
        return Err(GenerateError::Input(format!("--out {} is a file, not a folder", req.out.display())));
    }
    Ok(first.expect("checked above"))
}

/// The RNG of draw `index` of generation seed `seed`.
pub fn draw_rng(seed: u64, index: u32) -> ChaCha8Rng {
    stream(seed, index as u64)
}

/// The RNG stream of a `mixed` seed's family (beyond every draw index).
const MIX_STREAM: u64 = 1 << 32;

fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Draw `index` of `seed`: the family (from the mix for `mixed`) and the junction.
pub fn draw_one(requested: Family, seed: u64, index: u32, cfg: &GeneratorConfig) -> Result<JunctionDraw, String> {
    let mut rng = draw_rng(seed, index);
    let family = match requested {
        Family::Mixed => {
            // The family comes from the seed alone, not the draw: a family whose draws are rejected
            // more often would otherwise lose its share of the mix to the others.
            let mut rng = stream(seed, MIX_STREAM);
            let weights: Vec<(Family, f64)> =
                cfg.mix.iter().filter_map(|(k, w)| Family::parse(k).map(|f| (f, *w))).filter(|f| f.1 > 0.0).collect();
            let total: f64 = weights.iter().map(|w| w.1).sum();
            let mut x = rand::Rng::gen_range(&mut rng, 0.0..total);
            let mut pick = weights[0].0;
            for (f, w) in weights {
                pick = f;
                if x < w {
                    break;
                }
                x -= w;
            }
            pick
        }
        f => f,
    };
    let d = draw::draw(family, cfg, &mut rng)?;
    // The generalist is tested zero-shot on the canonical junctions: none may be in its pool.
    match likeness::reproduces(&d) {
        Some(name) => Err(format!("reproduces the canonical junction {name}")),
        None => Ok(d),
    }
}

/// Generates every scenario of `req` into `req.out` on `req.jobs` threads; `progress` is called
/// after each scenario with (done, total).
pub fn generate(
    req: &Request,
    validator: &dyn Validator,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report, GenerateError> {
    let split = check_request(req)?;
    std::fs::create_dir_all(&req.out).map_err(|e| ScenarioError::io(&req.out, e))?;
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let results: Mutex<Vec<Result<Generated, GenerateError>>> = Mutex::new(Vec::new());
    let timings = Mutex::new(Timings::default());
    let total = req.count as usize;
    std::thread::scope(|scope| {
        for _ in 0..req.jobs.clamp(1, total) {
            scope.spawn(|| {
                let mut own = Timings::default();
                while !stop.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= total {
                        break;
                    }
                    let r = generate_seed(req, split, req.seed + k as u64, validator, &mut own);
                    if r.is_err() {
                        stop.store(true, Ordering::Relaxed);
                    }
                    let mut all = results.lock().expect("no panics while held");
                    all.push(r);
                    progress(all.len(), total);
                }
                let mut t = timings.lock().expect("no panics while held");
                t.draw_s += own.draw_s;
                t.netconvert_s += own.netconvert_s;
                t.load_s += own.load_s;
                t.traffic_s += own.traffic_s;
                t.drivers_s += own.drivers_s;
            });
        }
    });
    let mut scenarios = Vec::with_capacity(total);
    for r in results.into_inner().expect("threads joined") {
        scenarios.push(r?);
    }
    scenarios.sort_by_key(|g| g.seed);
    let timings = timings.into_inner().expect("threads joined");
    Ok(Report { scenarios, wall_s: started.elapsed().as_secs_f64(), timings })
}

/// One generation seed: draws until one passes, then moves its folder into place.
fn generate_seed(
    req: &Request,
    split: Split,
    seed: u64,
    validator: &dyn Validator,
    t: &mut Timings,
) -> Result<Generated, GenerateError> {
    let mut rejected: Vec<String> = Vec::new();
    for index in 0..req.config.validation.max_draws {
        let t0 = Instant::now();
        let draw = match draw_one(req.family, seed, index, &req.config) {
            Ok(d) => d,
            Err(why) => {
                rejected.push(format!("draw {index}: {why}"));
                t.draw_s += t0.elapsed().as_secs_f64();
                continue;
            }
        };
        let mut meta = GeneratedMeta {
            generator: format!("dqgat {}", env!("CARGO_PKG_VERSION")),
            requested: req.family,
            seed,
            split,
            draw_index: index,
            rejected: rejected.clone(),
            checks: None,
            draw,
        };
        let target = req.out.join(meta.folder());
        if target.exists() {
            return Err(GenerateError::Input(format!(
                "{} already exists: remove it or generate into another --out",
                target.display()
            )));
        }
        let staging = req.out.join(format!(".{}.{}.tmp", meta.folder(), std::process::id()));
        let result = build_and_check(&staging, &mut meta, &req.config, validator, t, t0);
        match result {
            Ok(()) => {
                std::fs::rename(&staging, &target).map_err(|e| ScenarioError::io(&target, e))?;
                return Ok(Generated { folder: target, seed, family: meta.draw.family, rejected });
            }
            Err(Reject::Draw(why)) => {
                let _ = std::fs::remove_dir_all(&staging);
                rejected.push(format!("draw {index}: {why}"));
            }
            Err(Reject::Fatal(e)) => {
                let _ = std::fs::remove_dir_all(&staging);
                return Err(e);
            }
        }
    }
    let last = rejected.iter().rev().take(3).cloned().collect::<Vec<_>>().join("; ");
    Err(GenerateError::Exhausted { seed, draws: req.config.validation.max_draws, last })
}

enum Reject {
    /// The draw fails a check: try the next one.
    Draw(String),
    /// Something outside the draw failed (a file could not be written): stop.
    Fatal(GenerateError),
}

/// Writes a draw's files into `staging`, builds its net, loads it and runs the validator; on
/// success rewrites `scenario.toml` with the checks' measurements.
fn build_and_check(
    staging: &Path,
    meta: &mut GeneratedMeta,
    cfg: &GeneratorConfig,
    validator: &dyn Validator,
    t: &mut Timings,
    t0: Instant,
) -> Result<(), Reject> {
    let fatal = |e: ScenarioError| Reject::Fatal(GenerateError::Scenario(e));
    let files = write::files(&meta.draw, meta, &cfg.task).map_err(Reject::Draw)?;
    let _ = std::fs::remove_dir_all(staging);
    std::fs::create_dir_all(staging).map_err(|e| fatal(ScenarioError::io(staging, e)))?;
    write_files(staging, &files).map_err(fatal)?;
    t.draw_s += t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let recipe = staging.join(format!("{}.netccfg", write::NET_STEM));
    let built = super::build::build_one(&recipe, false);
    t.netconvert_s += t1.elapsed().as_secs_f64();
    match built {
        Ok(b) => strip_header(&b.net).map_err(fatal)?,
        Err(ScenarioError::Netconvert { message, .. }) => return Err(Reject::Draw(format!("netconvert: {message}"))),
        Err(e) => return Err(fatal(e)),
    }
    let t2 = Instant::now();
    let loaded = super::catalog::load_folder(staging);
    t.load_s += t2.elapsed().as_secs_f64();
    let scenario = match loaded {
        Ok(s) => s,
        Err(e @ (ScenarioError::Invalid { .. } | ScenarioError::Xml { .. })) => {
            return Err(Reject::Draw(format!("the catalog refuses it: {}", without_path(&e.to_string()))))
        }
        Err(e) => return Err(fatal(e)),
    };
    let checks = validator.check(&scenario, meta.seed, t);
    meta.checks = Some(checks.map_err(Reject::Draw)?);
    let toml = write::scenario_toml(&meta.draw, meta, &cfg.task).map_err(Reject::Draw)?;
    write_files(staging, &[("scenario.toml".to_string(), toml)]).map_err(fatal)
}

fn write_files(dir: &Path, files: &[(String, String)]) -> Result<(), ScenarioError> {
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| ScenarioError::io(&path, e))?;
    }
    Ok(())
}

/// netconvert's header comment holds the date and paths: replaced by a fixed line, so the same
/// draw gives the same bytes.
fn strip_header(net: &Path) -> Result<(), ScenarioError> {
    let text = std::fs::read_to_string(net).map_err(|e| ScenarioError::io(net, e))?;
    let body = super::build::without_header(&text);
    let head =
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\n<!-- generated by `dqgat nets generate` with netconvert -->\n";
    let body = body.trim_start_matches(['\n', '\r']);
    std::fs::write(net, format!("{head}\n{body}")).map_err(|e| ScenarioError::io(net, e))
}

/// A catalog error without the staging folder's path (the scenario is not in place yet).
fn without_path(message: &str) -> String {
    match message.split_once(".tmp/") {
        Some((_, rest)) => rest.to_string(),
        None => message.to_string(),
    }
}

#[cfg(test)]
mod tests;
