//! The farm over MPI ranks. Rank 0 runs the command; every other rank serves jobs until it
//! is told to stop. On rank 0 one thread talks to the other ranks (the only MPI caller after
//! start-up, hence `Threading::Serialized`), handing each as many jobs at a time as it has
//! threads, while the threads waiting for a batch compute jobs from the same queue: rank 0
//! computes too.
//!
//! A job goes out as its parameters, test and seed; the targets file it runs on (the
//! diagnosis extends the calibration's) goes to a rank once, when the rank is idle, so no
//! rank ever waits on a large message while the other waits on it. A rank that holds a job
//! longer than the timeout is named and the whole run aborted: the log keeps every result
//! that came back, and `--resume` carries on with any number of ranks.

use crate::calibrate::job::{Job, TestRecord};
use crate::error::{Error, Result};
use crate::targets::Targets;
use mpi::environment::Universe;
use mpi::point_to_point::{Destination, MatchedReceiveVec, Source};
use mpi::request::scope;
use mpi::topology::{Communicator, Rank, SimpleCommunicator};
use mpi::Tag;
use rayon::prelude::*;
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// A serving rank → rank 0, once: how many jobs it runs at a time.
const READY: Tag = 1;
/// Rank 0 → a serving rank: a targets file and the id its jobs name it by.
const TARGETS: Tag = 2;
/// Rank 0 → a serving rank: one job (ticket, targets id, job).
const JOB: Tag = 3;
/// A serving rank → rank 0: a job's record (ticket, record).
const RESULT: Tag = 4;
/// Rank 0 → a serving rank: no more jobs.
const STOP: Tag = 5;

/// How long the idle loops sleep between looks at their messages.
const POLL: Duration = Duration::from_millis(1);

/// The running process's ranks, set on rank 0 of a run with more than one.
static RANKS: OnceLock<Ranks> = OnceLock::new();

/// The ranks' shared queue, if this is rank 0 of a run with more than one.
pub fn ranks() -> Option<&'static Ranks> {
    RANKS.get()
}

/// What this process is in the run.
pub enum Role {
    /// The only process: everything runs here, as without MPI.
    Alone(Universe),
    /// Rank 0 of several: runs the command; dropping it stops the other ranks.
    Root(Root),
    /// Another rank: it has served until rank 0 said stop, and has nothing else to do.
    Served,
}

/// Starts MPI. A serving rank serves jobs on `threads` threads (all cores when `None`) and
/// returns when rank 0 stops it; rank 0 returns at once. `timeout`: how long a rank may
/// hold a job before the run is aborted.
pub fn start(threads: Option<usize>, timeout: Duration) -> Result<Role> {
    let (universe, level) = mpi::initialize_with_threading(mpi::Threading::Serialized)
        .ok_or_else(|| Error::Internal("MPI was already initialised".into()))?;
    let world = universe.world();
    if world.size() == 1 {
        return Ok(Role::Alone(universe));
    }
    if world.rank() != 0 {
        serve(&world, threads);
        return Ok(Role::Served);
    }
    if !matches!(level, mpi::Threading::Serialized | mpi::Threading::Multiple) {
        world.abort(1);
    }
    let ranks = RANKS.get_or_init(|| Ranks {
        queue: Mutex::new(VecDeque::new()),
        files: Mutex::new(Vec::new()),
        stop: AtomicBool::new(false),
    });
    let talker = std::thread::Builder::new()
        .name("mpi".into())
        .spawn(move || talk(ranks, timeout))
        .map_err(|e| Error::Internal(e.to_string()))?;
    Ok(Role::Root(Root {
        talker: Some(talker),
        _universe: universe,
    }))
}

/// Rank 0's hold on the run: dropping it sends every other rank home, then ends MPI.
pub struct Root {
    talker: Option<std::thread::JoinHandle<()>>,
    // Dropped after the talker has stopped: MPI ends with it.
    _universe: Universe,
}

impl Drop for Root {
    fn drop(&mut self) {
        if let (Some(ranks), Some(t)) = (ranks(), self.talker.take()) {
            ranks.stop.store(true, Ordering::SeqCst);
            t.join().ok();
        }
    }
}

/// A targets file as the ranks know it: by an id, with its text for those that lack it.
struct Shared {
    id: u64,
    targets: Targets,
    text: Vec<u8>,
}

/// The jobs of one call of [`Ranks::run`] and their records as they come in.
struct Batch {
    shared: Arc<Shared>,
    jobs: Vec<Job>,
    records: Mutex<Vec<Option<TestRecord>>>,
    left: AtomicUsize,
}

impl Batch {
    fn complete(&self, i: usize, record: TestRecord) {
        self.records.lock().expect("records lock")[i] = Some(record);
        self.left.fetch_sub(1, Ordering::SeqCst);
    }

