use super::*;
use crate::agent::batch::HostInput;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn shape() -> InputShape {
    InputShape { channels: 2, height: 4, width: 8, nodes: 3, features: 2, speed_planes: 0 }
}

/// NetInput number `t`: distinct per t, with a varying number of real nodes.
fn obs(t: usize) -> HostInput {
    let s = shape();
    HostInput {
        bev: (0..s.pixels()).map(|i| ((i + t) % 3 == 0) as u8).collect(),
        nodes: (0..s.nodes * s.features).map(|i| (t * 10 + i) as f32).collect(),
        mask: vec![true, t % 2 == 0, true],
    }
}

fn replay(capacity: usize) -> PrioritizedReplay<BitplaneCodec> {
    let cfg = ReplayConfig { capacity, beta_anneal_samples: 100, ..ReplayConfig::default() };
    PrioritizedReplay::new(cfg, BitplaneCodec::new(shape()).unwrap()).unwrap()
}

/// Pushes an episode of `steps` consecutive transitions s_t → s_{t+1} on `stream`.
fn push_episode(r: &mut PrioritizedReplay<BitplaneCodec>, stream: u32, from: usize, steps: usize) {
    for t in from..from + steps {
        let (s, s2) = (obs(t), obs(t + 1));
        let tr = Transition {
            obs: &s,
            action: (t % 5) as i64,
            reward: t as f32,
            next_obs: &s2,
            done: t + 1 == from + steps,
        };
        r.push(stream, tr).unwrap();
    }
}

/// Row `row`'s pixels (the codec hands the BEV over bit-packed).
fn bev_of(o: &NetInput, row: i64) -> Vec<u8> {
    let s = shape();
    let planes = [s.channels as i64, s.height as i64, s.width as i64];
    let bev = crate::agent::nets::unpack_bev(&o.bev, planes, tch::Kind::Uint8).unwrap();
    let t = bev.get(row).flatten(0, -1);
    let mut v = vec![0u8; t.numel()];
    let len = v.len();
    t.copy_data(&mut v, len);
    v
}

#[test]
fn new_transitions_get_the_largest_priority_and_updates_use_abs_td_plus_eps() {
    let mut r = replay(8);
    push_episode(&mut r, 0, 0, 3);
    assert!((0..3).all(|i| r.probability(i) == 1.0 / 3.0));
    r.update_priorities(&[0, 1, 2], &[3.0, -1.0, 0.0]);
    let p = |d: f64| (d + 1e-6f64).powf(0.6);
    let total = p(3.0) + p(1.0) + p(0.0);
    assert!((r.probability(0) - p(3.0) / total).abs() < 1e-12);
    assert!((r.probability(1) - p(1.0) / total).abs() < 1e-12, "|δ| is used");
    assert!(r.probability(2) > 0.0, "ε keeps δ = 0 sampleable");
    push_episode(&mut r, 0, 10, 1);
    assert!((r.tree.get(3) - p(3.0)).abs() < 1e-12, "new ones enter at the max priority seen");
}

#[test]
fn sampling_frequency_tracks_priority_and_weights_correct_for_it() {
    let mut r = replay(4);
    push_episode(&mut r, 0, 0, 4);
    r.update_priorities(&[0, 1, 2, 3], &[0.1, 1.0, 2.0, 4.0]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut counts = [0usize; 4];
    let draws = 4000;
    for _ in 0..draws {
        let b = r.sample(4, &mut rng).unwrap();
        for &i in &b.indices {
            counts[i] += 1;
        }
        // w_i ∝ (N·P(i))^−β, normalised by the batch maximum.
        let beta = r.cfg.beta(r.samples - 1);
        let raw: Vec<f64> = b.indices.iter().map(|&i| (4.0 * r.probability(i)).powf(-beta)).collect();
        let max = raw.iter().cloned().fold(0.0, f64::max);
        let w = Vec::<f32>::try_from(&b.weights).unwrap();
        for (wi, ri) in w.iter().zip(&raw) {
            assert!((*wi as f64 - ri / max).abs() < 1e-5);
        }
    }
    let n = (draws * 4) as f64;
    for (i, &c) in counts.iter().enumerate() {
        let expected = r.probability(i);
        // Stratified sampling has less variance than i.i.d.; the binomial bound is conservative.
        let tol = 5.0 * (expected * (1.0 - expected) / n).sqrt();
        assert!((c as f64 / n - expected).abs() < tol, "slot {i}: {} vs {expected}", c as f64 / n);
    }
}

#[test]
fn beta_anneals_linearly_to_one() {
    let cfg = ReplayConfig { beta0: 0.4, beta_anneal_samples: 100, ..ReplayConfig::default() };
    assert_eq!(cfg.beta(0), 0.4);
    assert!((cfg.beta(50) - 0.7).abs() < 1e-12);
    assert_eq!(cfg.beta(100), 1.0);
    assert_eq!(cfg.beta(10_000), 1.0);
}

#[test]
fn consecutive_steps_share_next_observations_and_decode_exactly() {
    let mut r = replay(64);
    push_episode(&mut r, 0, 0, 10);
    push_episode(&mut r, 1, 100, 5);
    assert_eq!(r.shared_next_count(), 9 + 4, "all but each episode's last step share s′");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let b = r.sample(15, &mut rng).unwrap();
    for (row, &slot) in b.indices.iter().enumerate() {
        let t = r.slots[slot].reward as usize;
        assert_eq!(bev_of(&b.obs, row as i64), obs(t).bev);
        assert_eq!(bev_of(&b.next_obs, row as i64), obs(t + 1).bev, "slot {slot}");
        assert_eq!(b.actions.int64_value(&[row as i64]), (t % 5) as i64);
    }
}

#[test]
fn fifo_overwrite_keeps_shared_next_observations_valid() {
    let mut r = replay(7);
    push_episode(&mut r, 0, 0, 30); // wraps the ring four times
    assert_eq!(r.len(), 7);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..20 {
        let b = r.sample(7, &mut rng).unwrap();
        for (row, &slot) in b.indices.iter().enumerate() {
            let t = r.slots[slot].reward as usize;
            assert!(t >= 23, "only the newest 7 remain, found step {t}");
            assert_eq!(bev_of(&b.next_obs, row as i64), obs(t + 1).bev);
        }
    }
}

#[test]
fn the_same_seed_draws_the_same_batches() {
    let mut a = replay(32);
    let mut b = replay(32);
    push_episode(&mut a, 0, 0, 20);
    push_episode(&mut b, 0, 0, 20);
    let (mut ra, mut rb) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(9));
    for _ in 0..5 {
        assert_eq!(a.sample(8, &mut ra).unwrap().indices, b.sample(8, &mut rb).unwrap().indices);
    }
}

