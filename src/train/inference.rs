//! The inference service: one thread holds the acting copy of the Q-network and answers the
//! actors' requests in batches (one forward pass for all actors that are waiting), with the noisy
//! layers exploring. The learner publishes fresh weights to it; actors never hold weights.
//! Batching matters on 2 cores: a batch of 6 costs little more than a batch of 1 (`dqgat bench
//! train` prints both).

use crate::agent::nets::inference::FusedBevEncoder;
use crate::agent::nets::{InferenceOptions, Mode, QNet, QNetConfig};
use crate::agent::replay::{BitplaneCodec, ObservationCodec, PackedInput};
use crate::agent::AgentError;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tch::{nn, Device, Tensor};

/// Named weight tensors (deep copies), as the learner publishes them.
pub type Weights = Vec<(String, Tensor)>;

/// One actor's question: the greedy-with-noise action for `obs`.
struct Request {
    obs: Arc<PackedInput>,
    reply: SyncSender<Result<i64, String>>,
}

enum Message {
    Act(Request),
    Publish(Weights),
}

/// What the service measured, for `dqgat bench train` and the log.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InferenceStats {
    /// Forward passes run.
    pub batches: u64,
    /// Observations answered (actor decisions).
    pub requests: u64,
    /// In forward passes (decode included), s.
    pub busy_s: f64,
    /// Weight updates received from the learner.
    pub publishes: u64,
}

/// The handle actors and the learner use; cloneable, one per thread.
#[derive(Clone)]
pub struct InferenceClient {
    tx: Sender<Message>,
}

impl InferenceClient {
    /// Blocks until the service has answered (an error if the service is gone or failed).
    pub fn act(&self, obs: Arc<PackedInput>) -> Result<i64, String> {
        let (reply, answer) = mpsc::sync_channel(1);
        self.tx.send(Message::Act(Request { obs, reply })).map_err(|_| "the inference service stopped".to_string())?;
        answer.recv().map_err(|_| "the inference service stopped".to_string())?
    }

    /// Replaces the acting weights (applied before the next batch).
    pub fn publish(&self, weights: Weights) {
        let _ = self.tx.send(Message::Publish(weights));
    }
}

/// Where a learner's fresh weights go.
#[derive(Clone)]
pub enum Publisher {
    /// This process's inference service.
    Local(InferenceClient),
    /// The actor ranks of a distributed run: the newest weights, encoded once, which rank 0's MPI
    /// thread hands to each rank with its next reply.
    Remote(Arc<std::sync::Mutex<Published>>),
}

/// The newest weights of a distributed run, as they go over the wire.
#[derive(Debug, Clone, Default)]
pub struct Published {
    /// Counts publishes from 1 (0: none yet).
    pub version: u64,
    /// [`super::distributed::wire::encode_weights`] bytes.
    pub bytes: Arc<Vec<u8>>,
}

impl Publisher {
    /// Replaces the acting weights with `weights`.
    pub fn publish(&self, weights: Weights) {
        match self {
            Publisher::Local(client) => client.publish(weights),
            Publisher::Remote(slot) => match super::distributed::wire::encode_weights(&weights) {
                Ok(bytes) => {
                    let mut slot = slot.lock().unwrap_or_else(|e| e.into_inner());
                    slot.version += 1;
                    slot.bytes = Arc::new(bytes);
                }
                Err(e) => tracing::error!("cannot encode the weights for the actor ranks: {e}"),
            },
        }
    }
}

/// The batched inference thread: the actors' observations in, greedy/noisy actions out, the learner's weights published in.
pub struct InferenceService {
    thread: Option<JoinHandle<InferenceStats>>,
    client: Option<InferenceClient>,
}

/// Copies of `vs`'s variables in host memory (a GPU learner's too), to publish.
pub fn snapshot(vs: &nn::VarStore) -> Weights {
    tch::no_grad(|| {
        vs.variables().into_iter().map(|(k, v)| (k, crate::agent::device::host_copy(&v.detach()))).collect()
    })
}

