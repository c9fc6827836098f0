//! The farm over MPI ranks. Rank 0 runs the command; every other rank serves jobs until it
//! is told to stop. On rank 0 one thread talks to the other ranks (the only MPI caller after
//! start-up, hence `Threading::Serialized`), handing each as many jobs at a time as it has
//! threads, while the thread that asked for a batch runs the batch's jobs on its own pool:
//! rank 0 computes too. Whoever takes a job first runs it; the caller then waits only for
//! the jobs out at other ranks, which depend on nothing of rank 0's.
//!
//! A job travels as its own few hundred bytes; the file it runs on (a targets file: the
//! diagnosis extends the calibration's) goes to a rank once, and only while the rank is idle,
//! so no rank ever waits on a large message while the other waits on it. A rank that holds a
//! job longer than the timeout is named and the whole run aborted: the log keeps every result
//! that came back, and `--resume` carries on with any number of ranks.

use super::Work;
use crate::error::{Error, Result};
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
/// Rank 0 → a serving rank: a file (its id, kind, then its text).
const FILE: Tag = 2;
/// Rank 0 → a serving rank: a job (ticket, file id, then the job).
const JOB: Tag = 3;
/// A serving rank → rank 0: an answer (ticket, then the answer).
const ANSWER: Tag = 4;
/// A serving rank → rank 0: a job it could not read (ticket, then why).
const FAULT: Tag = 5;
/// Rank 0 → a serving rank: no more jobs.
const STOP: Tag = 6;

/// How long the idle loops sleep between looks at their messages.
const POLL: Duration = Duration::from_millis(1);

/// A serving rank's answer to a job of a kind, from the file's and the job's text.
pub type Answer = fn(kind: u8, file: &[u8], job: &[u8]) -> std::result::Result<Vec<u8>, String>;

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

/// Starts MPI. A serving rank serves jobs with `answer` on `threads` threads (all cores when
/// `None`) and returns when rank 0 stops it; rank 0 returns at once. `timeout`: how long a
/// rank may hold a job before the run is aborted.
pub fn start(threads: Option<usize>, timeout: Duration, answer: Answer) -> Result<Role> {
    let (universe, level) = mpi::initialize_with_threading(mpi::Threading::Serialized)
        .ok_or_else(|| Error::Internal("MPI was already initialised".into()))?;
    let world = universe.world();
    if world.size() == 1 {
        return Ok(Role::Alone(universe));
    }
    if !matches!(level, mpi::Threading::Serialized | mpi::Threading::Multiple) {
        eprintln!(
            "error: this MPI cannot be called from more than one thread (MPI_THREAD_SERIALIZED)"
        );
        world.abort(1);
    }
    if world.rank() != 0 {
        serve(&world, threads, answer);
        return Ok(Role::Served);
    }
    let ranks = RANKS.get_or_init(|| Ranks {
        size: world.size() as usize,
        queue: Mutex::new(VecDeque::new()),
        files: Mutex::new(Vec::new()),
        stop: AtomicBool::new(false),
    });
    let talker = std::thread::Builder::new()
        .name("mpi".into())
        .spawn(move || {
            let talked =
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| talk(ranks, timeout)));
            if let Err(panic) = talked {
                let world = SimpleCommunicator::world();
                fail(
                    &world,
                    &format!("rank 0's talker failed: {}", panic_text(&*panic)),
                );
            }
        })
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

/// A file as the ranks know it: by an id, with its text for those that lack it.
struct Shared {
    id: u64,
    kind: u8,
    text: Vec<u8>,
}

/// The jobs of one call of [`Ranks::run`], whatever their kind.
trait Batch: Send + Sync {
    fn shared(&self) -> &Arc<Shared>;
    /// Claims job `i`: true for the first to ask.
    fn take(&self, i: usize) -> bool;
    fn job_text(&self, i: usize) -> Vec<u8>;
    fn describe(&self, i: usize) -> String;
    /// Runs job `i` on this process.
    fn run_here(&self, i: usize);
    /// Files the answer a rank sent for job `i`.
    fn answered(&self, i: usize, text: &[u8]) -> std::result::Result<(), String>;
    fn done(&self) -> bool;
}