#[test]
fn save_and_load_round_trip() {
    let dir = std::env::temp_dir().join(format!("dqgat-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("replay.bin");
    let mut r = replay(16);
    push_episode(&mut r, 0, 0, 12);
    push_episode(&mut r, 3, 50, 9); // wraps
    r.update_priorities(&[1, 4, 9], &[2.0, 0.5, 7.0]);
    let _ = r.sample(4, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    r.save(&path).unwrap();
    let mut back = PrioritizedReplay::load(&path, BitplaneCodec::new(shape()).unwrap()).unwrap();
    assert_eq!(
        (back.len(), back.pushes, back.samples, back.max_priority),
        (r.len(), r.pushes, r.samples, r.max_priority)
    );
    assert_eq!(back.tree.priorities(), r.tree.priorities());
    assert_eq!(back.last_of_stream, r.last_of_stream);
    for (x, y) in back.slots.iter().zip(&r.slots) {
        assert_eq!(
            (x.push, x.action, x.reward, x.done, &x.obs, &x.next),
            (y.push, y.action, y.reward, y.done, &y.obs, &y.next)
        );
    }
    let (s1, s2) = (
        r.sample(6, &mut ChaCha8Rng::seed_from_u64(5)).unwrap(),
        back.sample(6, &mut ChaCha8Rng::seed_from_u64(5)).unwrap(),
    );
    assert_eq!(s1.indices, s2.indices);
    assert!(s1.next_obs.bev.equal(&s2.next_obs.bev) && s1.weights.equal(&s2.weights));

    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = PrioritizedReplay::load(&path, BitplaneCodec::new(shape()).unwrap()).err().unwrap().to_string();
    assert!(err.contains("unreadable"), "{err}");
    std::fs::write(&path, b"not a replay at all").unwrap();
    let err = PrioritizedReplay::load(&path, BitplaneCodec::new(shape()).unwrap()).err().unwrap().to_string();
    assert!(err.contains("not a dqgat replay file"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What broke: a replay file had no checksum, so a damaged byte inside a compressed BEV could
/// load as a different observation. Every byte of the file is now covered.
#[test]
fn a_flipped_byte_anywhere_in_a_saved_replay_is_refused() {
    let dir = std::env::temp_dir().join(format!("dqgat-replay-crc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("replay.bin");
    let mut r = replay(6);
    push_episode(&mut r, 0, 0, 4);
    push_episode(&mut r, 1, 10, 4);
    r.save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let codec = || BitplaneCodec::new(shape()).unwrap();
    PrioritizedReplay::load(&path, codec()).unwrap();
    let (mut refused, mut checksum) = (0, 0);
    for at in 0..bytes.len() {
        let mut damaged = bytes.clone();
        damaged[at] ^= 0x10;
        std::fs::write(&path, &damaged).unwrap();
        let err = PrioritizedReplay::load(&path, codec()).err().map(|e| e.to_string());
        assert!(err.is_some(), "byte {at} of {} flipped and the replay still loaded", bytes.len());
        refused += 1;
        checksum += err.unwrap().contains("checksum") as usize;
    }
    assert!(checksum > refused / 2, "most flips are caught by the checksum: {checksum} of {refused}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sampling_more_than_is_stored_is_an_error() {
    let mut r = replay(8);
    push_episode(&mut r, 0, 0, 2);
    let err = r.sample(4, &mut ChaCha8Rng::seed_from_u64(0)).err().unwrap();
    assert!(matches!(err, AgentError::NotEnoughSamples { have: 2, need: 4 }));
}
