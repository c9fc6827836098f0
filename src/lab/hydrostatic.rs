//! Hydrostatic loading of a square specimen under the three drainage conditions of
//! physics.md §4 (F&D 2021 Fig. 15), and the poroelastic constants from them.
//!
//! - drained: joints held at zero pore pressure, K = Δσ/Δεv;
//! - undrained: the joint fluid sealed in, its pressure from its mass balance
//!   P = Kw·ln(V0/V) (V the joints' volume; the network is taken as equilibrated, as in slow
//!   laboratory loading), B = ΔP/Δσ, Ku = Δσ/Δεv;
//! - unjacketed: the joints at the confining pressure, Ks = Δσ/Δεv.
//!
//! Moduli are 2-D (plane strain): εv = εxx + εyy. They are secants over the upper half of the
//! load path, away from the first seating of the contacts.

use super::{LabSetup, Outcome, TestKind};
use crate::flow::network::FlowNetwork;
use crate::flow::steady::joint_volume;
use crate::model::Model;
use crate::solver::boundary::{gauge, outline_points, OutlinePoint, Pressure};
use crate::solver::Solver;
use crate::specimen::geometry::Vec2;
use crate::specimen::Shape;

/// Bulk modulus of water (Pa).
pub const WATER_BULK_MODULUS: f64 = 2.2e9;
/// Largest confining stress (Pa) and the number of equal load increments to it. The moduli
/// are secants from half to full load, so those are the only states needed: the contacts stay
/// elastic under hydrostatic load, so the path between does not change them, and relaxing
/// there in one increment each takes a quarter of the steps of ten (moduli within 2·10⁻⁴).
const MAX_STRESS: f64 = 10e6;
const INCREMENTS: usize = 2;
/// Equilibrium tolerance and step budget of each increment.
const TOL: f64 = 1e-5;
const MAX_STEPS: u64 = 20_000;
/// Most secant iterations for the undrained pore pressure of one increment (a half-load
/// increment under strong crack closure needs more than eight; most converge in a few).
const SECANT_ITERATIONS: usize = 16;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drainage {
    Drained,
    Undrained,
    Unjacketed,
}

/// One equilibrium state of the load path.
#[derive(Clone, Copy, Debug)]
pub struct State {
    pub stress: f64,
    pub volumetric_strain: f64,
    pub pore_pressure: f64,
    /// Joint volume per unit thickness over the specimen area.
    pub porosity: f64,
}

/// The load path's equilibrium states, from zero load.
pub fn load_path(setup: &LabSetup, drainage: Drainage) -> Vec<State> {
    run_path(setup, drainage).0
}

/// [`load_path`] and the final state of the assembly.
fn run_path(setup: &LabSetup, drainage: Drainage) -> (Vec<State>, Solver) {
    let side = setup.rect_width;
    let model = setup.model(Shape::Rectangle {
        width: side,
        height: side,
    });
    let area = model.specimen.area();
    let faces: [(Vec<OutlinePoint>, Vec2); 4] = [
        Vec2::new(1.0, 0.0),
        Vec2::new(-1.0, 0.0),
        Vec2::new(0.0, 1.0),
        Vec2::new(0.0, -1.0),
    ]
    .map(|dir| (outline_points(&model, |_, n| n.dot(dir) > 0.9), dir));
    let all: Vec<OutlinePoint> = faces.iter().flat_map(|f| f.0.iter().copied()).collect();
    let network = FlowNetwork::new(&model);
    let mut solver = Solver::new(
        model,
        vec![],
        vec![Pressure {
            points: all,
            magnitude: 0.0,
        }],
    );
    let volume = |m: &Model| joint_volume(&network, m, &setup.hydraulics);
    let v0 = volume(&solver.model);
    // Fluid in the grains' own (rigid) pores shares the joints' pressure: more fluid for the
    // same joint closure, a smaller pressure rise.
    let stored = solver.model.physics.matrix_storage * area;
    let strain = |s: &Solver| -> f64 {
        let g = |k: usize| gauge(&faces[k].0, &s.q, faces[k].1);
        -(g(0) + g(1)) / side - (g(2) + g(3)) / side
    };
    let mut states = vec![State {
        stress: 0.0,
        volumetric_strain: 0.0,
        pore_pressure: 0.0,
        porosity: v0 / area,
    }];
    let mut pore = 0.0;
    for i in 1..=INCREMENTS {
        let stress = MAX_STRESS * i as f64 / INCREMENTS as f64;
        solver.pressures[0].magnitude = stress;
        // Relaxes the assembly with the joints at pressure `p`.
        let settle = |solver: &mut Solver, p: f64| {
            solver.model.joint_pressure.fill(p);
            solver.relax(TOL, MAX_STEPS);
        };
        pore = match drainage {
            Drainage::Drained => 0.0,
            Drainage::Unjacketed => stress,
            Drainage::Undrained => {
                // The sealed fluid is far stiffer than the joints it fills (Kw/(kn·a0) ≈ 70),
                // too stiff to update inside the explicit steps: its pressure is found by a
                // secant iteration on the mass balance P = Kw·ln(V0/V(P)), the assembly in
                // equilibrium at each trial pressure.
                let residual = |solver: &mut Solver, p: f64| {
                    settle(solver, p);
                    p - WATER_BULK_MODULUS * ((v0 + stored) / (volume(&solver.model) + stored)).ln()
                };
                let (mut pa, mut pb) = (pore, pore + 0.5 * (stress - pore));
                let (mut ra, mut rb) = (residual(&mut solver, pa), residual(&mut solver, pb));
                for _ in 0..SECANT_ITERATIONS {
                    if rb.abs() < 1e-4 * stress || rb == ra {
                        break;
                    }
                    let next = pb - rb * (pb - pa) / (rb - ra);
                    (pa, ra) = (pb, rb);
                    pb = next;
                    rb = residual(&mut solver, pb);
                }
                pb
            }
        };
        if drainage != Drainage::Undrained {
            settle(&mut solver, pore);
        }
        states.push(State {
            stress,
            volumetric_strain: strain(&solver),
            pore_pressure: pore,
            porosity: volume(&solver.model) / area,
        });
    }
    (states, solver)
}