struct Typed<W: Work> {
    shared: Arc<Shared>,
    file: W::File,
    jobs: Vec<W::Job>,
    taken: Vec<AtomicBool>,
    answers: Mutex<Vec<Option<W::Answer>>>,
    left: AtomicUsize,
}

impl<W: Work> Typed<W> {
    fn complete(&self, i: usize, answer: W::Answer) {
        self.answers.lock().expect("answers lock")[i] = Some(answer);
        self.left.fetch_sub(1, Ordering::SeqCst);
    }
}

impl<W: Work + 'static> Batch for Typed<W> {
    fn shared(&self) -> &Arc<Shared> {
        &self.shared
    }

    fn take(&self, i: usize) -> bool {
        !self.taken[i].swap(true, Ordering::SeqCst)
    }

    fn job_text(&self, i: usize) -> Vec<u8> {
        serde_json::to_vec(&self.jobs[i]).expect("jobs serialise")
    }

    fn describe(&self, i: usize) -> String {
        W::describe(&self.jobs[i])
    }

    fn run_here(&self, i: usize) {
        self.complete(i, W::run(&self.file, &self.jobs[i]));
    }

    fn answered(&self, i: usize, text: &[u8]) -> std::result::Result<(), String> {
        let a = serde_json::from_slice(text).map_err(|e| e.to_string())?;
        self.complete(i, a);
        Ok(())
    }

    fn done(&self) -> bool {
        self.left.load(Ordering::SeqCst) == 0
    }
}

/// Jobs waiting for a rank or a thread of rank 0.
pub struct Ranks {
    /// Rank 0 and the serving ranks.
    pub size: usize,
    /// Jobs any rank may take (some already taken by rank 0's own threads).
    queue: Mutex<VecDeque<(Arc<dyn Batch>, usize)>>,
    /// Every file jobs have run on (a calibration's and its diagnosis's), by id.
    files: Mutex<Vec<Arc<Shared>>>,
    stop: AtomicBool,
}

