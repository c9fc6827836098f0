//! Why targets stay outside tolerance at the best fit: is there a nearby point where they come
//! inside without pushing others out, or do they conflict?
//!
//! The least-squares misfit trades residuals against each other; an engineer asks a different
//! question: can every target be inside its tolerance at once? On the local sensitivities
//! (the evidence's Jacobian, no new simulations) the point with the least total excess over
//! tolerance is a small convex problem. Targets still outside there conflict with the ones
//! pinned at their tolerance edge; parameters stopped by a bound of the targets file are named.
//! One simulation at that point checks the prediction, since the linearisation is only local.

use super::evaluator::Evaluator;
use super::evidence::Sensitivity;
use crate::targets::misfit::{misfit, residual, Residual};
use crate::targets::reach::{is_set_aside, OutOfReach};
use crate::targets::space::{from_unit, to_unit};
use crate::targets::ParamName;
use crate::targets::{tests_of, Targets};
use serde::{Deserialize, Serialize};

/// Largest move per parameter (unit of range) the linearisation is trusted for: twice the
/// Jacobian's step. At 0.2 on LdB the simulation bore out fewer predictions.
pub const TRUST: f64 = 0.1;
/// The least-excess point aims at this fraction of each tolerance, so that the simulated
/// point keeps some slack for the curvature the linearisation leaves out.
pub const EDGE: f64 = 0.9;
/// How near the edge a pushed target counts as sitting on it (the solver converges to
/// about this).
const EDGE_SLACK: f64 = 0.02;
/// A prediction is borne out when the simulation lands within this many tolerances of it.
pub const CHECK: f64 = 0.5;
/// Iterations of the accelerated projected gradient (the problem has ~10 unknowns).
const ITERATIONS: usize = 20_000;

/// One fitted target in the analysis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub name: String,
    /// Standardised residual at the best fit, predicted at the least-excess point, and
    /// simulated there.
    pub best_z: f64,
    pub predicted_z: f64,
    pub simulated_z: f64,
    /// Predicted outside its tolerance: it conflicts with the binding targets.
    pub conflicting: bool,
    /// Pushed to its tolerance edge: it stops the conflicting targets coming in.
    pub binding: bool,
}

impl Row {
    /// Whether the simulation bore the prediction out (a response smooth on this scale).
    pub fn confirmed(&self) -> bool {
        (self.simulated_z - self.predicted_z).abs() <= CHECK
    }
}

/// What the analysis found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conflict {
    /// Every parameter's value at the least-excess point.
    pub params: Vec<(ParamName, f64)>,
    /// Free parameters that end on a bound of the targets file there, with the bound.
    pub at_bounds: Vec<(ParamName, f64)>,
    /// The fitted targets (those not set aside), in file order.
    pub rows: Vec<Row>,
    /// Misfit and targets within tolerance simulated at the least-excess point.
    pub simulated_misfit: f64,
    pub simulated_within: usize,
}

impl Conflict {
    /// The names of the rows that satisfy `pick`.
    pub fn names(&self, pick: impl Fn(&Row) -> bool) -> Vec<&str> {
        self.rows
            .iter()
            .filter(|r| pick(r))
            .map(|r| r.name.as_str())
            .collect()
    }
}

/// The free parameters of `file` that sit on one of their bounds at `params`, with the bound.
pub(super) fn at_bounds(file: &Targets, params: &[f64]) -> Vec<(ParamName, f64)> {
    file.parameters
        .iter()
        .zip(params)
        .filter(|(p, _)| p.free)
        .filter_map(|(p, &v)| {
            let u = to_unit(p, v);
            [(0.0, p.bounds[0]), (1.0, p.bounds[1])]
                .into_iter()
                .find(|(edge, _)| (u - edge).abs() < 1e-6)
                .map(|(_, bound)| (p.name, bound))
        })
        .collect()
}

