//! The N-sweep (issue 38): held-out success rate against the number of generated junctions a
//! model trained on, one row per model, read from its two evaluations (`dqgat eval --out`): the
//! canonical six (the mean over their hand-written cells, and over the unseen set's alone) and the
//! generated test suite (every trial pooled, and per family over both densities). Rule-based
//! policies join as baselines, restricted to the suite's cells and checked to have run the same
//! trials. `dqgat plot --sweep N=CANONICAL,GENERATED … --out DIR` writes `sweep.csv`, `sweep.md`
//! and `sweep.svg` / `.png`.

use super::families::{self, FamilySummary};
use super::results::{CellSummary, EvalResults};
use super::EvalError;
use crate::plot::{palette_colour as color, DrawResult, Figure};
use crate::scenario::generate::Family;
use crate::scenario::{Density, ScenarioSet};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One model's (or rule's) held-out success on the canonical six and the generated suite.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// Generated junctions the model trained on; `None` for a baseline.
    pub n: Option<u32>,
    /// The name it is shown under (the policy's name in its results).
    pub policy: String,
    /// Hand-written cells (scenario × density) evaluated.
    pub canonical_cells: usize,
    /// Mean S.R. over them, %.
    pub canonical_sr: f64,
    /// Mean over them of their mean completion time, s.
    pub canonical_ct: Option<f64>,
    /// Mean S.R. over the unseen set's cells (Five-Way, Roundabout), %.
    pub unseen_sr: Option<f64>,
    /// Trials on the generated suite.
    pub generated_trials: u32,
    /// Their S.R., %, every trial counted once.
    pub generated_sr: f64,
    /// Collisions and timeouts among them.
    pub generated_failures: (u32, u32),
    /// Per family, both densities pooled: S.R. %.
    pub families: Vec<(Family, f64)>,
}

/// The generated suite's cells: what a baseline is restricted to.
pub fn suite(generated: &EvalResults) -> BTreeSet<(String, Density)> {
    generated.cells.iter().filter(|c| c.family.is_some()).map(|c| (c.scenario.clone(), c.density)).collect()
}

/// A row from a canonical and a generated evaluation; with `only`, the generated cells outside it
/// are left out, and every one inside it must be there with `trials` trials (the same trials).
pub fn row(
    n: Option<u32>,
    canonical: &EvalResults,
    generated: &EvalResults,
    only: Option<(&BTreeSet<(String, Density)>, u32)>,
) -> Result<SweepRow, EvalError> {
    let hand: Vec<&CellSummary> = canonical.cells.iter().filter(|c| c.family.is_none()).collect();
    if hand.is_empty() {
        return Err(EvalError::Input(format!(
            "the results of {} hold no canonical cell: give the evaluation on the six canonical junctions first",
            canonical.policy
        )));
    }
    let mean = |cells: &[&CellSummary]| cells.iter().map(|c| c.success_rate).sum::<f64>() / cells.len() as f64;
    let unseen: Vec<&CellSummary> = hand.iter().copied().filter(|c| c.set == ScenarioSet::Unseen).collect();
    let cts: Vec<f64> = hand.iter().filter_map(|c| c.completion_mean_s).collect();
    let mut cells: Vec<&CellSummary> = generated.cells.iter().filter(|c| c.family.is_some()).collect();
    if let Some((keep, trials)) = only {
        cells.retain(|c| keep.contains(&(c.scenario.clone(), c.density)));
        if cells.len() != keep.len() || cells.iter().any(|c| c.trials != trials) {
            return Err(EvalError::Input(format!(
                "the generated results of {} do not hold the suite's {} cells at {trials} trials each: evaluate it on \
                 the same catalog with the same --trials",
                generated.policy,
                keep.len()
            )));
        }
    }
    if cells.is_empty() {
        return Err(EvalError::Input(format!(
            "the results of {} hold no generated cell: give its evaluation on the generated test catalog second",
            generated.policy
        )));
    }
    // The eval's own pooling per family × density, then both densities together.
    let pooled = families::of(cells.iter().copied());
    let sum = |f: fn(&FamilySummary) -> u32, of: &[&FamilySummary]| of.iter().map(|p| f(p)).sum::<u32>();
    let all: Vec<&FamilySummary> = pooled.iter().collect();
    let trials = sum(|p| p.trials, &all);
    let pct = |k: u32, of: u32| 100.0 * k as f64 / of.max(1) as f64;
    let families = Family::DRAWN
        .iter()
        .filter_map(|&f| {
            let of: Vec<&FamilySummary> = pooled.iter().filter(|p| p.family == f).collect();
            (!of.is_empty()).then(|| (f, pct(sum(|p| p.successes, &of), sum(|p| p.trials, &of))))
        })
        .collect();
    Ok(SweepRow {
        n,
        policy: canonical.policy.clone(),
        canonical_cells: hand.len(),
        canonical_sr: mean(&hand),
        canonical_ct: (!cts.is_empty()).then(|| cts.iter().sum::<f64>() / cts.len() as f64),
        unseen_sr: (!unseen.is_empty()).then(|| mean(&unseen)),
        generated_trials: trials,
        generated_sr: pct(sum(|p| p.successes, &all), trials),
        generated_failures: (sum(|p| p.collisions, &all), sum(|p| p.timeouts, &all)),
        families,
    })
}

