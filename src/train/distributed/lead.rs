//! Rank 0 of a distributed run: the learner (its own thread, exactly as in a one-machine run: the
//! replay, the update ratio, the logs, the checkpoints) fed by this rank's MPI thread, which
//! answers every actor rank's [`Update`] with a [`Reply`] and turns the update's transitions and
//! episodes into the learner's messages.

use super::transport::Mpi;
use super::wire::{self, Reply, Update, Welcome};
use super::Partition;
use crate::agent::replay::BitplaneCodec;
use crate::train::inference::{snapshot, InferenceStats, Published, Publisher};
use crate::train::learner::{Learner, LearnerEnd, LearnerParts, StopReason};
use crate::train::run::{self, RunStart, TrainPlan, TrainSummary};
use crate::train::{Shared, ToLearner, TrainError};
use std::sync::atomic::Ordering;
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What rank 0 received from one actor rank in this run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RankTally {
    /// Agent transitions (demonstrations excluded).
    pub transitions: u64,
    /// Demonstration transitions.
    pub demo_transitions: u64,
    /// Episodes.
    pub episodes: u64,
    /// Env steps.
    pub env_steps: u64,
    /// Bytes of its updates.
    pub bytes: u64,
    /// SUMOs it restarted, as its last update said.
    pub sumo_restarts: u64,
    /// Episodes it dropped after a SUMO failure.
    pub dropped_episodes: u64,
    /// Its actors that drove all their demonstrations.
    pub demo_actors_done: u64,
    /// It sent its last update.
    pub done: bool,
}

/// A distributed run's summary on rank 0: the learner's, and what each actor rank sent.
pub struct LeadSummary {
    /// As a one-machine run reports it (no actor or inference times: those are the ranks').
    pub train: TrainSummary,
    /// By rank (index 0 is rank 1).
    pub ranks: Vec<RankTally>,
    /// Rank 0's MPI thread decoding, handing on and answering updates (not waiting for them), s.
    pub busy_s: f64,
}

/// Tells every actor rank that rank 0 cannot start (it prints why itself): each waits for its
/// welcome before anything else, so it exits instead of hanging.
pub fn refuse(mpi: &Mpi) {
    for rank in 1..mpi.size() {
        let _ = mpi.receive_from(rank);
        mpi.send(rank, &wire::encode(&Welcome::Refused));
    }
}

/// Runs the learner of `plan` for the job's actor ranks (`partition`, checked against the job's
/// size before the start line), to its stop condition. A failure before the ranks are welcomed
/// refuses them (they exit); one while they act, that they cannot be told of, is printed and
/// aborts the job.
pub fn lead(plan: &TrainPlan, partition: Partition, mpi: &Mpi) -> Result<LeadSummary, TrainError> {
    let cfg = &plan.cfg;
    run::tune_allocator(cfg);
    let ready = run::write_config(plan).and_then(|()| {
        let codec = run::codec_for(cfg)?;
        Ok((codec.clone(), run::start_state(plan, &codec)?))
    });
    let (codec, start) = match ready {
        Ok(r) => r,
        Err(e) => {
            refuse(mpi);
            return Err(e);
        }
    };
    let state = start.state.clone();
    let shared = Arc::new(Shared::new(cfg, state.actors.clone(), &state));
    let published = Arc::new(Mutex::new(Published::default()));
    let publisher = Publisher::Remote(published.clone());
    publisher.publish(snapshot(start.d3qn.online_vars()));
    let tallies = vec![RankTally::default(); partition.ranks - 1];
    let mut desk = Desk { codec, shared: shared.clone(), published, tallies, busy_s: 0.0 };
    // Every rank says hello first; it starts from the run's config, its actors' states and the weights.
    for rank in 1..partition.ranks {
        let _ = mpi.receive_from(rank);
        let reply = desk.reply(rank, 0);
        let welcome = Welcome::Start { config: cfg.to_toml(), actors: state.actors.clone(), reply };
        mpi.send(rank, &wire::encode(&welcome));
    }
    let (tx, rx) = mpsc::channel();
    let started = Instant::now();
    let parts = LearnerParts {
        cfg: cfg.clone(),
        out: plan.out.clone(),
        start,
        shared: shared.clone(),
        infer: publisher,
        signal: plan.signal.clone(),
        progress: run::progress_bar(plan, state.env_steps),
        final_checkpoint: plan.final_checkpoint,
    };
    let learner = std::thread::Builder::new().name("learner".into()).spawn(move || learn(parts, rx));
    let learner = learner.unwrap_or_else(|e| abort(mpi, &TrainError::io("cannot start the learner thread", e)));
    if let Err(e) = desk.serve(mpi, tx, &learner) {
        abort(mpi, &e);
    }
    let (result, end) =
        learner.join().unwrap_or_else(|_| abort(mpi, &TrainError::Actor("the learner panicked".into())));
    let stop = result?;
    let end = end.ok_or_else(|| TrainError::Actor("the learner did not start".into()))?;
    let restarts = shared.sumo_restarts.load(Ordering::Relaxed);
    let from = RunStart { at: started, env_steps: state.env_steps, grad_steps: state.grad_steps };
    let train = run::summarize(plan, stop, end, from, restarts, Vec::new(), InferenceStats::default());
    Ok(LeadSummary { train, ranks: desk.tallies, busy_s: desk.busy_s })
}

