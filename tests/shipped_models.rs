//! Every model shipped in `models/` on live SUMO: it loads as a policy and drives a few evaluation
//! trials through `dqgat eval` (the README's main command runs the default one) with sensible
//! results; `--policy dqgat` says which model it used; a shipped model is inference-only, so
//! `--resume` from it is a one-line error before anything starts.

use dqgat::eval::EvalResults;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every folder in `models/`.
fn shipped() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(repo().join("models")).unwrap().flatten().map(|e| e.path()).filter(|p| p.is_dir()).collect();
    v.sort();
    assert!(!v.is_empty(), "models/ ships at least the default model");
    v
}

fn dqgat(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dqgat")).args(args).current_dir(cwd).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const OUTCOMES: [&str; 3] = ["success", "collision", "timeout"];

#[test]
fn every_shipped_model_drives_evaluation_trials_with_sensible_results() {
    let tmp = tempfile::tempdir().unwrap();
    for model in shipped() {
        let name = model.file_name().unwrap().to_string_lossy().into_owned();
        let out = tmp.path().join(&name);
        let o = dqgat(
            &[
                "eval",
                "--policy",
                "dqgat",
                "--model",
                model.to_str().unwrap(),
                "--scenarios",
                "int-cross,t-merge",
                "--traffic",
                "regular",
                "--trials",
                "2",
                "--jobs",
                "2",
                "--quiet",
                "--out",
                out.to_str().unwrap(),
            ],
            &repo(),
        );
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let canonical = std::fs::canonicalize(&model).unwrap();
        assert!(stderr(&o).contains(&format!("model: {} (--model)", canonical.display())), "{}", stderr(&o));
        let spec = dqgat::agent::policy::model_observation_spec(&model).unwrap();
        assert!(stderr(&o).contains(&format!("observation: {} (the model's", spec.describe())), "{}", stderr(&o));
        let r = EvalResults::read(&out).unwrap();
        assert_eq!((r.policy.as_str(), r.records.len(), r.cells.len()), ("dqgat", 4, 2), "{name}");
        assert_eq!(r.policy_config["model"], canonical.display().to_string(), "{name}: results name the model");
        for t in &r.records {
            assert!(OUTCOMES.contains(&t.outcome.as_str()), "{name}: no errors, every ego inserted: {t:?}");
            assert!(t.steps > 0 && t.reward.is_finite() && t.discounted_return.is_finite(), "{name}: {t:?}");
        }
        // A trained model reaches the goal in regular traffic (the default one: 94 % of the
        // training cells' trials); these seeds are fixed, so this does not flake.
        let successes: u32 = r.cells.iter().map(|c| c.successes).sum();
        assert!(successes >= 2, "{name}: {successes} of 4 trials succeeded: {:?}", r.records);
        for c in &r.cells {
            let ct = c.completion_mean_s;
            assert!(ct.is_none_or(|s| s > 5.0 && s <= 60.0), "{name}: completion time {ct:?} in {}", c.scenario);
        }
        // Scored by its own training objective, which ships beside it.
        assert!(r.objective_from.ends_with("config.toml"), "{name}: {}", r.objective_from);
    }
}

#[test]
fn the_default_model_is_found_from_the_checkout_and_named_and_missing_one_says_what_was_tried() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("default");
    let args = ["eval", "--policy", "dqgat", "--scenarios", "t-merge", "--traffic", "regular", "--trials", "1"];
    let o = dqgat(&[&args[..], &["--quiet", "--out", out.to_str().unwrap()]].concat(), &repo());
    assert!(o.status.success(), "{}", stderr(&o));
    let default = std::fs::canonicalize(repo().join("models/dqgat-cpu")).unwrap();
    assert!(stderr(&o).contains(&format!("model: {} (the default", default.display())), "{}", stderr(&o));
    assert_eq!(EvalResults::read(&out).unwrap().policy_config["model"], default.display().to_string());

    // A binary run from elsewhere and not by cargo: no checkout to fall back to (the old default
    // was the builder's checkout, compiled in), so the copy built into the binary drives.
    let cache = tmp.path().join("cache");
    let elsewhere = |cache: &Path, extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_dqgat"))
            .args(args)
            .args(extra)
            .arg("--quiet")
            .current_dir(tmp.path())
            .env_remove("CARGO_MANIFEST_DIR")
            .env_remove("DQGAT_CATALOG")
            .env("XDG_CACHE_HOME", cache)
            .output()
            .unwrap()
    };
    let o = elsewhere(&cache, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("(the default, embedded in the binary"), "{err}");
    assert!(!err.contains(&repo().join("models").display().to_string()), "never the builder's checkout: {err}");
    let model = EvalResults::read(&tmp.path().join("results/dqgat")).unwrap().policy_config["model"].clone();
    assert!(model.as_str().unwrap().starts_with(&cache.display().to_string()), "{model}");

    // Nowhere to unpack it either: nothing starts; one line naming the paths tried and the fix.
    let not_a_folder = tmp.path().join("cache-is-a-file");
    std::fs::write(&not_a_folder, "").unwrap();
    let catalog = repo().join("sumo-nets");
    let o = elsewhere(&not_a_folder, &["--catalog", catalog.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    let exe_dir = Path::new(env!("CARGO_BIN_EXE_dqgat")).parent().unwrap();
    for tried in ["models/dqgat-cpu".into(), exe_dir.join("../share/dqgat/models/dqgat-cpu")] {
        assert!(err.contains(&tried.display().to_string()), "names {}: {err}", tried.display());
    }
    assert!(err.contains("cannot unpack the embedded copy") && err.contains("--model DIR"), "{err}");
}

#[test]
fn a_shipped_model_is_inference_only_and_resuming_it_is_a_one_line_error() {
    let tmp = tempfile::tempdir().unwrap();
    for model in shipped() {
        let name = model.file_name().unwrap().to_string_lossy().into_owned();
        // Its manifest lists no file that is not shipped.
        let manifest = dqgat::agent::checkpoint::read_manifest(&model).unwrap();
        if let Some(file) = &manifest.optimizer {
            assert!(model.join(file).is_file(), "{name}: the manifest names {file}, which is not shipped");
        }
        // It loads as a policy; as a learner it is refused by name.
        dqgat::agent::policy::QPolicy::load(&model).unwrap();
        let e = dqgat::agent::checkpoint::load(&model, tch::Device::Cpu).err().expect("inference-only");
        assert!(matches!(e, dqgat::agent::AgentError::InferenceOnly { .. }), "{name}: {e}");
        let run = tmp.path().join(&name);
        let config = model.join("config.toml");
        let o = dqgat(
            &[
                "train",
                "--quiet",
                "--config",
                config.to_str().unwrap(),
                "--resume",
                model.to_str().unwrap(),
                "--out",
                run.to_str().unwrap(),
            ],
            &repo(),
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{name}: one line: {err}");
        // An imitation model's config is for `dqgat imitate`, which `dqgat train` says first.
        let imitation = dqgat::train::TrainConfig::load(&config).unwrap().imitation.is_some();
        let why =
            if imitation { ["[imitation] section", "dqgat imitate"] } else { ["inference-only", "target.safetensors"] };
        assert!(why.iter().all(|w| err.contains(w)), "{name}: {err}");
        assert!(!err.contains("dqgat train:") && !run.exists(), "{name}: nothing started: {err}");
    }
}

#[test]
fn averaging_the_default_model_with_itself_gives_it_back_with_its_config() {
    let tmp = tempfile::tempdir().unwrap();
    let (model, out) = (repo().join("models/dqgat-cpu"), tmp.path().join("avg"));
    let m = model.to_str().unwrap();
    let o = dqgat(&["average", m, m, "--out", out.to_str().unwrap()], &repo());
    assert!(o.status.success(), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("averaged 2 checkpoints") && said.contains("dqgat eval --policy dqgat --model"), "{said}");
    let weights = |dir: &Path| {
        let file = tch::Tensor::read_safetensors(dir.join("online.safetensors")).unwrap();
        file.into_iter().collect::<std::collections::BTreeMap<String, tch::Tensor>>()
    };
    let (ours, theirs) = (weights(&out), weights(&model));
    assert_eq!(ours.len(), theirs.len());
    for ((name, a), (other, b)) in ours.iter().zip(&theirs) {
        assert_eq!(name, other);
        assert!(a.equal(b), "{name}: the mean of one model twice is that model");
    }
    let config = |dir: &Path| std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert_eq!(config(&out), config(&model), "the newest source's config goes beside the weights");

    // Bad input: one model, and an --out that already holds one, are one-line errors (exit 2).
    let o = dqgat(&["average", m, "--out", tmp.path().join("one").to_str().unwrap()], &repo());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = dqgat(&["average", m, m, "--out", out.to_str().unwrap()], &repo());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("already holds a model: choose another --out"), "{}", stderr(&o));
    let o = dqgat(&["average", m, "/nonexistent/run", "--out", tmp.path().join("x").to_str().unwrap()], &repo());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent/run is not a checkpoint or model folder"), "{}", stderr(&o));
}
