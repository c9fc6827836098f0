//! The diagnosis's budget, in evaluations at the calibration's pace: what a polish, a
//! ranking and a refit take, and what a refit searches with when the deadline is near.

use super::{Options, FRESH_SEEDS};
use crate::model::physics::MECHANISMS;

/// Evaluations of a polish of `free` parameters.
pub(super) fn polish_budget(free: usize, opts: Options) -> usize {
    (opts.refit_evals / 2).max(3 * (free + 1))
}

/// Evaluations a polish takes with the ranking that must follow it: at the polished point
/// the ranking needs a fresh Jacobian and every mechanism's secant, so a polish is only
/// started when both fit in the time left.
pub(super) fn polish_and_rank_evals(free: usize, opts: Options) -> usize {
    polish_budget(free, opts) + free + RANK_EVALS
}

/// Evaluations, at the calibration's pace, that the ranking's mechanism columns take: one per
/// mechanism and half as much again, since the probes run slower than the base model (on LdB
/// the six took 8.1 of the calibration's evaluations, shear dilation's 4× the others).
pub(super) const RANK_EVALS: usize = MECHANISMS.len() * 3 / 2;

/// Evaluations of a refit of `free` parameters (the mechanism's among them) before its
/// polish.
pub(super) fn refit_budget(free: usize, opts: Options) -> usize {
    // A Jacobian and a step or two at the least.
    opts.refit_evals.max(3 * (free + 1))
}

/// Evaluations of a refit's held-out check: both models on each unseen specimen.
pub(super) const HELD_OUT_EVALS: usize = 2 * FRESH_SEEDS as usize;

/// Evaluations, at the calibration's pace, of a held-out check of an extended model whose
/// evaluations take `pace` times the calibration's wall against the round's model, whose
/// take `before` times it: both on each unseen specimen.
pub(super) fn held_out_evals(pace: f64, before: f64) -> usize {
    (FRESH_SEEDS as f64 * (pace.max(1.0) + before.max(1.0))).ceil() as usize
}

/// Evaluations a refit under a deadline walks the Gauss–Newton line with at the least: the
/// full step and one more along it.
pub(super) const LINE_STEPS: usize = 2;

/// Evaluations, at the calibration's pace, of `steps` along the line at the extended model's
/// `pace` and the held-out check that must follow them, against the round's model, whose
/// evaluations take `before` times the calibration's: a refit under a deadline is started
/// where [`LINE_STEPS`] fit, and each further step only where it still fits with the check.
pub(super) fn line_overhead(steps: usize, pace: f64, before: f64) -> usize {
    (steps as f64 * pace.max(1.0)).ceil() as usize + held_out_evals(pace, before)
}

/// The search a refit of `free` parameters gets, its starts done, out of the `left`
/// evaluations the deadline allows (None: no deadline): its `full` budget, or what the
/// held-out check leaves, down to one Levenberg–Marquardt iteration (its start, a Jacobian
/// and two trial steps); 0 when not even that fits, and the best start stands.
pub(super) fn refit_share(full: usize, free: usize, left: Option<usize>) -> usize {
    let share = left.map_or(full, |l| full.min(l.saturating_sub(HELD_OUT_EVALS)));
    if share >= free + 3 {
        share
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slower_mechanism_asks_more_of_the_budget_before_its_refit() {
        let f = FRESH_SEEDS as usize;
        assert_eq!(held_out_evals(1.0, 1.0), 2 * f);
        assert_eq!(line_overhead(LINE_STEPS, 1.0, 1.0), LINE_STEPS + 2 * f);
        // Twice the base model's wall: the line's steps and the extended half of the check
        // double.
        assert_eq!(line_overhead(LINE_STEPS, 2.0, 1.0), 2 * LINE_STEPS + 3 * f);
        // A second round's, on a model already twice as slow, doubles the other half too.
        assert_eq!(line_overhead(LINE_STEPS, 2.0, 2.0), 2 * LINE_STEPS + 4 * f);
        // A mechanism never counts as cheaper than the base model.
        assert_eq!(
            line_overhead(LINE_STEPS, 0.5, 1.0),
            line_overhead(LINE_STEPS, 1.0, 1.0)
        );
        // The next step alone, and the check after it.
        assert_eq!(line_overhead(1, 2.3, 1.0), 3 + 10);
    }

    #[test]
    fn a_refit_short_of_time_searches_with_what_is_left_down_to_one_iteration() {
        // Ten parameters: one iteration is its start, ten Jacobian columns and two steps.
        assert_eq!(refit_share(33, 10, None), 33);
        assert_eq!(refit_share(33, 10, Some(100)), 33);
        assert_eq!(refit_share(33, 10, Some(HELD_OUT_EVALS + 20)), 20);
        assert_eq!(refit_share(33, 10, Some(HELD_OUT_EVALS + 13)), 13);
        // Short of one iteration the best start stands.
        assert_eq!(refit_share(33, 10, Some(HELD_OUT_EVALS + 12)), 0);
        assert_eq!(refit_share(33, 10, Some(0)), 0);
    }
}
