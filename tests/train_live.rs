//! `dqgat train` end to end on live SUMO: the smoke run trains, checkpoints, resumes and its
//! checkpoint evaluates; a killed `sumo` child is restarted and training goes on; a kill -9 in
//! the middle of a checkpoint write leaves the last checkpoint loadable and no SUMO behind; bad
//! configs and evaluation seeds are one-line errors naming the key.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn dqgat() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dqgat"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn smoke_config() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")).unwrap()
}

/// The smoke config with `key = value` lines replaced or added in `[section]`.
fn config_with(dir: &Path, edits: &[(&str, &str, &str)]) -> PathBuf {
    let mut text = smoke_config();
    for (section, key, value) in edits {
        let header = format!("[{section}]\n");
        let start = text.find(&header).expect("section in smoke.toml") + header.len();
        let end = text[start..].find("\n[").map_or(text.len(), |i| start + i);
        let body: String = text[start..end]
            .lines()
            .filter(|l| !l.starts_with(&format!("{key} ")) && !l.starts_with(&format!("{key}=")))
            .map(|l| format!("{l}\n"))
            .collect();
        text = format!("{}{key} = {value}\n{body}{}", &text[..start], &text[end..]);
    }
    let path = dir.join("config.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("dqgat runs")
}

#[test]
fn smoke_run_trains_checkpoints_resumes_and_evaluates() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = run(dqgat().args(["train", "--config", "configs/smoke.toml", "--quiet", "--out"]).arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let first = dqgat::train::checkpoint::resolve(&out).unwrap();
    let state = dqgat::train::checkpoint::read_state(&first).unwrap();
    assert!(state.env_steps >= 1500 && state.grad_steps > 0 && state.episodes > 0, "{state:?}");
    // The update ratio holds: at most 300 per 4000 env steps after the warm-up of 200.
    assert!(state.grad_steps as f64 <= (state.env_steps - 200) as f64 * 0.075 + 1.0, "{state:?}");
    for f in ["scalars.csv", "episodes.csv", "config.toml"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let rows = dqgat::train::scalars::read_csv(&out.join("scalars.csv")).unwrap();
    assert!(rows.iter().any(|r| r.tag == "train/loss" && r.value.is_finite()));
    assert!(rows.iter().any(|r| r.tag == "episode/success_rate100"));

    let o = run(dqgat()
        .args(["train", "--config", "configs/smoke.toml", "--quiet", "--env-steps", "2500", "--resume"])
        .arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("resuming"), "{}", text(&o));
    let resumed = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(resumed.env_steps >= 2500 && resumed.grad_steps > state.grad_steps && resumed.episodes > state.episodes);
    // Each actor continued its own episode sequence rather than restarting it.
    for (before, after) in state.actors.iter().zip(&resumed.actors) {
        assert!(after.episode >= before.episode, "{before:?} -> {after:?}");
    }

    let o = run(dqgat().args(["plot"]).arg(&out));
    assert!(o.status.success() && out.join("curves.png").is_file(), "{}", text(&o));

    let results = tmp.path().join("eval");
    let o = run(dqgat()
        .args([
            "eval",
            "--policy",
            "dqgat",
            "--trials",
            "2",
            "--scenarios",
            "int-cross",
            "--traffic",
            "regular",
            "--quiet",
            "--model",
        ])
        .arg(&out)
        .arg("--out")
        .arg(&results));
    assert!(o.status.success(), "{}", text(&o));
    let r = dqgat::eval::EvalResults::read(&results).unwrap();
    assert_eq!(r.records.len(), 2);
}

/// The issue-14 options together: decisions every 5 steps, 3-step returns, soft targets, bf16
/// forward passes, per-actor noise, a 100 m graph and FSM-TTC demonstrations with pre-training.
#[test]
fn smoke_run_with_decisions_n_step_returns_demonstrations_and_bf16() {
    let tmp = tempfile::tempdir().unwrap();
    let base = config_with(tmp.path(), &[("learner", "target_tau", "0.01"), ("learner", "bf16", "true")]);
    let extra = "\n[mdp]\ndecision_steps = 5\nn_step = 3\n\n[explore]\nnoise_per_actor = true\n\n\
                 [demos]\nepisodes_per_actor = 2\npretrain_steps = 40\n\n\
                 [observation.graph]\nradius_m = 100.0\nmax_nodes = 48\n";
    let config = std::fs::read_to_string(&base).unwrap() + extra;
    std::fs::write(&base, config).unwrap();
    let out = tmp.path().join("run");
    let o =
        run(dqgat().args(["train", "--quiet", "--env-steps", "2500", "--config"]).arg(&base).arg("--out").arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let dir = dqgat::train::checkpoint::resolve(&out).unwrap();
    let state = dqgat::train::checkpoint::read_state(&dir).unwrap();
    assert!(state.pretrained && state.grad_steps > 40, "pre-trained, then learned: {state:?}");
    // One transition per decision of 5 steps (the demonstrations' steps count as env steps only).
    assert!(state.transitions > 0 && state.transitions * 5 <= state.env_steps + 5, "{state:?}");
    assert!(dir.join(dqgat::train::checkpoint::DEMOS).is_file(), "the demonstrations are checkpointed");
    let rows = dqgat::train::scalars::read_csv(&out.join("scalars.csv")).unwrap();
    for tag in ["demos/success", "train/margin_loss", "perf/rss_mb"] {
        assert!(rows.iter().any(|r| r.tag == tag && r.value.is_finite()), "{tag} logged");
    }
    // Resuming keeps the demonstrations and does not pre-train again.
    let o =
        run(dqgat().args(["train", "--quiet", "--env-steps", "3500", "--config"]).arg(&base).arg("--resume").arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let resumed = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(resumed.pretrained && resumed.transitions > state.transitions, "{resumed:?}");
}

/// The `sumo` processes whose parent is `pid`.
fn sumo_children(pid: u32) -> Vec<u32> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else { continue };
        // pid (comm) state ppid ...
        let Some(close) = stat.rfind(')') else { continue };
        let comm = &stat[stat.find('(').unwrap_or(0) + 1..close];
        let ppid = stat[close + 2..].split_whitespace().nth(1).and_then(|p| p.parse::<u32>().ok());
        if comm == "sumo" && ppid == Some(pid) {
            found.push(child);
        }
    }
    found
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}

fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        assert!(t0.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn spawn_train(config: &Path, out: &Path) -> Child {
    dqgat()
        .args(["train", "--quiet", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_killed_sumo_is_restarted_and_training_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let config = config_with(tmp.path(), &[("run", "env_steps", "2500")]);
    let out = tmp.path().join("run");
    let child = spawn_train(&config, &out);
    let pid = child.id();
    wait_for("two SUMO instances", Duration::from_secs(60), || sumo_children(pid).len() == 2);
    // Let it train a little, then kill one actor's SUMO.
    wait_for("the first episodes", Duration::from_secs(90), || {
        out.join("scalars.csv").metadata().is_ok_and(|m| m.len() > 200)
    });
    let victim = sumo_children(pid)[0];
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("SUMO restarts: 1"), "{}", text(&o));
    let state = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(state.env_steps >= 2500 && state.sumo_restarts == 1 && state.dropped_episodes == 1, "{state:?}");
    assert!(sumo_children(pid).is_empty(), "no SUMO outlives the trainer");
}

#[test]
fn kill_9_during_a_checkpoint_write_leaves_the_last_checkpoint_loadable() {
    let tmp = tempfile::tempdir().unwrap();
    // A checkpoint every 100 env steps with a full replay: writes are frequent and take a while.
    let config = config_with(tmp.path(), &[("run", "checkpoint_every", "100"), ("run", "env_steps", "100000")]);
    // The kill must land while a checkpoint is being written; a write lasts tens of ms, so the
    // rare kill that lands just after the rename is retried with a fresh run.
    let mut landed = None;
    for attempt in 0..5 {
        let out = tmp.path().join(format!("run{attempt}"));
        let mut child = spawn_train(&config, &out);
        let pid = child.id();
        let folder = out.join(dqgat::train::checkpoint::FOLDER);
        let writing = || {
            std::fs::read_dir(&folder)
                .into_iter()
                .flatten()
                .flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with(".tmp-"))
        };
        // Past the first complete checkpoint, then caught in the middle of a later one.
        wait_for("a first checkpoint", Duration::from_secs(120), || folder.join("latest").is_file());
        std::thread::sleep(Duration::from_millis(300));
        wait_for("a checkpoint being written", Duration::from_secs(120), writing);
        let sumos = sumo_children(pid);
        child.kill().unwrap(); // SIGKILL
        let _ = child.wait();
        // SUMO dies with its parent (PR_SET_PDEATHSIG), even after a kill -9.
        wait_for("the SUMO children to exit", Duration::from_secs(10), || sumos.iter().all(|&p| !alive(p)));
        if writing() {
            landed = Some(out);
            break;
        }
    }
    let out = landed.expect("a kill landed in the middle of a checkpoint write within 5 runs");
    let dir = dqgat::train::checkpoint::resolve(&out).unwrap();
    let state = dqgat::train::checkpoint::read_state(&dir).unwrap();
    let (learner, counters) = dqgat::agent::checkpoint::load(&dir, tch::Device::Cpu).unwrap();
    assert_eq!((counters.env_steps, learner.grad_steps()), (state.env_steps, state.grad_steps));
    let shape = dqgat::agent::replay::InputShape::of_net(learner.net_config());
    let codec = dqgat::agent::replay::BitplaneCodec::new(shape).unwrap();
    let replay = dqgat::agent::replay::PrioritizedReplay::load(&dir.join("replay.bin"), codec).unwrap();
    assert!(!replay.is_empty());
    // And the run resumes from there.
    let o = run(dqgat()
        .args(["train", "--quiet", "--env-steps"])
        .arg((state.env_steps + 300).to_string())
        .arg("--config")
        .arg(&config)
        .arg("--resume")
        .arg(&out));
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn bad_configs_and_evaluation_seeds_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    type Edits<'a> = &'a [(&'a str, &'a str, &'a str)];
    // Out-of-range values used to pass the check, print the start line and fail in the learner
    // with exit 1 and a Debug dump of the section; now they are refused like unknown keys.
    let cases: [(Edits, &str); 7] = [
        (&[("run", "actorz", "2")], "actorz"),
        (&[("learner", "batch_size", "\"big\"")], "batch_size"),
        (&[("run", "base_seed", "1000000000")], "run.base_seed"),
        (&[("run", "scenarios", "[\"no-such-junction\"]")], "no-such-junction"),
        (&[("learner", "gamma", "1.5")], "key `learner.gamma`: must be in [0, 1], got 1.5"),
        (&[("learner", "batch_size", "0")], "key `learner.batch_size`: must be ≥ 1, got 0"),
        (&[("replay", "alpha", "-0.1")], "key `replay.alpha`: must be in [0, 1], got -0.1"),
    ];
    for (edits, key) in cases {
        let config = config_with(tmp.path(), edits);
        let o =
            run(dqgat().args(["train", "--quiet", "--config"]).arg(&config).arg("--out").arg(tmp.path().join("never")));
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(key) && err.trim().lines().count() == 1, "{key}: {err}");
        assert!(!err.contains("dqgat train:") && !err.contains("D3qnConfig {"), "nothing started: {err}");
        assert!(!tmp.path().join("never").exists());
    }
    let o = run(dqgat().args(["train", "--config", "configs/no-such.toml"]));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("configs/no-such.toml"));
}

#[test]
fn sigterm_checkpoints_and_stops_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let config = config_with(tmp.path(), &[("run", "env_steps", "100000")]);
    let out = tmp.path().join("run");
    let child = spawn_train(&config, &out);
    let pid = child.id();
    wait_for("the first episodes", Duration::from_secs(90), || {
        out.join("episodes.csv").metadata().is_ok_and(|m| m.len() > 100)
    });
    let sumos = sumo_children(pid);
    assert_eq!(sumos.len(), 2);
    unsafe { libc::kill(pid as i32, libc::SIGTERM) };
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("stopped (Signal)"), "{}", text(&o));
    let state = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(state.env_steps > 0 && state.env_steps < 100_000 && state.episodes > 0, "{state:?}");
    assert!(sumos.iter().all(|&p| !alive(p)), "SUMO closed with the trainer");
}
