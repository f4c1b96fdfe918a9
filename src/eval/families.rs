//! Per-family reporting for generated catalogs (`dqgat nets generate`): hundreds of scenarios do
//! not fit the paper's Table I, so the cells of generated scenarios are pooled per family ×
//! density (every trial of every scenario of the family counts once), with the scenario of
//! lowest S.R. named, because that is where a policy breaks. Hand-written scenarios keep their
//! Table I columns; results with none generated show no family table.

use super::results::{CellSummary, EvalResults};
use crate::scenario::generate::Family;
use crate::scenario::Density;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Above this many scenarios (all result sets together, some generated), the S.R.–C.T. plot draws
/// one point per family × density, and the table printed to stdout leaves out the generated
/// scenarios' per-cell rows (results.md and results.csv keep them).
pub const MANY_SCENARIOS: usize = 12;

/// The pooled cells of one family at one density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FamilySummary {
    /// The family (`t`, `roundabout`, …).
    pub family: Family,
    /// Regular or dense traffic.
    pub density: Density,
    /// Scenarios of the family evaluated at this density.
    pub scenarios: u32,
    /// Trials over all of them.
    pub trials: u32,
    /// Trials whose ego reached its goal.
    pub successes: u32,
    /// Trials whose ego collided.
    pub collisions: u32,
    /// Trials still timed out after every recount.
    pub timeouts: u32,
    /// Trials whose ego left the simulation otherwise.
    pub errors: u32,
    /// Trials no seed let the ego into.
    pub unstarted: u32,
    /// Jammed timeouts rerun with a fresh seed.
    pub recounted: u32,
    /// S.R., %: successes / trials.
    pub sr: f64,
    /// C.T.: mean completion time over every success of the family, s.
    pub ct_s: Option<f64>,
    /// Population standard deviation of those completion times, s.
    pub ct_std_s: Option<f64>,
    /// Collisions / trials, %.
    pub collision_rate: f64,
    /// Final timeouts / trials, %.
    pub timeout_rate: f64,
    /// Mean discounted return over every trial (None when a cell predates the audit).
    pub return_mean: Option<f64>,
    /// The scenario of lowest S.R. (the first by name among ties).
    pub worst_scenario: String,
    /// Its S.R., %.
    pub worst_sr: f64,
}

/// One summary per family × density of the generated cells among `cells`, in family order and
/// then regular before dense; none when no cell is generated.
pub fn of<'a>(cells: impl IntoIterator<Item = &'a CellSummary>) -> Vec<FamilySummary> {
    let mut groups: BTreeMap<(Family, Density), Vec<&CellSummary>> = BTreeMap::new();
    for c in cells {
        if let Some(family) = c.family {
            groups.entry((family, c.density)).or_default().push(c);
        }
    }
    groups.into_iter().map(|((family, density), cs)| pool(family, density, &cs)).collect()
}

fn pool(family: Family, density: Density, cs: &[&CellSummary]) -> FamilySummary {
    let sum = |f: fn(&CellSummary) -> u32| cs.iter().map(|c| f(c)).sum::<u32>();
    let (trials, successes) = (sum(|c| c.trials), sum(|c| c.successes));
    let pct = |k: u32| if trials == 0 { 0.0 } else { 100.0 * k as f64 / trials as f64 };
    // Completion times pooled from each cell's mean and population std over its successes:
    // Σ n·m / N, and E[x²] − mean² with E[x²] = Σ n·(s² + m²) / N.
    let timed: Vec<(f64, f64, f64)> = cs
        .iter()
        .filter(|c| c.successes > 0)
        .filter_map(|c| Some((c.successes as f64, c.completion_mean_s?, c.completion_std_s.unwrap_or(0.0))))
        .collect();
    let n: f64 = timed.iter().map(|t| t.0).sum();
    let (ct_s, ct_std_s) = if n > 0.0 {
        let mean = timed.iter().map(|(k, m, _)| k * m).sum::<f64>() / n;
        let square = timed.iter().map(|(k, m, s)| k * (s * s + m * m)).sum::<f64>() / n;
        (Some(mean), Some((square - mean * mean).max(0.0).sqrt()))
    } else {
        (None, None)
    };
    let return_mean = cs.iter().map(|c| c.return_mean.map(|r| r * c.trials as f64)).sum::<Option<f64>>().map(|total| {
        if trials == 0 {
            0.0
        } else {
            total / trials as f64
        }
    });
    let worst = cs
        .iter()
        .min_by(|a, b| a.success_rate.total_cmp(&b.success_rate).then_with(|| a.scenario.cmp(&b.scenario)))
        .expect("a family group has a cell");
    FamilySummary {
        family,
        density,
        scenarios: cs.len() as u32,
        trials,
        successes,
        collisions: sum(|c| c.collisions),
        timeouts: sum(|c| c.timeouts),
        errors: sum(|c| c.errors),
        unstarted: sum(|c| c.unstarted),
        recounted: sum(|c| c.recounted),
        sr: pct(successes),
        ct_s,
        ct_std_s,
        collision_rate: pct(sum(|c| c.collisions)),
        timeout_rate: pct(sum(|c| c.timeouts)),
        return_mean,
        worst_scenario: worst.scenario.clone(),
        worst_sr: worst.success_rate,
    }
}

