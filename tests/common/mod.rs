//! Helpers shared by the verification tests.
#![allow(dead_code)]

use gbm_calibrate::model::mesh::DEFAULT_DIVISIONS;
use gbm_calibrate::model::params::{ContactLaw, MicroParams};
use gbm_calibrate::model::Model;
use gbm_calibrate::solver::boundary::{outline_points, OutlinePoint, Pressure};
use gbm_calibrate::solver::Solver;
use gbm_calibrate::specimen::geometry::Vec2;
use gbm_calibrate::specimen::mineral::{contact_type, Mineral};
use gbm_calibrate::specimen::{Shape, Specimen, SpecimenSpec};

/// Two quartz grains, 2 mm × 1 mm each, glued along the horizontal edge y = 0 (grain 0 below,
/// grain 1 above): the paper's Fig. 8 set-up.
pub fn two_grains(params: &MicroParams) -> Model {
    two_zoned_grains(params, DEFAULT_DIVISIONS)
}

/// [`two_grains`] meshed with `divisions` zone faces per grain side.
pub fn two_zoned_grains(params: &MicroParams, divisions: usize) -> Model {
    let spec = SpecimenSpec {
        shape: Shape::Rectangle {
            width: 0.002,
            height: 0.002,
        },
        grain_size: 0.001,
        seed: 0,
        lloyd_iterations: 0,
        mineral: Some(Mineral::Quartz),
    };
    let seeds = [Vec2::new(0.0, -0.0005), Vec2::new(0.0, 0.0005)];
    let specimen = Specimen::from_seeds(&spec, &seeds, |a| vec![Mineral::Quartz; a.len()]);
    let model = Model::zoned(specimen, params, divisions);
    assert_eq!(model.contacts.len(), 1, "one glued edge");
    model
}

/// The law of the quartz–quartz contact.
pub fn quartz_law(model: &Model) -> ContactLaw {
    model.laws[contact_type(Mineral::Quartz, Mineral::Quartz)]
}

/// The grain above the contact.
pub fn upper(model: &Model) -> usize {
    if model.specimen.grains[0].centroid.y > 0.0 {
        0
    } else {
        1
    }
}

/// Holds the lower grain still and the upper grain rigidly translated by `(ux, uy)`, as in a
/// shear box: the contact sees exactly that jump. Returns the mean opening, slip, σ and τ of
/// the contact.
pub fn hold_upper_at(solver: &mut Solver, ux: f64, uy: f64) -> (f64, f64, f64, f64) {
    let up = upper(&solver.model);
    hold(solver, 1 - up, 0.0, 0.0);
    hold(solver, up, ux, uy);
    solver.relax(1e-9, 4000);
    mean_tractions(solver)
}

/// Holds every degree of freedom of grain `g` at the rigid translation (ux, uy).
pub fn hold(solver: &mut Solver, g: usize, ux: f64, uy: f64) {
    let m = &solver.model;
    for (dof, value) in m.kinematics.translation(&m.mesh, g, ux, uy) {
        solver.prescribe(dof, value);
    }
}

pub fn mean_tractions(solver: &Solver) -> (f64, f64, f64, f64) {
    let p = &solver.model.points;
    let n = p.sigma.len() as f64;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
    (
        mean(&p.opening),
        mean(&p.slip),
        mean(&p.sigma),
        mean(&p.tau),
    )
}

/// Evans–Marathe softening curve as docs/reference/physics.md §1 writes it.
pub fn chi(d: f64) -> f64 {
    let (a, b, c) = (0.63, 1.8, 6.0);
    (1.0 - (a + b - 1.0) / (a + b) * (d * (a + c * b) / ((a + b) * (1.0 - a - b))).exp())
        * (a * (1.0 - d) + b * (1.0 - d).powf(c))
}

/// Parameters that never break (for elastic checks).
pub fn unbreakable() -> MicroParams {
    let mut p = MicroParams::default();
    p.contact.tensile_mpa = 1e6;
    p
}

/// [`two_zoned_grains`] sawn apart along their boundary in a shear box: the lower block held,
/// the upper one under a constant normal stress on its top face, driven along x and free to
/// move vertically.
pub struct ShearBox {
    pub solver: Solver,
    pub upper: usize,
    /// The top face the normal stress acts on.
    pub top: Vec<OutlinePoint>,
    along: Vec<usize>,
}

impl ShearBox {
    /// The box settled under `sigma_n` (Pa).
    pub fn new(params: &MicroParams, divisions: usize, sigma_n: f64) -> Self {
        let mut model = two_zoned_grains(params, divisions);
        model.cut(0);
        let up = upper(&model);
        let top = outline_points(&model, |_, n| n.y > 0.5);
        let load = Pressure {
            points: top.clone(),
            magnitude: sigma_n,
        };
        let mut solver = Solver::new(model, vec![], vec![load]);
        hold(&mut solver, 1 - up, 0.0, 0.0);
        let m = &solver.model;
        let along = m
            .grain_dofs(up)
            .filter(|&i| m.kinematics.translation_axis(i) == Some(0))
            .collect();
        assert!(
            solver.relax(1e-10, 20_000),
            "settles under the normal stress"
        );
        Self {
            solver,
            upper: up,
            top,
            along,
        }
    }

    /// Slides the upper block to `x` in `increments` equal steps, then to equilibrium.
    pub fn slide_to(&mut self, x: f64, increments: usize) {
        for i in 1..=increments {
            for &dof in &self.along {
                self.solver.prescribe(dof, x * i as f64 / increments as f64);
            }
            self.solver.relax(1e-8, 200);
        }
        assert!(
            self.solver.relax(1e-10, 50_000),
            "equilibrium after sliding"
        );
    }
}
