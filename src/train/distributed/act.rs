//! An actor rank of a distributed run: its share of the actors (their own SUMOs, as in a
//! one-machine run) and a batched inference service with its own acting copy of the network. Its
//! MPI thread (the main thread) gathers the actors' messages for a few milliseconds, sends them to
//! rank 0 as one [`Update`] and applies the [`Reply`]: the learner's counters feed the
//! update-ratio gate, the stop flag stops the actors, fresh weights go to the inference service.

use super::transport::Mpi;
use super::wire::{self, Reply, Update, Welcome, WireEpisode, WireStep};
use super::Partition;
use crate::agent::replay::BitplaneCodec;
use crate::train::checkpoint::TrainState;
use crate::train::inference::InferenceService;
use crate::train::{run, Shared, ToLearner, TrainConfig, TrainError};
use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long the MPI thread gathers the actors' messages before it sends them: long enough to
/// batch a round of decisions of every actor, short enough that weights and the gate stay fresh.
const GATHER: Duration = Duration::from_millis(20);
/// At most this many transitions per update.
const MAX_STEPS: usize = 512;

/// What an actor rank sent in this run (printed at its end; the smoke test adds them up).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ActSummary {
    /// The rank.
    pub rank: usize,
    /// Its actors, by global number.
    pub actors: std::ops::Range<usize>,
    /// Agent transitions sent (demonstrations excluded).
    pub transitions: u64,
    /// Episodes sent (demonstrations excluded).
    pub episodes: u64,
    /// Env steps sent.
    pub env_steps: u64,
    /// Bytes of its updates.
    pub bytes: u64,
}

/// Acts for rank 0 until it says stop. `None`: rank 0 refused to start (it printed why).
pub fn act(mpi: &Mpi, catalog_dir: Result<&Path, String>) -> Result<Option<ActSummary>, TrainError> {
    let rank = mpi.rank();
    mpi.send(0, &wire::encode(&Update::default()));
    let welcome: Welcome = wire::decode(&mpi.receive_from(0)).map_err(|e| TrainError::Actor(e.to_string()))?;
    let Welcome::Start { config, actors, reply } = welcome else { return Ok(None) };
    let mut rank_ = match Rank::start(mpi, &config, &actors, &reply, catalog_dir) {
        Ok(r) => r,
        Err(e) => {
            // Rank 0 stops the run with this message; this rank waits for its answer, then exits.
            let update = Update { failed: Some(format!("rank {rank}: {e}")), last: true, ..Update::default() };
            mpi.send(0, &wire::encode(&update));
            let _ = mpi.receive_from(0);
            return Err(e);
        }
    };
    rank_.serve(mpi)?;
    Ok(Some(rank_.summary))
}

/// mpirun binds each rank to a core by default when it starts at most 2 (to a socket above), and
/// the rank's SUMOs inherit the binding: six actors on one core collect at about half speed
/// (docs/TRAINING.md). Say so when it happens.
fn warn_if_bound(rank: usize, actors: usize) {
    let usable = crate::train::config::cores();
    // SAFETY: sysconf has no preconditions.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize;
    if usable < online && usable < actors {
        tracing::warn!(
            "rank {rank}: bound to {usable} of this machine's {online} cores, which its {actors} actors' SUMOs share \
             (mpirun binds ranks by default); launch with `mpirun --bind-to none`"
        );
    }
}

/// A running actor rank.
struct Rank {
    parts: Option<Parts>,
    summary: ActSummary,
    weights_version: u64,
}

struct Parts {
    codec: BitplaneCodec,
    shared: Arc<Shared>,
    service: InferenceService,
    actors: Vec<std::thread::JoinHandle<crate::train::actor::ActorTimes>>,
    rx: Receiver<ToLearner>,
}

