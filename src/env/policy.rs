//! Policies: observation in, action (an index into the env's target speeds) out. A policy sees
//! nothing of SUMO beyond the observation and the scenario's static data (its net and route);
//! the one exception is [`SumoDriver`], which hands the ego to SUMO's own driver model.

use crate::obs::Observation;
use crate::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Who drives the ego.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Driver {
    /// The policy's target speeds through the env's speed controller, SUMO's safety checks off.
    #[default]
    Policy,
    /// SUMO's car-following and junction model with every safety check on (speed mode 31); the
    /// policy's actions are ignored.
    Sumo,
}

/// Why a policy could not choose an action (a model that does not fit the observation, a network
/// that failed): the evaluator stops on it instead of counting a broken policy's trials.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error, Serialize, Deserialize)]
#[error("policy {policy}: {reason}")]
pub struct ActError {
    /// The policy, with its model folder for a trained one: `dqgat (/…/models/dqgat-cpu)`.
    pub policy: String,
    /// What went wrong.
    pub reason: String,
}

impl ActError {
    /// `policy` could not act, for `reason`.
    pub fn new(policy: impl Into<String>, reason: impl ToString) -> Self {
        ActError { policy: policy.into(), reason: reason.to_string() }
    }
}

/// Chooses the ego's action (an index into the env's target speeds) from each step's observation.
pub trait Policy: Send {
    /// As on the command line (`constant:40`, `random`).
    fn name(&self) -> String;
    /// A new episode starts in `scenario`; `seed` is the episode's (for policies with randomness).
    fn reset(&mut self, _scenario: &Scenario, _seed: u64) {}
    /// The action for this step's observation, or why there is none.
    fn act(&mut self, observation: &Observation) -> Result<usize, ActError>;
    /// Who drives: the policy, unless it hands the ego to SUMO.
    fn driver(&self) -> Driver {
        Driver::Policy
    }
    /// A short note on the last choice, for traces (`dqgat render`'s trace.csv).
    fn explain(&self) -> String {
        String::new()
    }
}

/// A policy that decides every `steps` env steps and repeats its choice in between: how a network
/// trained with a decision interval (`mdp.decision_steps`) drives.
pub struct Hold {
    inner: Box<dyn Policy>,
    steps: u32,
    left: u32,
    action: usize,
}

impl Hold {
    /// `inner`, deciding every `steps` env steps (at least 1).
    pub fn new(inner: Box<dyn Policy>, steps: u32) -> Hold {
        Hold { inner, steps: steps.max(1), left: 0, action: 0 }
    }
}

impl Policy for Hold {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn reset(&mut self, scenario: &Scenario, seed: u64) {
        self.left = 0;
        self.inner.reset(scenario, seed);
    }

    fn act(&mut self, observation: &Observation) -> Result<usize, ActError> {
        if self.left == 0 {
            self.action = self.inner.act(observation)?;
            self.left = self.steps;
        }
        self.left -= 1;
        Ok(self.action)
    }

    fn driver(&self) -> Driver {
        self.inner.driver()
    }

    fn explain(&self) -> String {
        self.inner.explain()
    }
}

/// SUMO's own careful driver as a reference policy: the env lets SUMO drive the ego with all its
/// checks (right of way, safe speed) and the same top speed as the largest action.
#[derive(Debug, Clone, Default)]
pub struct SumoDriver;

impl Policy for SumoDriver {
    fn name(&self) -> String {
        "sumo".into()
    }

    fn act(&mut self, _: &Observation) -> Result<usize, ActError> {
        Ok(0)
    }

    fn driver(&self) -> Driver {
        Driver::Sumo
    }
}

/// Always the same target speed.
#[derive(Debug, Clone)]
pub struct Constant {
    /// Index of the action with that target.
    pub action: usize,
    /// The target speed, km/h.
    pub kmh: f64,
}

impl Constant {
    /// The action whose target is exactly `kmh` among `actions_kmh`.
    pub fn new(kmh: f64, actions_kmh: &[f64]) -> Result<Self, String> {
        let action = actions_kmh.iter().position(|a| (a - kmh).abs() < 1e-9).ok_or_else(|| {
            let list: Vec<String> = actions_kmh.iter().map(|a| format!("{a}")).collect();
            format!("constant:{kmh} is not an action: the target speeds are {} km/h", list.join(", "))
        })?;
        Ok(Self { action, kmh })
    }
}

impl Policy for Constant {
    fn name(&self) -> String {
        format!("constant:{}", self.kmh)
    }

    fn act(&mut self, _: &Observation) -> Result<usize, ActError> {
        Ok(self.action)
    }
}

/// A uniformly random action each step, from an RNG seeded per episode.
#[derive(Debug, Clone)]
pub struct Random {
    actions: usize,
    rng: ChaCha8Rng,
}

impl Random {
    /// Random choices among `actions` actions.
    pub fn new(actions: usize) -> Self {
        Self { actions, rng: ChaCha8Rng::seed_from_u64(0) }
    }
}

impl Policy for Random {
    fn name(&self) -> String {
        "random".into()
    }

    fn reset(&mut self, _: &Scenario, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn act(&mut self, _: &Observation) -> Result<usize, ActError> {
        Ok(self.rng.gen_range(0..self.actions))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_picks_the_matching_action_or_says_which_exist() {
        let actions = [0.0, 10.0, 20.0, 30.0, 40.0];
        assert_eq!(Constant::new(30.0, &actions).unwrap().action, 3);
        let err = Constant::new(35.0, &actions).unwrap_err();
        assert!(err.contains("0, 10, 20, 30, 40 km/h"), "{err}");
    }

    #[test]
    fn random_is_seeded_per_episode() {
        let draw = |seed| {
            let mut p = Random::new(5);
            p.rng = ChaCha8Rng::seed_from_u64(seed);
            (0..50).map(|_| p.rng.gen_range(0..5)).collect::<Vec<usize>>()
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
        assert!(draw(3).iter().all(|a| *a < 5));
    }
}
