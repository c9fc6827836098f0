//! From simulated properties to standardised residuals and one finite misfit.

use super::{contact_field, curves, Parameter, Scale, Target, Targets};
use crate::lab::loading::Loading;
use crate::lab::{self, LabSetup, Outcome, TestKind};
use crate::model::physics::mechanism;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Standardised residual charged for a property the simulation could not produce (NaN,
/// missing): large but finite, so optimisers never see NaN or infinity.
pub const FAILED_Z: f64 = 100.0;
/// Tolerance of a bounds target: this fraction of its range.
const BOUNDS_TOL_FRACTION: f64 = 0.1;

/// Properties of each test, by test name.
pub type TestProperties = BTreeMap<TestKind, BTreeMap<String, f64>>;

/// One target compared.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Residual {
    pub name: String,
    /// The laboratory value, or the middle of the bounds.
    pub target: f64,
    /// The tolerance, or the half-width of the bounds.
    pub tol: f64,
    /// NaN (JSON null) when the simulation could not produce it.
    #[serde(deserialize_with = "crate::output::json::non_finite::nan")]
    pub achieved: f64,
    /// (achieved − target)/tol; for bounds 0 inside, outside the excess over a tenth of
    /// the range.
    pub z: f64,
    pub within: bool,
    pub weight: f64,
}

/// The value a target looks at, from its test's properties (NaN when unavailable).
pub fn achieved(t: &Target, props: &TestProperties) -> f64 {
    let Some(p) = props.get(&t.test) else {
        return f64::NAN;
    };
    let mut v = p.get(&t.key()).copied().unwrap_or(f64::NAN);
    if let Some(over) = t.over_key() {
        v /= p.get(&over).copied().unwrap_or(f64::NAN);
    }
    if t.log10 {
        v = v.log10();
    }
    v
}

pub fn residual(t: &Target, props: &TestProperties) -> Residual {
    let a = achieved(t, props);
    let (target, tol, z) = match (t.value, t.tol, t.bounds) {
        (Some(v), Some(tol), _) => (v, tol, (a - v) / tol),
        (_, _, Some([lo, hi])) => {
            // Inside the bounds costs nothing; outside, the excess counts in tenths of the
            // range, so leaving them matters as much as missing a value by its tolerance.
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            let excess = ((a - mid).abs() - half).max(0.0) / (BOUNDS_TOL_FRACTION * 2.0 * half);
            (mid, half, excess.copysign(a - mid))
        }
        _ => (f64::NAN, f64::NAN, f64::NAN),
    };
    let z = if z.is_finite() { z } else { FAILED_Z };
    let within = match t.bounds {
        Some([lo, hi]) if t.value.is_none() => (lo..=hi).contains(&a),
        _ => z.abs() <= 1.0,
    };
    Residual {
        name: t.name.clone(),
        target,
        tol,
        achieved: a,
        within,
        z,
        weight: t.weight,
    }
}

/// Weighted mean square of the standardised residuals: 1 means "on average at tolerance".
pub fn misfit(residuals: &[Residual]) -> f64 {
    let w: f64 = residuals.iter().map(|r| r.weight).sum();
    let s: f64 = residuals.iter().map(|r| r.weight * r.z * r.z).sum();
    if w > 0.0 {
        s / w
    } else {
        0.0
    }
}

/// Sets a calibratable parameter (names of [`super::PARAMETERS`], one contact type's
/// `types.<type>.<field>`, or `physics.<id>`) on a setup.
pub fn apply(setup: &mut LabSetup, name: &str, value: f64) {
    const VALIDATED: &str = "parameter names are validated with the targets file";
    let params = &mut setup.params;
    match contact_field(name) {
        Some((None, field)) => *params.contact.field_mut(field).expect(VALIDATED) = value,
        Some((Some(ty), field)) => {
            let o = params.types.entry(ty.to_string()).or_default();
            *o.field_mut(field).expect(VALIDATED) = Some(value);
        }
        None => match name {
            "hydraulics.a0_um" => setup.hydraulics.initial_aperture = value * 1e-6,
            "hydraulics.ares_um" => setup.hydraulics.residual_aperture = value * 1e-6,
            _ => match name.strip_prefix("physics.").and_then(mechanism) {
                Some(m) => *(m.field)(&mut params.physics) = value,
                None => unreachable!("{VALIDATED}"),
            },
        },
    }
}

