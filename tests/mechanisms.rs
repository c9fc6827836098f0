//! The catalogue's mechanisms against closed forms, and each caught when switched off (the
//! contact-law ones, closure and the bilinear envelope, are checked in the law's unit tests).

mod common;

use common::ShearBox;
use gbm_calibrate::lab::{self, loading::platens, Conditions, LabSetup, TestKind};
use gbm_calibrate::model::mesh::NODE_DOF;
use gbm_calibrate::model::params::MicroParams;
use gbm_calibrate::model::physics::{Physics, DILATION_SLIP};
use gbm_calibrate::solver::boundary::gauge;
use gbm_calibrate::specimen::geometry::Vec2;
use std::collections::BTreeMap;

fn setup(physics: Physics) -> LabSetup {
    LabSetup {
        grain_size: 8e-3,
        params: MicroParams {
            physics,
            ..MicroParams::default()
        },
        ..LabSetup::default()
    }
}

fn rectangle(physics: Physics) -> gbm_calibrate::model::Model {
    let s = setup(physics);
    s.model(s.rectangle())
}

#[test]
fn strength_scatter_has_the_requested_mean_and_spread_per_contact() {
    let cv = 0.4;
    let base = rectangle(Physics::default());
    let model = rectangle(Physics {
        heterogeneity: cv,
        ..Physics::default()
    });
    assert_eq!(base.laws.len(), 10, "one law per type without scatter");
    // One per contact, then one per type for contacts that form later.
    assert_eq!(model.laws.len(), model.contacts.len() + base.laws.len());
    let f: Vec<f64> = model
        .contacts
        .iter()
        .enumerate()
        .map(|(c, k)| model.laws[c].tc / base.laws[k.ctype].tc)
        .collect();
    let n = f.len() as f64;
    let mean = f.iter().sum::<f64>() / n;
    let sd = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // Lognormal of mean 1 and CV 0.4 over a few hundred contacts: mean within 4 standard
    // errors, CV within 20 %.
    assert!((mean - 1.0).abs() < 4.0 * cv / n.sqrt(), "mean {mean}");
    assert!((sd / mean / cv - 1.0).abs() < 0.2, "cv {}", sd / mean);
    // Cohesion and the fracture energies scale with the same factor: a weak contact is not a
    // more ductile one, its softening spans the same openings.
    for (c, k) in model.contacts.iter().enumerate() {
        let (l, b) = (&model.laws[c], &base.laws[k.ctype]);
        let same = |x: f64, y: f64| (x / y - 1.0).abs() < 1e-12;
        assert!(same(l.cc / l.tc, b.cc / b.tc));
        assert!(same(l.gic / l.tc, b.gic / b.tc) && same(l.giic / l.tc, b.giic / b.tc));
        let span =
            |l: &gbm_calibrate::model::params::ContactLaw| l.residual_opening() - l.peak_opening();
        assert!(same(span(l), span(b)));
    }
    // Same seed, same strengths.
    let again = rectangle(Physics {
        heterogeneity: cv,
        ..Physics::default()
    });
    assert!(again
        .laws
        .iter()
        .zip(&model.laws)
        .all(|(a, b)| a.tc == b.tc));
}

#[test]
fn platen_friction_holds_each_contact_point_within_coulomb() {
    let mu = 0.3;
    let mut model = rectangle(Physics {
        platen_friction: mu,
        ..Physics::default()
    });
    let mut top = platens(&model).remove(0);
    assert_eq!(top.friction, mu);
    let n = model.mesh.dof_count();
    let f_at = |platen: &mut gbm_calibrate::solver::boundary::Platen, q: &[f64]| {
        let mut f = vec![0.0; n];
        platen.add_forces(q, &mut f);
        let tangential: f64 = (0..n / NODE_DOF).map(|i| f[i * NODE_DOF]).sum();
        (platen.force, tangential)
    };
    // Press the top grains into the platen (rigid shift of every node up), then slide
    // them sideways in small steps: the friction force grows elastically, then stays at
    // μ·N, never above, and resists the slide.
    let mut q = vec![0.0; n];
    for i in 0..n / NODE_DOF {
        q[i * NODE_DOF + 1] = 1e-6;
    }
    let (normal, _) = f_at(&mut top, &q);
    assert!(normal > 0.0);
    let mut last = 0.0;
    for step in 1..=40 {
        for i in 0..n / NODE_DOF {
            q[i * NODE_DOF] = step as f64 * 2e-8;
        }
        let (normal, tangential) = f_at(&mut top, &q);
        assert!(tangential <= 0.0, "friction resists the slide");
        assert!(-tangential <= mu * normal * (1.0 + 1e-9), "step {step}");
        last = -tangential / normal;
    }
    assert!(
        (last - mu).abs() < 1e-9,
        "sliding at the Coulomb limit: {last}"
    );
    // Without friction the platen pushes only along its normal.
    model.physics.platen_friction = 0.0;
    let mut plain = platens(&model).remove(0);
    assert_eq!(f_at(&mut plain, &q).1, 0.0);
}

