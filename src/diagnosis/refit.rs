//! Refitting: the polish of a model before it is scored, and the refit of a candidate with
//! its mechanism free, checked on specimens neither fit has seen.

use super::budget::{held_out_evals, line_overhead, polish_budget, refit_share};
use super::confirm::RoundAt;
use super::intervals::Interval;
use super::{moved_by, score, Context, HeldOut, Options, Standing, FRESH_SEEDS, FRESH_SEED_OFFSET};
use crate::calibrate::{calibrate, Method, Stage};
use crate::error::{Error, Result};
use crate::model::physics::MechanismId;
use crate::targets::misfit::Residual;
use crate::targets::space::from_unit;
use crate::targets::Target;
use std::time::Instant;

/// The model fitted again over its `free` parameters from `x`, on every target; `x` itself
/// where that does not lower χ².
pub(super) fn polish(
    ctx: &Context,
    x: Vec<f64>,
    free: &[usize],
    opts: Options,
) -> Result<Vec<f64>> {
    let stage = Stage {
        name: "polish before scoring",
        params: free.to_vec(),
        targets: ctx.judged.iter().collect(),
        budget: polish_budget(free.len(), opts),
    };
    let fit = calibrate(&ctx.eval, &[stage], Method::Lm, x.clone(), |_| {})
        .map_err(|e| Error::Internal(e.to_string()))?;
    let chi2 = |p: &[f64]| ctx.standing(p, free.len()).0.chi2;
    Ok(if chi2(&fit.params) < chi2(&x) {
        fit.params
    } else {
        x
    })
}

/// A candidate refitted in a round: its parameter's index, its id, what the refit gave and
/// whether it passed BIC, the held-out check and (the round's best) its interval's.
pub(super) struct Trial {
    pub index: usize,
    pub mechanism: MechanismId,
    pub refit: Refit,
    pub passes: bool,
    /// Whether its magnitude stopped at the top of its range (said in its verdict).
    pub at_top: bool,
    /// Its magnitude's 95 % interval where that reaches none, which failed it.
    pub reaches_none: Option<Interval>,
    /// Its BIC fell but the time left no held-out check, or it passed but without the
    /// interval that must tell it from none (`confirm`).
    pub undecided: bool,
}

/// What a refit with a mechanism gave.
pub(super) struct Refit {
    /// The mechanism's fitted value.
    pub value: f64,
    pub after: Standing,
    /// None where the time budget left no room for it.
    pub held_out: Option<HeldOut>,
    pub params: Vec<f64>,
    pub residuals: Vec<Residual>,
    /// Evaluations its search had: fewer than its full budget where the time budget cut it
    /// short.
    pub searched: usize,
    /// Points its walk along the Gauss–Newton line took, where it had a deadline.
    pub walked: Option<usize>,
    /// Its starts' wall per evaluation as a multiple of the calibration's.
    pub pace: f64,
}

/// How a refit picks the point its search starts from.
#[derive(Clone, Copy, Debug)]
pub(super) enum Starts {
    /// The best of every start (see [`refit`]), evaluated side by side.
    Every,
    /// Under a deadline: along the Gauss–Newton line, one point at a time (see
    /// [`walk_the_line`]), the mechanism's pace first expected as its probe in the ranking
    /// measured, then as the points measure it.
    Line { pace: f64 },
}