/// Secant of `f(state)` against the stress over the upper half of the path.
fn secant(states: &[State], f: impl Fn(&State) -> f64) -> f64 {
    let (a, b) = (&states[states.len() / 2], &states[states.len() - 1]);
    (b.stress - a.stress) / (f(b) - f(a))
}

/// Modulus Δσ/Δεv (Pa).
pub fn modulus(states: &[State]) -> f64 {
    secant(states, |s| s.volumetric_strain)
}

/// Skempton's B = ΔP/Δσ.
pub fn skempton(states: &[State]) -> f64 {
    1.0 / secant(states, |s| s.pore_pressure)
}

pub fn run(setup: &LabSetup, drainage: Drainage) -> Outcome {
    let (states, solver) = run_path(setup, drainage);
    let (test, key) = match drainage {
        Drainage::Drained => (TestKind::Drained, "K_GPa"),
        Drainage::Undrained => (TestKind::Undrained, "Ku_GPa"),
        Drainage::Unjacketed => (TestKind::Unjacketed, "Ks_GPa"),
    };
    let mut out = Outcome::new(test, Vec::new());
    out.states.push(solver);
    out.set(key, modulus(&states) / 1e9);
    if drainage == Drainage::Undrained {
        out.set("B", skempton(&states));
    }
    out.curves.push(curve(&states, drainage));
    out
}

/// The three tests and the constants that follow: α = 1 − K/Ks and the consistency check
/// K ≈ Ku·(1 − α·B) (physics.md §4).
pub fn poroelastic(setup: &LabSetup) -> Outcome {
    use rayon::prelude::*;
    let (paths, solvers): (Vec<Vec<State>>, Vec<Solver>) =
        [Drainage::Drained, Drainage::Undrained, Drainage::Unjacketed]
            .par_iter()
            .map(|&d| run_path(setup, d))
            .unzip();
    let (k, ku, ks) = (modulus(&paths[0]), modulus(&paths[1]), modulus(&paths[2]));
    let b = skempton(&paths[1]);
    let alpha = 1.0 - k / ks;
    let mut out = Outcome::new(TestKind::Poroelastic, Vec::new());
    out.states = solvers;
    out.set("K_GPa", k / 1e9);
    out.set("Ku_GPa", ku / 1e9);
    out.set("Ks_GPa", ks / 1e9);
    out.set("B", b);
    out.set("alpha", alpha);
    out.set("K_check_GPa", ku * (1.0 - alpha * b) / 1e9);
    out.set("porosity", paths[1][0].porosity);
    for (p, d) in paths
        .iter()
        .zip([Drainage::Drained, Drainage::Undrained, Drainage::Unjacketed])
    {
        out.curves.push(curve(p, d));
    }
    out
}

fn curve(states: &[State], drainage: Drainage) -> super::Curve {
    super::Curve {
        name: format!("{drainage:?}").to_lowercase(),
        columns: [
            "stress_MPa",
            "volumetric_strain",
            "pore_pressure_MPa",
            "porosity",
        ]
        .map(String::from)
        .to_vec(),
        rows: states
            .iter()
            .map(|s| {
                vec![
                    s.stress / 1e6,
                    s.volumetric_strain,
                    s.pore_pressure / 1e6,
                    s.porosity,
                ]
            })
            .collect(),
    }
}
