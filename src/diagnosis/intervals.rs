//! How closely the recordings and the specimen fix an accepted mechanism's magnitude: its
//! 95 % interval.

use super::{moved_by, three_figures, Context, FRESH_SEEDS, FRESH_SEED_OFFSET};
use crate::calibrate::evidence::{covariance, jacobian};
use crate::diagnosis::score;
use crate::model::physics::MechanismId;
use crate::targets::misfit::FAILED_Z;
use crate::targets::space::{from_unit, to_unit};
use crate::targets::Targets;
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
/// The recordings' part is then checked by simulation where the time allows: at each end
/// the model is run with the magnitude there and every other free parameter where the
/// linearisation moved it, then once more after a Gauss–Newton step of the others from the
/// simulated residuals. The better point's χ² is no lower than the true profile's there (the
/// others could only do better), so where it rises less than the linearisation said, the
/// profile is flatter than linear and the end moves out until a point rises enough (closure
/// acts less and less per unit as it grows, and shares a valley with the contacts'
/// stiffness). A rise more than expected narrows nothing: it may be the linearised moves'
/// own error. A point below the fit says the refit had not found its minimum there.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Interval {
    pub mechanism: MechanismId,
    pub value: f64,
    /// The interval's ends, within the parameter's bounds.
    pub low: f64,
    pub high: f64,
    /// The simulated profile points: each magnitude with its χ² rise above the fit.
    #[serde(default)]
    pub profile: Vec<[f64; 2]>,
    /// Every parameter at the lowest simulated profile point, where it fits better than the
    /// fit by more than a standard error's rise: the refit stopped short of its minimum.
    #[serde(skip)]
    pub better: Option<Vec<f64>>,
}

impl Interval {
    /// Lifts a low end that reaches `none` where the profile there is known exactly: χ²
    /// `rise` above the fit (the model without the mechanism, refitted). More than the
    /// interval's `needed` rise contradicts the linearisation, and a quadratic profile through
    /// the fit and that point crosses `needed` at none + (value − none)·(1 − √(needed/rise)).
    /// A low end the linearisation put above none is its own and stays, and none is lifted
    /// past a simulated profile point below the fit that rose less than `needed`.
    pub fn floor_by_profile(&mut self, none: f64, rise: f64, needed: f64) {
        if self.low <= none && rise > needed && self.value > none {
            let flat_below = self
                .profile
                .iter()
                .filter(|[v, r]| *v < self.value && *r < needed)
                .map(|[v, _]| *v)
                .fold(f64::INFINITY, f64::min);
            self.low =
                (none + (self.value - none) * (1.0 - (needed / rise).sqrt())).min(flat_below);
        }
    }

    /// "0.170, 95 % interval 0.063–0.277", and where a simulated profile point fitted better
    /// than the refit, "; at 0.210 the model fits better (χ² 6.6 lower): the refit stopped
    /// short of its minimum".
    pub fn words(&self) -> String {
        let mut w = format!(
            "{}, 95 % interval {}–{}",
            three_figures(self.value),
            three_figures(self.low),
            three_figures(self.high)
        );
        let best = self.profile.iter().min_by(|a, b| a[1].total_cmp(&b[1]));
        if let Some([v, rise]) = best.filter(|p| p[1] < 0.0) {
            w += &format!(
                "; at {} the model fits better (χ² {:.1} lower): the refit stopped short of its minimum",
                three_figures(*v),
                -rise
            );
        }
        w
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
    pace: f64,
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
            let mut profile = Vec::new();
            let mut better: Option<(f64, Vec<f64>)> = None;
            let mut walk = |sign: f64, d: f64| {
                let own = if sign < 0.0 { room[k].0 } else { room[k].1 };
                walk_out(d, own, needed, |t| {
                    ctx.in_time_at(2, pace).then(|| {
                        let (y, rise) = simulated_rise(ctx, x, free, k, &jac, chi2, sign * t);
                        profile.push([y[m], rise]);
                        if rise < -needed / (Z95 * Z95)
                            && better.as_ref().is_none_or(|b| rise < b.0)
                        {
                            better = Some((rise, y));
                        }
                        rise
                    })
                })
            };
            let (down, up) = (walk(-1.0, down), walk(1.0, up));
            let widen = |d: f64| (d * d + (T95_SPECIMENS * spread[k]).powi(2)).sqrt();
            profile.sort_by(|a, b| a[0].total_cmp(&b[0]));
            Some(Interval {
                mechanism: p.name.mechanism().expect("an interval is of a mechanism"),
                value: x[m],
                low: from_unit(p, (u - widen(down)).max(0.0)),
                high: from_unit(p, (u + widen(up)).min(1.0)),
                profile,
                better: better.map(|b| b.1),
            })
        })
        .collect()
}

/// Most simulated profile points on each side of an interval.
const PROFILE_POINTS: usize = 3;
/// Farthest one profile step reaches, as a multiple of the last end.
const PROFILE_REACH: f64 = 3.0;

/// One end of an interval's recordings' part (unit of the range, at most `own`, the room to
/// the bound) from its linearised one `d`, by the simulated χ² `rise` at a distance (None:
/// no time to simulate it). Where a point rises less than `needed`, the profile through the
/// fit is taken as quadratic and its crossing, d·√(needed/rise) (at most
/// [`PROFILE_REACH`]·d), is tried next; the end is the first point that rises enough, or the
/// last extrapolation.
fn walk_out(d: f64, own: f64, needed: f64, mut rise: impl FnMut(f64) -> Option<f64>) -> f64 {
    let mut d = d.min(own);
    for _ in 0..PROFILE_POINTS {
        if d <= 0.0 {
            break;
        }
        let Some(r) = rise(d) else { break };
        if r >= needed {
            break;
        }
        let grow = if r > 0.0 {
            (needed / r).sqrt().min(PROFILE_REACH)
        } else {
            PROFILE_REACH
        };
        let next = (d * grow).min(own);
        if next <= d {
            break;
        }
        d = next;
    }
    d
}

