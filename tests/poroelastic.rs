//! Poroelastic verification (docs/reference/physics.md §4): undrained response against Gassmann/Skempton
//! from the assembly's own K, Ks and joint porosity, Ks from the grains alone, B rising as the
//! apertures shrink, and Terzaghi's effective stress in drained biaxial tests.

use gbm_calibrate::lab::hydrostatic::{load_path, modulus, skempton, Drainage, WATER_BULK_MODULUS};
use gbm_calibrate::lab::{self, Conditions, LabSetup, TestKind};
use gbm_calibrate::specimen::mineral::Mineral;

#[test]
fn undrained_response_matches_gassmann_and_the_consistency_check() {
    let setup = LabSetup::default();
    let out = lab::run(TestKind::Poroelastic, &setup, &Conditions::default());
    let p = &out.properties;
    let (k, ku, ks, b, alpha, phi) = (
        p["K_plane_GPa"],
        p["Ku_plane_GPa"],
        p["Ks_plane_GPa"],
        p["B_plane"],
        p["alpha_plane"],
        p["porosity"],
    );
    assert!(
        alpha > 0.0 && alpha < 1.0 && ks > k,
        "α {alpha}, K {k}, Ks {ks}"
    );
    // Gassmann on the plane moduli: 1/M = φ/Kf + (α − φ)/Ks, Ku = K + α²M, B = αM/Ku.
    let kf = WATER_BULK_MODULUS / 1e9;
    let m = 1.0 / (phi / kf + (alpha - phi) / ks);
    let (ku_g, b_g) = (k + alpha * alpha * m, alpha * m / (k + alpha * alpha * m));
    assert!((ku / ku_g - 1.0).abs() < 0.05, "Ku {ku} vs Gassmann {ku_g}");
    assert!((b / b_g - 1.0).abs() < 0.05, "B {b} vs Skempton {b_g}");
    // On the 3-D basis the consistency check holds as far as the frame is isotropic.
    assert!(
        (p["K_check_GPa"] / p["K_GPa"] - 1.0).abs() < 0.05,
        "K {} vs Ku(1 − αB) {}",
        p["K_GPa"],
        p["K_check_GPa"]
    );
    assert!(
        p["B"] <= 1.0 && p["alpha"] > 0.0 && p["alpha"] < 1.0,
        "{p:?}"
    );
}

/// Gassmann's B within 2 % where the water's compressibility matters: a uniform quartz
/// assembly (no mismatch between grains, so its pores deform only with the frame) with
/// joints of 3 µm, on the plane moduli it measures and on the 3-D ones.
#[test]
fn wide_joints_follow_gassmann_within_two_percent() {
    let mut setup = LabSetup {
        mineral: Some(Mineral::Quartz),
        grain_size: 6e-3,
        ..LabSetup::default()
    };
    setup.hydraulics.initial_aperture = 3e-6;
    setup.hydraulics.residual_aperture = 0.5e-6;
    let out = lab::run(TestKind::Poroelastic, &setup, &Conditions::default());
    let p = &out.properties;
    let kf = WATER_BULK_MODULUS / 1e9;
    let phi = p["porosity"];
    let gassmann = |k: f64, ks: f64| {
        let frame = 1.0 / k - 1.0 / ks;
        frame / (frame + phi * (1.0 / kf - 1.0 / ks))
    };
    let plane = gassmann(p["K_plane_GPa"], p["Ks_plane_GPa"]);
    let three = gassmann(p["K_GPa"], p["Ks_GPa"]);
    assert!(plane < 0.97, "the water matters: B {plane} (φ {phi})");
    assert!(
        (p["B_plane"] / plane - 1.0).abs() < 0.02,
        "plane B {} vs Gassmann {plane}",
        p["B_plane"]
    );
    assert!(
        (p["B"] / three - 1.0).abs() < 0.02,
        "3-D B {} vs Gassmann {three}",
        p["B"]
    );
}