/// Writes `sweep.csv`, `sweep.md`, `sweep.svg` and `sweep.png` into `out`; returns their paths.
pub fn write(rows: &[SweepRow], out: &Path) -> Result<Vec<PathBuf>, EvalError> {
    std::fs::create_dir_all(out).map_err(|source| EvalError::Io { path: out.to_path_buf(), source })?;
    let mut written = Vec::new();
    for (name, text) in [("sweep.csv", csv(rows)), ("sweep.md", markdown(rows))] {
        let path = out.join(name);
        crate::atomic::write(&path, text.as_bytes()).map_err(|source| EvalError::Io { path: path.clone(), source })?;
        written.push(path);
    }
    written.extend(crate::plot::write_figure_as(out, "sweep", (1100, 460), &Sweep(rows))?);
    Ok(written)
}

impl SweepRow {
    /// Its S.R. on `family`'s generated junctions, %, if it ran any.
    pub fn family_sr(&self, family: Family) -> Option<f64> {
        self.families.iter().find(|(f, _)| *f == family).map(|(_, sr)| *sr)
    }

    /// The table's columns for this row, numbers with `decimals` and a missing one as `missing`.
    fn columns(&self, decimals: usize, missing: &str) -> Vec<String> {
        let num = |x: Option<f64>| x.map_or(missing.to_string(), |v| format!("{v:.decimals$}"));
        let (c, t) = self.generated_failures;
        let mut cols = vec![
            self.n.map_or("rule".to_string(), |n| n.to_string()),
            self.policy.clone(),
            self.canonical_cells.to_string(),
            num(Some(self.canonical_sr)),
            num(self.unseen_sr),
            num(self.canonical_ct),
            self.generated_trials.to_string(),
            num(Some(self.generated_sr)),
            c.to_string(),
            t.to_string(),
        ];
        cols.extend(Family::DRAWN.iter().map(|&f| num(self.family_sr(f))));
        cols
    }
}

/// Column names: the same in the CSV (snake case) and the markdown table.
const COLUMNS: [&str; 10] = [
    "n",
    "policy",
    "canonical_cells",
    "canonical_sr",
    "unseen_sr",
    "canonical_ct_s",
    "generated_trials",
    "generated_sr",
    "generated_collisions",
    "generated_timeouts",
];

fn header() -> Vec<String> {
    COLUMNS.iter().map(|c| c.to_string()).chain(Family::DRAWN.iter().map(|f| format!("sr_{}", f.name()))).collect()
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

fn csv(rows: &[SweepRow]) -> String {
    let line = |cols: Vec<String>| cols.iter().map(|c| csv_field(c)).collect::<Vec<_>>().join(",") + "\n";
    std::iter::once(line(header())).chain(rows.iter().map(|r| line(r.columns(2, "")))).collect()
}

fn markdown(rows: &[SweepRow]) -> String {
    let line = |cols: Vec<String>| format!("| {} |\n", cols.join(" | "));
    let align: Vec<String> = header().iter().map(|h| if h == "policy" { "---" } else { "---:" }.to_string()).collect();
    let mut s = line(header()) + &format!("|{}|\n", align.join("|"));
    for r in rows {
        s += &line(r.columns(1, "–"));
    }
    s
}

/// The figure: (a) the canonical six, (b) the generated suite; S.R. against N on a log axis, the
/// baselines as dashed lines across.
struct Sweep<'a>(&'a [SweepRow]);

