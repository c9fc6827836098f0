//! Where a batch of independent jobs runs: side by side on this process's threads or, in a
//! run under `mpirun` (feature `mpi`), spread over every rank. The answers come back in the
//! jobs' order and each is what any process computes for its job, so a run's results are
//! bit-identical whatever its ranks and threads.
//!
//! The farm knows kinds of work only through [`Work`]; the one place that lists the kinds a
//! serving rank can run is [`crate::pipeline::answer`].

#[cfg(feature = "mpi")]
pub mod mpi;

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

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

/// The answers to `jobs` on `file`, in the jobs' order. The jobs start in that order, each
/// on the first free thread (or rank): a caller that puts the longest first gets the
/// shortest batch.
pub fn run<W: Work + 'static>(file: &W::File, jobs: &[W::Job]) -> Vec<W::Answer> {
    if jobs.is_empty() {
        return Vec::new();
    }
    #[cfg(feature = "mpi")]
    if let Some(ranks) = mpi::ranks() {
        return ranks.run::<W>(file, jobs);
    }
    in_order::<W>(file, jobs)
}

/// [`run`] on this process's threads. Not a parallel iterator: that halves the batch
/// between threads, so one thread may get the two longest jobs while another idles.
fn in_order<W: Work>(file: &W::File, jobs: &[W::Job]) -> Vec<W::Answer> {
    let next = AtomicUsize::new(0);
    let answers: Vec<OnceLock<W::Answer>> = jobs.iter().map(|_| OnceLock::new()).collect();
    let worker = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        let Some(job) = jobs.get(i) else { break };
        // Each index is taken once, so its cell is empty.
        let _ = answers[i].set(W::run(file, job));
    };
    rayon::scope(|s| {
        for _ in 1..rayon::current_num_threads().min(jobs.len()) {
            s.spawn(|_| worker());
        }
        worker();
    });
    answers
        .into_iter()
        .map(|a| {
            a.into_inner()
                .expect("every job of a finished batch has its answer")
        })
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    /// Each job's answer is its place among the starts of the batch.
    struct Starts;

    static STARTED: AtomicU64 = AtomicU64::new(0);

    impl Work for Starts {
        const KIND: u8 = 255;
        type File = ();
        type Job = u64;
        type Answer = u64;
        fn write_file(_: &()) -> Vec<u8> {
            Vec::new()
        }
        fn read_file(_: &[u8]) -> Result<(), serde_json::Error> {
            Ok(())
        }
        fn run(_: &(), job: &u64) -> u64 {
            let ticket = STARTED.fetch_add(1, Ordering::SeqCst);
            // A job holds its thread for its own number of milliseconds.
            std::thread::sleep(std::time::Duration::from_millis(*job));
            ticket
        }
        fn describe(job: &u64) -> String {
            format!("job {job}")
        }
    }

    /// On two threads the jobs start in the batch's order: the short ones one after another
    /// while the long first one runs (a parallel iterator would start the second half's first
    /// job second).
    #[test]
    fn a_batch_starts_in_its_order_on_every_thread_count() {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let jobs: Vec<u64> = [80, 1, 1, 1, 1, 1, 1, 1].into();
            let first = STARTED.load(Ordering::SeqCst);
            let tickets = pool.install(|| run::<Starts>(&(), &jobs));
            let mut order: Vec<u64> = tickets.iter().map(|t| t - first).collect();
            // The first two start together.
            order[..2].sort();
            assert_eq!(order, (0..8).collect::<Vec<u64>>(), "{threads} threads");
        }
    }
}
