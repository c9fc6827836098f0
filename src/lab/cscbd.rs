//! Cracked straight-through Brazilian disc (CSCBD): a disc with a central slit of
//! half-length an = 0.3 R at angle θ to the load. K = F·√an/(√π·R·b)·N (Atkinson, Smelser &
//! Sanchez 1982, Int. J. Rock Mech. Min. Sci. 19, 159–166): θ = 0° is pure mode I (NI = 1),
//! θ = 27.2° pure mode II (NII = 1.72342). The tests below check both against that paper's
//! expansion of NI and NII to second order in an/R.

use super::loading::run as load;
use super::{LabSetup, Outcome, TestKind};
use crate::specimen::Shape;
use std::f64::consts::PI;

/// Notch half-length over disc radius.
pub const NOTCH_RATIO: f64 = 0.3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    I,
    II,
}

impl Mode {
    /// Slit angle from the loading axis (degrees) and the geometry factor N.
    fn geometry(self) -> (f64, f64) {
        match self {
            Mode::I => (0.0, 1.0),
            Mode::II => (27.2, 1.72342),
        }
    }
}

pub fn run(setup: &LabSetup, mode: Mode) -> Outcome {
    let d = setup.disc_diameter;
    let (angle, factor) = mode.geometry();
    let half_length = NOTCH_RATIO * d / 2.0;
    let shape = Shape::NotchedDisc {
        diameter: d,
        half_length,
        angle: angle.to_radians(),
    };
    let record = load(setup.model(shape), &setup.loading, d, d, 0.0);
    let k = toughness(record.peak_sample().force, half_length, d / 2.0) * factor;
    let (test, key) = match mode {
        Mode::I => (TestKind::CscbdI, "KIc_MPa_m05"),
        Mode::II => (TestKind::CscbdII, "KIIc_MPa_m05"),
    };
    let mut out = Outcome::new(test, vec![record]);
    out.set(key, k / 1e6);
    out
}

/// F·√an/(√π·R·b) with b = 1 m (Pa·m½).
pub fn toughness(force: f64, half_length: f64, radius: f64) -> f64 {
    force * half_length.sqrt() / (PI.sqrt() * radius)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Atkinson et al.'s (1982) geometry factors to second order in α = an/R:
    /// NI = 1 − 4s² + 4s²(1 − 4c²)α², NII = [2 + (8c² − 5)α²]·sin 2θ (s, c of θ).
    fn atkinson(alpha: f64, angle_deg: f64) -> (f64, f64) {
        let t = angle_deg.to_radians();
        let (s2, c2) = (t.sin().powi(2), t.cos().powi(2));
        let a2 = alpha * alpha;
        let ni = 1.0 - 4.0 * s2 + 4.0 * s2 * (1.0 - 4.0 * c2) * a2;
        let nii = (2.0 + (8.0 * c2 - 5.0) * a2) * (2.0 * t).sin();
        (ni, nii)
    }

    #[test]
    fn the_geometry_factors_are_atkinsons() {
        let (ni, nii) = atkinson(NOTCH_RATIO, 0.0);
        assert_eq!(Mode::I.geometry(), (0.0, ni), "pure mode I");
        assert_eq!(nii, 0.0);
        let (angle, factor) = Mode::II.geometry();
        let (ni, nii) = atkinson(NOTCH_RATIO, angle);
        assert!(ni.abs() < 2e-3, "pure mode II at {angle}°: NI = {ni}");
        assert!((nii - factor).abs() < 1e-5, "NII = {nii} against {factor}");
        // NI = 0 is a quadratic in s² = sin²θ: 16α²s⁴ − (4 + 12α²)s² + 1 = 0.
        let a2 = NOTCH_RATIO * NOTCH_RATIO;
        let b = 4.0 + 12.0 * a2;
        let s2 = (b - (b * b - 64.0 * a2).sqrt()) / (32.0 * a2);
        let pure = s2.sqrt().asin().to_degrees();
        assert!((pure - angle).abs() < 0.05, "pure mode II at {pure}°");
    }
}
