//! Wire forms of what an env returns but cannot cross a process boundary as is: errors (they hold
//! `std::io::Error`s and `&'static str`s), outcomes (internally tagged for JSON, which bincode
//! cannot read back) and times (defined without serde). Each converts both ways so that a caller
//! of a worker sees what a caller of an in-process env sees: the same variant, the same message,
//! the same fatal tier.

use crate::env::{EnvError, EnvTimes, Outcome};
use crate::scenario::ScenarioError;
use crate::traci::codec::DecodeError;
use crate::traci::{Fatal, TraciError};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;

/// [`Outcome`] on the wire (bincode cannot read back its internally tagged serde form).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WireOutcome {
    /// [`Outcome::Success`].
    Success,
    /// [`Outcome::Collision`].
    Collision {
        /// ID of the other vehicle.
        other: String,
        /// SUMO's collision type.
        kind: String,
        /// Lane it happened on.
        lane: String,
    },
    /// [`Outcome::Timeout`].
    Timeout {
        /// The ego stood behind a standing vehicle when time ran out.
        jammed: bool,
    },
    /// [`Outcome::Error`].
    Error {
        /// How the ego left the simulation.
        reason: String,
    },
}

impl From<Outcome> for WireOutcome {
    fn from(o: Outcome) -> Self {
        match o {
            Outcome::Success => WireOutcome::Success,
            Outcome::Collision { other, kind, lane } => WireOutcome::Collision { other, kind, lane },
            Outcome::Timeout { jammed } => WireOutcome::Timeout { jammed },
            Outcome::Error { reason } => WireOutcome::Error { reason },
        }
    }
}

impl From<WireOutcome> for Outcome {
    fn from(o: WireOutcome) -> Self {
        match o {
            WireOutcome::Success => Outcome::Success,
            WireOutcome::Collision { other, kind, lane } => Outcome::Collision { other, kind, lane },
            WireOutcome::Timeout { jammed } => Outcome::Timeout { jammed },
            WireOutcome::Error { reason } => Outcome::Error { reason },
        }
    }
}

/// [`EnvTimes`] on the wire.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WireTimes {
    /// In resets, s ([`EnvTimes::reset_s`]).
    pub reset_s: f64,
    /// In steps waiting for SUMO, s ([`EnvTimes::sumo_s`]).
    pub sumo_s: f64,
    /// In steps building observations and outcomes, s ([`EnvTimes::observe_s`]).
    pub observe_s: f64,
    /// SUMO steps taken.
    pub steps: u64,
}

impl From<EnvTimes> for WireTimes {
    fn from(t: EnvTimes) -> Self {
        WireTimes { reset_s: t.reset_s, sumo_s: t.sumo_s, observe_s: t.observe_s, steps: t.steps }
    }
}

impl From<WireTimes> for EnvTimes {
    fn from(t: WireTimes) -> Self {
        EnvTimes { reset_s: t.reset_s, sumo_s: t.sumo_s, observe_s: t.observe_s, steps: t.steps }
    }
}

/// [`EnvError`] on the wire: the same variants, with messages in place of what cannot be serialized.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WireError {
    /// [`EnvError::Traci`].
    Traci(WireTraci),
    /// [`EnvError::Scenario`].
    Scenario(WireScenario),
    /// [`EnvError::EgoNotInserted`].
    EgoNotInserted {
        /// The scenario's name.
        scenario: String,
        /// The episode seed.
        seed: u64,
        /// How long SUMO tried, s.
        seconds: f64,
    },
    /// [`EnvError::BadAction`].
    BadAction {
        /// The index asked for.
        action: u64,
        /// Number of actions.
        n: u64,
    },
    /// [`EnvError::NotRunning`].
    NotRunning,
    /// [`EnvError::Policy`].
    Policy(crate::env::ActError),
    /// Anything else, by message and tier (a worker's own failure, a future variant).
    Other {
        /// The error's message.
        message: String,
        /// Whether it is fatal ([`EnvError::is_fatal`]).
        fatal: bool,
    },
}

