//! Trial records, per-cell summaries (scenario × density) and the files they are written to.
//! Everything except `timing` is a function of the plan's arguments alone. Fields added since the
//! first format default when absent, so that `--compare` still reads older folders.

use super::families::{self, FamilySummary};
use super::{EvalError, EvalPlan};
use crate::env::{Objective, Outcome, OutcomeKind};
use crate::policy::PolicySpec;
use crate::scenario::generate::Family;
use crate::scenario::{Density, Scenario, ScenarioSet};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One trial's final episode (after recounts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// The scenario's name.
    pub scenario: String,
    /// Regular or dense traffic.
    pub density: Density,
    /// The trial's index within its cell, from 0.
    pub trial: u32,
    /// The seed of the episode that counted.
    pub seed: u64,
    /// Episodes started (1 + recounts + failed insertions).
    pub attempts: u32,
    /// Jammed timeouts rerun with a fresh seed.
    pub recounted: u32,
    /// Seeds whose ego SUMO could not insert (its start blocked).
    pub not_inserted: u32,
    /// Success, collision, timeout (a jam that outlived its recounts included: the detail says
    /// so), error, or unstarted (no seed let the ego in; also a trial not run yet).
    pub outcome: OutcomeKind,
    /// Time from the ego's appearance to its goal, s (successes only).
    pub completion_s: Option<f64>,
    /// Undiscounted sum of the counted episode's step rewards.
    pub reward: f64,
    /// 0.1 s steps of the counted episode.
    pub steps: u32,
    /// Σ_j γ^j R_j of the counted episode under the plan's objective (0 when none ran).
    #[serde(default)]
    pub discounted_return: f64,
    /// The vehicle hit, or SUMO's reason for an error.
    pub detail: String,
    /// Background vehicles in collisions among themselves during the counted episode (SUMO's own
    /// drivers, the ego not involved; docs/SCENARIOS.md gives the rate).
    #[serde(default)]
    pub background_collisions: u32,
}

impl TrialRecord {
    /// A trial not run yet: no attempts, no episode ([`OutcomeKind::Unstarted`]).
    pub fn new(scenario: &str, density: Density, trial: u32) -> Self {
        Self {
            scenario: scenario.into(),
            density,
            trial,
            seed: 0,
            attempts: 0,
            recounted: 0,
            not_inserted: 0,
            outcome: OutcomeKind::Unstarted,
            completion_s: None,
            reward: 0.0,
            steps: 0,
            discounted_return: 0.0,
            detail: String::new(),
            background_collisions: 0,
        }
    }

    /// Records how the counted episode ended: outcome and detail, completion time (successes, rounded
    /// to the 0.1 s step), reward and steps.
    pub fn finish(&mut self, outcome: &Outcome, elapsed_s: f64, reward: f64, steps: u32) {
        self.detail = match outcome {
            Outcome::Success => String::new(),
            Outcome::Collision { other, kind, lane } => format!("{other} ({kind} on {lane})"),
            Outcome::Timeout { jammed: true } => "jammed: queued behind a standing vehicle".into(),
            Outcome::Timeout { jammed: false } => "froze: nothing stood ahead of the ego".into(),
            Outcome::Error { reason } => reason.clone(),
        };
        self.outcome = outcome.kind().counted();
        // Rounded to the 0.1 s step so that the figure is exact whatever float noise accumulated.
        self.completion_s = (self.outcome == OutcomeKind::Success).then_some((elapsed_s * 10.0).round() / 10.0);
        self.reward = reward;
        self.steps = steps;
    }
}

