//! The relation `targets::reach` sets targets aside by: without crack closure the simulated
//! specimen is an isotropic solid at low stress, its drained K = E/(3(1 − 2ν)) from the UCS
//! test's E and ν (all on the 3-D basis), wherever ν is moderate. Crack closure breaks it, as the missing physics must.

use gbm_calibrate::lab::{self, Conditions, LabSetup, TestKind};
use gbm_calibrate::model::params::{ContactScalars, MicroParams};
use gbm_calibrate::model::physics::Physics;

/// Drained K over the isotropic K of the UCS test's E and ν, and that ν.
fn k_over_isotropic(contact: ContactScalars, physics: Physics) -> (f64, f64) {
    let setup = LabSetup {
        grain_size: 8e-3,
        params: MicroParams {
            contact,
            physics,
            ..MicroParams::default()
        },
        ..LabSetup::default()
    };
    let ucs = lab::run(TestKind::Ucs, &setup, &Conditions::default());
    let drained = lab::run(TestKind::Drained, &setup, &Conditions::default());
    let (e, nu) = (ucs.properties["E_GPa"], ucs.properties["nu"]);
    (
        drained.properties["K_GPa"] / (e / (3.0 * (1.0 - 2.0 * nu))),
        nu,
    )
}

#[test]
fn base_specimen_is_isotropic_at_low_stress() {
    // ν′ 0.31 and 0.29 (ν 0.24 and 0.22) at 8 mm grains.
    for ks_kn in [0.6, 1.0] {
        let contact = ContactScalars {
            ks_kn,
            ..ContactScalars::default()
        };
        let (r, nu) = k_over_isotropic(contact, Physics::default());
        assert!(
            nu <= gbm_calibrate::targets::reach::NU_ISOTROPIC_MAX,
            "ν {nu}"
        );
        assert!(
            (r - 1.0).abs() < 0.5 * gbm_calibrate::targets::reach::RELATION_SLACK,
            "ks/kn {ks_kn}: K / (E/(3(1 − 2ν))) = {r}"
        );
    }
}

#[test]
fn crack_closure_softens_the_hydrostatic_response_below_the_isotropic_one() {
    let closure = Physics {
        crack_closure: 5.0,
        ..Physics::default()
    };
    // About 0.77 at this magnitude (E and ν unchanged, K a quarter lower).
    let (r, _) = k_over_isotropic(ContactScalars::default(), closure);
    assert!(r < 0.9, "K / (E/(3(1 − 2ν))) = {r} with closure");
}
