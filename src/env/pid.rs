//! Longitudinal control: a PID on speed error turns the agent's target speed into an acceleration
//! within the ego's limits; the env applies it as next step's speed (`v + a·dt`).

use serde::{Deserialize, Serialize};

/// Gains and limits of the ego's speed controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Acceleration per m/s of speed error, 1/s.
    pub kp: f64,
    /// Per m of accumulated error, 1/s².
    pub ki: f64,
    /// Per m/s² of error change, dimensionless.
    pub kd: f64,
    /// Largest acceleration, m/s².
    pub max_accel: f64,
    /// Largest braking deceleration (positive), m/s².
    pub max_decel: f64,
    /// Bound on the integral term's contribution, m/s² (anti-windup).
    pub max_integral_accel: f64,
}

impl Default for PidConfig {
    /// Proportional only: SUMO applies the commanded speed exactly, a pure integrator with no
    /// disturbance, so P has no steady-state error and I would only wind up while the acceleration
    /// limit binds. With kp = 2/s at 10 Hz the error shrinks by 20 % a step: no overshoot, within
    /// 0.1 km/h of a new target about 2 s after the limit stops binding. I and D stay available.
    fn default() -> Self {
        Self { kp: 2.0, ki: 0.0, kd: 0.0, max_accel: 3.0, max_decel: 6.0, max_integral_accel: 0.5 }
    }
}

/// The speed controller: its gains and the error's integral and last value.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    /// Gains and limits.
    pub config: PidConfig,
    integral: f64,
    last_error: Option<f64>,
}

impl Pid {
    /// A controller with no error history.
    pub fn new(config: PidConfig) -> Self {
        Self { config, integral: 0.0, last_error: None }
    }

    /// Forgets the error's integral and last value (call at an episode's start).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.last_error = None;
    }

    /// The acceleration towards `target` (m/s) at `speed` (m/s), for a step of `dt` s.
    pub fn accel(&mut self, target: f64, speed: f64, dt: f64) -> f64 {
        let c = &self.config;
        let error = target - speed;
        let bound = if c.ki > 0.0 { c.max_integral_accel / c.ki } else { 0.0 };
        self.integral = (self.integral + error * dt).clamp(-bound, bound);
        let derivative = self.last_error.map_or(0.0, |e| (error - e) / dt);
        self.last_error = Some(error);
        (c.kp * error + c.ki * self.integral + c.kd * derivative).clamp(-c.max_decel, c.max_accel)
    }

    /// The speed to command for the next step: never negative, never past `target` in one step.
    pub fn next_speed(&mut self, target: f64, speed: f64, dt: f64) -> f64 {
        let a = self.accel(target, speed, dt);
        let v = speed + a * dt;
        let v = if (target - speed) * (target - v) < 0.0 { target } else { v };
        v.max(0.0)
    }
}

/// The action whose target speed (`actions_kmh`), held `steps` steps of `dt` s by a fresh
/// controller from `from` m/s, ends nearest to `to` m/s: the label of a decision that another
/// driver (SUMO's) took from `from` to `to`. Ties go to the slower target.
pub fn action_reaching(config: &PidConfig, actions_kmh: &[f64], from: f64, to: f64, steps: u32, dt: f64) -> usize {
    let reached = |target_kmh: f64| {
        let mut pid = Pid::new(config.clone());
        (0..steps).fold(from, |v, _| pid.next_speed(target_kmh / 3.6, v, dt))
    };
    let mut best = (0, f64::INFINITY);
    for (i, kmh) in actions_kmh.iter().enumerate() {
        let miss = (reached(*kmh) - to).abs();
        if miss < best.1 - 1e-9 || (miss < best.1 + 1e-9 && *kmh < actions_kmh[best.0]) {
            best = (i, miss);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;

    const ACTIONS: [f64; 6] = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0];

    #[test]
    fn action_reaching_labels_holding_braking_and_accelerating() {
        let c = PidConfig::default();
        let label = |from_kmh: f64, to_kmh: f64| action_reaching(&c, &ACTIONS, from_kmh / 3.6, to_kmh / 3.6, 5, 0.1);
        assert_eq!(label(40.0, 40.0), 4, "holding 40 km/h is the 40 km/h target");
        assert_eq!(label(0.0, 0.0), 0, "standing is the 0 target, not the slowest that also stays put");
        assert_eq!(label(30.0, 0.0), 0, "braking hard towards a stop line");
        assert!(label(10.0, 13.0) >= 2, "accelerating from 10 km/h is a faster target, not 10 km/h");
        assert_eq!(label(0.0, 5.4), 1, "at the acceleration limit from a stop: the slowest target that gets there");
        // Every action's own rollout from 5 km/h off its target is labelled as that action (far
        // below two targets, both accelerate at the limit alike: the slower one is chosen).
        for (i, kmh) in ACTIONS.iter().enumerate() {
            let mut pid = Pid::new(c.clone());
            let from = (kmh - 5.0).abs() / 3.6;
            let to = (0..5).fold(from, |v, _| pid.next_speed(kmh / 3.6, v, 0.1));
            assert_eq!(action_reaching(&c, &ACTIONS, from, to, 5, 0.1), i, "{kmh} km/h");
        }
    }

    #[test]
    fn reaches_and_holds_each_target_on_a_speed_integrator() {
        for target_kmh in [0.0, 10.0, 20.0, 30.0, 40.0] {
            let target = target_kmh / 3.6;
            let mut pid = Pid::new(PidConfig::default());
            let mut v = 5.0;
            let mut trace = Vec::new();
            for _ in 0..100 {
                v = pid.next_speed(target, v, 0.1);
                trace.push(v);
            }
            // Within 0.1 km/h from 6 s on, and no overshoot beyond it at any time.
            assert!(
                trace[60..].iter().all(|s| (s - target).abs() * 3.6 < 0.1),
                "{target_kmh} km/h: {:?}",
                &trace[55..65]
            );
            let (lo, hi) = (target.min(5.0), target.max(5.0));
            assert!(trace.iter().all(|s| *s >= lo - 1e-9 && *s <= hi + 1e-9), "{target_kmh} km/h overshoots");
        }
    }

    #[test]
    fn respects_the_acceleration_limits() {
        let mut pid = Pid::new(PidConfig::default());
        assert_eq!(pid.accel(20.0, 0.0, 0.1), 3.0);
        pid.reset();
        assert_eq!(pid.accel(0.0, 20.0, 0.1), -6.0);
        pid.reset();
        assert_eq!(pid.next_speed(0.0, 0.3, 1.0), 0.0, "stops, never reverses");
        let mut with_i = Pid::new(PidConfig { ki: 1.0, ..PidConfig::default() });
        for _ in 0..1000 {
            with_i.accel(30.0, 0.0, 0.1);
        }
        assert!(with_i.accel(30.0, 30.0, 0.1) <= 0.5 + 1e-9, "the integral is bounded (anti-windup)");
    }
}
