//! Uniaxial compression of a 60 × 150 mm rectangle between frictionless platens.

use super::loading::run as load;
use super::{LabSetup, Outcome, TestKind, MPA};
use crate::analysis::compression_properties;

pub fn run(setup: &LabSetup) -> Outcome {
    let record = load(
        setup.model(setup.rectangle()),
        &setup.loading,
        setup.rect_width,
        setup.rect_height,
        0.0,
    );
    let p = compression_properties(&record);
    let mut out = Outcome::new(TestKind::Ucs, vec![record]);
    out.set("E_GPa", p.young / 1e9);
    out.set("nu", p.poisson);
    out.set("UCS_MPa", p.peak / MPA);
    out.set("CI_MPa", p.ci / MPA);
    out.set("CD_MPa", p.cd / MPA);
    out
}
