//! Runs a plan's trials on `jobs` worker threads, each with its own SUMO (one env reused across
//! every scenario and trial it takes) and its own policy instance. A trial's episodes depend only
//! on its seeds, so the results are the same whatever the number of workers.

use super::journal::{Finished, Journal};
use super::results::{EvalResults, Timing, TrialRecord};
use super::{EvalError, EvalPlan};
use crate::env::{AnyEnv, EnvError, Outcome, OutcomeKind, Policy};
use crate::scenario::{Density, Scenario};
use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

/// A SUMO that dies mid-trial is restarted and the trial rerun this often before giving up.
const SUMO_RESTARTS: u32 = 3;

#[derive(Debug, Clone)]
struct Job<'p> {
    scenario: &'p Scenario,
    density: Density,
    trial: u32,
}

/// What a worker reports per trial.
struct Done {
    record: TrialRecord,
    env_steps: u64,
}

/// Runs every trial of `plan` (after validating it) on `plan.jobs` threads and returns the results;
/// a SUMO that dies mid-trial is restarted and the trial rerun, up to 3 times, and a trial that
/// kills it every time is counted as an `error` (the evaluation goes on).
pub fn run(plan: &EvalPlan) -> Result<EvalResults, EvalError> {
    run_journaled(plan, None)
}

/// [`run`], with every finished trial appended to `journal` as it arrives; the trials the journal
/// holds from before (an interrupted run's) are not run again but counted as they were written.
pub fn run_journaled(plan: &EvalPlan, mut journal: Option<&mut Journal>) -> Result<EvalResults, EvalError> {
    plan.validate()?;
    // Each worker runs its own network next to its own SUMO: one libtorch (OpenMP) thread each,
    // or their thread teams wait on cores the SUMOs hold (2× slower with 2 jobs on 2 cores,
    // docs/BENCHMARKS.md). Always one, whatever --jobs, so a network's Q-values (and so its
    // actions, near ties included) do not depend on the number of workers.
    tch::set_num_threads(1);
    let before = journal.as_mut().map(|j| std::mem::take(&mut j.before)).unwrap_or_default();
    let all: Vec<Job> = plan
        .scenarios
        .iter()
        .flat_map(|scenario| {
            plan.densities
                .iter()
                .flat_map(move |&density| (0..plan.trials).map(move |trial| Job { scenario, density, trial }))
        })
        .collect();
    let total = all.len();
    let written: HashSet<(&str, Density, u32)> =
        before.iter().map(|f| (f.record.scenario.as_str(), f.record.density, f.record.trial)).collect();
    let jobs: Vec<Job> =
        all.into_iter().filter(|j| !written.contains(&(j.scenario.name.as_str(), j.density, j.trial))).collect();
    // The clock goes on from where the interrupted run stopped.
    let wall_before = before.iter().map(|f| f.wall_s).fold(0.0, f64::max);
    let mut env_steps: u64 = before.iter().map(|f| f.env_steps).sum();
    let mut records: Vec<TrialRecord> = Vec::with_capacity(total);
    records.extend(before.into_iter().filter(|f| plan.has_trial(&f.record)).map(|f| f.record));
    let bar = progress_bar(plan, total as u64);
    bar.set_position(records.len() as u64);
    bar.reset_eta();
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let crashes = Crashes { count: AtomicUsize::new(0), budget: (total / 100).max(3) };
    let (tx, rx) = mpsc::channel::<Result<Done, EvalError>>();
    let mut failure = None;
    std::thread::scope(|scope| {
        for _ in 0..plan.jobs.min(jobs.len()) {
            let tx = tx.clone();
            let (jobs, next, stop, crashes) = (&jobs, &next, &stop, &crashes);
            scope.spawn(move || worker(plan, jobs, next, stop, crashes, tx));
        }
        drop(tx);
        for msg in rx {
            let written = msg.and_then(|done| {
                if let Some(j) = journal.as_mut() {
                    let wall_s = wall_before + started.elapsed().as_secs_f64();
                    j.append(&Finished { record: done.record.clone(), env_steps: done.env_steps, wall_s })?;
                }
                Ok(done)
            });
            match written {
                Ok(done) => {
                    env_steps += done.env_steps;
                    bar.inc(1);
                    records.push(done.record);
                }
                Err(e) => {
                    stop.store(true, Ordering::Relaxed);
                    failure.get_or_insert(e);
                }
            }
        }
    });
    bar.finish_and_clear();
    if let Some(e) = failure {
        return Err(e);
    }
    let wall_s = wall_before + started.elapsed().as_secs_f64();
    let timing = Timing {
        wall_s,
        jobs: plan.jobs,
        env_steps,
        env_steps_per_s: env_steps as f64 / wall_s,
        backend: plan.env.backend,
    };
    Ok(EvalResults::new(plan, records, timing))
}

