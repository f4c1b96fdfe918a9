//! What goes over MPI between rank 0 (the learner) and an actor rank, and how it is encoded. Pure:
//! no MPI here, so the protocol is unit-tested without `mpirun`.
//!
//! The protocol is a pull: an actor rank sends an [`Update`] (its transitions, episodes and
//! counters since the last one) and waits for the [`Reply`] (the learner's counters, the stop flag
//! and, when newer than the rank's, the weights). Rank 0 never sends unasked, so two blocking sends
//! can never meet and deadlock, whatever the message sizes. Messages are bincode; observations go
//! as the replay's own compressed records ([`ObservationCodec::write`]), so a transition costs on
//! the wire what it costs in the replay.

use crate::agent::replay::{BitplaneCodec, ObservationCodec, PackedInput};
use crate::env::OutcomeKind;
use crate::scenario::Density;
use crate::train::actor::{ActorState, EpisodeRecord};
use crate::train::ToLearner;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// An actor rank's report to rank 0.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Update {
    /// Transitions since the last update, in the order the actors sent them.
    pub steps: Vec<WireStep>,
    /// Episodes finished since the last update.
    pub episodes: Vec<WireEpisode>,
    /// The rank's actors' RNG positions and episode counts, by global actor number.
    pub actor_states: Vec<(u32, ActorState)>,
    /// SUMOs (or env workers) this rank restarted in this run.
    pub sumo_restarts: u64,
    /// Episodes this rank dropped after a SUMO failure in this run.
    pub dropped_episodes: u64,
    /// This rank's actors that drove all their demonstration episodes.
    pub demo_actors_done: u64,
    /// An actor gave up: training stops with this message.
    pub failed: Option<String>,
    /// The version of the weights the rank acts with (0: none yet).
    pub weights_version: u64,
    /// The rank's actors stopped and everything they sent is in this or an earlier update.
    pub last: bool,
}

/// One transition as [`ToLearner::Step`] carries it, its observations as codec records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireStep {
    /// Global actor number.
    pub actor: u32,
    /// s, as [`ObservationCodec::write`] writes it.
    #[serde(with = "serde_bytes")]
    pub obs: Vec<u8>,
    /// The decision taken in s.
    pub action: i64,
    /// The n-step discounted reward sum.
    pub reward: f32,
    /// s′, as [`ObservationCodec::write`] writes it.
    #[serde(with = "serde_bytes")]
    pub next: Vec<u8>,
    /// The episode ended inside the window: no bootstrap.
    pub done: bool,
    /// Decisions from s to s′.
    pub steps: u8,
    /// SUMO steps the actor took since its previous transition.
    pub env_steps: u32,
    /// FSM-TTC drove (a demonstration).
    pub demo: bool,
}

/// One finished episode ([`EpisodeRecord`], its outcome by name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireEpisode {
    /// Global actor number.
    pub actor: usize,
    /// Scenario name.
    pub scenario: String,
    /// Traffic density.
    pub density: Density,
    /// Traffic seed.
    pub seed: u64,
    /// Its [`OutcomeKind`] by name.
    pub outcome: String,
    /// Env steps the ego drove.
    pub steps: u32,
    /// Undiscounted sum of its rewards.
    pub reward: f64,
    /// Simulated seconds from the ego's appearance.
    pub time_s: f64,
    /// FSM-TTC drove.
    pub demo: bool,
}

/// Rank 0's answer to an [`Update`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Reply {
    /// Gradient steps taken (this run and the runs it resumes).
    pub grad_steps: u64,
    /// Agent transitions received from every rank (the update ratio counts these).
    pub transitions: u64,
    /// Of those, this rank's in this run.
    pub acked: u64,
    /// Env steps of every rank (this run and the runs it resumes).
    pub env_steps: u64,
    /// The demonstration pre-training is done (or there is none).
    pub pretrained: bool,
    /// Gradient steps the pre-training took, which the update-ratio gate leaves out.
    pub pretrain_steps: u64,
    /// Training is stopping: the rank's actors finish their step and the rank sends its last update.
    pub stop: bool,
    /// Newer weights than the update's `weights_version`: (version, [`encode_weights`] bytes).
    pub weights: Option<(u64, serde_bytes::ByteBuf)>,
}

