//! One simulation of a calibration — a test of the targets file at one parameter vector on
//! one specimen seed — and its result, the record the evaluation log keeps. Jobs are
//! independent of one another, so a batch of them may run anywhere (`farm`).

use crate::farm::Work;
use crate::lab::LabSetup;
use crate::targets::curves::CurvePoint;
use crate::targets::misfit::{run_test, setup_for};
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
    pub test: String,
    pub seed: u64,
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
        let (properties, failure) = match run_test(targets, &setup, &self.test) {
            Ok(p) => (p, None),
            Err(e) => (BTreeMap::new(), Some(e)),
        };
        TestRecord {
            key: self.key(&targets.parameters),
            test: self.test.clone(),
            params: self.params.clone(),
            properties,
            wall_s: start.elapsed().as_secs_f64(),
            failure,
        }
    }

    /// The job's cache key in parameter space `space`.
    pub fn key(&self, space: &[Parameter]) -> String {
        key(space, &self.params, &self.test, self.seed)
    }
}

/// One test's result at one parameter vector: a line of the evaluation log.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TestRecord {
    pub key: String,
    pub test: String,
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

/// Cache key: the exact bits of the parameters, the test, the seed and the code version.
/// Mechanism parameters (`physics.*`) enter by name and only when on, so the base model
/// has one key whichever mechanisms a parameter space lists (the diagnosis extends the
/// calibration's space and reuses its simulations).
pub fn key(space: &[Parameter], params: &[f64], test: &str, seed: u64) -> String {
    let bits: Vec<String> = space
        .iter()
        .zip(params)
        .filter_map(|(p, v)| {
            let b = format!("{:016x}", v.to_bits());
            match p.name.strip_prefix("physics.") {
                Some(_) if *v == 0.0 => None,
                Some(m) => Some(format!("{m}={b}")),
                None => Some(b),
            }
        })
        .collect();
    format!(
        "{}|{test}|{seed}|{}",
        bits.join(","),
        env!("CARGO_PKG_VERSION")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_travels_exactly_even_with_a_nan() {
        let job = Job {
            params: vec![0.1 + 0.2, f64::MIN_POSITIVE / 3.0, f64::NAN, -0.0],
            test: "ucs".into(),
            seed: 7,
        };
        let back: Job = serde_json::from_slice(&serde_json::to_vec(&job).unwrap()).unwrap();
        let bits = |j: &Job| j.params.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&job));
        assert_eq!((back.test, back.seed), (job.test, job.seed));
    }
}