/// [`TraciError`] on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WireTraci {
    /// [`TraciError::Command`].
    Command {
        /// The command SUMO refused.
        command: String,
        /// SUMO's error message.
        message: String,
        /// SUMO does not know the command or variable.
        not_implemented: bool,
    },
    /// A reply of the wrong type: its message (the expected type is a `&'static str`).
    Type {
        /// The command whose reply it was.
        command: String,
        /// The type mismatch's message.
        message: String,
    },
    /// [`TraciError::Misuse`].
    Misuse {
        /// The command refused.
        command: String,
        /// What TraCI cannot do.
        message: String,
    },
    /// [`TraciError::Fatal`].
    Fatal {
        /// The command being exchanged when the connection broke.
        command: String,
        /// Why it broke.
        reason: WireFatal,
    },
    /// [`TraciError::Start`].
    Start(String),
}

/// [`Fatal`] on the wire: an I/O error and a decode error travel as their messages.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WireFatal {
    /// [`Fatal::Timeout`].
    Timeout(Duration),
    /// [`Fatal::Closed`].
    Closed(Option<String>),
    /// [`Fatal::Io`].
    Io {
        /// The I/O error's message.
        message: String,
        /// SUMO's exit report, when known.
        exit: Option<String>,
    },
    /// [`Fatal::Protocol`], by the decode error's message.
    Protocol(String),
    /// [`Fatal::Broken`].
    Broken(String),
    /// [`Fatal::Sumo`].
    Sumo(String),
}

/// [`ScenarioError`] on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WireScenario {
    /// [`ScenarioError::Io`], by the I/O error's message.
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error's message.
        message: String,
    },
    /// [`ScenarioError::Toml`].
    Toml {
        /// The file.
        path: PathBuf,
        /// What is wrong, where.
        message: String,
    },
    /// [`ScenarioError::Xml`].
    Xml {
        /// The file.
        path: PathBuf,
        /// What is wrong, where.
        message: String,
    },
    /// [`ScenarioError::Invalid`].
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// [`ScenarioError::Unknown`].
    Unknown {
        /// The name asked for.
        name: String,
        /// The catalog's names.
        known: String,
        /// The catalog directory.
        dir: PathBuf,
    },
    /// [`ScenarioError::Netconvert`].
    Netconvert {
        /// The recipe.
        path: PathBuf,
        /// netconvert's error.
        message: String,
    },
    /// [`ScenarioError::Stale`].
    Stale(String),
    /// [`ScenarioError::Traci`].
    Traci(WireTraci),
    /// [`ScenarioError::NoCatalog`].
    NoCatalog {
        /// The places looked in.
        tried: Vec<PathBuf>,
        /// Why the embedded copy could not be used.
        embedded: String,
    },
    /// [`ScenarioError::BadCatalogEnv`].
    BadCatalogEnv(PathBuf),
}

impl From<&EnvError> for WireError {
    fn from(e: &EnvError) -> Self {
        match e {
            EnvError::Traci(t) => WireError::Traci(t.into()),
            EnvError::Scenario(s) => WireError::Scenario(s.into()),
            EnvError::EgoNotInserted { scenario, seed, seconds } => {
                WireError::EgoNotInserted { scenario: scenario.clone(), seed: *seed, seconds: *seconds }
            }
            EnvError::BadAction { action, n } => WireError::BadAction { action: *action as u64, n: *n as u64 },
            EnvError::NotRunning => WireError::NotRunning,
            EnvError::Policy(m) => WireError::Policy(m.clone()),
            EnvError::Worker(w) => WireError::Other { message: w.to_string(), fatal: w.is_fatal() },
        }
    }
}

impl From<WireError> for EnvError {
    fn from(e: WireError) -> Self {
        match e {
            WireError::Traci(t) => EnvError::Traci(t.into()),
            WireError::Scenario(s) => EnvError::Scenario(s.into()),
            WireError::EgoNotInserted { scenario, seed, seconds } => {
                EnvError::EgoNotInserted { scenario, seed, seconds }
            }
            WireError::BadAction { action, n } => EnvError::BadAction { action: action as usize, n: n as usize },
            WireError::NotRunning => EnvError::NotRunning,
            WireError::Policy(m) => EnvError::Policy(m),
            WireError::Other { message, fatal } => EnvError::Worker(super::WorkerError::Remote { message, fatal }),
        }
    }
}

impl From<&TraciError> for WireTraci {
    fn from(e: &TraciError) -> Self {
        match e {
            TraciError::Command { command, message, not_implemented } => WireTraci::Command {
                command: command.clone(),
                message: message.clone(),
                not_implemented: *not_implemented,
            },
            TraciError::Type { command, mismatch } => {
                WireTraci::Type { command: command.clone(), message: mismatch.to_string() }
            }
            TraciError::Misuse { command, message } => {
                WireTraci::Misuse { command: command.clone(), message: message.clone() }
            }
            TraciError::Fatal { command, reason } => {
                WireTraci::Fatal { command: command.clone(), reason: reason.into() }
            }
            TraciError::Start(m) => WireTraci::Start(m.clone()),
        }
    }
}

