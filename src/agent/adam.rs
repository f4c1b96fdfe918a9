//! Adam (Kingma & Ba 2015) over a var store's trainable variables, with its state in the open so
//! checkpoints can save and restore it (tch's `nn::Optimizer` keeps Adam's moments inside
//! libtorch, out of reach). The update is libtorch's `torch::optim::Adam` without weight decay
//! or AMSGrad, per parameter with its own step count t:
//!
//! m ← β₁m + (1 − β₁)g,  v ← β₂v + (1 − β₂)g²,  p ← p − (lr / (1 − β₁ᵗ)) · m / (√v / √(1 − β₂ᵗ) + ε).
//!
//! State tensors are named `exp_avg.<var>`, `exp_avg_sq.<var>` and `step.<var>` (an int64 scalar).

use crate::agent::{positive, require, AgentError, OutOfRange};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tch::{nn, Kind, Tensor};

/// Adam's hyperparameters besides the learning rate (`[learner]`'s `adam` table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamConfig {
    /// β₁, decay rate of the first-moment (mean gradient) estimate, in [0, 1); 0.9.
    pub beta1: f64,
    /// β₂, decay rate of the second-moment (mean squared gradient) estimate, in [0, 1); 0.999.
    pub beta2: f64,
    /// ε added to the denominator √v̂ so the step stays finite, > 0; 1e-8.
    pub eps: f64,
}

impl Default for AdamConfig {
    /// PyTorch's (and tch's `nn::Adam`'s) defaults.
    fn default() -> Self {
        AdamConfig { beta1: 0.9, beta2: 0.999, eps: 1e-8 }
    }
}

impl AdamConfig {
    /// The first setting outside its range (keys relative to the learner's section).
    pub fn check(&self) -> Result<(), OutOfRange> {
        require((0.0..1.0).contains(&self.beta1), "adam.beta1", "in [0, 1)", self.beta1)?;
        require((0.0..1.0).contains(&self.beta2), "adam.beta2", "in [0, 1)", self.beta2)?;
        require(positive(self.eps), "adam.eps", "> 0", self.eps)
    }

    /// [`AdamConfig::check`] as an [`AgentError::Config`] naming the `learner` section.
    pub fn validate(&self) -> Result<(), AgentError> {
        self.check().map_err(|e| AgentError::Config(format!("learner: {e}")))
    }
}

#[derive(Debug)]
struct ParamState {
    name: String,
    param: Tensor,
    exp_avg: Tensor,
    exp_avg_sq: Tensor,
    step: u64,
}

/// Adam over a var store's trainable variables, its state in the open for checkpoints.
#[derive(Debug)]
pub struct Adam {
    cfg: AdamConfig,
    lr: f64,
    /// Trainable variables in name order.
    params: Vec<ParamState>,
}

impl Adam {
    /// Zero moments for every trainable variable of `vs`.
    pub fn new(vs: &nn::VarStore, lr: f64, cfg: AdamConfig) -> Result<Adam, AgentError> {
        cfg.validate()?;
        let vars: BTreeMap<String, Tensor> = vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        let params = tch::no_grad(|| {
            vars.into_iter()
                .map(|(name, param)| ParamState {
                    exp_avg: param.zeros_like(),
                    exp_avg_sq: param.zeros_like(),
                    name,
                    param,
                    step: 0,
                })
                .collect()
        });
        Ok(Adam { cfg, lr, params })
    }

    /// The learning rate lr every step scales the update by.
    pub fn learning_rate(&self) -> f64 {
        self.lr
    }

    /// Steps taken (of the first parameter; all move together unless some lacked a gradient).
    pub fn steps(&self) -> u64 {
        self.params.first().map_or(0, |p| p.step)
    }

