//! The calibrator: staged Levenberg–Marquardt ([`levenberg`]) over the free micro-parameters
//! against the targets, following the paper's Fig. 9 — elastic parameters against E and ν,
//! strengths against the strength targets, apertures against the hydraulic ones, then all
//! together — each stage warm-started from the last. Or one Nelder–Mead, or one particle swarm
//! (its particles evaluated side by side), over everything. Each search is an argmin solver
//! run by argmin's executor: the swarm argmin's own, the other two ours.
//!
//! Resume without optimiser state: the optimisation is deterministic and every simulation is
//! cached in the run's evaluation log, so a resumed run replays the same path from its log
//! (instantly) and carries on from where the log ends; it finishes exactly as an uninterrupted
//! run would.

pub mod alone;
pub mod attained;
pub mod cache_key;
pub mod conflict;
pub mod convergence;
mod dense;
pub mod evaluator;
pub mod evidence;
pub mod job;
mod levenberg;
pub mod plots;
pub mod record;
pub mod report;
pub mod run;
mod simplex;

use crate::lab::TestKind;
use crate::targets::reach::{is_set_aside, OutOfReach};
use crate::targets::space::{from_unit, to_unit};
use crate::targets::{ParamName, Target, Targets};
use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::particleswarm::ParticleSwarm;
use evaluator::Evaluator;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// How to search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Staged,
    Lm,
    Nm,
    Pso,
}

impl Method {
    pub const ALL: [Method; 4] = [Method::Staged, Method::Lm, Method::Nm, Method::Pso];

    /// Its name in the manifest and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Staged => "staged",
            Method::Lm => "lm",
            Method::Nm => "nm",
            Method::Pso => "pso",
        }
    }

    pub fn what(self) -> &'static str {
        match self {
            Method::Staged => "Elastic, strength, hydraulic stages, then all together",
            Method::Lm => "One Levenberg–Marquardt over everything",
            Method::Nm => "One Nelder–Mead over everything",
            Method::Pso => "One particle swarm over everything (global, needs more evaluations)",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown method {s:?}; expected staged, lm, nm or pso"))
    }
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
    let elastic = t.over.is_none() && (t.property == "E_GPa" || t.property == "nu");
    match t.test {
        TestKind::Ucs if elastic => "elastic",
        test if test.is_hydraulic() => "hydraulic",
        _ => "strength",
    }
}

/// The stage a parameter belongs to.
fn param_stage(name: ParamName) -> &'static str {
    match name.contact_field() {
        Some("stiffness_n" | "ks_kn") => "elastic",
        _ if name.is_hydraulic() => "hydraulic",
        _ => "strength",
    }
}

/// The stages of `method` for `targets` with `max_evals` evaluations in all, leaving out the
/// targets `aside` (out of the model's reach).
pub fn stages<'a>(
    targets: &'a Targets,
    method: Method,
    max_evals: usize,
    aside: &[OutOfReach],
) -> Vec<Stage<'a>> {
    let free: Vec<usize> = targets.free();
    let all: Vec<&Target> = targets
        .targets
        .iter()
        .filter(|t| !is_set_aside(aside, &t.name))
        .collect();
    if method != Method::Staged {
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
            .filter(|&i| param_stage(targets.parameters[i].name) == name)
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
#[derive(Clone)]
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

/// Leaving the unit cube costs its squared distance on top: clamping alone would make the
/// simplex collapse onto a face.
fn outside_penalty(x: &[f64]) -> f64 {
    1e3 * x
        .iter()
        .map(|&xi| (xi.clamp(0.0, 1.0) - xi).powi(2))
        .sum::<f64>()
}

impl CostFunction for StageProblem<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, ArgminError> {
        Ok(self
            .eval
            .misfit(&self.full(x), &self.stage.targets, self.stage.name)
            + outside_penalty(x))
    }

    /// A swarm's particles side by side, recorded in order.
    fn bulk_cost<P>(&self, params: &[P]) -> Result<Vec<f64>, ArgminError>
    where
        P: std::borrow::Borrow<Self::Param> + argmin::core::SyncAlias,
    {
        let points: Vec<Vec<f64>> = params.iter().map(|x| self.full(x.borrow())).collect();
        let costs = self
            .eval
            .misfits(&points, &self.stage.targets, self.stage.name);
        Ok(costs
            .into_iter()
            .zip(params)
            .map(|(c, x)| c + outside_penalty(x.borrow()))
            .collect())
    }
}

