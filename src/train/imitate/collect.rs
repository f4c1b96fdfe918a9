//! The demonstrations: `run.actors` envs in parallel, each driving its share of the episodes with
//! the demonstrator (FSM-TTC with the config's thresholds), deciding every `mdp.decision_steps`
//! steps as the learned policy will, and keeping (observation, the demonstrator's action) at every
//! decision. Episode k of actor a is seeded `run.base_seed + a·SEED_STRIDE + k` (the training
//! actors' scheme), so the set is a function of the config alone, whatever the scheduling.

use super::super::config::SEED_STRIDE;
use super::{ImitationError, ImitationPlan};
use crate::agent::batch::HostInput;
use crate::agent::replay::{BitplaneCodec, ObservationCodec, PackedInput};
use crate::env::{AnyEnv, EnvError, FsmTtc, OutcomeKind, Policy};
use crate::scenario::{Density, Scenario};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

/// One demonstration episode.
#[derive(Debug)]
pub struct DemoEpisode {
    /// The actor (env) that drove it.
    pub actor: usize,
    /// Its number among the actor's episodes.
    pub index: u64,
    /// The scenario's catalog name.
    pub scenario: String,
    /// Its traffic.
    pub density: Density,
    /// Its traffic seed.
    pub seed: u64,
    /// How it ended ([`OutcomeKind::Unstarted`]: the ego found no room, no samples).
    pub outcome: OutcomeKind,
    /// (observation, the demonstrator's action) at every decision.
    pub samples: Vec<(PackedInput, i64)>,
}

/// What the demonstrator did, over the whole set.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DemoStats {
    /// Episodes driven (unstarted ones included).
    pub episodes: u64,
    /// Of those, reached the goal.
    pub successes: u64,
    /// Collided.
    pub collisions: u64,
    /// Hit the time limit (jams included).
    pub timeouts: u64,
    /// The ego left the simulation otherwise (teleported or removed); absent from the file when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub errors: u64,
    /// The ego could not be inserted: no samples.
    pub unstarted: u64,
    /// Decisions kept.
    pub samples: u64,
    /// How often each action was the label.
    pub action_counts: Vec<u64>,
}

impl DemoStats {
    /// Counts every episode of `set` for a policy with `actions` actions.
    pub fn of(set: &[DemoEpisode], actions: usize) -> DemoStats {
        let mut s = DemoStats { action_counts: vec![0; actions], ..DemoStats::default() };
        for e in set {
            s.episodes += 1;
            match e.outcome {
                OutcomeKind::Success => s.successes += 1,
                OutcomeKind::Collision => s.collisions += 1,
                OutcomeKind::Unstarted => s.unstarted += 1,
                OutcomeKind::Error => s.errors += 1,
                OutcomeKind::Timeout | OutcomeKind::Jam | OutcomeKind::Gridlock => s.timeouts += 1,
            }
            for (_, a) in &e.samples {
                s.samples += 1;
                if let Some(c) = s.action_counts.get_mut(*a as usize) {
                    *c += 1;
                }
            }
        }
        s
    }
}

/// Which scenario and traffic actor `actor`'s episode `index` drives: every (scenario, density)
/// pair in turn across the whole set.
fn cell(plan: &ImitationPlan, actor: usize, index: u64) -> (&Scenario, Density) {
    let per_actor = plan.cfg.imitation().episodes_per_actor;
    let j = actor as u64 * per_actor + index;
    let (s, d) = (plan.scenarios.len() as u64, plan.cfg.run.densities.len() as u64);
    (&plan.scenarios[(j % s) as usize], plan.cfg.run.densities[((j / s) % d) as usize])
}

/// Drives every demonstration episode; returns them ordered by (actor, index).
pub fn collect(plan: &ImitationPlan, progress: &indicatif::ProgressBar) -> Result<Vec<DemoEpisode>, ImitationError> {
    let codec = BitplaneCodec::new(crate::agent::replay::InputShape::of_net(&plan.cfg.net()))?;
    let stop = AtomicBool::new(false);
    let results: Vec<Result<Vec<DemoEpisode>, ImitationError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..plan.cfg.run.actors)
            .map(|actor| {
                let (codec, stop) = (codec.clone(), &stop);
                scope.spawn(move || {
                    let out = drive_actor(plan, actor, &codec, stop, progress);
                    if out.is_err() {
                        stop.store(true, Ordering::Relaxed);
                    }
                    out
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or(Err(ImitationError::Panicked))).collect()
    });
    let mut all = Vec::new();
    for r in results {
        all.extend(r?);
    }
    Ok(all)
}

/// SUMO restarts an actor allows per episode before it gives up.
const RESTARTS: u32 = 3;

