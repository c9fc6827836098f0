//! How closely the recordings and the specimen fix an accepted mechanism's magnitude: its
//! 95 % interval.

use super::{three_figures, Context, FRESH_SEEDS, FRESH_SEED_OFFSET};
use crate::calibrate::evidence::{covariance, jacobian};
use crate::diagnosis::score;
use crate::model::physics::MechanismId;
use crate::targets::misfit::FAILED_Z;
use crate::targets::space::{from_unit, to_unit};
use crate::targets::Targets;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// An accepted mechanism's magnitude with its 95 % interval. Two parts, added in quadrature:
/// - the recordings' own: the magnitudes whose linearised profile χ² stays within 1.96² of
///   the final fit's, every other free parameter moving within its bounds to take up what it
///   can (the same box-constrained least squares as the score test). Where the recordings
///   hardly see a change of magnitude (friction that already grips the specimen's ends) it
///   is wide;
/// - the specimen's: the fit ran on one grain packing and the recordings came from another,
///   so the magnitude moves with the packing. Refitting (Gauss–Newton, linearised) to each of
///   the held-out check's unseen specimens at the final fit gives the magnitude each would
///   have given; their spread, with Student's t for so few, widens the interval.
///
/// It is local: it cannot know of a better minimum the refit did not reach.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Interval {
    pub mechanism: MechanismId,
    pub value: f64,
    /// The interval's ends, within the parameter's bounds.
    pub low: f64,
    pub high: f64,
}

impl Interval {
    /// Lifts a low end that reaches `none` where the profile there is known exactly: χ²
    /// `rise` above the fit (the model without the mechanism, refitted). More than the
    /// interval's `needed` rise contradicts the linearisation, and a quadratic profile through
    /// the fit and that point crosses `needed` at none + (value − none)·(1 − √(needed/rise)).
    /// A low end the linearisation put above none is its own and stays.
    pub fn floor_by_profile(&mut self, none: f64, rise: f64, needed: f64) {
        if self.low <= none && rise > needed && self.value > none {
            self.low = none + (self.value - none) * (1.0 - (needed / rise).sqrt());
        }
    }

    /// "0.170, 95 % interval 0.063–0.277".
    pub fn words(&self) -> String {
        format!(
            "{}, 95 % interval {}–{}",
            three_figures(self.value),
            three_figures(self.low),
            three_figures(self.high)
        )
    }
}

/// Half-width of a two-sided 95 % interval in standard errors.
const Z95: f64 = 1.96;

/// Student's t for a two-sided 95 % interval from [`FRESH_SEEDS`] specimens (3 degrees of
/// freedom: each specimen's shift is measured from the fit's own, itself a draw).
const T95_SPECIMENS: f64 = 3.18;

/// The intervals of the `active` mechanisms at `x`, where `free` (the active among them) were
/// fitted to χ² `chi2`: one Jacobian column per free parameter.
pub(super) fn magnitude_intervals(
    ctx: &Context,
    x: &[f64],
    free: &[usize],
    active: &[usize],
    chi2: f64,
) -> Vec<Interval> {
    let jac = ctx.scales.rows(jacobian(&ctx.eval, x, free));
    let room = room(ctx.targets, x, free);
    let needed = profile_rise(ctx, chi2, free.len());
    let spread = specimen_spread(ctx, x, &jac);
    active
        .iter()
        .filter_map(|&m| {
            let k = free.iter().position(|&i| i == m)?;
            let p = &ctx.targets.parameters[m];
            let u = to_unit(p, x[m]);
            let (down, up) = reach(&jac, &room, k, needed);
            let widen = |d: f64| (d * d + (T95_SPECIMENS * spread[k]).powi(2)).sqrt();
            Some(Interval {
                mechanism: p.name.mechanism().expect("an interval is of a mechanism"),
                value: x[m],
                low: from_unit(p, (u - widen(down)).max(0.0)),
                high: from_unit(p, (u + widen(up)).min(1.0)),
            })
        })
        .collect()
}