    fn done(&self) -> bool {
        self.left.load(Ordering::SeqCst) == 0
    }
}

/// Jobs waiting for a rank or a thread of rank 0.
pub struct Ranks {
    queue: Mutex<VecDeque<(Arc<Batch>, usize)>>,
    /// Every targets file jobs have run on (a calibration's and its diagnosis's), by id.
    files: Mutex<Vec<Arc<Shared>>>,
    stop: AtomicBool,
}

impl Ranks {
    /// The records of `jobs` on `targets`, in the jobs' order. The calling thread and its
    /// pool compute jobs from the queue (anyone's) until this batch's are all back; waiting
    /// callers run other rayon work meanwhile, so nested batches never block one another.
    pub fn run(&self, targets: &Targets, jobs: &[Job]) -> Vec<TestRecord> {
        let batch = Arc::new(Batch {
            shared: self.shared(targets),
            jobs: jobs.to_vec(),
            records: Mutex::new(vec![None; jobs.len()]),
            left: AtomicUsize::new(jobs.len()),
        });
        self.queue
            .lock()
            .expect("queue lock")
            .extend((0..jobs.len()).map(|i| (batch.clone(), i)));
        (0..rayon::current_num_threads())
            .into_par_iter()
            .for_each(|_| self.help_until(&batch));
        let records = std::mem::take(&mut *batch.records.lock().expect("records lock"));
        records
            .into_iter()
            .map(|r| r.expect("every job of a finished batch has its record"))
            .collect()
    }

    fn help_until(&self, batch: &Batch) {
        while !batch.done() {
            let next = self.queue.lock().expect("queue lock").pop_front();
            match next {
                Some((b, i)) => {
                    let record = b.jobs[i].run(&b.shared.targets);
                    b.complete(i, record);
                }
                None => {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::thread::sleep(POLL);
                    }
                }
            }
        }
    }

    /// `targets` under the id the ranks know it by (a new one the first time).
    fn shared(&self, targets: &Targets) -> Arc<Shared> {
        let text = serde_json::to_vec(targets).expect("targets serialise");
        let mut files = self.files.lock().expect("files lock");
        if let Some(s) = files.iter().find(|s| s.text == text) {
            return s.clone();
        }
        let s = Arc::new(Shared {
            id: files.len() as u64,
            targets: targets.clone(),
            text,
        });
        files.push(s.clone());
        s
    }
}

/// A job out at a serving rank.
struct Out {
    rank: Rank,
    since: Instant,
    batch: Arc<Batch>,
    index: usize,
}

/// Rank 0's talker: hands queued jobs to idle slots of the other ranks, files their
/// records, and aborts the run on a rank that holds a job past `timeout`.
fn talk(ranks: &Ranks, timeout: Duration) {
    let world = SimpleCommunicator::world();
    let serving: Vec<Rank> = (1..world.size()).collect();
    let mut slots: HashMap<Rank, usize> = HashMap::new();
    for &r in &serving {
        let bytes = receive_within(&world, r, READY, timeout);
        let threads = serde_json::from_slice::<usize>(&bytes).unwrap_or(1);
        slots.insert(r, threads.max(1));
    }
    let mut known: HashSet<(Rank, u64)> = HashSet::new();
    let mut busy: HashMap<Rank, usize> = serving.iter().map(|&r| (r, 0)).collect();
    let mut out: HashMap<u64, Out> = HashMap::new();
    let mut ticket = 0u64;
    loop {
        let mut moved = false;
        while let Some(probed) = world.any_process().immediate_matched_probe_with_tag(RESULT) {
            let (bytes, status) = probed.matched_receive_vec::<u8>();
            let (t, record): (u64, TestRecord) =
                serde_json::from_slice(&bytes).unwrap_or_else(|e| {
                    fail(
                        &world,
                        &format!("rank {}: unreadable record: {e}", status.source_rank()),
                    )
                });
            let o = out.remove(&t).unwrap_or_else(|| {
                fail(
                    &world,
                    &format!(
                        "rank {} answered a job it was not given",
                        status.source_rank()
                    ),
                )
            });
            *busy.get_mut(&o.rank).expect("a serving rank") -= 1;
            o.batch.complete(o.index, record);
            moved = true;
        }
        for &r in &serving {
            while busy[&r] < slots[&r] {
                let mut queue = ranks.queue.lock().expect("queue lock");
                let Some((batch, index)) = queue.front().cloned() else {
                    break;
                };
                let id = batch.shared.id;
                if !known.contains(&(r, id)) {
                    // Only to an idle rank: it is then reading, never itself sending.
                    if busy[&r] > 0 {
                        break;
                    }
                    drop(queue);
                    let mut msg = id.to_le_bytes().to_vec();
                    msg.extend_from_slice(&batch.shared.text);
                    send_within(&world, r, TARGETS, &msg, timeout);
                    known.insert((r, id));
                    continue;
                }
                queue.pop_front();
                drop(queue);
                let msg = serde_json::to_vec(&(ticket, id, &batch.jobs[index])).expect("serialise");
                world.process_at_rank(r).send_with_tag(&msg[..], JOB);
                out.insert(
                    ticket,
                    Out {
                        rank: r,
                        since: Instant::now(),
                        batch,
                        index,
                    },
                );
                ticket += 1;
                *busy.get_mut(&r).expect("a serving rank") += 1;
                moved = true;
            }
        }
        if let Some(o) = out.values().find(|o| o.since.elapsed() > timeout) {
            let job = &o.batch.jobs[o.index];
            fail(
                &world,
                &format!(
                    "rank {} has not answered for {} s (the {} test on seed {})",
                    o.rank,
                    timeout.as_secs(),
                    job.test,
                    job.seed
                ),
            );
        }
        if out.is_empty() && ranks.stop.load(Ordering::SeqCst) {
            for &r in &serving {
                world.process_at_rank(r).send_with_tag(&[0u8][..], STOP);
            }
            return;
        }
        if !moved {
            std::thread::sleep(POLL);
        }
    }
}