/// The first message of each side: what an actor rank needs to start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Welcome {
    /// The run's resolved config (TOML), the actors' start states (by global number) and the
    /// current counters and weights in the [`Reply`].
    Start {
        /// The resolved config, as the run's config.toml holds it.
        config: String,
        /// Every actor's start state, by global actor number.
        actors: Vec<ActorState>,
        /// Counters and the first weights.
        reply: Reply,
    },
    /// Rank 0 could not start (a bad config, a missing file): it said why; the rank exits.
    Refused,
}

/// A message that does not decode: a rank of another dqgat version, or a broken transport.
#[derive(Debug, thiserror::Error)]
#[error("a malformed MPI message ({0}): every rank must run the same dqgat binary")]
pub struct WireError(String);

/// Encodes any message.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    bincode::serialize(msg).expect("in-memory bincode of plain data cannot fail")
}

/// Decodes a message of type `T`.
pub fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, WireError> {
    bincode::deserialize(bytes).map_err(|e| WireError(e.to_string()))
}

fn record(codec: &BitplaneCodec, obs: &PackedInput) -> Vec<u8> {
    let mut out = Vec::with_capacity(codec.stored_bytes(obs) + 16);
    codec.write(obs, &mut out).expect("writing to a Vec cannot fail");
    out
}

impl WireStep {
    /// The wire form of an actor's [`ToLearner::Step`] (`None` for other messages).
    pub fn of(codec: &BitplaneCodec, msg: &ToLearner) -> Option<WireStep> {
        match msg {
            ToLearner::Step { actor, obs, action, reward, next, done, steps, env_steps, demo } => Some(WireStep {
                actor: *actor,
                obs: record(codec, obs),
                action: *action,
                reward: *reward,
                next: record(codec, next),
                done: *done,
                steps: *steps,
                env_steps: *env_steps,
                demo: *demo,
            }),
            _ => None,
        }
    }

    /// The [`ToLearner::Step`] it carries.
    pub fn into_message(self, codec: &BitplaneCodec) -> Result<ToLearner, WireError> {
        let read = |bytes: &[u8]| codec.read(&mut &bytes[..]).map(Arc::new).map_err(|e| WireError(e.to_string()));
        Ok(ToLearner::Step {
            actor: self.actor,
            obs: read(&self.obs)?,
            action: self.action,
            reward: self.reward,
            next: read(&self.next)?,
            done: self.done,
            steps: self.steps,
            env_steps: self.env_steps,
            demo: self.demo,
        })
    }
}

impl WireEpisode {
    /// The wire form of `e`.
    pub fn of(e: &EpisodeRecord) -> WireEpisode {
        WireEpisode {
            actor: e.actor,
            scenario: e.scenario.clone(),
            density: e.density,
            seed: e.seed,
            outcome: e.outcome.to_string(),
            steps: e.steps,
            reward: e.reward,
            time_s: e.time_s,
            demo: e.demo,
        }
    }

    /// The record it carries.
    pub fn into_record(self) -> Result<EpisodeRecord, WireError> {
        let outcome = OutcomeKind::parse(&self.outcome)
            .ok_or_else(|| WireError(format!("unknown episode outcome {:?}", self.outcome)))?;
        Ok(EpisodeRecord {
            actor: self.actor,
            scenario: self.scenario,
            density: self.density,
            seed: self.seed,
            outcome,
            steps: self.steps,
            reward: self.reward,
            time_s: self.time_s,
            demo: self.demo,
        })
    }
}

/// A `'static` writer into a buffer the caller keeps (tch boxes the stream it writes to).
#[derive(Clone, Default)]
struct SharedBuf(Arc<std::sync::Mutex<Vec<u8>>>);

