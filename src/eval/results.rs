//! Trial records, per-cell summaries (scenario × density) and the files they are written to.
//! Everything except `timing` is a function of the plan's arguments alone.

use super::{EvalError, EvalPlan};
use crate::env::Outcome;
use crate::scenario::{Density, ScenarioSet};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One trial's final episode (after recounts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub scenario: String,
    pub density: Density,
    pub trial: u32,
    /// The seed of the episode that counted.
    pub seed: u64,
    /// Episodes started (1 + recounts + failed insertions).
    pub attempts: u32,
    /// Jammed timeouts rerun with a fresh seed.
    pub recounted: u32,
    /// Seeds whose ego SUMO could not insert (its start blocked).
    pub not_inserted: u32,
    /// success, collision, timeout, error, or unstarted (no seed let the ego in).
    pub outcome: String,
    /// Time from the ego's appearance to its goal, s (successes only).
    pub completion_s: Option<f64>,
    pub reward: f64,
    pub steps: u32,
    /// The vehicle hit, or SUMO's reason for an error.
    pub detail: String,
}

impl TrialRecord {
    pub fn new(scenario: &str, density: Density, trial: u32) -> Self {
        Self {
            scenario: scenario.into(),
            density,
            trial,
            seed: 0,
            attempts: 0,
            recounted: 0,
            not_inserted: 0,
            outcome: String::new(),
            completion_s: None,
            reward: 0.0,
            steps: 0,
            detail: String::new(),
        }
    }

    pub fn finish(&mut self, outcome: &Outcome, elapsed_s: f64, reward: f64, steps: u32) {
        let (name, detail) = match outcome {
            Outcome::Success => ("success", String::new()),
            Outcome::Collision { other, kind, lane } => ("collision", format!("{other} ({kind} on {lane})")),
            Outcome::Timeout { jammed: true } => ("timeout", "jammed: queued behind a standing vehicle".into()),
            Outcome::Timeout { jammed: false } => ("timeout", "froze: nothing stood ahead of the ego".into()),
            Outcome::Error { reason } => ("error", reason.clone()),
        };
        self.outcome = name.into();
        self.detail = detail;
        // Rounded to the 0.1 s step so that the figure is exact whatever float noise accumulated.
        self.completion_s = (name == "success").then_some((elapsed_s * 10.0).round() / 10.0);
        self.reward = reward;
        self.steps = steps;
    }
}

/// One scenario × density cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSummary {
    pub scenario: String,
    pub display: String,
    pub set: ScenarioSet,
    pub density: Density,
    pub trials: u32,
    pub successes: u32,
    pub collisions: u32,
    /// Trials still timed out after every recount.
    pub timeouts: u32,
    pub errors: u32,
    pub unstarted: u32,
    /// Timeouts rerun with a fresh seed (the paper's recounts).
    pub recounted: u32,
    /// S.R., %.
    pub success_rate: f64,
    /// C.T.: mean and standard deviation over successful trials, s.
    pub completion_mean_s: Option<f64>,
    pub completion_std_s: Option<f64>,
    pub reward_mean: f64,
}

/// Wall-clock facts: the only part of the results that varies between identical runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub wall_s: f64,
    pub jobs: usize,
    /// Env steps of every episode run, recounted ones included.
    pub env_steps: u64,
    pub env_steps_per_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalResults {
    pub format: u32,
    pub policy: String,
    /// The policy's settings (FSM-TTC thresholds, model path), as JSON.
    pub policy_config: serde_json::Value,
    pub trials: u32,
    pub seed_base: u64,
    pub max_recounts: u32,
    /// Whether every seed lies in the evaluation range (else: a tuning run on training seeds).
    pub evaluation_seeds: bool,
    pub dqgat_version: String,
    pub cells: Vec<CellSummary>,
    pub records: Vec<TrialRecord>,
    pub timing: Timing,
}

