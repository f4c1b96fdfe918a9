//! `dqgat train --distributed` under `mpirun`: rank 0 runs the learner, the prioritized replay,
//! the checkpoints and the logs ([`lead`]); ranks 1..N−1 each run a share of the actors, with their
//! own SUMOs and batched inference service ([`act`]). The update ratio, seeds, checkpoints and
//! resume work as in a one-machine run:
//!
//! - `run.actors` is the number of actors of the whole run; actor a (global number, its seeds
//!   `base_seed + a` and `base_seed + a·10⁷ + episode` as always) lives on the rank
//!   [`Partition`] gives it. A rank's episodes are therefore a function of the config and its rank,
//!   and a `--resume` with another number of ranks continues every actor where it stood.
//! - Actor ranks pull: each sends its transitions, episodes and counters in an [`wire::Update`]
//!   and receives the learner's counters, the stop flag and fresh weights in a [`wire::Reply`].
//!   Their update-ratio gate counts every rank's transitions as rank 0 last reported them plus
//!   their own.
//! - A rank that dies ends the job (MPI's default error handler, `mpirun` kills the rest); the
//!   run resumes from its last checkpoint (`run.checkpoint_every`).
//!
//! Only [`wire`] and [`Partition`] are built without the `mpi` cargo feature.

pub mod wire;

#[cfg(feature = "mpi")]
pub mod act;
#[cfg(feature = "mpi")]
pub mod lead;
#[cfg(feature = "mpi")]
pub mod transport;

/// Which actors each actor rank hosts: `actors` split over ranks 1..`ranks`−1 in consecutive
/// blocks, the first `actors mod (ranks−1)` ranks one more.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Partition {
    /// Actors of the run (`run.actors`).
    pub actors: usize,
    /// MPI ranks, rank 0 (the learner) included.
    pub ranks: usize,
}

impl Partition {
    /// A partition, or why `ranks` cannot host `actors`.
    pub fn new(actors: usize, ranks: usize) -> Result<Partition, String> {
        if ranks < 2 {
            return Err(format!(
                "--distributed needs at least 2 MPI ranks (rank 0 learns, the others act), this job has {ranks}: \
                 launch it with `mpirun -np N dqgat train --distributed …`, N ≥ 2"
            ));
        }
        if actors < ranks - 1 {
            return Err(format!(
                "key `run.actors`: {actors} actors cannot fill {} actor ranks; set `--actors {}` or more, or use fewer ranks",
                ranks - 1,
                ranks - 1
            ));
        }
        Ok(Partition { actors, ranks })
    }

    /// The global actor numbers rank `rank` hosts (none on rank 0).
    pub fn actors_of(&self, rank: usize) -> std::ops::Range<usize> {
        if rank == 0 || rank >= self.ranks {
            return 0..0;
        }
        let (share, extra) = (self.actors / (self.ranks - 1), self.actors % (self.ranks - 1));
        let i = rank - 1;
        let start = i * share + i.min(extra);
        start..start + share + usize::from(i < extra)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn six_actors_on_three_ranks_go_three_and_three() {
        let p = Partition::new(6, 3).unwrap();
        assert_eq!((p.actors_of(0), p.actors_of(1), p.actors_of(2)), (0..0, 0..3, 3..6));
    }

    #[test]
    fn too_few_ranks_or_actors_is_a_clear_error() {
        assert!(Partition::new(6, 1).unwrap_err().contains("mpirun -np N"));
        assert!(Partition::new(2, 4).unwrap_err().contains("--actors 3"));
    }

    proptest! {
        #[test]
        fn every_actor_lives_on_exactly_one_rank(actors in 1usize..64, ranks in 2usize..12) {
            prop_assume!(actors >= ranks - 1);
            let p = Partition::new(actors, ranks).unwrap();
            let all: Vec<usize> = (0..ranks).flat_map(|r| p.actors_of(r)).collect();
            prop_assert_eq!(all, (0..actors).collect::<Vec<_>>());
            let sizes: Vec<usize> = (1..ranks).map(|r| p.actors_of(r).len()).collect();
            prop_assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1);
        }
    }
}