/// One scenario × density cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSummary {
    /// The scenario's name.
    pub scenario: String,
    /// The scenario's name in tables and plots.
    pub display: String,
    /// Training or unseen set.
    pub set: ScenarioSet,
    /// A generated scenario's family (None: written by hand, or results older than this field).
    #[serde(default)]
    pub family: Option<Family>,
    /// A generated scenario's generation seed (`dqgat nets generate --seed`).
    #[serde(default)]
    pub generation_seed: Option<u64>,
    /// Regular or dense traffic.
    pub density: Density,
    /// Trials in the cell.
    pub trials: u32,
    /// Trials whose ego reached its goal.
    pub successes: u32,
    /// Trials whose ego collided.
    pub collisions: u32,
    /// Trials still timed out after every recount.
    pub timeouts: u32,
    /// Trials whose ego left the simulation otherwise (teleported, removed).
    pub errors: u32,
    /// Trials no seed let the ego into (its start blocked every time).
    pub unstarted: u32,
    /// Timeouts rerun with a fresh seed (the paper's recounts).
    pub recounted: u32,
    /// S.R., %.
    pub success_rate: f64,
    /// C.T.: mean and standard deviation over successful trials, s.
    pub completion_mean_s: Option<f64>,
    /// Population standard deviation of the completion time over successful trials, s.
    pub completion_std_s: Option<f64>,
    /// Mean undiscounted episode reward over every trial of the cell.
    pub reward_mean: f64,
    /// Mean discounted return under the objective, over every trial of the cell whatever its
    /// outcome (what the objective's learner maximises). None in results older than the audit.
    #[serde(default)]
    pub return_mean: Option<f64>,
    /// Trials whose counted episode saw background vehicles collide among themselves (None in
    /// results older than this field).
    #[serde(default)]
    pub background_collision_trials: Option<u32>,
}

impl CellSummary {
    /// The summary of `records`' trials in scenario `s` at `density`.
    pub fn of(s: &Scenario, density: Density, records: &[TrialRecord]) -> CellSummary {
        let rs: Vec<&TrialRecord> = records.iter().filter(|r| r.scenario == s.name && r.density == density).collect();
        let count = |o: OutcomeKind| rs.iter().filter(|r| r.outcome == o).count() as u32;
        let cts: Vec<f64> = rs.iter().filter_map(|r| r.completion_s).collect();
        let (completion_mean_s, completion_std_s) = mean_std(&cts);
        let n = rs.len().max(1) as f64;
        CellSummary {
            scenario: s.name.clone(),
            display: s.display.clone(),
            set: s.set,
            family: s.generated.as_ref().map(|o| o.family),
            generation_seed: s.generated.as_ref().map(|o| o.seed),
            density,
            trials: rs.len() as u32,
            successes: count(OutcomeKind::Success),
            collisions: count(OutcomeKind::Collision),
            timeouts: count(OutcomeKind::Timeout),
            errors: count(OutcomeKind::Error),
            unstarted: count(OutcomeKind::Unstarted),
            recounted: rs.iter().map(|r| r.recounted).sum(),
            success_rate: 100.0 * count(OutcomeKind::Success) as f64 / n,
            completion_mean_s,
            completion_std_s,
            reward_mean: rs.iter().map(|r| r.reward).sum::<f64>() / n,
            return_mean: Some(rs.iter().map(|r| r.discounted_return).sum::<f64>() / n),
            background_collision_trials: Some(rs.iter().filter(|r| r.background_collisions > 0).count() as u32),
        }
    }
}

/// Wall-clock facts: the only part of the results that varies between identical runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall-clock time of the whole evaluation, s.
    pub wall_s: f64,
    /// Worker threads (`--jobs`), each with its own SUMO.
    pub jobs: usize,
    /// Env steps of every episode run, recounted ones included.
    pub env_steps: u64,
    /// Env steps per wall-clock second, all workers together.
    pub env_steps_per_s: f64,
    /// Which SUMO backend ran the trials (`traci`, `libsumo`); results older than the libsumo
    /// backend ran on TraCI.
    #[serde(default)]
    pub backend: crate::sim::Backend,
}