impl InferenceService {
    /// Starts the service thread with `weights` in a network of `cfg` whose noise draws from
    /// `noise_seed`, acting in `mode` (training: [`Mode::EXPLORE`]; [`Mode::EVAL`] is
    /// deterministic, for tests). `max_batch`: at most this many requests per forward (the actor
    /// count); `threads`: libtorch threads of the service's forward passes.
    pub fn start(
        cfg: &QNetConfig,
        codec: BitplaneCodec,
        weights: Weights,
        noise_seed: u64,
        max_batch: usize,
        threads: usize,
        mode: Mode,
    ) -> Result<InferenceService, AgentError> {
        let mut vs = nn::VarStore::new(Device::Cpu);
        let net = QNet::with_noise_seed(&(vs.root() / "q"), cfg, noise_seed)?;
        apply(&mut vs, &weights)?;
        let (tx, rx) = mpsc::channel();
        let (ready_tx, ready) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("inference".into())
            .spawn(move || {
                // OpenMP's thread count is per calling thread: this one acts on `threads` cores
                // while the learner keeps its own. One is best with six SUMOs on 2 cores
                // (docs/BENCHMARKS.md): a second OpenMP worker only competes with them.
                tch::set_num_threads(threads.max(1) as i32);
                let _ = ready_tx.send(());
                serve(vs, net, codec, rx, max_batch.max(1), mode)
            })
            .map_err(|e| AgentError::io("cannot start the inference thread", e))?;
        let _ = ready.recv();
        Ok(InferenceService { thread: Some(thread), client: Some(InferenceClient { tx }) })
    }

    /// A handle an actor or the learner sends requests through.
    pub fn client(&self) -> InferenceClient {
        self.client.clone().expect("the service runs until stopped")
    }

    /// Stops the thread once every client is dropped; returns its statistics.
    pub fn stop(mut self) -> InferenceStats {
        self.client = None;
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or_default()
    }
}

fn apply(vs: &mut nn::VarStore, weights: &Weights) -> Result<(), AgentError> {
    let mut vars = vs.variables();
    tch::no_grad(|| {
        for (name, t) in weights {
            let var = vars
                .get_mut(name)
                .ok_or_else(|| AgentError::Shape(format!("published tensor {name} is not in the acting network")))?;
            var.f_copy_(t)?;
        }
        Ok(())
    })
}

/// How long the service waits for the other actors once one request is in: they step in near
/// lock-step, so a short wait turns six forward passes into one.
const GATHER: Duration = Duration::from_micros(1500);

/// The BEV encoder with batch norm folded into the convolutions, in the fastest fp32 execution for
/// a full batch (exact: acting uses the running statistics); rebuilt after every publish. The rest
/// of the network runs as trained, noisy layers drawing fresh noise per batch.
fn fuse(net: &QNet, max_batch: usize) -> Option<FusedBevEncoder> {
    let options = InferenceOptions::fp32_for(net.config(), max_batch as i64);
    match tch::no_grad(|| FusedBevEncoder::new(net.bev_encoder(), options)) {
        Ok(f) => Some(f),
        Err(e) => {
            tracing::warn!("inference: cannot fuse the BEV encoder ({e}); acting with the unfused network");
            None
        }
    }
}

