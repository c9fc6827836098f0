//! Uniaxial compression of a 60 × 150 mm rectangle between frictionless platens.

use super::loading::{run as load, Loading};
use super::{LabSetup, Outcome, TestKind, MPA};
use crate::analysis::compression_properties;

/// Fall of the load below its peak that marks the specimen's failure, after which the peak
/// stays: a failed column whose ends platen friction grips carries more load later (up to
/// 630 MPa against 201 at failure, 8 mm grains, μ = 0.3: its small-displacement contacts
/// never let the fragments slide apart, as they do in the laboratory, where the strength is
/// the load at failure). A quasi-static pre-peak record of this specimen does not fall this
/// far. Other tests keep their largest load: a Brazilian disc falls 8 % at local cracking
/// under a platen before it splits, and σ3 holds a confined shear band that locks again.
const FAILURE_DROP: f64 = 0.05;

pub fn run(setup: &LabSetup) -> Outcome {
    let loading = Loading {
        failure_drop: FAILURE_DROP,
        ..setup.loading.clone()
    };
    let record = load(
        setup.model(setup.rectangle()),
        &loading,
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