/// Position of a parameter value in [0, 1] of its bounds, on its scale (what optimisers move).
pub fn to_unit(p: &Parameter, value: f64) -> f64 {
    let [lo, hi] = p.bounds;
    match p.scale {
        Scale::Linear => (value - lo) / (hi - lo),
        Scale::Log => (value / lo).ln() / (hi / lo).ln(),
    }
}

/// Inverse of [`to_unit`], clamped to the bounds.
pub fn from_unit(p: &Parameter, x: f64) -> f64 {
    let [lo, hi] = p.bounds;
    let x = x.clamp(0.0, 1.0);
    match p.scale {
        Scale::Linear => lo + x * (hi - lo),
        Scale::Log => lo * (hi / lo).powf(x),
    }
}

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

/// The setup the targets file describes with every parameter at `values`.
pub fn setup_for(targets: &Targets, values: &[f64]) -> LabSetup {
    let mut setup = LabSetup {
        seed: targets.seed,
        grain_size: targets.grain_size_mm * 1e-3,
        zone_divisions: targets.zones_per_side,
        loading: Loading::default().up_to_failure(),
        ..LabSetup::default()
    };
    for (p, &v) in targets.parameters.iter().zip(values) {
        apply(&mut setup, &p.name, v);
    }
    setup
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(value: Option<f64>, tol: Option<f64>, bounds: Option<[f64; 2]>) -> Target {
        Target {
            name: "t".into(),
            test: TestKind::Ucs,
            property: "UCS_MPa".into(),
            over: None,
            log10: false,
            value,
            tol,
            bounds,
            basis: Default::default(),
            unit: "MPa".into(),
            source: "test".into(),
            weight: 1.0,
            curve: None,
        }
    }

    fn props(ucs: f64) -> TestProperties {
        let mut p = BTreeMap::new();
        p.insert(
            TestKind::Ucs,
            BTreeMap::from([("UCS_MPa".to_string(), ucs)]),
        );
        p
    }

    #[test]
    fn standardised_residuals() {
        let r = residual(&target(Some(200.0), Some(20.0), None), &props(230.0));
        assert!((r.z - 1.5).abs() < 1e-12 && !r.within);
        let inside = residual(&target(None, None, Some([100.0, 300.0])), &props(250.0));
        assert!(inside.z == 0.0 && inside.within);
        // 20 MPa beyond a 200 MPa range: one tenth of the range, z = 1, not within.
        let outside = residual(&target(None, None, Some([100.0, 300.0])), &props(320.0));
        assert!((outside.z - 1.0).abs() < 1e-12 && !outside.within);
        assert!((misfit(&[r, outside]) - (1.5f64.powi(2) + 1.0) / 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_failed_property_costs_a_finite_penalty() {
        let r = residual(&target(Some(200.0), Some(20.0), None), &props(f64::NAN));
        assert_eq!(r.z, FAILED_Z);
        let missing = residual(
            &target(Some(200.0), Some(20.0), None),
            &TestProperties::new(),
        );
        assert_eq!(missing.z, FAILED_Z);
        assert!(misfit(&[missing]).is_finite());
    }

    #[test]
    fn a_contact_type_parameter_sets_that_type_alone() {
        use crate::specimen::mineral::{contact_type_name, CONTACT_TYPES};
        let mut setup = LabSetup::default();
        apply(&mut setup, "contact.tensile_mpa", 20.0);
        apply(&mut setup, "types.quartz-biotite.tensile_mpa", 5.0);
        let g = setup.grain_size;
        let plain = LabSetup::default().params;
        for t in 0..CONTACT_TYPES {
            let (now, was) = (setup.params.law(t, g).tc, plain.law(t, g).tc);
            let expect = if contact_type_name(t) == "quartz-biotite" {
                5.0
            } else {
                20.0
            };
            // The mineral factors still scale the type's strength.
            let ratio = now / was * plain.contact.tensile_mpa;
            assert!(
                (ratio - expect).abs() < 1e-9,
                "{}: {ratio}",
                contact_type_name(t)
            );
        }
    }

    #[test]
    fn unit_cube_round_trip() {
        let p = Parameter {
            name: "contact.tensile_mpa".into(),
            initial: 18.0,
            bounds: [3.0, 50.0],
            scale: Scale::Log,
            free: true,
        };
        for v in [3.0, 18.0, 50.0] {
            assert!((from_unit(&p, to_unit(&p, v)) / v - 1.0).abs() < 1e-12);
        }
        assert_eq!(from_unit(&p, 2.0), 50.0);
    }
}
