//! Hydrostatic loading of a square specimen under the three drainage conditions of
//! docs/reference/physics.md §4 (F&D 2021 Fig. 15), and the poroelastic constants from them.
//!
//! - drained: joints held at zero pore pressure, K = Δσ/Δεv;
//! - undrained: the joint fluid sealed in, its pressure from its mass balance
//!   P = Kw·ln(V0/V) (V the joints' volume; the network is taken as equilibrated, as in slow
//!   laboratory loading), B = ΔP/Δσ, Ku = Δσ/Δεv;
//! - unjacketed: the joints at the confining pressure, Ks = Δσ/Δεv.
//!
//! The specimen's moduli are plane-strain ones (εv = εxx + εyy), secants over the upper half
//! of the load path, away from the first seating of the contacts; they are reported as
//! `*_plane` beside their 3-D equivalents ([`crate::lab::analysis::basis`]). The 3-D conversion
//! needs the shear modulus of the same body: the drained and undrained tests measure the
//! frame's at full load, by a small pure-shear increment (σxx up, σyy down, pore pressure
//! held); the unjacketed test, whose joints feel no effective stress, takes the grains'
//! (their Voigt–Reuss–Hill average).

use super::{LabSetup, Outcome, TestKind};
use crate::flow::network::FlowNetwork;
use crate::flow::steady::joint_volume;
use crate::lab::analysis::basis;
use crate::model::Model;
use crate::solver::boundary::{gauge, outline_points, OutlinePoint, Pressure};
use crate::solver::implicit::Stiffness;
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
/// Most iterations for the undrained pore pressure of one increment (a half-load increment
/// under strong crack closure needs more than eight; most converge in a few).
const PRESSURE_ITERATIONS: usize = 16;
/// Shear stress of the increment that measures the frame's shear modulus (Pa): a fifth of the
/// confinement, small enough to keep every contact in its elastic range.
const SHEAR_STRESS: f64 = 2e6;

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
    run_path(setup, drainage).states
}

/// What one hydrostatic test measured.
struct Path {
    states: Vec<State>,
    /// Shear modulus of the body its moduli convert with (Pa): the frame's, measured at full
    /// load, or the grains' for the unjacketed test.
    shear: f64,
    /// The assembly's final state.
    solver: Solver,
}

fn run_path(setup: &LabSetup, drainage: Drainage) -> Path {
    let side = setup.rect_width;
    let model = setup.model(Shape::Rectangle {
        width: side,
        height: side,
    });
    let area = model.specimen.area();
    let faces = faces(&model);
    let pair = |a: usize, b: usize| Pressure {
        points: faces[a].0.iter().chain(&faces[b].0).copied().collect(),
        magnitude: 0.0,
    };
    let network = FlowNetwork::new(&model);
    let grains_shear = grains_shear(&model);
    // The x faces and the y faces, loaded alike but for the shear increment.
    let mut solver = Solver::new(model, vec![], vec![pair(0, 1), pair(2, 3)]);
    let mut stiffness = Stiffness::of_intact(&solver);
    let volume = |m: &Model| joint_volume(&network, m, &setup.hydraulics);
    let v0 = volume(&solver.model);
    // Fluid in the grains' own (rigid) pores shares the joints' pressure: more fluid for the
    // same joint closure, a smaller pressure rise.
    let stored = solver.model.physics.matrix_storage * area;
    let strains = |s: &Solver| normal_strains(&faces, s, side);
    let mut states = vec![State {
        stress: 0.0,
        volumetric_strain: 0.0,
        pore_pressure: 0.0,
        porosity: v0 / area,
    }];
    let mut pore = 0.0;
    for i in 1..=INCREMENTS {
        let stress = MAX_STRESS * i as f64 / INCREMENTS as f64;
        for p in &mut solver.pressures {
            p.magnitude = stress;
        }
        pore = match drainage {
            Drainage::Drained => 0.0,
            Drainage::Unjacketed => stress,
            Drainage::Undrained => {
                // The sealed fluid is far stiffer than the joints it fills (Kw/(kn·a0) ≈ 70),
                // too stiff to update inside the explicit steps: its pressure is found by a
                // bracketed iteration on the mass balance P = Kw·ln(V0/V(P)), the assembly in
                // equilibrium at each trial pressure.
                let mut residual = |solver: &mut Solver, p: f64| {
                    settle(solver, stiffness.as_mut(), p);
                    p - WATER_BULK_MODULUS * ((v0 + stored) / (volume(&solver.model) + stored)).ln()
                };
                undrained_pressure(pore, stress, |p| residual(&mut solver, p))
            }
        };
        // (For the undrained test, at the pressure found: its last trial may be another.)
        settle(&mut solver, stiffness.as_mut(), pore);
        let (exx, eyy) = strains(&solver);
        states.push(State {
            stress,
            volumetric_strain: exx + eyy,
            pore_pressure: pore,
            porosity: volume(&solver.model) / area,
        });
    }
    let shear = if drainage == Drainage::Unjacketed {
        grains_shear
    } else {
        frame_shear(&mut solver, stiffness.as_mut(), &faces, side, pore)
    };
    Path {
        states,
        shear,
        solver,
    }
}

