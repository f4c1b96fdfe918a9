//! `dqgat train`'s config on live SUMO: a smoke run with the options of issue 14 together
//! (decisions, n-step returns, soft targets, bf16, per-actor noise, a 100 m graph, FSM-TTC
//! demonstrations with pre-training), its resume and an `--init` run from it; bad configs and
//! evaluation seeds are one-line errors naming the key. None of it depends on the SUMO version, so
//! tests/sumo_1_28.rs leaves this suite out (tests/train_live.rs runs against both).

#[path = "common/train_cli.rs"]
mod train_cli;

use train_cli::{config_with, dqgat, run, text};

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
    assert_eq!(state.pretrain_steps, Some(40), "the pre-training's steps are recorded: {state:?}");
    // One transition per decision of 5 steps (the demonstrations' steps count as env steps only).
    assert!(state.transitions > 0 && state.transitions * 5 <= state.env_steps + 5, "{state:?}");
    assert!(dir.join(dqgat::train::checkpoint::DEMOS).is_file(), "the demonstrations are checkpointed");
    let rows = dqgat::telemetry::scalars::read_csv(&out.join("scalars.csv")).unwrap();
    for tag in ["demos/success", "train/margin_loss", "perf/rss_mb", "perf/heap_in_use_mb", "perf/heap_free_mb"] {
        assert!(rows.iter().any(|r| r.tag == tag && r.value.is_finite()), "{tag} logged");
    }
    let held = rows.iter().filter(|r| r.tag == "perf/heap_in_use_mb").map(|r| r.value).fold(0.0, f64::max);
    assert!(held > 10.0, "glibc's heap holds libtorch's networks and their gradients: {held} MB");
    // Resuming keeps the demonstrations and does not pre-train again.
    let o =
        run(dqgat().args(["train", "--quiet", "--env-steps", "3500", "--config"]).arg(&base).arg("--resume").arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let resumed = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(resumed.pretrained && resumed.transitions > state.transitions, "{resumed:?}");

    // A new run from that run's weights (--init): it collects demonstrations but skips their
    // pre-training, and records where its weights came from.
    let more = tmp.path().join("more");
    let o = run(dqgat()
        .args(["train", "--quiet", "--env-steps", "3000", "--config"])
        .arg(&base)
        .arg("--init")
        .arg(&out)
        .arg("--out")
        .arg(&more));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("starting from the weights of"), "{}", text(&o));
    let dir = dqgat::train::checkpoint::resolve(&more).unwrap();
    let state = dqgat::train::checkpoint::read_state(&dir).unwrap();
    let from = state.initialised_from.as_deref().unwrap_or_default();
    assert!(from.contains("checkpoints") && state.pretrained && state.grad_steps > 0, "{state:?}");
    assert!(state.grad_steps < 40 && state.pretrain_steps == Some(0), "no pre-training steps: {state:?}");
    let resolved = std::fs::read_to_string(more.join("config.toml")).unwrap();
    assert!(resolved.contains("pretrain_steps = 0"), "{resolved}");
    assert!(dir.join(dqgat::train::checkpoint::DEMOS).is_file(), "the demonstrations are still collected");
    // Resuming it without --config continues with its own resolved config. It used to load
    // configs/cpu.toml, whose pre-training the run never had: the actors stalled until the
    // learner had taken those steps (and here, 6 actors against the run's 2, it was refused).
    // (A target past where the --init run stopped: it may overshoot its 3,000 env steps.)
    let target = (state.env_steps + 500).to_string();
    let o = run(dqgat().args(["train", "--quiet", "--env-steps", &target, "--resume"]).arg(&more));
    assert!(o.status.success(), "{}", text(&o));
    let resumed = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&more).unwrap()).unwrap();
    assert!(resumed.transitions > state.transitions && resumed.env_steps >= state.env_steps + 500, "{resumed:?}");
    let resolved = std::fs::read_to_string(more.join("config.toml")).unwrap();
    assert!(resolved.contains("pretrain_steps = 0"), "{resolved}");
    // Naming another config is allowed, and the keys where it departs are named.
    let o = run(dqgat()
        .args(["train", "--quiet", "--env-steps", &(resumed.env_steps + 100).to_string(), "--config"])
        .arg(&base)
        .arg("--resume")
        .arg(&more));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("own config in demos.pretrain_steps"), "{}", text(&o));
    // The run's record of its pre-training steps (0) outlives that config's 40: the ratio gate and
    // the learner leave out the recorded steps (unit test: train::tests::gate_leaves_out_…).
    let last = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&more).unwrap()).unwrap();
    assert_eq!(last.pretrain_steps, Some(0), "{last:?}");
    // --init and --resume exclude each other; a model of another network is one line.
    let o = run(dqgat()
        .args(["train", "--quiet", "--config"])
        .arg(&base)
        .arg("--init")
        .arg(&out)
        .arg("--resume")
        .arg(&out));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = run(dqgat()
        .args(["train", "--quiet", "--config", "configs/smoke.toml", "--init"])
        .arg(&out)
        .arg("--out")
        .arg(tmp.path().join("other")));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("cannot start from") && text(&o).trim().lines().count() == 1, "{}", text(&o));
}

#[test]
fn bad_configs_and_evaluation_seeds_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    type Edits<'a> = &'a [(&'a str, &'a str, &'a str)];
    // Out-of-range values used to pass the check, print the start line and fail in the learner
    // with exit 1 and a Debug dump of the section; now they are refused like unknown keys.
    let cases: [(Edits, &str); 9] = [
        (&[("run", "actorz", "2")], "actorz"),
        (&[("learner", "batch_size", "\"big\"")], "batch_size"),
        (&[("run", "base_seed", "1000000000")], "run.base_seed"),
        (&[("run", "scenarios", "[\"no-such-junction\"]")], "no-such-junction"),
        (&[("learner", "gamma", "1.5")], "key `learner.gamma`: must be in [0, 1], got 1.5"),
        (&[("learner", "batch_size", "0")], "key `learner.batch_size`: must be ≥ 1, got 0"),
        (&[("replay", "alpha", "-0.1")], "key `replay.alpha`: must be in [0, 1], got -0.1"),
        (&[("learner", "device", "\"gpu\"")], "\"gpu\""),
        // Refused on any machine: without CUDA for want of it, with it for want of a 100th GPU.
        (&[("learner", "device", "\"cuda:99\"")], "learner.device = \"cuda:99\""),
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
