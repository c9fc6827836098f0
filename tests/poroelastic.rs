//! Poroelastic verification (physics.md §4): undrained response against Gassmann/Skempton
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
        p["K_GPa"],
        p["Ku_GPa"],
        p["Ks_GPa"],
        p["B"],
        p["alpha"],
        p["porosity"],
    );
    assert!(
        alpha > 0.0 && alpha < 1.0 && ks > k,
        "α {alpha}, K {k}, Ks {ks}"
    );
    // Gassmann: 1/M = φ/Kf + (α − φ)/Ks, Ku = K + α²M, B = αM/Ku.
    let kf = WATER_BULK_MODULUS / 1e9;
    let m = 1.0 / (phi / kf + (alpha - phi) / ks);
    let (ku_g, b_g) = (k + alpha * alpha * m, alpha * m / (k + alpha * alpha * m));
    assert!((ku / ku_g - 1.0).abs() < 0.05, "Ku {ku} vs Gassmann {ku_g}");
    assert!((b / b_g - 1.0).abs() < 0.05, "B {b} vs Skempton {b_g}");
    assert!(
        (p["K_check_GPa"] / k - 1.0).abs() < 0.05,
        "K {k} vs Ku(1 − αB) {}",
        p["K_check_GPa"]
    );
}

/// Unjacketed, the joints feel no change of effective stress: Ks is the grains' own bulk
/// modulus (2-D plane strain, λ + G), exactly for one mineral and between the Reuss and Voigt
/// averages for LdB's four.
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
    let ks = modulus(&load_path(&quartz, Drainage::Unjacketed));
    assert!(
        (ks / k2d(Mineral::Quartz) - 1.0).abs() < 0.05,
        "Ks {ks:.4e} vs {:.4e}",
        k2d(Mineral::Quartz)
    );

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
    let b = many.properties["B"];
    assert!(b > 0.9 && b < 1.05, "B {b} with θ = 30");
    assert!(many.properties["Ku_GPa"] > 30.0, "{:?}", many.properties);
}