/// Mean and population standard deviation (None for no values).
pub(crate) fn mean_std(xs: &[f64]) -> (Option<f64>, Option<f64>) {
    if xs.is_empty() {
        return (None, None);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (Some(mean), Some(var.sqrt()))
}

impl EvalResults {
    pub fn new(plan: &EvalPlan, mut records: Vec<TrialRecord>, timing: Timing) -> Self {
        records.sort_by(|a, b| (&a.scenario, a.density, a.trial).cmp(&(&b.scenario, b.density, b.trial)));
        let mut cells = Vec::new();
        for s in &plan.scenarios {
            for &density in &plan.densities {
                let rs: Vec<&TrialRecord> =
                    records.iter().filter(|r| r.scenario == s.name && r.density == density).collect();
                let count = |o: &str| rs.iter().filter(|r| r.outcome == o).count() as u32;
                let cts: Vec<f64> = rs.iter().filter_map(|r| r.completion_s).collect();
                let (completion_mean_s, completion_std_s) = mean_std(&cts);
                let n = rs.len().max(1) as f64;
                cells.push(CellSummary {
                    scenario: s.name.clone(),
                    display: s.display.clone(),
                    set: s.set,
                    density,
                    trials: rs.len() as u32,
                    successes: count("success"),
                    collisions: count("collision"),
                    timeouts: count("timeout"),
                    errors: count("error"),
                    unstarted: count("unstarted"),
                    recounted: rs.iter().map(|r| r.recounted).sum(),
                    success_rate: 100.0 * count("success") as f64 / n,
                    completion_mean_s,
                    completion_std_s,
                    reward_mean: rs.iter().map(|r| r.reward).sum::<f64>() / n,
                });
            }
        }
        let policy_config = match &plan.policy {
            super::PolicySpec::FsmTtc(c) => serde_json::to_value(c).unwrap_or_default(),
            super::PolicySpec::Dqgat { model, precision } => {
                serde_json::json!({ "model": model.display().to_string(), "precision": precision })
            }
            _ => serde_json::Value::Null,
        };
        EvalResults {
            format: 1,
            policy: plan.policy.name(),
            policy_config,
            trials: plan.trials,
            seed_base: plan.seed_base,
            max_recounts: plan.max_recounts,
            evaluation_seeds: plan.uses_evaluation_seeds(),
            dqgat_version: env!("CARGO_PKG_VERSION").into(),
            cells,
            records,
            timing,
        }
    }

    pub fn read(dir: &Path) -> Result<EvalResults, EvalError> {
        let path = dir.join("results.json");
        let bad = |reason: String| EvalError::BadResults { path: path.clone(), reason };
        let text =
            std::fs::read_to_string(&path).map_err(|e| bad(format!("{e} (is it a dqgat eval --out folder?)")))?;
        serde_json::from_str(&text).map_err(|e| bad(e.to_string()))
    }

    /// `results.json`, `results.csv` (cells), `trials.csv` (every trial), `results.md`.
    pub fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let json = serde_json::to_string_pretty(self).expect("results serialise");
        write_atomically(&dir.join("results.json"), &json)?;
        write_atomically(&dir.join("results.csv"), &cells_csv(std::slice::from_ref(self)))?;
        write_atomically(&dir.join("trials.csv"), &self.trials_csv())?;
        write_atomically(&dir.join("results.md"), &markdown(std::slice::from_ref(self)))
    }

    fn trials_csv(&self) -> String {
        let mut out = String::from(
            "policy,scenario,density,trial,seed,attempts,recounted,not_inserted,outcome,completion_s,reward,steps,detail\n",
        );
        for r in &self.records {
            let ct = r.completion_s.map_or(String::new(), |c| format!("{c:.1}"));
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{ct},{:.4},{},\"{}\"",
                self.policy,
                r.scenario,
                r.density.name(),
                r.trial,
                r.seed,
                r.attempts,
                r.recounted,
                r.not_inserted,
                r.outcome,
                r.reward,
                r.steps,
                r.detail.replace('"', "'")
            );
        }
        out
    }
}

pub fn write_atomically(path: &Path, text: &str) -> Result<(), EvalError> {
    crate::atomic::write(path, text.as_bytes()).map_err(|source| EvalError::Io { path: path.to_path_buf(), source })
}