fn serve(
    mut vs: nn::VarStore,
    net: QNet,
    codec: BitplaneCodec,
    rx: Receiver<Message>,
    max_batch: usize,
    mode: Mode,
) -> InferenceStats {
    let mut stats = InferenceStats::default();
    let mut fused = fuse(&net, max_batch);
    let mut batch: Vec<Request> = Vec::with_capacity(max_batch);
    loop {
        let first = match rx.recv() {
            Ok(m) => m,
            Err(_) => return stats, // every client is gone
        };
        let mut pending = Some(first);
        let deadline = Instant::now() + GATHER;
        while let Some(msg) = pending.take() {
            match msg {
                Message::Publish(w) => match apply(&mut vs, &w) {
                    Ok(()) => {
                        stats.publishes += 1;
                        fused = fuse(&net, max_batch);
                    }
                    Err(e) => tracing::error!("inference: {e}"),
                },
                Message::Act(r) => batch.push(r),
            }
            if batch.len() >= max_batch {
                break;
            }
            let wait = deadline.saturating_duration_since(Instant::now());
            pending = if batch.is_empty() {
                rx.recv().ok()
            } else {
                match rx.recv_timeout(wait) {
                    Ok(m) => Some(m),
                    Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => None,
                }
            };
        }
        if batch.is_empty() {
            continue;
        }
        let t0 = Instant::now();
        let answers = forward(&net, fused.as_ref(), &codec, &batch, mode);
        stats.busy_s += t0.elapsed().as_secs_f64();
        stats.batches += 1;
        stats.requests += batch.len() as u64;
        for (i, r) in batch.drain(..).enumerate() {
            let answer = answers.as_ref().map(|a| a[i]).map_err(|e| format!("inference: {e}"));
            let _ = r.reply.send(answer);
        }
    }
}

