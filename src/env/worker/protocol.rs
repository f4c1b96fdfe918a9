//! The parent–worker protocol over the worker's stdin and stdout: one request, one reply, in
//! order. Each message is a frame: a `u32` little-endian length, then that many bytes of an
//! lz4 block (its uncompressed size prepended, `u32` LE) holding the bincode-serialized message.
//! Observations are mostly a raster of a few 0/1 planes: they travel as bits ([`super::packing`]),
//! which lz4 shrinks further.
//!
//! Every length is checked against [`MAX_MESSAGE`] before anything is allocated, so a garbled or
//! hostile frame is an error, never a panic or a huge allocation.

use super::packing::WireObservation;
use super::wire::{WireError, WireOutcome, WireTimes};
use crate::env::{Driver, EnvConfig};
use crate::scenario::{Density, Scenario};
use bincode::Options;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::Read;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

/// Bumped whenever a message changes: a worker binary from another build is refused by name.
pub const PROTOCOL: u32 = 1;

/// The largest message, compressed or not, bytes (a BEV frame is well under 1 MiB).
pub const MAX_MESSAGE: usize = 64 << 20;

/// Parent → worker.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Request {
    /// The first request: the env to host.
    Init {
        /// The hosted env's configuration.
        config: Box<EnvConfig>,
    },
    /// `Env::set_driver` then `Env::reset`: the driver travels with each reset because it takes
    /// effect there.
    Reset {
        /// The episode's scenario, whole (net and traffic included).
        scenario: Box<Scenario>,
        /// Background traffic, or none.
        density: Option<Density>,
        /// The episode seed.
        seed: u64,
        /// Who drives the ego in this episode.
        driver: Driver,
    },
    /// One 0.1 s step (`Env::step`).
    Step {
        /// Index into the target speeds.
        action: u64,
    },
    /// A whole decision in one round trip.
    StepDecision {
        /// Index into the target speeds.
        action: u64,
        /// SUMO steps to hold it for, at most.
        steps: u32,
    },
    /// End SUMO and exit.
    Close,
}

/// Worker → parent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Reply {
    /// Unasked, first: who answers.
    Hello {
        /// The worker's [`PROTOCOL`].
        protocol: u32,
        /// The worker's dqgat version.
        version: String,
        /// The worker's process ID.
        pid: u32,
    },
    /// `Init` or `Close` went through.
    Done,
    /// The reset's first observation.
    Reset {
        /// The ego standing at its start.
        observation: Box<WireObservation>,
        /// The env's status after the reset.
        status: Status,
    },
    /// A step's or a decision's result.
    Step {
        /// Observation, reward and outcome (a decision's summed reward).
        step: Box<WireStep>,
        /// SUMO steps taken (1 for `Step`; fewer than asked when the episode ended).
        taken: u32,
        /// The env's status after the step.
        status: Status,
    },
    /// The request failed in the env; the worker goes on.
    Failed {
        /// The env's error.
        error: WireError,
        /// The env's status after the failure.
        status: Status,
    },
}

/// `StepResult` on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireStep {
    /// The observation after the step.
    pub observation: WireObservation,
    /// The step's (or decision's) reward.
    pub reward: f64,
    /// `Some` on the episode's last step.
    pub outcome: Option<WireOutcome>,
    /// The ego ended the step inside a junction.
    pub in_junction: bool,
}

/// What the parent mirrors after every reply, so that `elapsed`, `times` and `sumo_pid` need no
/// round trip.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Episode time so far, s.
    pub elapsed: f64,
    /// The hosted env's SUMO process ID (the worker's own under libsumo).
    pub sumo_pid: Option<u32>,
    /// The hosted env's times since the worker started.
    pub times: WireTimes,
    /// `Env::background_collisions` of the current episode.
    pub background_collisions: u32,
}

/// Why a frame could not be read or a message decoded.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The stream ended cleanly between frames.
    #[error("the stream ended")]
    Eof,
    /// The stream ended inside a frame.
    #[error("the stream ended inside a frame ({got} of {want} bytes)")]
    Truncated {
        /// Bytes read.
        got: usize,
        /// Bytes the frame (or its header) needed.
        want: usize,
    },
    /// A length over [`MAX_MESSAGE`] (the length given).
    #[error("a frame claims {0} bytes, over the {MAX_MESSAGE}-byte limit")]
    TooLarge(usize),
    /// The lz4 block is corrupt or its size is not the one announced.
    #[error("cannot decompress a frame: {0}")]
    Decompress(String),
    /// The bytes are not a bincode message of the expected type.
    #[error("cannot decode a message: {0}")]
    Decode(String),
    /// A message could not be serialized.
    #[error("cannot encode a message: {0}")]
    Encode(String),
    /// Reading or writing the pipe failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

fn options() -> impl Options {
    bincode::DefaultOptions::new().with_limit(MAX_MESSAGE as u64).reject_trailing_bytes()
}

