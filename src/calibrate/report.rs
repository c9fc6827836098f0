//! `report.md` of a calibration run: the fitted micro-parameters, the contact laws they give
//! each contact type, every target, the evidence (spread, sensitivities), and for targets
//! left outside tolerance whether they can be reached at all and whether together.

use super::alone;
use super::attained::Attained;
use super::conflict;
use super::evidence::Sensitivity;
use super::record::Best;
use crate::specimen::mineral::{contact_type_name, CONTACT_TYPES};
use crate::targets::misfit::Residual;
use crate::targets::reach::is_set_aside;
use crate::targets::space::setup_for;
use crate::targets::Targets;
use std::fmt::Write as _;

/// The contact laws the fitted scalars give each contact type, in engineering units.
fn per_type_table(s: &mut String, targets: &Targets, best: &Best) {
    let values: Vec<f64> = best.params.iter().map(|p| p.1).collect();
    let setup = setup_for(targets, &values);
    let _ = writeln!(s, "\n## Contact laws per contact type\n\n| contact type | kn (GPa/mm) | ks (GPa/mm) | Tc (MPa) | cc (MPa) | φc (°) | φres (°) | GIc (J/m²) |\n|---|---|---|---|---|---|---|---|");
    for t in 0..CONTACT_TYPES {
        let l = setup.params.law(t, setup.grain_size);
        let _ = writeln!(
            s,
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            contact_type_name(t),
            l.kn * 1e-12,
            l.ks * 1e-12,
            l.tc / 1e6,
            l.cc / 1e6,
            l.tan_phi.atan().to_degrees(),
            l.tan_phi_res.atan().to_degrees(),
            l.gic
        );
    }
}

/// What is noise: each target on several specimen seeds.
fn spread_table(s: &mut String, best: &Best) {
    let seeds = best.spread.first().map_or(0, |r| r.values.len());
    let _ = writeln!(s, "\n## Seed-to-seed spread\n\nThe fit re-run on {seeds} specimen seeds (the run's first). A spread near or above the tolerance means the target cannot be met more closely than the specimen's grain pattern allows.\n\n| target | values | mean | std | std / tol |\n|---|---|---|---|---|");
    for r in &best.spread {
        let v: Vec<String> = r.values.iter().map(|v| format!("{v:.4}")).collect();
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.4} | {:.2} |",
            r.name,
            v.join(", "),
            r.mean,
            r.std,
            r.std_over_tol
        );
    }
}

/// What the data pin down: standard errors and strong correlations of the parameters, and
/// the sensitivity of every target to every parameter.
fn sensitivity_table(s: &mut String, sens: &Sensitivity) {
    let _ = writeln!(s, "\n## Identifiability\n\nAt the least-squares minimum. Standard error of each free parameter as a fraction of its (log) range, from the local sensitivities (Gauss–Newton, tolerance-weighted): below 0.1 the data pin it down; above 0.3 they hardly constrain it.\n\n| parameter | std error (fraction of range) | verdict | most correlated with |\n|---|---|---|---|");
    for (a, name) in sens.params.iter().enumerate() {
        let e = sens.std_unit[a];
        let verdict = if e < 0.1 {
            "pinned"
        } else if e < 0.3 {
            "loosely constrained"
        } else {
            "not identifiable from these targets"
        };
        let partner = (0..sens.params.len())
            .filter(|&b| b != a && sens.correlation[a][b].is_finite())
            .max_by(|&x, &y| {
                sens.correlation[a][x]
                    .abs()
                    .total_cmp(&sens.correlation[a][y].abs())
            })
            .map_or("-".to_string(), |b| {
                format!("{} (ρ = {:.2})", sens.params[b], sens.correlation[a][b])
            });
        let _ = writeln!(s, "| {name} | {e:.3} | {verdict} | {partner} |");
    }
    let _ = writeln!(
        s,
        "\n### Sensitivity: change of each standardised residual for 10 % of a parameter's range\n\n| target | {} |\n|---|{}",
        sens.params.iter().map(|p| p.to_string()).collect::<Vec<_>>().join(" | "),
        "---|".repeat(sens.params.len())
    );
    for (row, t) in sens.jacobian.iter().zip(&sens.targets) {
        let cells: Vec<String> = row.iter().map(|d| format!("{:.2}", 0.1 * d)).collect();
        let _ = writeln!(s, "| {t} | {} |", cells.join(" | "));
    }
}

