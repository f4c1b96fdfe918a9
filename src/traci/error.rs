//! The client's errors, in two tiers: a refused command leaves the connection usable; a fatal error
//! (SUMO gone, hung past the deadline, protocol broken) means this connection is finished.

use super::codec::DecodeError;
use super::value::TypeMismatch;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum TraciError {
    /// SUMO executed the command and refused it (unknown vehicle, bad value, ...). Still connected.
    #[error("{command}: {message}")]
    Command { command: String, message: String, not_implemented: bool },
    /// SUMO's answer had another type than the command promises. Still connected.
    #[error("{command}: unexpected reply: {mismatch}")]
    Type { command: String, mismatch: TypeMismatch },
    /// The connection is unusable from here on.
    #[error("{command}: {reason}")]
    Fatal { command: String, reason: Fatal },
    /// SUMO could not be found, started or connected to.
    #[error("{0}")]
    Start(String),
}

/// Why a connection broke.
#[derive(Debug, thiserror::Error)]
pub enum Fatal {
    #[error("no answer from SUMO within {0:?} (hung or overloaded)")]
    Timeout(Duration),
    #[error("SUMO closed the connection{}", exit_note(.0))]
    Closed(Option<String>),
    #[error("socket error: {}{}", .0, exit_note(.1))]
    Io(std::io::Error, Option<String>),
    #[error("protocol violation: {0}")]
    Protocol(DecodeError),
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
    /// True when the connection cannot be used any more.
    pub fn is_fatal(&self) -> bool {
        matches!(self, TraciError::Fatal { .. } | TraciError::Start(_))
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