impl Ranks {
    /// The answers to `jobs` on `file`, in the jobs' order. The caller's pool runs every job
    /// the other ranks have not taken, then the caller waits for theirs, running other rayon
    /// work meanwhile (another point's batch, say).
    pub fn run<W: Work + 'static>(&self, file: &W::File, jobs: &[W::Job]) -> Vec<W::Answer> {
        let batch = Arc::new(Typed::<W> {
            shared: self.shared::<W>(file),
            file: file.clone(),
            jobs: jobs.to_vec(),
            taken: jobs.iter().map(|_| AtomicBool::new(false)).collect(),
            answers: Mutex::new((0..jobs.len()).map(|_| None).collect()),
            left: AtomicUsize::new(jobs.len()),
        });
        let erased: Arc<dyn Batch> = batch.clone();
        self.queue
            .lock()
            .expect("queue lock")
            .extend((0..jobs.len()).map(|i| (erased.clone(), i)));
        (0..jobs.len()).into_par_iter().for_each(|i| {
            if batch.take(i) {
                batch.run_here(i);
            }
        });
        while !batch.done() {
            if rayon::yield_now() != Some(rayon::Yield::Executed) {
                std::thread::sleep(POLL);
            }
        }
        let answers = std::mem::take(&mut *batch.answers.lock().expect("answers lock"));
        answers
            .into_iter()
            .map(|a| a.expect("every job of a finished batch has its answer"))
            .collect()
    }

    /// `file` under the id the ranks know it by (a new one the first time).
    fn shared<W: Work>(&self, file: &W::File) -> Arc<Shared> {
        let (kind, text) = (W::KIND, W::write_file(file));
        let mut files = self.files.lock().expect("files lock");
        if let Some(s) = files.iter().find(|s| s.kind == kind && s.text == text) {
            return s.clone();
        }
        // What a rank reads back is what rank 0 runs, or the ranks would disagree.
        assert!(
            W::read_file(&text).is_ok_and(|back| back == *file),
            "a file of kind {kind} does not survive the trip to the ranks"
        );
        let s = Arc::new(Shared {
            id: files.len() as u64,
            kind,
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
    batch: Arc<dyn Batch>,
    index: usize,
}

/// Rank 0's talker: hands queued jobs to idle slots of the other ranks, files their
/// answers, and aborts the run on a rank that holds a job past `timeout`.
fn talk(ranks: &Ranks, timeout: Duration) {
    let mut talker = Talker::greet(timeout);
    loop {
        let mut moved = talker.file_answers();
        for r in talker.serving.clone() {
            moved |= talker.hand_out(ranks, r);
        }
        talker.abort_if_overdue();
        if talker.out.is_empty() && ranks.stop.load(Ordering::SeqCst) {
            for &r in &talker.serving {
                let world = &talker.world;
                world.process_at_rank(r).send_with_tag(&[0u8][..], STOP);
            }
            return;
        }
        if !moved {
            std::thread::sleep(POLL);
        }
    }
}

/// Rank 0's view of the serving ranks: how many jobs each runs at a time and holds now,
/// which files it has, and the jobs out by ticket.
struct Talker {
    world: SimpleCommunicator,
    timeout: Duration,
    serving: Vec<Rank>,
    slots: HashMap<Rank, usize>,
    busy: HashMap<Rank, usize>,
    known: HashSet<(Rank, u64)>,
    out: HashMap<u64, Out>,
    ticket: u64,
}

impl Talker {
    /// Waits for every serving rank to say how many jobs it runs at a time.
    fn greet(timeout: Duration) -> Self {
        let world = SimpleCommunicator::world();
        let serving: Vec<Rank> = (1..world.size()).collect();
        let mut slots: HashMap<Rank, usize> = HashMap::new();
        for &r in &serving {
            let text = receive_within(&world, r, READY, timeout);
            slots.insert(
                r,
                serde_json::from_slice::<usize>(&text).unwrap_or(1).max(1),
            );
        }
        Talker {
            busy: serving.iter().map(|&r| (r, 0)).collect(),
            world,
            timeout,
            serving,
            slots,
            known: HashSet::new(),
            out: HashMap::new(),
            ticket: 0,
        }
    }

    /// Files every answer and fault that has arrived; whether any had.
    fn file_answers(&mut self) -> bool {
        let world = &self.world;
        let mut moved = false;
        for tag in [ANSWER, FAULT] {
            while let Some(probed) = world.any_process().immediate_matched_probe_with_tag(tag) {
                let (text, status) = probed.matched_receive_vec::<u8>();
                let r = status.source_rank();
                let (t, body) = split_u64(&text);
                let Some(o) = self.out.remove(&t) else {
                    fail(world, &format!("rank {r} answered a job it was not given"));
                };
                let job = || o.batch.describe(o.index);
                if tag == FAULT {
                    let why = String::from_utf8_lossy(body);
                    fail(world, &format!("rank {r} could not run {}: {why}", job()));
                }
                if let Err(e) = o.batch.answered(o.index, body) {
                    fail(
                        world,
                        &format!("rank {r}: unreadable answer to {}: {e}", job()),
                    );
                }
                *self.busy.get_mut(&r).expect("a serving rank") -= 1;
                moved = true;
            }
        }
        moved
    }

    /// Fills rank `r`'s free slots from the queue, first sending it a job's file if it lacks
    /// it (only while it is idle: it is then reading, never itself sending); whether any job
    /// went out.
    fn hand_out(&mut self, ranks: &Ranks, r: Rank) -> bool {
        let mut moved = false;
        while self.busy[&r] < self.slots[&r] {
            let mut queue = ranks.queue.lock().expect("queue lock");
            let Some((batch, index)) = queue.front().cloned() else {
                break;
            };
            if batch.done() {
                queue.pop_front();
                continue;
            }
            let shared = batch.shared().clone();
            if !self.known.contains(&(r, shared.id)) {
                if self.busy[&r] > 0 {
                    break;
                }
                drop(queue);
                let mut msg = shared.id.to_le_bytes().to_vec();
                msg.push(shared.kind);
                msg.extend_from_slice(&shared.text);
                send_within(&self.world, r, &msg, self.timeout);
                self.known.insert((r, shared.id));
                continue;
            }
            queue.pop_front();
            drop(queue);
            if !batch.take(index) {
                continue; // rank 0 runs it
            }
            let mut msg = self.ticket.to_le_bytes().to_vec();
            msg.extend_from_slice(&shared.id.to_le_bytes());
            msg.extend(batch.job_text(index));
            self.world.process_at_rank(r).send_with_tag(&msg[..], JOB);
            let since = Instant::now();
            let o = Out {
                rank: r,
                since,
                batch,
                index,
            };
            self.out.insert(self.ticket, o);
            self.ticket += 1;
            *self.busy.get_mut(&r).expect("a serving rank") += 1;
            moved = true;
        }
        moved
    }

    /// Aborts the run, naming the rank, if a job has been out longer than the timeout.
    fn abort_if_overdue(&self) {
        if let Some(o) = self.out.values().find(|o| o.since.elapsed() > self.timeout) {
            let why = format!(
                "rank {} has not answered for {} s ({})",
                o.rank,
                self.timeout.as_secs(),
                o.batch.describe(o.index)
            );
            fail(&self.world, &why);
        }
    }
}

/// What a panic said.
fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".into())
}

/// The little-endian u64 a message starts with, and the rest.
fn split_u64(text: &[u8]) -> (u64, &[u8]) {
    let (head, rest) = text.split_at(8.min(text.len()));
    let mut b = [0u8; 8];
    b[..head.len()].copy_from_slice(head);
    (u64::from_le_bytes(b), rest)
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

/// Sends a file to rank `r`, or aborts the run when `r` has not taken it in `timeout`.
fn send_within(world: &SimpleCommunicator, r: Rank, text: &[u8], timeout: Duration) {
    let since = Instant::now();
    scope(|s| {
        let mut req = world
            .process_at_rank(r)
            .immediate_send_with_tag(s, text, FILE);
        loop {
            match req.test() {
                Ok(_) => return,
                Err(pending) => req = pending,
            }
            if since.elapsed() > timeout {
                fail(
                    world,
                    &format!("rank {r} has not taken a file for {} s", timeout.as_secs()),
                );
            }
            std::thread::sleep(POLL);
        }
    });
}

/// A serving rank's loop: jobs in, on its own threads, answers out, until rank 0 says stop.
fn serve(world: &SimpleCommunicator, threads: Option<usize>, answer: Answer) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .expect("a thread pool");
    let root = world.process_at_rank(0);
    let ready = serde_json::to_vec(&pool.current_num_threads()).expect("serialise");
    root.send_with_tag(&ready[..], READY);
    let (tx, rx) = std::sync::mpsc::channel::<(Tag, Vec<u8>)>();
    // Each file's kind and text, by id.
    let mut files: HashMap<u64, (u8, Arc<Vec<u8>>)> = HashMap::new();
    loop {
        let mut moved = false;
        if let Some(probed) = root.immediate_matched_probe() {
            let (text, status) = probed.matched_receive_vec::<u8>();
            moved = true;
            match status.tag() {
                STOP => return,
                FILE => {
                    let (id, rest) = split_u64(&text);
                    if let Some((&kind, body)) = rest.split_first() {
                        files.insert(id, (kind, Arc::new(body.to_vec())));
                    }
                }
                JOB => {
                    let (ticket, rest) = split_u64(&text);
                    let (id, job) = split_u64(rest);
                    let (job, tx) = (job.to_vec(), tx.clone());
                    let file = files.get(&id).cloned();
                    pool.spawn(move || {
                        let mut msg = ticket.to_le_bytes().to_vec();
                        let result = match file {
                            Some((kind, text)) => {
                                std::panic::catch_unwind(|| answer(kind, &text, &job))
                                    .unwrap_or_else(|p| {
                                        Err(format!("panicked: {}", panic_text(&*p)))
                                    })
                            }
                            None => Err(format!("no file {id}")),
                        };
                        let tag = match result {
                            Ok(a) => {
                                msg.extend(a);
                                ANSWER
                            }
                            Err(why) => {
                                msg.extend(why.into_bytes());
                                FAULT
                            }
                        };
                        tx.send((tag, msg)).ok();
                    });
                }
                _ => {}
            }
        }
        while let Ok((tag, msg)) = rx.try_recv() {
            root.send_with_tag(&msg[..], tag);
            moved = true;
        }
        if !moved {
            std::thread::sleep(POLL);
        }
    }
}
