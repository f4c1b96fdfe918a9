//! The D3QN learner without SUMO: it learns the known optimal Q of a tiny graph-observed MDP, syncs
//! its target network every T steps, is reproducible from its seed, and refuses non-finite steps.

mod agent_support;

use agent_support::*;
use dqgat::agent::d3qn::{D3qn, D3qnConfig};
use dqgat::agent::nets::Mode;
use dqgat::agent::replay::{BitplaneCodec, ObservationCodec, PrioritizedReplay, ReplayConfig, Transition};
use dqgat::agent::AgentError;
use rand::Rng;
use tch::{Device, Kind, Tensor};

/// A replay filled with `count` random (s, a) transitions of the chain.
fn chain_replay(count: usize, seed: u64) -> PrioritizedReplay<BitplaneCodec> {
    let cfg = ReplayConfig { capacity: count, beta_anneal_samples: 2000, ..ReplayConfig::default() };
    let mut replay = PrioritizedReplay::new(cfg, codec()).unwrap();
    let mut rng = rng(seed);
    for i in 0..count {
        let s = rng.gen_range(0..STATES);
        let a = rng.gen_range(0..2i64);
        let (reward, next) = step(s, a);
        let (obs, next_obs) = (observe(s, &mut rng), observe(next.unwrap_or(0), &mut rng));
        let t = Transition { obs: &obs, action: a, reward, next_obs: &next_obs, done: next.is_none() };
        replay.push(i as u32, t).unwrap();
    }
    replay
}

