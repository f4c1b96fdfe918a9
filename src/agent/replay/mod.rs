//! Proportional prioritized experience replay (Schaul et al. 2016): P(i) = p_i^α / Σ p^α with
//! p_i = |δ_i| + ε, new transitions at the largest priority seen, stratified sampling of a batch
//! from the [`sum_tree`], importance weights w_i = (N·P(i))^−β / max w with β annealed to 1.
//! Observations are stored through an [`ObservationCodec`]; a transition whose s′ is the next
//! pushed transition's s (same `stream`) keeps a reference instead of a second copy.

pub mod codec;
mod persist;
pub mod sum_tree;

use crate::agent::{positive, require, unit, AgentError, NetInput, OutOfRange};
pub use codec::{BevLayout, BitplaneCodec, InputShape, ObservationCodec, PackedInput};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use sum_tree::SumTree;
use tch::Tensor;

/// Prioritized replay's settings (the `[replay]` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayConfig {
    /// Transitions kept (FIFO beyond that): 500K in the paper.
    pub capacity: usize,
    /// Priority exponent α (0 = uniform).
    pub alpha: f64,
    /// β at the first sample; annealed linearly to 1 over `beta_anneal_samples` sample calls.
    pub beta0: f64,
    /// Sample calls over which β rises linearly from `beta0` to 1.
    pub beta_anneal_samples: u64,
    /// ε added to |δ| so no transition becomes unsampleable.
    pub epsilon: f64,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig { capacity: 500_000, alpha: 0.6, beta0: 0.4, beta_anneal_samples: 1_000_000, epsilon: 1e-6 }
    }
}

impl ReplayConfig {
    /// β after `samples` sample calls.
    pub fn beta(&self, samples: u64) -> f64 {
        let progress = (samples as f64 / self.beta_anneal_samples.max(1) as f64).min(1.0);
        self.beta0 + (1.0 - self.beta0) * progress
    }

    /// The first setting outside its range (keys relative to the `[replay]` section).
    pub fn check(&self) -> Result<(), OutOfRange> {
        require(self.capacity >= 1, "capacity", "≥ 1", self.capacity)?;
        require(unit(self.alpha), "alpha", "in [0, 1]", self.alpha)?;
        require(unit(self.beta0), "beta0", "in [0, 1]", self.beta0)?;
        require(positive(self.epsilon), "epsilon", "> 0", self.epsilon)
    }

    fn validate(&self) -> Result<(), AgentError> {
        self.check().map_err(|e| AgentError::Config(format!("replay: {e}")))
    }
}

/// One environment step as handed to the replay.
#[derive(Debug)]
pub struct Transition<'a, I: ?Sized> {
    /// s, the observation the action was taken in.
    pub obs: &'a I,
    /// a, the index of the action taken.
    pub action: i64,
    /// r, the reward for the step.
    pub reward: f32,
    /// s′, the observation after the action.
    pub next_obs: &'a I,
    /// s′ is terminal (no bootstrap).
    pub done: bool,
}

/// The most decisions one transition may span (its bootstrap discount is γ^steps).
pub const MAX_BOOTSTRAP_STEPS: u8 = 127;

/// Where a transition's s′ lives.
#[derive(Debug, Clone, PartialEq)]
enum Next<S> {
    Own(S),
    /// The s of the slot holding push number `push`.
    InSlot {
        slot: usize,
        push: u64,
    },
}

#[derive(Debug)]
struct Slot<S> {
    obs: S,
    next: Next<S>,
    action: i64,
    reward: f32,
    done: bool,
    /// Decisions between s and s′ (n of an n-step return): the target bootstraps with γ^steps.
    steps: u8,
    /// Global push counter of this transition (identifies the occupant of a reused slot).
    push: u64,
}

/// A sampled batch, ready for the learner.
#[derive(Debug)]
pub struct SampledBatch {
    /// Slots, for [`PrioritizedReplay::update_priorities`].
    pub indices: Vec<usize>,
    /// Importance weights `[B]`, max 1.
    pub weights: Tensor,
    /// s of every sample.
    pub obs: NetInput,
    /// a `[B]`, int64.
    pub actions: Tensor,
    /// r `[B]`, f32: an n-step transition's discounted sum.
    pub rewards: Tensor,
    /// s′ of every sample.
    pub next_obs: NetInput,
    /// 1.0 where s′ is terminal, `[B]`.
    pub dones: Tensor,
    /// Decisions from s to s′ `[B]` (f32): the bootstrap is discounted by γ^steps.
    pub steps: Tensor,
}

