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
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{Argsort, Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Col, Side};
use std::sync::Arc;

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
    pattern: Arc<Pattern>,
}

/// Where an assembly's entries go, and the factorisation's symbolic part. A model whose
/// contacts and prescribed degrees of freedom are unchanged assembles the same entries in the
/// same order, so a refreshed stiffness fills in its values only: the sort that places them
/// was an eighth of a test's time with open microcracks (refreshed every few iterations).
/// It is the sort `try_new_from_triplets` makes, so the matrix is the same to the bit.
struct Pattern {
    /// Row and column of each assembled entry, in the assembly's order.
    entries: Vec<Pair<usize, usize>>,
    symbolic: SymbolicSparseColMat<usize>,
    argsort: Argsort<usize>,
    llt: SymbolicLlt<usize>,
}

impl Pattern {
    fn of(unknowns: usize, entries: Vec<Pair<usize, usize>>) -> Option<Self> {
        let (symbolic, argsort) =
            SymbolicSparseColMat::try_new_from_indices(unknowns, unknowns, &entries).ok()?;
        let llt = SymbolicLlt::try_new(symbolic.as_ref(), Side::Lower).ok()?;
        Some(Self {
            entries,
            symbolic,
            argsort,
            llt,
        })
    }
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
        Self::assembled(solver, springs, None)
    }

    /// [`Stiffness::of`], on this one's pattern where the model still assembles it.
    pub fn refreshed(&self, solver: &Solver, springs: Springs) -> Option<Self> {
        Self::assembled(solver, springs, Some(&self.pattern))
    }

    fn assembled(solver: &Solver, springs: Springs, known: Option<&Arc<Pattern>>) -> Option<Self> {
        let mut row = vec![None; solver.q.len()];
        let mut unknowns = 0;
        for (r, &fixed) in row.iter_mut().zip(&solver.fixed) {
            if !fixed {
                *r = Some(unknowns);
                unknowns += 1;
            }
        }
        let mut diagonal = vec![0.0; unknowns];
        let (mut entries, mut values) = (Vec::new(), Vec::new());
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
                        entries.push(Pair {
                            row: ri.max(rj),
                            col: ri.min(rj),
                        });
                        values.push(v);
                    }
                }
            },
        );
        entries.extend((0..unknowns).map(|r| Pair { row: r, col: r }));
        values.extend(diagonal.iter().map(|&d| SHIFT * d));
        let pattern = match known {
            Some(p) if p.entries == entries => Arc::clone(p),
            _ => Arc::new(Pattern::of(unknowns, entries)?),
        };
        let matrix =
            SparseColMat::new_from_argsort(pattern.symbolic.clone(), &pattern.argsort, &values)
                .ok()?;
        let llt =
            Llt::try_new_with_symbolic(pattern.llt.clone(), matrix.as_ref(), Side::Lower).ok()?;
        Some(Self {
            llt,
            springs,
            row,
            unknowns,
            pattern,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::LabSetup;

    fn solution_bits(k: &Stiffness, f: &[f64]) -> Vec<u64> {
        k.solve(f).iter().map(|x| x.to_bits()).collect()
    }

    /// A refreshed stiffness is the one assembled afresh, to the bit, on the last one's
    /// pattern while the model assembles the same entries, and on a new one once a degree of
    /// freedom is held.
    #[test]
    fn a_refreshed_stiffness_is_the_fresh_one() {
        let mut setup = LabSetup {
            rect_width: 0.02,
            rect_height: 0.03,
            ..LabSetup::default()
        };
        setup.params.physics.crack_closure = 10.0;
        let mut solver = Solver::new(setup.model(setup.rectangle()), vec![], vec![]);
        let at_rest = Stiffness::of(&solver, Springs::Current).expect("factorises");
        // Displacements that open some boundaries and close others: their springs change.
        for (i, q) in solver.q.iter_mut().enumerate() {
            *q = 1e-7 * (i as f64).sin();
        }
        solver.compute_forces();
        let f = solver.f.clone();
        let bits = |k: &Stiffness| solution_bits(k, &f);
        let refreshed = at_rest
            .refreshed(&solver, Springs::Current)
            .expect("factorises");
        let fresh = Stiffness::of(&solver, Springs::Current).expect("factorises");
        assert!(Arc::ptr_eq(&refreshed.pattern, &at_rest.pattern));
        assert_eq!(bits(&refreshed), bits(&fresh));
        assert_ne!(
            bits(&refreshed),
            bits(&at_rest),
            "the springs did not change"
        );
        solver.prescribe(0, solver.q[0]);
        let held = refreshed
            .refreshed(&solver, Springs::Current)
            .expect("factorises");
        assert!(!Arc::ptr_eq(&held.pattern, &refreshed.pattern));
        let fresh = Stiffness::of(&solver, Springs::Current).expect("factorises");
        assert_eq!(solution_bits(&held, &f), solution_bits(&fresh, &f));
    }
}