/// Everything `dqgat eval` measured, as written to `results.json`: the plan's settings, per-cell
/// summaries, every trial and the timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalResults {
    /// Version of this layout (1).
    pub format: u32,
    /// The policy, as on the command line (`fsm-ttc`, `constant:40`, `dqgat`, ...).
    pub policy: String,
    /// The policy's settings (FSM-TTC thresholds, model path), as JSON.
    pub policy_config: serde_json::Value,
    /// Trials per scenario and density.
    pub trials: u32,
    /// Seed of the first trial's first attempt (`--seed-base`).
    pub seed_base: u64,
    /// Most reruns of a jammed trial with a fresh seed (`--max-recounts`).
    pub max_recounts: u32,
    /// Whether every seed lies in the evaluation range (else: a tuning run on training seeds).
    pub evaluation_seeds: bool,
    /// The training objective of the `discounted_return`s (None in results older than the audit).
    #[serde(default)]
    pub objective: Option<Objective>,
    /// Where it came from: a config file or the paper's MDP.
    #[serde(default)]
    pub objective_from: String,
    /// The dqgat version that ran the trials.
    pub dqgat_version: String,
    /// The SUMO that ran the trials (`1.15.0`, `1.28.0`; empty in results older than this field).
    #[serde(default)]
    pub sumo_version: String,
    /// One summary per scenario × density, in plan order.
    pub cells: Vec<CellSummary>,
    /// The generated scenarios' cells pooled per family × density (empty when none is generated,
    /// and in results older than this field).
    #[serde(default)]
    pub families: Vec<FamilySummary>,
    /// Every trial, sorted by scenario, density and trial.
    pub records: Vec<TrialRecord>,
    /// Wall-clock facts (the only part that varies between identical runs).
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
    /// The results of `plan` from its trials' records: sorts them and summarises each cell.
    pub fn new(plan: &EvalPlan, mut records: Vec<TrialRecord>, timing: Timing) -> Self {
        records.sort_by(|a, b| (&a.scenario, a.density, a.trial).cmp(&(&b.scenario, b.density, b.trial)));
        let cells: Vec<CellSummary> = plan
            .scenarios
            .iter()
            .flat_map(|s| plan.densities.iter().map(move |&density| (s, density)))
            .map(|(s, density)| CellSummary::of(s, density, &records))
            .collect();
        let families = families::of(&cells);
        EvalResults {
            format: 1,
            policy: plan.policy_name(),
            policy_config: policy_config(&plan.policy),
            trials: plan.trials,
            seed_base: plan.seed_base,
            max_recounts: plan.max_recounts,
            evaluation_seeds: plan.uses_evaluation_seeds(),
            objective: Some(plan.objective.clone()),
            objective_from: plan.objective_from.clone(),
            dqgat_version: env!("CARGO_PKG_VERSION").into(),
            sumo_version: crate::traci::install::current_sumo_version().unwrap_or_default(),
            cells,
            families,
            records,
            timing,
        }
    }

    /// Reads `results.json` from a `dqgat eval --out` folder.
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
            "policy,scenario,density,trial,seed,attempts,recounted,not_inserted,outcome,completion_s,reward,steps,detail,discounted_return,background_collisions\n",
        );
        for r in &self.records {
            let ct = r.completion_s.map_or(String::new(), |c| format!("{c:.1}"));
            out += &crate::csv_line::line([
                self.policy.clone(),
                r.scenario.clone(),
                r.density.name().to_string(),
                r.trial.to_string(),
                r.seed.to_string(),
                r.attempts.to_string(),
                r.recounted.to_string(),
                r.not_inserted.to_string(),
                r.outcome.to_string(),
                ct,
                format!("{:.4}", r.reward),
                r.steps.to_string(),
                r.detail.clone(),
                format!("{:.4}", r.discounted_return),
                r.background_collisions.to_string(),
            ]);
        }
        out
    }
}

/// A policy's settings as results record them (FSM-TTC's thresholds, a model's folder and precision).
pub(crate) fn policy_config(policy: &PolicySpec) -> serde_json::Value {
    match policy {
        PolicySpec::FsmTtc(c) => serde_json::to_value(c).unwrap_or_default(),
        PolicySpec::Dqgat { model, precision } => {
            serde_json::json!({ "model": model.display().to_string(), "precision": precision })
        }
        _ => serde_json::Value::Null,
    }
}

/// Writes `text` to `path` so that a reader sees the old file or the whole new one ([`crate::atomic::write`]).
pub fn write_atomically(path: &Path, text: &str) -> Result<(), EvalError> {
    crate::atomic::write(path, text.as_bytes()).map_err(|source| EvalError::Io { path: path.to_path_buf(), source })
}