/// The report an engineer reads: fitted parameters, every target against its value.
pub fn report_md(targets: &Targets, best: &Best) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Calibration report\n\n{}\n", targets.material);
    let within = best.targets.iter().filter(|r| r.within).count();
    let _ = writeln!(
        s,
        "Misfit {:.4} (weighted mean of squared standardised residuals of the {} targets fitted); {within} of {} targets within tolerance; {} evaluations, {} simulations run, {:.0} s.\n",
        best.misfit,
        best.targets.len() - best.out_of_reach.len(),
        best.targets.len(),
        best.evaluations,
        best.simulations_run,
        best.wall_s
    );
    if let Some(c) = &best.convergence {
        let more = match c.still_falling {
            true => ": more evaluations (`--max-evals`) would likely lower the misfit, and a diagnosis polishes the base model first so as not to credit a mechanism with that fall",
            false => "",
        };
        let _ = writeln!(s, "The search {}{more}.\n", c.words());
    }
    let _ = writeln!(
        s,
        "## Fitted micro-parameters\n\n`contact.*` set every contact type, `types.<type>.*` one of them; the laws they give each type are below.\n\n| parameter | value |\n|---|---|"
    );
    for (n, v) in &best.params {
        let _ = writeln!(s, "| {n} | {v:.5} |");
    }
    let _ = writeln!(s, "\n## Targets\n\n| target | value | tol | achieved | z | within | source |\n|---|---|---|---|---|---|---|");
    for (r, t) in best.targets.iter().zip(&targets.targets) {
        let _ = writeln!(
            s,
            "| {} | {:.4} | {:.4} | {:.4} | {:.2} | {} | {} |",
            r.name,
            r.target,
            r.tol,
            r.achieved,
            r.z,
            if r.within {
                "yes"
            } else if is_set_aside(&best.out_of_reach, &r.name) {
                "**no** (set aside)"
            } else {
                "**no**"
            },
            t.source
        );
    }
    choice(&mut s, best);
    per_type_table(&mut s, targets, best);
    spread_table(&mut s, best);
    sensitivity_table(&mut s, &best.sensitivity);
    let _ = writeln!(
        s,
        "\n## Stages\n\n| stage | best misfit of its targets |\n|---|---|"
    );
    for (n, m) in &best.stages {
        let _ = writeln!(s, "| {n} | {m:.4} |");
    }
    if !best.out_of_reach.is_empty() {
        let _ = writeln!(
            s,
            "\n## Out of the base model's reach\n\nThese targets cannot be met together with the others by any micro-parameters of this model, so the fit left them out rather than let them pull the rest away. The diagnosis (below, or `calibrate diagnose`) takes them up.\n"
        );
        for o in &best.out_of_reach {
            let _ = writeln!(s, "- **{}**: {}.", o.target, o.reason);
        }
    }
    not_reached(&mut s, best);
    s
}

