//! The learning core (paper Sec. III, IV-C/D, Fig. 2): the DQ-GAT Q-network and its baselines
//! ([`nets`]), the D3QN learner ([`d3qn`]), prioritized replay ([`replay`]), checkpoints
//! ([`checkpoint`]) and their averages ([`average`]), its optimizer ([`adam`]), where the learner
//! runs ([`device`]), the arithmetic a network runs in ([`precision`]) and a policy that drives with
//! a trained network ([`policy`]). Nothing here needs SUMO: observations arrive as tensors in the
//! observation issue's format (BEV `[B,C,H,W]`, node features `[B,N,10]`, mask `[B,N]`), converted
//! from the environment's by [`nets::NetInput::from_env`].

pub mod adam;
pub mod autocast;
pub mod average;
pub mod batch;
pub mod checkpoint;
pub mod d3qn;
pub mod device;
pub mod explain;
pub mod nets;
pub mod options;
pub mod policy;
pub mod precision;
pub mod replay;

pub use nets::{Mode, NetInput};

/// Why the learning core failed. Every variant names the problem and, where there is one, the fix.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// A configuration the learning core cannot run with; the message names the setting.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// An observation or tensor whose shape, kind or values the network does not take.
    #[error("observation does not fit the network: {0}")]
    Shape(String),
    /// A loss, gradient norm, batch or Q-value that is NaN or infinite; the step is not applied.
    #[error(
        "training stopped at gradient step {step}: the {what} is not finite ({value}); \
         the step was not applied, so the weights and the last checkpoint are the last good ones"
    )]
    NonFinite {
        /// The gradient step it happened at (0 when acting).
        step: u64,
        /// Which quantity: `loss`, `gradient norm`, the batch, a Q-value.
        what: &'static str,
        /// Its value (NaN where a whole batch was checked).
        value: f64,
    },
    /// Sampling asked for a larger batch than the replay holds.
    #[error("the replay memory holds {have} transitions, a batch needs at least {need}")]
    NotEnoughSamples {
        /// Transitions stored.
        have: usize,
        /// Transitions the batch needs: its size, at least 1.
        need: usize,
    },
    /// No checkpoint manifest in the folder given.
    #[error(
        "no checkpoint at {path}: expected a folder written by training, holding checkpoint.json, \
         online.safetensors and target.safetensors"
    )]
    MissingCheckpoint {
        /// The folder looked in.
        path: String,
    },
    /// A folder with only the online network (a model shipped for evaluation, such as
    /// `models/dqgat-cpu`): it drives, but there is nothing to continue training from.
    #[error(
        "{path} is an inference-only model (it lacks {missing}): evaluate it with \
         `dqgat eval --policy dqgat --model {path}`; to continue training, resume from a training \
         run's --out folder or one of its checkpoints"
    )]
    InferenceOnly {
        /// The model folder.
        path: String,
        /// The files training resumes from that it lacks, comma-separated.
        missing: String,
    },
    /// A checkpoint file that does not parse, or of a format or version this build does not read.
    #[error("checkpoint {path} is corrupt: {reason}; retrain or pass a valid file")]
    CorruptCheckpoint {
        /// The file, or the folder's manifest.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A checkpoint whose network or tensors differ from the network being built.
    #[error("checkpoint {path} does not fit this network: {reason}")]
    ArchitectureMismatch {
        /// The checkpoint folder or weights file.
        path: String,
        /// Which network, tensor or shape differs.
        reason: String,
    },
    /// A replay file that fails its framing, checksum or format checks.
    #[error("replay file {path} is unreadable: {reason}")]
    CorruptReplay {
        /// The replay file.
        path: String,
        /// Which check failed, and where in the file.
        reason: String,
    },
    /// An I/O error with the file or action it concerns.
    #[error("{context}: {source}")]
    Io {
        /// What was being done, naming the file.
        context: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// Displayed as libtorch's first line only (its messages carry C++ backtraces).
    #[error("libtorch: {}", first_line(&.0.to_string()))]
    Torch(#[from] tch::TchError),
}

/// A setting outside its allowed range: its key within its config section (`gamma`,
/// `adam.beta1`), what is allowed and the value given. Checked when a config is loaded, so that a
/// bad value is a one-line error naming the key before anything starts.
#[derive(Debug, Clone, PartialEq)]
pub struct OutOfRange {
    /// The setting's key within its section (`gamma`, `adam.beta1`).
    pub key: &'static str,
    /// The allowed range, as text (`in [0, 1]`, `> 0`).
    pub allowed: &'static str,
    /// The value given, as text.
    pub got: String,
}

impl std::fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}` must be {}, got {}", self.key, self.allowed, self.got)
    }
}

/// `Err` naming `key` unless `ok`.
pub(crate) fn require(
    ok: bool,
    key: &'static str,
    allowed: &'static str,
    got: impl std::fmt::Display,
) -> Result<(), OutOfRange> {
    if ok {
        Ok(())
    } else {
        Err(OutOfRange { key, allowed, got: got.to_string() })
    }
}

/// In [0, 1] (NaN is not).
pub(crate) fn unit(x: f64) -> bool {
    (0.0..=1.0).contains(&x)
}

/// Finite and > 0 (NaN is not).
pub(crate) fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// The first line of a (libtorch) message, without the backtrace that follows it.
pub fn first_line(message: &str) -> &str {
    message.lines().next().unwrap_or("").trim_end()
}

/// Keeps freed blocks of up to 32 MiB in glibc's heap instead of returning them to the kernel.
/// A training process allocates and frees batch-sized tensors (5–90 MB) every step; with glibc's
/// defaults each one is mapped afresh and page-faulted in again (30 M minor faults in one
/// `dqgat bench learner` run; sampling a paper-sized batch of 128 went from 15 to 11 ms with this).
/// Process-wide, so only binaries call it (the benches, the trainer), never the library itself.
pub fn tune_allocator() {
    // SAFETY: mallopt only changes glibc's allocation thresholds; it is safe to call at any time.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

impl AgentError {
    /// An I/O error with the file or action it concerns.
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        AgentError::Io { context: context.into(), source }
    }

    /// A missing, corrupt or unfitting checkpoint or replay file the user named (exit status 2).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            AgentError::MissingCheckpoint { .. }
                | AgentError::CorruptCheckpoint { .. }
                | AgentError::ArchitectureMismatch { .. }
                | AgentError::CorruptReplay { .. }
                | AgentError::InferenceOnly { .. }
        )
    }
}