/// Every cell of every result set, one row each.
pub fn cells_csv(sets: &[EvalResults]) -> String {
    let mut out = String::from("policy,scenario,set,family,generation_seed,density,trials,success_rate,completion_mean_s,completion_std_s,successes,collisions,timeouts,errors,unstarted,recounted,reward_mean,return_mean,background_collision_trials\n");
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.3}"));
    for r in sets {
        for c in &r.cells {
            out += &crate::csv_line::line([
                r.policy.clone(),
                c.scenario.clone(),
                c.set.to_string(),
                c.family.map_or("", Family::name).to_string(),
                c.generation_seed.map_or(String::new(), |n| n.to_string()),
                c.density.name().to_string(),
                c.trials.to_string(),
                format!("{:.2}", c.success_rate),
                opt(c.completion_mean_s),
                opt(c.completion_std_s),
                c.successes.to_string(),
                c.collisions.to_string(),
                c.timeouts.to_string(),
                c.errors.to_string(),
                c.unstarted.to_string(),
                c.recounted.to_string(),
                format!("{:.3}", c.reward_mean),
                opt(c.return_mean),
                c.background_collision_trials.map_or(String::new(), |n| n.to_string()),
            ]);
        }
    }
    out
}

/// results.md: the paper's Table I layout for the hand-written scenarios (scenarios across, S.R. %
/// and C.T. s per scenario, a regular and a dense block, one row per policy), the generated ones
/// per family ([`families::markdown`]), then the details per cell.
pub fn markdown(sets: &[EvalResults]) -> String {
    render(sets, true)
}

/// What `dqgat eval` prints: [`markdown`], less the generated scenarios' per-cell rows when there
/// are too many scenarios to read one by one ([`families::many`]).
pub fn summary(sets: &[EvalResults]) -> String {
    render(sets, !families::many(sets))
}

