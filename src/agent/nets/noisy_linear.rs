//! Factorised-Gaussian noisy linear layer (Fortunato et al. 2018, "Noisy Networks for
//! Exploration", Sec. 3.2): y = (μ_b + σ_b ⊙ ε_b) + (μ_W + σ_W ⊙ ε_W) x with ε_W = f(ε_out) f(ε_in)ᵀ,
//! ε_b = f(ε_out), f(x) = sgn(x)·√|x|. Noise is drawn on every forward with noise on, from the
//! network's own seeded [`NoiseSource`] (not tch's process-global generator, so two learners in
//! one process never perturb each other's streams); with noise off the layer is the deterministic
//! mean layer.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};
use tch::{nn, Tensor};

/// The seeded generator shared by all noisy layers of one network.
#[derive(Debug, Clone)]
pub struct NoiseSource(Arc<Mutex<ChaCha8Rng>>);

impl NoiseSource {
    /// A stream seeded with `seed`.
    pub fn new(seed: u64) -> NoiseSource {
        NoiseSource(Arc::new(Mutex::new(ChaCha8Rng::seed_from_u64(seed))))
    }

    /// Position in the stream (for checkpoints).
    pub fn position(&self) -> u128 {
        self.0.lock().expect("noise source poisoned").get_word_pos()
    }

    /// Moves the stream to `words`, a position from [`NoiseSource::position`].
    pub fn set_position(&self, words: u128) {
        self.0.lock().expect("noise source poisoned").set_word_pos(words)
    }

    /// f(ε) = sgn(ε)·√|ε| of n standard normals (Box–Muller), as a tensor like `like`.
    pub fn scaled_normals(&self, n: i64, like: &Tensor) -> Tensor {
        let mut rng = self.0.lock().expect("noise source poisoned");
        let values: Vec<f32> = (0..n)
            .map(|_| {
                let (u1, u2): (f64, f64) = (1.0 - rng.gen::<f64>(), rng.gen::<f64>());
                let e = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                (e.signum() * e.abs().sqrt()) as f32
            })
            .collect();
        Tensor::from_slice(&values).to_device(like.device()).to_kind(like.kind())
    }
}

/// Which noise a forward pass draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Noise {
    /// The mean weights (deterministic).
    Off,
    /// One draw for the whole batch (the paper; what gradient steps use).
    Shared,
    /// An independent draw per row of a `[B, fan_in]` batch: each actor in a batched inference
    /// call explores on its own instead of all of them following one perturbed network.
    PerSample,
}

impl From<bool> for Noise {
    fn from(on: bool) -> Noise {
        if on {
            Noise::Shared
        } else {
            Noise::Off
        }
    }
}

/// Initialisation of a noisy linear layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoisyLinearConfig {
    /// σ₀ of the paper's initialisation: σ = σ₀ / √fan_in.
    pub sigma0: f64,
}

impl Default for NoisyLinearConfig {
    fn default() -> Self {
        NoisyLinearConfig { sigma0: 0.5 }
    }
}

/// A factorised-Gaussian noisy linear layer, `fan_in` → `fan_out`.
#[derive(Debug)]
pub struct NoisyLinear {
    weight_mu: Tensor,
    weight_sigma: Tensor,
    bias_mu: Tensor,
    bias_sigma: Tensor,
    fan_in: i64,
    fan_out: i64,
    noise: NoiseSource,
}

impl NoisyLinear {
    /// A layer under `p`: μ uniform in ±1/√fan_in, σ = σ₀/√fan_in, noise from `noise`.
    pub fn new(p: nn::Path, fan_in: i64, fan_out: i64, cfg: NoisyLinearConfig, noise: &NoiseSource) -> NoisyLinear {
        let bound = 1.0 / (fan_in as f64).sqrt();
        let sigma = cfg.sigma0 / (fan_in as f64).sqrt();
        let uniform = nn::Init::Uniform { lo: -bound, up: bound };
        NoisyLinear {
            weight_mu: p.var("weight_mu", &[fan_out, fan_in], uniform),
            weight_sigma: p.var("weight_sigma", &[fan_out, fan_in], nn::Init::Const(sigma)),
            bias_mu: p.var("bias_mu", &[fan_out], uniform),
            bias_sigma: p.var("bias_sigma", &[fan_out], nn::Init::Const(sigma)),
            fan_in,
            fan_out,
            noise: noise.clone(),
        }
    }

