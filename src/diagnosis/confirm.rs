//! A round's confirmation: its significant candidates refitted (best score first), each
//! judged by BIC and the held-out check, and the one that passes and fits best accepted.

use super::budget::{line_overhead, refit_budget, LINE_STEPS};
use super::intervals::{magnitude_intervals, profile_rise, Interval};
use super::rank::{significant, Ranked};
use super::refit::{refit, Starts, Trial};
use super::{
    fall_from_none, three_figures, Candidate, Context, HeldOut, Options, Round, Standing,
    DECISIVE_BIC, FRESH_SEEDS,
};
use crate::error::Result;
use crate::targets::space::to_unit;

/// A refitted magnitude this far up its range (as the search maps it to [0, 1]) is at its top.
const AT_TOP: f64 = 0.99;

/// Where a round stands when its candidates are confirmed.
pub(super) struct RoundAt<'a> {
    /// The polished fit, and the fit before that polish (a refit may start from either).
    pub x: &'a [f64],
    pub unpolished: &'a [f64],
    /// The parameters this round fits.
    pub free: &'a [usize],
    pub current: &'a Standing,
    /// Whether `x` is polished: where the time budget left the calibrated fit as it was,
    /// a refit's fall is in part the base parameters' own optimisation.
    pub polished: bool,
    /// The round's model's wall per evaluation as a multiple of the calibration's.
    pub pace: f64,
}

/// Refits each significant candidate of `ranked` in turn and records every refit as a
/// round; the accepted trial, if any passes. The score is first order, and two mechanisms with alike signatures
/// (closure's and dilation's compliance) are told apart by their fits.
pub(super) fn confirm(
    ctx: &Context,
    at: RoundAt,
    ranked: &[Ranked],
    opts: Options,
    say: &mut dyn FnMut(&str),
) -> Result<(Vec<Round>, Option<Trial>)> {
    // The round's whole ranking, as its records list it.
    let listed: Vec<Candidate> = ranked.iter().map(|c| c.1.clone()).collect();
    let mut rounds = Vec::new();
    let mut trials: Vec<Trial> = Vec::new();
    // Each refit frees one parameter more than this round fits: every search has one budget.
    let full = refit_budget(at.free.len() + 1, opts);
    for (m_idx, top, top_score) in significant(ranked) {
        // Every candidate adds one parameter, so none can beat a passing refit's BIC by
        // more than the χ² that refit leaves.
        if trials
            .iter()
            .any(|t| t.passes && t.refit.after.chi2 < DECISIVE_BIC)
        {
            break;
        }
        // Short of time a refit searches with what its start and held-out check leave (see
        // `refit`): a first confirmation now beats none, and `calibrate diagnose` goes on
        // from the cached simulations. Under a deadline it walks the Gauss–Newton line one
        // point at a time, keeping to the pace those points measure: six starts side by side
        // cannot stop midway, and the probe's pace, at a small magnitude, is no bound on
        // theirs (on LdB closure's starts ran 1.5 times its probe's, and the held-out check
        // no longer fitted after them). It is started where two points and the check fit at
        // the probe's pace.
        let pace = at.pace * top.pace;
        let starts = match ctx.budget {
            None => Starts::Every,
            Some(_) => Starts::Line { pace },
        };
        if !ctx.in_time(line_overhead(LINE_STEPS, pace, at.pace)) {
            let verdict = format!(
                "time budget spent before {} could be refitted: `calibrate diagnose` on this run confirms it (the simulations so far are cached)",
                top.mechanism
            );
            say(&verdict);
            if trials.is_empty() {
                rounds.push(Round::untried(
                    listed.clone(),
                    at.current,
                    at.polished,
                    verdict,
                ));
            }
            break;
        }
        say(&format!("trying {}", top.words));
        let refitted = refit(ctx, &at, *m_idx, top_score, full, starts)?;
        // A mechanism driven to the top of its range may stand in for more than it can be:
        // said, not rejected (hidden heterogeneity 0.6 was refitted at its top, 0.8).
        let at_top = to_unit(&ctx.targets.parameters[*m_idx], refitted.value) >= AT_TOP;
        // BIC must fall by more than a difference barely worth a mention: the χ² in it is
        // already scaled by the specimens' spread (`Scales`).
        let bic_falls = refitted.after.bic < at.current.bic - DECISIVE_BIC;
        let held_out = refitted.held_out.as_ref().map(|h| h.passed);
        trials.push(Trial {
            index: *m_idx,
            mechanism: top.mechanism,
            passes: bic_falls && held_out == Some(true),
            at_top,
            refit: refitted,
            reaches_none: None,
            undecided: bic_falls && held_out.is_none(),
        });
    }
    let best = distinct_best(ctx, &at, &mut trials, say);
    for (k, t) in trials.iter().enumerate() {
        let mut verdict = verdict(t, best.map(|b| (b == k, &trials[b])), at.current, full);
        if !at.polished && t.refit.after.bic < at.current.bic {
            verdict += UNPOLISHED;
        }
        say(&verdict);
        rounds.push(Round {
            candidates: listed.clone(),
            tried: Some(t.mechanism),
            before: at.current.clone(),
            after: Some(t.refit.after.clone()),
            held_out: t.refit.held_out.clone(),
            value: Some(t.refit.value),
            accepted: best == Some(k),
            verdict,
            searched: Some(t.refit.searched),
            undecided: t.undecided,
            polished: at.polished,
            residuals: t.refit.residuals.clone(),
        });
    }
    Ok((rounds, best.map(|k| trials.swap_remove(k))))
}

