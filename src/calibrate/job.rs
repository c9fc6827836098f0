//! One simulation of a calibration — a test of the targets file at one parameter vector on
//! one specimen seed — and its result, the record the evaluation log keeps. Jobs are
//! independent of one another, so a batch of them may run anywhere (`farm`).

use super::cache_key::CacheKey;
use crate::farm::{self, Work};
use crate::lab::{LabSetup, TestKind};
use crate::targets::curves::CurvePoint;
use crate::targets::simulate::{join_parts, parts, run_part, run_test};
use crate::targets::space::setup_for;
use crate::targets::{Parameter, Targets};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The calibration's kind of work for the farm: jobs on a targets file, answered by records.
pub struct Tests;

impl Work for Tests {
    const KIND: u8 = 0;
    type File = Targets;
    type Job = Job;
    type Answer = TestRecord;

    /// The file with each point target's place on its curve, which the targets format
    /// itself does not carry (a file's curves expand into point targets on reading).
    fn write_file(targets: &Targets) -> Vec<u8> {
        let points: Vec<&Option<CurvePoint>> = targets.targets.iter().map(|t| &t.curve).collect();
        serde_json::to_vec(&(targets, points)).expect("targets serialise")
    }

    fn read_file(text: &[u8]) -> Result<Targets, serde_json::Error> {
        let (mut targets, points): (Targets, Vec<Option<CurvePoint>>) =
            serde_json::from_slice(text)?;
        for (t, p) in targets.targets.iter_mut().zip(points) {
            t.curve = p;
        }
        Ok(targets)
    }

    fn run(targets: &Targets, job: &Job) -> TestRecord {
        job.run(targets)
    }

    fn describe(job: &Job) -> String {
        format!("the {} test on seed {}", job.test, job.seed)
    }
}

/// One test at one (canonical) parameter vector on the specimens of one seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// As their bits between ranks: exact, and a NaN the optimiser might ask for travels
    /// (JSON has no NaN).
    #[serde(with = "bits")]
    pub params: Vec<f64>,
    pub test: TestKind,
    pub seed: u64,
    /// One independent part of the test ([`crate::targets::simulate::parts`]), or the whole.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part: Option<usize>,
}

mod bits {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        v.iter()
            .map(|x| x.to_bits())
            .collect::<Vec<u64>>()
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<u64>::deserialize(d)?
            .into_iter()
            .map(f64::from_bits)
            .collect())
    }
}

impl Job {
    /// Simulates the job on `targets`' tests and parameter space.
    pub fn run(&self, targets: &Targets) -> TestRecord {
        let setup = LabSetup {
            seed: self.seed,
            ..setup_for(targets, &self.params)
        };
        let start = std::time::Instant::now();
        let result = match self.part {
            Some(k) => run_part(targets, &setup, self.test, k),
            None => run_test(targets, &setup, self.test),
        };
        let (properties, failure) = match result {
            Ok(p) => (p, None),
            Err(e) => (BTreeMap::new(), Some(e)),
        };
        TestRecord {
            key: self.key(&targets.parameters),
            test: self.test,
            params: self.params.clone(),
            properties,
            wall_s: start.elapsed().as_secs_f64(),
            failure,
        }
    }

    /// The jobs the test runs as: its independent parts, or itself.
    pub fn split(self, targets: &Targets) -> Vec<Job> {
        match parts(targets, self.test) {
            n if n > 1 => (0..n)
                .map(|k| Job {
                    part: Some(k),
                    ..self.clone()
                })
                .collect(),
            _ => vec![self],
        }
    }

    /// The whole test's record from the records of the parts [`Job::split`] made of it.
    pub fn join(&self, targets: &Targets, parts: Vec<TestRecord>) -> TestRecord {
        let failure = parts.iter().find_map(|r| r.failure.clone());
        let properties = match failure {
            Some(_) => BTreeMap::new(),
            None => {
                let props: Vec<BTreeMap<String, f64>> =
                    parts.iter().map(|r| r.properties.clone()).collect();
                join_parts(targets, self.test, &props)
            }
        };
        TestRecord {
            key: self.key(&targets.parameters),
            test: self.test,
            params: self.params.clone(),
            properties,
            wall_s: parts.iter().map(|r| r.wall_s).sum(),
            failure,
        }
    }