fn render(sets: &[EvalResults], every_cell: bool) -> String {
    let mut out = String::new();
    let Some(first) = sets.first() else { return out };
    let scenarios: Vec<(&str, &str, ScenarioSet)> = {
        let mut v: Vec<(&str, &str, ScenarioSet)> = Vec::new();
        for c in sets.iter().flat_map(|r| &r.cells).filter(|c| c.family.is_none()) {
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
            "- `{}`: {} trials per cell, seeds from {} ({seeds}), timeouts recounted up to {} times; {:.0} s wall on {} jobs, {:.0} env steps/s{}",
            r.policy, r.trials, r.seed_base, r.max_recounts, r.timing.wall_s, r.timing.jobs, r.timing.env_steps_per_s,
            match r.sumo_version.as_str() { "" => String::new(), v => format!(", SUMO {v}") }
        );
        if let Some(o) = &r.objective {
            let _ = writeln!(out, "  - discounted return under {}", describe(o, &r.objective_from));
        }
    }
    let header: String = scenarios
        .iter()
        .map(|(_, d, set)| {
            format!(" {d}{} S.R. % | C.T. s |", if *set == ScenarioSet::Unseen { " (unseen)" } else { "" })
        })
        .collect();
    for density in Density::ALL {
        if !sets.iter().any(|r| r.cells.iter().any(|c| c.density == density && c.family.is_none())) {
            continue;
        }
        let _ = writeln!(out, "\n**{} traffic**\n\n| policy |{header}", density.name());
        let _ = writeln!(out, "|---|{}", "---:|---:|".repeat(scenarios.len()));
        // A policy run on generated scenarios alone has no Table I row.
        for r in sets.iter().filter(|r| r.cells.iter().any(|c| c.family.is_none())) {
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
    out.push_str(&families::markdown(sets));
    let _ = writeln!(
        out,
        "\n**Per cell**: C.T. mean ± std over successes; failures split by kind; recounted = timeouts rerun with a fresh seed; discounted return = mean over every trial of Σ γ^j R_j under the objective above; bg. collisions = trials in which background vehicles collided among themselves (SUMO's drivers, not the ego).\n"
    );
    let _ = writeln!(out, "| policy | scenario | traffic | trials | S.R. % | C.T. s | collisions | timeouts | errors | unstarted | recounted | mean reward | discounted return | bg. collisions |");
    let _ = writeln!(out, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut left_out = 0;
    for r in sets {
        for c in &r.cells {
            if !every_cell && c.family.is_some() {
                left_out += 1;
                continue;
            }
            let ct = match (c.completion_mean_s, c.completion_std_s) {
                (Some(m), Some(s)) => format!("{m:.2} ± {s:.2}"),
                _ => "–".into(),
            };
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {:.2} | {ct} | {} | {} | {} | {} | {} | {:.2} | {} | {} |",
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
                c.reward_mean,
                c.return_mean.map_or("–".into(), |m| format!("{m:.2}")),
                c.background_collision_trials.map_or("–".into(), |n| n.to_string())
            );
        }
    }
    if left_out > 0 {
        let _ = writeln!(
            out,
            "\n({left_out} cells of generated scenarios left out here: results.md and results.csv list every cell)"
        );
    }
    let _ = first;
    out
}

/// An objective in one line: its source, γ, the decision interval and the reward terms.
fn describe(o: &Objective, from: &str) -> String {
    let r = &o.reward;
    format!(
        "{from}: γ {} per decision of {} × 0.1 s; reward {} on a collision, {} per km/h per step, {} on success, a time price of {} per s",
        o.gamma, o.decision_steps, r.collision, r.per_kmh, r.success, r.per_second
    )
}

/// A small plan for unit tests of the results and the progress file.
#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;
    use crate::env::EnvConfig;
    use crate::scenario::Catalog;

    /// Constant 40 km/h on T-Left, both densities, 3 trials from seed 1.
    pub(crate) fn plan(objective: Objective) -> EvalPlan {
        let cat = Catalog::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap();
        EvalPlan {
            policy: PolicySpec::Constant(40.0),
            scenarios: vec![cat.get("t-left").unwrap().clone()],
            densities: Density::ALL.to_vec(),
            trials: 3,
            seed_base: 1,
            max_recounts: 5,
            jobs: 1,
            env: EnvConfig::default(),
            objective,
            objective_from: "a test".into(),
            progress: false,
            name: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::plan;
    use super::*;
    use crate::env::{EgoStep, RewardConfig};

    /// A trial whose counted episode drove at `kmh` each step and ended with `outcome`, as
    /// `run::trial` scores it.
    fn trial(o: &Objective, density: Density, i: u32, kmh: &[f64], outcome: Outcome) -> TrialRecord {
        let mut r = TrialRecord::new("t-left", density, i);
        let steps: Vec<EgoStep> = kmh.iter().map(|v| EgoStep { speed_mps: v / 3.6, in_junction: false }).collect();
        r.finish(&outcome, steps.len() as f64 * 0.1, 0.0, steps.len() as u32);
        r.discounted_return = o.episode_return(&steps, &outcome);
        r
    }

    fn crash() -> Outcome {
        Outcome::Collision { other: "v".into(), kind: "collision".into(), lane: "l".into() }
    }

    /// The paper's reward with γ = 0.5, so the returns are easy to compute by hand.
    fn halving() -> Objective {
        Objective { reward: RewardConfig::default(), gamma: 0.5, decision_steps: 1 }
    }

    fn results(o: &Objective) -> EvalResults {
        let records = vec![
            trial(o, Density::Regular, 0, &[40.0, 40.0, 20.0], Outcome::Success),
            trial(o, Density::Regular, 1, &[40.0, 40.0], crash()),
            TrialRecord { outcome: OutcomeKind::Unstarted, ..TrialRecord::new("t-left", Density::Regular, 2) },
            trial(o, Density::Dense, 0, &[20.0, 20.0], Outcome::Timeout { jammed: false }),
        ];
        let timing = Timing { wall_s: 1.0, jobs: 1, env_steps: 7, env_steps_per_s: 7.0, backend: Default::default() };
        EvalResults::new(&plan(o.clone()), records, timing)
    }

    #[test]
    fn trial_returns_are_the_discounted_sums_of_their_steps() {
        let r = results(&halving());
        let g: Vec<f64> = r.records.iter().map(|t| t.discounted_return).collect();
        // 1 + 0.5·1 + 0.25·0.5; 1 + 0.5·(−50); nothing ran; 0.5 + 0.5·0.5.
        for (got, want) in g.iter().zip([1.625, -24.0, 0.0, 0.75]) {
            assert!((got - want).abs() < 1e-12, "{g:?}");
        }
        // Decisions of 2 steps, a price on time and a success bonus: (0.9 + 0.9) + 0.5·(0.9 + 10).
        let reward = RewardConfig { success: 10.0, per_second: 1.0, ..RewardConfig::default() };
        let o = Objective { reward, gamma: 0.5, decision_steps: 2 };
        let t = trial(&o, Density::Regular, 0, &[40.0, 40.0, 40.0], Outcome::Success);
        assert!((t.discounted_return - 7.25).abs() < 1e-12, "{t:?}");
    }

    #[test]
    fn a_cells_return_mean_is_the_mean_of_its_trials_whatever_their_outcome() {
        let r = results(&halving());
        let regular = (1.625 - 24.0 + 0.0) / 3.0;
        assert!((r.cells[0].return_mean.unwrap() - regular).abs() < 1e-12, "{:?}", r.cells[0]);
        assert!((r.cells[1].return_mean.unwrap() - 0.75).abs() < 1e-12, "{:?}", r.cells[1]);
        assert_eq!(r.objective, Some(halving()));
        let csv = cells_csv(std::slice::from_ref(&r));
        assert!(csv.lines().next().unwrap().ends_with(",reward_mean,return_mean,background_collision_trials"), "{csv}");
        assert!(csv.lines().nth(1).unwrap().ends_with(",-7.458,0"), "{csv}");
        let md = markdown(std::slice::from_ref(&r));
        assert!(md.contains("| mean reward | discounted return |") && md.contains("| -7.46 |"), "{md}");
        assert!(md.contains("discounted return under a test: γ 0.5 per decision of 1 × 0.1 s"), "{md}");
        let trials = r.trials_csv();
        assert!(trials.lines().nth(1).unwrap().ends_with(",1.6250,0"), "{trials}");
    }

    #[test]
    fn a_detail_with_quotes_and_commas_reads_back_whole_from_trials_csv() {
        // trials.csv used to turn a detail's quotes into apostrophes to keep its hand-made quoting whole.
        let mut r = results(&halving());
        let detail = "v.1 (collision on \"in1_0\", lane 0, rear-end)";
        r.records[1].detail = detail.into();
        let text = r.trials_csv();
        let rows = crate::csv_line::rows(&text);
        assert_eq!(rows.len(), 1 + r.records.len(), "{text}");
        let header = rows[0].1.as_ref().unwrap();
        let column = header.iter().position(|h| h == "detail").unwrap();
        let row = rows[2].1.as_ref().unwrap();
        assert_eq!((row.len(), &row[column]), (header.len(), detail), "{text}");
    }

    #[test]
    fn results_from_before_the_audit_still_load_and_show_no_return() {
        let mut json = serde_json::to_value(results(&halving())).unwrap();
        let obj = json.as_object_mut().unwrap();
        obj.remove("objective");
        obj.remove("objective_from");
        for key in ["cells", "records"] {
            for item in obj[key].as_array_mut().unwrap() {
                let item = item.as_object_mut().unwrap();
                for field in
                    ["return_mean", "discounted_return", "background_collision_trials", "background_collisions"]
                {
                    item.remove(field);
                }
            }
        }
        let old: EvalResults = serde_json::from_value(json).unwrap();
        assert_eq!((old.objective.as_ref(), old.cells[0].return_mean), (None, None));
        assert_eq!(old.cells[0].background_collision_trials, None);
        assert!(cells_csv(std::slice::from_ref(&old)).lines().nth(1).unwrap().ends_with(','));
        let md = markdown(&[old, results(&halving())]);
        assert!(md.contains("| 0.00 | – |") && md.contains("| -7.46 |"), "{md}");
        assert_eq!(md.matches("discounted return under").count(), 1, "{md}");
    }
}