/// What a verdict adds where the round's fit was not polished.
const UNPOLISHED: &str = "; against the calibrated base model, which the time budget left unpolished: part of the fall may be optimisation the base fit lacked";

/// The passing trial with the least BIC whose magnitude the recordings tell from none: its
/// 95 % interval (the one the diagnosis reports, its simulations then cached) must exclude
/// the mechanism's absence, its lower bound, or the refit itself must: the model without the
/// mechanism, every other parameter refitted (the round's polished fit), is the profile at
/// none, and where its χ² lies more than the interval's rise above the refit's, none is
/// outside the interval whatever the linearisation says (it is local, and a mechanism such
/// as closure acts most at small magnitudes). That holds only where the round's fit was
/// polished: against the calibrated fit the fall holds the base parameters' own
/// optimisation (LdB on a slow machine, the polish skipped: closure's best start alone
/// fell χ² 350.6 → 69.5 and was accepted). A passing trial without that interval — its
/// refit had no search (the interval at its start would be no refit's), or no time is left
/// for it — is undecided: neither accepted nor rejected.
fn distinct_best(
    ctx: &Context,
    at: &RoundAt,
    trials: &mut [Trial],
    say: &mut dyn FnMut(&str),
) -> Option<usize> {
    let none = |t: &Trial| ctx.targets.parameters[t.index].bounds[0];
    least_bic_told_from_none(trials, none, |t| {
        let with: Vec<usize> = at.free.iter().copied().chain([t.index]).collect();
        let (x, chi2) = (&t.refit.params, t.refit.after.chi2);
        if fell_past_none(at, chi2, profile_rise(ctx, chi2, with.len())) {
            return Told::Apart;
        }
        if t.refit.searched == 0 {
            return Told::Untold;
        }
        if !ctx.in_time_at(with.len() + FRESH_SEEDS as usize, t.refit.pace) {
            say("no time left for the interval that must exclude none");
            return Told::Untold;
        }
        magnitude_intervals(ctx, x, &with, &[t.index], chi2, t.refit.pace)
            .pop()
            .map_or(Told::Untold, Told::Interval)
    })
}

/// Whether a refit's `chi2` lies more than an interval's `rise` below the profile at none
/// ([`fall_from_none`]), so none is outside the interval.
fn fell_past_none(at: &RoundAt, chi2: f64, rise: f64) -> bool {
    fall_from_none(at.polished, at.current, chi2).is_some_and(|fall| fall > rise)
}

/// Whether a passing trial's magnitude is told from none.
enum Told {
    /// Its interval, to be compared with none.
    Interval(Interval),
    /// Without an interval: the profile at none lies above it.
    Apart,
    /// No interval could be taken.
    Untold,
}

/// The passing trial with the least BIC whose magnitude is told from its mechanism's `none`:
/// a best trial whose interval reaches none fails, one that cannot be told is undecided, and
/// the next is judged.
fn least_bic_told_from_none(
    trials: &mut [Trial],
    none: impl Fn(&Trial) -> f64,
    mut told: impl FnMut(&Trial) -> Told,
) -> Option<usize> {
    loop {
        let best = trials
            .iter()
            .enumerate()
            .filter(|(_, t)| t.passes)
            .min_by(|a, b| a.1.refit.after.bic.total_cmp(&b.1.refit.after.bic))
            .map(|(k, _)| k)?;
        match told(&trials[best]) {
            Told::Interval(i) if i.low <= none(&trials[best]) => {
                trials[best].passes = false;
                trials[best].reaches_none = Some(i);
            }
            Told::Untold => {
                trials[best].passes = false;
                trials[best].undecided = true;
            }
            _ => return Some(best),
        }
    }
}