    /// Where the job comes in a batch run longest first, as far as its test tells (the farm
    /// starts a batch's jobs in order): the permeability test (a biaxial test with a flow
    /// solve at every stage), then the biaxial ones (the higher σ3, the longer to the peak),
    /// the UCS test, the discs, the hydrostatic tests (nothing breaks).
    fn start_rank(&self, targets: &Targets) -> (u8, std::cmp::Reverse<u64>) {
        let sigma3 = targets
            .tests
            .get(&self.test)
            .map(|t| t.conditions().sigma3)
            .unwrap_or_default();
        let confinement = match (self.test, self.part) {
            (TestKind::Envelope, Some(k)) => crate::lab::biaxial::envelope_series(&sigma3)
                .get(k)
                .copied()
                .unwrap_or(0.0),
            _ => sigma3.first().copied().unwrap_or(0.0),
        };
        let kind = match self.test {
            TestKind::Permeability => 0,
            TestKind::Biaxial | TestKind::Envelope => 1,
            TestKind::Ucs => 2,
            TestKind::Brazilian | TestKind::CscbdI | TestKind::CscbdII => 3,
            TestKind::Undrained
            | TestKind::Drained
            | TestKind::Unjacketed
            | TestKind::Poroelastic => 4,
        };
        // σ3 ≥ 0 is validated, so its bits order as its values.
        (kind, std::cmp::Reverse(confinement.max(0.0).to_bits()))
    }

    /// The job's cache key in parameter space `space`.
    pub fn key(&self, space: &[Parameter]) -> CacheKey {
        CacheKey::new(space, &self.params, self.test, self.seed)
    }
}

/// The records of the whole tests `wholes`, each run as its independent parts, all side by
/// side longest first, then joined; in `wholes`' order.
pub fn run_tests(targets: &Targets, wholes: &[Job]) -> Vec<TestRecord> {
    let split: Vec<Vec<Job>> = wholes.iter().map(|j| j.clone().split(targets)).collect();
    let mut jobs: Vec<(usize, Job)> = split.iter().flatten().cloned().enumerate().collect();
    jobs.sort_by_cached_key(|(i, j)| (j.start_rank(targets), *i));
    let ordered: Vec<Job> = jobs.iter().map(|(_, j)| j.clone()).collect();
    let mut answers: Vec<(usize, TestRecord)> = jobs
        .iter()
        .map(|(i, _)| *i)
        .zip(farm::run::<Tests>(targets, &ordered))
        .collect();
    answers.sort_by_key(|(i, _)| *i);
    let mut records = answers.into_iter().map(|(_, r)| r);
    wholes
        .iter()
        .zip(&split)
        .map(|(whole, parts)| {
            let mut rs: Vec<TestRecord> = records.by_ref().take(parts.len()).collect();
            match parts.len() {
                1 => rs.remove(0),
                _ => whole.join(targets, rs),
            }
        })
        .collect()
}

/// Wall time of one full evaluation of a targets file: every test at the file's initial
/// parameters, as the calibration runs them ([`run_tests`], on the current thread pool).
#[derive(Clone, Debug, Serialize)]
pub struct EvaluationCost {
    pub threads: usize,
    pub wall_s: f64,
    /// Each test's own wall time, its parts' added up (they overlap).
    pub tests: BTreeMap<TestKind, f64>,
}

