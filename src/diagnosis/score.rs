//! The score (Lagrange-multiplier) test of one mechanism at its null value: how much of the
//! remaining residual its parameter can explain beyond what the fitted parameters already
//! can. With e the noise-scaled residuals at the fit, J their sensitivities to the fitted
//! parameters and g to the mechanism's parameter, the linearised refit of the base model
//! leaves χ²₀ = min |e + Jδ|², the extended one χ²₁ = min |e + Jδ + gθ|² (θ ≥ 0); the score
//! is LM = χ²₀ − χ²₁, a χ²(1) statistic under the null. Without bounds this is the classical
//! (g⊥·e)²/(g⊥·g⊥) with g⊥ = (I − J(JᵀJ)⁻¹Jᵀ)g — the signature projected off what the fitted
//! parameters can produce. Both minimisations keep every parameter inside its bounds: a
//! fitted parameter that would have to leave its range to mimic the mechanism cannot take
//! the credit, and a signature pointing the wrong way (θ < 0) scores zero.
use serde::{Deserialize, Serialize};

/// A mechanism's score.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Score {
    /// LM statistic: the first-order fall of χ².
    pub lm: f64,
    /// One-sided p-value of LM under the null (χ²(1), half the two-sided tail).
    pub p_value: f64,
    /// LM over the χ² left by the fit.
    pub explained: f64,
    /// First-order estimate of the parameter (unit of its range) that takes the fall.
    pub step: f64,
    /// The fitted parameters' first-order moves (units of their ranges) that go with it.
    pub shift: Vec<f64>,
    /// Share of the evidence (g⊥·e, signed towards the fall) from each residual.
    pub shares: Vec<f64>,
}

/// Least squares of `e + J·δ` over the box `lo ≤ δ ≤ hi` by cyclic coordinate descent (exact
/// on each coordinate, then clamped; converges for this convex quadratic): the residual
/// vector at the minimum and δ.
fn box_least_squares(e: &[f64], cols: &[Vec<f64>], lo: &[f64], hi: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut r = e.to_vec();
    let mut d = vec![0.0; cols.len()];
    let norms: Vec<f64> = cols.iter().map(|c| c.iter().map(|v| v * v).sum()).collect();
    for _ in 0..500 {
        let mut moved = 0.0f64;
        for k in 0..cols.len() {
            if norms[k] <= 0.0 {
                continue;
            }
            let g: f64 = cols[k].iter().zip(&r).map(|(c, ri)| c * ri).sum();
            let next = (d[k] - g / norms[k]).clamp(lo[k], hi[k]);
            let step = next - d[k];
            if step != 0.0 {
                r.iter_mut()
                    .zip(&cols[k])
                    .for_each(|(ri, c)| *ri += step * c);
                d[k] = next;
                moved = moved.max(step.abs());
            }
        }
        if moved < 1e-10 {
            break;
        }
    }
    (r, d)
}

