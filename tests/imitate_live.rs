//! `dqgat imitate` on live SUMO: a small IL-Conser run drives its demonstrations, clones them and
//! writes a model folder that `dqgat eval --policy dqgat --name …` drives; the demonstrations are a
//! function of the config (a second run counts the same outcomes and labels); bad configs and a
//! demonstration set too small to train on are one-line errors.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn dqgat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dqgat")).args(args).current_dir(repo()).output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// configs/il-conser.toml, small: 3 episodes per env of at most 20 s, 30 gradient steps, and
/// `extra` lines appended to `[imitation]` / `[learner]` by replacing their keys.
fn small_config(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(repo().join("configs/il-conser.toml")).unwrap();
    let mut set = |key: &str, value: &str| {
        let line = text.lines().find(|l| l.starts_with(&format!("{key} "))).map(str::to_string);
        match line {
            Some(l) => text = text.replace(&l, &format!("{key} = {value}")),
            None => panic!("{key} is not in il-conser.toml"),
        }
    };
    for (k, v) in [("episodes_per_actor", "3"), ("steps", "30"), ("log_every", "10"), ("validate_every", "3")] {
        set(k, v);
    }
    for (k, v) in edits {
        set(k, v);
    }
    text = text.replace("[run]\n", "[run]\nepisode_time_limit_s = 20.0\n");
    let path = dir.join("il.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("imitation.json")).unwrap()).unwrap()
}

#[test]
fn imitate_writes_a_model_that_eval_drives_and_its_demonstrations_are_the_configs() {
    let tmp = tempfile::tempdir().unwrap();
    let config = small_config(tmp.path(), &[]);
    let out = tmp.path().join("il");
    let o = dqgat(&["imitate", "--quiet", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("30 gradient steps"), "{}", text(&o));
    for f in ["checkpoint.json", "online.safetensors", "config.toml", "scalars.csv", "curves.png", "imitation.json"] {
        assert!(out.join(f).is_file(), "{f} written");
    }
    let s = summary(&out);
    // 2 envs × 3 episodes; each env's third is held out.
    assert_eq!(s["train"]["episodes"].as_u64().unwrap() + s["validation"]["episodes"].as_u64().unwrap(), 6);
    assert_eq!(s["validation"]["episodes"], 2);
    let samples = s["train"]["samples"].as_u64().unwrap();
    let labels: u64 = s["train"]["action_counts"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap()).sum();
    assert!(samples > 64 && labels == samples, "{s}");
    let fit = &s["validation_fit"];
    assert!(fit["loss"].as_f64().unwrap().is_finite() && (0.0..=1.0).contains(&fit["accuracy"].as_f64().unwrap()));
    let rows = dqgat::telemetry::scalars::read_csv(&out.join("scalars.csv")).unwrap();
    assert_eq!(rows.iter().filter(|r| r.tag == "imitate/loss").count(), 3, "logged every 10 of 30 steps");

    let results = tmp.path().join("eval");
    let o = dqgat(&[
        "eval",
        "--policy",
        "dqgat",
        "--model",
        out.to_str().unwrap(),
        "--name",
        "il-test",
        "--scenarios",
        "int-cross",
        "--traffic",
        "regular",
        "--trials",
        "2",
        "--quiet",
        "--out",
        results.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = dqgat::eval::EvalResults::read(&results).unwrap();
    assert_eq!(r.records.len(), 2);
    assert_eq!(r.policy, "il-test", "--name labels the results");

    // The same config drives the same demonstrations: the same outcomes and labels.
    let again = tmp.path().join("again");
    let o = dqgat(&["imitate", "--quiet", "--config", config.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let t = summary(&again);
    assert_eq!((&s["train"], &s["validation"]), (&t["train"], &t["validation"]));
    // A folder that holds a model is not overwritten.
    let o = dqgat(&["imitate", "--quiet", "--config", config.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("already holds a model"), "{}", text(&o));
}

#[test]
fn bad_imitation_configs_and_too_few_demonstrations_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let one_line = |o: &Output, says: &str| {
        assert_eq!(o.status.code(), Some(2), "{}", text(o));
        // One error line (a run that got as far as starting printed its start line first).
        let err = String::from_utf8_lossy(&o.stderr);
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
        assert_eq!(errors.len(), 1, "one error line: {err}");
        assert!(errors[0].contains(says) && !err.contains("panicked"), "{err}");
        assert!(err.lines().count() <= 2, "{err}");
    };
    let out = tmp.path().join("x");
    let o = dqgat(&["imitate", "--config", "configs/smoke.toml", "--out", out.to_str().unwrap()]);
    one_line(&o, "no [imitation] section");
    let bad = small_config(tmp.path(), &[("episodes_per_actor", "0")]);
    one_line(
        &dqgat(&["imitate", "--config", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]),
        "imitation.episodes_per_actor",
    );
    let o = dqgat(&["train", "--config", "configs/il-conser.toml", "--out", out.to_str().unwrap()]);
    one_line(&o, "dqgat imitate");
    let few = small_config(tmp.path(), &[("episodes_per_actor", "1"), ("batch_size", "2000")]);
    let o = dqgat(&["imitate", "--quiet", "--config", few.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    one_line(&o, "fewer than a batch");
    let o = dqgat(&["eval", "--policy", "fsm-ttc", "--name", "a,b", "--trials", "1"]);
    one_line(&o, "--name");
}
