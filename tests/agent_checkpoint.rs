//! Checkpoints: a save/load round trip, weights readable by Python's `safetensors` package, and
//! clear errors for another architecture or a corrupt file.

mod agent_support;

use agent_support::*;
use dqgat::agent::checkpoint::{self, TrainingCounters};
use dqgat::agent::d3qn::D3qn;
use dqgat::agent::nets::{Mode, QNetConfig, Variant};
use dqgat::agent::replay::{ObservationCodec, PrioritizedReplay, ReplayConfig, Transition};
use dqgat::agent::AgentError;
use std::path::{Path, PathBuf};
use tch::Device;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dqgat-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A learner after a few gradient steps on the chain MDP.
fn trained(net: &QNetConfig) -> D3qn {
    let mut replay = PrioritizedReplay::new(ReplayConfig { capacity: 64, ..Default::default() }, codec()).unwrap();
    let mut r = rng(1);
    for i in 0..64 {
        let (o, n) = (observe(i % STATES, &mut r), observe((i + 1) % STATES, &mut r));
        replay.push(0, Transition { obs: &o, action: (i % 2) as i64, reward: 0.5, next_obs: &n, done: false }).unwrap();
    }
    let mut learner = D3qn::new(net, small_learner(), Device::Cpu).unwrap();
    for _ in 0..3 {
        learner.train_step(&mut replay).unwrap();
    }
    learner
}

fn save(dir: &Path, learner: &D3qn) {
    checkpoint::save(dir, learner, TrainingCounters { env_steps: 640, episodes: 7, ..Default::default() }).unwrap();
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
    assert!(err.contains("cannot read checkpoint"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