    /// Zeroes every parameter's gradient.
    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            p.param.zero_grad();
        }
    }

    /// One update of every parameter that has a gradient.
    pub fn step(&mut self) {
        let AdamConfig { beta1, beta2, eps } = self.cfg;
        tch::no_grad(|| {
            for p in &mut self.params {
                let grad = p.param.grad();
                if !grad.defined() {
                    continue;
                }
                p.step += 1;
                let bias1 = 1.0 - beta1.powi(p.step.min(i32::MAX as u64) as i32);
                let bias2 = 1.0 - beta2.powi(p.step.min(i32::MAX as u64) as i32);
                let _ = p.exp_avg.g_mul_scalar_(beta1).g_add_(&(&grad * (1.0 - beta1)));
                let _ = p.exp_avg_sq.g_mul_scalar_(beta2).addcmul_(&(&grad * (1.0 - beta2)), &grad);
                let denom = (p.exp_avg_sq.sqrt() / bias2.sqrt()).g_add_scalar_(eps);
                let _ = p.param.addcdiv_(&(&p.exp_avg * (-self.lr / bias1)), &denom);
            }
        })
    }

    /// The state as named tensors (copies, with their parameter's strides), for a checkpoint.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::with_capacity(3 * self.params.len());
        for p in &self.params {
            out.push((format!("exp_avg.{}", p.name), p.exp_avg.copy()));
            out.push((format!("exp_avg_sq.{}", p.name), p.exp_avg_sq.copy()));
            out.push((format!("step.{}", p.name), Tensor::from_slice(&[p.step as i64])));
        }
        out
    }

    /// Names and shapes [`Adam::state`] produces.
    pub fn state_shapes(&self) -> BTreeMap<String, Vec<i64>> {
        let mut out = BTreeMap::new();
        for p in &self.params {
            out.insert(format!("exp_avg.{}", p.name), p.param.size());
            out.insert(format!("exp_avg_sq.{}", p.name), p.param.size());
            out.insert(format!("step.{}", p.name), vec![1]);
        }
        out
    }

    /// Restores a state of exactly [`Adam::state_shapes`]' names and shapes (checked by the caller).
    pub fn load_state(&mut self, state: &BTreeMap<String, Tensor>) -> Result<(), String> {
        let get = |key: String| state.get(&key).ok_or_else(|| format!("optimizer tensor {key} is missing"));
        tch::no_grad(|| {
            for p in &mut self.params {
                let m = get(format!("exp_avg.{}", p.name))?;
                let v = get(format!("exp_avg_sq.{}", p.name))?;
                let step = get(format!("step.{}", p.name))?;
                if m.size() != p.param.size() || v.size() != p.param.size() || step.numel() != 1 {
                    return Err(format!("optimizer state of {} does not have its shape", p.name));
                }
                let step = step.to_kind(Kind::Int64).int64_value(&[0]);
                if step < 0 {
                    return Err(format!("optimizer step of {} is negative", p.name));
                }
                p.exp_avg.copy_(&m.to_kind(p.exp_avg.kind()));
                p.exp_avg_sq.copy_(&v.to_kind(p.exp_avg_sq.kind()));
                p.step = step as u64;
            }
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::{Module, OptimizerConfig};
    use tch::Device;

    fn model(seed: i64) -> (nn::VarStore, nn::Sequential) {
        tch::manual_seed(seed);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = nn::seq()
            .add(nn::linear(vs.root() / "a", 4, 8, Default::default()))
            .add_fn(|x| x.tanh())
            .add(nn::linear(vs.root() / "b", 8, 2, Default::default()));
        (vs, net)
    }

    fn loss(net: &nn::Sequential, i: i64) -> Tensor {
        let x = Tensor::arange(12, (Kind::Float, Device::Cpu)).view([3, 4]) * (0.1 * (i + 1) as f64);
        net.forward(&x).square().mean(Kind::Float)
    }

    #[test]
    fn it_follows_libtorchs_adam() {
        let (vs_ours, net_ours) = model(7);
        let (mut vs_tch, net_tch) = model(8);
        vs_tch.copy(&vs_ours).unwrap(); // tch's generator is shared with tests running in parallel
        let initial: BTreeMap<String, Tensor> = vs_ours.variables().into_iter().map(|(k, t)| (k, t.copy())).collect();
        let mut ours = Adam::new(&vs_ours, 1e-2, AdamConfig::default()).unwrap();
        let mut theirs = nn::Adam::default().build(&vs_tch, 1e-2).unwrap();
        for i in 0..20 {
            ours.zero_grad();
            loss(&net_ours, i).backward();
            ours.step();
            theirs.zero_grad();
            loss(&net_tch, i).backward();
            theirs.step();
        }
        assert_eq!(ours.steps(), 20);
        let theirs = vs_tch.variables();
        for (name, t) in vs_ours.variables() {
            let diff = (&t - &theirs[&name]).abs().max().double_value(&[]);
            assert!(diff < 1e-6, "{name} differs from tch's Adam by {diff}");
            assert!(!t.allclose(&initial[&name], 1e-3, 1e-3, false), "{name} moved");
        }
    }

    #[test]
    fn state_round_trips_and_bad_state_is_refused() {
        let (vs, net) = model(3);
        let mut adam = Adam::new(&vs, 1e-3, AdamConfig::default()).unwrap();
        for i in 0..3 {
            adam.zero_grad();
            loss(&net, i).backward();
            adam.step();
        }
        let state: BTreeMap<String, Tensor> = adam.state().into_iter().collect();
        assert_eq!(state.keys().cloned().collect::<Vec<_>>(), adam.state_shapes().keys().cloned().collect::<Vec<_>>());
        let (vs2, _) = model(4);
        let mut back = Adam::new(&vs2, 1e-3, AdamConfig::default()).unwrap();
        back.load_state(&state).unwrap();
        assert_eq!(back.steps(), 3);
        for ((k, a), (_, b)) in adam.state().iter().zip(back.state().iter()) {
            assert!(a.equal(b), "{k}");
        }
        let mut missing: BTreeMap<String, Tensor> = state.iter().map(|(k, t)| (k.clone(), t.shallow_clone())).collect();
        missing.remove("exp_avg.a.weight");
        assert!(back.load_state(&missing).unwrap_err().contains("exp_avg.a.weight"));
        assert!(AdamConfig { beta1: 1.0, ..Default::default() }.validate().is_err());
    }
}
