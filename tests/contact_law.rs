//! Verification of the cohesive contact law through the whole model (two glued grains,
//! displacement control, quasi-static relaxation) against the closed forms of docs/reference/physics.md §1.

mod common;

use common::*;
use gbm_calibrate::model::params::{MicroParams, SOFTENING_INTEGRAL};
use gbm_calibrate::solver::boundary::{outline_points, Pressure};
use gbm_calibrate::solver::Solver;
use std::f64::consts::E;

fn g(x: f64) -> f64 {
    x * (1.0 - x).exp()
}

/// Paper Fig. 8: pull into softening, push into compression, pull again to full breakage; the
/// normal stress follows the analytic law at every station.
#[test]
fn pull_push_pull_follows_the_analytic_law() {
    let model = two_grains(&MicroParams::default());
    let law = quartz_law(&model);
    let mut solver = Solver::new(model, vec![], vec![]);
    let up = E * law.tc / law.kn;
    let ures = up + law.gic / (SOFTENING_INTEGRAL * law.tc);
    let mut path = Vec::new();
    let legs = [
        (0.0, up + 0.3 * (ures - up)),
        (up + 0.3 * (ures - up), -2.0 * up),
        (-2.0 * up, up + 1.2 * (ures - up)),
    ];
    for (from, to) in legs {
        for k in 1..=120 {
            path.push(from + (to - from) * k as f64 / 120.0);
        }
    }
    let mut d_max: f64 = 0.0;
    let (mut softened, mut closed, mut reloaded, mut broke) = (false, false, false, false);
    for uy in path {
        let (u, _, sigma, _) = hold_upper_at(&mut solver, 0.0, uy);
        if u > up {
            d_max = d_max.max(((u - up) / (ures - up)).min(1.0));
        }
        let expected = if u < 0.0 {
            law.kn * u
        } else if d_max >= 1.0 {
            0.0
        } else {
            let u_star = up + d_max * (ures - up);
            law.tc * chi(d_max) * g((u / u_star).min(1.0))
        };
        assert!(
            (sigma - expected).abs() < 5e-3 * law.tc,
            "u = {u:.4e}: σ = {sigma:.6e}, law gives {expected:.6e} (D = {d_max:.3})"
        );
        softened |= d_max > 0.2 && sigma > 0.0;
        closed |= sigma < -law.tc;
        reloaded |= closed && sigma > 0.1 * law.tc;
        broke |= d_max >= 1.0;
    }
    assert!(
        softened && closed && reloaded && broke,
        "the path visits every branch"
    );
}

/// The work done on the softening branch of a monotonic pull equals GIc.
#[test]
fn tensile_softening_energy_is_gic() {
    let model = two_grains(&MicroParams::default());
    let law = quartz_law(&model);
    let mut solver = Solver::new(model, vec![], vec![]);
    let up = law.peak_opening();
    let ures = law.residual_opening();
    let (mut work, mut last) = (0.0, (up, law.tc));
    let n = 400;
    hold_upper_at(&mut solver, 0.0, up);
    for k in 1..=n + 20 {
        let (u, _, sigma, _) =
            hold_upper_at(&mut solver, 0.0, up + (ures - up) * k as f64 / n as f64);
        work += 0.5 * (sigma + last.1) * (u - last.0);
        last = (u, sigma);
    }
    assert!(
        (work / law.gic - 1.0).abs() < 0.02,
        "work {work:.4} J/m², GIc {:.4}",
        law.gic
    );
}