pub fn evaluation_cost(targets: &Targets) -> EvaluationCost {
    let params: Vec<f64> = targets.parameters.iter().map(|p| p.initial).collect();
    let wholes: Vec<Job> = targets
        .tests
        .keys()
        .map(|&test| Job {
            params: params.clone(),
            test,
            seed: targets.seed,
            part: None,
        })
        .collect();
    let start = std::time::Instant::now();
    // A failed test costs what it took; its reason is the evaluator's business.
    let records = run_tests(targets, &wholes);
    EvaluationCost {
        threads: rayon::current_num_threads(),
        wall_s: start.elapsed().as_secs_f64(),
        tests: records.iter().map(|r| (r.test, r.wall_s)).collect(),
    }
}

/// One test's result at one parameter vector: a line of the evaluation log.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TestRecord {
    pub key: CacheKey,
    pub test: TestKind,
    pub params: Vec<f64>,
    /// A property the test could not measure (CI without enough tensile cracks) is NaN,
    /// which JSON writes as null: it is read back as NaN, or a resumed log would end there.
    #[serde(deserialize_with = "crate::output::json::non_finite::nan_map")]
    pub properties: BTreeMap<String, f64>,
    pub wall_s: f64,
    /// Set when the simulation failed (its properties are then empty).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An envelope run as its independent parts, then joined, is the envelope run whole.
    #[test]
    fn a_test_split_into_its_parts_and_joined_is_the_whole() {
        let targets: Targets = serde_json::from_str(
            r#"{"material": "m", "grain_size_mm": 8.0,
                "tests": {"envelope": {"sigma3_mpa": [5.0, 10.0, 20.0]}},
                "targets": [{"name": "q", "test": "envelope", "property": "q", "value": 10.0,
                             "tol": 1.0, "unit": "-", "source": "s"}],
                "parameters": [{"name": "contact.tensile_mpa", "initial": 18.0,
                                "bounds": [5.0, 30.0]}]}"#,
        )
        .unwrap();
        let job = Job {
            params: vec![18.0],
            test: TestKind::Envelope,
            seed: 1,
            part: None,
        };
        let parts = job.clone().split(&targets);
        assert_eq!(parts.len(), 3);
        let joined = job.join(&targets, parts.iter().map(|p| p.run(&targets)).collect());
        let whole = job.run(&targets);
        assert!(whole.failure.is_none() && whole.properties.contains_key("q"));
        assert_eq!(joined.properties, whole.properties);
        assert_eq!(joined.key, whole.key);
    }

    /// A batch starts with the permeability test, then the envelope from its highest σ3
    /// down, and ends with the hydrostatic tests.
    #[test]
    fn a_batch_runs_its_longest_jobs_first() {
        let targets = Targets::from_file(std::path::Path::new("targets/ldb.json")).unwrap();
        let jobs: Vec<Job> = targets
            .tests
            .keys()
            .flat_map(|&test| {
                Job {
                    params: vec![],
                    test,
                    seed: 1,
                    part: None,
                }
                .split(&targets)
            })
            .collect();
        let mut order = jobs.clone();
        order.sort_by_key(|j| j.start_rank(&targets));
        let named: Vec<(TestKind, Option<usize>)> =
            order.iter().map(|j| (j.test, j.part)).collect();
        assert_eq!(named[0], (TestKind::Permeability, None));
        assert_eq!(
            &named[1..4],
            &[
                (TestKind::Envelope, Some(2)),
                (TestKind::Envelope, Some(1)),
                (TestKind::Envelope, Some(0))
            ]
        );
        assert_eq!(named[4], (TestKind::Ucs, None));
        assert_eq!(named.last(), Some(&(TestKind::Poroelastic, None)));
    }

    #[test]
    fn a_job_travels_exactly_even_with_a_nan() {
        let job = Job {
            params: vec![0.1 + 0.2, f64::MIN_POSITIVE / 3.0, f64::NAN, -0.0],
            test: TestKind::Ucs,
            seed: 7,
            part: None,
        };
        let back: Job = serde_json::from_slice(&serde_json::to_vec(&job).unwrap()).unwrap();
        let bits = |j: &Job| j.params.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&job));
        assert_eq!((back.test, back.seed), (job.test, job.seed));
    }
}