/// What the refit of trial `t` says, given the round's best passing trial (and whether it
/// is `t`), the standing before and the search's full budget.
fn verdict(t: &Trial, best: Option<(bool, &Trial)>, current: &Standing, full: usize) -> String {
    let outcome = match (best, t.passes, &t.reaches_none) {
        (Some((true, _)), _, _) => "accepted".to_string(),
        (Some((false, b)), true, _) => format!("passes, but {} fits better", b.mechanism),
        _ if t.undecided && t.refit.held_out.is_none() => "undecided: BIC falls, but the time budget left no time for the held-out check that must confirm it".to_string(),
        _ if t.undecided => "undecided: it passes BIC and the held-out check, but the time budget left no search or no time for the 95 % interval that must exclude none before it is accepted".to_string(),
        (_, _, Some(i)) => format!(
            "rejected: its magnitude {} reaches none, so these recordings cannot tell it from its absence",
            i.words()
        ),
        _ => "rejected".to_string(),
    };
    let mut verdict = format!(
        "{} {outcome}: BIC {:.1} → {:.1}",
        t.mechanism, current.bic, t.refit.after.bic
    );
    match &t.refit.held_out {
        Some(h) => verdict += &held_out_words(h),
        None => verdict += ", no held-out check",
    }
    if t.at_top {
        verdict += &format!(
            "; its refit stops at the top of its range ({}): these recordings may ask for more of it than the range allows, or for physics outside the catalogue that it stands in for",
            three_figures(t.refit.value)
        );
    }
    if t.refit.searched < full {
        let start = match t.refit.walked {
            Some(n) => format!("the best of {n} points along its Gauss–Newton line"),
            None => "its best start".to_string(),
        };
        let search = match t.refit.searched {
            0 => format!("{start}, without the search's {full} evaluations"),
            had => format!("{had} of its search's {full} evaluations from {start}"),
        };
        verdict += &format!(
            " (a short refit, what the time budget left: {search}; `calibrate diagnose` on this run refits in full from the cached simulations)"
        );
    }
    verdict
}

/// A held-out check in a verdict's words.
fn held_out_words(h: &HeldOut) -> String {
    let mut words = format!(
        ", held-out {} χ² {:.1} → {:.1} (to fall by > {:.1}, the base model's scatter over them, and on most of them by their share)",
        h.test, h.chi2_before, h.chi2_after, h.margin
    );
    let n = h.specimens.len();
    if h.chi2_before - h.chi2_after > h.margin && 2 * h.sharing() <= n {
        words += &format!(
            "; the fall is one packing's, not the mechanism's: only {} of the {n} specimens fell by more than their share ({:.1})",
            h.sharing(),
            h.margin / n as f64
        );
    }
    words
}

#[cfg(test)]
mod tests {
    use super::super::refit::Refit;
    use super::super::HeldOut;
    use super::*;
    use crate::model::physics::MechanismId;

    fn trial(index: usize, mechanism: MechanismId, bic: f64, passes: bool) -> Trial {
        let after = Standing {
            chi2: bic,
            misfit: bic,
            bic,
            free: 3,
            within: 0,
        };
        let held_out = HeldOut {
            test: "ucs".into(),
            chi2_before: 2.0,
            chi2_after: 1.0,
            specimens: vec![(2.0, 1.0)],
            margin: 0.0,
            passed: passes,
        };
        let refit = Refit {
            value: 0.2,
            after,
            held_out: Some(held_out),
            params: Vec::new(),
            residuals: Vec::new(),
            searched: 12,
            walked: None,
            pace: 1.0,
        };
        Trial {
            index,
            mechanism,
            refit,
            passes,
            at_top: false,
            reaches_none: None,
            undecided: false,
        }
    }

    fn interval(mechanism: MechanismId, low: f64) -> Interval {
        Interval {
            mechanism,
            value: 0.2,
            low,
            high: 0.4,
            profile: Vec::new(),
            better: None,
        }
    }

    #[test]
    fn the_held_out_check_asks_more_than_another_packing_gives() {
        // The base model's χ² on three specimens: 100, 110, 120 (standard deviation 10).
        let judge = |after: [f64; 3]| {
            let specimens = [100.0, 110.0, 120.0].into_iter().zip(after).collect();
            HeldOut::judge("ucs".into(), specimens)
        };
        let small = judge([95.0, 105.0, 115.0]);
        assert!((small.margin - 10.0 * 3f64.sqrt()).abs() < 1e-12);
        assert!(
            !small.passed,
            "a fall of 15 is within the specimens' scatter"
        );
        // A fall far beyond it passes even where one specimen gets worse.
        let large = judge([10.0, 130.0, 20.0]);
        assert_eq!((large.chi2_before, large.chi2_after), (330.0, 160.0));
        assert!(large.passed);
        // The same sum carried by one specimen alone is that packing's.
        let alone = judge([100.0, 110.0, 10.0]);
        assert_eq!(alone.chi2_before - alone.chi2_after, 110.0);
        assert!(!alone.passed, "one specimen's fall is not the mechanism's");
    }

