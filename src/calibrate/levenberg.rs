//! Levenberg–Marquardt on a stage's standardised residuals, the staged strategy's search: an
//! argmin `Solver`, run by argmin's `Executor` like the Nelder–Mead and the swarm.
//!
//! The misfit is a weighted sum of squares, and the residuals of the strength and stiffness
//! targets move smoothly and nearly linearly with the (log-)parameters: one Jacobian of n
//! side-by-side simulations buys a Gauss–Newton step that a simplex needs dozens of
//! evaluations to match (a simplex of n + 1 vertices has barely moved within the 10–15
//! evaluations a stage gets). The damping keeps each step inside the region where the
//! linearisation holds on the rough surface a finite specimen gives.

use super::evidence::{jacobian_of, Moved};
use super::{Stage, StageProblem};
use crate::targets::misfit::{misfit, Residual};
use argmin::core::{
    Error, Executor, IterState, Problem, Solver, State, TerminationReason, TerminationStatus, KV,
};

/// Finite-difference step (unit of range): wide enough to average over the specimen's
/// grain-scale roughness.
const STEP: f64 = 0.05;
/// Largest move per parameter in one step (unit of range).
const MAX_MOVE: f64 = 0.3;
/// Damping tried first, relative to the Gauss–Newton diagonal.
const DAMPING: f64 = 0.1;
/// Damping factor between the two trial steps, and on a failed step.
const DAMPING_RATIO: f64 = 10.0;

/// argmin's state for a solver on a vector with a scalar cost.
type Iterate = IterState<Vec<f64>, (), (), (), (), f64>;

/// Minimises the stage's misfit from `x0` (unit cube) within `budget` evaluations (an
/// evaluation: the stage's tests at one point, or at one Jacobian column's point), run by
/// argmin's executor: the best point and its misfit.
pub(super) fn minimise(
    problem: &StageProblem,
    x0: Vec<f64>,
    budget: usize,
) -> Result<(Vec<f64>, f64), Error> {
    let res = Executor::new(problem.clone(), Levenberg::new(x0.clone(), budget)).run()?;
    let state = res.state();
    let x = state.get_best_param().cloned().unwrap_or(x0);
    Ok((x, state.get_best_cost()))
}

/// The search's state between iterations. An iteration takes a fresh Jacobian where the
/// budget allows (otherwise the last one, still a fair guide one step away), then two damped
/// Gauss–Newton trials side by side. The Jacobian's column points are evaluations too and
/// compete with the trials (taking the best column alone would creep a step at a time).
struct Levenberg {
    budget: usize,
    /// Evaluations spent.
    used: usize,
    damping: f64,
    x: Vec<f64>,
    at: Vec<Residual>,
    cost: f64,
    jac: Option<Vec<Vec<f64>>>,
    /// Whether `jac` was taken at `x`: after a failed step it still is, and costs nothing.
    jac_at_x: bool,
}

impl Levenberg {
    fn new(x0: Vec<f64>, budget: usize) -> Self {
        Self {
            budget,
            used: 0,
            damping: DAMPING,
            x: x0,
            at: Vec::new(),
            cost: f64::INFINITY,
            jac: None,
            jac_at_x: false,
        }
    }

    fn state(&self, state: Iterate) -> Iterate {
        state.param(self.x.clone()).cost(self.cost)
    }

    /// One iteration on `problem`.
    fn step(&mut self, problem: &StageProblem) {
        let (eval, stage) = (problem.eval, problem.stage);
        let n = self.x.len();
        let mut columns = None;
        if !self.jac_at_x && (self.jac.is_none() || self.used + n + 2 <= self.budget) {
            let (j, moved) = jacobian_of(
                eval,
                &stage.targets,
                &problem.full(&self.x),
                &stage.params,
                &vec![STEP; n],
            );
            self.used += n;
            self.jac = Some(j);
            self.jac_at_x = true;
            columns = best_moved(problem, &self.x, &moved);
        }
        let Some(j) = &self.jac else {
            self.used = self.budget;
            return;
        };
        let trials: Vec<Vec<f64>> = [self.damping, self.damping * DAMPING_RATIO]
            .iter()
            .map(|&d| gauss_newton(j, &self.at, &self.x, d))
            .collect();
        let points: Vec<Vec<f64>> = trials.iter().map(|t| problem.full(t)).collect();
        let costs = eval.misfits(&points, &stage.targets, stage.name);
        self.used += trials.len();
        let Some((k, &c)) = costs.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)) else {
            return;
        };
        match columns {
            Some((p, r, cc)) if cc < c.min(self.cost) => {
                (self.x, self.at, self.cost) = (p, r, cc);
                self.jac_at_x = false;
            }
            _ if c < self.cost => {
                self.x = trials[k].clone();
                self.at = residuals_at(problem, &self.x);
                self.cost = c;
                self.jac_at_x = false;
                if k == 0 {
                    self.damping /= DAMPING_RATIO;
                }
            }
            _ => self.damping *= DAMPING_RATIO * DAMPING_RATIO,
        }
    }
}