/// Every cell of every result set, one row each.
pub fn cells_csv(sets: &[EvalResults]) -> String {
    let mut out = String::from("policy,scenario,set,density,trials,success_rate,completion_mean_s,completion_std_s,successes,collisions,timeouts,errors,unstarted,recounted,reward_mean\n");
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.3}"));
    for r in sets {
        for c in &r.cells {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{:.2},{},{},{},{},{},{},{},{},{:.3}",
                r.policy,
                c.scenario,
                c.set,
                c.density.name(),
                c.trials,
                c.success_rate,
                opt(c.completion_mean_s),
                opt(c.completion_std_s),
                c.successes,
                c.collisions,
                c.timeouts,
                c.errors,
                c.unstarted,
                c.recounted,
                c.reward_mean
            );
        }
    }
    out
}

/// The paper's Table I layout (scenarios across, S.R. % and C.T. s per scenario, a regular and a
/// dense block, one row per policy), then the details per cell.
pub fn markdown(sets: &[EvalResults]) -> String {
    let mut out = String::new();
    let Some(first) = sets.first() else { return out };
    let scenarios: Vec<(&str, &str, ScenarioSet)> = {
        let mut v: Vec<(&str, &str, ScenarioSet)> = Vec::new();
        for c in sets.iter().flat_map(|r| &r.cells) {
            if !v.iter().any(|(n, ..)| *n == c.scenario) {
                v.push((&c.scenario, &c.display, c.set));
            }
        }
        v
    };
    let policies: Vec<&str> = sets.iter().map(|r| r.policy.as_str()).collect();
    let _ = writeln!(out, "# dqgat eval: {}\n", policies.join(", "));
    for r in sets {
        let seeds =
            if r.evaluation_seeds { "evaluation seeds" } else { "TRAINING seeds (a tuning run, not an evaluation)" };
        let _ = writeln!(
            out,
            "- `{}`: {} trials per cell, seeds from {} ({seeds}), timeouts recounted up to {} times; {:.0} s wall on {} jobs, {:.0} env steps/s",
            r.policy, r.trials, r.seed_base, r.max_recounts, r.timing.wall_s, r.timing.jobs, r.timing.env_steps_per_s
        );
    }
    let header: String = scenarios
        .iter()
        .map(|(_, d, set)| {
            format!(" {d}{} S.R. % | C.T. s |", if *set == ScenarioSet::Unseen { " (unseen)" } else { "" })
        })
        .collect();
    for density in Density::ALL {
        if !sets.iter().any(|r| r.cells.iter().any(|c| c.density == density)) {
            continue;
        }
        let _ = writeln!(out, "\n**{} traffic**\n\n| policy |{header}", density.name());
        let _ = writeln!(out, "|---|{}", "---:|---:|".repeat(scenarios.len()));
        for r in sets {
            let mut row = format!("| {} |", r.policy);
            for (name, ..) in &scenarios {
                match r.cells.iter().find(|c| c.scenario == *name && c.density == density) {
                    Some(c) => {
                        let ct = c.completion_mean_s.map_or("–".into(), |m| format!("{m:.2}"));
                        let _ = write!(row, " {:.2} | {ct} |", c.success_rate);
                    }
                    None => row.push_str(" – | – |"),
                }
            }
            let _ = writeln!(out, "{row}");
        }
    }
    let _ = writeln!(
        out,
        "\n**Per cell**: C.T. mean ± std over successes; failures split by kind; recounted = timeouts rerun with a fresh seed.\n"
    );
    let _ = writeln!(out, "| policy | scenario | traffic | trials | S.R. % | C.T. s | collisions | timeouts | errors | unstarted | recounted | mean reward |");
    let _ = writeln!(out, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in sets {
        for c in &r.cells {
            let ct = match (c.completion_mean_s, c.completion_std_s) {
                (Some(m), Some(s)) => format!("{m:.2} ± {s:.2}"),
                _ => "–".into(),
            };
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {:.2} | {ct} | {} | {} | {} | {} | {} | {:.2} |",
                r.policy,
                c.display,
                c.density.name(),
                c.trials,
                c.success_rate,
                c.collisions,
                c.timeouts,
                c.errors,
                c.unstarted,
                c.recounted,
                c.reward_mean
            );
        }
    }
    let _ = first;
    out
}