/// Refits with mechanism `m` free on every target and checks it on unseen specimens. It
/// warm-starts at the best of six: the score's first-order step of the mechanism alone and
/// its Gauss–Newton step with the fitted parameters' moves, both from the polished fit `x`;
/// that Gauss–Newton line at half and twice the step (the step is first order, and closure
/// acts far from linearly in its magnitude); a tenth of the step alone from `x`; and the
/// step alone from the fit before that polish. The polish fits the base model to every
/// target, so it gives up the targets the mechanism is needed for (on LdB it trades E for
/// the hydrostatic K); the unpolished fit kept them, and the mechanism may reconcile both.
/// Under a deadline it walks the Gauss–Newton line instead (`starts`).
pub(super) fn refit(
    ctx: &Context,
    at: &RoundAt,
    m: usize,
    s: &score::Score,
    full: usize,
    starts: Starts,
) -> Result<Refit> {
    let (x, unpolished, free) = (at.x, at.unpolished, at.free);
    let targets = ctx.targets;
    let p = &targets.parameters[m];
    // Along the Gauss–Newton line, `f` times the step.
    let along = |f: f64| {
        let shift: Vec<f64> = s.shift.iter().map(|d| f * d).collect();
        let mut y = moved_by(targets, x, free, &shift);
        y[m] = from_unit(p, (f * s.step).clamp(0.05, 1.0));
        y
    };
    let mut all_free: Vec<usize> = free.to_vec();
    all_free.push(m);
    let all: Vec<&Target> = ctx.judged.iter().collect();
    let (start, pace, walked) = match starts {
        Starts::Every => {
            let step = from_unit(p, s.step.clamp(0.05, 1.0));
            let mut alone = x.to_vec();
            alone[m] = step;
            let mut kept = unpolished.to_vec();
            kept[m] = step;
            // The extended model holds the base one: a tenth of the step alone from the
            // polished fit starts next to it, so the refit ends no worse than the base model
            // where every step out is worse (unseen, closure 2.34 on the user's protocol: from
            // the other starts the refit's χ² ended at 68.1 against the base model's 37.8).
            let mut near = x.to_vec();
            near[m] = from_unit(p, 0.1 * s.step.clamp(0.05, 1.0));
            let mut starts = vec![alone, along(1.0), along(0.5), along(2.0), near];
            if kept != starts[0] {
                starts.push(kept);
            }
            let started = Instant::now();
            let costs = ctx.eval.misfits(&starts, &all, "refit");
            // The extended model's evaluations may be slower than the calibration's (crack
            // closure's compliant contacts take more steps): the starts measure them.
            let pace = ctx.relative_pace(started.elapsed() / starts.len() as u32);
            let (start, _) = starts
                .into_iter()
                .zip(costs)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("at least two starts");
            (start, pace, None)
        }
        Starts::Line { pace } => {
            let line = Line {
                x,
                unit_step: s.step,
                pace,
                before: at.pace,
            };
            let (start, pace, walked) = walk_the_line(ctx, &line, along, &all);
            (start, pace, Some(walked))
        }
    };
    let budget = refit_share(full, all_free.len(), ctx.evals_left(pace));
    let stage = Stage {
        name: "refit",
        params: all_free.clone(),
        targets: all,
        budget,
    };
    let polished = if budget == 0 {
        start
    } else {
        calibrate(&ctx.eval, &[stage], Method::Lm, start, |_| {})
            .map(|f| f.params)
            .map_err(|e| Error::Internal(e.to_string()))?
    };
    // The held-out check: the extended model's prediction on specimens neither fit has seen,
    // over the tests the mechanism acts on. Leaving a test out instead fails where it matters
    // most: a mechanism that resolves a conflict between two tests (closure: the UCS test's
    // E against the hydrostatic K) has no evidence left in either alone.
    // Without time for it the refit is judged undecided rather than the deadline missed.
    let fresh = targets.seed + FRESH_SEED_OFFSET;
    let held_out = ctx.in_time(held_out_evals(pace, at.pace)).then(|| {
        HeldOut::judge(
            format!(
                "the tests it acts on, on {FRESH_SEEDS} unseen specimens (seeds {fresh}–{})",
                fresh + FRESH_SEEDS - 1
            ),
            ctx.chi2_pairs_unseen(x, &polished, fresh, p.name),
        )
    });
    let (after, res) = ctx.standing(&polished, all_free.len());
    Ok(Refit {
        value: polished[m],
        after,
        held_out,
        params: polished,
        residuals: res,
        searched: budget,
        walked,
        pace,
    })
}

/// The Gauss–Newton line a refit under a deadline walks: from the round's fit `x`, the
/// mechanism's step `unit_step` (its range mapped to [0, 1]), the extended model's expected
/// `pace` and the round's model's, `before`.
struct Line<'a> {
    x: &'a [f64],
    unit_step: f64,
    pace: f64,
    before: f64,
}

/// The best point of a walk along the Gauss–Newton line (`along(f)`: `f` times the step),
/// one evaluation at a time while the next and the held-out check after it fit before the
/// deadline (see [`best_factor`]); the round's fit itself, the mechanism at none, where no
/// point is better, which the refit's BIC then rejects. Returns the point, the pace its
/// evaluations measured and how many it took.
fn walk_the_line(
    ctx: &Context,
    line: &Line,
    along: impl Fn(f64) -> Vec<f64>,
    all: &[&Target],
) -> (Vec<f64>, f64, usize) {
    let (mut pace, mut walked, mut took) = (line.pace, 0u32, std::time::Duration::ZERO);
    let base = ctx.eval.score(line.x, all).0;
    let best = best_factor(base, line.unit_step, |f| {
        if !ctx.in_time(line_overhead(1, pace, line.before)) {
            return None;
        }
        let started = Instant::now();
        let cost = ctx.eval.misfits(&[along(f)], all, "refit")[0];
        (walked, took) = (walked + 1, took + started.elapsed());
        pace = ctx.relative_pace(took / walked);
        Some(cost)
    });
    let point = best.map_or_else(|| line.x.to_vec(), along);
    (point, pace, walked as usize)
}

