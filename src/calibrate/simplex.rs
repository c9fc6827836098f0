//! A Nelder–Mead simplex whose vertices move side by side (Lee & Wiswall 2007): each iteration
//! reflects the `movers` worst vertices at once through the centroid of the others, then
//! expands or contracts each of them at once, so every call to the simulator carries several
//! points. With one mover it is the textbook method.
//!
//! The number of movers is a property of the run, never of the thread count, so the path is
//! the same on any machine.

use super::evidence::sample_variance;
use argmin::core::{
    CostFunction, Error, IterState, Problem, Solver, SyncAlias, TerminationReason,
    TerminationStatus, KV,
};

/// Reflection, expansion, contraction and shrink coefficients (the textbook values).
const REFLECT: f64 = 1.0;
const EXPAND: f64 = 2.0;
const CONTRACT: f64 = 0.5;
const SHRINK: f64 = 0.5;

type Vertex = (Vec<f64>, f64);
/// argmin's state for a cost-only solver on a vector.
type Iterate = IterState<Vec<f64>, (), (), (), (), f64>;

pub struct ParallelSimplex {
    vertices: Vec<Vertex>,
    movers: usize,
    /// Converged once the vertices' costs have this standard deviation.
    sd_tolerance: f64,
}

impl ParallelSimplex {
    /// A simplex on `vertices` (n + 1 points in n dimensions) moving `movers` at a time (at
    /// most n).
    pub fn new(vertices: Vec<Vec<f64>>, movers: usize, sd_tolerance: f64) -> Self {
        let movers = movers.clamp(1, vertices.len().saturating_sub(1).max(1));
        Self {
            vertices: vertices.into_iter().map(|v| (v, f64::NAN)).collect(),
            movers,
            sd_tolerance,
        }
    }

    fn sort(&mut self) {
        self.vertices.sort_by(|a, b| a.1.total_cmp(&b.1));
    }

    fn state(&self, state: Iterate) -> Iterate {
        let (x, cost) = &self.vertices[0];
        state.param(x.clone()).cost(*cost)
    }
}

/// c + t·(x − c).
fn towards(c: &[f64], x: &[f64], t: f64) -> Vec<f64> {
    c.iter().zip(x).map(|(c, x)| c + t * (x - c)).collect()
}

/// What a mover does once its reflection's cost is known.
enum Next {
    /// The reflection, between the best and the worst kept vertex.
    Take(Vertex),
    /// Better than the best: the expansion `0`, if better still, else the reflection.
    Expand(Vec<f64>, Vertex),
    /// Worse than every kept vertex but better than its own: the outside contraction `0` if
    /// no worse than the reflection's cost `1`, else the vertex `2` stays.
    Outside(Vec<f64>, f64, Vertex),
    /// No better than its own vertex: the inside contraction `0` if better than the vertex
    /// `1`, which otherwise stays.
    Inside(Vec<f64>, Vertex),
}

impl Next {
    fn trial(&self) -> Option<&Vec<f64>> {
        match self {
            Next::Take(_) => None,
            Next::Expand(p, _) | Next::Outside(p, ..) | Next::Inside(p, _) => Some(p),
        }
    }

    /// The new vertex given the trial's cost, and whether it improved on the old one.
    fn settle(self, cost: Option<f64>) -> (Vertex, bool) {
        match (self, cost) {
            (Next::Take(v), _) => (v, true),
            (Next::Expand(e, r), Some(fe)) if fe < r.1 => ((e, fe), true),
            (Next::Expand(_, r), _) => (r, true),
            (Next::Outside(c, fr, _), Some(fc)) if fc <= fr => ((c, fc), true),
            (Next::Inside(c, old), Some(fc)) if fc < old.1 => ((c, fc), true),
            (Next::Outside(.., old) | Next::Inside(_, old), _) => (old, false),
        }
    }
}

