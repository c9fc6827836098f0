//! Biaxial compression: confining pressure σ3 on the sides, then platen loading; and the
//! strength envelope through the peaks of several such tests.

use super::loading::{run as load, Loading, Record};
use super::{LabSetup, Outcome, TestKind, MPA};
use crate::lab::analysis::{compression_properties, envelope as fit_envelope};
use rayon::prelude::*;
use std::collections::BTreeMap;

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
    let series = envelope_series(sigma3);
    let records: Vec<Record> = series
        .par_iter()
        .map(|&s| envelope_record(setup, s))
        .collect();
    let peaks: Vec<f64> = records
        .iter()
        .map(|r| compression_properties(r).peak)
        .collect();
    let mut out = Outcome::new(TestKind::Envelope, records);
    out.properties = envelope_properties(&series, &peaks);
    out
}

/// The σ3 series an envelope runs (Pa): the one given, or the default for fewer than two.
pub fn envelope_series(sigma3: &[f64]) -> Vec<f64> {
    if sigma3.len() >= 2 {
        sigma3.to_vec()
    } else {
        DEFAULT_SERIES.to_vec()
    }
}

/// One of an envelope's tests, run to its peak only.
fn envelope_record(setup: &LabSetup, sigma3: f64) -> Record {
    let peak_only = Loading {
        stop_fraction: PEAK_ONLY_STOP,
        post_peak_strain: PEAK_ONLY_PLATEAU,
        ..setup.loading.clone()
    };
    record_with(setup, &peak_only, sigma3, 0.0)
}

/// The peak (Pa) of the envelope's test at `sigma3`: one of its independent parts.
pub fn envelope_peak(setup: &LabSetup, sigma3: f64) -> f64 {
    compression_properties(&envelope_record(setup, sigma3)).peak
}

/// The property key of an envelope's peak at confinement `sigma3` (Pa).
pub fn peak_key(sigma3: f64) -> String {
    format!("{PEAK_KEY}{}", sigma3 / MPA)
}

/// What an envelope's peak keys start with, the confinement (MPa) following.
pub const PEAK_KEY: &str = "peak_MPa_at_sigma3_";

/// An envelope's properties from the peaks (Pa) of its tests at `series`: each peak, and the
/// linear envelope through them.
pub fn envelope_properties(series: &[f64], peaks: &[f64]) -> BTreeMap<String, f64> {
    let points: Vec<(f64, f64)> = series.iter().copied().zip(peaks.iter().copied()).collect();
    let mut p = BTreeMap::new();
    for &(s3, s1) in &points {
        p.insert(peak_key(s3), s1 / MPA);
    }
    if let Some(e) = fit_envelope(&points) {
        p.insert("sigma_c_MPa".into(), e.sigma_c / MPA);
        p.insert("q".into(), e.q);
        p.insert("c_MPa".into(), e.cohesion / MPA);
        p.insert("phi_deg".into(), e.friction_deg);
    }
    p
}