    /// `x: [.., fan_in]` → `[.., fan_out]` (per-sample noise needs `x: [B, fan_in]`).
    pub fn forward(&self, x: &Tensor, noise: impl Into<Noise>) -> Tensor {
        let mean = x.linear(&self.weight_mu, Some(&self.bias_mu));
        let (eps_in, eps_out) = match noise.into() {
            Noise::Off => return mean,
            Noise::PerSample if x.dim() == 2 => {
                let b = x.size()[0];
                let eps_in = self.noise.scaled_normals(b * self.fan_in, x).view([b, self.fan_in]);
                (eps_in, self.noise.scaled_normals(b * self.fan_out, x).view([b, self.fan_out]))
            }
            Noise::Shared | Noise::PerSample => {
                (self.noise.scaled_normals(self.fan_in, x), self.noise.scaled_normals(self.fan_out, x))
            }
        };
        // (σ_W ⊙ ε_out ε_inᵀ) x = ε_out ⊙ (σ_W (ε_in ⊙ x)): never materialises the noisy matrix.
        let noisy = (x * &eps_in).linear::<Tensor>(&self.weight_sigma, None) * &eps_out;
        mean + noisy + &self.bias_sigma * eps_out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    fn layer() -> (nn::VarStore, NoisyLinear) {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let l = NoisyLinear::new(vs.root() / "l", 6, 4, NoisyLinearConfig::default(), &NoiseSource::new(11));
        (vs, l)
    }

    #[test]
    fn without_noise_it_is_the_mean_linear_layer() {
        let (_vs, l) = layer();
        let x = Tensor::randn([3, 6], (Kind::Float, Device::Cpu));
        let expected = x.matmul(&l.weight_mu.tr()) + &l.bias_mu;
        assert!(l.forward(&x, false).allclose(&expected, 1e-6, 1e-6, false));
        assert!(l.forward(&x, false).equal(&l.forward(&x, false)));
    }

    #[test]
    fn with_noise_it_matches_the_explicit_factorised_matrix() {
        let (_vs, l) = layer();
        let x = Tensor::randn([3, 6], (Kind::Float, Device::Cpu));
        let start = l.noise.position();
        let y = l.forward(&x, true);
        l.noise.set_position(start);
        let (ei, eo) = (l.noise.scaled_normals(6, &x), l.noise.scaled_normals(4, &x));
        let w = &l.weight_mu + &l.weight_sigma * eo.unsqueeze(1).matmul(&ei.unsqueeze(0));
        let b = &l.bias_mu + &l.bias_sigma * &eo;
        assert!(y.allclose(&(x.matmul(&w.tr()) + b), 1e-5, 1e-5, false));
        assert!(!y.equal(&l.forward(&x, true)), "fresh noise every forward");
        let normals = l.noise.scaled_normals(20_000, &x);
        let e = normals.square() * normals.sign(); // undo f: e = sgn(f)·f²
        assert!(e.mean(tch::Kind::Float).double_value(&[]).abs() < 0.03);
        assert!((e.std(true).double_value(&[]) - 1.0).abs() < 0.03, "standard normals");
    }

    #[test]
    fn per_sample_noise_perturbs_each_row_with_its_own_matrix() {
        let (_vs, l) = layer();
        let row = Tensor::randn([1, 6], (Kind::Float, Device::Cpu));
        let x = row.repeat([3, 1]);
        let start = l.noise.position();
        let y = l.forward(&x, Noise::PerSample);
        assert!(!y.get(0).allclose(&y.get(1), 1e-6, 1e-6, false), "identical inputs, different noise");
        l.noise.set_position(start);
        let ei = l.noise.scaled_normals(18, &x).view([3, 6]);
        let eo = l.noise.scaled_normals(12, &x).view([3, 4]);
        for b in 0..3 {
            let w = &l.weight_mu + &l.weight_sigma * eo.get(b).unsqueeze(1).matmul(&ei.get(b).unsqueeze(0));
            let expected = row.matmul(&w.tr()) + &l.bias_mu + &l.bias_sigma * eo.get(b);
            assert!(y.get(b).allclose(&expected.squeeze_dim(0), 1e-5, 1e-5, false), "row {b}");
        }
    }
}
