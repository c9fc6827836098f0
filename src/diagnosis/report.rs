//! The diagnosis in words, in the contract's JSON, and in before/after figures.

use super::{three_figures, Diagnosis};
use crate::output::plot::{LinePlot, ResidualRows, Series};
use crate::targets::curves::CurveTarget;
use crate::targets::misfit::Residual;
use crate::targets::Targets;
use serde_json::{json, Value};
use std::fmt::Write as _;

/// `diagnose --json` (the README's `diagnose`), with the rounds and final parameters added.
pub fn contract_json(d: &Diagnosis) -> Value {
    json!({
        "mismatches": d.mismatches.iter().map(|m| json!({
            "test": m.test, "quantity": m.quantity, "range": m.range, "z": m.z,
            "points": m.points, "run": m.run, "systematic": m.systematic, "words": m.words,
        })).collect::<Vec<_>>(),
        "candidates": d.candidates.iter().map(|c| json!({
            "mechanism": c.mechanism, "score": c.score, "p_value": c.p_value,
            "explained": c.explained, "status": c.status, "words": c.words,
            "detectable": c.detectable, "limit_held": c.limit_held,
        })).collect::<Vec<_>>(),
        "chosen": d.chosen,
        "accepted": d.accepted,
        "misfit_before": d.misfit_before,
        "misfit_after": d.misfit_after,
        "bic_before": d.bic_before,
        "bic_after": d.bic_after,
        "rounds": d.rounds,
        "params": d.params.iter().map(|(n, v)| (n.to_string(), *v)).collect::<std::collections::BTreeMap<_, _>>(),
        "intervals": d.intervals,
        "verdict": d.verdict,
        "effort": d.effort,
        "wall_s": d.wall_s,
    })
}

/// The report's diagnosis section.
pub fn markdown(d: &Diagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n## Diagnosis\n\n**{}.**\n", d.verdict);
    // The base model the diagnosis starts from is the polished one where it had time: its
    // misfit is not the calibration's, and a reader comparing the two needs to be told why.
    let start = match &d.effort {
        Some(e) if e.base_polish > 0 => "the polished base model (the polish minimises χ², each residual also scaled by its seed-to-seed spread, so this misfit in tolerances may rise above the calibration's)",
        _ => "the calibrated base model",
    };
    let _ = writeln!(
        s,
        "Misfit over every target, in tolerances, at {start} {:.4} → {:.4} at the final model; BIC {:.1} → {:.1}; {} simulations, {:.0} s.\n",
        d.misfit_before, d.misfit_after, d.bic_before, d.bic_after, d.simulations_run, d.wall_s
    );
    if !d.intervals.is_empty() {
        let found: Vec<String> = d
            .intervals
            .iter()
            .map(|i| format!("{} {}", i.mechanism, i.words()))
            .collect();
        let _ = writeln!(s, "Recovered magnitudes with their 95 % intervals (each the magnitudes whose linearised profile χ² stays within 1.96² of the final fit's, on the residuals scaled by tolerance and seed-to-seed spread, every other free parameter moving within its bounds to take up what it can; widened by √(χ²/dof) where the fit leaves more than the tolerances allow; local: blind to a better minimum the refit did not reach; and conditional on the extended model: physics outside the catalogue that the fitted parameters take up can move a magnitude beyond its interval): {}.\n", found.join("; "));
    }
    mismatch_table(&mut s, d);
    if let Some(e) = &d.effort {
        effort_section(&mut s, e);
    }
    let ranking: Vec<String> = d
        .candidates
        .iter()
        .map(|c| format!("{} ({}, LM {:.1})", c.mechanism, c.status, c.score))
        .collect();
    if !ranking.is_empty() {
        let _ = writeln!(
            s,
            "\nRanking after confirmation by refitting: {}.",
            ranking.join(", ")
        );
        let _ = writeln!(s, "\n\"Shown from\": the smallest magnitude of each mechanism that, had it made these recordings alone, would score enough to be tried nine times in ten (to first order, from the secant to its probe; \"(checked)\" where simulating it at 1.5 times that, the free parameters refitted one step, bore it out). Another specimen and the free parameters may still hide more.");
    }
    for (k, r) in d.rounds.iter().enumerate() {
        round_section(&mut s, k, r);
    }
    targets_table(&mut s, d);
    let figures = match d.accepted.is_empty() {
        true => "each laboratory curve against the calibrated model; every target's z",
        false => "each laboratory curve against the base and the extended model; every target's z before and after",
    };
    let _ = writeln!(s, "\nFigures: plots/diagnosis-*.svg ({figures}).");
    s
}

