//! A round's ranking: every idle mechanism scored at the current fit by what it explains
//! beyond the fitted parameters, the detection limits that follow, and which candidates
//! are significant over the catalogue (Holm).

use super::{
    locate, moved_by, score, three_figures, Candidate, Context, ALPHA, MIN_EXPLAINED,
    TRIES_PER_ROUND,
};
use crate::calibrate::evidence::{jacobian, jacobian_of, jacobian_with_steps};
use crate::lab::TestKind;
use crate::model::physics::MechanismId;
use crate::targets::misfit::{Residual, FAILED_Z};
use crate::targets::space::{from_unit, to_unit};
use crate::targets::{tests_of, Target};

/// A candidate of the ranking: its parameter's index, what it says, and its score.
pub(super) type Ranked = (usize, Candidate, score::Score);

/// The idle mechanisms' candidates at `x` (fitted parameters `free`, residuals `res`, its
/// evaluations `pace` times the calibration's wall), best score first.
pub(super) fn rank(
    ctx: &Context,
    x: &[f64],
    free: &[usize],
    idle: &[usize],
    res: &[Residual],
    pace: f64,
) -> Vec<Ranked> {
    let targets = ctx.targets;
    let e = ctx.scales.e(res);
    let jac = ctx.scales.rows(jacobian(&ctx.eval, x, free));
    let room = super::intervals::room(targets, x, free);
    // Each mechanism's signature is the secant to its probe magnitude: several of them
    // (friction, scatter, dilation) act only past a threshold, so a small step can miss
    // them.
    let steps: Vec<f64> = idle
        .iter()
        .map(|&i| {
            let p = &targets.parameters[i];
            let probe = p
                .name
                .mechanism()
                .map_or(p.bounds[1] * 0.1, |m| m.mechanism().probe);
            to_unit(p, probe).clamp(0.01, 1.0)
        })
        .collect();
    let all: Vec<&Target> = targets.targets.iter().collect();
    let (sens, probes) = jacobian_of(&ctx.eval, &all, x, idle, &steps);
    let sens = ctx.scales.rows(sens);
    let walls = simulated_walls(ctx, x);
    // What a mechanism must score to be tried had it made the recordings alone on top of
    // what is left: significant at Holm's first (strictest) threshold, and its share of
    // the grown misfit large enough.
    let lm_needed = score::lm_for_p(ALPHA / idle.len().max(1) as f64)
        .max(score::sq(&e) * MIN_EXPLAINED / (1.0 - MIN_EXPLAINED));
    // A limit is where the mechanism's noise-free score makes the noisy one pass
    // `lm_needed` nine times in ten: the score's root is then normal about its noise-free
    // value with unit spread.
    let lm_shown = (lm_needed.sqrt() + POWER_Z).powi(2);
    let mut candidates: Vec<Ranked> = idle
        .iter()
        .enumerate()
        .map(|(c, &i)| {
            let g: Vec<f64> = sens.iter().map(|row| row[c]).collect();
            let s = score::score(&e, &jac, &room, &g);
            let p = &targets.parameters[i];
            let detectable = score::detectable(&jac, &room, &g, lm_shown).map(|u| from_unit(p, u));
            let mut evidence: Vec<(TestKind, f64)> = Vec::new();
            for (share, t) in s.shares.iter().zip(&targets.targets) {
                match evidence.iter_mut().find(|(n, _)| *n == t.test) {
                    Some(entry) => entry.1 += share,
                    None => evidence.push((t.test, *share)),
                }
            }
            evidence.retain(|(_, f)| *f > 0.0);
            evidence.sort_by(|a, b| b.1.total_cmp(&a.1));
            let id = p
                .name
                .mechanism()
                .expect("an idle parameter is a mechanism's");
            let words = candidate_words(id, &s, &evidence);
            let cand = Candidate {
                mechanism: id,
                score: s.lm,
                p_value: s.p_value,
                explained: s.explained,
                evidence,
                words,
                detectable,
                limit_held: None,
                status: "untried".into(),
                pace: simulated_pace(ctx, &walls, &probes[c].0),
            };
            (i, cand, s)
        })
        .collect();
    candidates.sort_by(|a, b| b.1.score.total_cmp(&a.1.score));
    // A round with nothing to try ends in a verdict that states the limits: check them.
    // Its secants and its steps: an evaluation each per mechanism.
    let checked = candidates
        .iter()
        .filter(|c| limit_stated(c.1.mechanism))
        .count();
    if significant(&candidates).is_empty() && ctx.in_time_at((1 + LIMIT_STEPS) * checked, pace) {
        let fit = Fitted {
            free,
            jac: &jac,
            room: &room,
            lm_shown,
        };
        check_limits(ctx, x, &e, &mut candidates, &fit);
    }
    candidates
}

