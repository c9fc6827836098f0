//! Targets the base model cannot reach, decided from the targets alone before anything runs.
//!
//! Without crack closure the grain boundaries are linear until they crack, so at low stress
//! the specimen is an isotropic elastic solid: on the 3-D basis its hydrostatic bulk modulus
//! follows from the uniaxial E and ν as K = E / (3(1 − 2ν)) (K₂ = E′/(2(1 − ν′)) in the plane),
//! and its Biot coefficient from K and the grains' Ks as α = 1 − K/Ks. When no E and ν within
//! their tolerances give a K (or α) within its tolerance, the targets measured at low mean
//! stress are out of reach: microcracks that close under the first MPa make the rock softer
//! under hydrostatic load than under the mid-strength uniaxial load where E is measured
//! (docs/reference/ldb-granite.md §3.2). The fit sets those targets aside so that they do not drag E and ν
//! away; the diagnosis takes them up.

use super::{ParamName, Target, Targets};
use crate::lab::TestKind;
use crate::model::physics::MechanismId;
use serde::{Deserialize, Serialize};

/// A target set aside from the base fit, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutOfReach {
    pub target: String,
    pub reason: String,
}

/// How far the simulated specimen may stray from the isotropic relation where ν is moderate
/// (measured within 2 % of the plane relation for ν′ up to 0.31; `tests/reach.rs` holds the
/// 3-D one within 5 %).
pub const RELATION_SLACK: f64 = 0.1;

/// The relation holds where the uniaxial ν is moderate, up to 0.26 (ν′ = 0.35 in the plane).
/// With weak shear springs (ν′ ≈ 0.37 at ks/kn = 0.3, 0.72 at 0.1) the uniaxial test slides
/// grains that the hydrostatic one does not, and K falls up to a half below the relation:
/// where the target's ν reaches past this, only what is out of reach by that half is set
/// aside.
pub const NU_ISOTROPIC_MAX: f64 = 0.26;
const WEAK_SHEAR_SLACK: f64 = 0.5;

/// The acceptable interval of a plain scalar target.
fn interval(t: &Target) -> Option<[f64; 2]> {
    if t.log10 || t.over.is_some() || t.curve.is_some() {
        return None;
    }
    match (t.value, t.tol, t.bounds) {
        (Some(v), Some(tol), _) => Some([v - tol, v + tol]),
        (_, _, Some(b)) => Some(b),
        _ => None,
    }
}

fn find<'a>(
    targets: &'a Targets,
    tests: &[TestKind],
    property: &str,
) -> Option<(&'a Target, [f64; 2])> {
    targets
        .targets
        .iter()
        .filter(|t| tests.contains(&t.test) && t.key() == property)
        .find_map(|t| interval(t).map(|r| (t, r)))
}

/// Whether `name` is among the targets set `aside`.
pub fn is_set_aside(aside: &[OutOfReach], name: &str) -> bool {
    aside.iter().any(|o| o.target == name)
}

/// Whether the fit may switch crack closure on, so that the base model's relation no longer binds.
fn closure_possible(targets: &Targets) -> bool {
    targets.parameters.iter().any(|p| {
        p.name == ParamName::Physics(MechanismId::CrackClosure) && (p.free || p.initial > 0.0)
    })
}

/// The targets of `targets` that the base model cannot reach together with the uniaxial E and ν.
pub fn out_of_reach(targets: &Targets) -> Vec<OutOfReach> {
    let mut out = Vec::new();
    if closure_possible(targets) {
        return out;
    }
    let (Some((_, e)), Some((_, nu))) = (
        find(targets, &[TestKind::Ucs], "E_GPa"),
        find(targets, &[TestKind::Ucs], "nu"),
    ) else {
        return out;
    };
    let slack = if nu[1] > NU_ISOTROPIC_MAX {
        WEAK_SHEAR_SLACK
    } else {
        RELATION_SLACK
    };
    // K = E/(3(1 − 2ν)) rises with E and with ν: the softest allowed solid has both at their
    // lower limits.
    let k_min = e[0] / (3.0 * (1.0 - 2.0 * nu[0])) * (1.0 - slack);
    let why = format!(
        "without crack closure the model's hydrostatic K is near E/(3(1 − 2ν)), at least {k_min:.1} GPa for E and ν within tolerance"
    );
    if let Some((t, k)) = find(
        targets,
        &[TestKind::Poroelastic, TestKind::Drained],
        "K_GPa",
    ) {
        if k[1] < k_min {
            out.push(OutOfReach {
                target: t.name.clone(),
                reason: format!("{why}; the target allows at most {:.1} GPa", k[1]),
            });
        }
    }
    let ks = find(
        targets,
        &[TestKind::Poroelastic, TestKind::Unjacketed],
        "Ks_GPa",
    );
    if let (Some((t, a)), Some((_, ks))) = (find(targets, &[TestKind::Poroelastic], "alpha"), ks) {
        let alpha_max = 1.0 - k_min / ks[1];
        if a[0] > alpha_max {
            out.push(OutOfReach {
                target: t.name.clone(),
                reason: format!(
                    "{why}, so α = 1 − K/Ks is at most {alpha_max:.2} with Ks within tolerance; the target needs at least {:.2}",
                    a[0]
                ),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ldb() -> Targets {
        Targets::from_file(std::path::Path::new("targets/ldb.json")).expect("ldb targets")
    }

    #[test]
    fn ldb_hydrostatic_k_and_alpha_are_out_of_reach() {
        let names: Vec<String> = out_of_reach(&ldb()).into_iter().map(|o| o.target).collect();
        assert_eq!(names, ["K (drained)", "alpha"]);
    }

    #[test]
    fn a_k_consistent_with_e_and_nu_is_reachable() {
        let mut t = ldb();
        for x in t.targets.iter_mut() {
            match x.property.as_str() {
                "K_GPa" => x.value = Some(46.0),
                "alpha" => x.value = Some(0.15),
                _ => {}
            }
        }
        assert!(out_of_reach(&t).is_empty());
    }

    #[test]
    fn nothing_is_set_aside_where_nu_allows_weak_shear_springs() {
        let mut t = ldb();
        for x in t.targets.iter_mut().filter(|x| x.property == "nu") {
            x.tol = Some(0.12);
        }
        assert!(out_of_reach(&t).is_empty());
    }

    #[test]
    fn nothing_is_out_of_reach_when_closure_may_switch_on() {
        let mut t = ldb();
        let mut p = t.parameters[0].clone();
        p.name = ParamName::Physics(MechanismId::CrackClosure);
        p.initial = 0.0;
        p.bounds = [0.0, 0.5];
        p.scale = crate::targets::Scale::Linear;
        t.parameters.push(p);
        assert!(out_of_reach(&t).is_empty());
    }
}
