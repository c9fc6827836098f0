//! Throughput of the simulator on the default UCS test, for `calibrate bench` and `cargo bench`.

use super::{ucs, LabSetup};
use serde::Serialize;
use std::time::Instant;

#[derive(Clone, Debug, Serialize)]
pub struct Throughput {
    pub test: &'static str,
    pub grains: usize,
    pub contacts: usize,
    pub points: usize,
    pub steps: u64,
    pub wall_s: f64,
    /// Contact integration-point updates per second on one thread.
    pub point_updates_per_s: f64,
    pub ucs_mpa: f64,
}

pub fn ucs_throughput(setup: &LabSetup) -> Throughput {
    let start = Instant::now();
    let out = ucs::run(setup);
    let wall_s = start.elapsed().as_secs_f64();
    let r = &out.records[0];
    let m = &r.solver.model;
    let points = m.points.contact.len();
    Throughput {
        test: "ucs",
        grains: m.grain_count(),
        contacts: m.contacts.len(),
        points,
        steps: r.solver.steps,
        wall_s,
        point_updates_per_s: points as f64 * r.solver.steps as f64 / wall_s,
        ucs_mpa: out.properties["UCS_MPa"],
    }
}
