//! Permeability under load (F&D 2021 §4.3.1): a biaxial test at σ3 with a pressure difference
//! ΔP from top to bottom and impermeable sides, the axial permeability measured by a steady
//! flow solve along the whole stress–strain path, to post-peak.
//!
//! Two-way coupled: the joints' apertures follow the contacts' openings, and the steady pore
//! pressure field of each measurement pushes on the joints' faces until the next one (the
//! test is drained and slow, so the field is steady between measurements).

use super::loading::{run_observed, Loading};
use super::{Curve, LabSetup, Outcome, TestKind, MPA};
use crate::flow::{Permeameter, PressureField};
use crate::lab::analysis::compression_properties;

/// Pressure difference across the specimen when none is given (Pa), the paper's.
pub const DEFAULT_DP: f64 = 5e6;
/// A flow solve every this many samples.
const MEASURE_EVERY: usize = 5;

pub fn run(setup: &LabSetup, sigma3: f64, dp: f64) -> Outcome {
    let model = setup.model(setup.rectangle());
    let (w, h) = (setup.rect_width, setup.rect_height);
    let meter = Permeameter::new(&model, setup.hydraulics, dp, w, h);
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut failures = 0usize;
    let mut count = 0usize;
    let mut field = PressureField::default();
    // Its post-peak permeability is wanted: it runs past failure whatever the setup says.
    let loading = Loading {
        stop_at_failure: false,
        ..setup.loading.to_failure()
    };
    let record = run_observed(model, &loading, w, h, sigma3, |solver, sample| {
        count += 1;
        if count % MEASURE_EVERY != 1 {
            return;
        }
        match meter.measure(&solver.model) {
            Ok((m, f)) => {
                solver.model.joint_pressure.copy_from_slice(&f.joints);
                field = f;
                rows.push(vec![
                    sample.step as f64,
                    sample.axial_strain,
                    (sample.axial_stress - sigma3) / MPA,
                    m.k,
                    m.k.log10(),
                ]);
            }
            Err(_) => failures += 1,
        }
    });
    let p = compression_properties(&record);
    let peak_step = record.peak_sample().step as f64;
    let mut out = Outcome::new(TestKind::Permeability, vec![record]);
    out.set("sigma3_MPa", sigma3 / MPA);
    out.set("peak_MPa", p.peak / MPA);
    out.set("CI_MPa", p.ci / MPA);
    out.set("CD_MPa", p.cd / MPA);
    if let (Some(first), Some(last)) = (rows.first(), rows.last()) {
        out.set("k0_m2", first[3]);
        out.set("kpost_m2", last[3]);
        let pre: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] <= peak_step).collect();
        let kmin = pre.iter().map(|r| r[3]).fold(f64::INFINITY, f64::min);
        out.set("kmin_m2", kmin);
        let at_peak = rows
            .iter()
            .min_by(|a, b| {
                (a[0] - peak_step)
                    .abs()
                    .total_cmp(&(b[0] - peak_step).abs())
            })
            .map_or(f64::NAN, |r| r[3]);
        out.set("kpeak_m2", at_peak);
    }
    out.set("failed_flow_solves", failures as f64);
    out.flow = Some((meter.network, field));
    out.curves.push(Curve {
        name: "permeability".into(),
        columns: [
            "step",
            "axial_strain",
            "deviatoric_stress_MPa",
            "k_m2",
            "log10_k",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    });
    out
}
