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
    /// Episodes visit the scenarios in turn (every reset loads another net) instead of running
    /// each scenario's episodes back to back: what training on a pool of junctions does.
    pub interleave: bool,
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
    /// Per reset after the scenario's first (load, warm-up, ego insertion), ms.
    pub reset_ms: f64,
    /// The scenario's first reset, which also builds its static map, ms.
    pub first_reset_ms: f64,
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

/// What one episode took.
#[derive(Debug, Clone, Copy, Default)]
struct EpisodeTimes {
    steps: u64,
    sumo_s: f64,
    observe_s: f64,
    policy_s: f64,
    reset_s: f64,
    wall_s: f64,
}

impl EnvBench {
    /// Runs the episodes of every scenario on one env and times them.
    pub async fn run(&self, scenarios: &[Scenario]) -> Result<EnvReport, EnvError> {
        let mut env = AnyEnv::new(EnvConfig { backend: self.backend, ..EnvConfig::default() });
        let mut policies: Vec<FsmTtc> =
            scenarios.iter().map(|_| FsmTtc::new(FsmTtcConfig::default(), &env.config().actions_kmh)).collect();
        let mut times: Vec<Vec<EpisodeTimes>> = vec![Vec::new(); scenarios.len()];
        let order: Vec<(usize, usize)> = if self.interleave {
            (0..self.episodes).flat_map(|e| (0..scenarios.len()).map(move |i| (i, e))).collect()
        } else {
            (0..scenarios.len()).flat_map(|i| (0..self.episodes).map(move |e| (i, e))).collect()
        };
        for (i, e) in order {
            let t = self.episode(&mut env, &mut policies[i], &scenarios[i], self.seed_base + e as u64).await?;
            times[i].push(t);
        }
        env.close().await?;
        let rows = scenarios.iter().zip(&times).map(|(s, t)| row(s, t)).collect();
        Ok(EnvReport { density: self.density, backend: self.backend, rows })
    }

    async fn episode(
        &self,
        env: &mut AnyEnv,
        policy: &mut FsmTtc,
        s: &Scenario,
        seed: u64,
    ) -> Result<EpisodeTimes, EnvError> {
        let before = env.times();
        let (mut policy_s, started) = (0.0, Instant::now());
        let mut obs = env.reset(s, Some(self.density), seed).await?;
        policy.reset(s, seed);
        loop {
            let t0 = Instant::now();
            let action = policy.act(&obs)?;
            policy_s += t0.elapsed().as_secs_f64();
            let step = env.step(action).await?;
            obs = step.observation;
            if step.outcome.is_some() {
                break;
            }
        }
        let t = env.times();
        Ok(EpisodeTimes {
            steps: t.steps - before.steps,
            sumo_s: t.sumo_s - before.sumo_s,
            observe_s: t.observe_s - before.observe_s,
            policy_s,
            reset_s: t.reset_s - before.reset_s,
            wall_s: started.elapsed().as_secs_f64(),
        })
    }
}

fn row(s: &Scenario, t: &[EpisodeTimes]) -> EnvRow {
    let sum = |f: fn(&EpisodeTimes) -> f64| t.iter().map(f).sum::<f64>();
    let steps: u64 = t.iter().map(|e| e.steps).sum();
    let per = |x: f64| 1e6 * x / steps.max(1) as f64;
    let (sumo, observe, policy) = (sum(|e| e.sumo_s), sum(|e| e.observe_s), sum(|e| e.policy_s));
    let later: Vec<f64> = t.iter().skip(1).map(|e| e.reset_s).collect();
    EnvRow {
        scenario: s.name.clone(),
        episodes: t.len(),
        steps,
        steps_per_s: steps as f64 / (sumo + observe + policy),
        steps_per_s_with_resets: steps as f64 / sum(|e| e.wall_s),
        sumo_us: per(sumo),
        observe_us: per(observe),
        policy_us: per(policy),
        reset_ms: if later.is_empty() { f64::NAN } else { 1e3 * later.iter().sum::<f64>() / later.len() as f64 },
        first_reset_ms: t.first().map_or(f64::NAN, |e| 1e3 * e.reset_s),
    }
}

impl EnvReport {
    /// The report as a Markdown table.
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "FSM-TTC episodes, {} traffic, one env on one thread, {} (observations: BEV 200×280×3 and graph)\n\n\
             | scenario | episodes | steps | steps/s | steps/s with resets | SUMO µs/step | observation µs/step | policy µs/step | first reset ms | reset ms |\n\
             |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.density.name(),
            match self.backend {
                Backend::Traci => "SUMO over TraCI",
                Backend::Libsumo => "libsumo in a worker process",
            }
        );
        for r in &self.rows {
            out += &format!(
                "| {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |\n",
                r.scenario,
                r.episodes,
                r.steps,
                r.steps_per_s,
                r.steps_per_s_with_resets,
                r.sumo_us,
                r.observe_us,
                r.policy_us,
                r.first_reset_ms,
                r.reset_ms
            );
        }
        let steps: u64 = self.rows.iter().map(|r| r.steps).sum();
        let time: f64 = self.rows.iter().map(|r| r.steps as f64 / r.steps_per_s).sum();
        let wall: f64 = self.rows.iter().map(|r| r.steps as f64 / r.steps_per_s_with_resets).sum();
        let mean = |f: fn(&EnvRow) -> f64| {
            let v: Vec<f64> = self.rows.iter().map(f).filter(|x| x.is_finite()).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        out += &format!(
            "| all | | {steps} | {:.0} | {:.0} | | | | {:.0} | {:.0} |\n",
            steps as f64 / time,
            steps as f64 / wall,
            mean(|r| r.first_reset_ms),
            mean(|r| r.reset_ms)
        );
        out
    }
}
