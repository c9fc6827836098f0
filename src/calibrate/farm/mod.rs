//! Where a batch of independent jobs runs: side by side on this process's threads or, in a
//! run under `mpirun` (feature `mpi`), spread over every rank. The records come back in the
//! jobs' order and each is what any process computes for its job, so a run's results are
//! bit-identical whatever its ranks and threads.

#[cfg(feature = "mpi")]
pub mod mpi;

use super::job::{Job, TestRecord};
use crate::targets::Targets;
use rayon::prelude::*;

/// The records of `jobs` on `targets`, in the jobs' order.
pub fn run(targets: &Targets, jobs: &[Job]) -> Vec<TestRecord> {
    #[cfg(feature = "mpi")]
    if let Some(ranks) = mpi::ranks() {
        return ranks.run(targets, jobs);
    }
    jobs.par_iter().map(|j| j.run(targets)).collect()
}