/// Skempton's B never exceeds 1 with open microcracks, whatever their compliance θ: they
/// soften tension as they soften compression, so the grains' mismatch under an unjacketed
/// load closes as many as it opens (with tension as stiff as the bond, B was 1.013 at θ = 30).
#[test]
fn skempton_b_stays_at_most_one_over_the_closure_range() {
    use gbm_calibrate::model::physics::mechanism;
    use rayon::prelude::*;
    let limit = mechanism("crack_closure").unwrap().limit;
    let thetas = [0.0, 1.0, 5.0, 20.0, limit];
    let b: Vec<(f64, f64)> = thetas
        .par_iter()
        .map(|&theta| {
            let mut setup = LabSetup {
                grain_size: 8e-3,
                ..LabSetup::default()
            };
            setup.params.physics.crack_closure = theta;
            let p = lab::run(TestKind::Poroelastic, &setup, &Conditions::default()).properties;
            (p["B"], p["B_plane"])
        })
        .collect();
    for (&theta, &(b, b_plane)) in thetas.iter().zip(&b) {
        assert!(
            b <= 1.0 && b_plane <= 1.0,
            "θ {theta}: B {b}, in-plane {b_plane}"
        );
    }
}

/// Unjacketed, the joints feel no change of effective stress: Ks is the grains' own bulk
/// modulus (2-D plane strain, λ + G), exactly for one mineral and between the Reuss and Voigt
/// averages for LdB's four. For one mineral the contacts carry nothing and the joints keep
/// their volume: the fluid loads every grain on its whole boundary, the faces too short for
/// a contact included (without them, the joints lost 0.14 % of their volume here).
#[test]
fn unjacketed_modulus_is_the_grains_own() {
    let k2d = |m: Mineral| {
        let d = m.data();
        d.young / (2.0 * (1.0 + d.poisson) * (1.0 - 2.0 * d.poisson))
    };
    let quartz = LabSetup {
        mineral: Some(Mineral::Quartz),
        ..LabSetup::default()
    };
    let out = lab::run(TestKind::Unjacketed, &quartz, &Conditions::default());
    let ks = out.properties["Ks_plane_GPa"] * 1e9;
    assert!(
        (ks / k2d(Mineral::Quartz) - 1.0).abs() < 0.01,
        "Ks {ks:.4e} vs {:.4e}",
        k2d(Mineral::Quartz)
    );
    let sigma = &out.states[0].model.points.sigma;
    let mean = sigma.iter().sum::<f64>() / sigma.len() as f64;
    assert!(
        mean.abs() < 1e-3 * 10e6,
        "mean contact stress {mean:.3e} Pa"
    );
    let path = load_path(&quartz, Drainage::Unjacketed);
    let change = path[path.len() - 1].porosity / path[0].porosity - 1.0;
    assert!(change.abs() < 1e-4, "joint volume changed by {change:.3e}");

    let ldb = LabSetup::default();
    let ks = modulus(&load_path(&ldb, Drainage::Unjacketed));
    let model = ldb.model(ldb.rectangle());
    let area = model.specimen.area();
    let (mut voigt, mut reuss) = (0.0, 0.0);
    for g in &model.specimen.grains {
        voigt += g.area / area * k2d(g.mineral);
        reuss += g.area / area / k2d(g.mineral);
    }
    let reuss = 1.0 / reuss;
    assert!(
        ks > 0.97 * reuss && ks < 1.03 * voigt,
        "Ks {ks:.4e} outside [{reuss:.4e}, {voigt:.4e}]"
    );
}

