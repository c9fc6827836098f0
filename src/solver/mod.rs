//! Explicit quasi-static integrator: central differences, local non-viscous damping and
//! density scaling (physics.md §5).
//!
//! Inertia is fictitious: the time step is 1 and each degree of freedom gets the mass that
//! makes that step stable (its Gershgorin stiffness row sum, times a safety factor), as in
//! PFC's density scaling. Only equilibrium states mean anything; the unbalanced-force ratio
//! says how close the assembly is to one.

pub mod boundary;

use crate::model::{CrackEvent, Model, DOF};
use boundary::{Platen, Pressure};

/// Mass per unit of stiffness row sum. Stability needs ≥ 0.25 (Gershgorin bound of the
/// central-difference limit Δt ≤ 2/ω); the margin covers nonlinear stiffening.
const MASS_FACTOR: f64 = 0.3;

/// Cundall's local damping coefficient.
pub const LOCAL_DAMPING: f64 = 0.7;

/// The dynamic state of a model under its boundary conditions.
pub struct Solver {
    pub model: Model,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub f: Vec<f64>,
    inv_mass: Vec<f64>,
    pub damping: f64,
    pub platens: Vec<Platen>,
    pub pressures: Vec<Pressure>,
    /// Cracks since the start, in order.
    pub cracks: Vec<CrackEvent>,
    pub steps: u64,
}

impl Solver {
    pub fn new(model: Model, platens: Vec<Platen>, pressures: Vec<Pressure>) -> Self {
        let n = model.dof_count();
        let mut rows = model.stiffness_row_sums();
        for p in &platens {
            p.add_row_sums(&mut rows);
        }
        let inv_mass = rows
            .iter()
            .map(|&r| if r > 0.0 { 1.0 / (MASS_FACTOR * r) } else { 0.0 })
            .collect();
        Self {
            model,
            q: vec![0.0; n],
            v: vec![0.0; n],
            f: vec![0.0; n],
            inv_mass,
            damping: LOCAL_DAMPING,
            platens,
            pressures,
            cracks: Vec::new(),
            steps: 0,
        }
    }

    /// Evaluates the out-of-balance forces at the current displacements.
    pub fn compute_forces(&mut self) {
        self.f.fill(0.0);
        self.model.add_grain_forces(&self.q, &mut self.f);
        self.model
            .add_contact_forces(&self.q, &mut self.f, &mut self.cracks);
        for p in &mut self.platens {
            p.add_forces(&self.q, &mut self.f);
        }
        for p in &self.pressures {
            p.add_forces(&mut self.f);
        }
    }

    /// One explicit step.
    pub fn step(&mut self) {
        self.compute_forces();
        let alpha = self.damping;
        for i in 0..self.q.len() {
            let f = self.f[i];
            let v = self.v[i];
            // Local damping opposes the motion with a fraction of the unbalanced force.
            let damped = f - alpha * f.abs() * v.signum() * (v != 0.0) as u8 as f64;
            let v = v + damped * self.inv_mass[i];
            self.v[i] = v;
            self.q[i] += v;
        }
        self.steps += 1;
    }

    /// Ratio of the mean unbalanced force on the grains' translations to the mean force
    /// carried by the platens per grain: below ~1e-3 the state is in equilibrium.
    pub fn unbalanced_ratio(&self) -> f64 {
        let n = self.model.grain_count();
        let unbalanced: f64 = (0..n)
            .map(|g| self.f[g * DOF].hypot(self.f[g * DOF + 1]))
            .sum::<f64>()
            / n as f64;
        let applied: f64 = self.platens.iter().map(|p| p.force).sum::<f64>()
            + self
                .pressures
                .iter()
                .map(|p| p.magnitude * p.points.iter().map(|x| x.weight).sum::<f64>())
                .sum::<f64>();
        // Each grain on a load path carries about the applied force over the grains across.
        let across = (n as f64).sqrt();
        unbalanced / (applied / across).max(f64::MIN_POSITIVE)
    }

    /// Steps without moving the boundaries until equilibrium (`tol`) or `max_steps`.
    pub fn relax(&mut self, tol: f64, max_steps: u64) -> bool {
        for k in 0..max_steps {
            self.step();
            if k % 20 == 19 && self.unbalanced_ratio() < tol {
                return true;
            }
        }
        false
    }
}
