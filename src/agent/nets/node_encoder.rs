//! Node encoder (paper Sec. IV-C-2): an MLP applied to each node's 10-d motion state
//! c_k = {x, y, d, ψ, vx, vy, ax, ay, w, l} → e_k.

use serde::{Deserialize, Serialize};
use tch::{nn, nn::Module, Tensor};

/// Sizes of the node encoder MLP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeEncoderConfig {
    /// Features per node (10 in the paper).
    pub features: i64,
    /// Hidden widths, each followed by ReLU.
    pub hidden: Vec<i64>,
    /// e_k's size (128 in the paper).
    pub out: i64,
}

impl Default for NodeEncoderConfig {
    fn default() -> Self {
        NodeEncoderConfig { features: 10, hidden: vec![64], out: 128 }
    }
}

/// The node encoder, c_k → e_k, applied to every node slot.
#[derive(Debug)]
pub struct NodeEncoder {
    layers: Vec<nn::Linear>,
}

impl NodeEncoder {
    /// An MLP with its layers `fc1`, `fc2`, … under `p`.
    pub fn new(p: nn::Path, cfg: &NodeEncoderConfig) -> NodeEncoder {
        let widths: Vec<i64> =
            std::iter::once(cfg.features).chain(cfg.hidden.iter().copied()).chain([cfg.out]).collect();
        let layers = widths
            .windows(2)
            .enumerate()
            .map(|(i, w)| nn::linear(&p / format!("fc{}", i + 1), w[0], w[1], Default::default()))
            .collect();
        NodeEncoder { layers }
    }

    /// `[B, N, features]` → `[B, N, out]`; ReLU after every layer (e_k feeds attention as a feature).
    pub fn forward(&self, nodes: &Tensor) -> Tensor {
        self.layers.iter().fold(nodes.shallow_clone(), |x, l| l.forward(&x).relu())
    }
}