impl SampledBatch {
    /// Every tensor on `device` (a GPU learner's batch); on the device they are on already, the
    /// same tensors (`to_device` aliases, it does not copy).
    pub fn to_device(&self, device: tch::Device) -> SampledBatch {
        SampledBatch {
            indices: self.indices.clone(),
            weights: self.weights.to_device(device),
            obs: self.obs.to_device(device),
            actions: self.actions.to_device(device),
            rewards: self.rewards.to_device(device),
            next_obs: self.next_obs.to_device(device),
            dones: self.dones.to_device(device),
            steps: self.steps.to_device(device),
        }
    }

    /// `self` then `other`, as one batch (`indices` keep each replay's own slots).
    pub fn cat(&self, other: &SampledBatch) -> SampledBatch {
        let both = |a: &Tensor, b: &Tensor| Tensor::cat(&[a, b], 0);
        let obs = |a: &NetInput, b: &NetInput| NetInput {
            bev: both(&a.bev, &b.bev),
            nodes: both(&a.nodes, &b.nodes),
            mask: both(&a.mask, &b.mask),
        };
        SampledBatch {
            indices: self.indices.iter().chain(&other.indices).copied().collect(),
            weights: both(&self.weights, &other.weights),
            obs: obs(&self.obs, &other.obs),
            actions: both(&self.actions, &other.actions),
            rewards: both(&self.rewards, &other.rewards),
            next_obs: obs(&self.next_obs, &other.next_obs),
            dones: both(&self.dones, &other.dones),
            steps: both(&self.steps, &other.steps),
        }
    }
}

/// A FIFO prioritized replay memory of fixed capacity, storing observations through codec `C`.
pub struct PrioritizedReplay<C: ObservationCodec> {
    cfg: ReplayConfig,
    codec: C,
    tree: SumTree,
    slots: Vec<Slot<C::Stored>>,
    /// Largest p^α seen: the priority of new transitions.
    max_priority: f64,
    pushes: u64,
    samples: u64,
    /// Per stream, the slot and push number of its last transition (for s′ sharing).
    last_of_stream: HashMap<u32, (usize, u64)>,
}

impl<C: ObservationCodec> PrioritizedReplay<C> {
    /// An empty replay, or the setting outside its range.
    pub fn new(cfg: ReplayConfig, codec: C) -> Result<Self, AgentError> {
        cfg.validate()?;
        Ok(PrioritizedReplay {
            tree: SumTree::new(cfg.capacity),
            slots: Vec::new(),
            max_priority: 1.0,
            pushes: 0,
            samples: 0,
            last_of_stream: HashMap::new(),
            cfg,
            codec,
        })
    }

    /// Transitions stored, at most `capacity`.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// True before the first push.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The settings it was built with.
    pub fn config(&self) -> &ReplayConfig {
        &self.cfg
    }

    /// The codec its observations are stored with.
    pub fn codec(&self) -> &C {
        &self.codec
    }

    /// Sample calls so far (drives β).
    pub fn samples_drawn(&self) -> u64 {
        self.samples
    }

    /// Stores a transition from `stream` (one per environment/actor) at the largest priority.
    pub fn push(&mut self, stream: u32, t: Transition<'_, C::Input>) -> Result<(), AgentError> {
        let obs = self.codec.encode(t.obs)?;
        let next = self.codec.encode(t.next_obs)?;
        self.push_stored(stream, obs, t.action, t.reward, next, t.done);
        Ok(())
    }

    /// [`PrioritizedReplay::push`] of observations already encoded with this replay's codec (the
    /// training actors encode on their own threads, once per step, and share s′ with the next s).
    pub fn push_stored(
        &mut self,
        stream: u32,
        obs: C::Stored,
        action: i64,
        reward: f32,
        next_obs: C::Stored,
        done: bool,
    ) {
        self.push_stored_n(stream, obs, action, reward, next_obs, done, 1);
    }

    /// [`PrioritizedReplay::push_stored`] of a transition spanning `steps` decisions (an n-step
    /// return: `reward` is already the discounted sum, s′ is `steps` decisions after s).
    #[allow(clippy::too_many_arguments)]
    pub fn push_stored_n(
        &mut self,
        stream: u32,
        obs: C::Stored,
        action: i64,
        reward: f32,
        next_obs: C::Stored,
        done: bool,
        steps: u8,
    ) {
        let steps = steps.clamp(1, MAX_BOOTSTRAP_STEPS);
        let next = Next::Own(next_obs);
        let slot = (self.pushes % self.cfg.capacity as u64) as usize;
        self.share_previous_next(stream, slot, &obs);
        let entry = Slot { obs, next, action, reward, done, steps, push: self.pushes };
        if slot == self.slots.len() {
            self.slots.push(entry);
        } else {
            self.slots[slot] = entry;
        }
        self.tree.set(slot, self.max_priority);
        self.last_of_stream.insert(stream, (slot, self.pushes));
        self.pushes += 1;
    }