/// Per free parameter (unit of its range): the standard deviation of its estimate from one
/// specimen to another. Each unseen specimen's residuals at `x` differ from the fit's own by
/// δe; the Gauss–Newton step (JᵀJ)⁻¹Jᵀδe is how far a refit to that specimen would move the
/// parameters. The shifts' root mean square over √2 (two draws apart) is the spread. A
/// parameter no residual sees (the Brazilian's KIc scale where only the UCS test was
/// recorded) is left out of the step, and its spread is zero: its interval is then the
/// recordings'. Were it kept, JᵀJ would be singular and every parameter's spread lost.
fn specimen_spread(ctx: &Context, x: &[f64], jac: &[Vec<f64>]) -> Vec<f64> {
    let own = ctx.scales.e(&ctx.residuals(x));
    let first = ctx.targets.seed + FRESH_SEED_OFFSET;
    let others: Vec<Vec<f64>> = (first..first + FRESH_SEEDS)
        .into_par_iter()
        .map(|seed| ctx.scales.e(&ctx.residuals_on(x, seed)))
        .collect();
    spread_of_refits(jac, &own, &others)
}

/// [`specimen_spread`] from the fit's residuals `own` and each other specimen's `others`.
fn spread_of_refits(jac: &[Vec<f64>], own: &[f64], others: &[Vec<f64>]) -> Vec<f64> {
    let n = jac.first().map_or(0, |r| r.len());
    let seen: Vec<usize> = (0..n)
        .filter(|&c| jac.iter().any(|row| row[c] != 0.0))
        .collect();
    let sub: Vec<Vec<f64>> = jac
        .iter()
        .map(|row| seen.iter().map(|&c| row[c]).collect())
        .collect();
    let mut spread = vec![0.0; n];
    let Some(cov) = covariance(&sub, seen.len()) else {
        return spread;
    };
    let shifts: Vec<Vec<f64>> = others
        .iter()
        .map(|other| {
            // Jᵀδe over the targets both specimens produced.
            let mut gradient = vec![0.0; seen.len()];
            for ((row, a), b) in sub.iter().zip(own).zip(other) {
                let delta = b - a;
                if delta.is_finite() && a.abs() < FAILED_Z && b.abs() < FAILED_Z {
                    for (g, r) in gradient.iter_mut().zip(row) {
                        *g += r * delta;
                    }
                }
            }
            cov.iter()
                .map(|c| c.iter().zip(&gradient).map(|(c, g)| c * g).sum())
                .collect()
        })
        .collect();
    for (s, &c) in seen.iter().enumerate() {
        let ms = shifts.iter().map(|v| v[s] * v[s]).sum::<f64>() / shifts.len() as f64;
        spread[c] = (0.5 * ms).sqrt();
    }
    spread
}

/// How far column `k` of the sensitivities `jac` may move down and up (unit of its range,
/// within its own `room`) before the linearised χ² rises by `needed`, while every other
/// column moves within its room to take up what it can. A partner that could mimic the
/// column only by leaving its bounds (the aperture mimicking matrix storage through the
/// joints' porosity) takes up no more than its bounds allow.
pub(super) fn reach(jac: &[Vec<f64>], room: &[(f64, f64)], k: usize, needed: f64) -> (f64, f64) {
    let others: Vec<usize> = (0..room.len()).filter(|&c| c != k).collect();
    let partners: Vec<Vec<f64>> = jac
        .iter()
        .map(|row| others.iter().map(|&c| row[c]).collect())
        .collect();
    let partner_room: Vec<(f64, f64)> = others.iter().map(|&c| room[c]).collect();
    // Moving k by +t misses as a mechanism of signature −J_k would at t.
    let side = |sign: f64, own: f64| {
        let g: Vec<f64> = jac.iter().map(|row| -sign * row[k]).collect();
        score::detectable(&partners, &partner_room, &g, needed).map_or(own, |d| d.min(own))
    };
    (side(-1.0, room[k].0), side(1.0, room[k].1))
}

