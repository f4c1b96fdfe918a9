//! The client's errors, in two tiers ([`TraciError::is_fatal`]):
//!
//! - **the connection is usable**: [`TraciError::Command`] (SUMO executed the command and refused
//!   it), [`TraciError::Type`] (SUMO answered in another type than the command promises; the
//!   message itself was well formed) and [`TraciError::Misuse`] (the caller asked for what TraCI
//!   cannot do, so nothing was sent: a programming error, not SUMO's doing);
//! - **fatal**, this connection is finished or never existed: [`TraciError::Fatal`] (SUMO gone,
//!   hung past the deadline, protocol broken) and [`TraciError::Start`] (SUMO could not be found,
//!   started or connected to).
//!
//! Callers that restart SUMO on a fatal error and carry on after a refusal need only `is_fatal`.

use super::codec::DecodeError;
use super::value::TypeMismatch;
use std::time::Duration;

/// A failed TraCI command, in two tiers: [`TraciError::is_fatal`] tells a finished connection
/// from one that is still usable (see the module docs).
#[derive(Debug, thiserror::Error)]
pub enum TraciError {
    /// SUMO executed the command and refused it (unknown vehicle, bad value, ...). Still connected.
    #[error("{command}: {message}")]
    Command {
        /// The command, e.g. `vehicle.set_speed("ego")`.
        command: String,
        /// SUMO's error message.
        message: String,
        /// SUMO answered `RTYPE_NOTIMPLEMENTED`: this SUMO does not know the command or variable.
        not_implemented: bool,
    },
    /// SUMO's answer had another type than the command promises. Still connected.
    #[error("{command}: unexpected reply: {mismatch}")]
    Type {
        /// The command whose reply it was.
        command: String,
        /// The type expected and the type that came.
        mismatch: TypeMismatch,
    },
    /// A request TraCI cannot express (two simulation steps in one pipeline): a bug in the
    /// caller, refused before anything was sent. Still connected; retrying it cannot help.
    #[error("{command}: {message} (a programming error: nothing was sent)")]
    Misuse {
        /// The command (or the pipeline's commands) refused.
        command: String,
        /// What TraCI cannot do.
        message: String,
    },
    /// The connection is unusable from here on.
    #[error("{command}: {reason}")]
    Fatal {
        /// The command (or the pipeline's commands) being exchanged when the connection broke.
        command: String,
        /// Why the connection broke.
        reason: Fatal,
    },
    /// SUMO could not be found, started or connected to.
    #[error("{0}")]
    Start(String),
}

/// Why a connection broke.
#[derive(Debug, thiserror::Error)]
pub enum Fatal {
    /// SUMO sent no complete answer within the connection's deadline.
    #[error("no answer from SUMO within {0:?} (hung or overloaded)")]
    Timeout(Duration),
    /// SUMO closed the socket (with its exit status and stderr's end when this process owns it).
    #[error("SUMO closed the connection{}", exit_note(.0))]
    Closed(Option<String>),
    /// Reading or writing the socket failed (with SUMO's exit report when known).
    #[error("socket error: {}{}", .0, exit_note(.1))]
    Io(std::io::Error, Option<String>),
    /// SUMO's reply could not be decoded; the byte stream is out of step from here on.
    #[error("protocol violation: {0}")]
    Protocol(DecodeError),
    /// An earlier exchange already failed on this connection (its reason); nothing was sent.
    #[error("connection already broken by an earlier error: {0}")]
    Broken(String),
    /// SUMO itself gave up (libsumo's `FatalTraCIError` or `ProcessError`).
    #[error("SUMO stopped: {0}")]
    Sumo(String),
}

fn exit_note(exit: &Option<String>) -> String {
    exit.as_ref().map(|e| format!("; {e}")).unwrap_or_default()
}

impl TraciError {
    /// True when the connection cannot be used any more (`Fatal`, `Start`).
    pub fn is_fatal(&self) -> bool {
        matches!(self, TraciError::Fatal { .. } | TraciError::Start(_))
    }

    /// True for the caller's own mistake ([`TraciError::Misuse`]): neither SUMO's refusal nor a
    /// broken connection.
    pub fn is_misuse(&self) -> bool {
        matches!(self, TraciError::Misuse { .. })
    }

    pub(crate) fn fatal(command: impl Into<String>, reason: Fatal) -> Self {
        TraciError::Fatal { command: command.into(), reason }
    }
}

impl Fatal {
    /// Attaches what is known about SUMO's exit (status and the end of its stderr) to a lost connection.
    pub(crate) fn with_exit(self, exit: Option<String>) -> Self {
        match self {
            Fatal::Closed(None) => Fatal::Closed(exit),
            Fatal::Io(e, None) => Fatal::Io(e, exit),
            other => other,
        }
    }
}
