//! The MPI world, as the ranks use it: byte messages between two ranks. Every MPI call of a rank is
//! made by the thread that initialised MPI (the main thread, `MPI_THREAD_FUNNELED`); the learner,
//! actors and inference run in other threads and never touch MPI.

use mpi::point_to_point::{Destination, MatchedReceiveVec, Source};
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::Threading;

/// The one tag every message carries: the protocol is ordered by its pull, not by tags.
const TAG: i32 = 18;

/// An initialised MPI world; MPI is finalised when it is dropped.
pub struct Mpi {
    _universe: mpi::environment::Universe,
    world: SimpleCommunicator,
}

impl Mpi {
    /// Initialises MPI (once per process).
    pub fn init() -> Result<Mpi, String> {
        let (universe, threading) = mpi::initialize_with_threading(Threading::Funneled)
            .ok_or_else(|| "MPI is already initialised in this process".to_string())?;
        if threading == Threading::Single {
            return Err(format!(
                "this MPI library offers thread level {threading:?}; --distributed needs MPI_THREAD_FUNNELED"
            ));
        }
        let world = universe.world();
        Ok(Mpi { _universe: universe, world })
    }

    /// This process's rank.
    pub fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    /// Ranks in the job.
    pub fn size(&self) -> usize {
        self.world.size() as usize
    }

    /// Sends `bytes` to `rank` (blocks until MPI has taken them).
    pub fn send(&self, rank: usize, bytes: &[u8]) {
        self.world.process_at_rank(rank as i32).send_with_tag(bytes, TAG);
    }

    /// The next message from `rank` (blocks).
    pub fn receive_from(&self, rank: usize) -> Vec<u8> {
        self.world.process_at_rank(rank as i32).receive_vec_with_tag::<u8>(TAG).0
    }

    /// Ends every rank of the job now (`MPI_Abort`), for a failure the others cannot learn of.
    pub fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }

    /// A waiting message from any rank, with its sender, without blocking.
    pub fn try_receive(&self) -> Option<(usize, Vec<u8>)> {
        let probed = self.world.any_process().immediate_matched_probe_with_tag(TAG)?;
        let source = probed.1.source_rank() as usize;
        let (bytes, _) = probed.matched_receive_vec::<u8>();
        Some((source, bytes))
    }
}
