//! The score (Lagrange-multiplier) test of one mechanism at its null value: how much of the
//! remaining residual its parameter can explain beyond what the fitted parameters already
//! can. With e the noise-scaled residuals at the fit, J their sensitivities to the fitted
//! parameters and g to the mechanism's parameter, g⊥ = (I − J(JᵀJ)⁻¹Jᵀ)g is the part of the
//! mechanism's signature no refit of the base model can produce; to first order switching the
//! mechanism on (and refitting) lowers χ² = e·e by LM = (g⊥·e)²/(g⊥·g⊥), a χ²(1) statistic
//! under the null. The parameter is one-sided (≥ 0): a signature pointing the wrong way
//! scores zero.

use crate::calibrate::evidence::invert;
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
    /// Share of the evidence (g⊥·e, signed towards the fall) from each residual.
    pub shares: Vec<f64>,
}

/// Complementary error function (Numerical Recipes' Chebyshev fit, relative error < 1.2e-7).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// `g` with its projection on the columns of `jac` (rows: residuals) removed.
pub fn project_off(jac: &[Vec<f64>], g: &[f64]) -> Vec<f64> {
    let k = jac.first().map_or(0, |r| r.len());
    if k == 0 {
        return g.to_vec();
    }
    let mut jtj = vec![vec![0.0; k]; k];
    let mut jtg = vec![0.0; k];
    for (row, gi) in jac.iter().zip(g) {
        for a in 0..k {
            jtg[a] += row[a] * gi;
            for b in 0..k {
                jtj[a][b] += row[a] * row[b];
            }
        }
    }
    // A whisker of ridge: parameters the residuals cannot see must not blow up the solve.
    let ridge = 1e-9 * (0..k).map(|a| jtj[a][a]).sum::<f64>().max(1e-300);
    for (a, row) in jtj.iter_mut().enumerate() {
        row[a] += ridge;
    }
    let Some(inv) = invert(&jtj) else {
        return g.to_vec();
    };
    let beta: Vec<f64> = inv
        .iter()
        .map(|r| r.iter().zip(&jtg).map(|(x, y)| x * y).sum())
        .collect();
    jac.iter()
        .zip(g)
        .map(|(row, gi)| gi - row.iter().zip(&beta).map(|(x, b)| x * b).sum::<f64>())
        .collect()
}

/// The score of a mechanism whose residual sensitivity is `g`, given residuals `e` and the
/// fitted parameters' sensitivities `jac`.
pub fn score(e: &[f64], jac: &[Vec<f64>], g: &[f64]) -> Score {
    let gp = project_off(jac, g);
    let gg: f64 = gp.iter().map(|x| x * x).sum();
    let ge: f64 = gp.iter().zip(e).map(|(a, b)| a * b).sum();
    let chi2: f64 = e.iter().map(|x| x * x).sum();
    // χ² falls when the parameter grows only if g⊥ points against e.
    let (lm, step) = if gg > 0.0 && ge < 0.0 {
        (ge * ge / gg, -ge / gg)
    } else {
        (0.0, 0.0)
    };
    let shares = gp
        .iter()
        .zip(e)
        .map(|(a, b)| if ge < 0.0 { -a * b / -ge } else { 0.0 })
        .collect();
    Score {
        lm,
        p_value: if lm > 0.0 {
            0.5 * erfc((lm / 2.0).sqrt())
        } else {
            1.0
        },
        explained: if chi2 > 0.0 { lm / chi2 } else { 0.0 },
        step,
        shares,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erfc_matches_known_values() {
        assert!((erfc(0.0) - 1.0).abs() < 1e-7);
        assert!((erfc(1.0) - 0.157_299_207).abs() < 1e-7);
        assert!((erfc(2.0) - 0.004_677_735).abs() < 1e-8);
        assert!((erfc(-1.0) - 1.842_700_793).abs() < 1e-7);
    }

    #[test]
    fn what_the_fitted_parameters_explain_earns_no_credit() {
        // Residuals along the first fitted parameter's signature: a mechanism with the same
        // signature explains nothing new.
        let jac = vec![vec![1.0], vec![2.0], vec![0.0]];
        let e = vec![-1.0, -2.0, 0.0];
        let same = score(&e, &jac, &[1.0, 2.0, 0.0]);
        assert!(same.lm < 1e-9, "{}", same.lm);
        // A mechanism that moves the third residual, where the fit leaves 3 standard errors,
        // explains all of it, and its first-order step takes it out.
        let e = vec![0.0, 0.0, -3.0];
        let new = score(&e, &jac, &[0.0, 0.0, 1.5]);
        assert!((new.lm - 9.0).abs() < 1e-9 && (new.step - 2.0).abs() < 1e-9);
        assert!((new.explained - 1.0).abs() < 1e-9 && new.p_value < 0.01);
        // The same signature pointing the wrong way (the parameter cannot go negative).
        assert_eq!(score(&e, &jac, &[0.0, 0.0, -1.5]).lm, 0.0);
    }
}