/// How far each of the `free` parameters may still move down and up from `x` (unit of its
/// range) before it meets a bound.
pub(super) fn room(targets: &Targets, x: &[f64], free: &[usize]) -> Vec<(f64, f64)> {
    free.iter()
        .map(|&i| {
            let u = to_unit(&targets.parameters[i], x[i]);
            (u, 1.0 - u)
        })
        .collect()
}

/// The rise of χ² above a fit's `chi2` (with `free` parameters) that bounds its 95 %
/// interval: 1.96², widened by the Birge ratio.
pub(super) fn profile_rise(ctx: &Context, chi2: f64, free: usize) -> f64 {
    (Z95 * birge(chi2, ctx.scales.effective_n(), free)).powi(2)
}

/// The factor that widens intervals where a fit of `free` parameters to `n` (weighted)
/// residuals leaves more χ² than its tolerances allow: the Birge ratio √(χ²/dof), never
/// below 1 (a fit closer than its tolerances keeps them as they say).
pub(super) fn birge(chi2: f64, n: f64, free: usize) -> f64 {
    let dof = (n - free as f64).max(1.0);
    (chi2 / dof).max(1.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parameter_no_residual_sees_leaves_the_others_their_specimen_spread() {
        // Two residuals, both moved alike by the first parameter and not at all by the
        // second (the Brazilian's KIc scale without a Brazilian test).
        let jac = vec![vec![1.0, 0.0], vec![1.0, 0.0]];
        let own = [0.0, 0.0];
        // Three specimens whose refits move the first parameter by +1, −1, +1.
        let others = vec![vec![1.0, 1.0], vec![-1.0, -1.0], vec![1.0, 1.0]];
        let spread = spread_of_refits(&jac, &own, &others);
        assert!((spread[0] - 0.5f64.sqrt()).abs() < 1e-12, "{spread:?}");
        assert_eq!(spread[1], 0.0);
    }

    #[test]
    fn a_profile_far_above_at_none_lifts_the_low_end_off_none() {
        let mut i = Interval {
            mechanism: MechanismId::CrackClosure,
            value: 6.0,
            low: 0.0,
            high: 19.8,
        };
        // χ² 256 above at none, 16 needed: a quadratic profile crosses at 6·(1 − 1/4).
        i.floor_by_profile(0.0, 256.0, 16.0);
        assert!((i.low - 4.5).abs() < 1e-12, "{}", i.low);
        assert_eq!(i.high, 19.8);
        // Within the rise, none stays inside; a low end above none is the linearisation's.
        let mut j = Interval {
            low: 0.0,
            ..i.clone()
        };
        j.floor_by_profile(0.0, 10.0, 16.0);
        assert_eq!(j.low, 0.0);
        let mut k = Interval {
            low: 5.0,
            ..i.clone()
        };
        k.floor_by_profile(0.0, 256.0, 16.0);
        assert_eq!(k.low, 5.0);
    }

    #[test]
    fn an_interval_counts_only_what_a_partner_can_take_up_within_its_bounds() {
        // Column 1 mimics column 0 at a fiftieth of its effect (the aperture's porosity against
        // matrix storage): unbounded it would make column 0 unidentifiable; within its room
        // of half its range it takes up 0.01 of column 0's unit.
        let jac: Vec<Vec<f64>> = (0..4).map(|_| vec![5.0, 0.1]).collect();
        let room = [(0.5, 0.5), (0.5, 0.5)];
        let alone = (3.84f64 / 100.0).sqrt();
        let (down, up) = reach(&jac, &room, 0, 3.84);
        for side in [down, up] {
            assert!((side - (alone + 0.01)).abs() < 1e-6, "{side}");
        }
        // Capped by its own range, and a fit's excess misfit widens it.
        assert_eq!(reach(&jac, &[(0.1, 0.5), (0.5, 0.5)], 0, 3.84).0, 0.1);
        assert!((birge(20.0, 12.0, 2) - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(birge(5.0, 12.0, 2), 1.0);
    }
}