/// Direct shear under constant normal stress σn: peak cc + σn·tanφc, then residual
/// σn·tanφres; the work beyond friction on the softening branch equals GIIc.
#[test]
fn direct_shear_peak_residual_and_energy() {
    for sigma_n in [0.0, 10e6] {
        let model = two_grains(&MicroParams::default());
        let law = quartz_law(&model);
        let top = outline_points(&model, |_, n| n.y > 0.9);
        let mut solver = Solver::new(
            model,
            vec![],
            vec![Pressure {
                points: top,
                magnitude: sigma_n,
            }],
        );
        let fsh = law.cc + sigma_n * law.tan_phi;
        let fres = sigma_n * law.tan_phi_res;
        let sp = E * fsh / law.ks;
        let sres = sp + law.giic / (SOFTENING_INTEGRAL * (fsh - fres));
        let mut uy = 0.0;
        let (mut peak, mut last, mut work) = (0.0f64, (0.0f64, 0.0f64), 0.0f64);
        let (mut tau_end, mut sigma_end) = (0.0, 0.0);
        let n = 600;
        for k in 1..=n {
            let ux = 1.3 * sres * k as f64 / n as f64;
            // Normal stress control: move the upper grain until the contact carries σn.
            let mut state = hold_upper_at(&mut solver, ux, uy);
            for _ in 0..20 {
                let err = -state.2 - sigma_n;
                if err.abs() < 1e-4 * law.tc {
                    break;
                }
                uy += err / law.kn;
                state = hold_upper_at(&mut solver, ux, uy);
            }
            // The slip's sign depends on the edge's orientation; the law is symmetric.
            let (_, s, sigma, tau) = state;
            let (s, tau) = (s.abs(), tau.abs());
            peak = peak.max(tau);
            if s > sp {
                work += 0.5 * ((tau - fres) + (last.1 - fres)) * (s - last.0.max(sp));
            }
            last = (s, tau);
            tau_end = tau;
            sigma_end = -sigma;
        }
        assert!((sigma_end - sigma_n).abs() < 1e-3 * law.tc + 1e-3 * sigma_n);
        assert!(
            (peak / fsh - 1.0).abs() < 0.01,
            "σn {sigma_n}: peak {peak:.4e} vs {fsh:.4e}"
        );
        assert!(
            (tau_end - fres).abs() < 1e-3 * fsh,
            "σn {sigma_n}: residual {tau_end:.4e} vs {fres:.4e}"
        );
        assert!(
            (work / law.giic - 1.0).abs() < 0.02,
            "σn {sigma_n}: work {work:.4} vs GIIc {:.4}",
            law.giic
        );
    }
}

/// Coulomb slip with tension cut-off (docs/reference/physics.md §1): sheared under a constant tension of
/// half its tensile strength, a boundary peaks at cc − 0.5·Tc·tanφc, not at its cohesion.
#[test]
fn direct_shear_under_tension_peaks_on_the_coulomb_line() {
    let model = two_grains(&MicroParams::default());
    let law = quartz_law(&model);
    let mut solver = Solver::new(model, vec![], vec![]);
    let tension = 0.5 * law.tc;
    let fsh = law.cc - tension * law.tan_phi;
    let sp = E * fsh / law.ks;
    // The pre-peak tension branch's opening at σ = Tc/2: x·e^(1−x) = 1/2.
    let mut x = 0.5;
    for _ in 0..50 {
        x -= (g(x) - 0.5) / ((1.0 - x) * (1.0 - x).exp());
    }
    let mut uy = x * law.peak_opening();
    let mut peak = 0.0f64;
    let n = 300;
    for k in 1..=n {
        let ux = 1.5 * sp * k as f64 / n as f64;
        let mut state = hold_upper_at(&mut solver, ux, uy);
        for _ in 0..20 {
            let err = state.2 - tension;
            if err.abs() < 1e-5 * law.tc {
                break;
            }
            uy -= err / (0.5 * law.kn);
            state = hold_upper_at(&mut solver, ux, uy);
        }
        if state.1.abs() <= 1.01 * sp {
            assert!((state.2 - tension).abs() < 1e-3 * law.tc, "σ {}", state.2);
        }
        peak = peak.max(state.3.abs());
    }
    assert!(
        (peak / fsh - 1.0).abs() < 0.01,
        "peak {peak:.4e} vs cc − 0.5·Tc·tanφc = {fsh:.4e} (cc = {:.4e})",
        law.cc
    );
}