impl Rank {
    fn start(
        mpi: &Mpi,
        config: &str,
        states: &[crate::train::actor::ActorState],
        reply: &Reply,
        catalog_dir: Result<&Path, String>,
    ) -> Result<Rank, TrainError> {
        let cfg = TrainConfig::parse(config)?;
        let partition = Partition::new(cfg.run.actors, mpi.size()).map_err(TrainError::Actor)?;
        let ids = partition.actors_of(mpi.rank());
        warn_if_bound(mpi.rank(), ids.len());
        let catalog_dir = catalog_dir.map_err(TrainError::Actor)?;
        let scenarios = Arc::new(run::training_scenarios(&cfg, catalog_dir)?);
        let options = run::option_models(&cfg)?;
        let codec = run::codec_for(&cfg)?;
        let (version, bytes) =
            reply.weights.clone().ok_or_else(|| TrainError::Actor("rank 0 sent no weights".into()))?;
        let weights = wire::decode_weights(&bytes).map_err(|e| TrainError::Actor(format!("rank 0's weights: {e}")))?;
        let noise_seed = cfg.learner.seed ^ 0x5eed ^ ((mpi.rank() as u64) << 32);
        let (run_cfg, net) = (&cfg.run, cfg.net());
        let service = InferenceService::start(
            &net,
            codec.clone(),
            weights,
            noise_seed,
            ids.len(),
            run_cfg.inference_threads,
            run::acting_mode(&cfg),
        )?;
        // This rank's own counters start at zero; the other ranks' come with every reply.
        let mut state = TrainState::new(cfg.run.actors);
        (state.grad_steps, state.pretrained, state.actors) = (reply.grad_steps, reply.pretrained, states.to_vec());
        state.pretrain_steps = Some(reply.pretrain_steps);
        let shared = Arc::new(Shared::new(&cfg, state.actors.clone(), &state));
        let (tx, rx) = mpsc::channel();
        let actors =
            run::spawn_actors(&cfg, &scenarios, &options, &codec, ids.clone(), states, &shared, &service, &tx)?;
        let summary = ActSummary { rank: mpi.rank(), actors: ids, ..ActSummary::default() };
        let rank =
            Rank { parts: Some(Parts { codec, shared, service, actors, rx }), summary, weights_version: version };
        // The weights are in the service already.
        rank.apply_counters(reply);
        Ok(rank)
    }

    /// Sends updates until the actors stopped and everything they sent went out.
    fn serve(&mut self, mpi: &Mpi) -> Result<(), TrainError> {
        loop {
            let update = self.gather();
            let last = update.last;
            let bytes = wire::encode(&update);
            self.summary.bytes += bytes.len() as u64;
            mpi.send(0, &bytes);
            let reply: Reply = wire::decode(&mpi.receive_from(0)).map_err(|e| TrainError::Actor(e.to_string()))?;
            self.apply(&reply);
            if last {
                break;
            }
        }
        let parts = self.parts.take().expect("started");
        for handle in parts.actors {
            let _ = handle.join();
        }
        parts.service.stop();
        Ok(())
    }

    /// The actors' messages of the next few milliseconds, and this rank's counters.
    fn gather(&mut self) -> Update {
        let parts = self.parts.as_ref().expect("started");
        let mut update = Update::default();
        let deadline = Instant::now() + GATHER;
        let mut closed = false;
        while update.steps.len() < MAX_STEPS {
            let wait = deadline.saturating_duration_since(Instant::now());
            let msg = match parts.rx.recv_timeout(wait) {
                Ok(m) => m,
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => {
                    closed = true;
                    break;
                }
            };
            match msg {
                ToLearner::Episode(e) => {
                    self.summary.episodes += u64::from(!e.demo);
                    update.episodes.push(WireEpisode::of(&e));
                }
                ToLearner::Failed(why) => update.failed = Some(format!("rank {}: {why}", self.summary.rank)),
                step => {
                    let step = WireStep::of(&parts.codec, &step).expect("a step");
                    self.summary.transitions += u64::from(!step.demo);
                    self.summary.env_steps += step.env_steps as u64;
                    update.steps.push(step);
                }
            }
        }
        let s = &parts.shared;
        let states = s.actor_states();
        update.actor_states = self.summary.actors.clone().map(|id| (id as u32, states[id].clone())).collect();
        update.sumo_restarts = s.sumo_restarts.load(Ordering::Relaxed);
        update.dropped_episodes = s.dropped_episodes.load(Ordering::Relaxed);
        update.demo_actors_done = s.demo_actors_done.load(Ordering::SeqCst);
        update.weights_version = self.weights_version;
        update.last = closed;
        update
    }

    /// Rank 0's counters into the gate, its stop flag to the actors, its weights to the service.
    fn apply(&mut self, reply: &Reply) {
        self.apply_counters(reply);
        let Some((version, bytes)) = &reply.weights else { return };
        match wire::decode_weights(bytes) {
            Ok(weights) => {
                self.parts.as_ref().expect("started").service.client().publish(weights);
                self.weights_version = *version;
            }
            Err(e) => tracing::error!("rank {}: cannot read rank 0's weights: {e}", self.summary.rank),
        }
    }

    /// Rank 0's counters into the gate and its stop flag to the actors.
    fn apply_counters(&self, reply: &Reply) {
        let s = &self.parts.as_ref().expect("started").shared;
        s.grad_steps.store(reply.grad_steps, Ordering::Relaxed);
        s.transitions_elsewhere.store(reply.transitions.saturating_sub(reply.acked), Ordering::Relaxed);
        s.env_steps_elsewhere.store(reply.env_steps.saturating_sub(self.summary.env_steps), Ordering::Relaxed);
        s.pretrain_steps.store(reply.pretrain_steps, Ordering::SeqCst);
        s.pretrained.store(reply.pretrained, Ordering::SeqCst);
        if reply.stop {
            s.request_stop();
        } else {
            s.counters_changed();
        }
    }
}
