//! Where a batch of independent jobs runs: side by side on this process's threads or, in a
//! run under `mpirun` (feature `mpi`), spread over every rank. The answers come back in the
//! jobs' order and each is what any process computes for its job, so a run's results are
//! bit-identical whatever its ranks and threads.
//!
//! The farm knows kinds of work only through [`Work`]; the one place that lists the kinds a
//! serving rank can run is [`crate::pipeline::answer`].

#[cfg(feature = "mpi")]
pub mod mpi;

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// A kind of job: what the jobs of a batch share (sent to a rank once), the job itself and
/// its answer, all as they travel between ranks.
pub trait Work {
    /// Names the kind between ranks.
    const KIND: u8;
    type File: PartialEq + Clone + Send + Sync + 'static;
    type Job: Serialize + DeserializeOwned + Clone + Send + Sync + 'static;
    type Answer: Serialize + DeserializeOwned + Send + Sync + 'static;
    /// The file as it travels, whole: what a rank reads back must equal it.
    fn write_file(file: &Self::File) -> Vec<u8>;
    fn read_file(text: &[u8]) -> Result<Self::File, serde_json::Error>;
    fn run(file: &Self::File, job: &Self::Job) -> Self::Answer;
    /// The job in a message naming a rank that holds it.
    fn describe(job: &Self::Job) -> String;
}

/// The answers to `jobs` on `file`, in the jobs' order.
pub fn run<W: Work + 'static>(file: &W::File, jobs: &[W::Job]) -> Vec<W::Answer> {
    if jobs.is_empty() {
        return Vec::new();
    }
    #[cfg(feature = "mpi")]
    if let Some(ranks) = mpi::ranks() {
        return ranks.run::<W>(file, jobs);
    }
    jobs.par_iter().map(|j| W::run(file, j)).collect()
}

/// A serving rank's answer to a job of kind `W` as it travels: the file and the job as rank 0
/// wrote them, the answer as rank 0 reads it.
pub fn answer<W: Work>(file: &[u8], job: &[u8]) -> Result<Vec<u8>, serde_json::Error> {
    let file = W::read_file(file)?;
    let job: W::Job = serde_json::from_slice(job)?;
    serde_json::to_vec(&W::run(&file, &job))
}

/// Processes jobs are spread over: the MPI ranks, or this one.
pub fn ranks() -> usize {
    #[cfg(feature = "mpi")]
    if let Some(r) = mpi::ranks() {
        return r.size;
    }
    1
}
