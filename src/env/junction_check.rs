//! The checks of `dqgat nets generate` that need SUMO: a drawn junction is kept only if the ego's
//! route meets another stream, its dense traffic runs without jams or collisions among SUMO's own
//! drivers, and FSM-TTC and SUMO's driver each get the ego through in regular traffic at least once.

use super::{Driver, Env, EnvConfig, EnvError, FsmTtc, FsmTtcConfig, Outcome, Policy, SumoDriver};
use crate::scenario::generate::{Checks, Timings, Validator};
use crate::scenario::measure::{jam_check, TrafficRun};
use crate::scenario::{Density, Scenario, SumoOptions};
use std::time::Instant;

/// A vehicle standing this long in the dense-traffic check counts as a jam (SUMO teleports it), s:
/// shorter than SUMO's default 300 s, which a 300 s run could never reach.
pub const JAM_S: f64 = 90.0;

/// The SUMO checks of a generated junction.
#[derive(Debug, Clone)]
pub struct JunctionCheck {
    /// Dense traffic runs this long, s (0: skipped).
    pub dense_traffic_s: f64,
    /// Regular-traffic episodes each driver gets to succeed once.
    pub policy_tries: u32,
    /// FSM-TTC's thresholds.
    pub fsm: FsmTtcConfig,
    /// The env the drivers run in.
    pub env: EnvConfig,
}

impl JunctionCheck {
    /// The checks with the generator config's run length and tries, FSM-TTC's defaults, the default env.
    pub fn new(dense_traffic_s: f64, policy_tries: u32) -> Self {
        JunctionCheck { dense_traffic_s, policy_tries, fsm: FsmTtcConfig::default(), env: EnvConfig::default() }
    }
}

impl Validator for JunctionCheck {
    fn check(&self, scenario: &Scenario, seed: u64, times: &mut Timings) -> Result<Checks, String> {
        let conflicts = super::ConflictMap::new(scenario).conflicts.len();
        if conflicts == 0 {
            return Err(format!(
                "the ego's route ({}) neither crosses nor merges with another stream",
                scenario.description
            ));
        }
        let t0 = Instant::now();
        let dense = self.dense_traffic(scenario, seed);
        times.traffic_s += t0.elapsed().as_secs_f64();
        let dense_vehicles = dense?;
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| format!("cannot start an async runtime: {e}"))?;
        let t1 = Instant::now();
        let drivers = rt.block_on(self.drivers(scenario, seed));
        times.drivers_s += t1.elapsed().as_secs_f64();
        let (fsm_ttc_try, sumo_try) = drivers?;
        Ok(Checks { conflicts, dense_traffic_s: self.dense_traffic_s, dense_vehicles, fsm_ttc_try, sumo_try })
    }
}

impl JunctionCheck {
    /// Dense traffic from an empty net for `dense_traffic_s`: the vehicles that drove, or a reject.
    fn dense_traffic(&self, scenario: &Scenario, seed: u64) -> Result<usize, String> {
        if self.dense_traffic_s <= 0.0 {
            return Ok(0);
        }
        let run = TrafficRun {
            density: Density::Dense,
            seed,
            duration_s: self.dense_traffic_s,
            warmup_s: Some(0.0),
            options: SumoOptions { time_to_teleport: JAM_S, ..SumoOptions::default() },
        };
        let c = jam_check(scenario, &run).map_err(|e| format!("dense traffic: {e}"))?;
        if c.teleports > 0 || c.collisions > 0 {
            return Err(format!(
                "dense traffic: {} jams (a vehicle standing {JAM_S} s) and {} collisions in {} s ({})",
                c.teleports, c.collisions, self.dense_traffic_s, scenario.description
            ));
        }
        Ok(c.inserted)
    }

    /// The try (1-based) on which FSM-TTC and SUMO's driver first reach the goal in regular traffic.
    async fn drivers(&self, scenario: &Scenario, seed: u64) -> Result<(u32, u32), String> {
        let mut env = Env::new(self.env.clone());
        let fsm = FsmTtc::new(self.fsm.clone(), &self.env.actions_kmh);
        let first_fsm = first_success(&mut env, Box::new(fsm), scenario, seed, self.policy_tries).await;
        let first_sumo = match first_fsm {
            Ok(_) => first_success(&mut env, Box::new(SumoDriver), scenario, seed, self.policy_tries).await,
            Err(_) => Ok(None),
        };
        let _ = env.close().await;
        let tries = self.policy_tries;
        match (first_fsm.map_err(|e| e.to_string())?, first_sumo.map_err(|e| e.to_string())?) {
            (Some(a), Some(b)) => Ok((a, b)),
            (None, _) => Err(format!("FSM-TTC did not reach the goal in {tries} regular-traffic episodes")),
            (_, None) => Err(format!("SUMO's driver did not reach the goal in {tries} regular-traffic episodes")),
        }
    }
}

/// Episodes with seeds `seed·16 + 1…` until `policy` reaches the goal: the try it did, or `None`.
async fn first_success(
    env: &mut Env,
    mut policy: Box<dyn Policy>,
    scenario: &Scenario,
    seed: u64,
    tries: u32,
) -> Result<Option<u32>, EnvError> {
    env.set_driver(policy.driver());
    for t in 1..=tries {
        let episode_seed = (seed % 1_000_000_000).wrapping_mul(16) % 1_000_000_000 + t as u64;
        let mut obs = match env.reset(scenario, Some(Density::Regular), episode_seed).await {
            Err(EnvError::EgoNotInserted { .. }) => continue,
            other => other?,
        };
        policy.reset(scenario, episode_seed);
        let outcome = loop {
            let step = env.step(policy.act(&obs)?).await?;
            obs = step.observation;
            if let Some(o) = step.outcome {
                break o;
            }
        };
        if outcome == Outcome::Success {
            return Ok(Some(t));
        }
    }
    env.set_driver(Driver::Policy);
    Ok(None)
}

#[cfg(test)]
mod tests {
    #[test]
    fn test_junction_seeds_are_the_evaluation_seeds() {
        assert_eq!(crate::scenario::generate::TEST_SEEDS, super::super::seeds::EVALUATION);
    }
}
