//! `dqgat nets generate`: seeded junctions written as a catalog (`scenario::generate`), each draw
//! checked live (`env::junction_check`) before it is kept.

use anyhow::Result;
use dqgat::env::junction_check::JunctionCheck;
use dqgat::scenario::generate::{self, Family, GeneratorConfig, Request};
use std::path::PathBuf;

/// The arguments of `dqgat nets generate`.
pub struct GenerateArgs {
    pub family: Family,
    pub seed: u64,
    pub count: u64,
    pub out: PathBuf,
    pub config: Option<PathBuf>,
    pub jobs: usize,
    pub quiet: bool,
}

pub fn generate(a: GenerateArgs) -> Result<()> {
    let config = match &a.config {
        Some(path) => GeneratorConfig::load(path).map_err(|e| super::UsageError(e.to_string()))?,
        None => GeneratorConfig::default(),
    };
    let check = JunctionCheck::new(config.validation.dense_traffic_s, config.validation.policy_tries);
    let jobs = if a.jobs == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { a.jobs };
    let req = Request { family: a.family, seed: a.seed, count: a.count, out: a.out.clone(), config, jobs };
    let split = generate::check_request(&req).map_err(|e| super::UsageError(e.to_string()))?;
    // Every draw is built and driven before anything is kept, so SUMO is needed up front.
    dqgat::traci::find_sumo_tool("netconvert")?;
    dqgat::traci::find_sumo_tool("sumo")?;
    let bar = if a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(a.count) };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "generate [{elapsed_precise}] {wide_bar} {pos}/{len} scenarios (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let progress = |done: usize, _total: usize| bar.set_position(done as u64);
    let report = generate::generate(&req, &check, &progress)?;
    bar.finish_and_clear();
    let rejects = report.rejects();
    let t = &report.timings;
    println!(
        "wrote {} {} scenarios ({} family) into {} in {:.1} s on {jobs} threads: {:.2} scenarios/s, {rejects} draws \
         rejected",
        report.scenarios.len(),
        if split == generate::Split::Train { "training" } else { "test" },
        a.family,
        a.out.display(),
        report.wall_s,
        report.scenarios.len() as f64 / report.wall_s.max(1e-9),
    );
    println!(
        "  time (all threads): drawing {:.1} s, netconvert {:.1} s, loading {:.1} s, dense traffic {:.1} s, FSM-TTC and \
         SUMO's driver {:.1} s",
        t.draw_s, t.netconvert_s, t.load_s, t.traffic_s, t.drivers_s
    );
    let mut reasons: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    for g in &report.scenarios {
        for r in &g.rejected {
            *reasons.entry(reject_kind(r)).or_default() += 1;
        }
    }
    for (why, n) in reasons {
        println!("  rejected {n}: {why}");
    }
    write_manifest(&a, &report)?;
    Ok(())
}

/// A reject's reason without its numbers, for the summary: `draw 2: dense traffic: 1 jams …` →
/// `dense traffic`.
fn reject_kind(reason: &str) -> String {
    let r = reason.split_once(": ").map_or(reason, |(_, r)| r);
    let mut plain = String::new();
    let mut depth = 0;
    for c in r.chars() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            c if depth == 0 => plain.push(c),
            _ => {}
        }
    }
    let kind = plain.split(':').next().unwrap_or(&plain);
    let words: Vec<&str> = kind.split_whitespace().filter(|w| !w.chars().any(|c| c.is_ascii_digit())).collect();
    words.join(" ")
}

/// `generated.json` beside the scenarios: what this command wrote (appended per run).
fn write_manifest(a: &GenerateArgs, report: &generate::Report) -> Result<()> {
    let path = a.out.join(format!("generated-{}-{}-{}.json", a.family, a.seed, a.count));
    let json = serde_json::json!({
        "family": a.family,
        "seed": a.seed,
        "count": a.count,
        "config": a.config,
        "scenarios": report.scenarios.iter().map(|g| serde_json::json!({
            "folder": g.folder.file_name().map(|f| f.to_string_lossy().into_owned()),
            "seed": g.seed,
            "family": g.family,
            "rejected": g.rejected,
        })).collect::<Vec<_>>(),
        "rejected": report.rejects(),
    });
    super::write_atomically(&path, &serde_json::to_string_pretty(&json)?)
}
