//! Env workers on live SUMO: a `WorkerEnv` hosting a TraCI env gives exactly what an in-process
//! `Env` gives (observations, rewards, outcomes, step by step and decision by decision), its
//! errors arrive as the same variants with the same messages, and `dqgat eval` on workers
//! (`--backend libsumo`, today a worker hosting a TraCI env) gives the same results as in-process.

use dqgat::env::{AnyEnv, Env, EnvConfig, EnvError, Outcome, StepResult, WorkerEnv, WorkerOptions};
use dqgat::eval::{self, EvalPlan};
use dqgat::policy::PolicySpec;
use dqgat::scenario::{Catalog, Density, Scenario};
use dqgat::sim::Backend;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
}

/// The test binary's own `dqgat`, so the test does not depend on where cargo put it.
fn options() -> WorkerOptions {
    WorkerOptions { exe: Some(env!("CARGO_BIN_EXE_dqgat").into()), ..WorkerOptions::default() }
}

/// Mostly fast actions with pauses, so that episodes last and meet traffic.
fn action(rng: &mut ChaCha8Rng) -> usize {
    if rng.gen_bool(0.7) {
        rng.gen_range(2..5)
    } else {
        rng.gen_range(0..2)
    }
}

fn same_step(local: &StepResult, worker: &StepResult, what: &str) {
    assert_eq!(worker.observation, local.observation, "{what}: observation");
    assert_eq!(worker.reward.to_bits(), local.reward.to_bits(), "{what}: reward {} vs {}", worker.reward, local.reward);
    assert_eq!(worker.outcome, local.outcome, "{what}: outcome");
}

/// Episodes of `s` from seed 1 on, the same seeded actions on both envs, each decision `k` steps
/// (k = 1: `step`), until `min_steps` steps were compared; returns the outcomes seen.
async fn compare(local: &mut Env, worker: &mut WorkerEnv, s: &Scenario, k: u32, min_steps: u64) -> Vec<Outcome> {
    let mut rng = ChaCha8Rng::seed_from_u64(7 + k as u64);
    let (mut compared, mut outcomes) = (0, Vec::new());
    for seed in 1.. {
        let a = local.reset(s, Some(Density::Regular), seed).await.unwrap();
        let b = worker.reset(s, Some(Density::Regular), seed).await.unwrap();
        assert_eq!(b, a, "seed {seed}: the reset's observation");
        loop {
            let act = action(&mut rng);
            let what = format!("{} seed {seed} step {compared}", s.name);
            let (l, w) = if k == 1 {
                ((local.step(act).await.unwrap(), 1), (worker.step(act).await.unwrap(), 1))
            } else {
                (local.step_decision(act, k).await.unwrap(), worker.step_decision(act, k).await.unwrap())
            };
            same_step(&l.0, &w.0, &what);
            assert_eq!(w.1, l.1, "{what}: steps taken");
            assert_eq!(worker.elapsed().to_bits(), local.elapsed().to_bits(), "{what}: elapsed");
            compared += l.1 as u64;
            if let Some(o) = l.0.outcome {
                outcomes.push(o);
                break;
            }
        }
        if compared >= min_steps {
            break;
        }
    }
    assert_eq!(worker.times().steps, local.times().steps);
    outcomes
}

#[tokio::test(flavor = "current_thread")]
async fn a_worker_env_matches_an_in_process_env_step_for_step() {
    let cat = catalog();
    let config = EnvConfig::default();
    let mut local = Env::new(config.clone());
    let mut worker = WorkerEnv::with_options(config, options());
    assert_eq!(worker.worker_pid(), None, "the worker starts on the first reset");
    let mut outcomes = compare(&mut local, &mut worker, cat.get("int-left").unwrap(), 1, 300).await;
    let pid = worker.worker_pid().expect("a worker runs");
    assert!(worker.sumo_pid().is_some() && worker.sumo_pid() != local.sumo_pid(), "the worker's own SUMO");
    // Another scenario on the same worker, decision by decision (one round trip each).
    outcomes.extend(compare(&mut local, &mut worker, cat.get("t-left").unwrap(), 4, 300).await);
    assert_eq!(worker.worker_pid(), Some(pid), "one worker serves every episode");
    assert_eq!(worker.scenario().map(|s| s.name.as_str()), Some("t-left"));
    assert!(outcomes.len() >= 2, "{outcomes:?}");
    local.close().await.unwrap();
    worker.close().await.unwrap();
    assert!(!std::path::Path::new(&format!("/proc/{pid}")).exists(), "closing ends and reaps the worker");
}