fn snapshot(learner: &D3qn) -> Vec<(String, Tensor)> {
    // Trainable parameters (batch-norm running statistics move with every training-mode forward).
    let vars = learner.online_vars().variables().into_iter().filter(|(_, t)| t.requires_grad());
    let mut v: Vec<_> = vars.map(|(k, t)| (k, t.copy())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

const STEPS: usize = 1000;

#[test]
fn the_learner_finds_the_optimal_q_of_a_graph_observed_chain() {
    let cfg = D3qnConfig { learning_rate: 2e-3, target_sync_every: 50, ..small_learner() };
    solves_the_chain(cfg, STEPS);
}

/// The default recipe's (configs/cpu.toml) batch of 128 and soft target updates (τ = 0.005 after every step)
/// instead of hard copies: the same chain, the same accuracy. A soft target trails the online network by
/// about 1/τ = 200 steps per backup along the chain, so it takes three times the hard-copy test's steps
/// (1,000 left Q 0.2 off).
#[test]
fn the_learner_finds_the_optimal_q_with_the_default_recipes_batch_and_soft_target() {
    let cfg = D3qnConfig { learning_rate: 2e-3, batch_size: 128, target_tau: Some(0.005), ..small_learner() };
    solves_the_chain(cfg, 3 * STEPS);
}

fn solves_the_chain(cfg: D3qnConfig, steps: usize) {
    tch::set_num_threads(1); // steadier than two threads when the parallel tests share the cores
    let start = std::time::Instant::now();
    let mut replay = chain_replay(600, 3);
    let mut learner = D3qn::new(&small_net(), cfg, Device::Cpu).unwrap();
    for _ in 0..steps {
        learner.train_step(&mut replay).unwrap();
    }
    eprintln!("{steps} steps in {:.1} s", start.elapsed().as_secs_f64());
    let q_star = optimal_q(small_learner().gamma);
    let mut rng = rng(99);
    let codec = codec();
    for (s, want) in q_star.iter().enumerate() {
        let stored: Vec<_> = (0..16).map(|_| codec.encode(&observe(s, &mut rng)).unwrap()).collect();
        let obs = codec.decode_batch(&stored.iter().collect::<Vec<_>>());
        let q = tch::no_grad(|| learner.online().q_values(&obs, Mode::EVAL)).unwrap();
        for (a, &q_star) in want.iter().enumerate() {
            let worst = (q.select(1, a as i64) - q_star).abs().max().double_value(&[]);
            assert!(worst < 0.1, "state {s} action {a}: Q within {worst:.3} of Q* = {q_star:.3}");
        }
        if (want[0] - want[1]).abs() > 0.1 {
            let greedy = learner.act(&obs, Mode::EVAL).unwrap();
            let best = if want[0] > want[1] { 0 } else { 1 };
            assert!(greedy.iter().all(|&g| g == best), "state {s}: greedy {greedy:?}, optimal {best}");
        }
    }
}

#[test]
fn the_target_network_is_synced_every_t_steps() {
    let mut replay = chain_replay(64, 4);
    let cfg = D3qnConfig { target_sync_every: 3, ..small_learner() };
    let mut learner = D3qn::new(&small_net(), cfg, Device::Cpu).unwrap();
    let same = |l: &D3qn| {
        let target = l.target_vars().variables();
        l.online_vars().variables().iter().all(|(k, v)| v.equal(&target[k]))
    };
    assert!(same(&learner), "the target starts as a copy");
    let synced: Vec<bool> = (0..6).map(|_| learner.train_step(&mut replay).unwrap().synced_target).collect();
    assert_eq!(synced, [false, false, true, false, false, true]);
    assert!(same(&learner), "synced after step 6");
    learner.train_step(&mut replay).unwrap();
    assert!(!same(&learner), "the online net moves on alone");
}

#[test]
fn the_same_seed_gives_the_same_training_run() {
    // Fixed before both runs: the learning test in this binary also sets 1, and float reductions
    // are only reproducible at a fixed thread count.
    tch::set_num_threads(1);
    let run = || {
        let mut replay = chain_replay(64, 5);
        let mut learner = D3qn::new(&small_net(), small_learner(), Device::Cpu).unwrap();
        (0..5).map(|_| learner.train_step(&mut replay).unwrap().loss).collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn a_non_finite_loss_stops_training_and_leaves_the_weights_untouched() {
    let mut replay = chain_replay(64, 6);
    let mut learner = D3qn::new(&small_net(), small_learner(), Device::Cpu).unwrap();
    learner.train_step(&mut replay).unwrap();
    let before = snapshot(&learner);
    let mut batch = replay.sample(32, learner.rng()).unwrap();
    batch.rewards = batch.rewards.copy();
    let _ = batch.rewards.get(3).fill_(f64::NAN);
    let err = learner.learn(&batch).unwrap_err();
    assert!(matches!(err, AgentError::NonFinite { step: 1, what, .. } if what.starts_with("batch")), "{err}");
    assert!(err.to_string().contains("last good"), "{err}");
    // Finite inputs whose squared TD error overflows f32.
    batch.rewards = Tensor::ones([32], (Kind::Float, Device::Cpu)) * 1e30;
    let err = learner.learn(&batch).unwrap_err();
    assert!(matches!(err, AgentError::NonFinite { step: 1, what: "loss", .. }), "{err}");
    assert_eq!(learner.grad_steps(), 1);
    for ((name, a), (_, b)) in before.iter().zip(snapshot(&learner)) {
        assert!(a.equal(&b), "{name} changed");
    }
}

/// bf16 autocast changes a gradient step only by bf16 rounding: from the same weights and batch,
/// the loss, the mean Q and the gradient's norm stay within a few per cent of the fp32 step's, and
/// the master weights stay fp32.
#[test]
fn a_bf16_step_stays_close_to_the_fp32_step() {
    tch::set_num_threads(1);
    let learner = |bf16| D3qn::new(&small_net(), D3qnConfig { bf16, ..small_learner() }, Device::Cpu).unwrap();
    let (mut fp32, mut bf16) = (learner(false), learner(true));
    let mut replay = chain_replay(64, 5);
    let batch = replay.sample(32, &mut rng(1)).unwrap();
    let (a, b) = (fp32.learn(&batch).unwrap(), bf16.learn(&batch).unwrap());
    let close = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * x.abs().max(1e-3);
    assert!(close(a.loss, b.loss, 0.05), "loss fp32 {} vs bf16 {}", a.loss, b.loss);
    assert!(close(a.mean_q, b.mean_q, 0.05), "mean Q fp32 {} vs bf16 {}", a.mean_q, b.mean_q);
    assert!(close(a.grad_norm, b.grad_norm, 0.1), "gradient norm fp32 {} vs bf16 {}", a.grad_norm, b.grad_norm);
    for (name, w) in snapshot(&bf16) {
        assert_eq!(w.kind(), Kind::Float, "{name}: master weights stay fp32");
    }
}
