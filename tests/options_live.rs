//! H-REIL end to end on live SUMO: `dqgat train` with `[options]` (the shipped IL-Conser and
//! IL-Aggr models) learns a network with one action per option, checkpoints and resumes; the
//! checkpoint evaluates, renders (the trace names the option of every decision) and explains; an
//! option that is missing or observes something else, and options with demonstrations, are one-line
//! errors before anything starts.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dqgat() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dqgat"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The smoke config on the options' observation (a 48-slot graph within 100 m), deciding every
/// 0.5 s, with `extra` appended.
fn options_config(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let smoke = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")).unwrap();
    let text = format!(
        "{smoke}\n[observation.graph]\nradius_m = 100.0\nmax_nodes = 48\n\n[mdp]\ndecision_steps = 5\nn_step = 3\n\n{extra}"
    );
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const SHIPPED_OPTIONS: &str = "[options]\nmodels = [\"models/il-conser\", \"models/il-aggr\"]\n";

#[test]
fn an_options_run_learns_to_choose_between_the_il_models_and_its_checkpoint_drives() {
    let tmp = tempfile::tempdir().unwrap();
    let config = options_config(tmp.path(), "h-reil.toml", SHIPPED_OPTIONS);
    let out = tmp.path().join("run");
    let mut train = dqgat();
    let o = train.args(["train", "--quiet", "--env-steps", "2500", "--config"]).arg(&config).arg("--out").arg(&out);
    let o = o.output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let start = text(&o).lines().find(|l| l.starts_with("dqgat train:")).unwrap_or_default().to_string();
    assert!(start.contains("choosing between") && start.contains("models/il-conser and "), "{start}");
    let dir = dqgat::train::checkpoint::resolve(&out).unwrap();
    let state = dqgat::train::checkpoint::read_state(&dir).unwrap();
    assert!(
        state.grad_steps > 0 && state.episodes > 0 && state.transitions * 5 <= state.env_steps + 5 * state.episodes,
        "{state:?}"
    );
    let manifest = dqgat::agent::checkpoint::read_manifest(&dir).unwrap();
    assert_eq!(manifest.network.actions, 2, "one Q-value per option");
    let resolved = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(resolved.contains("[options]") && resolved.contains("\"models/il-aggr\""), "kept as written: {resolved}");
    // It resumes like any run.
    let mut resume = dqgat();
    let o = resume.args(["train", "--quiet", "--env-steps", "3500", "--config"]).arg(&config).arg("--resume").arg(&out);
    let o = o.output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let resumed = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(resumed.transitions > state.transitions, "{resumed:?}");

    // It evaluates as a policy of target speeds, under its name.
    let results = tmp.path().join("eval");
    let args = ["eval", "--policy", "dqgat", "--name", "h-reil", "--scenarios", "t-merge", "--traffic", "regular"];
    let mut eval = dqgat();
    let o = eval.args(args).args(["--trials", "2", "--quiet", "--model"]).arg(&out).arg("--out").arg(&results);
    let o = o.output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let r = dqgat::eval::EvalResults::read(&results).unwrap();
    assert_eq!((r.policy.as_str(), r.records.len()), ("h-reil", 2));
    assert!(r.records.iter().all(|t| ["success", "collision", "timeout"].contains(&t.outcome.as_str())), "{r:?}");

    // render's trace names the option behind every step; an option holds for a decision (5 steps).
    let frames = tmp.path().join("render");
    let args = ["render", "--policy", "dqgat", "--scenario", "t-merge", "--steps", "60", "--seed", "3", "--model"];
    let o = dqgat().args(args).arg(&dir).arg("--out").arg(&frames).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let trace = std::fs::read_to_string(frames.join("trace.csv")).unwrap();
    let notes: Vec<String> = trace.lines().skip(1).map(|l| l.rsplit(',').next().unwrap().to_string()).collect();
    assert!(!notes.is_empty(), "{trace}");
    for (i, note) in notes.iter().enumerate() {
        assert!(note == "option 0 (il-conser)" || note == "option 1 (il-aggr)", "step {i}: {note}: {trace}");
        if i % 5 != 0 {
            assert_eq!(note, &notes[i - 1], "step {i} keeps its decision's option: {trace}");
        }
    }

    // explain draws the high-level network: its action is the option, target_kmh the option's choice.
    let explained = tmp.path().join("explain");
    let args = ["explain", "--scenario", "t-merge", "--steps", "30", "--seed", "3", "--model"];
    let o = dqgat().args(args).arg(&dir).arg("--out").arg(&explained).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(explained.join("explanation.json")).unwrap()).unwrap();
    let decisions = json["decisions"].as_array().unwrap();
    assert_eq!(decisions.len(), 6, "a decision every 5 of 30 steps");
    for (d, note) in decisions.iter().zip(notes.iter().step_by(5)) {
        assert_eq!(d["q"].as_array().unwrap().len(), 2, "{d}");
        let option = d["action"].as_u64().unwrap();
        assert_eq!(note, &format!("option {option} ({})", ["il-conser", "il-aggr"][option as usize]), "as render");
    }
}

#[test]
fn a_missing_or_mismatched_option_and_options_with_demonstrations_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("missing", "[options]\nmodels = [\"models/il-conser\", \"models/no-such-model\"]\n", "options.models[1]"),
        ("demos", &format!("{SHIPPED_OPTIONS}\n[demos]\nepisodes_per_actor = 2\n"), "demos.episodes_per_actor"),
    ];
    for (name, extra, names) in cases {
        let config = options_config(tmp.path(), &format!("{name}.toml"), extra);
        let out = tmp.path().join(name);
        let o = dqgat().args(["train", "--quiet", "--config"]).arg(&config).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{name}: one line: {err}");
        assert!(err.contains(names) && !out.exists(), "{name}: {err}");
    }
    // The smoke config's own observation (32 graph slots in the BEV box) is not the options'.
    let smoke = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")).unwrap();
    let config = tmp.path().join("other-observation.toml");
    std::fs::write(&config, format!("{smoke}\n{SHIPPED_OPTIONS}")).unwrap();
    let out = tmp.path().join("other");
    let o = dqgat().args(["train", "--quiet", "--config"]).arg(&config).arg("--out").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("option 0") && err.contains("il-conser") && err.trim().lines().count() == 1, "{err}");
}