/// Where the calibrated base model misses, strongest first.
fn mismatch_table(s: &mut String, d: &Diagnosis) {
    let _ = writeln!(s, "### Where the calibrated base model misses\n\nz: sum of the noise-scaled residuals (tolerance and seed-to-seed spread) over √n; systematic beyond |z| > {}.\n\n| test | quantity | range | z | points | run | reading |\n|---|---|---|---|---|---|---|", super::locate::SYSTEMATIC_Z);
    for m in d.mismatches.iter().filter(|m| m.z.abs() > 1.0).take(15) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1}{} | {} | {} | {} |",
            m.test,
            m.quantity,
            m.range,
            m.z,
            if m.systematic { " **systematic**" } else { "" },
            m.points,
            m.run,
            m.words
        );
    }
}

/// The optimisation each side of the comparison had: the calibration's convergence, the base
/// model's polish.
fn effort_section(s: &mut String, e: &super::Effort) {
    let _ = writeln!(s, "\n### Equal effort\n");
    if let Some(c) = &e.calibration {
        let _ = writeln!(s, "The calibration {}.", c.words());
    }
    if e.base_polish > 0 {
        let _ = writeln!(s, "Before anything was scored the base model was polished with {} evaluations over its free parameters (χ² {:.1} → {:.1}), as each mechanism's refit is polished after its search: a mechanism's gain is measured from the polished base model.", e.base_polish, e.chi2_calibrated, e.chi2_polished);
    } else if e.unequal() {
        let _ = writeln!(s, "**No time was left to polish the base model, and the calibration was still falling**: part of any mechanism's gain may be optimisation the base fit lacked. `calibrate diagnose runs/NAME` diagnoses the run again without a time limit.");
    } else {
        let _ = writeln!(
            s,
            "No time was left to polish the base model before scoring."
        );
    }
    if e.continued > 0 {
        let _ = writeln!(s, "After the rounds had decided, a simulated profile point fitted better than the accepted refit, so the final fit was polished again from it ({} evaluations): the magnitudes and the misfit after are that fit's, the decisions the rounds'.", e.continued);
    }
}

/// A candidate's first-order detection limit, and what its check by simulation said.
fn detectable_cell(c: &super::Candidate) -> String {
    match (c.detectable, c.limit_held) {
        (None, _) => "nowhere in its range".into(),
        (Some(m), Some(false)) => format!("not claimed (first order {})", super::three_figures(m)),
        (Some(m), Some(true)) => format!("{} (checked)", super::three_figures(m)),
        (Some(m), None) if !super::rank::limit_stated(c.mechanism) => {
            format!(
                "not stated (first order {}; unverified)",
                super::three_figures(m)
            )
        }
        (Some(m), None) => super::three_figures(m),
    }
}

/// Round `k`: its ranking, the candidate tried and what its refit gave.
fn round_section(s: &mut String, k: usize, r: &super::Round) {
    let _ = writeln!(s, "\n### Round {}: which physics is missing", k + 1);
    if !r.candidates.is_empty() {
        let _ = writeln!(s, "\n| rank | mechanism | LM score | p | explains | evidence | shown from |\n|---|---|---|---|---|---|---|");
    }
    for (i, c) in r.candidates.iter().enumerate() {
        let ev: Vec<String> = c
            .evidence
            .iter()
            .take(3)
            .map(|(t, f)| format!("{t} {:.0} %", 100.0 * f))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.2e} | {:.0} % | {} | {} |",
            i + 1,
            c.mechanism,
            c.score,
            c.p_value,
            100.0 * c.explained,
            ev.join(", "),
            detectable_cell(c)
        );
    }
    if let Some(c) = r.candidates.first() {
        let _ = writeln!(s, "\nTop: {}.", c.words);
    }
    let _ = writeln!(s, "\n{}.", r.verdict);
    if let (Some(v), Some(t)) = (r.value, &r.tried) {
        let with = r.searched.map_or(String::new(), |n| {
            format!(" (its refit searched with {n} evaluations)")
        });
        let _ = writeln!(s, "Refitted {t} = {v:.4}{with}.");
    }
}

