//! Biaxial compression: confining pressure σ3 on the sides, then platen loading; and the
//! strength envelope through the peaks of several such tests.

use super::loading::{run as load, Loading, Record};
use super::{LabSetup, Outcome, TestKind, MPA};
use crate::analysis::{compression_properties, envelope as fit_envelope};
use rayon::prelude::*;

/// σ3 when none is given (Pa): the paper's permeability-test confinement.
pub const DEFAULT_SIGMA3: f64 = 10e6;
/// σ3 series of `envelope` when none is given (Pa).
pub const DEFAULT_SERIES: [f64; 4] = [0.0, 5e6, 10e6, 20e6];

/// Where an envelope's tests stop: only their peaks are wanted, so a 10 % drop (or a
/// plateau past 1.2 × the peak strain) ends them, not the full post-peak of a biaxial test.
pub const PEAK_ONLY_STOP: f64 = 0.9;
pub const PEAK_ONLY_PLATEAU: f64 = 1.2;

/// A biaxial recording; `pore` is the pressure the joints are held at (drained, Pa).
fn record(setup: &LabSetup, sigma3: f64, pore: f64) -> Record {
    record_with(setup, &setup.loading, sigma3, pore)
}

/// The peak is the load at failure, as in the UCS test.
fn record_with(setup: &LabSetup, loading: &Loading, sigma3: f64, pore: f64) -> Record {
    let mut model = setup.model(setup.rectangle());
    model.joint_pressure.fill(pore);
    load(
        model,
        &loading.to_failure(),
        setup.rect_width,
        setup.rect_height,
        sigma3,
    )
}

/// A drained biaxial test at confinement `sigma3` with the joints at pore pressure `pore`
/// (Pa); stresses are total, and `effective_peak_MPa` is the peak less the pore pressure.
pub fn run(setup: &LabSetup, sigma3: f64, pore: f64) -> Outcome {
    let r = record(setup, sigma3, pore);
    let p = compression_properties(&r);
    let mut out = Outcome::new(TestKind::Biaxial, vec![r]);
    out.set("sigma3_MPa", sigma3 / MPA);
    out.set("peak_MPa", p.peak / MPA);
    if pore != 0.0 {
        out.set("pore_pressure_MPa", pore / MPA);
        out.set("effective_peak_MPa", (p.peak - pore) / MPA);
    }
    out.set("CI_MPa", p.ci / MPA);
    out.set("CD_MPa", p.cd / MPA);
    out
}

/// Biaxial tests at each σ3 (in parallel; each is sequential, so results do not depend on
/// the thread count) and the linear envelope through their peaks.
pub fn envelope(setup: &LabSetup, sigma3: &[f64]) -> Outcome {
    let series: Vec<f64> = if sigma3.len() >= 2 {
        sigma3.to_vec()
    } else {
        DEFAULT_SERIES.to_vec()
    };
    let peak_only = Loading {
        stop_fraction: PEAK_ONLY_STOP,
        post_peak_strain: PEAK_ONLY_PLATEAU,
        ..setup.loading.clone()
    };
    let records: Vec<Record> = series
        .par_iter()
        .map(|&s| record_with(setup, &peak_only, s, 0.0))
        .collect();
    let points: Vec<(f64, f64)> = series
        .iter()
        .zip(&records)
        .map(|(&s3, r)| (s3, compression_properties(r).peak))
        .collect();
    let mut out = Outcome::new(TestKind::Envelope, records);
    for &(s3, s1) in &points {
        out.set(&format!("peak_MPa_at_sigma3_{}", s3 / MPA), s1 / MPA);
    }
    if let Some(e) = fit_envelope(&points) {
        out.set("sigma_c_MPa", e.sigma_c / MPA);
        out.set("q", e.q);
        out.set("c_MPa", e.cohesion / MPA);
        out.set("phi_deg", e.friction_deg);
    }
    out
}
