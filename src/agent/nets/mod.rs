//! The Q-networks of Fig. 2, one block per file: [`bev_encoder`] (ResNet-18 family) → z,
//! [`node_encoder`] (MLP) → e_k, g_k = [e_k ‖ z], [`gat`] (two graph-attention layers) or [`gcn`]
//! (the GCN baselines) → h_1, [`dueling`] head of [`noisy_linear`] layers → Q. [`qnet`] assembles
//! them and selects the variant from its config.

pub mod bev_encoder;
pub mod bev_spec;
pub mod dueling;
pub mod flops;
pub mod gat;
pub mod gcn;
pub mod node_encoder;
pub mod noisy_linear;
pub mod qnet;

pub use qnet::{Attention, QNet, QNetConfig, QOutput, Variant};
use tch::{Device, Kind, Tensor};

/// How a forward pass behaves. Batch-norm statistics and exploration noise are separate switches
/// because acting during training wants noise but running statistics (a batch of one has none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mode {
    /// Batch norm normalises with the batch's statistics (and updates the running ones).
    pub batch_stats: bool,
    /// Noisy layers draw fresh factorised noise; off = their mean weights (deterministic).
    pub noise: bool,
}

impl Mode {
    /// Gradient steps: batch statistics and noise.
    pub const TRAIN: Mode = Mode { batch_stats: true, noise: true };
    /// Acting while training: exploration noise, running statistics.
    pub const EXPLORE: Mode = Mode { batch_stats: false, noise: true };
    /// Evaluation and deployment: deterministic.
    pub const EVAL: Mode = Mode { batch_stats: false, noise: false };
}

/// A batch of observations in the observation issue's format.
#[derive(Debug)]
pub struct Observation {
    /// `[B, C, H, W]`; binary planes as `u8` or `f32` (converted to `f32` on entry).
    pub bev: Tensor,
    /// `[B, N, F]` node features, node 0 the ego.
    pub nodes: Tensor,
    /// `[B, N]` bool, true for real nodes; node 0 (the ego) must be real.
    pub mask: Tensor,
}

impl Observation {
    /// Zeros of the given shape with only the ego node real: a shape probe for tests and benches.
    pub fn zeros(batch: i64, bev: [i64; 3], nodes: i64, features: i64) -> Observation {
        let mask = Tensor::zeros([batch, nodes], (Kind::Bool, Device::Cpu));
        let _ = mask.narrow(1, 0, 1).fill_(1);
        Observation {
            bev: Tensor::zeros([batch, bev[0], bev[1], bev[2]], (Kind::Float, Device::Cpu)),
            nodes: Tensor::zeros([batch, nodes, features], (Kind::Float, Device::Cpu)),
            mask,
        }
    }

    pub fn batch_size(&self) -> i64 {
        self.bev.size()[0]
    }

    /// The rows `index` (an int64 tensor) of every field.
    pub fn select(&self, index: &Tensor) -> Observation {
        Observation {
            bev: self.bev.index_select(0, index),
            nodes: self.nodes.index_select(0, index),
            mask: self.mask.index_select(0, index),
        }
    }

    pub fn to_device(&self, device: Device) -> Observation {
        Observation {
            bev: self.bev.to_device(device),
            nodes: self.nodes.to_device(device),
            mask: self.mask.to_device(device),
        }
    }
}

/// Parameters of a var store, counted.
pub fn parameter_count(vs: &tch::nn::VarStore) -> i64 {
    vs.trainable_variables().iter().map(|t| t.numel() as i64).sum()
}