/// A message as one frame, length prefix included.
pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, FrameError> {
    let raw = options().serialize(message).map_err(|e| FrameError::Encode(e.to_string()))?;
    if raw.len() > MAX_MESSAGE {
        return Err(FrameError::TooLarge(raw.len()));
    }
    let packed = lz4_flex::compress_prepend_size(&raw);
    let mut frame = Vec::with_capacity(4 + packed.len());
    frame.extend_from_slice(&(packed.len() as u32).to_le_bytes());
    frame.extend_from_slice(&packed);
    Ok(frame)
}

/// A message from a frame's payload (the bytes after the length prefix).
pub fn decode<T: DeserializeOwned>(payload: &[u8]) -> Result<T, FrameError> {
    let (size, block) =
        lz4_flex::block::uncompressed_size(payload).map_err(|e| FrameError::Decompress(e.to_string()))?;
    if size > MAX_MESSAGE {
        return Err(FrameError::TooLarge(size));
    }
    let raw = lz4_flex::block::decompress(block, size).map_err(|e| FrameError::Decompress(e.to_string()))?;
    if raw.len() != size {
        return Err(FrameError::Decompress(format!("{} bytes instead of the {size} announced", raw.len())));
    }
    options().deserialize(&raw).map_err(|e| FrameError::Decode(e.to_string()))
}

fn frame_length(header: [u8; 4]) -> Result<usize, FrameError> {
    let n = u32::from_le_bytes(header) as usize;
    if n > MAX_MESSAGE {
        return Err(FrameError::TooLarge(n));
    }
    Ok(n)
}

/// Fills `buf`; `Ok(n < buf.len())` only at the end of the stream.
fn fill_sync(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

async fn fill_async(r: &mut (impl AsyncRead + Unpin), buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]).await? {
            0 => break,
            n => got += n,
        }
    }
    Ok(got)
}

fn check_fill(got: usize, want: usize, at_start: bool) -> Result<(), FrameError> {
    match got {
        0 if at_start => Err(FrameError::Eof),
        g if g < want => Err(FrameError::Truncated { got: g, want }),
        _ => Ok(()),
    }
}

/// Reads one frame's payload (blocking): [`FrameError::Eof`] at a clean end of the stream.
pub fn read_frame_sync(r: &mut impl Read) -> Result<Vec<u8>, FrameError> {
    let mut header = [0u8; 4];
    check_fill(fill_sync(r, &mut header)?, 4, true)?;
    let mut payload = vec![0u8; frame_length(header)?];
    check_fill(fill_sync(r, &mut payload)?, payload.len(), false)?;
    Ok(payload)
}

/// Reads one frame's payload: [`FrameError::Eof`] at a clean end of the stream.
pub async fn read_frame(r: &mut (impl AsyncRead + Unpin)) -> Result<Vec<u8>, FrameError> {
    let mut header = [0u8; 4];
    check_fill(fill_async(r, &mut header).await?, 4, true)?;
    let mut payload = vec![0u8; frame_length(header)?];
    check_fill(fill_async(r, &mut payload).await?, payload.len(), false)?;
    Ok(payload)
}