/// The parameters at `x` with column `k` of the free parameters moved by `t` (unit of its
/// range) and every other one where the linearisation `jac` says it takes up most of that
/// move.
fn profile_point(
    targets: &Targets,
    x: &[f64],
    free: &[usize],
    k: usize,
    jac: &[Vec<f64>],
    t: f64,
) -> Vec<f64> {
    let moved = moved_by(targets, x, &free[k..=k], &[t]);
    let change: Vec<f64> = jac.iter().map(|row| row[k] * t).collect();
    taken_up_at(targets, &moved, free, k, jac, &change)
}

/// `y` with every free parameter but column `k` moved, within its bounds, to take up what it
/// can of the residuals' `change` by the sensitivities `jac`: one Gauss–Newton step of the
/// others with the magnitude held.
fn taken_up_at(
    targets: &Targets,
    y: &[f64],
    free: &[usize],
    k: usize,
    jac: &[Vec<f64>],
    change: &[f64],
) -> Vec<f64> {
    let (others, partners) = partners_of(jac, k);
    let at: Vec<usize> = others.iter().map(|&c| free[c]).collect();
    let moves = score::taken_up(&partners, &room(targets, y, &at), change);
    moved_by(targets, y, &at, &moves)
}

/// The columns of `jac` other than `k`: their indices, and the sensitivities by row.
fn partners_of(jac: &[Vec<f64>], k: usize) -> (Vec<usize>, Vec<Vec<f64>>) {
    let n = jac.first().map_or(0, |r| r.len());
    let others: Vec<usize> = (0..n).filter(|&c| c != k).collect();
    let partners = jac
        .iter()
        .map(|row| others.iter().map(|&c| row[c]).collect())
        .collect();
    (others, partners)
}

/// One simulated profile point at a move `t` of column `k` from the fit `x` (χ² `chi2`):
/// its parameters and χ² rise. The linearised point, then one Gauss–Newton step of the
/// others from its simulated residuals: the better of the two.
fn simulated_rise(
    ctx: &Context,
    x: &[f64],
    free: &[usize],
    k: usize,
    jac: &[Vec<f64>],
    chi2: f64,
    t: f64,
) -> (Vec<f64>, f64) {
    let y = profile_point(ctx.targets, x, free, k, jac, t);
    let (first, res) = ctx.standing(&y, free.len());
    let z = taken_up_at(ctx.targets, &y, free, k, jac, &ctx.scales.e(&res));
    let stepped = ctx.standing(&z, free.len()).0.chi2;
    if stepped < first.chi2 {
        (z, stepped - chi2)
    } else {
        (y, first.chi2 - chi2)
    }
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
    let points: Vec<_> = (first..first + FRESH_SEEDS).map(|s| (x, s)).collect();
    let others: Vec<Vec<f64>> = ctx
        .residuals_of(&points)
        .iter()
        .map(|res| ctx.scales.e(res))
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
    let (others, partners) = partners_of(jac, k);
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
            profile: Vec::new(),
            better: None,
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
        // A simulated point at 3 that rose only 1 keeps the low end at or below it.
        let mut f = Interval {
            low: 0.0,
            profile: vec![[3.0, 1.0], [0.0, 20.0]],
            ..i.clone()
        };
        f.floor_by_profile(0.0, 256.0, 16.0);
        assert_eq!(f.low, 3.0);
        assert!(!f.words().contains("fits better"), "{}", f.words());
        f.profile.push([7.0, -6.6]);
        assert!(f.words().ends_with("at 7.00 the model fits better (χ² 6.6 lower): the refit stopped short of its minimum"), "{}", f.words());
    }

    #[test]
    fn a_profile_flatter_than_linear_moves_the_end_out_and_a_steeper_one_keeps_it() {
        let needed = 4.0;
        // The simulated profile crosses `needed` at 0.2, twice the linearised 0.1: a
        // quadratic through the fit and the first point finds it in one step.
        let mut points = Vec::new();
        let flat = |t: f64| {
            points.push(t);
            Some(needed * (t / 0.2).powi(2))
        };
        let end = walk_out(0.1, 1.0, needed, flat);
        assert!((end - 0.2).abs() < 1e-12, "{end}");
        assert_eq!(points.len(), 2);
        // Steeper than linear: the end stays (no narrowing on a point the linearised moves
        // may have placed badly), after one point.
        assert_eq!(walk_out(0.1, 1.0, needed, |t| Some(90.0 * needed * t)), 0.1);
        // No time to simulate: the linearised end.
        assert_eq!(walk_out(0.1, 1.0, needed, |_| None), 0.1);
        // A point below the fit (the refit short of its minimum) reaches out the most a
        // step may, and no further than the bound.
        assert!(
            (walk_out(0.1, 1.0, needed, |t| Some(if t < 0.5 { -1.0 } else { 9.0 })) - 0.9).abs()
                < 1e-12
        );
        assert_eq!(walk_out(0.1, 0.25, needed, |_| Some(0.0)), 0.25);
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
