//! Cracked straight-through Brazilian disc (CSCBD): a disc with a central slit of
//! half-length an = 0.3 R at angle θ to the load. K = F·√an/(√π·R·b)·N (Atkinson et al. 1982):
//! θ = 0° is pure mode I (NI = 1), θ = 27.2° pure mode II (NII = 1.72342).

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
