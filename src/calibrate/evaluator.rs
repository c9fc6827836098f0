//! Evaluations of the targets' tests at given parameters: cached per (parameters, test, seed,
//! simulator version), logged one line per test result to `evaluations.jsonl` (fsync'd, so a killed
//! run loses at most the evaluation in flight), and run side by side (`farm`).

use super::cache_key::CacheKey;
use super::job::{run_tests, Job, TestRecord};
use crate::lab::TestKind;
use crate::targets::misfit::{residual, Residual, TestProperties};
use crate::targets::{tests_of, Target, Targets};
use indicatif::ProgressBar;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Significant digits of a parameter value as it is simulated and cached. The optimisers'
/// unit-cube round trips move a value by an ulp or two, and a grain model's cracking is
/// chaotic enough that such a move changes its properties (E by 0.1 %) and misses the cache:
/// the same point simulated twice, with two answers.
const SIGNIFICANT_DIGITS: usize = 12;

/// `params` rounded to [`SIGNIFICANT_DIGITS`].
fn canonical(params: &[f64]) -> Vec<f64> {
    params
        .iter()
        .map(|v| {
            format!("{v:.*e}", SIGNIFICANT_DIGITS - 1)
                .parse()
                .unwrap_or(*v)
        })
        .collect()
}

pub struct Evaluator<'a> {
    pub targets: &'a Targets,
    cache: Mutex<HashMap<CacheKey, TestRecord>>,
    /// Keys of the results served in this process, in whatever order: the points this run
    /// has asked for, whether simulated now or found in the log of an earlier process.
    served: Mutex<HashSet<CacheKey>>,
    log: Option<Mutex<Checkpoint>>,
    /// Simulations actually run (cache misses).
    runs: AtomicUsize,
    /// (stage, misfit of the stage's targets) of every evaluation, in the optimiser's order.
    pub history: Mutex<Vec<(String, f64)>>,
    /// Shows evaluations done, the stage, its best misfit and its targets within tolerance;
    /// hidden unless a caller sets a visible one.
    pub progress: ProgressBar,
    best: Mutex<(String, f64)>,
}

/// The log a run resumes from, and the first write to it that failed.
struct Checkpoint {
    path: PathBuf,
    file: std::fs::File,
    failed: Option<std::io::Error>,
}

impl Checkpoint {
    /// Appends one result and syncs it. A failure is said at once (the run goes on: its
    /// results are still written at the end) and kept for the caller to report.
    fn append(&mut self, line: &str) {
        if let Err(e) = writeln!(self.file, "{line}").and_then(|_| self.file.sync_data()) {
            if self.failed.is_none() {
                eprintln!(
                    "warning: {}: {e}: results from here on are not checkpointed, so a killed run would repeat them",
                    self.path.display()
                );
                self.failed = Some(e);
            }
        }
    }
}