impl Figure for Sweep<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let halves = root.split_evenly((1, 2));
        let canonical: Series = |r| Some(r.canonical_sr);
        let generated: Series = |r| Some(r.generated_sr);
        panel(&halves[0], "(a) the canonical six, zero-shot: mean of their cells", self.0, canonical, false)?;
        panel(&halves[1], "(b) generated test junctions: all trials, and per family", self.0, generated, true)
    }
}

type Series = fn(&SweepRow) -> Option<f64>;

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    rows: &[SweepRow],
    value: Series,
    per_family: bool,
) -> DrawResult<DB> {
    let models: Vec<&SweepRow> = rows.iter().filter(|r| r.n.is_some()).collect();
    let ns: Vec<f64> = models.iter().filter_map(|r| r.n).map(f64::from).collect();
    let (lo, hi) = (ns.iter().copied().fold(4.0, f64::min) / 1.5, ns.iter().copied().fold(256.0, f64::max) * 1.5);
    let mut ys: Vec<f64> = rows.iter().filter_map(value).collect();
    if per_family {
        ys.extend(models.iter().flat_map(|r| r.families.iter().map(|(_, sr)| *sr)));
    }
    let y_min = ((ys.iter().copied().fold(80.0, f64::min) - 5.0) / 10.0).floor().max(0.0) * 10.0;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((lo..hi).log_scale(), y_min..101.0)?;
    chart
        .configure_mesh()
        .x_desc("generated training junctions N (log scale)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .light_line_style(WHITE)
        .y_desc("held-out success rate S.R. (%)")
        .label_style(("sans-serif", 13))
        .draw()?;
    let line = |r: &SweepRow| (f64::from(r.n.unwrap_or(0)), value(r).unwrap_or(0.0));
    let pts: Vec<(f64, f64)> = models.iter().map(|r| line(r)).collect();
    let main = color(0);
    chart
        .draw_series(LineSeries::new(pts.clone(), main.stroke_width(3)))?
        .label("dqgat-general")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], main.stroke_width(3)));
    chart.draw_series(pts.iter().map(|&p| Circle::new(p, 5, main.filled())))?;
    if per_family {
        for (k, f) in Family::DRAWN.iter().enumerate() {
            let c = color(k + 2).mix(0.7);
            let fam: Vec<(f64, f64)> =
                models.iter().filter_map(|r| r.family_sr(*f).map(|sr| (f64::from(r.n.unwrap_or(0)), sr))).collect();
            chart
                .draw_series(LineSeries::new(fam.clone(), c.stroke_width(1)))?
                .label(f.title())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(1)));
            chart.draw_series(fam.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
        }
    }
    for (k, r) in rows.iter().filter(|r| r.n.is_none()).enumerate() {
        let (c, y) = (if k == 0 { BLACK } else { color(7) }, value(r).unwrap_or(0.0));
        let dashes = dashed(lo, hi, y);
        chart
            .draw_series(dashes.into_iter().map(move |seg| PathElement::new(seg, c.stroke_width(2))))?
            .label(format!("{} ({y:.1} %)", r.policy))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    crate::plot::draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
}