/// The wall each test's simulation at `x` took, where the cache holds it.
fn simulated_walls(ctx: &Context, x: &[f64]) -> Vec<(TestKind, f64)> {
    tests_of(&ctx.targets.targets)
        .into_iter()
        .filter_map(|t| Some((t, ctx.eval.wall(x, t, ctx.targets.seed)?)))
        .collect()
}

/// An evaluation's simulated wall at `moved` over the `walls` at the round's fit, each test
/// at `moved` where simulated there and at the fit where the move left it alone; 1 where the
/// cache holds no walls (a replay's log without them).
fn simulated_pace(ctx: &Context, walls: &[(TestKind, f64)], moved: &[f64]) -> f64 {
    let at_fit: f64 = walls.iter().map(|w| w.1).sum();
    let at_moved: f64 = walls
        .iter()
        .map(|&(t, w)| ctx.eval.wall(moved, t, ctx.targets.seed).unwrap_or(w))
        .sum();
    if at_fit > 0.0 {
        at_moved / at_fit
    } else {
        1.0
    }
}

/// The fitted parameters at a round's fit: which, their sensitivities and room, and the
/// noise-free score at which a mechanism is shown nine times in ten.
struct Fitted<'a> {
    free: &'a [usize],
    jac: &'a [Vec<f64>],
    room: &'a [(f64, f64)],
    lm_shown: f64,
}

/// The normal quantile of a detection limit's power: a mechanism at its limit scores
/// enough to be tried nine times in ten (the remaining one in ten is its miss rate).
const POWER_Z: f64 = 1.281_551_565_545;

/// Factor over a first-order detection limit m at which it is checked: "these recordings
/// would show it from m" is tested by a mechanism hidden at 1.5·m.
pub(super) const LIMIT_CHECK: f64 = 1.5;

/// Simulated steps of the free parameters with which a limit's check absorbs the
/// mechanism (one was v0.6.2's; three withdrew one replayed claim, docs/diagnosis.md).
const LIMIT_STEPS: usize = 3;

/// The mechanisms whose detection limits are stated. "These recordings would show X from
/// m" was measured under the user's protocol (X hidden at [`LIMIT_CHECK`]·m on another
/// specimen, every parameter free) and held for storage; for the bilinear envelope it was
/// contradicted twice, for shear dilation once and for crack closure once (v0.7.4, 6 mm:
/// 1.62 unfound beside "from 1.08", its calibration fitting it in a basin of the contacts'
/// stiffness and friction that the check, local to the fit, cannot reach), and the others'
/// were never measured (docs/diagnosis.md, item 4). A limit not shown to hold is not said.
const LIMITS_MEASURED: [MechanismId; 1] = [MechanismId::MatrixStorage];

/// Whether a detection limit of mechanism `id` is stated (and checked): [`LIMITS_MEASURED`].
pub(super) fn limit_stated(id: MechanismId) -> bool {
    LIMITS_MEASURED.contains(&id)
}

