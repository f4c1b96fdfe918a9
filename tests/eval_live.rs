//! `dqgat eval` on live SUMO: every policy on every scenario, results independent of the number
//! of workers, jammed timeouts recounted with the trial's next seeds, the files it writes, and
//! one-line errors for bad arguments, and the objective audit (each cell's mean discounted return
//! under a training config's MDP).

use dqgat::agent::policy::Precision;
use dqgat::env::{FsmTtcConfig, Objective};
use dqgat::eval::{self, EvalPlan, EvalResults, RECOUNT_STRIDE};
use dqgat::policy::PolicySpec;
use dqgat::scenario::{Catalog, Density};
use std::path::PathBuf;
use std::process::Command;

fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
}

fn plan(policy: PolicySpec, scenarios: &[&str], densities: &[Density], trials: u32, seed_base: u64) -> EvalPlan {
    let cat = catalog();
    let env = policy.env_config().unwrap();
    EvalPlan {
        policy,
        scenarios: scenarios.iter().map(|n| cat.get(n).unwrap().clone()).collect(),
        densities: densities.to_vec(),
        trials,
        seed_base,
        max_recounts: eval::DEFAULT_MAX_RECOUNTS,
        jobs: 2,
        env,
        objective: Objective::default(),
        objective_from: "the paper's MDP".into(),
        progress: false,
        name: None,
    }
}

/// The objective of a training config in configs/.
fn objective_of(config: &str) -> Objective {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs").join(config);
    dqgat::train::TrainConfig::load(&path).unwrap().objective()
}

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

const TRAINING: [&str; 4] = ["int-cross", "int-left", "t-left", "t-merge"];

/// A freshly initialised CPU-sized DQ-GAT saved as a checkpoint (untrained: it tests the plumbing).
fn untrained_model(dir: &std::path::Path) {
    use dqgat::agent::checkpoint::{save, TrainingCounters};
    use dqgat::agent::d3qn::{D3qn, D3qnConfig};
    use dqgat::agent::nets::{QNetConfig, Variant};
    let observation = dqgat::obs::ObservationSpec::cpu();
    let net = QNetConfig::cpu(Variant::DqGat).with_observation(&observation).unwrap();
    let learner = D3qn::new(&net, D3qnConfig::default(), tch::Device::Cpu).unwrap();
    save(dir, &learner, &observation, TrainingCounters::default()).unwrap();
}

const ALL: [&str; 6] = ["t-left", "t-merge", "int-left", "int-cross", "five-way", "roundabout"];
const OUTCOMES: [&str; 5] = ["success", "collision", "timeout", "error", "unstarted"];

#[test]
fn a_bf16_model_drives_and_its_results_say_so() {
    let model = tempfile::tempdir().unwrap();
    untrained_model(model.path());
    let spec = PolicySpec::parse("dqgat", Some(model.path().to_path_buf()), FsmTtcConfig::default()).unwrap();
    let spec = spec.with_precision(Precision::Bf16).unwrap();
    let r = eval::run(&plan(spec, &["int-cross"], &[Density::Regular], 2, dqgat::env::seeds::EVALUATION_BASE)).unwrap();
    assert_eq!(r.records.len(), 2);
    assert!(r.records.iter().all(|t| t.outcome != "error" && t.steps > 0), "{:?}", r.records);
    assert_eq!(r.policy_config["precision"], "bf16");
    let not_a_network = PolicySpec::Sumo.with_precision(Precision::Bf16).unwrap_err();
    assert!(not_a_network.to_string().contains("--precision is only for --policy dqgat"), "{not_a_network}");
}

