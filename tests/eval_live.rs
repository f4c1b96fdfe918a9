//! `dqgat eval` on live SUMO: every policy on every scenario, results independent of the number
//! of workers, jammed timeouts recounted with the trial's next seeds, the files it writes, and
//! one-line errors for bad arguments. tests/sumo_1_28.rs runs these against SUMO 1.28 too; the
//! objective audit is in tests/objective_audit_live.rs.

#[path = "common/eval_plan.rs"] // a path, so that tests/sumo_1_28.rs can include this file as a module
mod eval_plan;

use dqgat::agent::precision::Precision;
use dqgat::env::{FsmTtcConfig, OutcomeKind};
use dqgat::eval::{self, EvalResults, RECOUNT_STRIDE};
use dqgat::policy::PolicySpec;
use dqgat::scenario::Density;
use eval_plan::{catalog, objective_of, plan, untrained_model};
use std::process::Command;

const ALL: [&str; 6] = ["t-left", "t-merge", "int-left", "int-cross", "five-way", "roundabout"];

#[test]
fn a_bf16_model_drives_and_its_results_say_so() {
    let model = tempfile::tempdir().unwrap();
    untrained_model(model.path());
    let spec = PolicySpec::parse("dqgat", Some(model.path().to_path_buf()), FsmTtcConfig::default()).unwrap();
    let not_a_network = PolicySpec::Sumo.with_precision(Precision::Bf16).unwrap_err();
    assert!(not_a_network.to_string().contains("--precision is only for --policy dqgat"), "{not_a_network}");
    let spec = match spec.with_precision(Precision::Bf16) {
        Ok(spec) => spec,
        Err(e) if !dqgat::agent::nets::bf16_kernels_available() => {
            // This CPU cannot run libtorch's bf16 kernels: the plan refuses it in one line, before any SUMO.
            assert_eq!(e.to_string(), format!("--precision bf16: {}", dqgat::agent::nets::BF16_UNSUPPORTED));
            return;
        }
        Err(e) => panic!("{e}"),
    };
    let r = eval::run(&plan(spec, &["int-cross"], &[Density::Regular], 2, dqgat::env::seeds::EVALUATION_BASE)).unwrap();
    assert_eq!(r.records.len(), 2);
    assert!(r.records.iter().all(|t| t.outcome != OutcomeKind::Error && t.steps > 0), "{:?}", r.records);
    assert_eq!(r.policy_config["precision"], "bf16");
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
            // The table's vocabulary: a jam left after the recounts is a timeout; gridlocks end training episodes only.
            assert!(!matches!(t.outcome, OutcomeKind::Jam | OutcomeKind::Gridlock), "{}: {t:?}", r.policy);
            let limit = cat.get(&t.scenario).unwrap().time_limit_s;
            match t.completion_s {
                Some(ct) => assert!(t.outcome == OutcomeKind::Success && ct > 0.0 && ct <= limit, "{t:?}"),
                None => assert_ne!(t.outcome, OutcomeKind::Success, "{t:?}"),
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
        if t.outcome == OutcomeKind::Timeout && t.detail.starts_with("jammed") {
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
fn eval_on_a_generated_catalog_reports_per_family() {
    let tmp = tempfile::tempdir().unwrap();
    let path = |p: &str| tmp.path().join(p).display().to_string();
    let (code, _, stderr) =
        dqgat(&["nets", "generate", "--family", "t", "--seed", "5", "--count", "2", "--out", &path("cat")]);
    assert_eq!(code, 0, "{stderr}");
    let (code, stdout, stderr) = dqgat(&[
        "eval",
        "--policy",
        "constant:40",
        "--catalog",
        &path("cat"),
        "--trials",
        "2",
        "--traffic",
        "regular",
        "--jobs",
        "2",
        "--quiet",
        "--out",
        &path("out"),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let md = std::fs::read_to_string(tmp.path().join("out/results.md")).unwrap();
    assert!(stdout.contains("**Per family**") && md.contains("**Per family**"), "{stdout}");
    assert!(!md.contains("**regular traffic**"), "no hand-written scenario, no Table I: {md}");
    let row = md.lines().find(|l| l.starts_with("| constant:40 | t | regular |")).unwrap_or_else(|| panic!("{md}"));
    let cols: Vec<&str> = row.split('|').map(str::trim).collect();
    assert_eq!((cols[4], cols[5]), ("2", "4"), "2 scenarios, 4 trials: {row}");
    let r = EvalResults::read(&tmp.path().join("out")).unwrap();
    let f = &r.families[..];
    assert_eq!(f.len(), 1, "{f:?}");
    assert_eq!((f[0].family.name(), f[0].density, f[0].scenarios, f[0].trials), ("t", Density::Regular, 2, 4));
    assert_eq!(f[0].successes + f[0].collisions + f[0].timeouts + f[0].errors + f[0].unstarted, 4);
    assert!(r.cells.iter().all(|c| c.family.is_some() && c.generation_seed.is_some_and(|s| s == 5 || s == 6)));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("out/results.json")).unwrap()).unwrap();
    assert_eq!(json["families"][0]["family"], "t");
    let csv = std::fs::read_to_string(tmp.path().join("out/results.csv")).unwrap();
    assert!(csv.starts_with("policy,scenario,set,family,generation_seed,density,"), "{csv}");
    assert!(
        csv.lines().skip(1).all(|l| l.contains(",train,t,5,regular,") || l.contains(",train,t,6,regular,")),
        "{csv}"
    );
}

#[test]
fn bad_eval_arguments_are_one_line_and_exit_2() {
    let cases: [(&[&str], &str); 7] = [
        (&["eval", "--policy", "fsm"], "unknown policy `fsm`"),
        (&["eval", "--policy", "sumo", "--tuning", "--seed-base", "1000000000"], "that is an evaluation seed"),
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

/// `--tuning` alone used to run on the evaluation seeds (the default base), so a tuning run saw the
/// trials of the tables it tuned for; it now defaults to training seeds.
#[test]
fn tuning_without_a_seed_base_runs_on_training_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out").display().to_string();
    let args = ["eval", "--policy", "constant:40", "--scenarios", "t-merge", "--traffic", "regular", "--trials", "1"];
    let (code, _, stderr) = dqgat(&[&args[..], &["--tuning", "--quiet", "--out", &out]].concat());
    assert_eq!(code, 0, "{stderr}");
    let r = EvalResults::read(&tmp.path().join("out")).unwrap();
    let seed = r.records[0].seed;
    let training = dqgat::env::seeds::TUNING_BASE..dqgat::env::seeds::EVALUATION.start;
    assert!(training.contains(&seed), "a tuning trial's seed {seed} is a training seed from the tuning base");
}
