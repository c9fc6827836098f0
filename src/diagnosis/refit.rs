//! Refitting: the polish of a model before it is scored, and the refit of a candidate with
//! its mechanism free, checked on specimens neither fit has seen.

use super::budget::{held_out_evals, polish_budget, refit_share};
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
    /// Its starts' wall per evaluation as a multiple of the calibration's.
    pub pace: f64,
}

/// Refits with mechanism `m` free on every target and checks it on unseen specimens. It
/// warm-starts at the best of six: the score's first-order step of the mechanism alone and
/// its Gauss–Newton step with the fitted parameters' moves, both from the polished fit `x`;
/// that Gauss–Newton line at half and twice the step (the step is first order, and closure
/// acts far from linearly in its magnitude); a tenth of the step alone from `x`; and the
/// step alone from the fit before that polish. The polish fits the base model to every
/// target, so it gives up the targets the mechanism is needed for (on LdB it trades E for
/// the hydrostatic K); the unpolished fit kept them, and the mechanism may reconcile both.
pub(super) fn refit(
    ctx: &Context,
    at: &RoundAt,
    m: usize,
    s: &score::Score,
    full: usize,
) -> Result<Refit> {
    let (x, unpolished, free) = (at.x, at.unpolished, at.free);
    let targets = ctx.targets;
    let p = &targets.parameters[m];
    let step = from_unit(p, s.step.clamp(0.05, 1.0));
    let mut alone = x.to_vec();
    alone[m] = step;
    let mut kept = unpolished.to_vec();
    kept[m] = step;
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
    // The extended model holds the base one: a tenth of the step alone from the polished
    // fit starts next to it, so the refit ends no worse than the base model where every
    // step out is worse (unseen, closure 2.34 on the user's protocol: from the other starts
    // the refit's χ² ended at 68.1 against the base model's 37.8).
    let mut near = x.to_vec();
    near[m] = from_unit(p, 0.1 * s.step.clamp(0.05, 1.0));
    let mut starts = vec![alone, along(1.0), along(0.5), along(2.0), near];
    if kept != starts[0] {
        starts.push(kept);
    }
    let started = Instant::now();
    let costs = ctx.eval.misfits(&starts, &all, "refit");
    // The extended model's evaluations may be slower than the calibration's (crack closure's
    // compliant contacts take more steps): the starts measure them.
    let pace = ctx.relative_pace(started.elapsed() / starts.len() as u32);
    let budget = refit_share(full, all_free.len(), ctx.evals_left(pace));
    let (start, _) = starts
        .into_iter()
        .zip(costs)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least two starts");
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
        pace,
    })
}