/// Every target, the laboratory's value against the base model's, and the extended model's
/// beside it once a mechanism is accepted; with none accepted, an undecided refit's beside
/// it (what the mechanism reached, for `calibrate diagnose` to decide).
fn targets_table(s: &mut String, d: &Diagnosis) {
    let undecided = d
        .rounds
        .iter()
        .filter(|r| r.undecided && r.residuals.len() == d.targets_before.len())
        .filter_map(|r| Some((r.tried.as_ref()?, r.after.as_ref()?.bic, &r.residuals)))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let beside = match (d.accepted.is_empty(), undecided) {
        (false, _) => {
            let _ = writeln!(s, "\n### Targets before and after\n");
            Some(("extended model".to_string(), &d.targets_after))
        }
        (true, Some((m, _, res))) => {
            let _ = writeln!(s, "\n### Targets\n\nNo mechanism accepted: the calibrated base model stands. Beside it, {m} refitted and undecided: what it reached, not yet a model (`calibrate diagnose runs/NAME` decides).\n");
            Some((format!("{m} refitted (undecided)"), res))
        }
        (true, None) => {
            let _ = writeln!(
                s,
                "\n### Targets\n\nNo mechanism accepted: the calibrated base model stands.\n"
            );
            None
        }
    };
    let _ = match &beside {
        Some((name, _)) => writeln!(
            s,
            "| target | laboratory | base model | z | {name} | z |\n|---|---|---|---|---|---|"
        ),
        None => writeln!(
            s,
            "| target | laboratory | base model | z |\n|---|---|---|---|"
        ),
    };
    for (k, b) in d.targets_before.iter().enumerate() {
        let _ = write!(
            s,
            "| {} | {} ± {} | {} | {:.2} |",
            b.name,
            three_figures(b.target),
            three_figures(b.tol),
            three_figures(b.achieved),
            b.z
        );
        let _ = match beside.as_ref().and_then(|(_, res)| res.get(k)) {
            Some(a) => writeln!(s, " {} | {:.2} |", three_figures(a.achieved), a.z),
            None => writeln!(s),
        };
    }
}

/// The extended model by the mechanisms it adds: "extended: a + b".
fn extended_name(d: &Diagnosis) -> String {
    let ids: Vec<&str> = d.accepted.iter().map(|m| m.name()).collect();
    format!("extended: {}", ids.join(" + "))
}

/// Before/after figures: each laboratory curve with the base and extended models at its
/// points, and every target's standardised residual.
pub fn plots(d: &Diagnosis, targets: &Targets) -> Vec<(String, String)> {
    // Without a mechanism accepted there is no extended model to show.
    let extended = !d.accepted.is_empty();
    targets
        .curves
        .iter()
        .map(|c| curve_plot(d, targets, c, extended))
        .chain([residual_plot(d, extended)])
        .collect()
}