/// Why the fit is not the least-squares minimum, where it is not.
fn choice(s: &mut String, best: &Best) {
    let Some(ls) = &best.least_squares else {
        return;
    };
    let fitted = |r: &&Residual| !is_set_aside(&best.out_of_reach, &r.name);
    let n = best.targets.iter().filter(fitted).count();
    let within = ls
        .targets
        .iter()
        .filter(fitted)
        .filter(|r| r.within)
        .count();
    let _ = writeln!(
        s,
        "\n## How the fit was chosen\n\nLeast squares ended at misfit {:.4} with {within} of {n} fitted targets within tolerance. The run simulated a point that keeps all {within} within and brings {} inside too, so that point is the fit: of all such points, the one with the most target weight within, then the least misfit ({:.4}). A laboratory tolerance is what says a property is met; least squares preferred smaller residuals on targets that are outside at both points.\n\n| target | z at the least-squares minimum | z at the fit |\n|---|---|---|",
        ls.misfit,
        ls.gained.join(", "),
        best.misfit
    );
    for (a, b) in ls
        .targets
        .iter()
        .zip(&best.targets)
        .filter(|(a, _)| fitted(a))
    {
        let mark = |r: &Residual| if r.within { "" } else { " (out)" };
        let _ = writeln!(
            s,
            "| {} | {:.2}{} | {:.2}{} |",
            a.name,
            a.z,
            mark(a),
            b.z,
            mark(b)
        );
    }
    let _ = writeln!(
        s,
        "\nThe least-squares parameters are `least_squares` in `best.json`. The identifiability table and the check whether the missed targets can come inside together are taken there, and the diagnosis starts there: its score test and BIC compare likelihoods, which are greatest at the least-squares minimum."
    );
}

/// The targets within reach but outside tolerance, and whether they conflict.
fn not_reached(s: &mut String, best: &Best) {
    let missed: Vec<&str> = best
        .targets
        .iter()
        .filter(|r| !r.within && !is_set_aside(&best.out_of_reach, &r.name))
        .map(|r| r.name.as_str())
        .collect();
    if missed.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n## Not reached\n\n{}: outside tolerance at the fit, though no closed-form relation of the model rules them out. The seed-to-seed spread above shows which of them the grain pattern alone can move; below, whether the search could reach them at all; the diagnosis says what the misfit points to.",
        missed.join(", ")
    );
    reach_table(s, best);
    most_within_line(s, best);
    if let Some(c) = &best.conflict {
        conflict_findings(s, c);
        conflict_check(s, best, c);
    }
}

/// Whether the missed targets can come inside together with the rest: what the least-excess
/// point, found on the sensitivities, says of them.
fn conflict_findings(s: &mut String, c: &conflict::Conflict) {
    let conflicting = c.names(|r| r.conflicting && r.confirmed());
    let binding = c.names(|r| r.binding);
    let rough = c.names(|r| !r.confirmed());
    let _ = writeln!(
        s,
        "\n### Can they come inside together with the rest?\n\nFrom the least-squares minimum, on the local sensitivities above, with each parameter moved at most {} of its range, the point with the least total excess over tolerance (aiming at {} of each) was found and simulated:\n",
        conflict::TRUST,
        conflict::EDGE
    );
    if c.rows.iter().all(|r| !r.conflicting) {
        let _ = writeln!(s, "- the sensitivities predict every fitted target inside its tolerance there: the fit has not converged, and more evaluations (`--max-evals`) may find such a point.");
    }
    if !conflicting.is_empty() {
        let _ = writeln!(
            s,
            "- **{}**: predicted and simulated outside there. In this model {} conflict with {}: any nearby move that brings them in pushes those to or past their tolerance.",
            conflicting.join(", "),
            if conflicting.len() == 1 { "it would" } else { "they" },
            if binding.is_empty() {
                "the other targets".to_string()
            } else {
                binding.join(", ")
            }
        );
    }
    if !rough.is_empty() {
        let _ = writeln!(
            s,
            "- {}: the simulation lands more than {} tolerance from the prediction, so these respond too roughly on this scale for the sensitivities to say (compare their seed-to-seed spread).",
            rough.join(", "),
            conflict::CHECK
        );
    }
    if !c.at_bounds.is_empty() {
        let _ = writeln!(
            s,
            "- the move is stopped by bounds of the targets file: {}. Wider bounds may help, where they are physically admissible.",
            listed(&c.at_bounds, |n, v| format!("{n} at {v}"))
        );
    }
}

