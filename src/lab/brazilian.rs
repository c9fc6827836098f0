//! Brazilian test: a disc compressed diametrically between flat platens;
//! Ti = 2F/(π·b·d) with F the peak load and b = 1 m (paper Eq. 17).

use super::loading::run as load;
use super::{LabSetup, Outcome, TestKind, MPA};
use crate::specimen::Shape;
use std::f64::consts::PI;

pub fn run(setup: &LabSetup) -> Outcome {
    let d = setup.disc_diameter;
    let record = load(
        setup.model(Shape::Disc { diameter: d }),
        &setup.loading,
        d,
        d,
        0.0,
    );
    let peak_force = record.peak_sample().force;
    let mut out = Outcome::new(TestKind::Brazilian, vec![record]);
    out.set("Ti_MPa", tensile_strength(peak_force, d) / MPA);
    out
}

/// Brazilian tensile strength (Pa) from the peak force per unit thickness (N/m).
pub fn tensile_strength(force: f64, diameter: f64) -> f64 {
    2.0 * force / (PI * diameter)
}