/// The move δ (unit of range), each within `[lo, hi]`, that minimises
/// Σ w·max(|z + J·δ| − edge, 0)² plus a tiny ‖δ‖² that picks the shortest of equal moves.
/// Convex and piecewise quadratic: FISTA with projection onto the box.
pub fn least_excess(
    jac: &[Vec<f64>],
    z: &[f64],
    w: &[f64],
    lo: &[f64],
    hi: &[f64],
    edge: f64,
) -> Vec<f64> {
    let n = lo.len();
    let ridge = 1e-6;
    let lipschitz = 2.0
        * (jac
            .iter()
            .zip(w)
            .map(|(row, wj)| wj * row.iter().map(|v| v * v).sum::<f64>())
            .sum::<f64>()
            + ridge);
    let gradient = |d: &[f64]| -> Vec<f64> {
        let mut g: Vec<f64> = d.iter().map(|di| 2.0 * ridge * di).collect();
        for ((row, zj), wj) in jac.iter().zip(z).zip(w) {
            let zz = zj + row.iter().zip(d).map(|(a, b)| a * b).sum::<f64>();
            let excess = zz.abs() - edge;
            if excess > 0.0 {
                let f = 2.0 * wj * excess * zz.signum();
                g.iter_mut().zip(row).for_each(|(gi, a)| *gi += f * a);
            }
        }
        g
    };
    let project = |d: Vec<f64>| -> Vec<f64> {
        d.into_iter()
            .enumerate()
            .map(|(k, v)| v.clamp(lo[k], hi[k]))
            .collect()
    };
    let mut d = vec![0.0; n];
    let mut y = d.clone();
    let mut t = 1.0f64;
    for _ in 0..ITERATIONS {
        let g = gradient(&y);
        let next = project(y.iter().zip(&g).map(|(a, b)| a - b / lipschitz).collect());
        let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
        y = next
            .iter()
            .zip(&d)
            .map(|(a, b)| a + (t - 1.0) / t_next * (a - b))
            .collect();
        d = next;
        t = t_next;
    }
    d
}

/// Row `j` of the sensitivities where it has a slope: rows a failed simulation left without
/// one cannot be moved, and are left as found.
fn slope<'a>(sens: &'a Sensitivity, best: &[Residual], j: usize) -> Option<&'a [f64]> {
    let row = &sens.jacobian[j];
    (best[j].z.is_finite() && row.iter().all(|v| v.is_finite())).then_some(row.as_slice())
}

/// The fitted targets' residuals at `params`, linear in the free parameters' moves (unit of
/// range) within the trust region and the file's bounds: the rows with a slope.
pub struct Linearised {
    free: Vec<usize>,
    x0: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    jac: Vec<Vec<f64>>,
    z: Vec<f64>,
    w: Vec<f64>,
}

impl Linearised {
    /// At `params` with residuals `best` (file order) and their sensitivities, over the
    /// `fitted` rows.
    pub fn at(
        file: &Targets,
        params: &[f64],
        sens: &Sensitivity,
        best: &[Residual],
        fitted: &[usize],
    ) -> Self {
        let free: Vec<usize> = file.free();
        let usable: Vec<usize> = fitted
            .iter()
            .copied()
            .filter(|&j| slope(sens, best, j).is_some())
            .collect();
        let x0: Vec<f64> = free
            .iter()
            .map(|&i| to_unit(&file.parameters[i], params[i]))
            .collect();
        Linearised {
            lo: x0.iter().map(|x| (-x).max(-TRUST)).collect(),
            hi: x0.iter().map(|x| (1.0 - x).min(TRUST)).collect(),
            jac: usable.iter().map(|&j| sens.jacobian[j].clone()).collect(),
            z: usable.iter().map(|&j| best[j].z).collect(),
            w: usable.iter().map(|&j| best[j].weight).collect(),
            free,
            x0,
        }
    }

    /// The move with the least excess over `edge` (0: the least squares) inside the box.
    pub fn least_excess(&self, edge: f64) -> Vec<f64> {
        least_excess(&self.jac, &self.z, &self.w, &self.lo, &self.hi, edge)
    }

    /// `params` with the free ones moved by `delta`.
    pub fn moved(&self, file: &Targets, params: &[f64], delta: &[f64]) -> Vec<f64> {
        let mut point = params.to_vec();
        for (k, &i) in self.free.iter().enumerate() {
            point[i] = from_unit(&file.parameters[i], self.x0[k] + delta[k]);
        }
        point
    }

    /// The weighted mean of z² over the rows, after the move `delta`: the misfit the
    /// linearisation predicts there (`delta` zero: as found).
    pub fn misfit(&self, delta: &[f64]) -> f64 {
        let (mut s, mut total) = (0.0, 0.0);
        for ((row, z), w) in self.jac.iter().zip(&self.z).zip(&self.w) {
            let moved: f64 = row.iter().zip(delta).map(|(a, d)| a * d).sum();
            s += w * (z + moved).powi(2);
            total += w;
        }
        if total > 0.0 {
            s / total
        } else {
            0.0
        }
    }

