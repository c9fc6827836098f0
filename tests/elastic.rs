//! Elastic verification: linearity of an unbreakable assembly, the grains' plane-strain modulus
//! recovered with stiff contacts, and the Brazilian disc's centre stress.

mod common;

use common::unbreakable;
use gbm_calibrate::lab::analysis::basis::young_poisson;
use gbm_calibrate::lab::loading::platens;
use gbm_calibrate::lab::LabSetup;
use gbm_calibrate::model::{ContactKind, Model};
use gbm_calibrate::solver::boundary::{gauge, End};
use gbm_calibrate::solver::Solver;
use gbm_calibrate::specimen::mineral::Mineral;
use gbm_calibrate::specimen::Shape;
use std::f64::consts::PI;

fn platen_solver(model: Model) -> Solver {
    let platens = platens(&model);
    Solver::new(model, platens, vec![])
}

/// Compresses to a total platen travel `travel` and relaxes; returns (axial stress, axial
/// strain, lateral strain) with strains from the specimen's own outline (extension
/// negative). The specimen is [`small_rectangle`]'s.
fn compress(s: &mut Solver, travel: f64) -> (f64, f64, f64) {
    for p in &mut s.platens {
        p.advance = 0.5 * travel;
    }
    assert!(s.relax(1e-5, 50_000), "equilibrium reached");
    read(s)
}

fn small_rectangle() -> LabSetup {
    LabSetup {
        params: unbreakable(),
        rect_width: 0.03,
        rect_height: 0.06,
        ..LabSetup::default()
    }
}

#[test]
fn unbreakable_assembly_is_linear() {
    let setup = small_rectangle();
    let mut s = platen_solver(setup.model(setup.rectangle()));
    let (s1, e1, _) = compress(&mut s, 1e-5);
    let (s2, e2, _) = compress(&mut s, 3e-5);
    let (m1, m2) = (s1 / e1, s2 / e2);
    assert!(s2 > 2.5 * s1, "the load grows with the travel");
    assert!(
        (m2 / m1 - 1.0).abs() < 0.005,
        "secant moduli {m1:.4e} and {m2:.4e}"
    );
    assert!(s.model.crack_counts() == (0, 0, 0));
}

/// [`small_rectangle`] with the default, breakable contacts and crack closure θ.
fn breakable_rectangle(theta: f64) -> LabSetup {
    let mut setup = small_rectangle();
    setup.params = Default::default();
    setup.params.physics.crack_closure = theta;
    setup
}

/// Equilibrium without time steps (the loading machine's pre-load) is the state the time
/// steps relax to: the same platen force and strains, for uniform-strain and zoned grains,
/// with the contacts' nonlinear pre-peak law and crack closure on.
#[test]
fn equilibrium_without_time_steps_is_where_the_time_steps_relax_to() {
    use gbm_calibrate::solver::implicit::Stiffness;
    for zones in [0, 1] {
        let mut setup = breakable_rectangle(3.0);
        setup.zone_divisions = zones;
        let model = setup.model(setup.rectangle());
        let travel = 1.2e-5;
        let mut stepped = platen_solver(model.clone());
        // Slowly, as the loading machine does: a sudden travel would crack contacts.
        let relaxed = {
            let steps = 20_000;
            for _ in 0..steps {
                for p in &mut stepped.platens {
                    p.advance += 0.5 * travel / steps as f64;
                }
                stepped.step();
            }
            assert!(stepped.relax(1e-7, 400_000), "the time steps relax");
            assert_eq!(stepped.cracks.len(), 0);
            read(&stepped)
        };
        let mut implicit = platen_solver(model);
        let mut stiffness = Stiffness::of_intact(&implicit).expect("K0 factorises");
        for p in &mut implicit.platens {
            p.advance = 0.5 * travel;
        }
        assert!(
            implicit.equilibrate(&mut stiffness, 1e-7, 100),
            "Newton converges"
        );
        let at_rest = read(&implicit);
        assert_eq!(implicit.cracks.len(), 0);
        assert!(
            relaxed.0 > 10e6,
            "a load well into the pre-peak law: {relaxed:?}"
        );
        let (a, b) = (relaxed, at_rest);
        for (a, b) in [(a.0, b.0), (a.1, b.1), (a.2, b.2)] {
            assert!(
                (a / b - 1.0).abs() < 1e-4,
                "zones {zones}: stepped {a:e}, at rest {b:e}"
            );
        }
    }
}

