//! Shared by the agent tests: a small DQ-GAT configuration and a tiny chain MDP whose states are
//! only visible through one node of a graph-shaped observation, with a known optimal Q.
#![allow(dead_code)]

use dqgat::agent::batch::HostInput;
use dqgat::agent::d3qn::D3qnConfig;
use dqgat::agent::nets::bev_encoder::BevEncoderConfig;
use dqgat::agent::nets::gat::GatConfig;
use dqgat::agent::nets::node_encoder::NodeEncoderConfig;
use dqgat::agent::nets::{QNetConfig, Variant};
use dqgat::agent::replay::{BitplaneCodec, InputShape};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub const NODES: usize = 4;
pub const FEATURES: usize = 10;
pub const SIDE: usize = 16;

/// A small DQ-GAT: 3×16×16 BEV, 4 node slots, one ResNet stage, 2 heads of 16.
pub fn small_net() -> QNetConfig {
    let mut cfg = QNetConfig::cpu(Variant::DqGat);
    cfg.bev_spec.height = SIDE as i64;
    cfg.bev_spec.width = SIDE as i64;
    cfg.bev = BevEncoderConfig {
        input_pool: 1,
        stem_channels: 8,
        stem_kernel: 3,
        stem_stride: 2,
        stem_max_pool: false,
        widths: vec![8],
        blocks: vec![1],
        ..cfg.bev
    };
    cfg.nodes = NodeEncoderConfig { features: FEATURES as i64, hidden: vec![32], out: 32 };
    cfg.gat = GatConfig { heads: 2, hidden: 16, ..GatConfig::default() };
    cfg.head.hidden = 32;
    cfg.max_nodes = NODES as i64;
    cfg
}

/// What an env observes for [`small_net`]: the paper's layers, 16 × 16 pixels at 0.5 m/px
/// (5.5 m ahead, 2.5 m behind, ±4 m), 4 graph slots inside the box.
pub fn small_observation() -> dqgat::obs::ObservationSpec {
    let bev = dqgat::obs::BevConfig {
        ahead_m: 5.5,
        behind_m: 2.5,
        half_width_m: 4.0,
        resolution_m: 0.5,
        ..Default::default()
    };
    dqgat::obs::ObservationSpec {
        bev,
        graph: dqgat::obs::GraphConfig { max_nodes: NODES, radius_m: None, ..Default::default() },
    }
}

pub fn small_learner() -> D3qnConfig {
    D3qnConfig {
        gamma: 0.9,
        learning_rate: 1e-3,
        batch_size: 32,
        target_sync_every: 100,
        seed: 1,
        ..D3qnConfig::default()
    }
}

pub fn codec() -> BitplaneCodec {
    BitplaneCodec::new(InputShape {
        channels: 3,
        height: SIDE,
        width: SIDE,
        nodes: NODES,
        features: FEATURES,
        speed_planes: 0,
    })
    .unwrap()
}

/// The chain: states 0..5; action 0 ("go") moves one state right (reward 1 and the end past the
/// last state), action 1 ("stop") ends the episode with a reward that falls along the chain, so
/// stopping is optimal at the start and going on later.
pub const STATES: usize = 5;

pub fn stop_reward(s: usize) -> f32 {
    0.95 - 0.3 * s as f32
}

/// (reward, next state or None when terminal).
pub fn step(s: usize, a: i64) -> (f32, Option<usize>) {
    match a {
        0 if s + 1 == STATES => (1.0, None),
        0 => (0.0, Some(s + 1)),
        _ => (stop_reward(s), None),
    }
}

/// Q* by value iteration.
pub fn optimal_q(gamma: f64) -> Vec<[f64; 2]> {
    let mut q = vec![[0.0f64; 2]; STATES];
    for _ in 0..100 {
        for s in 0..STATES {
            for a in 0..2 {
                let (r, next) = step(s, a as i64);
                q[s][a] = r as f64 + next.map_or(0.0, |n| gamma * q[n][0].max(q[n][1]));
            }
        }
    }
    q
}

/// An observation of state `s`: a blank BEV, the ego at the origin, the state written into one
/// vehicle node at a random slot, the other slots padding filled with garbage.
pub fn observe(s: usize, rng: &mut ChaCha8Rng) -> HostInput {
    let mut nodes = vec![0f32; NODES * FEATURES];
    let mut mask = vec![false; NODES];
    mask[0] = true;
    for v in nodes[FEATURES..].iter_mut() {
        *v = rng.gen_range(-50.0..50.0);
    }
    let slot = rng.gen_range(1..NODES);
    mask[slot] = true;
    let marker = &mut nodes[slot * FEATURES..(slot + 1) * FEATURES];
    marker.iter_mut().for_each(|v| *v = 0.0);
    marker[0] = (s as f32 - 2.0) / 2.0;
    marker[1] = 1.0;
    HostInput { bev: vec![0; 3 * SIDE * SIDE], nodes, mask }
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}
