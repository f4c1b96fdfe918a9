//! Env worker processes: an [`Env`](crate::env::Env) hosted in its own `dqgat env-worker`
//! process, driven from the parent through [`WorkerEnv`], which has `Env`'s API. libsumo holds one
//! simulation per process, so every env on libsumo that runs beside others lives in a worker.
//!
//! - [`protocol`]: length-prefixed, lz4-compressed bincode frames over the worker's stdin/stdout;
//!   [`wire`]: errors, outcomes and times in a form that crosses the boundary unchanged;
//!   [`packing`]: observations with their BEV as bits.
//! - [`process`]: finding the `dqgat` binary, spawning the worker (its own process group, killed
//!   with its parent), its stderr tail, its exit.
//! - [`client`]: [`WorkerEnv`], the parent side; [`host`]: [`serve`], the worker side.
//!
//! A worker that dies, hangs past its deadline or garbles the protocol is a fatal
//! [`WorkerError`], which callers treat like a SUMO crash ([`EnvError::is_fatal`](crate::env::EnvError::is_fatal)):
//! the next reset starts a fresh worker.

pub mod client;
pub mod host;
pub mod packing;
pub mod process;
pub mod protocol;
pub mod wire;

pub use client::WorkerEnv;
pub use host::serve;

use std::path::PathBuf;
use std::time::Duration;

/// The hidden subcommand a worker runs as.
pub const SUBCOMMAND: &str = "env-worker";

/// Overrides which `dqgat` binary runs workers.
pub const EXE_VAR: &str = "DQGAT_WORKER_EXE";

/// How a [`WorkerEnv`] runs its worker.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkerOptions {
    /// The `dqgat` binary to run (default: `$DQGAT_WORKER_EXE`, else this executable when it is
    /// `dqgat`, else a `dqgat` beside it or one folder up).
    pub exe: Option<PathBuf>,
    /// Deadline of every request but a reset (TraCI's command deadline).
    pub timeout: Duration,
    /// Deadline of a reset: starting the worker and SUMO, the warm-up and the ego's insertion.
    pub reset_timeout: Duration,
}

impl Default for WorkerOptions {
    fn default() -> Self {
        Self { exe: None, timeout: Duration::from_secs(60), reset_timeout: Duration::from_secs(300) }
    }
}

/// Why a worker could not serve a request.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// No worker binary, or it would not start or greet.
    #[error("cannot start an env worker: {0}")]
    Start(String),
    /// The worker exited (a crash, `kill -9`) before it answered.
    #[error("env worker {pid} died during {request} ({status}); its stderr: {stderr}")]
    Died {
        /// The worker's process ID.
        pid: u32,
        /// The request it was serving (`reset`, `step`, ...).
        request: &'static str,
        /// Its exit status (or the signal that ended it).
        status: String,
        /// The last lines it wrote to stderr.
        stderr: String,
    },
    /// No answer within the deadline: killed.
    #[error("env worker {pid} did not answer {request} within {timeout:?} (hung or overloaded); killed it")]
    Timeout {
        /// The worker's process ID.
        pid: u32,
        /// The request it did not answer.
        request: &'static str,
        /// The deadline it missed.
        timeout: Duration,
    },
    /// The worker's bytes were not a valid reply: killed.
    #[error("env worker {pid} broke the protocol during {request}: {reason}; killed it")]
    Protocol {
        /// The worker's process ID.
        pid: u32,
        /// The request it was answering.
        request: &'static str,
        /// What was wrong with the bytes.
        reason: String,
    },
    /// A failure inside the worker that has no variant of its own here, with its tier.
    #[error("{message}")]
    Remote {
        /// The worker's error message.
        message: String,
        /// Whether the worker's env is gone (SUMO died inside it, say).
        fatal: bool,
    },
}

impl WorkerError {
    /// True when the worker is gone (or unusable) and a new one must be started.
    pub fn is_fatal(&self) -> bool {
        match self {
            WorkerError::Remote { fatal, .. } => *fatal,
            _ => true,
        }
    }
}