/// Prints `e` and ends the job: the actor ranks are mid-run and cannot be told.
fn abort(mpi: &Mpi, e: &TrainError) -> ! {
    eprintln!("error: {e}");
    mpi.abort(1)
}

type LearnResult = (Result<StopReason, TrainError>, Option<LearnerEnd>);

/// The learner thread: as in a one-machine run, then it says the run is stopping.
fn learn(parts: LearnerParts, rx: mpsc::Receiver<ToLearner>) -> LearnResult {
    let shared = parts.shared.clone();
    tch::set_num_threads(parts.cfg.run.learner_threads() as i32);
    let mut learner = match Learner::new(parts) {
        Ok(l) => l,
        Err(e) => {
            shared.request_stop();
            return (Err(e), None);
        }
    };
    let result = learner.run(&rx);
    shared.request_stop();
    (result, Some(learner.end()))
}

/// Rank 0's MPI side: the counters it reports and what it received.
struct Desk {
    codec: BitplaneCodec,
    shared: Arc<Shared>,
    published: Arc<Mutex<Published>>,
    tallies: Vec<RankTally>,
    busy_s: f64,
}

impl Desk {
    /// Answers updates until every actor rank sent its last one; then the learner's channel closes.
    fn serve(
        &mut self,
        mpi: &Mpi,
        tx: Sender<ToLearner>,
        learner: &std::thread::JoinHandle<LearnResult>,
    ) -> Result<(), TrainError> {
        while self.tallies.iter().any(|t| !t.done) {
            if learner.is_finished() {
                self.shared.request_stop();
            }
            let Some((rank, bytes)) = mpi.try_receive() else {
                std::thread::sleep(Duration::from_micros(300));
                continue;
            };
            let t0 = Instant::now();
            if rank == 0 || rank > self.tallies.len() {
                return Err(TrainError::Actor(format!("a message from rank {rank}, which has no actors")));
            }
            let update: Update = wire::decode(&bytes).map_err(|e| TrainError::Actor(format!("rank {rank}: {e}")))?;
            let (version, last) = (update.weights_version, update.last);
            self.tallies[rank - 1].bytes += bytes.len() as u64;
            self.take(rank, update, &tx)?;
            let reply = self.reply(rank, version);
            mpi.send(rank, &wire::encode(&reply));
            self.tallies[rank - 1].done |= last;
            self.busy_s += t0.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// Hands an update's contents to the learner (which may have stopped: then they are dropped).
    fn take(&mut self, rank: usize, update: Update, tx: &Sender<ToLearner>) -> Result<(), TrainError> {
        let shared = &self.shared;
        let tally = &mut self.tallies[rank - 1];
        for step in update.steps {
            let (demo, env_steps) = (step.demo, step.env_steps as u64);
            let msg = step.into_message(&self.codec).map_err(|e| TrainError::Actor(format!("rank {rank}: {e}")))?;
            match demo {
                true => tally.demo_transitions += 1,
                false => {
                    tally.transitions += 1;
                    shared.transitions.fetch_add(1, Ordering::Relaxed);
                }
            }
            tally.env_steps += env_steps;
            shared.env_steps.fetch_add(env_steps, Ordering::Relaxed);
            let _ = tx.send(msg);
        }
        for e in update.episodes {
            let record = e.into_record().map_err(|e| TrainError::Actor(format!("rank {rank}: {e}")))?;
            tally.episodes += u64::from(!record.demo);
            let _ = tx.send(ToLearner::Episode(record));
        }
        for (id, state) in update.actor_states {
            shared.set_actor_state(id as usize, state);
        }
        (tally.sumo_restarts, tally.dropped_episodes) = (update.sumo_restarts, update.dropped_episodes);
        tally.demo_actors_done = update.demo_actors_done;
        let sum = |f: fn(&RankTally) -> u64| self.tallies.iter().map(f).sum::<u64>();
        shared.sumo_restarts.store(sum(|t| t.sumo_restarts), Ordering::Relaxed);
        shared.dropped_episodes.store(sum(|t| t.dropped_episodes), Ordering::Relaxed);
        shared.demo_actors_done.store(sum(|t| t.demo_actors_done), Ordering::SeqCst);
        if let Some(why) = update.failed {
            let _ = tx.send(ToLearner::Failed(why));
        }
        Ok(())
    }

    /// The counters now, the stop flag, and the weights when the rank's are older than the newest.
    fn reply(&self, rank: usize, weights_version: u64) -> Reply {
        let s = &self.shared;
        let published = self.published.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let weights = (published.version > weights_version)
            .then(|| (published.version, serde_bytes::ByteBuf::from(published.bytes.as_ref().clone())));
        Reply {
            grad_steps: s.grad_steps.load(Ordering::Relaxed),
            transitions: s.transitions.load(Ordering::Relaxed),
            acked: self.tallies[rank - 1].transitions,
            env_steps: s.env_steps.load(Ordering::Relaxed),
            pretrained: s.pretrained.load(Ordering::Relaxed),
            pretrain_steps: s.pretrain_steps.load(Ordering::Relaxed),
            stop: s.stop.load(Ordering::Relaxed),
            weights,
        }
    }
}