/// Says why, then aborts every rank: what the log holds is the run's checkpoint.
fn fail(world: &SimpleCommunicator, why: &str) -> ! {
    eprintln!("error: {why}; stopping every rank (the evaluation log keeps each result that came back: `--resume` continues with any number of ranks)");
    world.abort(4)
}

/// A message with `tag` from rank `r`, or the run aborted after `timeout`.
fn receive_within(world: &SimpleCommunicator, r: Rank, tag: Tag, timeout: Duration) -> Vec<u8> {
    let since = Instant::now();
    loop {
        if let Some(probed) = world
            .process_at_rank(r)
            .immediate_matched_probe_with_tag(tag)
        {
            return probed.matched_receive_vec::<u8>().0;
        }
        if since.elapsed() > timeout {
            fail(
                world,
                &format!("rank {r} has not started for {} s", timeout.as_secs()),
            );
        }
        std::thread::sleep(POLL);
    }
}

/// Sends `bytes` to rank `r`, or aborts the run when `r` has not taken them in `timeout`.
fn send_within(world: &SimpleCommunicator, r: Rank, tag: Tag, bytes: &[u8], timeout: Duration) {
    let since = Instant::now();
    scope(|s| {
        let mut req = world
            .process_at_rank(r)
            .immediate_send_with_tag(s, bytes, tag);
        loop {
            match req.test() {
                Ok(_) => return,
                Err(pending) => req = pending,
            }
            if since.elapsed() > timeout {
                fail(
                    world,
                    &format!(
                        "rank {r} has not taken its targets file for {} s",
                        timeout.as_secs()
                    ),
                );
            }
            std::thread::sleep(POLL);
        }
    });
}

/// A serving rank's loop: jobs in, on its own threads, records out, until rank 0 says stop.
fn serve(world: &SimpleCommunicator, threads: Option<usize>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .expect("a thread pool");
    let root = world.process_at_rank(0);
    let ready = serde_json::to_vec(&pool.current_num_threads()).expect("serialise");
    root.send_with_tag(&ready[..], READY);
    let (tx, rx) = std::sync::mpsc::channel::<(u64, TestRecord)>();
    let mut files: HashMap<u64, Arc<Targets>> = HashMap::new();
    loop {
        let mut moved = false;
        if let Some(probed) = root.immediate_matched_probe() {
            let (bytes, status) = probed.matched_receive_vec::<u8>();
            moved = true;
            match status.tag() {
                STOP => return,
                TARGETS => {
                    // The id's eight bytes, then the file as rank 0 wrote it.
                    let (id, text) = bytes.split_at(8);
                    let id = u64::from_le_bytes(id.try_into().expect("eight bytes"));
                    let t: Targets =
                        serde_json::from_slice(text).expect("rank 0 sends targets it wrote");
                    files.insert(id, Arc::new(t));
                }
                JOB => {
                    let (ticket, id, job): (u64, u64, Job) =
                        serde_json::from_slice(&bytes).expect("rank 0 sends jobs it wrote");
                    let targets = files[&id].clone();
                    let tx = tx.clone();
                    pool.spawn(move || {
                        tx.send((ticket, job.run(&targets))).ok();
                    });
                }
                _ => {}
            }
        }
        while let Ok(answer) = rx.try_recv() {
            let bytes = serde_json::to_vec(&answer).expect("records serialise");
            root.send_with_tag(&bytes[..], RESULT);
            moved = true;
        }
        if !moved {
            std::thread::sleep(POLL);
        }
    }
}