#[test]
fn every_policy_drives_every_scenario() {
    let base = dqgat::env::seeds::EVALUATION_BASE;
    let model = tempfile::tempdir().unwrap();
    untrained_model(model.path());
    let policies = [
        PolicySpec::FsmTtc(FsmTtcConfig::default()),
        PolicySpec::Sumo,
        PolicySpec::Constant(40.0),
        PolicySpec::Random,
        PolicySpec::Dqgat { model: model.path().to_path_buf(), precision: Precision::Fp32 },
    ];
    let mut collisions = Vec::new();
    for policy in policies {
        let r = eval::run(&plan(policy.clone(), &ALL, &Density::ALL, 2, base)).unwrap();
        assert_eq!(r.records.len(), 24, "{}", r.policy);
        assert_eq!(r.cells.len(), 12);
        let cat = catalog();
        for t in &r.records {
            assert!(OUTCOMES.contains(&t.outcome.as_str()), "{}: {t:?}", r.policy);
            let limit = cat.get(&t.scenario).unwrap().time_limit_s;
            match t.completion_s {
                Some(ct) => assert!(t.outcome == "success" && ct > 0.0 && ct <= limit, "{t:?}"),
                None => assert_ne!(t.outcome, "success", "{t:?}"),
            }
            assert!(t.steps > 0 && t.seed >= base, "{t:?}");
        }
        if matches!(policy, PolicySpec::Constant(_)) {
            // Always 40 km/h: every success in a scenario takes the same time.
            for s in ALL {
                let cts: Vec<f64> =
                    r.records.iter().filter(|t| t.scenario == s).filter_map(|t| t.completion_s).collect();
                assert!(cts.windows(2).all(|w| (w[0] - w[1]).abs() < 1e-9), "{s}: {cts:?}");
            }
        }
        collisions.push((r.policy.clone(), r.cells.iter().map(|c| c.collisions).sum::<u32>()));
    }
    let of = |p: &str| collisions.iter().find(|(n, _)| n == p).unwrap().1;
    assert!(of("fsm-ttc") < of("constant:40"), "FSM-TTC collides less than driving blind: {collisions:?}");
}

#[test]
fn results_do_not_depend_on_the_number_of_jobs() {
    let mut p = plan(PolicySpec::FsmTtc(FsmTtcConfig::default()), &["t-left", "roundabout"], &[Density::Dense], 4, 1);
    p.jobs = 1;
    let one = eval::run(&p).unwrap();
    p.jobs = 2;
    let two = eval::run(&p).unwrap();
    assert_eq!(one.records, two.records);
    assert_eq!(one.cells, two.cells);
    assert_eq!((one.timing.jobs, two.timing.jobs), (1, 2));
}

#[test]
fn jammed_timeouts_are_recounted_with_the_trials_next_seeds() {
    // Dense Int-Cross: the ego often queues behind minor-road cars that wait for a gap.
    let r = eval::run(&plan(PolicySpec::FsmTtc(FsmTtcConfig::default()), &["int-cross"], &[Density::Dense], 20, 1))
        .unwrap();
    let recounted: u32 = r.records.iter().map(|t| t.recounted).sum();
    assert!(recounted > 0, "some jam in 20 dense trials");
    assert_eq!(r.cells[0].recounted, recounted);
    for t in &r.records {
        assert_eq!(t.attempts, 1 + t.recounted + t.not_inserted, "{t:?}");
        assert_eq!(t.seed, 1 + (t.attempts as u64 - 1) * RECOUNT_STRIDE + t.trial as u64, "{t:?}");
        if t.outcome == "timeout" && t.detail.starts_with("jammed") {
            assert_eq!(t.attempts, 1 + eval::DEFAULT_MAX_RECOUNTS, "a jam is final only when the recounts ran out");
        }
    }
}

fn dqgat(args: &[&str]) -> (i32, String, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_dqgat")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.code().unwrap_or(-1), text(&out.stdout), text(&out.stderr))
}