/// The least-excess point simulated, target by target and parameter by parameter, against the
/// least-squares minimum: the check of the linearisation.
fn conflict_check(s: &mut String, best: &Best, c: &conflict::Conflict) {
    let (minimum, least, at_minimum) = best.minimum();
    let within = at_minimum
        .iter()
        .filter(|r| r.within && !is_set_aside(&best.out_of_reach, &r.name))
        .count();
    let _ = writeln!(
        s,
        "\nSimulated at that point (a check of the linearisation): misfit {:.4} against {least:.4} at the least-squares minimum; {} fitted targets within tolerance against {within}.\n\n| target | z at the least-squares minimum | predicted | simulated |\n|---|---|---|---|",
        c.simulated_misfit, c.simulated_within
    );
    for r in &c.rows {
        let mark = match (r.conflicting, r.binding, r.confirmed()) {
            (true, _, true) => " (conflicting)",
            (_, true, _) => " (binding)",
            (_, _, false) => " (not borne out)",
            _ => "",
        };
        let _ = writeln!(
            s,
            "| {}{mark} | {:.2} | {:.2} | {:.2} |",
            r.name, r.best_z, r.predicted_z, r.simulated_z
        );
    }
    let _ = writeln!(
        s,
        "\n| parameter | least-squares minimum | least-excess point |\n|---|---|---|"
    );
    for ((n, v), (_, p)) in minimum.iter().zip(&c.params) {
        let _ = writeln!(s, "| {n} | {v:.5} | {p:.5} |");
    }
}

/// Whether each missed target can be reached at all: the run's record (`attained`), and the
/// search alone for those it never brought inside (`alone`, or `not_sought`).
fn reach_table(s: &mut String, best: &Best) {
    let rows = &best.attained;
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n### Can each be reached at all?\n\nOver every point this run simulated (all stages, the sensitivities' steps, the check below): where each came within tolerance, and which targets were outside at every such point. A target never within is then sought alone: Levenberg–Marquardt on its own residual, every free parameter within the targets file's bounds, from the least-squares minimum ({} damped steps after the evidence's Jacobian).\n\n| target | points | within at | of them with every target now within | nearest z | sought alone: z (on a bound) | outside wherever it was within (nearest z, points) |\n|---|---|---|---|---|---|---|",
        alone::STEPS
    );
    for a in rows {
        let _ = writeln!(s, "{}", reach_row(a, best));
    }
    reach_findings(s, best);
}

/// A target's row of the reach table: where it came within, and what sought alone gave.
fn reach_row(a: &Attained, best: &Best) -> String {
    let sought = best.alone.iter().find(|x| x.name == a.name).map_or_else(
        || match best.not_sought.contains(&a.name) {
            true => "not sought (time budget)".to_string(),
            false => "–".to_string(),
        },
        |x| {
            if x.at_bounds.is_empty() {
                format!("{:.2}", x.residual.z)
            } else {
                let bounds = listed(&x.at_bounds, |n, v| format!("{n} {v}"));
                format!("{:.2} ({bounds})", x.residual.z)
            }
        },
    );
    let by: Vec<String> = a
        .excluded_by
        .iter()
        .map(|e| format!("{} ({:.2}, {})", e.name, e.closest_z, e.points))
        .collect();
    let by = match (a.within, by.is_empty()) {
        (0, _) => "never within".to_string(),
        (_, true) => "none".to_string(),
        _ => by.join(", "),
    };
    format!(
        "| {} | {} | {} | {} | {:.2} | {sought} | {by} |",
        a.name, a.points, a.within, a.keeping, a.closest_z
    )
}