/// A horizontal dashed line at `y` across a log axis: 30 dashes even in log space.
fn dashed(lo: f64, hi: f64, y: f64) -> Vec<Vec<(f64, f64)>> {
    let (a, b) = (lo.ln(), hi.ln());
    let step = (b - a) / 30.0;
    (0..30).map(|i| vec![((a + step * i as f64).exp(), y), ((a + step * (i as f64 + 0.6)).exp(), y)]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(
        scenario: &str,
        family: Option<Family>,
        set: ScenarioSet,
        density: Density,
        ok: u32,
        trials: u32,
    ) -> CellSummary {
        let mut c: CellSummary = serde_json::from_value(serde_json::json!({
            "scenario": scenario, "display": scenario, "set": set, "family": family, "density": density,
            "trials": trials, "successes": ok, "collisions": 0, "timeouts": trials - ok, "errors": 0,
            "unstarted": 0, "recounted": 0, "success_rate": 100.0 * ok as f64 / trials as f64,
            "completion_mean_s": 20.0, "completion_std_s": 1.0, "reward_mean": 0.0
        }))
        .unwrap();
        c.generation_seed = family.map(|_| 1);
        c
    }

    fn results(policy: &str, cells: Vec<CellSummary>) -> EvalResults {
        serde_json::from_value(serde_json::json!({
            "format": 1, "policy": policy, "policy_config": null, "trials": 20, "seed_base": 1_000_000_000u64,
            "max_recounts": 5, "evaluation_seeds": true, "dqgat_version": "test", "cells": cells, "records": [],
            "timing": { "wall_s": 1.0, "jobs": 1, "env_steps": 1, "env_steps_per_s": 1.0, "backend": "traci" }
        }))
        .unwrap()
    }

    #[test]
    fn a_sweep_row_pools_the_generated_trials_and_averages_the_canonical_cells() {
        let canonical = results(
            "m",
            vec![
                cell("int-cross", None, ScenarioSet::Train, Density::Regular, 90, 100),
                cell("roundabout", None, ScenarioSet::Unseen, Density::Dense, 60, 100),
            ],
        );
        let generated = results(
            "m",
            vec![
                cell("t-1", Some(Family::T), ScenarioSet::Unseen, Density::Regular, 20, 20),
                cell("t-1", Some(Family::T), ScenarioSet::Unseen, Density::Dense, 10, 20),
                cell("roundabout-2", Some(Family::Roundabout), ScenarioSet::Unseen, Density::Regular, 15, 20),
            ],
        );
        let r = row(Some(16), &canonical, &generated, None).unwrap();
        assert_eq!((r.canonical_cells, r.canonical_sr, r.unseen_sr), (2, 75.0, Some(60.0)));
        assert_eq!((r.generated_trials, r.generated_failures), (60, (0, 15)));
        assert!((r.generated_sr - 75.0).abs() < 1e-9);
        assert_eq!(r.families, vec![(Family::T, 75.0), (Family::Roundabout, 75.0)]);
        // A baseline is held to the model's suite: a cell beyond it is left out, one missing refused.
        let mut wider = generated.clone();
        wider.cells.push(cell("y-3", Some(Family::Y), ScenarioSet::Unseen, Density::Regular, 0, 20));
        let keep = suite(&generated);
        assert_eq!(row(None, &canonical, &wider, Some((&keep, 20))).unwrap().generated_trials, 60);
        let narrower = results("rule", generated.cells[..2].to_vec());
        let err = row(None, &canonical, &narrower, Some((&keep, 20))).unwrap_err().to_string();
        assert!(err.contains("do not hold the suite's 3 cells"), "{err}");
        assert!(row(None, &canonical, &wider, Some((&keep, 300))).is_err(), "other trials are other trials");
        assert!(row(None, &generated, &generated, None).unwrap_err().to_string().contains("no canonical cell"));
    }

    #[test]
    fn the_sweep_writes_its_table_and_figure() {
        let canonical = results("m", vec![cell("t-merge", None, ScenarioSet::Train, Density::Regular, 9, 10)]);
        let generated = results("m", vec![cell("y-1", Some(Family::Y), ScenarioSet::Unseen, Density::Dense, 8, 10)]);
        let rows = vec![
            row(Some(16), &canonical, &generated, None).unwrap(),
            row(Some(64), &canonical, &generated, None).unwrap(),
            row(None, &canonical, &generated, None).unwrap(),
        ];
        let dir = tempfile::tempdir().unwrap();
        let written = write(&rows, dir.path()).unwrap();
        assert_eq!(written.len(), 4);
        let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
        assert_eq!(csv.lines().count(), 4);
        assert!(csv.lines().nth(2).unwrap().starts_with("64,m,1,90.00,,20.00,10,80.00,0,2"), "{csv}");
        assert_eq!(csv_field("a,b \"c\""), "\"a,b \"\"c\"\"\"");
        let md = std::fs::read_to_string(dir.path().join("sweep.md")).unwrap();
        assert!(md.contains("| rule | m |"), "{md}");
        assert!(image::open(dir.path().join("sweep.png")).unwrap().width() == 1100);
    }
}