impl<'a> Evaluator<'a> {
    /// An evaluator logging to `log` (appending), its cache filled from `previous`.
    pub fn new(
        targets: &'a Targets,
        log: Option<&Path>,
        previous: Vec<TestRecord>,
    ) -> crate::error::Result<Self> {
        let file = match log {
            Some(p) => Some(Mutex::new(Checkpoint {
                path: p.to_path_buf(),
                file: std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)
                    .map_err(|e| crate::error::Error::io(p, e))?,
                failed: None,
            })),
            None => None,
        };
        Ok(Self {
            targets,
            cache: Mutex::new(previous.into_iter().map(|r| (r.key.clone(), r)).collect()),
            served: Mutex::new(HashSet::new()),
            log: file,
            runs: AtomicUsize::new(0),
            history: Mutex::new(Vec::new()),
            progress: ProgressBar::hidden(),
            best: Mutex::new((String::new(), f64::INFINITY)),
        })
    }

    /// The first failed write to the log, as an error naming it.
    pub fn checkpoint_error(&self) -> Option<crate::error::Error> {
        let mut log = self.log.as_ref()?.lock().expect("log lock");
        let path = log.path.clone();
        log.failed.take().map(|e| crate::error::Error::io(&path, e))
    }

    /// Properties of `tests` at full parameter vector `params`, simulating what the cache
    /// lacks (side by side).
    pub fn properties(&self, params: &[f64], tests: &[TestKind]) -> TestProperties {
        self.properties_on(params, tests, self.targets.seed)
    }

    /// [`Evaluator::properties`] on the specimens of another `seed`.
    pub fn properties_on(&self, params: &[f64], tests: &[TestKind], seed: u64) -> TestProperties {
        self.properties_of(&[(params, tests, seed)]).remove(0)
    }

    /// The properties of each request's tests at its parameters on its seed, simulating
    /// what the cache lacks of all of them in one batch (longest first).
    pub fn properties_of(&self, requests: &[(&[f64], &[TestKind], u64)]) -> Vec<TestProperties> {
        self.simulate(requests);
        let cache = self.cache.lock().expect("cache lock");
        let mut served = self.served.lock().expect("served lock");
        requests
            .iter()
            .map(|&(params, tests, seed)| {
                let params = &canonical(params);
                tests
                    .iter()
                    .map(|&t| {
                        let k = CacheKey::new(&self.targets.parameters, params, t, seed);
                        let props = cache[&k].properties.clone();
                        served.insert(k);
                        (t, props)
                    })
                    .collect()
            })
            .collect()
    }

    /// Simulates what the cache lacks of each request's tests at its parameters on its
    /// seed, all in one batch, and caches and logs the results in the requests' order.
    fn simulate(&self, requests: &[(&[f64], &[TestKind], u64)]) {
        let wholes: Vec<Job> = {
            let cache = self.cache.lock().expect("cache lock");
            let mut asked = HashSet::new();
            requests
                .iter()
                .flat_map(|&(params, tests, seed)| {
                    let params = canonical(params);
                    tests.iter().map(move |&test| Job {
                        params: params.clone(),
                        test,
                        seed,
                        part: None,
                    })
                })
                .filter(|j| {
                    let key = j.key(&self.targets.parameters);
                    !cache.contains_key(&key) && asked.insert(key)
                })
                .collect()
        };
        let fresh = run_tests(self.targets, &wholes);
        let mut cache = self.cache.lock().expect("cache lock");
        self.runs.fetch_add(fresh.len(), Ordering::Relaxed);
        for r in fresh {
            if let Some(log) = &self.log {
                // One line per result, synced: the log is the run's checkpoint.
                let line = serde_json::to_string(&r).expect("records serialise");
                log.lock().expect("log lock").append(&line);
            }
            cache.insert(r.key.clone(), r);
        }
    }

    /// Simulations this process has run (cache misses).
    pub fn simulations_run(&self) -> usize {
        self.runs.load(Ordering::Relaxed)
    }

    /// The wall times of every simulation in the cache added up.
    pub fn simulation_walls(&self) -> f64 {
        let cache = self.cache.lock().expect("cache lock");
        cache.values().map(|r| r.wall_s).sum()
    }

    /// The wall time the simulation of `test` at `params` on `seed` took, where the cache
    /// holds it.
    pub fn wall(&self, params: &[f64], test: TestKind, seed: u64) -> Option<f64> {
        let key = CacheKey::new(&self.targets.parameters, &canonical(params), test, seed);
        let cache = self.cache.lock().expect("cache lock");
        cache.get(&key).map(|r| r.wall_s)
    }

    /// Every base-model parameter point served so far on `seed`, its parameters and the
    /// properties of each test served there, in the order of their keys. Only what this run has asked for: a
    /// resumed run's log may hold points its earlier process reached beyond where the
    /// replay now stands, and an uninterrupted run would not see those yet.
    pub fn points(&self, seed: u64) -> Vec<(Vec<f64>, TestProperties)> {
        let mut points: BTreeMap<Vec<u64>, (Vec<f64>, TestProperties)> = BTreeMap::new();
        let cache = self.cache.lock().expect("cache lock");
        let served = self.served.lock().expect("served lock");
        for r in served
            .iter()
            .filter_map(|k| cache.get(k))
            .filter(|r| r.failure.is_none() && r.key.seed == seed)
        {
            if let Some(base) = r.key.base_point() {
                points
                    .entry(base)
                    .or_insert_with(|| (r.params.clone(), TestProperties::new()))
                    .1
                    .insert(r.test, r.properties.clone());
            }
        }
        points.into_values().collect()
    }

    /// Misfit of `targets` (a subset of the file's) at `params`, always finite, and how many
    /// of them are within tolerance. Not recorded in the history.
    pub fn score(&self, params: &[f64], targets: &[&Target]) -> (f64, usize) {
        scored(&self.residuals(params, targets))
    }

    /// The residuals of `targets` (a subset of the file's) at `params`. Not recorded.
    pub fn residuals(&self, params: &[f64], targets: &[&Target]) -> Vec<Residual> {
        let tests = tests_of(targets.iter().copied());
        let props = self.properties(params, &tests);
        targets.iter().map(|t| residual(t, &props)).collect()
    }

    /// Misfit of `targets` at `params`, recorded as one evaluation of `stage`.
    pub fn misfit(&self, params: &[f64], targets: &[&Target], stage: &str) -> f64 {
        let (m, within) = self.score(params, targets);
        self.record(stage, m, within, targets.len());
        m
    }

    /// Misfits at several points, evaluated side by side and recorded in the points' order
    /// (so the history does not depend on the thread count).
    pub fn misfits(&self, points: &[Vec<f64>], targets: &[&Target], stage: &str) -> Vec<f64> {
        let tests = tests_of(targets.iter().copied());
        let seed = self.targets.seed;
        let requests: Vec<_> = points.iter().map(|p| (&p[..], &tests[..], seed)).collect();
        self.properties_of(&requests)
            .iter()
            .map(|props| {
                scored(
                    &targets
                        .iter()
                        .map(|t| residual(t, props))
                        .collect::<Vec<_>>(),
                )
            })
            .map(|(m, within)| {
                self.record(stage, m, within, targets.len());
                m
            })
            .collect()
    }

    /// Counts one evaluation of `stage` with misfit `m` and `within` of `of` targets met.
    pub fn record(&self, stage: &str, m: f64, within: usize, of: usize) {
        self.history
            .lock()
            .expect("history lock")
            .push((stage.to_string(), m));
        let mut best = self.best.lock().expect("best lock");
        if best.0 != stage || m < best.1 {
            *best = (stage.to_string(), m);
            self.progress.set_message(format!(
                "{stage}: best misfit {m:.3}, {within}/{of} targets within"
            ));
        }
        self.progress.inc(1);
    }
}