/// An equilibrium the iteration cannot reach without cracking a contact is refused (the
/// loading machine then hands the state to the time steps), with open microcracks too, whose
/// stiffness the iteration takes afresh: an iterate that cracked a contact once made that
/// stiffness unavailable and the iteration panicked (v0.7.0 before its release).
#[test]
fn an_equilibrium_beyond_the_first_crack_is_refused() {
    use gbm_calibrate::solver::implicit::Stiffness;
    for theta in [0.0, 5.0] {
        let mut setup = breakable_rectangle(theta);
        setup.params.contact.stiffness_n = 1.25;
        let mut s = platen_solver(setup.model(setup.rectangle()));
        let mut stiffness = Stiffness::of_intact(&s).expect("an intact model's stiffness");
        for p in &mut s.platens {
            p.advance = 0.5 * 4e-4;
        }
        assert!(!s.equilibrate(&mut stiffness, 1e-7, 200), "θ {theta}");
        assert!(!s.cracks.is_empty(), "θ {theta}: refused for its crack");
    }
}

/// Axial stress, axial and lateral strain of a [`small_rectangle`] solver as it stands.
fn read(s: &Solver) -> (f64, f64, f64) {
    let stress = 0.5 * (s.platens[0].force + s.platens[1].force) / 0.03;
    let axial = -(gauge(&s.platens[0].points, &s.u, End::Top.outward())
        + gauge(&s.platens[1].points, &s.u, End::Bottom.outward()))
        / 0.06;
    let side = |sign: f64| {
        let pts =
            gbm_calibrate::solver::boundary::outline_points(&s.model, |_, n| n.x * sign > 0.9);
        gauge(
            &pts,
            &s.u,
            gbm_calibrate::specimen::geometry::Vec2::new(sign, 0.0),
        )
    };
    (stress, axial, -(side(1.0) + side(-1.0)) / 0.03)
}

#[test]
fn stiff_contacts_recover_the_grains_plane_strain_modulus() {
    let mut setup = small_rectangle();
    setup.mineral = Some(Mineral::Quartz);
    setup.params.contact.stiffness_n = 2000.0;
    let mut s = platen_solver(setup.model(setup.rectangle()));
    let (stress, axial, lateral) = compress(&mut s, 2e-5);
    let q = Mineral::Quartz.data();
    let plane_strain = q.young / (1.0 - q.poisson * q.poisson);
    let e = stress / axial;
    assert!(
        (e / plane_strain - 1.0).abs() < 0.05,
        "E = {e:.4e}, grains {plane_strain:.4e}"
    );
    // And the plane-strain Poisson's ratio ν/(1 − ν).
    let nu = -lateral / axial;
    let nu_ps = q.poisson / (1.0 - q.poisson);
    assert!((nu - nu_ps).abs() < 0.02, "ν = {nu:.4}, grains {nu_ps:.4}");
    // Through the conversion of docs/reference/physics.md §6, the mineral's own 3-D E and ν.
    let (e3, nu3) = young_poisson(e, nu);
    assert!(
        (e3 / q.young - 1.0).abs() < 0.02,
        "E {e3:.4e} vs quartz {:.4e}",
        q.young
    );
    assert!(
        (nu3 - q.poisson).abs() < 0.02,
        "ν {nu3:.4} vs quartz {}",
        q.poisson
    );
}

