//! Large displacements of broken boundaries (docs/reference/physics.md §5): sawn blocks sliding 15 % of
//! a grain on their residual friction, and fragments that meet again getting a new contact.

mod common;

use common::{hold, quartz_law, two_zoned_grains, upper, ShearBox};
use gbm_calibrate::model::params::MicroParams;
use gbm_calibrate::model::{ContactKind, Model};
use gbm_calibrate::solver::Solver;
use gbm_calibrate::specimen::geometry::{
    polygon_area, polygon_centroid, polygon_second_moments, Vec2,
};
use gbm_calibrate::specimen::mineral::Mineral;
use gbm_calibrate::specimen::{Grain, OutlineEdge, Shape, Specimen, SpecimenSpec};

/// Normal force (compression positive) and shear force over the points of the contacts of
/// `kind`, per metre of thickness.
fn contact_forces(model: &Model, kind: ContactKind) -> (f64, f64) {
    let p = &model.points;
    (0..p.contact.len())
        .filter(|&k| model.contacts[p.contact[k] as usize].kind == kind)
        .fold((0.0, 0.0), |(n, t), k| {
            (n - p.sigma[k] * p.weight[k], t + p.tau[k] * p.weight[k])
        })
}

/// Two 2 mm × 1 mm quartz blocks sawn apart along their boundary slide 15 % of a grain size
/// (0.15 mm, past the outermost integration points of the finest mesh) under a constant
/// normal stress of 10 MPa: the shear force is the residual friction law's, tan φres times
/// the normal force, and the strip of face each block has slid off carries nothing. With small displacements the blocks would still press each
/// other there, through the air past the other's end.
#[test]
fn sawn_blocks_slide_past_a_seventh_of_a_grain_on_their_residual_friction() {
    let (width, grain, sigma_n) = (0.002, 0.001, 10e6);
    let slide = 0.15 * grain;
    for divisions in [0, 4] {
        let mut shear_box = ShearBox::new(&MicroParams::default(), divisions, sigma_n);
        shear_box.slide_to(slide, 200);
        let solver = &shear_box.solver;
        let tan_phi = quartz_law(&solver.model).tan_phi_res;
        let m = &solver.model;
        let (normal, shear) = contact_forces(m, ContactKind::Bond);
        let applied = sigma_n * width;
        assert!(
            (normal / applied - 1.0).abs() < 0.01,
            "normal force {normal:.4e} for {applied:.4e}, divisions {divisions}"
        );
        assert!(
            (shear.abs() / normal / tan_phi - 1.0).abs() < 0.01,
            "friction {} for tan φres {tan_phi}, divisions {divisions}",
            shear.abs() / normal
        );
        // The blocks overlap on [−1 mm + slide, 1 mm]; outside it a point faces nothing.
        let p = &m.points;
        let mut uncovered = 0;
        for k in 0..p.contact.len() {
            let x = p.anchor_a[k].position(&m.mesh, &solver.u).x;
            if x < -0.5 * width + slide - 1e-9 || x > 0.5 * width + 1e-9 {
                uncovered += 1;
                assert!(
                    p.sigma[k] == 0.0 && p.tau[k] == 0.0,
                    "point {k} at x = {x:.3e} past the other block carries σ {} τ {}",
                    p.sigma[k],
                    p.tau[k]
                );
            }
        }
        if divisions == 4 {
            assert!(
                uncovered > 0,
                "the finest mesh has points in the uncovered strip"
            );
        }
    }
}

/// The sawn blocks of the test above with the upper one held rigidly, pressed 0.1 µm into
/// the lower and slid 15 % of a grain size: where they still overlap a point carries kn·δ, and
/// where the upper block has slid off, nothing. Small displacements would press the
/// uncovered strip just as hard, against a face that is no longer there.
#[test]
fn a_point_slid_past_the_other_blocks_end_carries_nothing() {
    let (width, grain, closure) = (0.002, 0.001, 0.1e-6);
    let slide = 0.15 * grain;
    let mut model = two_zoned_grains(&MicroParams::default(), 4);
    model.cut(0);
    let kn = quartz_law(&model).kn;
    let up = upper(&model);
    let mut solver = Solver::new(model, vec![], vec![]);
    hold(&mut solver, 1 - up, 0.0, 0.0);
    let increments = 100;
    for i in 1..=increments {
        hold(
            &mut solver,
            up,
            slide * i as f64 / increments as f64,
            -closure,
        );
        solver.relax(1e-9, 100);
    }
    let m = &solver.model;
    let p = &m.points;
    let (mut covered, mut uncovered) = (0, 0);
    for k in 0..p.contact.len() {
        let x = p.anchor_a[k].position(&m.mesh, &solver.u).x;
        if x < -0.5 * width + slide || x > 0.5 * width {
            uncovered += 1;
            assert!(p.sigma[k] == 0.0, "point {k} at {x:.3e}: σ {}", p.sigma[k]);
        } else {
            covered += 1;
            assert!(
                (-p.sigma[k] / (kn * closure) - 1.0).abs() < 1e-6,
                "point {k} at {x:.3e}: σ {} for kn·δ {}",
                p.sigma[k],
                kn * closure
            );
        }
    }
    assert!(covered > 0 && uncovered > 0);
}