fn forward(
    net: &QNet,
    fused: Option<&FusedBevEncoder>,
    codec: &BitplaneCodec,
    batch: &[Request],
    mode: Mode,
) -> Result<Vec<i64>, AgentError> {
    let items: Vec<&PackedInput> = batch.iter().map(|r| r.obs.as_ref()).collect();
    let obs = codec.decode_batch(&items);
    let q = tch::no_grad(|| match fused {
        Some(bev) => {
            let z = bev.forward(&net.float_bev(&obs.bev)?)?;
            Ok::<_, AgentError>(net.forward_from_bev_features(&z, &obs, mode)?.q)
        }
        None => net.q_values(&obs, mode),
    })?;
    let best = q.argmax(-1, false);
    Ok(Vec::<i64>::try_from(best)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::batch::HostInput;
    use crate::agent::nets::Variant;
    use crate::agent::replay::InputShape;
    use rand::{Rng, SeedableRng};

    fn small() -> QNetConfig {
        let mut cfg = QNetConfig::cpu(Variant::DqGat);
        cfg.bev_spec.height = 24;
        cfg.bev_spec.width = 32;
        cfg.max_nodes = 6;
        cfg
    }

    fn codec(cfg: &QNetConfig) -> BitplaneCodec {
        BitplaneCodec::new(InputShape::of_net(cfg)).unwrap()
    }

    fn random_obs(codec: &BitplaneCodec, rng: &mut impl Rng) -> PackedInput {
        let s = codec.shape();
        let host = HostInput {
            bev: (0..s.pixels()).map(|_| rng.gen_bool(0.3) as u8).collect(),
            nodes: (0..s.nodes * s.features).map(|_| rng.gen_range(-1.0..1.0)).collect(),
            mask: (0..s.nodes).map(|k| k == 0 || rng.gen_bool(0.5)).collect(),
        };
        codec.encode(&host).unwrap()
    }

    /// `obs`'s Q-values from `net` alone, one observation per forward pass.
    fn single_q(net: &QNet, codec: &BitplaneCodec, obs: &PackedInput) -> Vec<f32> {
        let q = tch::no_grad(|| net.q_values(&codec.decode_batch(&[obs]), Mode::EVAL)).unwrap();
        Vec::<f32>::try_from(q.squeeze_dim(0)).unwrap()
    }

    /// Batched and single forward passes agree to rounding: `action` is `q`'s argmax (up to a
    /// near tie).
    fn is_argmax(q: &[f32], action: usize) -> bool {
        q[action] >= q.iter().cloned().fold(f32::NEG_INFINITY, f32::max) - 1e-4
    }

    #[test]
    fn each_actor_gets_the_action_for_its_own_observation_under_concurrency() {
        let cfg = small();
        let codec = codec(&cfg);
        tch::manual_seed(11);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = QNet::new(&(vs.root() / "q"), &cfg).unwrap();
        let service = InferenceService::start(&cfg, codec.clone(), snapshot(&vs), 1, 6, 1, Mode::EVAL).unwrap();
        // Each actor's observations and their Q-values, computed one at a time up front.
        let work: Vec<Vec<(PackedInput, Vec<f32>)>> = (0..6u64)
            .map(|actor| {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(actor);
                (0..20)
                    .map(|_| {
                        let obs = random_obs(&codec, &mut rng);
                        let q = single_q(&net, &codec, &obs);
                        (obs, q)
                    })
                    .collect()
            })
            .collect();
        std::thread::scope(|scope| {
            for (actor, items) in work.into_iter().enumerate() {
                let client = service.client();
                scope.spawn(move || {
                    for (obs, q) in items {
                        let action = client.act(Arc::new(obs)).unwrap() as usize;
                        // This observation's argmax, not another actor's.
                        assert!(is_argmax(&q, action), "actor {actor}: got {action}, Q = {q:?}");
                    }
                });
            }
        });
        let stats = service.stop();
        // Every request answered once, in at most one batch each. How many shared a batch is
        // the scheduler's choice on a loaded machine, not a property to assert: `dqgat bench
        // train` reports the mean batch.
        assert_eq!(stats.requests, 120);
        assert!((1..=120).contains(&stats.batches), "{stats:?}");
    }

    #[test]
    fn requests_already_waiting_share_one_forward_pass() {
        let cfg = small();
        let codec = codec(&cfg);
        tch::manual_seed(12);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = QNet::new(&(vs.root() / "q"), &cfg).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (tx, rx) = mpsc::channel();
        let mut answers = Vec::new();
        let mut expected = Vec::new();
        // Six actors' requests queued before the service looks: one batch, whatever the scheduler.
        for _ in 0..6 {
            let obs = random_obs(&codec, &mut rng);
            expected.push(single_q(&net, &codec, &obs));
            let (reply, answer) = mpsc::sync_channel(1);
            tx.send(Message::Act(Request { obs: Arc::new(obs), reply })).unwrap();
            answers.push(answer);
        }
        drop(tx);
        let mut acting = nn::VarStore::new(Device::Cpu);
        let acting_net = QNet::with_noise_seed(&(acting.root() / "q"), &cfg, 1).unwrap();
        apply(&mut acting, &snapshot(&vs)).unwrap();
        let stats = serve(acting, acting_net, codec, rx, 6, Mode::EVAL);
        assert_eq!((stats.batches, stats.requests), (1, 6), "{stats:?}");
        for (answer, q) in answers.iter().zip(&expected) {
            let action = answer.recv().unwrap().unwrap() as usize;
            assert!(is_argmax(q, action), "got {action}, Q = {q:?}");
        }
    }

    #[test]
    fn published_weights_replace_the_acting_ones() {
        let cfg = small();
        let codec = codec(&cfg);
        let vs = nn::VarStore::new(Device::Cpu);
        let _net = QNet::new(&(vs.root() / "q"), &cfg).unwrap();
        let service = InferenceService::start(&cfg, codec.clone(), snapshot(&vs), 1, 1, 1, Mode::EVAL).unwrap();
        // Weights whose advantage stream's output bias favours action 3 overwhelmingly.
        let mut weights = snapshot(&vs);
        for (name, t) in weights.iter_mut() {
            if name.contains("advantage") && name.ends_with("bias_mu") && t.size() == [cfg.actions] {
                let bias: Vec<f32> = (0..cfg.actions).map(|a| if a == 3 { 1e4 } else { 0.0 }).collect();
                *t = Tensor::from_slice(&bias);
            }
        }
        service.client().publish(weights);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let action = service.client().act(Arc::new(random_obs(&codec, &mut rng))).unwrap();
        assert_eq!(action, 3);
        assert_eq!(service.stop().publishes, 1);
    }
}
