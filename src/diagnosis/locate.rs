//! Where the calibrated model misses: every scalar target, and every curve cut into segments
//! (UCS curves at the laboratory CI and CD; other curves in thirds of their range), each with
//! a z-score of its standardised residuals, the longest run of one sign, and what the sign
//! means in words.

use crate::lab::TestKind;
use crate::targets::Target;
use serde::{Deserialize, Serialize};

/// One located mismatch.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Mismatch {
    pub test: TestKind,
    pub quantity: String,
    /// The part of the curve ("all" for a scalar target).
    pub range: String,
    /// Segment z: Σe/√n of its noise-scaled residuals (a scalar's own).
    pub z: f64,
    pub points: usize,
    /// Longest run of consecutive residuals of one sign.
    pub run: usize,
    /// Beyond noise: |z| > [`SYSTEMATIC_Z`].
    pub systematic: bool,
    pub words: String,
}

/// |z| above which a mismatch is systematic rather than noise (two-sided p ≈ 0.003).
pub const SYSTEMATIC_Z: f64 = 3.0;

/// What a positive residual (model above laboratory) of a curve kind means.
fn meaning(kind: &str, positive: bool) -> &'static str {
    match (kind, positive) {
        ("axial_strain" | "volumetric_strain" | "drained_volumetric_strain", true) => {
            "model too compliant"
        }
        ("axial_strain" | "volumetric_strain" | "drained_volumetric_strain", false) => {
            "model too stiff"
        }
        ("lateral_strain", true) => "model's lateral strain too small (less dilation)",
        ("lateral_strain", false) => "model's lateral strain too large",
        ("log10_k", true) => "model too permeable",
        ("log10_k", false) => "model not permeable enough",
        ("undrained_pore_pressure", true) => "model's pore pressure too high (B too high)",
        ("undrained_pore_pressure", false) => "model's pore pressure too low",
        (_, true) => "model too high",
        (_, false) => "model too low",
    }
}

fn longest_run(e: &[f64]) -> usize {
    let (mut best, mut run, mut sign) = (0, 0, 0.0f64);
    for &v in e {
        let s = v.signum();
        run = if s == sign && s != 0.0 { run + 1 } else { 1 };
        sign = s;
        best = best.max(run);
    }
    best
}

/// Mismatches of `targets` whose noise-scaled residuals are `e`, strongest first. `ci`, `cd`
/// (MPa) cut the UCS curves where the laboratory's crack initiation and damage lie.
pub fn locate(targets: &[Target], e: &[f64], ci_cd: Option<(f64, f64)>) -> Vec<Mismatch> {
    let mut out = Vec::new();
    let mut curves: Vec<(&str, Vec<usize>)> = Vec::new();
    for (j, t) in targets.iter().enumerate() {
        match &t.curve {
            None => {
                let (z, positive) = (e[j], e[j] > 0.0);
                out.push(Mismatch {
                    test: t.test,
                    quantity: t.name.clone(),
                    range: "all".into(),
                    z,
                    points: 1,
                    run: 1,
                    systematic: z.abs() > SYSTEMATIC_Z,
                    words: format!(
                        "{} ({} by {:.1} tolerances)",
                        meaning("", positive),
                        if positive { "above" } else { "below" },
                        z.abs()
                    ),
                });
            }
            Some(c) => match curves.iter_mut().find(|(n, _)| *n == c.curve) {
                Some((_, idx)) => idx.push(j),
                None => curves.push((c.curve.as_str(), vec![j])),
            },
        }
    }
    for (name, mut idx) in curves {
        let x = |j: usize| targets[j].curve.as_ref().map_or(0.0, |c| c.x);
        idx.sort_by(|&a, &b| x(a).total_cmp(&x(b)));
        let first = &targets[idx[0]];
        let kind = first.curve.as_ref().map_or("", |c| c.kind.as_str());
        let (lo, hi) = (x(idx[0]), x(*idx.last().expect("a curve has points")));
        let cuts: Vec<(String, f64, f64)> = match (first.test, ci_cd) {
            (TestKind::Ucs | TestKind::Biaxial, Some((ci, cd))) => vec![
                (format!("below CI ({ci:.0} MPa)"), f64::MIN, ci),
                (format!("CI–CD ({ci:.0}–{cd:.0} MPa)"), ci, cd),
                (format!("above CD ({cd:.0} MPa)"), cd, f64::MAX),
            ],
            _ => {
                let (a, b) = (lo + (hi - lo) / 3.0, lo + 2.0 * (hi - lo) / 3.0);
                vec![
                    (format!("{lo:.3}–{a:.3}"), f64::MIN, a),
                    (format!("{a:.3}–{b:.3}"), a, b),
                    (format!("{b:.3}–{hi:.3}"), b, f64::MAX),
                ]
            }
        };
        for (label, a, b) in cuts {
            let seg: Vec<f64> = idx
                .iter()
                .filter(|&&j| x(j) >= a && x(j) < b)
                .map(|&j| e[j])
                .collect();
            if seg.is_empty() {
                continue;
            }
            let n = seg.len();
            let z = seg.iter().sum::<f64>() / (n as f64).sqrt();
            let run = longest_run(&seg);
            out.push(Mismatch {
                test: first.test,
                quantity: name.to_string(),
                range: label,
                z,
                points: n,
                run,
                systematic: z.abs() > SYSTEMATIC_Z,
                words: format!(
                    "{}; {run} of {n} residuals of one sign",
                    meaning(kind, z > 0.0)
                ),
            });
        }
    }
    out.sort_by(|a, b| b.z.abs().total_cmp(&a.z.abs()));
    out
}

/// The systematic mismatches of `mismatches` in words ("ucs CD/UCS (all, z −4.2), …"), or
/// None where there are none.
pub fn unexplained(mismatches: &[Mismatch]) -> Option<String> {
    let list: Vec<String> = mismatches
        .iter()
        .filter(|m| m.systematic)
        .map(|m| format!("{} {} ({}, z {:+.1})", m.test, m.quantity, m.range, m.z))
        .collect();
    (!list.is_empty()).then(|| list.join(", "))
}

#[cfg(test)]
mod tests {
    use super::longest_run;

    #[test]
    fn runs_of_one_sign() {
        assert_eq!(longest_run(&[1.0, 2.0, -1.0, -2.0, -3.0, 4.0]), 3);
        assert_eq!(longest_run(&[]), 0);
    }
}