    /// If the stream's previous transition ended in exactly this s, point its s′ here. Safe under
    /// FIFO overwrite: the previous transition is older, so it is overwritten before this one.
    fn share_previous_next(&mut self, stream: u32, new_slot: usize, obs: &C::Stored) {
        let Some(&(prev, push)) = self.last_of_stream.get(&stream) else { return };
        let pushes = self.pushes;
        if let Some(p) = self.slots.get_mut(prev).filter(|p| p.push == push && prev != new_slot) {
            if matches!(&p.next, Next::Own(next) if next == obs) {
                p.next = Next::InSlot { slot: new_slot, push: pushes };
            }
        }
    }

    fn next_of<'a>(&'a self, slot: &'a Slot<C::Stored>) -> &'a C::Stored {
        match &slot.next {
            Next::Own(s) => s,
            Next::InSlot { slot: j, push } => {
                debug_assert_eq!(self.slots[*j].push, *push, "a shared s′ outlived its slot");
                &self.slots[*j].obs
            }
        }
    }

    /// Draws `batch` transitions proportionally to priority with the caller's RNG.
    pub fn sample<R: Rng>(&mut self, batch: usize, rng: &mut R) -> Result<SampledBatch, AgentError> {
        if self.slots.len() < batch.max(1) {
            return Err(AgentError::NotEnoughSamples { have: self.slots.len(), need: batch.max(1) });
        }
        let beta = self.cfg.beta(self.samples);
        self.samples += 1;
        let total = self.tree.total();
        let segment = total / batch as f64;
        let indices: Vec<usize> = (0..batch).map(|i| self.tree.find((i as f64 + rng.gen::<f64>()) * segment)).collect();
        let n = self.slots.len() as f64;
        let raw: Vec<f64> = indices.iter().map(|&i| (n * self.tree.get(i) / total).powf(-beta)).collect();
        let max_w = raw.iter().cloned().fold(f64::MIN_POSITIVE, f64::max);
        let weights: Vec<f32> = raw.iter().map(|w| (w / max_w) as f32).collect();
        let chosen: Vec<&Slot<C::Stored>> = indices.iter().map(|&i| &self.slots[i]).collect();
        let obs: Vec<&C::Stored> = chosen.iter().map(|s| &s.obs).collect();
        let next: Vec<&C::Stored> = chosen.iter().map(|s| self.next_of(s)).collect();
        Ok(SampledBatch {
            weights: Tensor::from_slice(&weights),
            obs: self.codec.decode_batch(&obs),
            actions: Tensor::from_slice(&chosen.iter().map(|s| s.action).collect::<Vec<_>>()),
            rewards: Tensor::from_slice(&chosen.iter().map(|s| s.reward).collect::<Vec<_>>()),
            next_obs: self.codec.decode_batch(&next),
            dones: Tensor::from_slice(&chosen.iter().map(|s| s.done as u8 as f32).collect::<Vec<_>>()),
            steps: Tensor::from_slice(&chosen.iter().map(|s| s.steps as f32).collect::<Vec<_>>()),
            indices,
        })
    }

    /// Sets p_i = (|δ_i| + ε)^α for the sampled slots.
    pub fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        for (&i, &delta) in indices.iter().zip(td_errors) {
            let p = ((delta.abs() as f64) + self.cfg.epsilon).powf(self.cfg.alpha);
            let p = if p.is_finite() { p } else { self.max_priority };
            self.max_priority = self.max_priority.max(p);
            self.tree.set(i, p);
        }
    }

    /// The sampling probability of a slot (tests, diagnostics).
    pub fn probability(&self, slot: usize) -> f64 {
        self.tree.get(slot) / self.tree.total()
    }

    /// Heap bytes of the stored transitions: observations via the codec, plus per-slot overhead.
    pub fn memory_bytes(&self) -> usize {
        let per_slot = std::mem::size_of::<Slot<C::Stored>>() + 2 * std::mem::size_of::<f64>();
        self.slots
            .iter()
            .map(|s| {
                let next = match &s.next {
                    Next::Own(n) => self.codec.stored_bytes(n),
                    Next::InSlot { .. } => 0,
                };
                per_slot + self.codec.stored_bytes(&s.obs) + next
            })
            .sum()
    }

    /// How many transitions reference the next one's s instead of their own s′.
    pub fn shared_next_count(&self) -> usize {
        self.slots.iter().filter(|s| matches!(s.next, Next::InSlot { .. })).count()
    }
}

impl PrioritizedReplay<BitplaneCodec> {
    /// Hands sampled BEVs over in `layout` from now on (the stored records do not change).
    pub fn set_bev_layout(&mut self, layout: BevLayout) {
        self.codec = self.codec.clone().with_layout(layout);
    }
}

#[cfg(test)]
mod tests;
