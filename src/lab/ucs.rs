//! Uniaxial compression of a 60 × 150 mm rectangle between frictionless platens; the UCS is
//! the load at failure ([`super::loading::FAILURE_DROP`]).

use super::loading::run as load;
use super::{LabSetup, Outcome, TestKind, MPA};
use crate::lab::analysis::basis::young_poisson;
use crate::lab::analysis::compression_properties;

pub fn run(setup: &LabSetup) -> Outcome {
    let record = load(
        setup.model(setup.rectangle()),
        &setup.loading.to_failure(),
        setup.rect_width,
        setup.rect_height,
        0.0,
    );
    let p = compression_properties(&record);
    let mut out = Outcome::new(TestKind::Ucs, vec![record]);
    let (young, poisson) = young_poisson(p.young, p.poisson);
    out.set("E_GPa", young / 1e9);
    out.set("nu", poisson);
    out.set("E_plane_GPa", p.young / 1e9);
    out.set("nu_plane", p.poisson);
    out.set("UCS_MPa", p.peak / MPA);
    out.set("CI_MPa", p.ci / MPA);
    out.set("CD_MPa", p.cd / MPA);
    out
}
