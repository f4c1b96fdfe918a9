//! Dueling head (Wang et al. 2016; paper Eq. 5): value and advantage streams, each an MLP of noisy
//! linear layers, combined as Q = V + A − mean_a A so that V and A are identifiable.

use super::noisy_linear::{Noise, NoiseSource, NoisyLinear, NoisyLinearConfig};
use serde::{Deserialize, Serialize};
use tch::{nn, Tensor};

/// Sizes of the dueling head.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DuelingConfig {
    /// Hidden width of each stream (one hidden layer).
    pub hidden: i64,
    /// Initialisation of the streams' noisy layers.
    pub noisy: NoisyLinearConfig,
}

impl Default for DuelingConfig {
    fn default() -> Self {
        DuelingConfig { hidden: 256, noisy: NoisyLinearConfig::default() }
    }
}

/// One stream: noisy → ReLU → noisy.
#[derive(Debug)]
struct Stream {
    hidden: NoisyLinear,
    out: NoisyLinear,
}

impl Stream {
    fn new(p: nn::Path, input: i64, hidden: i64, out: i64, cfg: NoisyLinearConfig, noise: &NoiseSource) -> Stream {
        Stream {
            hidden: NoisyLinear::new(&p / "fc1", input, hidden, cfg, noise),
            out: NoisyLinear::new(&p / "fc2", hidden, out, cfg, noise),
        }
    }

    fn forward(&self, x: &Tensor, noise: Noise) -> Tensor {
        self.out.forward(&self.hidden.forward(x, noise).relu(), noise)
    }
}

/// The dueling head: value and advantage streams of noisy layers, combined into Q.
#[derive(Debug)]
pub struct DuelingHead {
    value: Stream,
    advantage: Stream,
}

/// The head's output with its two streams, for tests and diagnostics.
#[derive(Debug)]
pub struct DuelingOutput {
    /// Q = V + A − mean_a A, `[B, actions]`.
    pub q: Tensor,
    /// V, `[B, 1]`.
    pub value: Tensor,
    /// A − mean_a A, `[B, actions]`.
    pub advantage: Tensor,
}

impl DuelingHead {
    /// A head from `input` features to `actions` Q-values under `p`, its noise drawn from `noise`.
    pub fn new(p: nn::Path, input: i64, actions: i64, cfg: &DuelingConfig, noise: &NoiseSource) -> DuelingHead {
        DuelingHead {
            value: Stream::new(&p / "value", input, cfg.hidden, 1, cfg.noisy, noise),
            advantage: Stream::new(&p / "advantage", input, cfg.hidden, actions, cfg.noisy, noise),
        }
    }

    /// `h: [B, input]` → Q `[B, actions]`.
    pub fn forward(&self, h: &Tensor, noise: impl Into<Noise>) -> DuelingOutput {
        let noise = noise.into();
        let value = self.value.forward(h, noise);
        let advantage = self.advantage.forward(h, noise);
        let centred = &advantage - advantage.mean_dim(-1, true, advantage.kind());
        DuelingOutput { q: &value + &centred, value, advantage: centred }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn q_is_value_plus_zero_mean_advantage() {
        tch::manual_seed(5);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = DuelingConfig { hidden: 16, ..Default::default() };
        let head = DuelingHead::new(vs.root() / "head", 8, 5, &cfg, &NoiseSource::new(0));
        let h = Tensor::randn([4, 8], (Kind::Float, Device::Cpu));
        for noise in [false, true] {
            let out = head.forward(&h, noise);
            assert_eq!(out.q.size(), [4, 5]);
            let mean_adv = out.advantage.mean_dim(-1, false, Kind::Float);
            assert!(mean_adv.abs().max().double_value(&[]) < 1e-6, "mean advantage is zero");
            let mean_q = out.q.mean_dim(-1, true, Kind::Float);
            assert!(mean_q.allclose(&out.value, 1e-5, 1e-5, false), "mean Q equals V");
        }
    }
}
