//! Checkpoints: a save/load round trip, a resumed run that continues bit for bit, weights
//! readable by Python's `safetensors` package, clear errors for another architecture or a corrupt
//! file; the policy that drives with a saved network (`QPolicy`); and the average of checkpoints.

mod agent_support;

use agent_support::*;
use dqgat::agent::average;
use dqgat::agent::checkpoint::{self, TrainingCounters};
use dqgat::agent::d3qn::{D3qn, D3qnConfig};
use dqgat::agent::nets::{Mode, QNetConfig, Variant};
use dqgat::agent::replay::{BitplaneCodec, ObservationCodec, PrioritizedReplay, ReplayConfig, Transition};
use dqgat::agent::AgentError;
use std::path::{Path, PathBuf};
use tch::Device;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dqgat-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn chain_replay() -> PrioritizedReplay<BitplaneCodec> {
    let mut replay = PrioritizedReplay::new(ReplayConfig { capacity: 64, ..Default::default() }, codec()).unwrap();
    let mut r = rng(1);
    for i in 0..64 {
        let (o, n) = (observe(i % STATES, &mut r), observe((i + 1) % STATES, &mut r));
        let done = i % 9 == 8;
        replay.push(0, Transition { obs: &o, action: (i % 2) as i64, reward: 0.5, next_obs: &n, done }).unwrap();
    }
    replay
}

/// A learner after a few gradient steps on the chain MDP, and its replay.
fn trained_with_replay(net: &QNetConfig) -> (D3qn, PrioritizedReplay<BitplaneCodec>) {
    let mut replay = chain_replay();
    let mut learner = D3qn::new(net, small_learner(), Device::Cpu).unwrap();
    for _ in 0..3 {
        learner.train_step(&mut replay).unwrap();
    }
    (learner, replay)
}

fn trained(net: &QNetConfig) -> D3qn {
    trained_with_replay(net).0
}

fn save(dir: &Path, learner: &D3qn) {
    let counters = TrainingCounters { env_steps: 640, episodes: 7, ..Default::default() };
    checkpoint::save(dir, learner, &small_observation(), counters).unwrap();
}