/// However soft the joints (the normal-stiffness multiplier over the calibration's whole range), the sealed
/// fluid never takes more than the confinement, and the specimen stays whole: B ≤ 1.
#[test]
fn skempton_b_stays_at_most_one_over_the_stiffness_range() {
    use rayon::prelude::*;
    let stiffness = [0.3, 1.0, 30.0];
    let results: Vec<(f64, usize)> = stiffness
        .par_iter()
        .map(|&kn| {
            let mut setup = LabSetup::default();
            setup.params.contact.stiffness_n = kn;
            let out = lab::run(TestKind::Undrained, &setup, &Conditions::default());
            (
                out.properties["B_plane"],
                out.states[0].model.broken_contacts(),
            )
        })
        .collect();
    for (kn, (b, broken)) in stiffness.iter().zip(results) {
        assert!(b <= 1.0 && b > 0.5, "stiffness n {kn}: B {b}");
        assert_eq!(broken, 0, "stiffness n {kn}: the specimen broke");
    }
}

/// Smaller apertures store less fluid, so a sealed specimen builds more pore pressure (F&D Fig. 16).
#[test]
fn smaller_apertures_give_higher_skempton_b() {
    let b = |a0: f64| {
        let mut setup = LabSetup::default();
        setup.hydraulics.initial_aperture = a0;
        setup.hydraulics.residual_aperture = 0.25 * a0;
        skempton(&load_path(&setup, Drainage::Undrained))
    };
    let (wide, narrow) = (b(0.4e-6), b(0.1e-6));
    assert!(narrow > wide, "B {narrow} at 0.1 µm, {wide} at 0.4 µm");
    assert!(wide > 0.5 && narrow <= 1.0);
}

/// Terzaghi: drained biaxial peaks at (σ3, P) = (10, 0), (15, 5), (20, 10) MPa agree within
/// 5 % in effective stress, σ1 − P.
#[test]
fn terzaghi_effective_stress_governs_strength() {
    use rayon::prelude::*;
    let setup = LabSetup::default();
    let peaks: Vec<f64> = [(10e6, 0.0), (15e6, 5e6), (20e6, 10e6)]
        .par_iter()
        .map(|&(s3, p)| {
            let cond = Conditions {
                sigma3: vec![s3],
                dp: None,
                pore_pressure: p,
            };
            lab::run(TestKind::Biaxial, &setup, &cond).properties["peak_MPa"] - p / 1e6
        })
        .collect();
    for p in &peaks[1..] {
        assert!(
            (p / peaks[0] - 1.0).abs() < 0.05,
            "effective peaks {peaks:?}"
        );
    }
}

/// Open microcracks (crack closure, θ) are void along the grain boundaries: at zero stress the
/// joint porosity grows by their opening umax = θ·σ*/kn, linearly in θ, and the sealed fluid
/// in them keeps the undrained response physical. Counting their closure against the flow
/// aperture alone clamped the joints at the residual aperture and sent B to 10.
#[test]
fn open_microcracks_store_fluid() {
    use gbm_calibrate::model::params::MicroParams;
    use gbm_calibrate::model::physics::Physics;
    let undrained = |theta: f64| {
        let setup = LabSetup {
            grain_size: 8e-3,
            params: MicroParams {
                physics: Physics {
                    crack_closure: theta,
                    ..Physics::default()
                },
                ..MicroParams::default()
            },
            ..LabSetup::default()
        };
        lab::run(TestKind::Undrained, &setup, &Conditions::default())
    };
    let porosity = |o: &lab::Outcome| o.curves[0].rows[0][3];
    let (base, few, many) = (undrained(0.0), undrained(3.0), undrained(30.0));
    let (p0, p3, p30) = (porosity(&base), porosity(&few), porosity(&many));
    assert!(
        ((p30 - p0) / (10.0 * (p3 - p0)) - 1.0).abs() < 1e-6 && p3 > 2.0 * p0,
        "porosity {p0} {p3} {p30}"
    );
    let b = many.properties["B_plane"];
    assert!(b > 0.9 && b <= 1.0, "B {b} with θ = 30");
    assert!(many.properties["Ku_GPa"] > 30.0, "{:?}", many.properties);
}
