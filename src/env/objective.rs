//! A training MDP's objective, for auditing any policy's trials against it: the reward terms, the
//! decision interval (the agent picks a target speed every `decision_steps` 0.1 s steps; a
//! decision's reward is the sum of its steps' rewards) and γ per decision. The discounted return
//! of an episode is then Σ_j γ^j R_j over its decisions j, exactly what the learner's targets
//! estimate for the episode's first state.

use super::{EgoStep, Outcome, RewardConfig};
use serde::{Deserialize, Serialize};

/// What a training run optimises: the reward terms, the decision interval and γ per decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    /// The per-step reward.
    pub reward: RewardConfig,
    /// γ per decision.
    pub gamma: f64,
    /// 0.1 s steps per decision (≥ 1).
    pub decision_steps: u32,
}

impl Default for Objective {
    /// The paper's MDP: its reward, γ = 0.99 per 0.1 s step.
    fn default() -> Self {
        Objective { reward: RewardConfig::default(), gamma: 0.99, decision_steps: 1 }
    }
}

impl Objective {
    /// Σ_j γ^j R_j of an episode given its per-step rewards under this objective's reward.
    pub fn discounted_return(&self, step_rewards: &[f64]) -> f64 {
        let k = self.decision_steps.max(1) as usize;
        let mut discount = 1.0;
        let mut total = 0.0;
        for decision in step_rewards.chunks(k) {
            total += discount * decision.iter().sum::<f64>();
            discount *= self.gamma;
        }
        total
    }

    /// The per-step rewards of an episode under this objective's reward terms: `steps[i]` is the
    /// ego at the end of step i, `outcome` how the last step ended.
    pub fn step_rewards(&self, steps: &[EgoStep], outcome: &Outcome) -> Vec<f64> {
        let last = steps.len().saturating_sub(1);
        steps.iter().enumerate().map(|(i, &e)| self.reward.step(e, (i == last).then_some(outcome))).collect()
    }

    /// The discounted return of an episode from its steps and outcome.
    pub fn episode_return(&self, steps: &[EgoStep], outcome: &Outcome) -> f64 {
        self.discounted_return(&self.step_rewards(steps, outcome))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discounted_return_groups_steps_into_decisions() {
        let o = Objective { reward: RewardConfig::default(), gamma: 0.5, decision_steps: 2 };
        // Decisions (1 + 2), (3 + 4), (5): 3 + 0.5·7 + 0.25·5.
        assert!((o.discounted_return(&[1.0, 2.0, 3.0, 4.0, 5.0]) - (3.0 + 3.5 + 1.25)).abs() < 1e-12);
        let per_step = Objective { decision_steps: 1, ..o };
        assert!((per_step.discounted_return(&[1.0, 2.0, 4.0]) - (1.0 + 1.0 + 1.0)).abs() < 1e-12);
    }

    #[test]
    fn step_rewards_charge_the_last_step_with_the_outcome() {
        let reward =
            RewardConfig { collision: -100.0, per_kmh: 0.01, success: 20.0, per_second: 1.0, blocking_per_second: 0.0 };
        let o = Objective { reward, gamma: 1.0, decision_steps: 5 };
        let speeds = [10.0 / 3.6, 20.0 / 3.6].map(|v| EgoStep { speed_mps: v, in_junction: false });
        let success = o.step_rewards(&speeds, &Outcome::Success);
        assert!((success[0] - (0.1 - 0.1)).abs() < 1e-12 && (success[1] - (0.2 - 0.1 + 20.0)).abs() < 1e-12);
        let crash = Outcome::Collision { other: "v".into(), kind: "collision".into(), lane: String::new() };
        assert_eq!(o.step_rewards(&speeds, &crash)[1], -100.0);
        let timeout = o.step_rewards(&speeds, &Outcome::Timeout { jammed: true });
        assert!((timeout[1] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn standing_inside_a_junction_costs_the_blocking_price_and_driving_through_it_does_not() {
        let reward =
            RewardConfig { per_kmh: 0.0, per_second: 1.0, blocking_per_second: 3.0, ..RewardConfig::default() };
        let at = |speed_mps, in_junction| reward.step(EgoStep { speed_mps, in_junction }, None);
        assert!((at(0.0, true) - -0.4).abs() < 1e-12, "standing in the box: (1 + 3) per s");
        assert!((at(0.5, true) - -0.4).abs() < 1e-12, "crawling counts as standing");
        assert!((at(5.0, true) - -0.1).abs() < 1e-12, "driving through: the time price only");
        assert!((at(0.0, false) - -0.1).abs() < 1e-12, "waiting at the stop line: the time price only");
        let paper = RewardConfig::default();
        assert_eq!(paper.step(EgoStep { speed_mps: 0.0, in_junction: true }, None), 0.0, "none in the paper");
    }
}