/// What the reach table says in words: the targets out of reach, traded, or free.
fn reach_findings(s: &mut String, best: &Best) {
    let (rows, alone, not_sought) = (&best.attained, &best.alone, &best.not_sought);
    let names = |pick: &dyn Fn(&Attained) -> bool| -> String {
        rows.iter()
            .filter(|a| pick(a))
            .map(|a| a.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    // Sought after the diagnosis, a search alone is not in the record `rows` counts.
    let reached = |a: &Attained| alone.iter().any(|x| x.name == a.name && x.residual.within);
    let out = names(&|a| a.within == 0 && !not_sought.contains(&a.name) && !reached(a));
    let reached_alone = names(&|a| a.within == 0 && reached(a));
    let unsought = names(&|a| a.within == 0 && not_sought.contains(&a.name));
    let traded = names(&|a| a.within > 0 && a.keeping == 0);
    let free = names(&|a| a.keeping > 0);
    if !out.is_empty() {
        let _ = writeln!(
            s,
            "\n- **Out of the base model's reach from this fit: {out}.** No point of the search brought {them} inside, nor did seeking {them} alone, at the cost of every other target; the diagnosis below looks for the physics {they}.",
            them = if out.contains(", ") { "them" } else { "it" },
            they = if out.contains(", ") { "they need" } else { "it needs" },
        );
        let mut bounds: Vec<String> = alone
            .iter()
            .filter(|x| !x.residual.within)
            .flat_map(|x| x.at_bounds.iter().map(|(n, v)| format!("{n} at {v}")))
            .collect();
        bounds.sort();
        bounds.dedup();
        if !bounds.is_empty() {
            let _ = writeln!(
                s,
                "- Sought alone, {} ended on bounds of the targets file ({}): the verdict holds within them, and wider bounds may change it where they are physically admissible.",
                if out.contains(", ") { "they" } else { "it" },
                bounds.join(", ")
            );
        }
    }
    if !reached_alone.is_empty() {
        let _ = writeln!(
            s,
            "- Never within at a point of the search, but within when sought alone (after the diagnosis, at the cost of the other targets): {reached_alone}."
        );
    }
    if !unsought.is_empty() {
        let _ = writeln!(
            s,
            "- Never within at a point of the search, and not sought alone: the command's time budget went to the diagnosis first (`calibrate diagnose` on this run seeks them): {unsought}."
        );
    }
    if !traded.is_empty() {
        let _ = writeln!(
            s,
            "- Within at some points, but at none with every target now within: {traded}. Each comes inside only where some target met here is outside: a trade between targets, not a limit of the model's physics."
        );
    }
    if !free.is_empty() {
        let _ = writeln!(
            s,
            "- **Within at some point where every target now within stayed within: {free}.** Their weight is 0, so the fit's choice does not count them."
        );
    }
}

/// The run's point with the most fitted targets within, against the fit.
fn most_within_line(s: &mut String, best: &Best) {
    let Some(m) = &best.most_within else {
        return;
    };
    let fitted: Vec<&Residual> = best
        .targets
        .iter()
        .filter(|r| !is_set_aside(&best.out_of_reach, &r.name))
        .collect();
    let within = fitted.iter().filter(|r| r.within).count();
    if m.within <= within {
        return;
    }
    let outside = listed(&m.outside, |n, z| format!("{n} ({z:.2})"));
    let _ = writeln!(
        s,
        "- The run simulated a point with more fitted targets within: {} of {} (against {within} at the fit), at misfit {:.3} (against {:.3}); outside there, with z: {}. The fit counts the targets within by their weight and keeps every one within at the least-squares minimum; this point counts them one by one, and its parameters are `most_within` in `best.json`.",
        m.within,
        fitted.len(),
        m.misfit,
        best.misfit,
        outside
    );
}

/// `pairs` written one by one with `each`, comma-separated.
fn listed<N: std::fmt::Display>(pairs: &[(N, f64)], each: impl Fn(&str, f64) -> String) -> String {
    pairs
        .iter()
        .map(|(n, v)| each(&n.to_string(), *v))
        .collect::<Vec<_>>()
        .join(", ")
}