/// Scenarios across all result sets, each counted once.
fn scenario_count(sets: &[EvalResults]) -> usize {
    let mut names: Vec<&str> = sets.iter().flat_map(|r| r.cells.iter().map(|c| c.scenario.as_str())).collect();
    names.sort_unstable();
    names.dedup();
    names.len()
}

/// Whether any result set holds a generated scenario.
pub fn any_generated(sets: &[EvalResults]) -> bool {
    sets.iter().any(|r| r.cells.iter().any(|c| c.family.is_some()))
}

/// Whether the results are too many scenarios to show one by one in a figure or on stdout: more
/// than [`MANY_SCENARIOS`], some of them generated.
pub fn many(sets: &[EvalResults]) -> bool {
    any_generated(sets) && scenario_count(sets) > MANY_SCENARIOS
}

/// The `**Per family**` table of results.md, one block of rows per result set (policies stacked,
/// as in the per-cell table); empty when no scenario is generated. Computed from the cells, so
/// that `--compare` shows it for folders written before `families` was in results.json.
pub fn markdown(sets: &[EvalResults]) -> String {
    let mut out = String::new();
    if !any_generated(sets) {
        return out;
    }
    let _ = writeln!(
        out,
        "\n**Per family** (generated scenarios): every trial of every scenario of the family at that density; C.T. mean ± std over its successes; worst = the scenario of lowest S.R.\n"
    );
    let _ = writeln!(out, "| policy | family | traffic | scenarios | trials | S.R. % | C.T. s | collisions % | timeouts % | errors | unstarted | recounted | discounted return | worst scenario (S.R. %) |");
    let _ = writeln!(out, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    for r in sets {
        for f in of(&r.cells) {
            let ct = match (f.ct_s, f.ct_std_s) {
                (Some(m), Some(s)) => format!("{m:.2} ± {s:.2}"),
                _ => "–".into(),
            };
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {:.2} | {ct} | {:.2} | {:.2} | {} | {} | {} | {} | {} ({:.2}) |",
                r.policy,
                f.family.name(),
                f.density.name(),
                f.scenarios,
                f.trials,
                f.sr,
                f.collision_rate,
                f.timeout_rate,
                f.errors,
                f.unstarted,
                f.recounted,
                f.return_mean.map_or("–".into(), |m| format!("{m:.2}")),
                f.worst_scenario,
                f.worst_sr
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::ScenarioSet;

    /// A cell of `trials` trials: `ok` successes taking `cts` s (one value per success), `crash`
    /// collisions, the rest timeouts.
    fn cell(name: &str, family: Option<Family>, density: Density, trials: u32, cts: &[f64], crash: u32) -> CellSummary {
        let ok = cts.len() as u32;
        let (mean, std) = super::super::results::mean_std(cts);
        CellSummary {
            scenario: name.into(),
            display: name.into(),
            set: ScenarioSet::Train,
            family,
            generation_seed: family.map(|_| 7),
            density,
            trials,
            successes: ok,
            collisions: crash,
            timeouts: trials - ok - crash,
            errors: 0,
            unstarted: 0,
            recounted: 1,
            success_rate: 100.0 * ok as f64 / trials as f64,
            completion_mean_s: mean,
            completion_std_s: std,
            reward_mean: 0.0,
            return_mean: Some(trials as f64),
            background_collision_trials: Some(0),
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn families_pool_every_trial_of_their_scenarios_per_density() {
        let (t, r) = (Some(Family::T), Some(Family::Roundabout));
        let cells = [
            cell("t-1", t, Density::Regular, 4, &[10.0, 12.0, 14.0], 1),
            cell("t-2", t, Density::Regular, 2, &[20.0], 0),
            cell("t-1", t, Density::Dense, 4, &[], 4),
            cell("t-2", t, Density::Dense, 2, &[30.0, 30.0], 0),
            cell("roundabout-1", r, Density::Regular, 3, &[5.0], 2),
            cell("roundabout-2", r, Density::Dense, 3, &[], 0),
            cell("t-left", None, Density::Regular, 10, &[1.0], 0),
        ];
        let fs = of(&cells);
        let keys: Vec<(&str, &str)> = fs.iter().map(|f| (f.family.name(), f.density.name())).collect();
        assert_eq!(keys, [("t", "regular"), ("t", "dense"), ("roundabout", "regular"), ("roundabout", "dense")]);
        let tr = &fs[0];
        assert_eq!(
            (tr.scenarios, tr.trials, tr.successes, tr.collisions, tr.timeouts, tr.recounted),
            (2, 6, 4, 1, 1, 2)
        );
        assert!(
            close(tr.sr, 400.0 / 6.0) && close(tr.collision_rate, 100.0 / 6.0) && close(tr.timeout_rate, 100.0 / 6.0)
        );
        // The mean and population std of 10, 12, 14 and 20, pooled from the cells' own.
        let (m, s) = super::super::results::mean_std(&[10.0, 12.0, 14.0, 20.0]);
        assert!(close(tr.ct_s.unwrap(), m.unwrap()) && close(tr.ct_std_s.unwrap(), s.unwrap()), "{tr:?}");
        assert!(close(tr.return_mean.unwrap(), (4.0 * 4.0 + 2.0 * 2.0) / 6.0), "{tr:?}");
        assert_eq!(tr.worst_scenario, "t-2", "50 % below 75 %");
        let td = &fs[1];
        assert_eq!((td.trials, td.successes, td.collisions, td.worst_scenario.as_str()), (6, 2, 4, "t-1"));
        assert!(close(td.ct_s.unwrap(), 30.0) && close(td.ct_std_s.unwrap(), 0.0) && close(td.worst_sr, 0.0));
        let rd = &fs[3];
        assert_eq!((rd.scenarios, rd.trials, rd.successes, rd.timeouts), (1, 3, 0, 3));
        assert_eq!((rd.ct_s, rd.ct_std_s), (None, None), "no success, no C.T.");
        // Ties go to the first scenario by name.
        let tie = [cell("t-9", t, Density::Regular, 2, &[], 0), cell("t-3", t, Density::Regular, 2, &[], 0)];
        assert_eq!(of(&tie)[0].worst_scenario, "t-3");
        let old = [CellSummary { return_mean: None, ..cells[0].clone() }, cells[1].clone()];
        assert_eq!(of(&old)[0].return_mean, None, "a cell from before the audit leaves the family's return unknown");
    }

    #[test]
    fn hand_written_cells_make_no_family_table() {
        let cells =
            [cell("t-left", None, Density::Regular, 3, &[9.0], 0), cell("t-left", None, Density::Dense, 3, &[], 1)];
        assert!(of(&cells).is_empty());
    }

    /// Results of `constant:40` on t-left (hand-written) and, as generated scenarios, copies of it
    /// named t-1, t-2 (family t) and roundabout-1 (family roundabout), both densities.
    fn mixed_results(generated: bool) -> EvalResults {
        use crate::env::{EnvConfig, Objective, Outcome};
        use crate::eval::{results::Timing, EvalPlan, TrialRecord};
        use crate::scenario::generate::Split;
        use crate::scenario::{Catalog, Origin};
        let cat = Catalog::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap();
        let base = cat.get("t-left").unwrap().clone();
        let copy = |name: &str, family: Family, seed: u64| {
            let mut s = base.clone();
            (s.name, s.display) = (name.into(), name.to_uppercase());
            s.generated = Some(Origin { family, seed, split: Split::Train });
            s
        };
        let mut scenarios = vec![base.clone()];
        if generated {
            scenarios.extend([
                copy("t-1", Family::T, 1),
                copy("t-2", Family::T, 2),
                copy("roundabout-1", Family::Roundabout, 1),
            ]);
        }
        let mut records = Vec::new();
        for s in &scenarios {
            for density in Density::ALL {
                for i in 0..2 {
                    let mut r = TrialRecord::new(&s.name, density, i);
                    // t-2 collides in every dense trial; everything else succeeds once in two.
                    let outcome = match (s.name.as_str(), density, i) {
                        ("t-2", Density::Dense, _) | (_, _, 1) => {
                            Outcome::Collision { other: "v".into(), kind: "k".into(), lane: "l".into() }
                        }
                        _ => Outcome::Success,
                    };
                    r.finish(&outcome, 10.0 + i as f64, 1.0, 100);
                    records.push(r);
                }
            }
        }
        let plan = EvalPlan {
            policy: crate::policy::PolicySpec::Constant(40.0),
            scenarios,
            densities: Density::ALL.to_vec(),
            trials: 2,
            seed_base: 1,
            max_recounts: 5,
            jobs: 1,
            env: EnvConfig::default(),
            objective: Objective::default(),
            objective_from: "a test".into(),
            progress: false,
            name: None,
        };
        let timing = Timing { wall_s: 1.0, jobs: 1, env_steps: 1, env_steps_per_s: 1.0, backend: Default::default() };
        EvalResults::new(&plan, records, timing)
    }

    #[test]
    fn results_carry_each_cells_family_and_a_family_table() {
        let r = mixed_results(true);
        let keys: Vec<_> =
            r.families.iter().map(|f| (f.family, f.density, f.scenarios, f.trials, f.successes)).collect();
        assert_eq!(
            keys,
            [
                (Family::T, Density::Regular, 2, 4, 2),
                (Family::T, Density::Dense, 2, 4, 1),
                (Family::Roundabout, Density::Regular, 1, 2, 1),
                (Family::Roundabout, Density::Dense, 1, 2, 1),
            ]
        );
        assert_eq!(
            (r.families[1].collisions, r.families[1].worst_scenario.as_str(), r.families[1].worst_sr),
            (3, "t-2", 0.0)
        );
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["families"][0]["family"], "t");
        assert_eq!(json["families"][0]["sr"], 50.0);
        assert_eq!(
            (&json["cells"][0]["family"], &json["cells"][0]["generation_seed"]),
            (&serde_json::Value::Null, &serde_json::Value::Null)
        );
        assert_eq!(
            (&json["cells"][2]["family"], &json["cells"][4]["generation_seed"]),
            (&serde_json::json!("t"), &serde_json::json!(2))
        );
        let back: EvalResults = serde_json::from_value(json).unwrap();
        assert_eq!(back, r);

        let csv = super::super::results::cells_csv(std::slice::from_ref(&r));
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("policy,scenario,set,family,generation_seed,density,"), "{csv}");
        assert!(
            lines[1].starts_with("constant:40,t-left,train,,,regular,")
                && lines[5].starts_with("constant:40,t-2,train,t,2,regular,"),
            "{csv}"
        );
        let columns = lines[0].split(',').count();
        assert!(lines.iter().all(|l| l.split(',').count() == columns), "{csv}");

        let md = super::super::results::markdown(std::slice::from_ref(&r));
        assert!(
            md.contains("| policy | T-Left S.R. % | C.T. s |\n"),
            "Table I keeps the hand-written scenario only: {md}"
        );
        assert!(
            md.contains("| constant:40 | t | regular | 2 | 4 | 50.00 | 10.00 ± 0.00 | 50.00 | 0.00 | 0 | 0 | 0 |"),
            "{md}"
        );
        assert!(
            md.contains("| constant:40 | t | dense | 2 | 4 | 25.00 | 10.00 ± 0.00 | 75.00 | 0.00 | 0 | 0 | 0 |"),
            "{md}"
        );
        assert!(
            md.contains("| t-2 (0.00) |") && md.contains("| constant:40 | roundabout | dense | 1 | 2 | 50.00 |"),
            "{md}"
        );
        assert!(md.contains("| constant:40 | T-2 | dense | 2 | 0.00 |"), "results.md keeps every cell: {md}");
        assert_eq!(super::super::results::summary(std::slice::from_ref(&r)), md, "4 scenarios are not many");
        // Two policies stack their family rows, as their per-cell rows.
        let mut other = r.clone();
        other.policy = "other".into();
        let both = super::super::results::markdown(&[r, other]);
        assert_eq!(both.matches(" | t | regular | 2 | 4 |").count(), 2, "{both}");
        assert!(both.contains("| other | roundabout | dense |"), "{both}");
    }

    #[test]
    fn hand_written_results_have_no_family_table_and_print_all() {
        let r = mixed_results(false);
        assert!(r.families.is_empty());
        let md = super::super::results::markdown(std::slice::from_ref(&r));
        assert!(!md.contains("Per family") && md.contains("**regular traffic**"), "{md}");
        assert_eq!(super::super::results::summary(std::slice::from_ref(&r)), md);
        let csv = super::super::results::cells_csv(std::slice::from_ref(&r));
        assert!(csv.lines().nth(1).unwrap().starts_with("constant:40,t-left,train,,,regular,"), "{csv}");
        // Results written before families and each cell's family still load.
        let mut json = serde_json::to_value(&r).unwrap();
        json.as_object_mut().unwrap().remove("families");
        for c in json["cells"].as_array_mut().unwrap() {
            let c = c.as_object_mut().unwrap();
            c.remove("family");
            c.remove("generation_seed");
        }
        let old: EvalResults = serde_json::from_value(json).unwrap();
        assert_eq!(old, r);
    }

    #[test]
    fn many_generated_scenarios_print_per_family_only() {
        let mut r = mixed_results(true);
        let template = r.cells.iter().find(|c| c.scenario == "t-1").unwrap().clone();
        for k in 3..=MANY_SCENARIOS as u64 {
            let name = format!("t-{k}");
            r.cells.push(CellSummary {
                scenario: name.clone(),
                display: name,
                generation_seed: Some(k),
                ..template.clone()
            });
        }
        assert!(many(std::slice::from_ref(&r)));
        let md = super::super::results::markdown(std::slice::from_ref(&r));
        let out = super::super::results::summary(std::slice::from_ref(&r));
        assert!(
            md.contains("| constant:40 | T-2 | dense |") && !out.contains("| constant:40 | T-2 | dense |"),
            "{out}"
        );
        assert!(
            out.contains("| constant:40 | T-Left | dense |") && out.contains("| constant:40 | t | regular | 12 |"),
            "{out}"
        );
        assert!(
            out.contains("(16 cells of generated scenarios left out here: results.md and results.csv list every cell)"),
            "{out}"
        );
        let points = super::super::plot::family_points(std::slice::from_ref(&r), ScenarioSet::Train);
        let keys: Vec<_> = points.iter().map(|p| (p.summary.family, p.summary.density, p.summary.scenarios)).collect();
        assert_eq!(keys.len(), 4, "one point per family and density: {keys:?}");
        let set = super::super::plot::set_points(std::slice::from_ref(&r), ScenarioSet::Train);
        assert_eq!((set.len(), set[0].sr.0), (1, 50.0), "the set point is T-Left's alone: {set:?}");
        assert!(super::super::plot::family_points(&[mixed_results(true)], ScenarioSet::Train).is_empty());
    }
}