/// Checks each candidate's first-order detection limit by simulation, as a calibration
/// would meet it: recordings made at `x` (residuals `e`) with the mechanism on at
/// [`LIMIT_CHECK`] times its limit (at most its bound); the free parameters then take
/// [`LIMIT_STEPS`] steps, each simulated, that absorb the most of it to first order (`jac`,
/// `room`); what is left, after a further first-order step, must still score `lm_shown`. The
/// first-order limit rests on a secant at the mechanism's probe and on the free
/// parameters absorbing linearly; a mechanism whose effect is not proportional to its
/// magnitude, or that the parameters mimic better than linearly, can fall short of it.
fn check_limits(ctx: &Context, x: &[f64], e: &[f64], candidates: &mut [Ranked], fit: &Fitted) {
    let checks: Vec<(usize, usize, f64)> = candidates
        .iter()
        .enumerate()
        .filter(|(_, (_, c, _))| limit_stated(c.mechanism))
        .filter_map(|(k, (i, c, _))| {
            let p = &ctx.targets.parameters[*i];
            let at = (LIMIT_CHECK * c.detectable?).min(p.bounds[1]);
            let step = to_unit(p, at) - to_unit(p, x[*i]);
            (step > 0.0).then_some((k, *i, step))
        })
        .collect();
    let columns: Vec<usize> = checks.iter().map(|c| c.1).collect();
    let steps: Vec<f64> = checks.iter().map(|c| c.2).collect();
    let secants = ctx
        .scales
        .rows(jacobian_with_steps(&ctx.eval, x, &columns, &steps));
    // The model without the mechanism misses its recordings by −Δ, Δ its change.
    let misses: Vec<Vec<f64>> = (0..checks.len())
        .map(|col| {
            secants
                .iter()
                .map(|row| -row[col] * checks[col].2)
                .collect()
        })
        .collect();
    let absorbing: Vec<(f64, Vec<f64>)> = misses
        .iter()
        .map(|miss| score::absorbed(fit.jac, fit.room, miss))
        .collect();
    let mut held: Vec<f64> = absorbing.iter().map(|a| a.0).collect();
    let mut moved: Vec<Option<Vec<f64>>> = absorbing
        .iter()
        .map(|(_, moves)| Some(moved_by(ctx.targets, x, fit.free, moves)))
        .collect();
    // Each simulated step is a chord step of a calibration (the fit's sensitivities kept),
    // so what is left after a few is what a refit from this fit would leave; a calibration
    // from far off may absorb more on its way (docs/diagnosis.md, item 6).
    for _ in 0..LIMIT_STEPS {
        // A step into a failed simulation is one no calibration would take: the search
        // stops where it was.
        let seed = ctx.targets.seed;
        let points: Vec<_> = moved.iter().flatten().map(|y| (&y[..], seed)).collect();
        let mut simulated = ctx.residuals_of(&points).into_iter();
        let there: Vec<Option<Vec<f64>>> = moved
            .iter()
            .map(|y| {
                y.as_ref()?;
                let res = simulated.next()?;
                let failed = res.iter().any(|r| r.z.abs() >= FAILED_Z);
                (!failed).then(|| ctx.scales.e(&res))
            })
            .collect();
        for (col, at) in there.iter().enumerate() {
            let (Some(at), Some(y)) = (at, &moved[col]) else {
                moved[col] = None;
                continue;
            };
            // Where the step took the base model, against the recordings the mechanism made.
            let left: Vec<f64> = (0..e.len())
                .map(|j| at[j] - e[j] + misses[col][j])
                .collect();
            let room = super::intervals::room(ctx.targets, y, fit.free);
            let (chi2, moves) = score::absorbed(fit.jac, &room, &left);
            held[col] = held[col].min(chi2);
            moved[col] = Some(moved_by(ctx.targets, y, fit.free, &moves));
        }
    }
    for (col, &(k, _, _)) in checks.iter().enumerate() {
        candidates[k].1.limit_held = Some(held[col] >= fit.lm_shown);
    }
}

