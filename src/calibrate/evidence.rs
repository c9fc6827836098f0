//! The evidence behind a fit: how much each achieved property moves from one specimen seed
//! to the next (what is noise, what is misfit), and the local sensitivity of every target to
//! every free parameter (which parameters the data pin down, which trade off).

use super::evaluator::Evaluator;
use crate::lab::TestKind;
use crate::output::json::non_finite;
use crate::targets::misfit::{residual, Residual, TestProperties};
use crate::targets::space::{from_unit, to_unit};
use crate::targets::{tests_of, ParamName, Target};
use serde::{Deserialize, Serialize};

/// Extra specimen seeds the best parameters are re-run on. Six specimens give each spread
/// five degrees of freedom: with three, one spread in five comes out at less than half its
/// true value (with six, one in seventeen), and the diagnosis takes that target's packing
/// scatter for misfit.
pub const SPREAD_SEEDS: u64 = 5;
/// Finite-difference step in the unit cube of a parameter's range.
pub const STEP: f64 = 0.05;

/// One target's achieved value over specimen seeds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Spread {
    pub name: String,
    /// Achieved on the run's seed, then on each extra seed (NaN where a simulation failed).
    #[serde(deserialize_with = "non_finite::nans")]
    pub values: Vec<f64>,
    #[serde(deserialize_with = "non_finite::nan")]
    pub mean: f64,
    /// Sample standard deviation over the seeds.
    #[serde(deserialize_with = "non_finite::nan")]
    pub std: f64,
    /// The standard deviation in units of the target's tolerance.
    #[serde(deserialize_with = "non_finite::nan")]
    pub std_over_tol: f64,
}

/// Local sensitivity of the standardised residuals at the best parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sensitivity {
    /// The free parameters (columns).
    pub params: Vec<ParamName>,
    /// The targets (rows).
    pub targets: Vec<String>,
    /// dz / dx: change of each standardised residual per unit of each parameter's range
    /// (log range for log-scaled parameters).
    #[serde(deserialize_with = "non_finite::nan_rows")]
    pub jacobian: Vec<Vec<f64>>,
    /// Standard error of each parameter, as a fraction of its range, from the weighted
    /// Gauss–Newton information (JᵀWJ)⁻¹; infinite where the data do not constrain it.
    #[serde(deserialize_with = "non_finite::infinities")]
    pub std_unit: Vec<f64>,
    /// Correlation of the parameters' estimates.
    #[serde(deserialize_with = "non_finite::nan_rows")]
    pub correlation: Vec<Vec<f64>>,
}

/// Is `test` one that parameter `name` can change? Apertures only matter where fluid is;
/// each mechanism says where it acts.
pub fn affects(name: ParamName, test: TestKind) -> bool {
    if name.is_hydraulic() {
        return test.is_hydraulic();
    }
    match name.mechanism() {
        Some(m) => test.feels(m),
        None => true,
    }
}

/// The sample variance of `values` (n − 1 in the denominator; zero for fewer than two).
pub fn sample_variance(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    if values.len() < 2 {
        return 0.0;
    }
    let mean = values.iter().sum::<f64>() / n;
    values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
}

/// Every target's achieved value at `params` on the run's seed and [`SPREAD_SEEDS`] more.
pub fn spread(eval: &Evaluator, params: &[f64]) -> Vec<Spread> {
    let targets = &eval.targets.targets;
    let tests = tests_of(targets);
    let base = eval.targets.seed;
    let seeds: Vec<u64> = (0..=SPREAD_SEEDS).map(|k| base + k).collect();
    let requests: Vec<_> = seeds.iter().map(|&s| (params, &tests[..], s)).collect();
    let props = eval.properties_of(&requests);
    targets
        .iter()
        .map(|t| {
            let values: Vec<f64> = props.iter().map(|p| residual(t, p).achieved).collect();
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            let std = sample_variance(&values).sqrt();
            let tol = residual(t, &props[0]).tol;
            Spread {
                name: t.name.clone(),
                values,
                mean,
                std,
                std_over_tol: std / tol,
            }
        })
        .collect()
}

/// The residual Jacobian over `columns` (indices into the targets file's parameters) at
/// `params`, by forward differences of [`STEP`] (backward at the top of a range); each column
/// simulates only the tests its parameter can change.
pub fn jacobian(eval: &Evaluator, params: &[f64], columns: &[usize]) -> Vec<Vec<f64>> {
    jacobian_with_steps(eval, params, columns, &vec![STEP; columns.len()])
}

/// [`jacobian`] with a step (unit of range) per column: secants, for parameters whose
/// effect starts with a threshold.
pub fn jacobian_with_steps(
    eval: &Evaluator,
    params: &[f64],
    columns: &[usize],
    steps: &[f64],
) -> Vec<Vec<f64>> {
    let all: Vec<&Target> = eval.targets.targets.iter().collect();
    jacobian_of(eval, &all, params, columns, steps).0
}

/// A column's moved point: its parameters and every target's residual there.
pub type Moved = (Vec<f64>, Vec<Residual>);

