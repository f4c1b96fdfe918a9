//! `dqgat bench env`: env steps/s of FSM-TTC episodes on one env (one SUMO, one thread),
//! observations (BEV and graph) included, with where the time goes: SUMO, the observation, the
//! policy, and the resets between episodes.

use crate::env::{AnyEnv, EnvConfig, EnvError, FsmTtc, FsmTtcConfig, Policy};
use crate::scenario::{Density, Scenario};
use crate::sim::Backend;
use serde::Serialize;
use std::time::Instant;

/// `dqgat bench env`'s settings.
#[derive(Debug, Clone)]
pub struct EnvBench {
    /// FSM-TTC episodes per scenario.
    pub episodes: usize,
    /// Background traffic density.
    pub density: Density,
    /// Seed of the first episode; episode `e` uses `seed_base + e`.
    pub seed_base: u64,
    /// On libsumo the env runs in a worker process; its round trips count as SUMO time.
    pub backend: Backend,
}

/// One scenario's figures.
#[derive(Debug, Clone, Serialize)]
pub struct EnvRow {
    /// The scenario's name.
    pub scenario: String,
    /// Episodes run.
    pub episodes: usize,
    /// Env steps taken over all of them.
    pub steps: u64,
    /// Steps per second of stepping (SUMO + observation + policy).
    pub steps_per_s: f64,
    /// Steps per second of wall time, resets included.
    pub steps_per_s_with_resets: f64,
    /// SUMO's share per step (round trip and simulation step), µs.
    pub sumo_us: f64,
    /// Building the observation and outcome per step, µs.
    pub observe_us: f64,
    /// FSM-TTC's decision per step, µs.
    pub policy_us: f64,
    /// Per reset (load, warm-up, ego insertion), ms.
    pub reset_ms: f64,
}

/// Every scenario's figures at one density on one backend.
#[derive(Debug, Clone, Serialize)]
pub struct EnvReport {
    /// Background traffic density.
    pub density: Density,
    /// Which SUMO the env drove.
    pub backend: Backend,
    /// One row per scenario.
    pub rows: Vec<EnvRow>,
}

impl EnvBench {
    /// Runs the episodes of every scenario on one env and times them.
    pub async fn run(&self, scenarios: &[Scenario]) -> Result<EnvReport, EnvError> {
        let mut env = AnyEnv::new(EnvConfig { backend: self.backend, ..EnvConfig::default() });
        let mut rows = Vec::new();
        for s in scenarios {
            let mut policy = FsmTtc::new(FsmTtcConfig::default(), &env.config().actions_kmh);
            let before = env.times();
            let (mut policy_s, started) = (0.0, Instant::now());
            for e in 0..self.episodes {
                let seed = self.seed_base + e as u64;
                let mut obs = env.reset(s, Some(self.density), seed).await?;
                policy.reset(s, seed);
                loop {
                    let t0 = Instant::now();
                    let action = policy.act(&obs);
                    policy_s += t0.elapsed().as_secs_f64();
                    let step = env.step(action).await?;
                    obs = step.observation;
                    if step.outcome.is_some() {
                        break;
                    }
                }
            }
            let wall = started.elapsed().as_secs_f64();
            let t = env.times();
            let steps = t.steps - before.steps;
            let (sumo, observe) = (t.sumo_s - before.sumo_s, t.observe_s - before.observe_s);
            let per = |x: f64| 1e6 * x / steps.max(1) as f64;
            rows.push(EnvRow {
                scenario: s.name.clone(),
                episodes: self.episodes,
                steps,
                steps_per_s: steps as f64 / (sumo + observe + policy_s),
                steps_per_s_with_resets: steps as f64 / wall,
                sumo_us: per(sumo),
                observe_us: per(observe),
                policy_us: per(policy_s),
                reset_ms: 1e3 * (t.reset_s - before.reset_s) / self.episodes as f64,
            });
        }
        env.close().await?;
        Ok(EnvReport { density: self.density, backend: self.backend, rows })
    }
}

impl EnvReport {
    /// The report as a Markdown table.
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "FSM-TTC episodes, {} traffic, one env on one thread, {} (observations: BEV 200×280×3 and graph)\n\n\
             | scenario | episodes | steps | steps/s | steps/s with resets | SUMO µs/step | observation µs/step | policy µs/step | reset ms |\n\
             |---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.density.name(),
            match self.backend {
                Backend::Traci => "SUMO over TraCI",
                Backend::Libsumo => "libsumo in a worker process",
            }
        );
        for r in &self.rows {
            out += &format!(
                "| {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |\n",
                r.scenario,
                r.episodes,
                r.steps,
                r.steps_per_s,
                r.steps_per_s_with_resets,
                r.sumo_us,
                r.observe_us,
                r.policy_us,
                r.reset_ms
            );
        }
        let steps: u64 = self.rows.iter().map(|r| r.steps).sum();
        let time: f64 = self.rows.iter().map(|r| r.steps as f64 / r.steps_per_s).sum();
        let wall: f64 = self.rows.iter().map(|r| r.steps as f64 / r.steps_per_s_with_resets).sum();
        out += &format!("| all | | {steps} | {:.0} | {:.0} | | | | |\n", steps as f64 / time, steps as f64 / wall);
        out
    }
}