impl std::io::Write for SharedBuf {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Named weight tensors as bytes (PyTorch's own serialisation, any dtype).
pub fn encode_weights(weights: &[(String, tch::Tensor)]) -> Result<Vec<u8>, tch::TchError> {
    let buf = SharedBuf::default();
    tch::Tensor::save_multi_to_stream(weights, buf.clone())?;
    let bytes = std::mem::take(&mut *buf.0.lock().unwrap_or_else(|e| e.into_inner()));
    Ok(bytes)
}

/// The tensors [`encode_weights`] wrote.
pub fn decode_weights(bytes: &[u8]) -> Result<Vec<(String, tch::Tensor)>, tch::TchError> {
    tch::Tensor::load_multi_from_stream(std::io::Cursor::new(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::batch::HostInput;
    use crate::agent::nets::{QNetConfig, Variant};
    use crate::agent::replay::InputShape;

    fn codec() -> BitplaneCodec {
        let mut cfg = QNetConfig::cpu(Variant::DqGat);
        cfg.bev_spec.height = 16;
        cfg.bev_spec.width = 24;
        cfg.max_nodes = 4;
        BitplaneCodec::new(InputShape::of_net(&cfg)).unwrap()
    }

    fn packed(codec: &BitplaneCodec, seed: u8) -> PackedInput {
        let s = codec.shape();
        let host = HostInput {
            bev: (0..s.pixels()).map(|i| ((i as u8).wrapping_mul(seed) % 3 == 0) as u8).collect(),
            nodes: (0..s.nodes * s.features).map(|i| i as f32 * 0.01 * seed as f32).collect(),
            mask: (0..s.nodes).map(|k| k < 3).collect(),
        };
        codec.encode(&host).unwrap()
    }

    #[test]
    fn a_transition_arrives_as_the_actor_sent_it() {
        let codec = codec();
        let msg = ToLearner::Step {
            actor: 7,
            obs: Arc::new(packed(&codec, 3)),
            action: 4,
            reward: -1.25,
            next: Arc::new(packed(&codec, 5)),
            done: true,
            steps: 3,
            env_steps: 15,
            demo: false,
        };
        let update = Update { steps: vec![WireStep::of(&codec, &msg).unwrap()], last: true, ..Update::default() };
        let back: Update = decode(&encode(&update)).unwrap();
        assert_eq!(back, update);
        let ToLearner::Step { actor, obs, action, reward, next, done, steps, env_steps, demo } =
            back.steps[0].clone().into_message(&codec).unwrap()
        else {
            panic!("not a step")
        };
        assert_eq!((actor, action, reward, done, steps, env_steps, demo), (7, 4, -1.25, true, 3, 15, false));
        assert_eq!(*obs, packed(&codec, 3));
        assert_eq!(*next, packed(&codec, 5));
    }

    #[test]
    fn an_episode_keeps_its_outcome_and_an_unknown_one_is_an_error() {
        let e = EpisodeRecord {
            actor: 2,
            scenario: "t-left".into(),
            density: Density::Dense,
            seed: 20_000_003,
            outcome: OutcomeKind::Jam,
            steps: 812,
            reward: 3.5,
            time_s: 81.2,
            demo: true,
        };
        assert_eq!(WireEpisode::of(&e).into_record().unwrap(), e);
        let mut bad = WireEpisode::of(&e);
        bad.outcome = "crash".into();
        assert!(bad.into_record().unwrap_err().to_string().contains("crash"));
    }

    #[test]
    fn a_truncated_message_is_an_error_not_a_panic() {
        let reply =
            Reply { grad_steps: 9, weights: Some((2, serde_bytes::ByteBuf::from(vec![1u8; 40]))), ..Reply::default() };
        let bytes = encode(&reply);
        assert_eq!(decode::<Reply>(&bytes).unwrap(), reply);
        let err = decode::<Reply>(&bytes[..bytes.len() - 5]).unwrap_err();
        assert!(err.to_string().contains("same dqgat binary"), "{err}");
    }

    #[test]
    fn weights_survive_the_wire_bit_for_bit() {
        let w = vec![
            ("q.gat1.w".to_string(), tch::Tensor::from_slice(&[0.5f32, -1.0, 3.25]).view([3, 1])),
            ("q.bn.count".to_string(), tch::Tensor::from_slice(&[7i64])),
        ];
        let back = decode_weights(&encode_weights(&w).unwrap()).unwrap();
        assert_eq!(back.len(), 2);
        for ((n1, t1), (n2, t2)) in w.iter().zip(&back) {
            assert_eq!(n1, n2);
            assert_eq!(t1.kind(), t2.kind());
            assert!(t1.equal(t2), "{n1}");
        }
    }
}