/// χ² of standardised residuals: their sum of squares.
pub fn sq(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

/// The fitted parameters' sensitivity columns and the box (in units of their ranges) they
/// may still move in.
type FittedBox = (Vec<Vec<f64>>, Vec<f64>, Vec<f64>);

fn fitted_box(jac: &[Vec<f64>], room: &[(f64, f64)]) -> FittedBox {
    let cols = (0..room.len())
        .map(|c| jac.iter().map(|r| r[c]).collect())
        .collect();
    let lo = room.iter().map(|r| -r.0).collect();
    let hi = room.iter().map(|r| r.1).collect();
    (cols, lo, hi)
}

/// The moves of the fitted parameters (unit of their ranges, each within its `room`) that
/// take up most of a change `d` of the residuals: the score's box-constrained least squares.
pub fn taken_up(jac: &[Vec<f64>], room: &[(f64, f64)], d: &[f64]) -> Vec<f64> {
    let (cols, lo, hi) = fitted_box(jac, room);
    box_least_squares(d, &cols, &lo, &hi).1
}

/// The LM statistic a score must reach for a one-sided p-value below `alpha`.
pub fn lm_for_p(alpha: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 100.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if 0.5 * libm::erfc((mid / 2.0).sqrt()) < alpha {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// χ² of the residual `d` left once the fitted parameters (sensitivities `jac`, `room` to
/// move) have absorbed what they can of it, to first order within their bounds, and the
/// moves (unit of each range) that absorb it: the score of a mechanism whose absence alone
/// left `d` on a perfect fit.
pub fn absorbed(jac: &[Vec<f64>], room: &[(f64, f64)], d: &[f64]) -> (f64, Vec<f64>) {
    let (cols, lo, hi) = fitted_box(jac, room);
    let (left, moves) = box_least_squares(d, &cols, &lo, &hi);
    (sq(&left), moves)
}

/// [`absorbed`]'s χ² with the fitted box already built.
fn left_over((cols, lo, hi): &FittedBox, d: &[f64]) -> f64 {
    sq(&box_least_squares(d, cols, lo, hi).0)
}

/// The smallest magnitude (unit of its range) at which a mechanism of signature `g` (the
/// residuals' sensitivity to it) would score `lm_needed` on recordings it alone made: the
/// model without it then misses them by −gθ, of which the fitted parameters absorb what
/// they can within their bounds, so LM(θ) = min |−gθ + Jδ|², which never falls as θ grows
/// (B convex and holding 0: LM(tθ) ≤ t²·LM(θ)). None when even its whole range falls
/// short. First order: for a mechanism that acts only past a threshold, a secant measured
/// at its probe promises detection below the threshold.
pub fn detectable(jac: &[Vec<f64>], room: &[(f64, f64)], g: &[f64], lm_needed: f64) -> Option<f64> {
    let fitted = fitted_box(jac, room);
    let lm = |theta: f64| {
        let e: Vec<f64> = g.iter().map(|v| -v * theta).collect();
        left_over(&fitted, &e)
    };
    if lm(1.0) < lm_needed {
        return None;
    }
    let (mut a, mut b) = (0.0, 1.0);
    for _ in 0..40 {
        let mid = 0.5 * (a + b);
        if lm(mid) >= lm_needed {
            b = mid;
        } else {
            a = mid;
        }
    }
    Some(b)
}

/// The score of a mechanism whose residual sensitivity (per unit of its range) is `g`,
/// given residuals `e` and the fitted parameters' sensitivities `jac` (rows: residuals;
/// columns: parameters, each of which may still move by `room[k] = (down, up)` in its unit
/// range). The first-order fall of χ² the mechanism adds to what the fitted parameters can
/// do within their bounds: a parameter held at a bound absorbs nothing beyond it.
pub fn score(e: &[f64], jac: &[Vec<f64>], room: &[(f64, f64)], g: &[f64]) -> Score {
    let k = room.len();
    let (cols, lo, hi) = fitted_box(jac, room);
    let (r0, _) = box_least_squares(e, &cols, &lo, &hi);
    let mut with = cols.clone();
    with.push(g.to_vec());
    let (lo1, hi1) = ([lo, vec![0.0]].concat(), [hi, vec![1.0]].concat());
    let (r1, d1) = box_least_squares(e, &with, &lo1, &hi1);
    let (chi0, chi1, chi2) = (sq(&r0), sq(&r1), sq(e));
    let lm = (chi0 - chi1).max(0.0);
    let shares = r0
        .iter()
        .zip(&r1)
        .map(|(a, b)| if lm > 0.0 { (a * a - b * b) / lm } else { 0.0 })
        .collect();
    Score {
        lm,
        p_value: if lm > 0.0 {
            0.5 * libm::erfc((lm / 2.0).sqrt())
        } else {
            1.0
        },
        explained: if chi2 > 0.0 { lm / chi2 } else { 0.0 },
        step: d1[k],
        shift: d1[..k].to_vec(),
        shares,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lm_threshold_is_the_squared_one_sided_normal_quantile() {
        // z(0.95) = 1.644854, z(0.99) = 2.326348.
        assert!((lm_for_p(0.05) - 1.644_854f64.powi(2)).abs() < 1e-5);
        assert!((lm_for_p(0.01) - 2.326_348f64.powi(2)).abs() < 1e-5);
    }

    #[test]
    fn what_the_fitted_parameters_explain_earns_no_credit() {
        // Residuals along the first fitted parameter's signature: a mechanism with the same
        // signature explains nothing new.
        let jac = vec![vec![1.0], vec![2.0], vec![0.0]];
        let room = [(1.0, 1.0)];
        let e = vec![-0.5, -1.0, 0.0];
        let same = score(&e, &jac, &room, &[1.0, 2.0, 0.0]);
        assert!(same.lm < 1e-9, "{}", same.lm);
        // Unless the fitted parameter has no room left in that direction.
        let held = score(&e, &jac, &[(1.0, 0.0)], &[1.0, 2.0, 0.0]);
        assert!((held.lm - 1.25).abs() < 1e-9, "{}", held.lm);
        // A mechanism that moves the third residual, where the fit leaves 3 standard errors,
        // explains all of it, and its first-order step takes it out.
        let e = vec![0.0, 0.0, -3.0];
        let new = score(&e, &jac, &room, &[0.0, 0.0, 4.0]);
        assert!((new.lm - 9.0).abs() < 1e-9 && (new.step - 0.75).abs() < 1e-9);
        assert!(
            new.shift[0].abs() < 1e-9,
            "nothing for the fitted parameter to do"
        );
        assert!((new.explained - 1.0).abs() < 1e-9 && new.p_value < 0.01);
        // The same signature pointing the wrong way (the parameter cannot go negative).
        assert_eq!(score(&e, &jac, &room, &[0.0, 0.0, -4.0]).lm, 0.0);
    }

    #[test]
    fn the_smallest_detectable_magnitude_is_where_its_own_signature_scores_enough() {
        // χ²(1) one-sided at p = 0.01: z = 2.326, LM = z².
        assert!((lm_for_p(0.01) - 2.326_348_f64.powi(2)).abs() < 1e-3);
        let jac = vec![vec![1.0], vec![2.0], vec![0.0]];
        let room = [(1.0, 1.0)];
        // A new signature of length 4: LM(θ) = 16 θ², so LM 9 at θ = 0.75.
        let theta = detectable(&jac, &room, &[0.0, 0.0, 4.0], 9.0).unwrap();
        assert!((theta - 0.75).abs() < 1e-9, "{theta}");
        // The fitted parameter's own signature is absorbed at any magnitude...
        assert_eq!(detectable(&jac, &room, &[1.0, 2.0, 0.0], 9.0), None);
        // ...unless its bound stops it: the model without the mechanism misses by −gθ,
        // which the parameter absorbs by moving up; with 0.25 of its range left above,
        // what it cannot absorb is 5(θ − 0.25)² (|g|² = 5): 0.3125 at θ = 0.5, at most
        // 2.8125 (θ = 1).
        let held = [(1.0, 0.25)];
        let theta = detectable(&jac, &held, &[1.0, 2.0, 0.0], 0.3125).unwrap();
        assert!((theta - 0.5).abs() < 1e-9, "{theta}");
        assert_eq!(detectable(&jac, &held, &[1.0, 2.0, 0.0], 3.0), None);
    }
}
