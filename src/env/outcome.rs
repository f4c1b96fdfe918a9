//! How an episode ended: [`Outcome`] with its details, and [`OutcomeKind`], its name: the one
//! vocabulary that training logs, demonstrations, the benchmark's files and the wire share, so that
//! no caller compares outcome strings.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Why an episode ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "outcome")]
pub enum Outcome {
    /// The ego reached its goal without a collision.
    Success,
    /// The ego collided (as collider or victim), junction interiors included.
    Collision {
        /// ID of the other vehicle.
        other: String,
        /// SUMO's collision type: `collision`, `frontal`, `junction`, `sharedLane`, ...
        kind: String,
        /// Lane it happened on (an internal `:junction_n_m` lane inside a junction).
        lane: String,
    },
    /// The time limit passed. `jammed`: the ego stood behind a standing vehicle at the end (a
    /// traffic jam, which the paper recounts with a fresh seed); otherwise the policy froze.
    Timeout {
        /// The ego stood behind a standing vehicle when time ran out.
        jammed: bool,
    },
    /// The ego left the simulation without reaching its goal or colliding (teleported or removed):
    /// must not happen; counted separately, with SUMO's reason.
    Error {
        /// How the ego left, e.g. "the ego was teleported".
        reason: String,
    },
}

impl Outcome {
    /// This outcome's name: a timeout behind a standing vehicle is a [`OutcomeKind::Jam`].
    pub fn kind(&self) -> OutcomeKind {
        match self {
            Outcome::Success => OutcomeKind::Success,
            Outcome::Collision { .. } => OutcomeKind::Collision,
            Outcome::Timeout { jammed: false } => OutcomeKind::Timeout,
            Outcome::Timeout { jammed: true } => OutcomeKind::Jam,
            Outcome::Error { .. } => OutcomeKind::Error,
        }
    }
}

/// An episode's outcome by name, as logs, CSV files, results.json and the MPI wire write it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutcomeKind {
    /// The ego reached its goal.
    Success,
    /// The ego collided.
    Collision,
    /// The time limit passed with nothing standing ahead of the ego: the policy froze.
    Timeout,
    /// The time limit passed with the ego queued behind a standing vehicle (the benchmark
    /// recounts it; one left after the recounts is counted as a timeout, [`OutcomeKind::counted`]).
    Jam,
    /// The ego left the simulation otherwise (teleported or removed).
    Error,
    /// Training only: the actor ended the episode after the ego stood inside the junction for
    /// `mdp.gridlock_after_s`.
    Gridlock,
    /// No episode ran: the ego could not be inserted (no seed let it in, or no room).
    Unstarted,
}

impl OutcomeKind {
    /// Every kind, in the order tables list them.
    pub const ALL: [OutcomeKind; 7] = [
        OutcomeKind::Success,
        OutcomeKind::Collision,
        OutcomeKind::Timeout,
        OutcomeKind::Jam,
        OutcomeKind::Error,
        OutcomeKind::Gridlock,
        OutcomeKind::Unstarted,
    ];

    /// The name files and logs use.
    pub fn as_str(self) -> &'static str {
        match self {
            OutcomeKind::Success => "success",
            OutcomeKind::Collision => "collision",
            OutcomeKind::Timeout => "timeout",
            OutcomeKind::Jam => "jam",
            OutcomeKind::Error => "error",
            OutcomeKind::Gridlock => "gridlock",
            OutcomeKind::Unstarted => "unstarted",
        }
    }

    /// The kind named `name` (as [`OutcomeKind::as_str`] writes it).
    pub fn parse(name: &str) -> Option<OutcomeKind> {
        Self::ALL.into_iter().find(|k| k.as_str() == name)
    }

    /// How the benchmark's table counts it: the paper's table has no jam column, so a jam that
    /// outlived its recounts is a timeout (its trial's detail says it was jammed).
    pub fn counted(self) -> OutcomeKind {
        match self {
            OutcomeKind::Jam => OutcomeKind::Timeout,
            k => k,
        }
    }
}

impl fmt::Display for OutcomeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_round_trips_through_its_name_and_serde() {
        for k in OutcomeKind::ALL {
            assert_eq!(OutcomeKind::parse(k.as_str()), Some(k));
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{k}\""));
        }
        assert_eq!(OutcomeKind::parse("crash"), None);
    }

    #[test]
    fn a_jam_is_its_own_kind_and_counted_as_a_timeout() {
        let jam = Outcome::Timeout { jammed: true };
        assert_eq!(jam.kind(), OutcomeKind::Jam);
        assert_eq!(jam.kind().counted(), OutcomeKind::Timeout);
        assert_eq!(Outcome::Timeout { jammed: false }.kind(), OutcomeKind::Timeout);
        let crash = Outcome::Collision { other: "v".into(), kind: "collision".into(), lane: "l".into() };
        assert_eq!(crash.kind().counted(), OutcomeKind::Collision);
    }
}