impl<'a, 'b> Solver<StageProblem<'a, 'b>, Iterate> for Levenberg {
    fn name(&self) -> &str {
        "Levenberg–Marquardt, trials side by side"
    }

    fn init(
        &mut self,
        problem: &mut Problem<StageProblem<'a, 'b>>,
        state: Iterate,
    ) -> Result<(Iterate, Option<KV>), Error> {
        let (at, cost) = problem.problem("residuals", |p| {
            let at = residuals_at(p, &self.x);
            let cost = record(p.stage, p.eval, &at);
            Ok((at, cost))
        })?;
        (self.at, self.cost, self.used) = (at, cost, 1);
        Ok((self.state(state), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<StageProblem<'a, 'b>>,
        state: Iterate,
    ) -> Result<(Iterate, Option<KV>), Error> {
        problem.problem("iteration", |p| {
            self.step(p);
            Ok(())
        })?;
        Ok((self.state(state), None))
    }

    /// Done when the budget has no room for the two trials of another iteration.
    fn terminate(&mut self, _state: &Iterate) -> TerminationStatus {
        if self.used + 2 > self.budget {
            TerminationStatus::Terminated(TerminationReason::SolverExit("budget spent".into()))
        } else {
            TerminationStatus::NotTerminated
        }
    }
}

/// Whether every target of the stage was simulated at unit-cube point `x`.
pub(super) fn simulated_at(problem: &StageProblem, x: &[f64]) -> bool {
    residuals_at(problem, x)
        .iter()
        .all(|r| r.achieved.is_finite())
}

/// The residuals of the stage's targets at unit-cube point `x` (cached simulations).
fn residuals_at(problem: &StageProblem, x: &[f64]) -> Vec<Residual> {
    problem
        .eval
        .residuals(&problem.full(x), &problem.stage.targets)
}

/// Records one evaluation with residuals `res`; its misfit.
fn record(stage: &Stage, eval: &super::evaluator::Evaluator, res: &[Residual]) -> f64 {
    let m = misfit(res);
    let within = res.iter().filter(|r| r.within).count();
    eval.record(stage.name, m, within, res.len());
    m
}

/// The best of a Jacobian's moved points (recorded as evaluations), in the unit cube: `x`
/// with the column's coordinate moved (the others exactly as they were, so that they map to
/// the same parameter values).
fn best_moved(
    problem: &StageProblem,
    x: &[f64],
    moved: &[Moved],
) -> Option<(Vec<f64>, Vec<Residual>, f64)> {
    let targets = &problem.eval.targets.parameters;
    moved
        .iter()
        .zip(&problem.stage.params)
        .enumerate()
        .map(|(c, ((p, r), &i))| {
            let cost = record(problem.stage, problem.eval, r);
            let mut at = x.to_vec();
            at[c] = crate::targets::space::to_unit(&targets[i], p[i]);
            (at, r.clone(), cost)
        })
        .min_by(|a, b| a.2.total_cmp(&b.2))
}

/// The damped Gauss–Newton step from `x`: (JᵀWJ + d·diag(JᵀWJ)) δ = −JᵀW z, each move at
/// most [`MAX_MOVE`], kept in the unit cube.
fn gauss_newton(jac: &[Vec<f64>], res: &[Residual], x: &[f64], damping: f64) -> Vec<f64> {
    let n = x.len();
    let mut h = vec![vec![0.0; n]; n];
    let mut g = vec![0.0; n];
    for (row, r) in jac.iter().zip(res) {
        if !r.z.is_finite() || row.iter().any(|v| !v.is_finite()) {
            continue;
        }
        for a in 0..n {
            g[a] += r.weight * row[a] * r.z;
            for b in 0..n {
                h[a][b] += r.weight * row[a] * row[b];
            }
        }
    }
    // No target sees the parameters here (failed simulations everywhere): stay.
    let scale = (0..n).map(|a| h[a][a]).fold(0.0, f64::max);
    if !(scale.is_normal() && g.iter().all(|v| v.is_finite())) {
        return x.to_vec();
    }
    for (a, row) in h.iter_mut().enumerate() {
        row[a] += damping * row[a].max(1e-9 * scale);
    }
    let minus_g: Vec<f64> = g.iter().map(|v| -v).collect();
    let Some(delta) = super::dense::solve(&h, &minus_g) else {
        return x.to_vec();
    };
    if delta.iter().any(|d| !d.is_finite()) {
        return x.to_vec();
    }
    let largest = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let shrink = if largest > MAX_MOVE {
        MAX_MOVE / largest
    } else {
        1.0
    };
    x.iter()
        .zip(&delta)
        .map(|(xi, d)| (xi + shrink * d).clamp(0.0, 1.0))
        .collect()
}