/// The result of a calibration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Fit {
    pub params: Vec<f64>,
    pub misfit: f64,
    /// Best misfit after each stage.
    pub stages: Vec<(String, f64)>,
    /// Wall (s) of one evaluation of the last stage, whose evaluations simulate every test
    /// it fits: the pace a diagnosis after the calibration budgets with.
    pub pace_s: f64,
}

/// Vertices a simplex moves side by side, at most half of them: the simulator gets several
/// points per call without the simplex losing its shape (Lee & Wiswall 2007 find little
/// loss per evaluation up to about half).
const SIMPLEX_MOVERS: usize = 2;

/// Nelder–Mead from `x0` within `budget` evaluations: the best point (unit cube) and cost.
fn simplex(
    problem: StageProblem,
    x0: Vec<f64>,
    budget: usize,
) -> Result<(Vec<f64>, f64), ArgminError> {
    // Initial simplex: the start and a step of 0.15 of the range along each parameter, all
    // simulated side by side.
    let mut vertices = vec![x0.clone()];
    for k in 0..x0.len() {
        let mut v = x0.clone();
        v[k] += if v[k] > 0.8 { -0.15 } else { 0.15 };
        vertices.push(v);
    }
    let first = vertices.len();
    let movers = SIMPLEX_MOVERS.min(x0.len() / 2).max(1);
    let solver = simplex::ParallelSimplex::new(vertices, movers, 1e-4);
    // Each iteration takes a reflection per mover and a second point for most of them.
    let per_iteration = 1.5 * movers as f64;
    let iters = ((budget.saturating_sub(first) as f64 / per_iteration) as u64).max(1);
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(iters))
        .run()?;
    let state = res.state();
    let x = state.get_best_param().cloned().unwrap_or(x0);
    Ok((x, state.get_best_cost()))
}

/// Particle swarm over the unit cube within `budget` evaluations, seeded (xoshiro) so the
/// same seed gives the same swarm.
fn swarm(
    problem: StageProblem,
    dim: usize,
    budget: usize,
    seed: u64,
) -> Result<(Vec<f64>, f64), ArgminError> {
    let particles = (2 * dim).max(8).min(budget.max(2));
    let iters = (budget / particles).saturating_sub(1).max(1) as u64;
    let solver = ParticleSwarm::new((vec![0.0; dim], vec![1.0; dim]), particles)
        .with_rng_generator(Xoshiro256PlusPlus::seed_from_u64(seed));
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(iters))
        .run()?;
    let state = res.state();
    let best = state
        .get_best_param()
        .map(|p| p.position.clone())
        .unwrap_or_else(|| vec![0.5; dim]);
    Ok((best, state.get_best_cost()))
}

/// Runs the stages in order from `start` (every parameter's value), each stage starting at
/// the previous one's best.
pub fn calibrate(
    eval: &Evaluator,
    stages: &[Stage],
    method: Method,
    start: Vec<f64>,
    mut progress: impl FnMut(&str),
) -> Result<Fit, ArgminError> {
    let seed = eval.targets.seed;
    let targets = eval.targets;
    let mut best = start;
    let mut summary = Vec::new();
    let mut pace_s = 0.0;
    for stage in stages {
        let started = std::time::Instant::now();
        let evaluated = eval.history.lock().expect("history").len();
        let x0: Vec<f64> = stage
            .params
            .iter()
            .map(|&i| to_unit(&targets.parameters[i], best[i]))
            .collect();
        let problem = StageProblem {
            eval,
            stage,
            base: best.clone(),
        };
        let (x, cost) = match method {
            Method::Pso => swarm(problem, x0.len(), stage.budget, seed)?,
            Method::Nm => simplex(problem, x0, stage.budget)?,
            // Where the start's simulations fail there is no gradient: the simplex's wide
            // first vertices look for valid ground instead.
            Method::Staged | Method::Lm if levenberg::simulated_at(&problem, &x0) => {
                levenberg::minimise(&problem, x0, stage.budget)?
            }
            Method::Staged | Method::Lm => simplex(problem, x0, stage.budget)?,
        };
        best = StageProblem {
            eval,
            stage,
            base: best.clone(),
        }
        .full(&x);
        summary.push((stage.name.to_string(), cost));
        let evaluations = eval.history.lock().expect("history").len() - evaluated;
        pace_s = started.elapsed().as_secs_f64() / evaluations.max(1) as f64;
        progress(&format!("stage {}: best misfit {cost:.4}", stage.name));
    }
    // The misfit of what the last stage fitted: every target it was given.
    let fitted: Vec<&Target> = stages.last().map_or_else(Vec::new, |s| s.targets.clone());
    let misfit = eval.misfit(&best, &fitted, "final");
    Ok(Fit {
        params: best,
        misfit,
        stages: summary,
        pace_s,
    })
}