impl From<WireTraci> for TraciError {
    fn from(e: WireTraci) -> Self {
        match e {
            WireTraci::Command { command, message, not_implemented } => {
                TraciError::Command { command, message, not_implemented }
            }
            // Same message, same (non-fatal) tier.
            WireTraci::Type { command, message } => {
                TraciError::Command { command, message: format!("unexpected reply: {message}"), not_implemented: false }
            }
            WireTraci::Misuse { command, message } => TraciError::Misuse { command, message },
            WireTraci::Fatal { command, reason } => TraciError::Fatal { command, reason: reason.into() },
            WireTraci::Start(m) => TraciError::Start(m),
        }
    }
}

impl From<&Fatal> for WireFatal {
    fn from(f: &Fatal) -> Self {
        match f {
            Fatal::Timeout(d) => WireFatal::Timeout(*d),
            Fatal::Closed(exit) => WireFatal::Closed(exit.clone()),
            Fatal::Io(e, exit) => WireFatal::Io { message: e.to_string(), exit: exit.clone() },
            Fatal::Protocol(d) => WireFatal::Protocol(d.to_string()),
            Fatal::Broken(m) => WireFatal::Broken(m.clone()),
            Fatal::Sumo(m) => WireFatal::Sumo(m.clone()),
        }
    }
}

impl From<WireFatal> for Fatal {
    fn from(f: WireFatal) -> Self {
        match f {
            WireFatal::Timeout(d) => Fatal::Timeout(d),
            WireFatal::Closed(exit) => Fatal::Closed(exit),
            WireFatal::Io { message, exit } => Fatal::Io(std::io::Error::other(message), exit),
            WireFatal::Protocol(m) => Fatal::Protocol(DecodeError::Unexpected(m)),
            WireFatal::Broken(m) => Fatal::Broken(m),
            WireFatal::Sumo(m) => Fatal::Sumo(m),
        }
    }
}

impl From<&ScenarioError> for WireScenario {
    fn from(e: &ScenarioError) -> Self {
        match e {
            ScenarioError::Io { path, source } => WireScenario::Io { path: path.clone(), message: source.to_string() },
            ScenarioError::Toml { path, message } => {
                WireScenario::Toml { path: path.clone(), message: message.clone() }
            }
            ScenarioError::Xml { path, message } => WireScenario::Xml { path: path.clone(), message: message.clone() },
            ScenarioError::Invalid { path, message } => {
                WireScenario::Invalid { path: path.clone(), message: message.clone() }
            }
            ScenarioError::Unknown { name, known, dir } => {
                WireScenario::Unknown { name: name.clone(), known: known.clone(), dir: dir.clone() }
            }
            ScenarioError::Netconvert { path, message } => {
                WireScenario::Netconvert { path: path.clone(), message: message.clone() }
            }
            ScenarioError::Stale(m) => WireScenario::Stale(m.clone()),
            ScenarioError::Traci(t) => WireScenario::Traci(t.into()),
            ScenarioError::NoCatalog { tried, embedded } => {
                WireScenario::NoCatalog { tried: tried.clone(), embedded: embedded.clone() }
            }
            ScenarioError::BadCatalogEnv(dir) => WireScenario::BadCatalogEnv(dir.clone()),
        }
    }
}