#[test]
fn eval_writes_the_table_files_and_plot_and_compares_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = |p: &str| tmp.path().join(p).display().to_string();
    for (policy, objective) in [("fsm-ttc", "configs/cpu.toml"), ("constant:40", "configs/paper.toml")] {
        let (code, stdout, stderr) = dqgat(&[
            "eval",
            "--policy",
            policy,
            "--objective",
            objective,
            "--scenarios",
            "t-merge,roundabout",
            "--traffic",
            "regular",
            "--trials",
            "2",
            "--jobs",
            "2",
            "--quiet",
            "--out",
            &dir(policy),
        ]);
        assert_eq!(code, 0, "{stderr}");
        assert!(
            stdout.contains("| policy | T-Merge S.R. % | C.T. s | Roundabout (unseen) S.R. % | C.T. s |"),
            "{stdout}"
        );
        let r = EvalResults::read(&tmp.path().join(policy)).unwrap();
        assert_eq!((r.policy.as_str(), r.records.len(), r.evaluation_seeds), (policy, 4, true));
        assert_eq!(r.objective, Some(objective_of(objective.trim_start_matches("configs/"))));
        assert!(stdout.contains("| mean reward | discounted return |"), "{stdout}");
        assert!(r.cells.iter().all(|c| c.return_mean.is_some()));
        let png = std::fs::read(tmp.path().join(policy).join("sr_ct.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(tmp.path().join(policy).join("sr_ct.svg")).unwrap();
        assert!(svg.contains("completion time") && svg.contains(policy), "the plot names its axes and the policy");
        let csv = std::fs::read_to_string(tmp.path().join(policy).join("trials.csv")).unwrap();
        assert_eq!(csv.lines().count(), 5);
        assert!(
            csv.starts_with("policy,")
                && csv.lines().next().unwrap().ends_with(",discounted_return,background_collisions")
        );
        let cells = std::fs::read_to_string(tmp.path().join(policy).join("results.csv")).unwrap();
        assert!(
            cells.lines().next().unwrap().ends_with(",reward_mean,return_mean,background_collision_trials"),
            "{cells}"
        );
        assert!(r.cells.iter().all(|c| c.background_collision_trials.is_some()), "counted in every cell");
        assert!(!r.sumo_version.is_empty(), "results name their SUMO");
    }
    let (code, stdout, stderr) =
        dqgat(&["eval", "--compare", &dir("fsm-ttc"), &dir("constant:40"), "--out", &dir("both")]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("| fsm-ttc |") && stdout.contains("| constant:40 |"), "{stdout}");
    assert!(tmp.path().join("both/sr_ct.png").exists() && tmp.path().join("both/results.csv").exists());
}

#[test]
fn bad_eval_arguments_are_one_line_and_exit_2() {
    let cases: [(&[&str], &str); 6] = [
        (&["eval", "--policy", "fsm"], "unknown policy `fsm`"),
        (&["eval", "--policy", "sumo", "--scenarios", "t-left,nowhere"], "nowhere"),
        (&["eval", "--policy", "dqgat", "--model", "/nonexistent/model"], "/nonexistent/model"),
        (&["eval", "--policy", "sumo", "--seed-base", "5"], "outside the evaluation range"),
        (&["eval", "--policy", "constant:35"], "constant:35 is not an action"),
        (&["eval", "--policy", "sumo", "--objective", "/nonexistent/objective.toml"], "/nonexistent/objective.toml"),
    ];
    for (args, needle) in cases {
        let (code, _, stderr) = dqgat(args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: one line, got {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    // A training config with a typo: the key is named.
    let typo = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(typo.path(), "[reward]\ncolision = -50.0\n").unwrap();
    let (code, _, stderr) = dqgat(&["eval", "--policy", "sumo", "--objective", typo.path().to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line, got {stderr}");
    assert!(stderr.contains("colision"), "{stderr}");
    // A folder that is not a checkpoint, and one whose weights are corrupt.
    let empty = tempfile::tempdir().unwrap();
    let broken = tempfile::tempdir().unwrap();
    untrained_model(broken.path());
    for f in std::fs::read_dir(broken.path()).unwrap().flatten() {
        if f.path().extension().is_some_and(|e| e == "safetensors") {
            std::fs::write(f.path(), b"not safetensors").unwrap();
        }
    }
    for dir in [empty.path(), broken.path()] {
        let (code, _, stderr) = dqgat(&["eval", "--policy", "dqgat", "--model", dir.to_str().unwrap()]);
        assert_eq!(code, 2, "{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "one line, got {stderr}");
        assert!(stderr.contains(dir.to_str().unwrap()), "names the folder: {stderr}");
    }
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
        assert!(t.outcome != "success" || g > 0.0, "{t:?}");
    }
    let mean = r.records.iter().map(|t| t.discounted_return).sum::<f64>() / 2.0;
    assert!((r.cells[0].return_mean.unwrap() - mean).abs() < 1e-9);
}