    /// The rows' total weight.
    pub fn weight(&self) -> f64 {
        self.w.iter().sum()
    }
}

/// The analysis at the best fit `params` with residuals `best` (file order), or None when
/// every fitted target is within tolerance.
pub fn analyse(
    eval: &Evaluator,
    params: &[f64],
    sens: &Sensitivity,
    best: &[Residual],
    aside: &[OutOfReach],
) -> Option<Conflict> {
    let file = eval.targets;
    let fitted: Vec<usize> = (0..best.len())
        .filter(|&j| !is_set_aside(aside, &best[j].name))
        .collect();
    if fitted.iter().all(|&j| best[j].within) {
        return None;
    }
    let local = Linearised::at(file, params, sens, best, &fitted);
    let delta = local.least_excess(EDGE);
    let point = local.moved(file, params, &delta);
    let at_bounds = at_bounds(file, &point);
    let props = eval.properties(&point, &tests_of(&file.targets));
    let simulated: Vec<Residual> = fitted
        .iter()
        .map(|&j| residual(&file.targets[j], &props))
        .collect();
    let rows = fitted
        .iter()
        .zip(&simulated)
        .map(|(&j, sim)| {
            let b = &best[j];
            let moved = slope(sens, best, j)
                .map_or(0.0, |row| row.iter().zip(&delta).map(|(a, d)| a * d).sum());
            let predicted_z = b.z + moved;
            Row {
                name: b.name.clone(),
                best_z: b.z,
                predicted_z,
                simulated_z: sim.z,
                conflicting: predicted_z.abs() > 1.0,
                binding: predicted_z.abs() <= 1.0
                    && predicted_z.abs() >= EDGE - EDGE_SLACK
                    && predicted_z.abs() > b.z.abs(),
            }
        })
        .collect();
    Some(Conflict {
        params: file.named(&point),
        at_bounds,
        rows,
        simulated_misfit: misfit(&simulated),
        simulated_within: simulated.iter().filter(|r| r.within).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_box(n: usize) -> (Vec<f64>, Vec<f64>) {
        (vec![-10.0; n], vec![10.0; n])
    }

    #[test]
    fn independent_targets_all_come_inside() {
        // Each target has its own parameter: both reach the edge, no further.
        let jac = vec![vec![1.0, 0.0], vec![0.0, 2.0]];
        let (lo, hi) = open_box(2);
        let d = least_excess(&jac, &[3.0, -2.0], &[1.0, 1.0], &lo, &hi, 0.9);
        assert!((d[0] + 2.1).abs() < 1e-4, "{d:?}");
        assert!((d[1] - 0.55).abs() < 1e-4, "{d:?}");
    }

    #[test]
    fn two_targets_on_one_parameter_share_the_excess_in_closed_form() {
        // z1 = 3 + δ, z2 = 2δ, edge 1: on δ ∈ [−2, −0.5] the excess is (2 + δ)² + (−2δ − 1)²,
        // least at δ = −0.8, leaving z1 = 2.2 and z2 = −1.6: they conflict.
        let jac = vec![vec![1.0], vec![2.0]];
        let (lo, hi) = open_box(1);
        let d = least_excess(&jac, &[3.0, 0.0], &[1.0, 1.0], &lo, &hi, 1.0);
        assert!((d[0] + 0.8).abs() < 1e-5, "{d:?}");
        // Twice the weight on the first: 4(2 + δ) + 4(2δ + 1) = 0 → δ = −1.
        let d = least_excess(&jac, &[3.0, 0.0], &[2.0, 1.0], &lo, &hi, 1.0);
        assert!((d[0] + 1.0).abs() < 1e-5, "{d:?}");
    }

    #[test]
    fn a_bound_stops_the_move() {
        let jac = vec![vec![1.0]];
        let d = least_excess(&jac, &[3.0], &[1.0], &[-0.5], &[0.5], 0.9);
        assert_eq!(d, vec![-0.5]);
        // Inside already: no move at all.
        let d = least_excess(&jac, &[0.3], &[1.0], &[-0.5], &[0.5], 0.9);
        assert!(d[0].abs() < 1e-12, "{d:?}");
    }
}
