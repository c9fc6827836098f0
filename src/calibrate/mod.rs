//! The calibrator: staged Nelder–Mead (argmin) over the free micro-parameters against the
//! targets, following the paper's Fig. 9 — elastic parameters against E and ν, strengths
//! against the strength targets, apertures against the hydraulic ones, then all together —
//! each stage warm-started from the last.
//!
//! Resume without optimiser state: the optimisation is deterministic and every simulation is
//! cached in the run's evaluation log, so a resumed run replays the same path from its log
//! (instantly) and carries on from where the log ends; it finishes exactly as an uninterrupted
//! run would.

pub mod evaluator;
pub mod run;

use crate::targets::misfit::{from_unit, to_unit};
use crate::targets::{Target, Targets};
use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::neldermead::NelderMead;
use evaluator::Evaluator;
use serde::{Deserialize, Serialize};

/// How to search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Elastic, strength, hydraulic stages, then all together.
    Staged,
    /// One Nelder–Mead over everything.
    Nm,
}

/// One stage: which free parameters move against which targets, with an evaluation budget.
pub struct Stage<'a> {
    pub name: &'static str,
    pub params: Vec<usize>,
    pub targets: Vec<&'a Target>,
    pub budget: usize,
}

/// The stage a target belongs to (by what it measures).
fn target_stage(t: &Target) -> &'static str {
    match t.test.as_str() {
        "ucs" if t.over.is_none() && (t.property == "E_GPa" || t.property == "nu") => "elastic",
        "permeability" | "undrained" | "drained" | "unjacketed" | "poroelastic" => "hydraulic",
        _ => "strength",
    }
}

/// The stage a parameter belongs to.
fn param_stage(name: &str) -> &'static str {
    match name {
        "contact.stiffness_n" | "contact.ks_kn" => "elastic",
        n if n.starts_with("hydraulics.") => "hydraulic",
        _ => "strength",
    }
}

/// The stages of `method` for `targets` with `max_evals` evaluations in all.
pub fn stages<'a>(targets: &'a Targets, method: Method, max_evals: usize) -> Vec<Stage<'a>> {
    let free: Vec<usize> = (0..targets.parameters.len())
        .filter(|&i| targets.parameters[i].free)
        .collect();
    let all: Vec<&Target> = targets.targets.iter().collect();
    if method == Method::Nm {
        return vec![Stage {
            name: "all",
            params: free,
            targets: all,
            budget: max_evals,
        }];
    }
    let mut out = Vec::new();
    for (name, share) in [("elastic", 0.2), ("strength", 0.35), ("hydraulic", 0.15)] {
        let params: Vec<usize> = free
            .iter()
            .copied()
            .filter(|&i| param_stage(&targets.parameters[i].name) == name)
            .collect();
        let ts: Vec<&Target> = all
            .iter()
            .copied()
            .filter(|t| target_stage(t) == name)
            .collect();
        if !params.is_empty() && !ts.is_empty() {
            out.push(Stage {
                name,
                params,
                targets: ts,
                budget: ((max_evals as f64 * share) as usize).max(2),
            });
        }
    }
    let used: usize = out.iter().map(|s| s.budget).sum();
    out.push(Stage {
        name: "polish",
        params: free,
        targets: all,
        budget: max_evals.saturating_sub(used).max(2),
    });
    out
}

/// A stage as argmin sees it: a cost over the unit cube of the stage's parameters.
struct StageProblem<'a, 'b> {
    eval: &'b Evaluator<'a>,
    stage: &'b Stage<'a>,
    base: Vec<f64>,
}

impl StageProblem<'_, '_> {
    fn full(&self, x: &[f64]) -> Vec<f64> {
        let mut v = self.base.clone();
        for (k, &i) in self.stage.params.iter().enumerate() {
            v[i] = from_unit(&self.eval.targets.parameters[i], x[k]);
        }
        v
    }
}

impl CostFunction for StageProblem<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, ArgminError> {
        // Leaving the unit cube costs its distance on top: clamping alone would make the
        // simplex collapse onto a face.
        let outside: f64 = x.iter().map(|&xi| (xi.clamp(0.0, 1.0) - xi).powi(2)).sum();
        Ok(self
            .eval
            .misfit(&self.full(x), &self.stage.targets, self.stage.name)
            + 1e3 * outside)
    }
}

/// The result of a calibration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Fit {
    pub params: Vec<f64>,
    pub misfit: f64,
    /// Best misfit after each stage.
    pub stages: Vec<(String, f64)>,
}

/// Runs the stages in order, each starting at the previous one's best.
pub fn calibrate(
    eval: &Evaluator,
    stages: &[Stage],
    mut progress: impl FnMut(&str),
) -> Result<Fit, ArgminError> {
    let targets = eval.targets;
    let mut best: Vec<f64> = targets.parameters.iter().map(|p| p.initial).collect();
    let mut summary = Vec::new();
    for stage in stages {
        let x0: Vec<f64> = stage
            .params
            .iter()
            .map(|&i| to_unit(&targets.parameters[i], best[i]))
            .collect();
        // Initial simplex: the start and a step of 0.15 of the range along each parameter.
        let mut simplex = vec![x0.clone()];
        for k in 0..x0.len() {
            let mut v = x0.clone();
            v[k] += if v[k] > 0.8 { -0.15 } else { 0.15 };
            simplex.push(v);
        }
        let problem = StageProblem {
            eval,
            stage,
            base: best.clone(),
        };
        // The simplex costs n + 1 evaluations; each iteration about 1.5 more.
        let iters = ((stage.budget.saturating_sub(simplex.len()) as f64 / 1.5) as u64).max(1);
        let solver = NelderMead::new(simplex).with_sd_tolerance(1e-4)?;
        let res = Executor::new(problem, solver)
            .configure(|s| s.max_iters(iters))
            .run()?;
        let state = res.state();
        let x = state.get_best_param().cloned().unwrap_or(x0);
        let problem = res
            .problem
            .problem
            .as_ref()
            .expect("the problem comes back");
        best = problem.full(&x);
        let cost = state.get_best_cost();
        summary.push((stage.name.to_string(), cost));
        progress(&format!("stage {}: best misfit {cost:.4}", stage.name));
    }
    let all: Vec<&Target> = targets.targets.iter().collect();
    let misfit = eval.misfit(&best, &all, "final");
    Ok(Fit {
        params: best,
        misfit,
        stages: summary,
    })
}