/// A square quartz grain of side `s` with its lower left corner at `corner`.
fn square(corner: Vec2, s: f64) -> Grain {
    let polygon = vec![
        corner,
        corner + Vec2::new(s, 0.0),
        corner + Vec2::new(s, s),
        corner + Vec2::new(0.0, s),
    ];
    let centroid = polygon_centroid(&polygon);
    Grain {
        area: polygon_area(&polygon),
        moments: polygon_second_moments(&polygon, centroid),
        centroid,
        polygon,
        mineral: Mineral::Quartz,
    }
}

/// Two 1 mm quartz squares side by side, 10 µm apart: no boundary, no contact.
fn apart(divisions: usize, gap: f64) -> Model {
    let s = 0.001;
    let grains = vec![
        square(Vec2::new(-s - 0.5 * gap, 0.0), s),
        square(Vec2::new(0.5 * gap, 0.0), s),
    ];
    let outline_edges = grains
        .iter()
        .enumerate()
        .flat_map(|(g, grain)| {
            let n = grain.polygon.len();
            (0..n).map(move |k| {
                let (p0, p1) = (grain.polygon[k], grain.polygon[(k + 1) % n]);
                OutlineEdge {
                    grain: g,
                    p0,
                    p1,
                    normal: Vec2::new(p1.y - p0.y, p0.x - p1.x).unit(),
                }
            })
        })
        .collect();
    let specimen = Specimen {
        spec: SpecimenSpec {
            shape: Shape::Rectangle {
                width: 2.0 * s + gap,
                height: s,
            },
            grain_size: s,
            seed: 0,
            lloyd_iterations: 0,
            mineral: Some(Mineral::Quartz),
        },
        grains,
        edges: vec![],
        wetted_edges: vec![],
        outline_edges,
    };
    Model::zoned(specimen, &MicroParams::default(), divisions)
}

/// Two grains that share no boundary are pushed together across their 10 µm gap and then
/// 0.2 µm into each other: they get a new contact, found on the grid as they approach, whose
/// normal force is kn·h·δ for the overlap δ (h = 1 mm, the faces' length). Without it the
/// grains would pass through each other unresisted.
#[test]
fn grains_that_meet_get_a_new_contact_with_the_normal_stiffness() {
    let (gap, overlap, h) = (10e-6, 0.2e-6, 0.001);
    for divisions in [0, 2] {
        let model = apart(divisions, gap);
        assert!(model.contacts.is_empty());
        let kn = quartz_law(&model).kn;
        let mut solver = Solver::new(model, vec![], vec![]);
        hold(&mut solver, 1, 0.0, 0.0);
        let increments = 100;
        for i in 1..=increments {
            hold(
                &mut solver,
                0,
                (gap + overlap) * i as f64 / increments as f64,
                0.0,
            );
            solver.relax(1e-9, 200);
        }
        let m = &solver.model;
        assert!(
            !m.contacts.is_empty(),
            "a new contact, divisions {divisions}"
        );
        assert!(m.contacts.iter().all(|c| c.kind == ContactKind::Fresh));
        let (normal, shear) = contact_forces(m, ContactKind::Fresh);
        let expected = kn * h * overlap;
        assert!(
            (normal / expected - 1.0).abs() < 0.02,
            "normal force {normal:.4e} for kn·h·δ = {expected:.4e}, divisions {divisions}"
        );
        assert!(
            shear.abs() < 1e-9 * normal,
            "no slip, no shear: {shear:.3e}"
        );
        assert_eq!(m.broken_contacts(), 0, "a new contact is no broken bond");
    }
}