/// The factor of the step with the least `cost` (None where it stops short of time) of a
/// walk from the full step: doubling while the cost falls and the mechanism (`unit_step`
/// times the factor, its range mapped to [0, 1]) is below the top of its range, since closure
/// acts far from linearly in its magnitude (v0.7.8 on LdB: twice the first-order step fitted
/// best); or, where the full step costs more than the round's fit (`base`, at factor 0),
/// halving down to an eighth until one costs less (v0.7.10 on LdB: half). Then, where the
/// points bracket the least, once more at the least of the parabola through it and its
/// neighbours. None where no point costs less than `base`.
fn best_factor(base: f64, unit_step: f64, mut cost: impl FnMut(f64) -> Option<f64>) -> Option<f64> {
    let mut seen = vec![(0.0, base)];
    let mut f = 1.0;
    let bracketed = loop {
        let Some(c) = cost(f) else { break false };
        let better = c < least(&seen).1;
        seen.push((f, c));
        f = match (better, f >= 1.0) {
            (true, true) if f * unit_step < 1.0 => 2.0 * f,
            (false, false) if f > 0.125 => 0.5 * f,
            (false, true) if f == 1.0 => 0.5,
            _ => break true,
        };
    };
    if let Some(v) = bracketed.then(|| vertex(&seen)).flatten() {
        if let Some(c) = cost(v) {
            seen.push((v, c));
        }
    }
    let (f, _) = least(&seen);
    (f > 0.0).then_some(f)
}

/// The (factor, cost) of least cost.
fn least(seen: &[(f64, f64)]) -> (f64, f64) {
    *seen
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("the round's fit")
}

/// Where the parabola through the least-cost point of `seen` and its nearest neighbours on
/// either side is least, where they bracket it and that lies apart from the point (by more
/// than a twentieth of the bracket).
fn vertex(seen: &[(f64, f64)]) -> Option<f64> {
    let (fb, cb) = least(seen);
    let below = seen
        .iter()
        .filter(|p| p.0 < fb)
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let above = seen
        .iter()
        .filter(|p| p.0 > fb)
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let (&(fa, ca), &(fc, cc)) = (below?, above?);
    let num = (fb - fa).powi(2) * (cb - cc) - (fb - fc).powi(2) * (cb - ca);
    let den = (fb - fa) * (cb - cc) - (fb - fc) * (cb - ca);
    let v = fb - 0.5 * num / den;
    (v.is_finite() && v > fa && v < fc && (v - fb).abs() > 0.05 * (fc - fa)).then_some(v)
}

#[cfg(test)]
mod tests {
    use super::best_factor;

    /// The factors a walk evaluates over the cost curve `cost`, and the one it keeps.
    fn walk(base: f64, unit_step: f64, cost: impl Fn(f64) -> f64) -> (Vec<f64>, Option<f64>) {
        let mut seen = Vec::new();
        let best = best_factor(base, unit_step, |f| {
            seen.push(f);
            Some(cost(f))
        });
        (seen, best)
    }

    #[test]
    fn a_walk_doubles_while_the_fit_improves_and_halves_where_the_full_step_overshoots() {
        // Least cost at 2.6 times the step: 1, 2, 4, then the parabola's least through them.
        let (seen, best) = walk(10.0, 0.2, |f| (f - 2.6).powi(2));
        assert_eq!(seen.len(), 4);
        assert_eq!(seen[..3], [1.0, 2.0, 4.0]);
        assert!((seen[3] - 2.6).abs() < 1e-12 && best == Some(seen[3]));
        // The top of the range stops the doubling, 0.6 × 2 past it, and nothing lies above.
        let (seen, best) = walk(10.0, 0.6, |f| -f);
        assert_eq!((seen, best), (vec![1.0, 2.0], Some(2.0)));
        // The full step overshoots: halved until one beats the round's fit, which brackets
        // the least with it (at 0.2).
        let (seen, best) = walk(0.4, 0.2, |f| (f - 0.2).powi(2) * 10.0);
        assert_eq!(seen[..3], [1.0, 0.5, 0.25]);
        assert!((seen[3] - 0.2).abs() < 1e-12 && best == Some(seen[3]));
        // Nothing along the line beats it: the round's fit stands.
        let (seen, best) = walk(0.0, 0.2, |f| f);
        assert_eq!((seen, best), (vec![1.0, 0.5, 0.25, 0.125], None));
        // A parabola whose least lies at the best point asks for nothing more.
        let (seen, _) = walk(10.0, 0.2, |f| (f - 2.0).powi(2));
        assert_eq!(seen, [1.0, 2.0, 4.0]);
    }

    #[test]
    fn a_walk_short_of_time_keeps_the_best_it_reached() {
        let mut left = 1;
        let best = best_factor(10.0, 0.2, |f| {
            (left > 0).then(|| {
                left -= 1;
                f
            })
        });
        assert_eq!(best, Some(1.0));
        assert_eq!(best_factor(10.0, 0.2, |_| None), None);
    }
}
