//! Equilibrium without time steps, for the loading stages where no contact cracks: a modified
//! Newton iteration K·Δq = f(q) on an assembled stiffness K, factorised once and reused
//! ([`crate::solver::Solver::equilibrate`]).
//!
//! The forces are the ones the explicit steps evaluate, so the state reached is the
//! quasi-static one those steps approach as the loading rate vanishes; only the way there
//! differs. With every spring at its stiffest (the pre-peak shape, open microcracks and a
//! platen that lets go only soften), each iteration falls short of equilibrium rather than
//! past it, and no contact is driven beyond the load it carries at equilibrium.

use super::{stiffness_blocks, Solver};
use crate::model::Springs;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};
use faer::Col;

/// Diagonal shift of K, relative to each diagonal entry: between frictionless platens a
/// specimen may translate sideways at no cost, and the shift pins that mode without
/// measurably stiffening any other.
const SHIFT: f64 = 1e-9;

/// A stiffness matrix factorised over the degrees of freedom that were free when it was
/// assembled.
pub struct Stiffness {
    llt: Llt<usize, f64>,
    springs: Springs,
    /// Each degree of freedom's row in the system; None where it is prescribed.
    row: Vec<Option<usize>>,
    unknowns: usize,
}

impl Stiffness {
    /// The stiffest springs' stiffness of a model none of whose contacts has cracked: a
    /// cracked one keeps a history of its path (softening, friction) that only the time
    /// steps follow, so such a model gets none.
    pub fn of_intact(solver: &Solver) -> Option<Self> {
        let intact = solver.model.points.state.iter().all(|s| s.damage == 0.0);
        intact
            .then(|| Self::of(solver, Springs::Stiffest))
            .flatten()
    }

    /// The stiffness of `solver`'s model with its contacts' `springs`, and of its platens;
    /// None where it does not factorise.
    pub fn of(solver: &Solver, springs: Springs) -> Option<Self> {
        let mut row = vec![None; solver.q.len()];
        let mut unknowns = 0;
        for (r, &fixed) in row.iter_mut().zip(&solver.fixed) {
            if !fixed {
                *r = Some(unknowns);
                unknowns += 1;
            }
        }
        let mut diagonal = vec![0.0; unknowns];
        let mut triplets = Vec::new();
        stiffness_blocks(
            &solver.model,
            springs,
            &solver.platens,
            &mut |dofs, g, k| {
                for (a, (&i, &gi)) in dofs.iter().zip(g).enumerate() {
                    let Some(ri) = row[i] else { continue };
                    for (b, (&j, &gj)) in dofs[..=a].iter().zip(g).enumerate() {
                        let Some(rj) = row[j] else { continue };
                        // The lower triangle only; a pair a ≠ b on one row (an anchor at a
                        // node names it twice) is both of the symmetric entries.
                        let v = if ri == rj && a != b { 2.0 } else { 1.0 } * k * gi * gj;
                        if ri == rj {
                            diagonal[ri] += v;
                        }
                        triplets.push(Triplet::new(ri.max(rj), ri.min(rj), v));
                    }
                }
            },
        );
        triplets.extend(
            diagonal
                .iter()
                .enumerate()
                .map(|(r, &d)| Triplet::new(r, r, SHIFT * d)),
        );
        let matrix =
            SparseColMat::<usize, f64>::try_new_from_triplets(unknowns, unknowns, &triplets)
                .ok()?;
        let llt = matrix.sp_cholesky(faer::Side::Lower).ok()?;
        Some(Self {
            llt,
            springs,
            row,
            unknowns,
        })
    }

    pub fn springs(&self) -> Springs {
        self.springs
    }

    /// Δq = K⁻¹·f over the free degrees of freedom; zero on the prescribed ones.
    pub fn solve(&self, f: &[f64]) -> Vec<f64> {
        let mut rhs = Col::<f64>::zeros(self.unknowns);
        for (r, &fi) in self.row.iter().zip(f) {
            if let Some(r) = *r {
                rhs[r] = fi;
            }
        }
        let x = self.llt.solve(&rhs);
        self.row.iter().map(|r| r.map_or(0.0, |r| x[r])).collect()
    }
}