/// Brings the assembly to equilibrium with the joints at pressure `p`.
fn settle(solver: &mut Solver, stiffness: Option<&mut Stiffness>, p: f64) {
    solver.model.joint_pressure.fill(p);
    solver.settle(stiffness, TOL, MAX_STEPS);
}

/// The Hill average of the grains' own shear moduli (Pa).
fn grains_shear(model: &Model) -> f64 {
    basis::hill_average(model.specimen.grains.iter().map(|g| {
        let m = g.mineral.data();
        (g.area, basis::shear_modulus(m.young, m.poisson))
    }))
}

/// The frame's shear modulus at full load with the joints at `pore`:
/// σxx − σyy = 2G·(εxx − εyy), so the increment ±τ moves εxx − εyy by τ/G.
fn frame_shear(
    solver: &mut Solver,
    stiffness: Option<&mut Stiffness>,
    faces: &[(Vec<OutlinePoint>, Vec2); 4],
    side: f64,
    pore: f64,
) -> f64 {
    let (exx, eyy) = normal_strains(faces, solver, side);
    solver.pressures[0].magnitude = MAX_STRESS + SHEAR_STRESS;
    solver.pressures[1].magnitude = MAX_STRESS - SHEAR_STRESS;
    settle(solver, stiffness, pore);
    let (sxx, syy) = normal_strains(faces, solver, side);
    SHEAR_STRESS / ((sxx - syy) - (exx - eyy))
}

/// The specimen's outline points on each face, +x, −x, +y, −y, with the face's outward normal.
fn faces(model: &Model) -> [(Vec<OutlinePoint>, Vec2); 4] {
    [
        Vec2::new(1.0, 0.0),
        Vec2::new(-1.0, 0.0),
        Vec2::new(0.0, 1.0),
        Vec2::new(0.0, -1.0),
    ]
    .map(|dir| (outline_points(model, |_, n| n.dot(dir) > 0.9), dir))
}

/// Compressive normal strains (εxx, εyy) of a square of `side` from its faces' gauges.
fn normal_strains(faces: &[(Vec<OutlinePoint>, Vec2); 4], s: &Solver, side: f64) -> (f64, f64) {
    let g = |k: usize| gauge(&faces[k].0, &s.u, faces[k].1);
    (-(g(0) + g(1)) / side, -(g(2) + g(3)) / side)
}

