//! n-step returns over decisions: an actor feeds each decision (s, a, R, s′, done) in order and
//! gets back the transitions to store, each (s_t, a_t, Σ_{i<m} γ^i R_{t+i}, s_{t+m}, done, m)
//! with m = n, or fewer where the episode ended first. A terminal (collision, arrival) cuts every
//! pending window there without a bootstrap; a time limit (truncation) flushes them bootstrapped
//! from the last s′ with γ^m.

use std::collections::VecDeque;

/// One transition for the replay.
#[derive(Debug, Clone, PartialEq)]
pub struct NStepTransition<S> {
    /// s.
    pub obs: S,
    /// The decision taken in s.
    pub action: i64,
    /// Σ_{i<steps} γ^i R_{t+i}.
    pub reward: f64,
    /// s′: the observation `steps` decisions later.
    pub next: S,
    /// The episode ended inside the window (the target does not bootstrap).
    pub done: bool,
    /// m: the target bootstraps with γ^m.
    pub steps: u8,
}

/// A decision whose window is still open: its state, action and one-step reward.
#[derive(Debug, Clone)]
struct Pending<S> {
    obs: S,
    action: i64,
    reward: f64,
}

/// Turns decisions into n-step transitions (see the module's comment).
#[derive(Debug, Clone)]
pub struct NStep<S> {
    n: usize,
    gamma: f64,
    pending: VecDeque<Pending<S>>,
}

impl<S: Clone> NStep<S> {
    /// Windows of `n` decisions (at least 1), discounted by `gamma`.
    pub fn new(n: u32, gamma: f64) -> NStep<S> {
        NStep { n: n.max(1) as usize, gamma, pending: VecDeque::new() }
    }

    /// Adds a decision. `done`: s′ is terminal; `ends`: the episode ends here (terminal or
    /// truncated). Returns the transitions that are complete.
    pub fn push(
        &mut self,
        obs: S,
        action: i64,
        reward: f64,
        next: &S,
        done: bool,
        ends: bool,
    ) -> Vec<NStepTransition<S>> {
        self.pending.push_back(Pending { obs, action, reward });
        let mut out = Vec::new();
        if ends || done {
            while !self.pending.is_empty() {
                out.push(self.emit(next, done));
            }
        } else if self.pending.len() == self.n {
            out.push(self.emit(next, false));
        }
        out
    }

    /// Drops the pending decisions (an episode broken off, e.g. by a SUMO failure).
    pub fn clear(&mut self) {
        self.pending.clear();
    }

    /// The transition of the oldest pending decision, ending at `next`.
    fn emit(&mut self, next: &S, done: bool) -> NStepTransition<S> {
        let steps = self.pending.len();
        let reward = self.pending.iter().rev().fold(0.0, |acc, p| p.reward + self.gamma * acc);
        let Pending { obs, action, .. } = self.pending.pop_front().expect("emit is called with pending decisions");
        NStepTransition { obs, action, reward, next: next.clone(), done, steps: steps as u8 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rewards(t: &[NStepTransition<u32>]) -> Vec<(u32, f64, u32, bool, u8)> {
        t.iter().map(|t| (t.obs, (t.reward * 1e6).round() / 1e6, t.next, t.done, t.steps)).collect()
    }

    #[test]
    fn full_windows_then_a_terminal_inside_the_window() {
        let mut n = NStep::new(3, 0.5);
        assert!(n.push(0, 0, 1.0, &1, false, false).is_empty());
        assert!(n.push(1, 1, 2.0, &2, false, false).is_empty());
        // s0: 1 + 0.5·2 + 0.25·4 = 3, bootstrapped from s3 with γ³.
        assert_eq!(rewards(&n.push(2, 2, 4.0, &3, false, false)), vec![(0, 3.0, 3, false, 3)]);
        // A collision after s3: every pending window ends at the terminal, no bootstrap.
        let out = n.push(3, 0, -8.0, &4, true, true);
        assert_eq!(
            rewards(&out),
            vec![(1, 2.0 + 2.0 - 2.0, 4, true, 3), (2, 4.0 - 4.0, 4, true, 2), (3, -8.0, 4, true, 1)]
        );
        assert!(n.pending.is_empty());
    }

    #[test]
    fn a_time_limit_flushes_bootstrapped_windows() {
        let mut n = NStep::new(3, 0.5);
        n.push(0, 0, 1.0, &1, false, false);
        let out = n.push(1, 0, 2.0, &2, false, true);
        assert_eq!(rewards(&out), vec![(0, 2.0, 2, false, 2), (1, 2.0, 2, false, 1)]);
    }

    #[test]
    fn one_step_is_the_plain_transition() {
        let mut n = NStep::new(1, 0.9);
        assert_eq!(rewards(&n.push(0, 4, 1.5, &1, false, false)), vec![(0, 1.5, 1, false, 1)]);
        assert_eq!(rewards(&n.push(1, 4, 7.0, &2, true, true)), vec![(1, 7.0, 2, true, 1)]);
    }
}
