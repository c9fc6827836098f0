//! Under `mpirun` (feature `mpi`): a calibration, synthetic recordings and a fit to their
//! curves, spread over three ranks, end bit-identical to one process; a rank that hangs or dies stops the run with a message naming it, and the
//! run resumes from its log on another number of ranks to the same result.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

const SYNTHETIC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/synthetic-ucs.json");
const BIN: &str = env!("CARGO_BIN_EXE_calibrate");

/// One short calibration; `--threads 1` so that three ranks fit this machine's two cores.
const RUN: [&str; 10] = [
    "--targets",
    SYNTHETIC,
    "--run",
    "r",
    "--max-evals",
    "12",
    "--threads",
    "1",
    "--no-diagnose",
    "--quiet",
];

/// The ranks of one test at a time: they share the machine's cores.
static MACHINE: Mutex<()> = Mutex::new(());

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gbm-mpi-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mpirun(cwd: &Path, ranks: usize, args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c.current_dir(cwd)
        .args(["--allow-run-as-root", "--oversubscribe", "-n"])
        .arg(ranks.to_string())
        .arg(BIN)
        .args(args);
    c
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// best.json without what legitimately differs between runs (wall time and pace,
/// simulations run by this process rather than found in the log).
fn best(run: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(run.join("best.json")).expect("best.json written");
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("wall_s");
    o.remove("pace_s");
    o.remove("simulations_run");
    v
}

/// The same calibration in one process, without mpirun.
fn one_process() -> &'static serde_json::Value {
    static BEST: OnceLock<serde_json::Value> = OnceLock::new();
    BEST.get_or_init(|| {
        let cwd = scratch("one");
        ok(Command::new(BIN)
            .current_dir(&cwd)
            .args(RUN)
            .output()
            .unwrap());
        let b = best(&cwd.join("runs/r"));
        std::fs::remove_dir_all(&cwd).ok();
        b
    })
}

/// The pid of the process of `rank` under the mpirun `child`, once it has started.
fn rank_pid(child: &Child, rank: usize) -> u32 {
    let start = Instant::now();
    loop {
        let children = std::fs::read_to_string(format!("/proc/{0}/task/{0}/children", child.id()))
            .unwrap_or_default();
        for pid in children.split_whitespace() {
            let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
            let want = format!("OMPI_COMM_WORLD_RANK={rank}");
            if env.split(|b| *b == 0).any(|v| v == want.as_bytes()) {
                return pid.parse().unwrap();
            }
        }
        assert!(start.elapsed().as_secs() < 60, "rank {rank} starts");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits until the run in `cwd` has logged `n` results.
fn wait_for_results(cwd: &Path, n: usize) {
    let log = cwd.join("runs/r/evaluations.jsonl");
    let start = Instant::now();
    while std::fs::read_to_string(&log).map_or(0, |t| t.lines().count()) < n {
        assert!(start.elapsed().as_secs() < 120, "the run makes progress");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Runs `args` on three ranks, sends `sig` to `rank` once a few results are logged, and
/// insists that the run stopped: what it said (stderr, then stdout) and the rank's pid.
fn signalled(cwd: &Path, args: &[&str], rank: usize, sig: &str) -> (String, u32) {
    let child = mpirun(cwd, 3, args)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = rank_pid(&child, rank);
    wait_for_results(cwd, 4);
    signal(pid, sig);
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success(), "the run stops");
    let said =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    (said, pid)
}

fn signal(pid: u32, sig: &str) {
    assert!(Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap()
        .success());
}

#[test]
fn three_ranks_end_bit_identical_to_one_process() {
    let reference = one_process();
    let _machine = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let cwd = scratch("three");
    ok(mpirun(&cwd, 3, &RUN).output().unwrap());
    assert_eq!(&best(&cwd.join("runs/r")), reference);
    std::fs::remove_dir_all(&cwd).ok();
}

/// Synthetic recordings (curves among them), then a short calibration against them on two
/// threads per process: jobs with inner parallel work (the poroelastic test's three paths)
/// and curve targets, which the targets format alone does not carry to a rank.
#[test]
fn recordings_and_a_fit_to_their_curves_on_three_ranks_match_one_process() {
    let _machine = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let cwd = scratch("synth");
    let synth = |out: &str| -> Vec<String> {
        let tests = "ucs,brazilian,poroelastic";
        ["synth", "--grain-size", "6", "--tests", tests, "--out", out]
            .map(String::from)
            .to_vec()
    };
    ok(Command::new(BIN)
        .current_dir(&cwd)
        .args(synth("one.json"))
        .output()
        .unwrap());
    let three = synth("three.json");
    let three: Vec<&str> = three.iter().map(String::as_str).collect();
    ok(mpirun(&cwd, 3, &three).output().unwrap());
    let read = |f: &str| std::fs::read_to_string(cwd.join(f)).unwrap();
    assert_eq!(read("one.json"), read("three.json"));
    assert!(
        read("one.json").contains("\"curves\""),
        "the recordings have curves"
    );
    let fit = |run: &'static str| {
        let r = ["--targets", "one.json", "--run", run, "--max-evals", "4"];
        [&r[..], &["--threads", "2", "--no-diagnose", "--quiet"]].concat()
    };
    ok(Command::new(BIN)
        .current_dir(&cwd)
        .args(fit("one"))
        .output()
        .unwrap());
    ok(mpirun(&cwd, 3, &fit("three")).output().unwrap());
    assert_eq!(best(&cwd.join("runs/one")), best(&cwd.join("runs/three")));
    std::fs::remove_dir_all(&cwd).ok();
}

#[test]
fn a_hung_rank_is_named_and_the_run_resumes_on_two_ranks_to_the_same_result() {
    let reference = one_process();
    let _machine = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let cwd = scratch("hung");
    let mut args = RUN.to_vec();
    args.extend(["--rank-timeout", "5"]);
    let (said, pid) = signalled(&cwd, &args, 2, "-STOP");
    assert!(
        said.contains("rank 2 has not"),
        "the hung rank is named: {said}"
    );
    signal(pid, "-KILL");
    assert!(
        !cwd.join("runs/r/best.json").exists(),
        "stopped before the end"
    );
    ok(mpirun(
        &cwd,
        2,
        &["--resume", "runs/r", "--threads", "1", "--quiet"],
    )
    .output()
    .unwrap());
    assert_eq!(&best(&cwd.join("runs/r")), reference);
    std::fs::remove_dir_all(&cwd).ok();
}

#[test]
fn a_killed_rank_stops_the_run_and_one_process_resumes_to_the_same_result() {
    let reference = one_process();
    let _machine = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let cwd = scratch("killed");
    let (said, _) = signalled(&cwd, &RUN, 1, "-KILL");
    assert!(said.contains("rank 1"), "the dead rank is named: {said}");
    ok(Command::new(BIN)
        .current_dir(&cwd)
        .args(["--resume", "runs/r", "--quiet"])
        .output()
        .unwrap());
    assert_eq!(&best(&cwd.join("runs/r")), reference);
    std::fs::remove_dir_all(&cwd).ok();
}