/// Writes one message as a frame and flushes it.
pub async fn write_message<T: Serialize>(w: &mut (impl AsyncWrite + Unpin), message: &T) -> Result<(), FrameError> {
    w.write_all(&encode(message)?).await?;
    w.flush().await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Outcome;
    use crate::obs::{Bev, Observation, Scene, VehicleGraph, VehicleState};
    use proptest::prelude::*;

    fn observation(seed: u8) -> Observation {
        let ego = VehicleState {
            id: "ego".into(),
            front: [1.5, -2.25],
            angle_deg: 91.0,
            speed: 4.2,
            accel: -0.5,
            length: 4.5,
            width: 1.8,
        };
        let other = VehicleState { id: "car.7".into(), front: [10.0, 3.0], ..ego.clone() };
        let mut data = vec![0u8; 3 * 200 * 280];
        data.iter_mut().enumerate().filter(|(i, _)| i % 97 == seed as usize).for_each(|(_, v)| *v = 1);
        Observation {
            scene: Scene { time: 61.3, ego, others: vec![other] },
            bev: Bev { channels: 3, height: 200, width: 280, data },
            graph: VehicleGraph {
                ids: vec!["ego".into(), "car.7".into()],
                raw: vec![vec![0.1; 23], vec![-3.0; 23]],
                features: crate::obs::GraphFeatures::Map,
                max_nodes: 32,
            },
        }
    }

    #[test]
    fn every_message_round_trips_exactly() {
        let outcomes = [
            None,
            Some(Outcome::Success),
            Some(Outcome::Collision { other: "car.1".into(), kind: "frontal".into(), lane: ":J_1_0".into() }),
            Some(Outcome::Timeout { jammed: true }),
            Some(Outcome::Error { reason: "the ego was teleported".into() }),
        ];
        for (i, outcome) in outcomes.into_iter().enumerate() {
            let step = WireStep {
                observation: observation(i as u8).into(),
                reward: 0.1 + 1e-17,
                outcome: outcome.map(Into::into),
                in_junction: i % 2 == 1,
            };
            let reply = Reply::Step { step: Box::new(step.clone()), taken: 3, status: Status::default() };
            let frame = encode(&reply).unwrap();
            let Reply::Step { step: back, taken: 3, .. } = decode::<Reply>(&frame[4..]).unwrap() else {
                panic!("another reply")
            };
            assert_eq!(*back, step);
            assert_eq!(back.observation.into_observation().unwrap(), observation(i as u8));
        }
        let config = EnvConfig { actions_kmh: vec![0.0, 12.5], insert_timeout_s: 0.0, ..EnvConfig::default() };
        let frame = encode(&Request::Init { config: Box::new(config.clone()) }).unwrap();
        let Request::Init { config: back } = decode::<Request>(&frame[4..]).unwrap() else { panic!("another request") };
        assert_eq!(*back, config);
    }

    #[test]
    fn a_catalog_scenario_crosses_whole() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets");
        let catalog = crate::scenario::Catalog::load(&dir).unwrap();
        for s in &catalog.scenarios {
            let mut s = s.clone();
            s.time_limit_s = 20.0; // as a training run shortens it
            let request =
                Request::Reset { scenario: Box::new(s), density: Some(Density::Dense), seed: 3, driver: Driver::Sumo };
            let frame = encode(&request).unwrap();
            let back: Request = decode(&frame[4..]).unwrap();
            // Byte for byte: every serialized field (the net parser's scratch state is not one).
            assert_eq!(encode(&back).unwrap(), frame);
            let Request::Reset { scenario, .. } = back else { panic!("another request") };
            assert_eq!(scenario.time_limit_s, 20.0);
        }
    }

    #[test]
    fn a_bev_frame_compresses_well() {
        let frame =
            encode(&Reply::Reset { observation: Box::new(observation(0).into()), status: Status::default() }).unwrap();
        assert!(frame.len() < 3 * 200 * 280 / 50, "{} bytes", frame.len());
    }

    #[test]
    fn frames_are_read_whole_and_in_order() {
        let mut stream = encode(&Request::Step { action: 2 }).unwrap();
        stream.extend(encode(&Request::Close).unwrap());
        let mut r = stream.as_slice();
        assert!(matches!(decode::<Request>(&read_frame_sync(&mut r).unwrap()).unwrap(), Request::Step { action: 2 }));
        assert!(matches!(decode::<Request>(&read_frame_sync(&mut r).unwrap()).unwrap(), Request::Close));
        assert!(matches!(read_frame_sync(&mut r), Err(FrameError::Eof)));
    }

    #[tokio::test(flavor = "current_thread")]
    async fn a_truncated_frame_is_an_error_naming_what_is_missing() {
        let frame = encode(&Request::StepDecision { action: 1, steps: 5 }).unwrap();
        for cut in 1..frame.len() {
            let err = read_frame(&mut &frame[..cut]).await.unwrap_err();
            assert!(matches!(err, FrameError::Truncated { got, .. } if got < 4 || got == cut - 4), "cut {cut}: {err}");
        }
        assert!(matches!(read_frame(&mut &frame[..0]).await, Err(FrameError::Eof)));
    }

    #[test]
    fn an_oversized_length_is_refused_before_allocating() {
        let mut r: &[u8] = &[0xff, 0xff, 0xff, 0xff, 1, 2, 3];
        assert!(matches!(read_frame_sync(&mut r), Err(FrameError::TooLarge(_))));
        // A payload announcing a 4 GiB message.
        let payload = [0xff, 0xff, 0xff, 0xff, 0, 0];
        assert!(matches!(decode::<Request>(&payload), Err(FrameError::TooLarge(_))));
    }

    /// A payload decodes to a message that survives another round trip, or to an error with a
    /// message: never a panic.
    fn decodes_or_fails_cleanly(payload: &[u8]) -> Result<(), TestCaseError> {
        match decode::<Reply>(payload) {
            Ok(reply) => prop_assert_eq!(decode::<Reply>(&encode(&reply).unwrap()[4..]).unwrap(), reply),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        if let Ok(request) = decode::<Request>(payload) {
            let again: Request = decode(&encode(&request).unwrap()[4..]).unwrap();
            prop_assert_eq!(format!("{again:?}"), format!("{request:?}"));
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn garbage_payloads_are_errors_not_panics(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            decodes_or_fails_cleanly(&bytes)?;
        }

        #[test]
        fn corrupted_frames_are_errors_not_panics(flip in 0usize..4096, value in any::<u8>()) {
            let frame = encode(&Reply::Reset { observation: Box::new(observation(1).into()), status: Status::default() }).unwrap();
            let mut payload = frame[4..].to_vec();
            let i = flip % payload.len();
            payload[i] ^= value | 1;
            decodes_or_fails_cleanly(&payload)?;
        }
    }
}