#[test]
fn a_checkpoint_round_trips_weights_configs_and_counters() {
    let dir = scratch("roundtrip");
    let learner = trained(&small_net());
    save(&dir, &learner);
    let leftovers: Vec<_> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(leftovers.iter().all(|f| !f.contains("tmp")), "no temporary files remain: {leftovers:?}");

    let (back, counters) = checkpoint::load(&dir, Device::Cpu).unwrap();
    assert_eq!(counters, TrainingCounters { grad_steps: 3, env_steps: 640, episodes: 7 });
    assert_eq!(back.grad_steps(), 3);
    assert_eq!(back.net_config(), learner.net_config());
    assert_eq!(back.config(), learner.config());
    assert_eq!(back.stream_positions(), learner.stream_positions());
    for (vs, other) in [(learner.online_vars(), back.online_vars()), (learner.target_vars(), back.target_vars())] {
        let theirs = other.variables();
        for (name, t) in vs.variables() {
            assert!(t.equal(&theirs[&name]), "{name} differs after loading");
        }
    }
    let codec = codec();
    let stored = codec.encode(&observe(2, &mut rng(5))).unwrap();
    let obs = codec.decode_batch(&[&stored]);
    let q = |l: &D3qn| tch::no_grad(|| l.online().q_values(&obs, Mode::EVAL)).unwrap();
    assert!(q(&learner).equal(&q(&back)));
    let (_vs, net) = checkpoint::load_network(&dir, Device::Cpu).unwrap();
    assert!(tch::no_grad(|| net.q_values(&obs, Mode::EVAL)).unwrap().equal(&q(&learner)));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn pythons_safetensors_reads_the_weights() {
    let dir = scratch("python");
    let learner = trained(&small_net());
    save(&dir, &learner);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_safetensors.py");
    let out = std::process::Command::new("/usr/bin/python3")
        .arg(&script)
        .arg(dir.join(checkpoint::ONLINE))
        .output()
        .expect("/usr/bin/python3 must exist (run .ci/setup)");
    assert!(
        out.status.success(),
        "Python's safetensors could not read the checkpoint (run .ci/setup to install it): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ours = learner.online_vars().variables();
    assert_eq!(seen.as_object().unwrap().len(), ours.len(), "the same tensors");
    for (name, t) in ours {
        let entry = &seen[&name];
        assert_eq!(entry["dtype"], "float32", "{name}");
        assert_eq!(
            entry["shape"].as_array().unwrap().iter().map(|d| d.as_i64().unwrap()).collect::<Vec<_>>(),
            t.size()
        );
        let sum = t.to_kind(tch::Kind::Double).sum(tch::Kind::Double).double_value(&[]);
        let python = entry["sum"].as_f64().unwrap();
        assert!((sum - python).abs() <= 1e-9 * sum.abs().max(1.0), "{name}: {sum} vs {python}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn another_architecture_is_refused_with_a_clear_error() {
    let dir = scratch("arch");
    save(&dir, &trained(&small_net()));
    let mut gcn_net = small_net();
    gcn_net.variant = Variant::GcnUniform;
    let mut other = D3qn::new(&gcn_net, small_learner(), Device::Cpu).unwrap();
    let err = checkpoint::load_into(&dir, &mut other).unwrap_err();
    assert!(matches!(err, AgentError::ArchitectureMismatch { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("`dq-gat`") && text.contains("`gcn-uniform`"), "{text}");

    // A manifest edited to claim another width no longer matches the weights file.
    let manifest = dir.join(checkpoint::MANIFEST);
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    m["network"]["head"]["hidden"] = 48.into();
    std::fs::write(&manifest, m.to_string()).unwrap();
    let err = checkpoint::load(&dir, Device::Cpu).err().unwrap().to_string();
    assert!(err.contains("does not fit this network") && err.contains("head"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_corrupt_checkpoint_is_reported_as_corrupt() {
    let dir = scratch("corrupt");
    save(&dir, &trained(&small_net()));
    let weights = dir.join(checkpoint::ONLINE);
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 3]).unwrap();
    let err = checkpoint::load(&dir, Device::Cpu).err().unwrap().to_string();
    assert!(err.contains("is corrupt") && err.contains("retrain or pass a valid file"), "{err}");

    std::fs::write(dir.join(checkpoint::MANIFEST), "{ not json").unwrap();
    let err = checkpoint::load(&dir, Device::Cpu).err().unwrap().to_string();
    assert!(err.contains("is corrupt") && err.contains("manifest"), "{err}");

    let err = checkpoint::load(&dir.join("missing"), Device::Cpu).err().unwrap().to_string();
    assert!(err.contains("no checkpoint at") && err.contains("missing"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every variable of both networks and Adam's state, in name order.
fn everything(l: &D3qn) -> Vec<(String, tch::Tensor)> {
    let mut all: Vec<(String, tch::Tensor)> = Vec::new();
    for (prefix, vs) in [("online", l.online_vars()), ("target", l.target_vars())] {
        all.extend(vs.variables().into_iter().map(|(k, t)| (format!("{prefix}.{k}"), t)));
    }
    all.extend(l.optimizer().state().into_iter().map(|(k, t)| (format!("adam.{k}"), t)));
    all.sort_by(|a, b| a.0.cmp(&b.0));
    all
}

#[test]
fn a_resumed_run_continues_bit_for_bit() {
    let dir = scratch("resume");
    let (mut uninterrupted, mut replay) = trained_with_replay(&small_net());
    save(&dir, &uninterrupted);
    replay.save(&dir.join("replay.bin")).unwrap();
    let (mut resumed, _) = checkpoint::load(&dir, Device::Cpu).unwrap();
    let mut replay_back = PrioritizedReplay::load(&dir.join("replay.bin"), codec()).unwrap();
    assert_eq!(resumed.optimizer().steps(), 3);
    for _ in 0..2 {
        let a = uninterrupted.train_step(&mut replay).unwrap();
        let b = resumed.train_step(&mut replay_back).unwrap();
        assert_eq!(a.loss.to_bits(), b.loss.to_bits(), "same loss");
    }
    let (a, b) = (everything(&uninterrupted), everything(&resumed));
    assert_eq!(a.len(), b.len());
    assert!(a.iter().any(|(k, _)| k.starts_with("adam.exp_avg_sq.")), "Adam's moments are compared");
    for ((name, x), (other, y)) in a.iter().zip(&b) {
        assert_eq!(name, other);
        assert!(x.equal(y), "{name} differs between the uninterrupted and the resumed run");
    }

    // Without the optimizer state (a version-1 checkpoint) Adam restarts: the weights differ.
    let manifest = dir.join(checkpoint::MANIFEST);
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    m.as_object_mut().unwrap().remove("optimizer");
    m["version"] = 1.into();
    std::fs::write(&manifest, m.to_string()).unwrap();
    let (mut fresh_moments, _) = checkpoint::load(&dir, Device::Cpu).unwrap();
    let (mut reference, mut replay_ref) = trained_with_replay(&small_net());
    let mut replay_fresh = PrioritizedReplay::load(&dir.join("replay.bin"), codec()).unwrap();
    fresh_moments.train_step(&mut replay_fresh).unwrap();
    reference.train_step(&mut replay_ref).unwrap();
    let moved = |l: &D3qn| l.online_vars().variables()["q.head.value.fc1.weight_mu"].copy();
    assert!(!moved(&fresh_moments).equal(&moved(&reference)), "the test can tell restarted moments apart");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn init_starts_both_networks_from_a_models_online_weights_with_fresh_moments_and_counters() {
    let dir = scratch("init");
    let trained = trained(&small_net());
    save(&dir, &trained);
    // Only the online network is needed: what a shipped, inference-only model keeps.
    std::fs::remove_file(dir.join("target.safetensors")).unwrap();
    let mut fresh =
        D3qn::new(&small_net(), dqgat::agent::d3qn::D3qnConfig { seed: 9, ..small_learner() }, Device::Cpu).unwrap();
    let names: Vec<String> = trained.online_vars().variables().into_keys().collect();
    let same = |a: &D3qn, b: &tch::nn::VarStore| {
        let (x, y) = (a.online_vars().variables(), b.variables());
        names.iter().all(|k| x[k].equal(&y[k]))
    };
    assert!(!same(&fresh, trained.online_vars()), "a learner of another seed starts elsewhere");
    let manifest = checkpoint::init_from(&dir, &mut fresh).unwrap();
    assert_eq!(manifest.counters.env_steps, 640);
    assert!(same(&fresh, trained.online_vars()), "the online network takes the model's weights");
    let (t, o) = (fresh.target_vars().variables(), trained.online_vars().variables());
    assert!(names.iter().all(|k| t[k].equal(&o[k])), "so does the target network");
    assert_eq!((fresh.grad_steps(), fresh.optimizer().steps()), (0, 0), "counters and Adam start fresh");
    let mut replay = chain_replay();
    fresh.train_step(&mut replay).unwrap();

    // Another architecture is refused in one line naming the folder.
    let gcn_net = QNetConfig { variant: Variant::GcnUniform, ..small_net() };
    let mut other = D3qn::new(&gcn_net, small_learner(), Device::Cpu).unwrap();
    let err = checkpoint::init_from(&dir, &mut other).unwrap_err().to_string();
    assert!(err.contains(dir.to_str().unwrap()) && err.contains("gcn-uniform") && !err.contains('\n'), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

mod policy {
    use super::*;
    use dqgat::agent::nets::NetInput;
    use dqgat::agent::policy::{model_observation_spec, QPolicy};
    use dqgat::env::Policy;
    use dqgat::obs::{Bev, GraphBuilder, Scene, VehicleState};

    fn car(id: &str, front: [f64; 2], angle_deg: f64, speed: f64) -> VehicleState {
        VehicleState { id: id.into(), front, angle_deg, speed, accel: 0.0, length: 4.5, width: 1.8 }
    }

    /// An environment observation: the ego and two cars (their real vehicle graph) and a BEV of
    /// `side` × `side` pixels with a road band and a vehicle box.
    fn env_observation(side: usize, shift: f64) -> dqgat::obs::Observation {
        let spec = small_observation();
        let scene = Scene {
            time: 3.0,
            ego: car("ego", [0.0, 2.25], 0.0, 4.0),
            others: vec![car("a", [2.0 + shift, 12.0], 180.0, 9.0), car("b", [-6.0, 4.0], 90.0, 2.0)],
        };
        let graph = GraphBuilder::new(spec.graph, spec.bev).build(&scene);
        let data = (0..3 * side * side)
            .map(|i| {
                let (plane, r, c) = (i / (side * side), i / side % side, i % side);
                (match plane {
                    0 => c.abs_diff(side / 2) < side / 4,
                    1 => c.abs_diff(side / 2 + 1) < 2 && r > side / 3,
                    _ => r.abs_diff(side / 3) < 2 && c.abs_diff(side / 2) < 2,
                }) as u8
            })
            .collect();
        dqgat::obs::Observation { scene, bev: Bev { channels: 3, height: side, width: side, data }, graph }
    }

    #[test]
    fn a_saved_network_drives_greedily_and_deterministically() {
        let dir = scratch("policy");
        let learner = trained(&small_net());
        save(&dir, &learner);
        let mut policy = QPolicy::load(&dir).unwrap();
        assert_eq!(policy.name(), "dqgat");
        assert_eq!(policy.actions(), 5);
        let spec = model_observation_spec(&dir).unwrap();
        assert_eq!(spec, small_observation(), "the manifest records what the env observed");
        assert_eq!(policy.observation_spec(), &spec);
        policy.check_env(&spec, 5).unwrap();
        assert!(policy.check_env(&spec, 3).unwrap_err().to_string().contains("3 actions"));

        for shift in [0.0, 5.0, -3.0] {
            let obs = env_observation(SIDE, shift);
            let action = policy.act(&obs).unwrap();
            assert!(action < 5);
            assert_eq!(policy.act(&obs).unwrap(), action, "deterministic");
            assert_eq!(QPolicy::load(&dir).unwrap().act(&obs).unwrap(), action, "the same from a fresh load");
            // The fused inference network gives the learner's own evaluation-mode Q-values.
            let q = policy.q_values(&obs).unwrap();
            let input = NetInput::from_env(&[&obs], learner.net_config()).unwrap();
            let want = tch::no_grad(|| learner.online().q_values(&input, Mode::EVAL)).unwrap();
            let want = Vec::<f32>::try_from(want.squeeze_dim(0)).unwrap();
            for (a, b) in q.iter().zip(&want) {
                assert!((a - b).abs() < 1e-4, "Q {q:?} vs the learner's {want:?}");
            }
            let greedy = want.iter().enumerate().fold(0, |best, (i, v)| if *v > want[best] { i } else { best });
            assert_eq!(action, greedy, "argmax of Q");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_mismatching_bev_is_a_clear_error() {
        let dir = scratch("policy-bev");
        save(&dir, &trained(&small_net()));
        let mut policy = QPolicy::load(&dir).unwrap();
        let obs = env_observation(2 * SIDE, 0.0);
        let err = policy.try_act(&obs).unwrap_err().to_string();
        assert!(err.contains("3×32×32") && err.contains("3×16×16") && err.contains("observation spec"), "{err}");
        let refused = policy.act(&obs).unwrap_err();
        assert!(refused.policy.starts_with("dqgat (") && refused.reason == err, "{refused}");
        let mut coarse = small_observation();
        coarse.bev.resolution_m *= 2.0;
        let err = policy.check_env(&coarse, 5).unwrap_err().to_string();
        assert!(err.contains("at 1 m/px") && err.contains("trained on") && err.contains("at 0.5 m/px"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Manifests before version 3 kept the graph radius in the network config and recorded no
    /// observation: they still load, with the observation their network implied.
    #[test]
    fn a_version_2_manifest_loads_with_the_observation_its_network_implied() {
        let dir = scratch("policy-v2");
        save(&dir, &trained(&small_net()));
        let path = dir.join(checkpoint::MANIFEST);
        let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        m.as_object_mut().unwrap().remove("observation");
        m["version"] = 2.into();
        m["network"]["graph_radius_m"] = 20.0.into();
        std::fs::write(&path, serde_json::to_string(&m).unwrap()).unwrap();
        let mut want = small_observation();
        want.graph.radius_m = Some(20.0);
        assert_eq!(QPolicy::load(&dir).unwrap().observation_spec(), &want);
        m["network"]["bev_spec"]["channels"] = serde_json::json!(["map", "route", "vehicles", "occupancy"]);
        std::fs::write(&path, serde_json::to_string(&m).unwrap()).unwrap();
        let err = QPolicy::load(&dir).unwrap_err().to_string();
        assert!(err.contains("in_channels") && !err.contains('\n'), "a network unlike its own config: {err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_corrupt_or_foreign_model_is_one_readable_line() {
        let dir = scratch("policy-errors");
        let one_line = |e: AgentError| {
            let text = e.to_string();
            assert!(!text.contains('\n'), "one line: {text}");
            text
        };
        let err = one_line(QPolicy::load(&dir.join("nowhere")).unwrap_err());
        assert!(err.contains("no checkpoint at") && err.contains("nowhere"), "{err}");

        save(&dir, &trained(&small_net()));
        let weights = dir.join(checkpoint::ONLINE);
        let good = std::fs::read(&weights).unwrap();
        std::fs::write(&weights, &good[..good.len() / 2]).unwrap();
        let err = one_line(QPolicy::load(&dir).unwrap_err());
        assert!(err.contains("is corrupt") && err.contains(checkpoint::ONLINE), "{err}");
        std::fs::write(&weights, b"garbage").unwrap();
        let err = one_line(QPolicy::load(&dir).unwrap_err());
        assert!(err.contains("is corrupt"), "{err}");

        std::fs::write(&weights, &good).unwrap();
        let manifest = dir.join(checkpoint::MANIFEST);
        let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
        m["network"]["gat"]["hidden"] = 24.into();
        std::fs::write(&manifest, m.to_string()).unwrap();
        let err = one_line(QPolicy::load(&dir).unwrap_err());
        assert!(err.contains("does not fit this network") && err.contains("gat"), "{err}");
        m["network"]["variant"] = "transformer".into();
        std::fs::write(&manifest, m.to_string()).unwrap();
        let err = one_line(QPolicy::load(&dir).unwrap_err());
        assert!(err.contains("is corrupt") && err.contains("manifest"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// A learner of `small_net` built from learner seed `seed` after `steps` gradient steps.
fn trained_from_seed(seed: u64, steps: usize) -> D3qn {
    let mut replay = chain_replay();
    let mut learner = D3qn::new(&small_net(), D3qnConfig { seed, ..small_learner() }, Device::Cpu).unwrap();
    for _ in 0..steps {
        learner.train_step(&mut replay).unwrap();
    }
    learner
}

#[test]
fn the_average_of_checkpoints_is_the_mean_of_their_online_weights() {
    let (a, b, out) = (scratch("avg-a"), scratch("avg-b"), scratch("avg-out"));
    let (older, newer) = (trained_from_seed(1, 2), trained_from_seed(2, 4));
    save(&a, &older);
    save(&b, &newer);
    let done = average::average(&[a.clone(), b.clone()], &out).unwrap();
    assert_eq!(done.newest, 1, "the checkpoint with more gradient steps");
    assert_eq!(done.manifest.counters.grad_steps, 4);
    assert_eq!(done.manifest.optimizer, None, "an average has no optimizer state");
    let steps: Vec<u64> = done.record.sources.iter().map(|s| s.counters.grad_steps).collect();
    assert_eq!(steps, vec![2, 4]);

    let (vs, net) = checkpoint::load_network(&out, Device::Cpu).unwrap();
    let (x, y) = (older.online_vars().variables(), newer.online_vars().variables());
    let mut differing = 0;
    for (name, t) in vs.variables() {
        let mean = (&x[&name] + &y[&name]) / 2.0;
        let gap = (&t - &mean).abs().max().double_value(&[]);
        assert!(gap <= 1e-6, "{name} is {gap} from the mean of the two checkpoints");
        differing += !x[&name].equal(&y[&name]) as usize;
    }
    assert!(differing > 0, "the two checkpoints hold different weights");
    let obs = codec().decode_batch(&[&codec().encode(&observe(1, &mut rng(3))).unwrap()]);
    let q = tch::no_grad(|| net.q_values(&obs, Mode::EVAL)).unwrap();
    assert!(q.isfinite().all().int64_value(&[]) == 1, "the average drives");

    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join(average::RECORD)).unwrap()).unwrap();
    assert_eq!(record["sources"][0]["path"], a.display().to_string());
    let err = checkpoint::load(&out, Device::Cpu).err().unwrap();
    assert!(matches!(err, AgentError::InferenceOnly { .. }), "an average does not resume: {err}");
    for dir in [a, b, out] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn averaging_refuses_one_checkpoint_and_another_network() {
    let (a, gcn, out) = (scratch("avg1-a"), scratch("avg1-gcn"), scratch("avg1-out"));
    save(&a, &trained(&small_net()));
    let mut gcn_net = small_net();
    gcn_net.variant = Variant::GcnUniform;
    save(&gcn, &trained(&gcn_net));
    let err = average::average(std::slice::from_ref(&a), &out).unwrap_err().to_string();
    assert!(err.contains("two checkpoints or more, 1 given"), "{err}");
    let err = average::average(&[a.clone(), gcn.clone()], &out).unwrap_err();
    assert!(err.is_input_error(), "{err}");
    let text = err.to_string();
    assert!(text.contains(&gcn.display().to_string()) && text.contains("network differs"), "{text}");
    assert!(!out.join(checkpoint::MANIFEST).exists(), "nothing is written");
    for dir in [a, gcn] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}