fn progress_bar(plan: &EvalPlan, n: u64) -> indicatif::ProgressBar {
    if !plan.progress {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n);
    let style = indicatif::ProgressStyle::with_template(
        "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} trials ({per_sec}, eta {eta})",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_prefix(format!("eval {}", plan.policy_name()));
    bar
}

/// Trials that crashed SUMO on every try, and how many an evaluation counts as errors before it
/// gives up (1 % of its trials, at least 3): a SUMO that cannot run at all fails the command.
struct Crashes {
    count: AtomicUsize,
    budget: usize,
}

fn worker(
    plan: &EvalPlan,
    jobs: &[Job],
    next: &AtomicUsize,
    stop: &AtomicBool,
    crashes: &Crashes,
    tx: mpsc::Sender<Result<Done, EvalError>>,
) {
    let result = (|| -> Result<(), EvalError> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| EvalError::Input(format!("cannot start an async runtime: {e}")))?;
        let mut policy = plan.policy.build(&plan.env)?;
        let mut env = new_env(plan, policy.as_ref());
        while !stop.load(Ordering::Relaxed) {
            let Some(job) = jobs.get(next.fetch_add(1, Ordering::Relaxed)) else { break };
            let mut restarts = 0;
            let done = loop {
                match rt.block_on(trial(plan, &mut env, policy.as_mut(), job)) {
                    Err(e) if e.is_fatal() && restarts < SUMO_RESTARTS => {
                        tracing::warn!("SUMO failed in {} trial {}: {e}; restarting it", job.scenario.name, job.trial);
                        restarts += 1;
                        env = new_env(plan, policy.as_ref());
                    }
                    // The same trial crashed SUMO every time (SUMO 1.15 aborts on a failed
                    // assertion in some junction states): the trial is an error, the evaluation
                    // goes on with a fresh SUMO.
                    Err(e) if e.is_fatal() && crashes.count.fetch_add(1, Ordering::Relaxed) < crashes.budget => {
                        tracing::warn!(
                            "SUMO failed in {} trial {} {} times: {e}; counted as an error",
                            job.scenario.name,
                            job.trial,
                            restarts + 1
                        );
                        env = new_env(plan, policy.as_ref());
                        break crashed_trial(plan, job, &e);
                    }
                    other => break other?,
                }
            };
            if tx.send(Ok(done)).is_err() {
                break;
            }
        }
        let _ = rt.block_on(env.close());
        Ok(())
    })();
    if let Err(e) = result {
        let _ = tx.send(Err(e));
    }
}

/// The record of a trial whose SUMO died on every try: an `error`, SUMO's message as its detail.
fn crashed_trial(plan: &EvalPlan, job: &Job<'_>, e: &EnvError) -> Done {
    let mut record = TrialRecord::new(&job.scenario.name, job.density, job.trial);
    record.seed = plan.seed(job.trial, 0);
    record.attempts = SUMO_RESTARTS + 1;
    record.finish(&Outcome::Error { reason: format!("SUMO died on every try: {e}") }, 0.0, 0.0, 0);
    Done { record, env_steps: 0 }
}

/// A timeout's detail when the ego froze on a junction's internal lane.
const FROZE_IN_JUNCTION: &str = "froze inside the junction: the ego stood past its stop line, in the way of traffic";

/// On the plan's backend: in this thread over TraCI, or in a worker process on libsumo.
fn new_env(plan: &EvalPlan, policy: &dyn Policy) -> AnyEnv {
    let mut env = AnyEnv::new(plan.env.clone());
    env.set_driver(policy.driver());
    env
}

/// One trial: episodes with the trial's seeds until one does not time out (or the recounts run
/// out); an ego SUMO cannot insert (its start blocked by a queue) also takes the next seed.
async fn trial(plan: &EvalPlan, env: &mut AnyEnv, policy: &mut dyn Policy, job: &Job<'_>) -> Result<Done, EnvError> {
    let (s, density) = (job.scenario, job.density);
    let mut record = TrialRecord::new(&s.name, density, job.trial);
    let mut env_steps = 0;
    for attempt in 0..=plan.max_recounts {
        let seed = plan.seed(job.trial, attempt);
        record.seed = seed;
        record.attempts = attempt + 1;
        let mut obs = match env.reset(s, Some(density), seed).await {
            Err(EnvError::EgoNotInserted { .. }) => {
                record.not_inserted += 1;
                record.outcome = OutcomeKind::Unstarted;
                record.discounted_return = 0.0; // no episode ran, so none counts
                continue;
            }
            other => other?,
        };
        policy.reset(s, seed);
        let (mut reward, mut steps) = (0.0, 0u32);
        // The ego after each step: the objective audit scores the episode from these.
        let mut steps_seen = Vec::new();
        let outcome = loop {
            let action = policy.act(&obs)?;
            let step = env.step(action).await?;
            reward += step.reward;
            steps += 1;
            steps_seen.push(step.ego());
            obs = step.observation;
            if let Some(o) = step.outcome {
                break o;
            }
        };
        env_steps += steps as u64;
        record.finish(&outcome, env.elapsed(), reward, steps);
        if outcome == (Outcome::Timeout { jammed: false }) && steps_seen.last().is_some_and(|e| e.in_junction) {
            // The commonest freeze of a trained model: it stopped past its stop line, and SUMO's
            // drivers wait for it while it waits for them (docs/RESULTS.md, "Blocking the box").
            record.detail = FROZE_IN_JUNCTION.into();
        }
        record.background_collisions = env.background_collisions();
        // Overwritten by a later attempt: only the episode that counts is scored.
        record.discounted_return = plan.objective.episode_return(&steps_seen, &outcome);
        if outcome == (Outcome::Timeout { jammed: true }) && attempt < plan.max_recounts {
            record.recounted += 1;
            continue;
        }
        break;
    }
    Ok(Done { record, env_steps })
}
