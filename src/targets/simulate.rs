//! Running a targets file's tests: each with the file's conditions and specimen size, a
//! simulation that fails reported rather than propagated, and the envelope as its
//! independent parts.

use super::{curves, Targets};
use crate::lab::{self, LabSetup, Outcome, TestKind};
use std::collections::BTreeMap;

/// Runs the file's test `test` for `setup`: its properties, or why there are none (invalid
/// parameters, or a simulation that failed — reported, never a crash of the caller).
pub fn run_test(
    targets: &Targets,
    setup: &LabSetup,
    test: TestKind,
) -> Result<BTreeMap<String, f64>, String> {
    run_outcome(targets, setup, test).map(|o| o.properties)
}

/// [`run_test`] with everything the test recorded (curves for plots).
pub fn run_outcome(targets: &Targets, setup: &LabSetup, test: TestKind) -> Result<Outcome, String> {
    guarded(targets, setup, test, |setup, cond| {
        let mut outcome = lab::run(test, setup, cond);
        curves::annotate(
            &mut outcome,
            targets.targets.iter().filter(|t| t.test == test),
        );
        outcome
    })
}

/// Runs `simulate` on the file's test `test` with its conditions and its specimen's size,
/// once the parameters are valid; a simulation that panics is reported, not propagated.
fn guarded<T>(
    targets: &Targets,
    setup: &LabSetup,
    test: TestKind,
    simulate: impl FnOnce(&LabSetup, &lab::Conditions) -> T,
) -> Result<T, String> {
    setup
        .params
        .validate("parameters")
        .map_err(|e| e.to_string())?;
    let spec = targets
        .tests
        .get(&test)
        .ok_or_else(|| format!("the targets file has no {test} test"))?;
    let (cond, setup) = (spec.conditions(), spec.sized(setup));
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| simulate(&setup, &cond)))
        .map_err(|_| format!("the {test} simulation failed"))
}

/// The independent parts the file's test `test` can run as: an envelope's biaxial tests,
/// one per σ3 (they share nothing, and one of them is an evaluation's longest simulation);
/// any other test is one.
pub fn parts(targets: &Targets, test: TestKind) -> usize {
    match targets.tests.get(&test) {
        Some(spec) if test == TestKind::Envelope => {
            lab::biaxial::envelope_series(&spec.conditions().sigma3).len()
        }
        _ => 1,
    }
}

/// Part `k` of the file's test `test` (see [`parts`]): an envelope test's peak (Pa), as
/// `peak_Pa`.
pub fn run_part(
    targets: &Targets,
    setup: &LabSetup,
    test: TestKind,
    k: usize,
) -> Result<BTreeMap<String, f64>, String> {
    let sigma3 = targets.tests.get(&test).map(|t| t.conditions().sigma3);
    let series = lab::biaxial::envelope_series(&sigma3.unwrap_or_default());
    let s3 = *series
        .get(k)
        .ok_or_else(|| format!("{test} has no part {k}"))?;
    guarded(targets, setup, test, |setup, _| {
        let peak = lab::biaxial::envelope_peak(setup, s3);
        BTreeMap::from([(PART_PEAK.to_string(), peak)])
    })
}

/// A part's result in [`run_part`].
const PART_PEAK: &str = "peak_Pa";

/// The properties of the file's test `test` from its parts' results, in order: what
/// [`run_test`] gives for the whole.
pub fn join_parts(
    targets: &Targets,
    test: TestKind,
    parts: &[BTreeMap<String, f64>],
) -> BTreeMap<String, f64> {
    let series = lab::biaxial::envelope_series(&targets.tests[&test].conditions().sigma3);
    let peaks: Vec<f64> = parts
        .iter()
        .map(|p| p.get(PART_PEAK).copied().unwrap_or(f64::NAN))
        .collect();
    lab::biaxial::envelope_properties(&series, &peaks)
}