#[tokio::test(flavor = "current_thread")]
async fn env_errors_cross_the_worker_unchanged() {
    let cat = catalog();
    let s = cat.get("t-left").unwrap();
    // Step before reset: no worker needed to say so.
    let mut worker = WorkerEnv::with_options(EnvConfig::default(), options());
    assert!(matches!(worker.step(1).await, Err(EnvError::NotRunning)));
    assert_eq!(worker.worker_pid(), None);

    // A bad action: the same message as in process; not fatal, the episode goes on.
    let mut local = Env::new(EnvConfig::default());
    local.reset(s, None, 1).await.unwrap();
    worker.reset(s, None, 1).await.unwrap();
    let (l, w) = (local.step(9).await.unwrap_err(), worker.step(9).await.unwrap_err());
    assert!(matches!(w, EnvError::BadAction { action: 9, n: 5 }), "{w:?}");
    assert_eq!(w.to_string(), l.to_string());
    assert!(!w.is_fatal());
    same_step(&local.step(3).await.unwrap(), &worker.step(3).await.unwrap(), "after a bad action");
    local.close().await.unwrap();
    worker.close().await.unwrap();

    // No time to insert the ego: EgoNotInserted with its fields, and the worker stays.
    let config = EnvConfig { insert_timeout_s: 0.0, ..EnvConfig::default() };
    let mut local = AnyEnv::new(config.clone());
    let mut worker = AnyEnv::worker(config, options());
    for seed in [4, 5] {
        let l = local.reset(s, Some(Density::Dense), seed).await.unwrap_err();
        let w = worker.reset(s, Some(Density::Dense), seed).await.unwrap_err();
        assert!(
            matches!(&w, EnvError::EgoNotInserted { scenario, seed: got, seconds } if scenario == "t-left" && *got == seed && *seconds == 0.0),
            "{w:?}"
        );
        assert_eq!(w.to_string(), l.to_string());
        assert!(worker.sumo_pid().is_some(), "the worker and its SUMO stay up");
    }
    local.close().await.unwrap();
    worker.close().await.unwrap();
}

fn plan(backend: Backend) -> EvalPlan {
    let cat = catalog();
    let policy = PolicySpec::FsmTtc(Default::default());
    let env = EnvConfig { backend, ..policy.env_config().unwrap() };
    EvalPlan {
        policy,
        scenarios: vec![cat.get("int-left").unwrap().clone(), cat.get("t-left").unwrap().clone()],
        densities: vec![Density::Dense],
        trials: 2,
        seed_base: dqgat::env::seeds::EVALUATION_BASE,
        max_recounts: eval::DEFAULT_MAX_RECOUNTS,
        jobs: 2,
        env,
        objective: Default::default(),
        objective_from: "the paper's MDP".into(),
        progress: false,
        name: None,
    }
}

/// Eval on libsumo (two worker processes) gives the same trials as eval on TraCI in process.
#[test]
fn eval_on_workers_gives_the_in_process_results() {
    // No explicit binary: found as the `dqgat` one folder above this test's (target/*/deps/).
    let (traci, libsumo) = (eval::run(&plan(Backend::Traci)).unwrap(), eval::run(&plan(Backend::Libsumo)).unwrap());
    assert_eq!((traci.timing.backend, libsumo.timing.backend), (Backend::Traci, Backend::Libsumo));
    // results.json is the same, timing (wall time, backend) aside.
    let json = |r: &eval::EvalResults| {
        let mut v = serde_json::to_value(r).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(json(&traci), json(&libsumo));
    let (mut local, mut workers) = (traci.records, libsumo.records);
    let key = |r: &eval::TrialRecord| (r.scenario.clone(), r.trial);
    local.sort_by_key(key);
    workers.sort_by_key(key);
    assert_eq!(local.len(), 4);
    for (l, w) in local.iter().zip(&workers) {
        assert_eq!(
            (&w.scenario, w.trial, &w.outcome, w.steps, w.seed, w.reward.to_bits(), w.completion_s.map(f64::to_bits)),
            (&l.scenario, l.trial, &l.outcome, l.steps, l.seed, l.reward.to_bits(), l.completion_s.map(f64::to_bits)),
            "{w:?} vs {l:?}"
        );
    }
}