    #[test]
    fn a_refit_at_the_top_of_its_range_says_so() {
        let mut t = trial(0, MechanismId::Heterogeneity, 10.0, true);
        let current = t.refit.after.clone();
        let inside = verdict(&t, Some((true, &t)), &current, 12);
        assert!(!inside.contains("top of its range"), "{inside}");
        (t.at_top, t.refit.value) = (true, 0.8);
        let words = verdict(&t, Some((true, &t)), &current, 12);
        assert!(words.starts_with("heterogeneity accepted: BIC"), "{words}");
        assert!(
            words.contains("; its refit stops at the top of its range (0.800): these recordings may ask for more"),
            "{words}"
        );
    }

    #[test]
    fn only_a_polished_fit_is_the_profile_at_none() {
        let current = trial(0, MechanismId::CrackClosure, 350.0, true).refit.after;
        let mut at = RoundAt {
            x: &[],
            unpolished: &[],
            free: &[],
            current: &current,
            polished: true,
            pace: 1.0,
        };
        assert!(fell_past_none(&at, 70.0, 4.0));
        assert!(!fell_past_none(&at, 347.0, 4.0), "within the rise");
        at.polished = false;
        assert!(
            !fell_past_none(&at, 70.0, 4.0),
            "the calibrated fit's χ² holds the base parameters' own optimisation"
        );
    }

    #[test]
    fn a_refit_without_time_for_its_held_out_check_is_undecided_not_rejected() {
        let mut t = trial(0, MechanismId::CrackClosure, 10.0, false);
        (t.refit.held_out, t.undecided) = (None, true);
        let mut current = t.refit.after.clone();
        current.bic = 30.0;
        let words = verdict(&t, None, &current, 12);
        assert!(
            words.starts_with("crack_closure undecided: BIC falls, but the time budget left no time for the held-out check"),
            "{words}"
        );
        assert!(
            words.contains("BIC 30.0 → 10.0, no held-out check"),
            "{words}"
        );
    }

    #[test]
    fn a_passing_refit_whose_interval_reaches_none_is_rejected_for_the_next() {
        let mut trials = [
            trial(0, MechanismId::CrackClosure, 10.0, true),
            trial(1, MechanismId::ShearDilation, 12.0, true),
            trial(2, MechanismId::PlatenFriction, 5.0, false),
        ];
        let lows = [0.0, 0.1, 0.3];
        let best = least_bic_told_from_none(
            &mut trials,
            |_| 0.0,
            |t| Told::Interval(interval(t.mechanism, lows[t.index])),
        );
        assert_eq!(best, Some(1));
        assert!(!trials[0].passes);
        assert_eq!(trials[0].reaches_none.as_ref().map(|i| i.low), Some(0.0));
        assert!(trials[1].reaches_none.is_none());
    }

    #[test]
    fn none_is_accepted_when_every_interval_reaches_none_and_a_profile_apart_stands() {
        let mut trials = [trial(0, MechanismId::CrackClosure, 10.0, true)];
        let reaches = |t: &Trial| Told::Interval(interval(t.mechanism, 0.0));
        assert_eq!(
            least_bic_told_from_none(&mut trials, |_| 0.0, reaches),
            None
        );
        let mut trials = [trial(0, MechanismId::CrackClosure, 10.0, true)];
        assert_eq!(
            least_bic_told_from_none(&mut trials, |_| 0.0, |_| Told::Apart),
            Some(0)
        );
    }

    #[test]
    fn a_passing_refit_without_its_interval_is_undecided_and_the_next_is_judged() {
        let mut trials = [
            trial(0, MechanismId::CrackClosure, 10.0, true),
            trial(1, MechanismId::ShearDilation, 12.0, true),
        ];
        let told = |t: &Trial| match t.index {
            0 => Told::Untold,
            _ => Told::Apart,
        };
        assert_eq!(
            least_bic_told_from_none(&mut trials, |_| 0.0, told),
            Some(1)
        );
        assert!(trials[0].undecided && !trials[0].passes);
        let current = Standing {
            chi2: 20.0,
            misfit: 20.0,
            bic: 20.0,
            free: 2,
            within: 0,
        };
        let words = verdict(&trials[0], Some((false, &trials[1])), &current, 12);
        assert!(
            words.starts_with("crack_closure undecided: it passes"),
            "{words}"
        );
        assert!(!trials[1].undecided);
    }
}