/// UCS test properties of the 8 mm specimen of the base model, and with `switch_on` applied.
fn ucs_without_and_with(
    switch_on: impl FnOnce(&mut Physics),
) -> (BTreeMap<String, f64>, BTreeMap<String, f64>) {
    let ucs = |physics: Physics| {
        lab::run(TestKind::Ucs, &setup(physics), &Conditions::default()).properties
    };
    let mut on = Physics::default();
    switch_on(&mut on);
    (ucs(Physics::default()), ucs(on))
}

#[test]
fn platen_friction_holds_back_the_lateral_strain_but_not_the_strength_at_failure() {
    let (free, held) = ucs_without_and_with(|p| p.platen_friction = 0.3);
    // Stuck ends hold back the specimen's lateral expansion (measured ν 0.32 → 0.28; a
    // switched-off mechanism would not move it).
    assert!(
        held["nu"] < 0.95 * free["nu"],
        "ν {} → {}",
        free["nu"],
        held["nu"]
    );
    // The 2.5:1 specimen fails in its middle at nearly the same load (206 → 201 MPa). The
    // load its gripped fragments carry afterwards (up to 630 MPa) is not its strength.
    let ratio = held["UCS_MPa"] / free["UCS_MPa"];
    assert!(
        (ratio - 1.0).abs() < 0.05,
        "UCS {} → {}",
        free["UCS_MPa"],
        held["UCS_MPa"]
    );
}

/// Shear dilation on a sawn joint: two blocks sawn apart slide 20 µm under a constant normal
/// stress of 10 MPa, and the upper one rises by tan ψ times the critical slip (5 µm) that its
/// asperities are ridden over for (docs/reference/physics.md §1); without dilation it does not rise.
#[test]
fn a_sawn_joint_under_constant_normal_stress_rises_by_its_dilation() {
    let rise = |psi: f64| {
        let mut params = MicroParams::default();
        params.physics.shear_dilation = psi;
        let mut shear_box = ShearBox::new(&params, 0, 10e6);
        let up = Vec2::new(0.0, 1.0);
        let before = gauge(&shear_box.top, &shear_box.solver.u, up);
        shear_box.slide_to(20e-6, 100);
        gauge(&shear_box.top, &shear_box.solver.u, up) - before
    };
    let psi = 10f64;
    let expected = psi.to_radians().tan() * DILATION_SLIP;
    let (plain, dilated) = (rise(0.0), rise(psi));
    assert!(
        (dilated / expected - 1.0).abs() < 0.02,
        "rise {dilated:.4e} for tan ψ·slip {expected:.4e}"
    );
    assert!(
        plain.abs() < 0.01 * expected,
        "no dilation, rise {plain:.3e}"
    );
}

#[test]
fn matrix_storage_lowers_skempton_b_as_the_stored_volume_predicts() {
    let run = |m: f64| {
        let mut s = setup(Physics {
            matrix_storage: m,
            ..Physics::default()
        });
        // Joints wide enough to stay far from their residual aperture: a constant joint
        // compliance, as the linearised balance below assumes.
        s.hydraulics.initial_aperture = 2e-6;
        lab::run(TestKind::Poroelastic, &s, &Conditions::default()).properties
    };
    let base = run(0.0);
    let stored = run(0.002);
    let (b0, b1) = (base["B"], stored["B"]);
    assert!(b1 < b0 - 0.05, "B {b0} → {b1}");
    // Linearised mass balance of the sealed fluid, Δp = Kw·(−ΔVj)/(Vj + Vm): with the joints
    // as compliant as before, 1/B − 1 grows in proportion to the fluid volume (Vj + Vm)/Vj.
    let porosity = base["porosity"];
    let predicted = (1.0 / b0 - 1.0) * (porosity + 0.002) / porosity;
    let measured = 1.0 / b1 - 1.0;
    assert!(
        (measured / predicted - 1.0).abs() < 0.25,
        "1/B − 1: measured {measured}, predicted {predicted}"
    );
}

/// A test a mechanism does not reach (`TestKind::feels`) gives exactly the base model's
/// results with it on, and one it reaches does not: the diagnosis leaves the first out of
/// that mechanism's evidence.
#[test]
fn a_mechanism_changes_exactly_the_tests_it_is_said_to_reach() {
    use gbm_calibrate::model::physics::MECHANISMS;
    let cases = [
        ("matrix_storage", TestKind::Brazilian, TestKind::Undrained),
        ("platen_friction", TestKind::Undrained, TestKind::Brazilian),
    ];
    for (id, untouched, touched) in cases {
        let m = MECHANISMS.iter().find(|m| m.id.name() == id).expect(id);
        assert!(!untouched.feels(m.id) && touched.feels(m.id), "{id}");
        let mut physics = Physics::default();
        *(m.field)(&mut physics) = m.typical;
        let props = |test: TestKind, physics: Physics| {
            lab::run(test, &setup(physics), &Conditions::default()).properties
        };
        let bits = |p: BTreeMap<String, f64>| -> Vec<(String, u64)> {
            p.into_iter().map(|(k, v)| (k, v.to_bits())).collect()
        };
        assert_eq!(
            bits(props(untouched, Physics::default())),
            bits(props(untouched, physics)),
            "{id} on the {untouched} test"
        );
        assert_ne!(
            bits(props(touched, Physics::default())),
            bits(props(touched, physics)),
            "{id} on the {touched} test"
        );
    }
}
