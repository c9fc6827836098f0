//! Throughput of the simulator on the default UCS test, for `calibrate bench` and `cargo bench`
//! (one full evaluation of a targets file: [`crate::calibrate::job::evaluation_cost`]).

use super::{ucs, LabSetup};
use serde::Serialize;
use std::time::Instant;

#[derive(Clone, Debug, Serialize)]
pub struct Throughput {
    pub test: &'static str,
    pub grains: usize,
    /// The grains' mesh: nodes and constant-strain zones.
    pub nodes: usize,
    pub zones: usize,
    pub contacts: usize,
    pub points: usize,
    pub steps: u64,
    /// Force evaluations of the iterations to equilibrium without time steps.
    pub iterations: u64,
    pub wall_s: f64,
    /// Contact integration-point updates per second on one thread, a step's or an
    /// iteration's.
    pub point_updates_per_s: f64,
    /// Its inverse: the cost of one point's update, grains, solver and the iterations'
    /// sparse solves included.
    pub ns_per_point_step: f64,
    pub ucs_mpa: f64,
}

pub fn ucs_throughput(setup: &LabSetup) -> Throughput {
    let start = Instant::now();
    let out = ucs::run(setup);
    let wall_s = start.elapsed().as_secs_f64();
    let r = &out.records[0];
    let m = &r.solver.model;
    let points = m.points.contact.len();
    let updates = points as f64 * (r.solver.steps + r.solver.iterations) as f64;
    Throughput {
        test: "ucs",
        grains: m.grain_count(),
        nodes: m.mesh.nodes.len(),
        zones: m.mesh.zones.nodes.len(),
        contacts: m.contacts.len(),
        points,
        steps: r.solver.steps,
        iterations: r.solver.iterations,
        wall_s,
        point_updates_per_s: updates / wall_s,
        ns_per_point_step: wall_s * 1e9 / updates,
        ucs_mpa: out.properties["UCS_MPa"],
    }
}

/// Cost of one explicit step at one resolution.
#[derive(Clone, Debug, Serialize)]
pub struct StepCost {
    /// Grain count relative to the default specimen (1, 2, 4).
    pub factor: u32,
    pub grains: usize,
    pub points: usize,
    pub us_per_step: f64,
    /// Cost per step per contact point (ns): flat when the cost grows linearly.
    pub ns_per_point: f64,
}

/// Steps the loaded UCS specimen at 1, 2 and 4 times the default grain count (grain size
/// over √factor) and times a step of each.
pub fn resolution_sweep(setup: &LabSetup, steps: u32) -> Vec<StepCost> {
    use crate::lab::loading::platens;
    use crate::solver::Solver;
    [1u32, 2, 4]
        .iter()
        .map(|&factor| {
            let s = LabSetup {
                grain_size: setup.grain_size / (factor as f64).sqrt(),
                ..setup.clone()
            };
            let model = s.model(s.rectangle());
            let (grains, points) = (model.grain_count(), model.points.contact.len());
            let platens = platens(&model);
            let mut solver = Solver::new(model, platens, vec![]);
            for p in &mut solver.platens {
                p.advance = 0.5 * 1e-3 * s.rect_height;
            }
            // Warm up into the loaded state, then time.
            for _ in 0..steps {
                solver.step();
            }
            let start = Instant::now();
            for _ in 0..steps {
                solver.step();
            }
            let per_step = start.elapsed().as_secs_f64() / steps as f64;
            StepCost {
                factor,
                grains,
                points,
                us_per_step: per_step * 1e6,
                ns_per_point: per_step * 1e9 / points as f64,
            }
        })
        .collect()
}
