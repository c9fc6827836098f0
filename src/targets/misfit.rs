//! From simulated properties to standardised residuals and one finite misfit.

use super::Target;
use crate::lab::TestKind;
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
}