/// The curve `c`: the laboratory's points against the base model's, and the `extended`
/// model's when there is one.
fn curve_plot(
    d: &Diagnosis,
    targets: &Targets,
    c: &CurveTarget,
    extended: bool,
) -> (String, String) {
    let pick = |res: &[Residual], lab: bool| -> Vec<(f64, f64)> {
        targets
            .targets
            .iter()
            .zip(res)
            .filter_map(|(t, r)| {
                let p = t.curve.as_ref().filter(|p| p.curve == c.name)?;
                Some(if lab {
                    (p.x, r.target)
                } else {
                    (p.x, r.achieved)
                })
            })
            .collect()
    };
    let plot = LinePlot {
        title: match extended {
            true => format!(
                "{} ({}): laboratory against base and extended model",
                c.name, c.test
            ),
            false => format!(
                "{} ({}): laboratory against the calibrated model",
                c.name, c.test
            ),
        },
        x_label: crate::targets::curves::KINDS
            .iter()
            .find(|k| k.1 == c.curve)
            .map_or("x", |k| k.2)
            .into(),
        y_label: format!("{} ({})", c.curve, c.unit),
        series: [
            Series::markers("laboratory", pick(&d.targets_before, true)),
            Series::dashed("base model (calibrated)", pick(&d.targets_before, false)),
        ]
        .into_iter()
        .chain(extended.then(|| Series::line(extended_name(d), pick(&d.targets_after, false))))
        .collect(),
    };
    let file: String = c
        .name
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() {
                ch.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    (format!("diagnosis-{file}.svg"), plot.to_svg())
}

/// Every target's standardised residual, before and (when `extended`) after.
fn residual_plot(d: &Diagnosis, extended: bool) -> (String, String) {
    let z = |res: &[Residual]| -> Vec<(f64, f64)> {
        res.iter()
            .enumerate()
            .map(|(k, r)| (k as f64, r.z))
            .collect()
    };
    let before = Series::markers("base model (calibrated)", z(&d.targets_before));
    let after = extended.then(|| Series::markers(extended_name(d), z(&d.targets_after)));
    (
        "diagnosis-residuals.svg".into(),
        ResidualRows {
            title: match extended {
                true => "standardised residual of every target, before and after".into(),
                false => "standardised residual of every target (no mechanism accepted)".into(),
            },
            x_label: "z = (model − laboratory) / tolerance; shaded: within tolerance".into(),
            rows: d.targets_before.iter().map(|r| r.name.clone()).collect(),
            series: [before].into_iter().chain(after).collect(),
        }
        .to_svg(),
    )
}

#[cfg(test)]
mod tests {
    use super::super::{Round, Standing};
    use super::*;
    use crate::model::physics::MechanismId;

    fn residual(name: &str, target: f64, tol: f64, achieved: f64) -> Residual {
        let z = (achieved - target) / tol;
        Residual {
            name: name.into(),
            target,
            tol,
            achieved,
            z,
            within: z.abs() <= 1.0,
            weight: 1.0,
        }
    }

    fn standing(chi2: f64) -> Standing {
        Standing {
            chi2,
            misfit: chi2 / 2.0,
            bic: chi2,
            free: 1,
            within: 0,
        }
    }

    /// A diagnosis that accepted nothing: K and α missed by the base model, and crack
    /// closure's refit, `undecided` or rejected, meeting both.
    fn diagnosis(undecided: bool) -> Diagnosis {
        let base = vec![
            residual("K", 13.2, 2.5, 44.6),
            residual("alpha", 0.73, 0.05, 0.065),
        ];
        let mut round = Round::untried(Vec::new(), &standing(375.3), false, String::new());
        round.tried = Some(MechanismId::CrackClosure);
        round.after = Some(standing(96.9));
        round.undecided = undecided;
        round.residuals = vec![
            residual("K", 13.2, 2.5, 14.1),
            residual("alpha", 0.73, 0.05, 0.71),
        ];
        Diagnosis {
            mismatches: Vec::new(),
            candidates: Vec::new(),
            chosen: None,
            accepted: Vec::new(),
            misfit_before: 1.0,
            misfit_after: 1.0,
            bic_before: 375.3,
            bic_after: 375.3,
            rounds: vec![round],
            params: Vec::new(),
            intervals: Vec::new(),
            targets_after: base.clone(),
            targets_before: base,
            mismatches_after: Vec::new(),
            verdict: String::new(),
            effort: None,
            simulations_run: 0,
            wall_s: 0.0,
        }
    }

    #[test]
    fn an_undecided_refit_is_shown_beside_the_base_model_and_a_rejected_one_is_not() {
        let mut s = String::new();
        targets_table(&mut s, &diagnosis(true));
        assert!(
            s.contains("crack_closure refitted (undecided) | z |"),
            "{s}"
        );
        assert!(
            s.contains("| K | 13.2 ± 2.50 | 44.6 | 12.56 | 14.1 | 0.36 |"),
            "{s}"
        );
        let mut s = String::new();
        targets_table(&mut s, &diagnosis(false));
        assert!(!s.contains("refitted"), "{s}");
        assert!(s.contains("| K | 13.2 ± 2.50 | 44.6 | 12.56 |\n"), "{s}");
    }
}
