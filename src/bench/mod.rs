//! Benchmarks behind `dqgat bench …`: measured on the machine at hand, reported, never asserted.

pub mod bev;
pub mod env;
pub mod traci;
pub mod train;
// agent benchmarks (issue 6)
pub mod infer;
pub mod learner;
pub mod recipes;
pub mod synthetic;

/// Why a benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// SUMO failed or refused a command.
    #[error(transparent)]
    Traci(#[from] crate::traci::TraciError),
    /// SUMO's Python `traci` run of `dqgat bench traci` failed (its error output).
    #[error("the Python reference run failed: {0}")]
    Python(String),
    /// The bundled net could not be written out.
    #[error("cannot write the bundled net to a temporary folder: {0}")]
    Io(#[from] std::io::Error),
    /// A network or learner could not be built or run.
    #[error(transparent)]
    Agent(#[from] crate::agent::AgentError),
}