fn drive_actor(
    plan: &ImitationPlan,
    actor: usize,
    codec: &BitplaneCodec,
    stop: &AtomicBool,
    progress: &indicatif::ProgressBar,
) -> Result<Vec<DemoEpisode>, ImitationError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| ImitationError::Io { context: "cannot start an async runtime".into(), source: e })?;
    let env_cfg = plan.cfg.env()?;
    let mut env = AnyEnv::new(env_cfg.clone());
    let mut out = Vec::new();
    for index in 0..plan.cfg.imitation().episodes_per_actor {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let (scenario, density) = cell(plan, actor, index);
        let seed = plan.cfg.run.base_seed + actor as u64 * SEED_STRIDE + index;
        let mut restarts = 0;
        let episode = loop {
            match rt.block_on(drive(plan, &mut env, &env_cfg.actions_kmh, codec, scenario, density, seed)) {
                Err(e) if e.is_fatal() && restarts < RESTARTS => {
                    tracing::warn!(
                        "SUMO failed in demonstration {}/{index} ({}): {e}; restarting it",
                        actor,
                        scenario.name
                    );
                    restarts += 1;
                    env = AnyEnv::new(env_cfg.clone());
                }
                Err(e) => {
                    let _ = rt.block_on(env.close());
                    return Err(ImitationError::Env(format!(
                        "demonstration {actor}/{index} in {}: {e}",
                        scenario.name
                    )));
                }
                Ok(done) => break done,
            }
        };
        let (outcome, samples) = episode;
        out.push(DemoEpisode { actor, index, scenario: scenario.name.clone(), density, seed, outcome, samples });
        progress.inc(1);
    }
    let _ = rt.block_on(env.close());
    Ok(out)
}

type Driven = (OutcomeKind, Vec<(PackedInput, i64)>);

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// One episode with the demonstrator deciding every `decision_steps` steps.
async fn drive(
    plan: &ImitationPlan,
    env: &mut AnyEnv,
    actions_kmh: &[f64],
    codec: &BitplaneCodec,
    scenario: &Scenario,
    density: Density,
    seed: u64,
) -> Result<Driven, ImitationError> {
    let net = plan.cfg.net();
    let every = plan.cfg.mdp.decision_steps.max(1) as usize;
    let mut obs = match env.reset(scenario, Some(density), seed).await {
        Err(EnvError::EgoNotInserted { .. }) => return Ok((OutcomeKind::Unstarted, Vec::new())),
        other => other.map_err(ImitationError::from_env)?,
    };
    let mut demonstrator = FsmTtc::new(plan.cfg.imitation().demonstrator.clone(), actions_kmh);
    demonstrator.reset(scenario, seed);
    let (mut samples, mut action, mut step) = (Vec::new(), 0, 0);
    loop {
        if step % every == 0 {
            action = demonstrator.act(&obs).map_err(|e| ImitationError::from_env(e.into()))?;
            samples.push((codec.encode(&HostInput::from_env(&obs, &net)?)?, action as i64));
        }
        let r = env.step(action).await.map_err(ImitationError::from_env)?;
        obs = r.observation;
        if let Some(o) = r.outcome {
            return Ok((o.kind(), samples));
        }
        step += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_count_outcomes_samples_and_labels() {
        let codec = BitplaneCodec::new(crate::agent::replay::InputShape {
            channels: 1,
            height: 8,
            width: 8,
            nodes: 2,
            features: 10,
            speed_planes: 0,
        })
        .unwrap();
        let host = HostInput { bev: vec![0; 64], nodes: vec![0.0; 20], mask: vec![true, false] };
        let p = codec.encode(&host).unwrap();
        let ep = |outcome: OutcomeKind, actions: &[i64]| DemoEpisode {
            actor: 0,
            index: 0,
            scenario: "int-cross".into(),
            density: Density::Regular,
            seed: 1,
            outcome,
            samples: actions.iter().map(|&a| (p.clone(), a)).collect(),
        };
        use OutcomeKind::*;
        let set = [
            ep(Success, &[4, 4, 2]),
            ep(Collision, &[4]),
            ep(Unstarted, &[]),
            ep(Timeout, &[0, 0]),
            ep(Jam, &[]),
            ep(Error, &[]),
        ];
        let s = DemoStats::of(&set, 5);
        assert_eq!((s.episodes, s.successes, s.collisions, s.unstarted, s.timeouts, s.errors), (6, 1, 1, 1, 2, 1));
        assert_eq!(s.samples, 6);
        assert_eq!(s.action_counts, vec![2, 0, 1, 0, 3]);
    }
}
