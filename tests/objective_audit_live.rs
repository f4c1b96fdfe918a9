//! The objective audit on live SUMO (issue 14): each cell's mean discounted return under a
//! training config's MDP, computed from the rewards the trials received. Under the default
//! config FSM-TTC's return beats constant 40 km/h's in every training cell (the objective prefers
//! the safe driver), and the paper's config gives the paper's returns. The audit's arithmetic does
//! not depend on the SUMO version, so tests/sumo_1_28.rs leaves this suite out.

#[path = "common/eval_plan.rs"]
mod eval_plan;

use dqgat::env::{FsmTtcConfig, Objective, OutcomeKind};
use dqgat::eval;
use dqgat::policy::PolicySpec;
use dqgat::scenario::Density;
use eval_plan::{objective_of, plan};

const TRAINING: [&str; 4] = ["int-cross", "int-left", "t-left", "t-merge"];

/// Each cell's mean discounted return of `policy` under `objective`, on training seeds from 1
/// (`--tuning`), both densities; checks that a cell's mean is its trials'.
fn returns_per_cell(policy: PolicySpec, objective: &Objective, scenarios: &[&str], trials: u32) -> Vec<(String, f64)> {
    let mut p = plan(policy, scenarios, &Density::ALL, trials, 1);
    (p.objective, p.objective_from) = (objective.clone(), "a test objective".into());
    assert!(!p.uses_evaluation_seeds());
    let r = eval::run(&p).unwrap();
    assert_eq!(r.objective.as_ref(), Some(objective));
    r.cells
        .iter()
        .map(|c| {
            let rs: Vec<f64> = r
                .records
                .iter()
                .filter(|t| t.scenario == c.scenario && t.density == c.density)
                .map(|t| t.discounted_return)
                .collect();
            let mean = c.return_mean.unwrap();
            assert!((mean - rs.iter().sum::<f64>() / rs.len() as f64).abs() < 1e-9, "{c:?}");
            (format!("{} {}", c.scenario, c.density.name()), mean)
        })
        .collect()
}

#[test]
fn the_default_training_objective_prefers_fsm_ttc_to_constant_40() {
    let objective = objective_of("cpu.toml");
    let fsm = returns_per_cell(PolicySpec::FsmTtc(FsmTtcConfig::default()), &objective, &TRAINING, 8);
    let blind = returns_per_cell(PolicySpec::Constant(40.0), &objective, &TRAINING, 8);
    eprintln!("mean discounted return, 8 training-seed trials per cell, under configs/cpu.toml: {objective:?}");
    eprintln!("{:<20} {:>10} {:>12}", "cell", "fsm-ttc", "constant:40");
    let mut worse = Vec::new();
    for ((cell, f), (_, c)) in fsm.iter().zip(&blind) {
        eprintln!("{cell:<20} {f:>10.3} {c:>12.3}");
        if f <= c {
            worse.push(cell.clone());
        }
    }
    assert!(worse.is_empty(), "FSM-TTC's return does not beat constant:40's in {worse:?}");
}

#[test]
fn returns_are_computed_under_the_paper_objective() {
    let objective = objective_of("paper.toml");
    assert_eq!(objective, Objective::default());
    let mut p = plan(PolicySpec::Constant(40.0), &["int-cross"], &[Density::Regular], 2, 1);
    p.objective = objective;
    let r = eval::run(&p).unwrap();
    for t in &r.records {
        // At most 1 per step (40 km/h / 40), so below Σ 0.99^i = 100; a collision costs 50.
        let g = t.discounted_return;
        assert!(g.is_finite() && g != 0.0 && g > -50.0 && g < 100.0, "{t:?}");
        assert!(t.outcome != OutcomeKind::Success || g > 0.0, "{t:?}");
    }
    let mean = r.records.iter().map(|t| t.discounted_return).sum::<f64>() / 2.0;
    assert!((r.cells[0].return_mean.unwrap() - mean).abs() < 1e-9);
}