/// The candidates to try, in order: those Holm's step-down over the ranking finds
/// significant that explain enough, at most [`TRIES_PER_ROUND`]; where none explains
/// enough, the most significant alone (a share that small beside a larger one is a rival
/// the larger absorbs; alone, only its refit can tell). The scores have one degree of
/// freedom each, so best score first is smallest p first.
pub(super) fn significant(ranked: &[Ranked]) -> Vec<&Ranked> {
    let p_sorted: Vec<f64> = ranked.iter().map(|c| c.2.p_value).collect();
    let passing = &ranked[..holm_significant(&p_sorted, ALPHA)];
    let enough: Vec<&Ranked> = passing
        .iter()
        .filter(|c| c.2.explained >= MIN_EXPLAINED)
        .take(TRIES_PER_ROUND)
        .collect();
    if enough.is_empty() {
        passing.iter().take(1).collect()
    } else {
        enough
    }
}

/// The verdict of a round where no candidate is significant. Systematic mismatches left
/// (`mismatches`) with nothing in the catalogue to explain them are physics outside it,
/// never "nothing missing".
pub(super) fn none_significant(ranked: &[Ranked], mismatches: &[locate::Mismatch]) -> String {
    let head = match locate::unexplained(mismatches) {
        Some(list) => format!(
            "the misfit in {list} is not explained by any mechanism of the catalogue: none explains"
        ),
        None => "nothing missing: no mechanism explains".to_string(),
    };
    let listed: Vec<Candidate> = ranked.iter().map(|c| c.1.clone()).collect();
    // Scores that one mechanism tested alone would pass, but the catalogue's six do not:
    // where a user with more recordings of those tests should look first.
    let weak: Vec<String> = listed
        .iter()
        .filter(|c| c.p_value < ALPHA)
        .map(|c| format!("{} (p = {})", c.mechanism, three_figures(c.p_value)))
        .collect();
    let weak = match weak.as_slice() {
        [] => String::new(),
        w => format!(
            "; weak evidence, short of what a claim over the catalogue needs: {}",
            w.join(", ")
        ),
    };
    format!(
        "{head} the remaining misfit at p < {} (familywise {ALPHA}: Holm over {} mechanisms){weak}; {}",
        three_figures(ALPHA / ranked.len().max(1) as f64),
        ranked.len(),
        detection_limits(&listed)
    )
}

fn candidate_words(id: MechanismId, s: &score::Score, evidence: &[(TestKind, f64)]) -> String {
    let m = id.mechanism();
    let tests: Vec<String> = evidence
        .iter()
        .take(3)
        .map(|(t, f)| format!("{t} {:.0} %", 100.0 * f))
        .collect();
    format!(
        "{}: explains {:.0} % of the remaining misfit (LM = {:.1}, p = {:.2e}); signature: {}; evidence from {}",
        m.what,
        100.0 * s.explained,
        s.lm,
        s.p_value,
        m.signature,
        if tests.is_empty() { "none".into() } else { tests.join(", ") }
    )
}

/// Holm's step-down at `alpha` over one round's p values, sorted ascending: how many lead
/// the list significantly (the j-th smallest of m passes below alpha/(m − j), and the first
/// that fails stops the list).
fn holm_significant(p_sorted: &[f64], alpha: f64) -> usize {
    let m = p_sorted.len();
    p_sorted
        .iter()
        .enumerate()
        .take_while(|(j, p)| **p < alpha / (m - j) as f64)
        .count()
}