/// The misfit of residuals `res` and how many of them are within tolerance.
fn scored(res: &[Residual]) -> (f64, usize) {
    let within = res.iter().filter(|r| r.within).count();
    (crate::targets::misfit::misfit(res), within)
}

/// Reads an evaluation log, keeping every complete line: a line cut short by a kill is
/// dropped (and reported), as is anything after it.
pub fn read_log(path: &Path) -> (Vec<TestRecord>, Option<String>) {
    let Ok(text) = std::fs::read_to_string(path) else {
        return (Vec::new(), None);
    };
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        match serde_json::from_str::<TestRecord>(line) {
            Ok(r) => out.push(r),
            Err(e) => {
                return (
                    out,
                    Some(format!(
                        "{}: line {} unreadable ({e}); resuming from the {} records before it",
                        path.display(),
                        i + 1,
                        i
                    )),
                );
            }
        }
    }
    (out, None)
}

/// Where a run's evaluation log lives.
pub fn log_path(run: &Path) -> PathBuf {
    run.join("evaluations.jsonl")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_an_ulp_apart_are_one_point() {
        let (a, b) = (6.154249379260693, 6.15424937926069);
        assert_ne!(a, b);
        assert_eq!(canonical(&[a]), canonical(&[b]));
        // Twelve digits kept: a step of one part in 10¹¹ is still a step.
        let moved = a * (1.0 + 1e-11);
        assert_ne!(canonical(&[a]), canonical(&[moved]));
        assert!((canonical(&[a])[0] / a - 1.0).abs() < 1e-12);
        assert_eq!(canonical(&[0.0, 50.0]), vec![0.0, 50.0]);
    }

    #[test]
    fn a_failed_checkpoint_write_is_an_error() {
        // /dev/full opens for appending and refuses every write.
        let targets = Targets::from_file(Path::new("tests/data/synthetic-ucs.json")).unwrap();
        let eval = Evaluator::new(&targets, Some(Path::new("/dev/full")), vec![]).unwrap();
        let params: Vec<f64> = targets.parameters.iter().map(|p| p.initial).collect();
        let props = eval.properties(&params, &[TestKind::Brazilian]);
        assert!(
            props[&TestKind::Brazilian].contains_key("Ti_MPa"),
            "the run goes on"
        );
        let e = eval.checkpoint_error().expect("the failure is kept");
        assert!(e.to_string().starts_with("/dev/full: "), "{e}");
        assert!(eval.checkpoint_error().is_none(), "reported once");
    }

    /// One batch: a point asked twice is simulated once, and the log holds the results in
    /// the requests' order on two threads as on one.
    #[test]
    fn a_batch_simulates_each_point_once_and_logs_in_the_requests_order() {
        let targets = Targets::from_file(Path::new("tests/data/synthetic-ucs.json")).unwrap();
        let base: Vec<f64> = targets.parameters.iter().map(|p| p.initial).collect();
        let points: Vec<Vec<f64>> = [1.0, 0.9, 1.1, 0.9]
            .iter()
            .map(|f| base.iter().map(|v| v * f).collect())
            .collect();
        let tests = [TestKind::Brazilian];
        let dir = std::env::temp_dir().join(format!("gbm-batch-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for threads in [1, 2] {
            let path = dir.join(format!("{threads}.jsonl"));
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let eval = Evaluator::new(&targets, Some(&path), vec![]).unwrap();
            let requests: Vec<_> = points.iter().map(|p| (&p[..], &tests[..], 1)).collect();
            pool.install(|| eval.properties_of(&requests));
            assert_eq!(eval.simulations_run(), 3);
            let params: Vec<Vec<f64>> = read_log(&path).0.into_iter().map(|r| r.params).collect();
            assert_eq!(
                params,
                points[..3].iter().map(|p| canonical(p)).collect::<Vec<_>>()
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_log_gives_back_every_result_bit_for_bit() {
        // A resumed run must end exactly as an uninterrupted one, so the values it reads from
        // the log must be the ones simulated. serde_json's default float parser is off by an
        // ulp for some of these (a resumed LdB run ended 4·10⁻¹⁶ off in its misfit).
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let properties: BTreeMap<String, f64> = (0..20_000)
            .map(|i| (format!("p{i}"), rng.random_range(1e-3..1e3)))
            .collect();
        let record = TestRecord {
            key: CacheKey::new(&[], &[], TestKind::Ucs, 1),
            test: TestKind::Ucs,
            params: vec![],
            properties: properties.clone(),
            wall_s: 0.0,
            failure: None,
        };
        let dir = std::env::temp_dir().join(format!("gbm-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = log_path(&dir);
        // A property the test could not measure is NaN: written as null, read back as NaN.
        let unmeasured = TestRecord {
            properties: BTreeMap::from([("CI_MPa".to_string(), f64::NAN)]),
            ..record.clone()
        };
        let lines = [&unmeasured, &record].map(|r| serde_json::to_string(r).unwrap() + "\n");
        std::fs::write(&path, lines.concat()).unwrap();
        let (mut back, problem) = read_log(&path);
        std::fs::remove_dir_all(&dir).ok();
        assert!(problem.is_none(), "{problem:?}");
        assert!(back.remove(0).properties["CI_MPa"].is_nan());
        let off = properties
            .iter()
            .filter(|(k, v)| back[0].properties[*k].to_bits() != v.to_bits())
            .count();
        assert_eq!(off, 0, "{off} of {} values changed", properties.len());
    }
}
