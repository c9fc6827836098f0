//! Can a target that the search never brought inside its tolerance be reached at all?
//!
//! `attained` reads the run's record; a target that was never within at any of its points may
//! simply lie where the search did not go. So each such target is searched for alone:
//! Levenberg–Marquardt on its residual by itself, over every free parameter within the file's
//! bounds, from the best fit. Its first Jacobian is the evidence's (the same steps, so
//! cached), and the search costs a few simulations of the target's own tests. Where it comes
//! inside, every test is simulated there too, so the record shows what that costs the rest.
//! A target still outside is beyond the base model's reach as far as a directed search can
//! tell.

use super::conflict::at_bounds;
use super::evaluator::Evaluator;
use super::levenberg::minimise;
use super::{Stage, StageProblem};
use crate::targets::misfit::Residual;
use crate::targets::space::to_unit;
use crate::targets::ParamName;
use crate::targets::{tests_of, Target};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// Damped steps the search on one target may take after its (cached) Jacobian, each two
/// trials side by side.
pub const STEPS: usize = 3;

/// What the search on one target alone found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Alone {
    pub name: String,
    /// Its residual where the search on it alone ended.
    pub residual: Residual,
    /// Every parameter's value there.
    pub params: Vec<(ParamName, f64)>,
    /// Free parameters on a bound of the targets file there.
    pub at_bounds: Vec<(ParamName, f64)>,
}

/// Searches for each of `targets` alone from `best` (every parameter's value), in order; with
/// `until` (a deadline, and what one search takes) a search is started only where it would
/// end by the deadline, and the targets after the first that would not are left unsought.
pub fn alone(
    eval: &Evaluator,
    best: &[f64],
    targets: &[&Target],
    until: Option<(Instant, Duration)>,
) -> Result<Vec<Alone>, argmin::core::Error> {
    let file = eval.targets;
    let free: Vec<usize> = file.free();
    // The start, the Jacobian's columns, then the steps' trials.
    let budget = 1 + free.len() + 2 * STEPS;
    let in_time =
        |_: &&&Target| until.is_none_or(|(deadline, one)| Instant::now() + one <= deadline);
    let found: Vec<Alone> = targets
        .iter()
        .take_while(in_time)
        .map(|&t| {
            let stage = Stage {
                name: "alone",
                params: free.clone(),
                targets: vec![t],
                budget,
            };
            let problem = StageProblem {
                eval,
                stage: &stage,
                base: best.to_vec(),
            };
            let x0 = free
                .iter()
                .map(|&i| to_unit(&file.parameters[i], best[i]))
                .collect();
            let (x, _) = minimise(&problem, x0, budget)?;
            let end = problem.full(&x);
            Ok(Alone {
                name: t.name.clone(),
                residual: eval.residuals(&end, &[t]).remove(0),
                at_bounds: at_bounds(file, &end),
                params: file.named(&end),
            })
        })
        .collect::<Result<_, argmin::core::Error>>()?;
    // Every test where a target came inside, those points side by side and served: the
    // fit is chosen from the points served.
    let all = tests_of(&file.targets);
    let points: Vec<Vec<f64>> = found
        .iter()
        .filter(|a| a.residual.within)
        .map(|a| a.params.iter().map(|(_, v)| *v).collect())
        .collect();
    let seed = file.seed;
    let requests: Vec<_> = points.iter().map(|p| (&p[..], &all[..], seed)).collect();
    eval.properties_of(&requests);
    Ok(found)
}