/// What the recordings could have shown: each mechanism's smallest detectable magnitude,
/// where the check by simulation did not contradict it.
fn detection_limits(candidates: &[Candidate]) -> String {
    // A candidate's limit in its unit, where it has one.
    let limit = |c: &Candidate| {
        let unit = match c.mechanism.mechanism().unit {
            "deg" => "°",
            "-" => "",
            u => u,
        };
        c.detectable.map(|m| format!("{}{unit}", three_figures(m)))
    };
    let mut hidden: Vec<String> = candidates
        .iter()
        .filter(|c| limit_stated(c.mechanism) && c.limit_held != Some(false))
        .filter_map(|c| {
            let unchecked = if c.limit_held.is_none() {
                " (unchecked)"
            } else {
                ""
            };
            Some(format!("{} from {}{unchecked}", c.mechanism, limit(c)?))
        })
        .collect();
    let beyond: Vec<&str> = candidates
        .iter()
        .filter(|c| c.detectable.is_none())
        .map(|c| c.mechanism.name())
        .collect();
    if !beyond.is_empty() {
        hidden.push(format!("{} nowhere in its range", beyond.join(" or ")));
    }
    let failed: Vec<String> = candidates
        .iter()
        .filter(|c| c.limit_held == Some(false))
        .filter_map(|c| Some(format!("{} (first order {})", c.mechanism, limit(c)?)))
        .collect();
    let unmeasured: Vec<&str> = candidates
        .iter()
        .filter(|c| !limit_stated(c.mechanism) && c.detectable.is_some())
        .map(|c| c.mechanism.name())
        .collect();
    let mut parts = Vec::new();
    if !hidden.is_empty() {
        parts.push(format!(
            "to first order these recordings would show, nine times in ten, {} (each limit checked by simulating the mechanism at {LIMIT_CHECK} times it on this specimen and {LIMIT_STEPS} refitting steps of the free parameters; another specimen may hide more)",
            hidden.join(", ")
        ));
    }
    if !failed.is_empty() {
        parts.push(format!(
            "no detection limit is claimed for {}: simulated at {LIMIT_CHECK} times that limit, what the free parameters left of its effect fell short of it",
            failed.join(", ")
        ));
    }
    if !unmeasured.is_empty() {
        parts.push(format!(
            "no detection limit is stated for {}: none has been shown to hold on recordings made with it at {LIMIT_CHECK} times the limit, on another specimen, every parameter free",
            unmeasured.join(", ")
        ));
    }
    parts.join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn candidate(id: MechanismId, detectable: Option<f64>, limit_held: Option<bool>) -> Candidate {
        Candidate {
            mechanism: id,
            score: 0.0,
            p_value: 1.0,
            explained: 0.0,
            evidence: Vec::new(),
            words: String::new(),
            detectable,
            limit_held,
            status: "untried".into(),
            pace: 1.0,
        }
    }

    fn ranked(id: MechanismId, p_value: f64) -> Ranked {
        let score = score::Score {
            lm: 0.5,
            p_value,
            explained: 0.05,
            step: 0.0,
            shift: Vec::new(),
            shares: Vec::new(),
        };
        let c = Candidate {
            p_value,
            ..candidate(id, None, None)
        };
        (0, c, score)
    }

    fn mismatch(z: f64) -> locate::Mismatch {
        locate::Mismatch {
            test: TestKind::Ucs,
            quantity: "CD/UCS".into(),
            range: "all".into(),
            z,
            points: 1,
            run: 1,
            systematic: z.abs() > locate::SYSTEMATIC_Z,
            words: String::new(),
        }
    }

    #[test]
    fn a_systematic_mismatch_no_mechanism_explains_is_outside_the_catalogue() {
        let ranking = [ranked(MechanismId::PlatenFriction, 0.2)];
        let outside = none_significant(&ranking, &[mismatch(4.2)]);
        assert!(
            outside.starts_with(
                "the misfit in ucs CD/UCS (all, z +4.2) is not explained by any mechanism of the catalogue"
            ),
            "{outside}"
        );
        assert!(!outside.contains("nothing missing"), "{outside}");
        // Mismatches within the noise: nothing is missing.
        let within = none_significant(&ranking, &[mismatch(1.5)]);
        assert!(within.starts_with("nothing missing"), "{within}");
        assert!(!within.contains("weak evidence"), "{within}");
        // A score one mechanism alone would pass, short of Holm's over six, is named.
        let weak = none_significant(&[ranked(MechanismId::ShearDilation, 0.044)], &[]);
        assert!(
            weak.contains("weak evidence, short of what a claim over the catalogue needs: shear_dilation (p = 0.0440)"),
            "{weak}"
        );
    }

    #[test]
    fn a_small_share_is_tried_only_where_nothing_larger_passes() {
        let with_share = |id, p_value, explained| {
            let mut r = ranked(id, p_value);
            r.2.explained = explained;
            r
        };
        let ids = |tried: Vec<&Ranked>| tried.iter().map(|r| r.1.mechanism).collect::<Vec<_>>();
        // Alone, the most significant small share is tried; the one behind it is not.
        let small = [
            with_share(MechanismId::Heterogeneity, 1e-6, 0.05),
            with_share(MechanismId::BilinearEnvelope, 1e-5, 0.04),
        ];
        assert_eq!(ids(significant(&small)), [MechanismId::Heterogeneity]);
        // Beside a large share, the small one is its rival and is not tried.
        let mixed = [
            with_share(MechanismId::CrackClosure, 1e-9, 0.4),
            with_share(MechanismId::BilinearEnvelope, 1e-6, 0.05),
        ];
        assert_eq!(ids(significant(&mixed)), [MechanismId::CrackClosure]);
        // Nothing significant: nothing is tried, whatever its share.
        let weak = [with_share(MechanismId::Heterogeneity, 0.2, 0.5)];
        assert!(significant(&weak).is_empty());
    }

    #[test]
    fn a_limit_its_simulation_contradicts_or_never_measured_is_not_claimed() {
        let words = detection_limits(&[
            candidate(MechanismId::MatrixStorage, Some(0.002), Some(true)),
            candidate(MechanismId::CrackClosure, Some(0.972), None),
            candidate(MechanismId::BilinearEnvelope, Some(0.256), None),
            candidate(MechanismId::PlatenFriction, None, None),
        ]);
        assert!(
            words.contains("would show, nine times in ten, matrix_storage from 0.00200,"),
            "{words}"
        );
        for id in ["crack_closure", "bilinear_envelope"] {
            assert!(!words.contains(&format!("{id} from")), "{words}");
        }
        assert!(
            words.contains(
                "no detection limit is stated for crack_closure, bilinear_envelope: none has been shown to hold"
            ),
            "{words}"
        );
        assert!(
            words.contains("platen_friction nowhere in its range"),
            "{words}"
        );
        // A limit its simulation contradicts is not claimed, and nothing is said to be shown.
        let words = detection_limits(&[candidate(
            MechanismId::MatrixStorage,
            Some(0.004),
            Some(false),
        )]);
        assert!(
            words.contains("no detection limit is claimed for matrix_storage"),
            "{words}"
        );
        assert!(!words.contains("would show"), "{words}");
    }

    #[test]
    fn holm_steps_down_and_stops_at_the_first_failure() {
        // Six mechanisms at 1 %: thresholds 0.00167, 0.002, 0.0025, 0.00333, 0.005, 0.01.
        assert_eq!(
            holm_significant(&[1e-4, 1.9e-3, 3e-3, 0.2, 0.3, 0.4], 0.01),
            2
        );
        // The fourth would pass its own threshold, but the third failed first.
        assert_eq!(
            holm_significant(&[1e-4, 1e-4, 0.003, 0.003, 0.3, 0.4], 0.01),
            2
        );
        assert_eq!(holm_significant(&[0.004, 0.009], 0.01), 2);
        assert_eq!(holm_significant(&[0.006, 0.009], 0.01), 0);
        assert_eq!(holm_significant(&[], 0.01), 0);
    }
}