/// The Jacobian of the residuals of `targets` (rows) over `columns`, and the moved points it
/// simulated, one per column.
pub fn jacobian_of(
    eval: &Evaluator,
    targets: &[&Target],
    params: &[f64],
    columns: &[usize],
    steps: &[f64],
) -> (Vec<Vec<f64>>, Vec<Moved>) {
    let file = eval.targets;
    let tests = tests_of(targets.iter().copied());
    // Each column's moved point and the tests its parameter can change.
    let columns: Vec<(Vec<f64>, f64, Vec<TestKind>)> = columns
        .iter()
        .zip(steps)
        .map(|(&i, &step)| {
            let p = &file.parameters[i];
            let u = to_unit(p, params[i]);
            let h = if u + step > 1.0 { -step } else { step };
            let mut moved = params.to_vec();
            moved[i] = from_unit(p, u + h);
            let touched = tests
                .iter()
                .copied()
                .filter(|t| affects(p.name, *t))
                .collect();
            (moved, h, touched)
        })
        .collect();
    // The base point and every column in one batch.
    let seed = file.seed;
    let requests: Vec<(&[f64], &[TestKind], u64)> = std::iter::once((params, &tests[..], seed))
        .chain(columns.iter().map(|(m, _, t)| (&m[..], &t[..], seed)))
        .collect();
    let mut served = eval.properties_of(&requests).into_iter();
    let base_props = served.next().expect("the base point is served");
    let res = |props: &TestProperties| -> Vec<Residual> {
        targets.iter().map(|t| residual(t, props)).collect()
    };
    let z0: Vec<f64> = res(&base_props).iter().map(|r| r.z).collect();
    let (cols, moved): (Vec<Vec<f64>>, Vec<Moved>) = columns
        .into_iter()
        .zip(served)
        .map(|((moved, h, _), touched)| {
            let mut props = base_props.clone();
            props.extend(touched);
            let at = res(&props);
            let col = at.iter().zip(&z0).map(|(r, z0)| (r.z - z0) / h).collect();
            (col, (moved, at))
        })
        .unzip();
    let jac = (0..z0.len())
        .map(|j| cols.iter().map(|c| c[j]).collect())
        .collect();
    (jac, moved)
}

/// Sensitivity and identifiability of the free parameters at `params`.
pub fn sensitivity(eval: &Evaluator, params: &[f64]) -> Sensitivity {
    let file = eval.targets;
    let free: Vec<usize> = file.free();
    let jacobian = jacobian(eval, params, &free);
    let n = free.len();
    let weighted: Vec<Vec<f64>> = jacobian
        .iter()
        .zip(&file.targets)
        .map(|(row, t)| row.iter().map(|v| v * t.weight.sqrt()).collect())
        .collect();
    let cov = covariance(&weighted, n);
    let std_unit = std_errors(cov.as_deref(), n);
    let correlation = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| match &cov {
                    Some(c) if std_unit[a] > 0.0 && std_unit[b] > 0.0 => {
                        c[a][b] / (std_unit[a] * std_unit[b])
                    }
                    _ => f64::NAN,
                })
                .collect()
        })
        .collect();
    Sensitivity {
        params: free.iter().map(|&i| file.parameters[i].name).collect(),
        targets: file.targets.iter().map(|t| t.name.clone()).collect(),
        jacobian,
        std_unit,
        correlation,
    }
}

/// Covariance of `n` parameters' estimates, the inverse of the Gauss–Newton information
/// JᵀJ, from sensitivity rows already scaled by √weight over each residual's noise; `None`
/// when some parameter is invisible to the data.
pub fn covariance(rows: &[Vec<f64>], n: usize) -> Option<Vec<Vec<f64>>> {
    let mut info = vec![vec![0.0; n]; n];
    for row in rows {
        for a in 0..n {
            for b in 0..n {
                info[a][b] += row[a] * row[b];
            }
        }
    }
    super::dense::inverse(&info)
}

/// Each parameter's standard error from [`covariance`]; infinite where it has none.
pub fn std_errors(cov: Option<&[Vec<f64>]>, n: usize) -> Vec<f64> {
    (0..n)
        .map(|a| cov.map_or(f64::INFINITY, |c| c[a][a].max(0.0).sqrt()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{covariance, std_errors};

    #[test]
    fn standard_errors_of_a_straight_line_fit() {
        // y = a + b·x at x = −1, 0, 1 with unit noise: var(a) = 1/3, var(b) = 1/2, and a
        // parameter no residual sees has no finite error.
        let rows = vec![vec![1.0, -1.0], vec![1.0, 0.0], vec![1.0, 1.0]];
        let se = std_errors(covariance(&rows, 2).as_deref(), 2);
        assert!((se[0] - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((se[1] - 0.5f64.sqrt()).abs() < 1e-12);
        let blind = vec![vec![1.0, 0.0], vec![2.0, 0.0]];
        assert!(std_errors(covariance(&blind, 2).as_deref(), 2)
            .iter()
            .all(|e| e.is_infinite()));
    }
}

/// What one batch cost: the Jacobian of a targets file over every free parameter at its
/// initial values (a calibration's typical batch).
#[derive(Clone, Debug, Serialize)]
pub struct BatchCost {
    pub ranks: usize,
    /// Threads of rank 0 (each rank has its own).
    pub threads: usize,
    pub columns: usize,
    pub simulations: usize,
    pub wall_s: f64,
    /// The simulations' own wall times added up: the batch's work.
    pub simulation_s: f64,
}

pub fn jacobian_cost(targets: &crate::targets::Targets) -> crate::error::Result<BatchCost> {
    let eval = Evaluator::new(targets, None, Vec::new())?;
    let initial: Vec<f64> = targets.parameters.iter().map(|p| p.initial).collect();
    let columns: Vec<usize> = targets.free();
    let start = std::time::Instant::now();
    jacobian(&eval, &initial, &columns);
    let simulations = eval.simulations_run();
    Ok(BatchCost {
        ranks: crate::farm::ranks(),
        threads: rayon::current_num_threads(),
        columns: columns.len(),
        simulations,
        wall_s: start.elapsed().as_secs_f64(),
        simulation_s: eval.simulation_walls(),
    })
}