impl From<WireScenario> for ScenarioError {
    fn from(e: WireScenario) -> Self {
        match e {
            WireScenario::Io { path, message } => ScenarioError::Io { path, source: std::io::Error::other(message) },
            WireScenario::Toml { path, message } => ScenarioError::Toml { path, message },
            WireScenario::Xml { path, message } => ScenarioError::Xml { path, message },
            WireScenario::Invalid { path, message } => ScenarioError::Invalid { path, message },
            WireScenario::Unknown { name, known, dir } => ScenarioError::Unknown { name, known, dir },
            WireScenario::Netconvert { path, message } => ScenarioError::Netconvert { path, message },
            WireScenario::Stale(m) => ScenarioError::Stale(m),
            WireScenario::Traci(t) => ScenarioError::Traci(t.into()),
            WireScenario::NoCatalog { tried, embedded } => ScenarioError::NoCatalog { tried, embedded },
            WireScenario::BadCatalogEnv(dir) => ScenarioError::BadCatalogEnv(dir),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::worker::protocol::{decode, encode};
    use crate::traci::value::TypeMismatch;

    /// Through the codec and back: the message and the tier are the caller's.
    fn round_trip(e: EnvError) -> (EnvError, EnvError) {
        let wire = WireError::from(&e);
        let back: WireError = decode(&encode(&wire).unwrap()[4..]).unwrap();
        (e, back.into())
    }

    fn io(kind: std::io::ErrorKind) -> std::io::Error {
        std::io::Error::from(kind)
    }

    #[test]
    fn errors_keep_their_message_and_tier() {
        let command = |c: &str| c.to_string();
        let cases = vec![
            EnvError::Traci(TraciError::Command {
                command: command("vehicle.setSpeed"),
                message: "Vehicle 'x' is not known".into(),
                not_implemented: false,
            }),
            EnvError::Traci(TraciError::Type {
                command: command("simulation.time"),
                mismatch: TypeMismatch { expected: "double", found: "string".into() },
            }),
            EnvError::Traci(TraciError::Misuse {
                command: command("simulation.step; simulation.step"),
                message: "at most one simulation step per pipeline".into(),
            }),
            EnvError::Traci(TraciError::Fatal {
                command: command("simulation.step"),
                reason: Fatal::Timeout(Duration::from_secs(60)),
            }),
            EnvError::Traci(TraciError::Fatal {
                command: command("simulation.step"),
                reason: Fatal::Io(io(std::io::ErrorKind::ConnectionReset), Some("SUMO exit status: 1: boom".into())),
            }),
            EnvError::Traci(TraciError::Fatal {
                command: command("load"),
                reason: Fatal::Protocol(DecodeError::Truncated { offset: 3, needed: 8, available: 2 }),
            }),
            EnvError::Traci(TraciError::Fatal { command: command("x"), reason: Fatal::Closed(None) }),
            EnvError::Traci(TraciError::Fatal { command: command("x"), reason: Fatal::Broken("earlier".into()) }),
            EnvError::Traci(TraciError::Start("`sumo` not found on PATH".into())),
            EnvError::Scenario(ScenarioError::Io { path: "/a/b.xml".into(), source: io(std::io::ErrorKind::NotFound) }),
            EnvError::Scenario(ScenarioError::Invalid { path: "s.toml".into(), message: "bad".into() }),
            EnvError::Scenario(ScenarioError::Traci(TraciError::Fatal {
                command: command("step"),
                reason: Fatal::Closed(None),
            })),
            EnvError::EgoNotInserted { scenario: "t-left".into(), seed: 7, seconds: 0.0 },
            EnvError::BadAction { action: 9, n: 5 },
            EnvError::NotRunning,
            EnvError::Policy(crate::env::ActError::new("dqgat (m)", "the model expects 4 channels")),
        ];
        for e in cases {
            let (before, after) = round_trip(e);
            assert_eq!(after.to_string(), before.to_string());
            assert_eq!(after.is_fatal(), before.is_fatal(), "{before}");
            assert_eq!(std::mem::discriminant(&after), std::mem::discriminant(&before), "{before}");
        }
    }

    #[test]
    fn ego_not_inserted_stays_that_variant_with_its_fields() {
        let (_, after) = round_trip(EnvError::EgoNotInserted { scenario: "int-left".into(), seed: 12, seconds: 60.0 });
        assert!(
            matches!(&after, EnvError::EgoNotInserted { scenario, seed: 12, seconds } if scenario == "int-left" && *seconds == 60.0),
            "{after:?}"
        );
    }

    #[test]
    fn traci_tiers_survive_inside_their_variants() {
        let (_, command) = round_trip(EnvError::Traci(TraciError::Command {
            command: "c".into(),
            message: "m".into(),
            not_implemented: true,
        }));
        assert!(matches!(command, EnvError::Traci(TraciError::Command { not_implemented: true, .. })), "{command:?}");
        let (_, fatal) =
            round_trip(EnvError::Traci(TraciError::Fatal { command: "c".into(), reason: Fatal::Closed(None) }));
        assert!(matches!(fatal, EnvError::Traci(ref t) if t.is_fatal()), "{fatal:?}");
    }
}