/// The drained test's 3-D K of a quartz assembly with stiff contacts is quartz's own bulk
/// modulus E/(3(1 − 2ν)): its plane-strain K₂ less G/3, with the shear modulus G its shear
/// increment measures.
#[test]
fn stiff_contacts_give_the_minerals_3d_bulk_modulus() {
    use gbm_calibrate::lab::{self, Conditions, TestKind};
    let mut setup = small_rectangle();
    setup.mineral = Some(Mineral::Quartz);
    setup.params.contact.stiffness_n = 2000.0;
    let out = lab::run(TestKind::Drained, &setup, &Conditions::default());
    let q = Mineral::Quartz.data();
    let k = q.young / (3.0 * (1.0 - 2.0 * q.poisson)) / 1e9;
    let g = q.young / (2.0 * (1.0 + q.poisson)) / 1e9;
    let p = &out.properties;
    assert!(
        (p["K_GPa"] / k - 1.0).abs() < 0.02,
        "K {} vs quartz {k}",
        p["K_GPa"]
    );
    assert!(
        (p["G_GPa"] / g - 1.0).abs() < 0.02,
        "G {} vs quartz {g}",
        p["G_GPa"]
    );
    assert!(p["K_plane_GPa"] > p["K_GPa"], "{p:?}");
}

/// Hondros: at the centre of a diametrically loaded disc σxx = 2F/(π·d·b), tensile; the
/// mean over the grains within 0.15 d of the centre, for uniform-strain and zoned grains.
#[test]
fn brazilian_centre_stress_matches_the_elastic_solution() {
    for (zones, tol) in [(0, 0.10), (1, 0.05)] {
        let setup = LabSetup {
            params: unbreakable(),
            zone_divisions: zones,
            ..LabSetup::default()
        };
        let d = setup.disc_diameter;
        let mut s = platen_solver(setup.model(Shape::Disc { diameter: d }));
        for p in &mut s.platens {
            p.advance = 0.5 * 2e-5;
        }
        // Between frictionless platens a disc may roll: a near-mechanism that keeps a small
        // unbalanced force, at a load steady to well under 1 %.
        assert!(s.relax(2e-4, 50_000), "equilibrium reached");
        let force = 0.5 * (s.platens[0].force + s.platens[1].force);
        let (mut sum, mut area) = (0.0, 0.0);
        for (g, grain) in s.model.specimen.grains.iter().enumerate() {
            if grain.centroid.norm() < 0.15 * d {
                sum += s.model.grain_stress(&s.u, g)[0] * grain.area;
                area += grain.area;
            }
        }
        let centre = sum / area;
        let hondros = 2.0 * force / (PI * d);
        eprintln!("zones {zones}: {:.4}", centre / hondros);
        assert!(
            (centre / hondros - 1.0).abs() < tol,
            "zones {zones}: σxx {centre:.4e} vs 2F/(πd) {hondros:.4e}"
        );
    }
}

/// The CSCBD slit is a cut, not a bond: its faces never carry tension, and where the load
/// closes it they carry compression (they interpenetrated freely when the slit had no
/// contacts). At the pure mode-II angle, 27.2° to the load, the mean normal stress across a
/// slit is nil (NI = 0) and its faces barely touch; at 45° the disc's stress field presses
/// them together (σn ≈ (6 sin²θ − 2 cos²θ)·F/(πd) > 0).
#[test]
fn the_slit_faces_carry_compression_where_the_load_closes_them() {
    let setup = LabSetup {
        params: unbreakable(),
        ..LabSetup::default()
    };
    let d = setup.disc_diameter;
    let faces = |angle: f64| {
        let mut s = platen_solver(setup.model(Shape::NotchedDisc {
            diameter: d,
            half_length: 0.3 * d / 2.0,
            angle: angle.to_radians(),
        }));
        for p in &mut s.platens {
            p.advance = 0.5 * 2e-5;
        }
        s.relax(2e-4, 50_000);
        let m = &s.model;
        (0..m.points.sigma.len())
            .filter(|&k| m.contacts[m.points.contact[k] as usize].kind == ContactKind::Slit)
            .map(|k| m.points.sigma[k])
            .collect::<Vec<f64>>()
    };
    for angle in [27.2, 45.0] {
        let f = faces(angle);
        assert!(!f.is_empty(), "{angle}°: the slit has faces");
        assert!(
            f.iter().all(|&x| x <= 0.0),
            "{angle}°: no tension across the cut: {f:?}"
        );
        if angle == 45.0 {
            let closed = f.iter().filter(|&&x| x < 0.0).count();
            assert!(
                2 * closed > f.len(),
                "{angle}°: most faces pressed together: {f:?}"
            );
        }
    }
}