impl<O> Solver<O, Iterate> for ParallelSimplex
where
    O: CostFunction<Param = Vec<f64>, Output = f64> + SyncAlias,
{
    fn name(&self) -> &str {
        "Nelder-Mead, several vertices side by side"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        state: Iterate,
    ) -> Result<(Iterate, Option<KV>), Error> {
        let points: Vec<&Vec<f64>> = self.vertices.iter().map(|v| &v.0).collect();
        let costs = problem.bulk_cost(&points)?;
        for (v, c) in self.vertices.iter_mut().zip(costs) {
            v.1 = c;
        }
        self.sort();
        Ok((self.state(state), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: Iterate,
    ) -> Result<(Iterate, Option<KV>), Error> {
        let n = self.vertices.len();
        let kept = n - self.movers;
        let dim = self.vertices[0].0.len();
        let mut centroid = vec![0.0; dim];
        for (x, _) in &self.vertices[..kept] {
            for (c, xi) in centroid.iter_mut().zip(x) {
                *c += xi / kept as f64;
            }
        }
        let best = self.vertices[0].1;
        // The worst vertex that stays: a reflection better than it is an improvement.
        let worst_kept = self.vertices[kept - 1].1;
        let reflections: Vec<Vec<f64>> = self.vertices[kept..]
            .iter()
            .map(|(x, _)| towards(&centroid, x, -REFLECT))
            .collect();
        let reflected = problem.bulk_cost(&reflections)?;
        let next: Vec<Next> = self.vertices[kept..]
            .iter()
            .zip(reflections.into_iter().zip(reflected))
            .map(|(old, (r, fr))| {
                if fr < best {
                    Next::Expand(towards(&centroid, &r, EXPAND), (r, fr))
                } else if fr < worst_kept {
                    Next::Take((r, fr))
                } else if fr < old.1 {
                    Next::Outside(towards(&centroid, &r, CONTRACT), fr, old.clone())
                } else {
                    Next::Inside(towards(&centroid, &old.0, CONTRACT), old.clone())
                }
            })
            .collect();
        let trials: Vec<&Vec<f64>> = next.iter().filter_map(Next::trial).collect();
        let costs = if trials.is_empty() {
            Vec::new()
        } else {
            problem.bulk_cost(&trials)?
        };
        let mut tried = costs.into_iter();
        let mut improved = false;
        let moved: Vec<Vertex> = next
            .into_iter()
            .map(|m| {
                let cost = m.trial().and_then(|_| tried.next());
                let (v, better) = m.settle(cost);
                improved |= better;
                v
            })
            .collect();
        self.vertices.truncate(kept);
        self.vertices.extend(moved);
        if !improved {
            let anchor = self.vertices[0].0.clone();
            let shrunk: Vec<Vec<f64>> = self.vertices[1..]
                .iter()
                .map(|(x, _)| towards(&anchor, x, SHRINK))
                .collect();
            let costs = problem.bulk_cost(&shrunk)?;
            for (v, (x, c)) in self.vertices[1..]
                .iter_mut()
                .zip(shrunk.into_iter().zip(costs))
            {
                *v = (x, c);
            }
        }
        self.sort();
        Ok((self.state(state), None))
    }

    fn terminate(&mut self, _state: &Iterate) -> TerminationStatus {
        let costs: Vec<f64> = self.vertices.iter().map(|v| v.1).collect();
        if sample_variance(&costs).sqrt() < self.sd_tolerance {
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        } else {
            TerminationStatus::NotTerminated
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use argmin::core::{Executor, State};
    use std::sync::Mutex;

    /// A stretched quadratic bowl with its minimum at (0.3, 0.6, 0.2, 0.8), logging how many
    /// points each call carries.
    struct Bowl {
        calls: Mutex<Vec<usize>>,
    }

    impl CostFunction for Bowl {
        type Param = Vec<f64>;
        type Output = f64;
        fn cost(&self, x: &Vec<f64>) -> Result<f64, Error> {
            let centre = [0.3, 0.6, 0.2, 0.8];
            Ok(x.iter()
                .zip(centre)
                .enumerate()
                .map(|(i, (x, c))| (i + 1) as f64 * (x - c).powi(2))
                .sum())
        }
        fn bulk_cost<P>(&self, params: &[P]) -> Result<Vec<f64>, Error>
        where
            P: std::borrow::Borrow<Vec<f64>> + SyncAlias,
        {
            self.calls.lock().unwrap().push(params.len());
            params.iter().map(|p| self.cost(p.borrow())).collect()
        }
    }

    fn run(movers: usize, iters: u64) -> (Vec<f64>, f64, Vec<usize>) {
        let mut vertices = vec![vec![0.5; 4]];
        for k in 0..4 {
            let mut v = vec![0.5; 4];
            v[k] += 0.15;
            vertices.push(v);
        }
        let bowl = Bowl {
            calls: Mutex::new(Vec::new()),
        };
        let res = Executor::new(bowl, ParallelSimplex::new(vertices, movers, 1e-14))
            .configure(|s| s.max_iters(iters))
            .run()
            .unwrap();
        let x = res.state().get_best_param().unwrap().clone();
        let cost = res.state().get_best_cost();
        let calls = res.problem.problem.unwrap().calls.into_inner().unwrap();
        (x, cost, calls)
    }

    #[test]
    fn one_mover_and_two_both_find_the_minimum() {
        for movers in [1, 2] {
            let (x, cost, _) = run(movers, 400);
            assert!(cost < 1e-10, "{movers} movers: cost {cost}");
            for (xi, c) in x.iter().zip([0.3, 0.6, 0.2, 0.8]) {
                assert!((xi - c).abs() < 1e-4, "{movers} movers: {x:?}");
            }
        }
    }

    #[test]
    fn the_movers_are_simulated_side_by_side() {
        let (_, _, calls) = run(2, 30);
        // The initial simplex in one call, then each iteration's reflections in one call.
        assert_eq!(calls[0], 5);
        assert_eq!(calls[1], 2);
        assert!(calls.iter().all(|&n| (1..=5).contains(&n)), "{calls:?}");
        let pairs = calls.iter().filter(|&&n| n == 2).count();
        assert!(
            pairs * 2 >= calls.len(),
            "most calls carry both movers: {calls:?}"
        );
    }
}