/// The root of the undrained mass balance `residual` (increasing in the trial pressure) for
/// confinement `stress`, from the previous increment's pressure `pore`, by false position
/// with the Illinois correction: every trial stays inside a bracket, so none can ask the
/// fluid for more than the confinement and fracture the specimen open (unbracketed secant
/// steps did that to soft-jointed specimens, B = 4.3). The pressure at `pore` leaves the
/// joints more closed than the fluid they hold (residual < 0); at `stress` the joints
/// carry no effective stress and hold their initial volume (residual > 0). Where even
/// that is not enough the fluid takes the confinement: B = 1, the undrained limit.
fn undrained_pressure(pore: f64, stress: f64, mut residual: impl FnMut(f64) -> f64) -> f64 {
    let tol = 1e-4 * stress;
    let mut lo = (pore, residual(pore));
    if lo.1 >= 0.0 {
        return pore;
    }
    let mut hi = (stress, residual(stress));
    if hi.1 <= 0.0 {
        return stress;
    }
    // Which end moved last: the Illinois halving of the other end's residual.
    let mut side = 0i8;
    for _ in 0..PRESSURE_ITERATIONS {
        let p = hi.0 - hi.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
        let r = residual(p);
        if r.abs() < tol {
            return p;
        }
        if r < 0.0 {
            lo = (p, r);
            if side == -1 {
                hi.1 *= 0.5;
            }
            side = -1;
        } else {
            hi = (p, r);
            if side == 1 {
                lo.1 *= 0.5;
            }
            side = 1;
        }
    }
    lo.0 - lo.1 * (hi.0 - lo.0) / (hi.1 - lo.1)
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

/// The moduli of one path on both bases, with their keys.
fn moduli(path: &Path, drainage: Drainage, out: &mut Outcome) -> (f64, f64) {
    let plane = modulus(&path.states);
    let three = basis::bulk(plane, path.shear);
    let key = match drainage {
        Drainage::Drained => "K",
        Drainage::Undrained => "Ku",
        Drainage::Unjacketed => "Ks",
    };
    out.set(&format!("{key}_plane_GPa"), plane / 1e9);
    out.set(&format!("{key}_GPa"), three / 1e9);
    (plane, three)
}

pub fn run(setup: &LabSetup, drainage: Drainage) -> Outcome {
    let path = run_path(setup, drainage);
    let test = match drainage {
        Drainage::Drained => TestKind::Drained,
        Drainage::Undrained => TestKind::Undrained,
        Drainage::Unjacketed => TestKind::Unjacketed,
    };
    let mut out = Outcome::new(test, Vec::new());
    moduli(&path, drainage, &mut out);
    if drainage != Drainage::Unjacketed {
        out.set("G_GPa", path.shear / 1e9);
    }
    if drainage == Drainage::Undrained {
        // The 3-D B needs the drained and unjacketed moduli too: the poroelastic test has it.
        out.set("B_plane", skempton(&path.states));
    }
    out.curves.push(curve(&path.states, drainage));
    out.states.push(path.solver);
    out
}

/// The three tests and the constants that follow: α = 1 − K/Ks, B from the converted moduli
/// and the consistency check K ≈ Ku·(1 − α·B) (docs/reference/physics.md §4) on the 3-D basis, where the
/// check shows how far the assembly is from an isotropic one; α and B on the plane basis
/// beside them.
pub fn poroelastic(setup: &LabSetup) -> Outcome {
    use rayon::prelude::*;
    const DRAINAGES: [Drainage; 3] = [Drainage::Drained, Drainage::Undrained, Drainage::Unjacketed];
    let paths: Vec<Path> = DRAINAGES.par_iter().map(|&d| run_path(setup, d)).collect();
    let mut out = Outcome::new(TestKind::Poroelastic, Vec::new());
    let (k2, k) = moduli(&paths[0], Drainage::Drained, &mut out);
    let (ku2, ku) = moduli(&paths[1], Drainage::Undrained, &mut out);
    let (ks2, ks) = moduli(&paths[2], Drainage::Unjacketed, &mut out);
    out.set("G_GPa", paths[0].shear / 1e9);
    out.set("B_plane", skempton(&paths[1].states));
    let plane = basis::PlaneModuli {
        drained: k2,
        undrained: ku2,
        unjacketed: ks2,
    };
    let b = basis::skempton(plane.storage(), k, ks);
    out.set("B", b);
    let alpha = 1.0 - k / ks;
    out.set("alpha", alpha);
    out.set("alpha_plane", 1.0 - k2 / ks2);
    out.set("K_check_GPa", ku * (1.0 - alpha * b) / 1e9);
    out.set("porosity", paths[1].states[0].porosity);
    for (p, d) in paths.into_iter().zip(DRAINAGES) {
        out.curves.push(curve(&p.states, d));
        out.states.push(p.solver);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undrained_pressure_stays_in_its_bracket() {
        // A steep mass balance whose unbracketed secant from the middle overshoots.
        let mut tried = Vec::new();
        let p = undrained_pressure(0.0, 10.0, |p| {
            tried.push(p);
            (p - 9.0) * (1.0 + 50.0 * (p - 9.0).abs())
        });
        assert!((p - 9.0).abs() < 1e-3, "{p}");
        assert!(
            tried.iter().all(|&t| (0.0..=10.0).contains(&t)),
            "{tried:?}"
        );
        // No root below the confinement: the fluid takes it.
        assert_eq!(undrained_pressure(0.0, 10.0, |p| p - 12.0), 10.0);
    }
}
