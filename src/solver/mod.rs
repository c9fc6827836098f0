//! Explicit quasi-static integrator: central differences, local non-viscous damping and
//! density scaling (docs/reference/physics.md §5).
//!
//! Inertia is fictitious: the time step is 1 and each degree of freedom gets the mass that
//! makes that step stable (its Gershgorin stiffness row sum, times a safety factor), as in
//! PFC's density scaling. Only equilibrium states mean anything; the unbalanced-force ratio
//! says how close the assembly is to one.

pub mod boundary;
pub mod implicit;

use crate::model::detection::DETECTION_INTERVAL;
use crate::model::{CrackEvent, Model, Springs};
use boundary::{Platen, Pressure};
use implicit::Stiffness;

/// Bound on λmax(M⁻¹K) the masses are scaled to. The step Δt = 1 needs ω ≤ 2, and local
/// damping amplifies a decelerating force by (1 + α): λ ≤ 4/(1 + α) = 2.35 for α = 0.7.
const STABLE_EIGENVALUE: f64 = 2.6;

/// A correction's energy, relative to the first, at which [`Solver::equilibrate`] has
/// converged: displacements to about a millionth of their change.
const CORRECTION_ENERGY_TOL: f64 = 1e-12;
/// Iterations of [`Solver::equilibrate`] after which its stiffness is taken afresh, and
/// the share of the first correction's energy below which a growing one is roundoff, not
/// divergence.
const REFRESH_ITERATIONS: usize = 10;
const DIVERGENCE_FLOOR: f64 = 1e-6;
/// Most iterations of [`Solver::settle`] without time steps before it takes them.
const SETTLE_ITERATIONS: usize = 200;

/// Cundall's local damping coefficient.
pub const LOCAL_DAMPING: f64 = 0.3;

type BlockVisitor<'a> = dyn FnMut(&[usize], &[f64], f64) + 'a;

/// Density scaling: masses M with λmax(M⁻¹K) ≤ [`STABLE_EIGENVALUE`], from the rank-1 pieces
/// k·g·gᵀ that `blocks` visits. Plain Gershgorin row sums would weigh the strain and rotation
/// degrees of freedom (lever arms of millimetres) against translations and make them a
/// thousand times too heavy; instead each mass starts from its diagonal stiffness times its
/// Jacobi-scaled row sum, and all are then scaled by the Gershgorin bound of M⁻½KM⁻½, which is
/// rigorous.
fn scaled_masses(n: usize, blocks: impl Fn(&mut BlockVisitor)) -> Vec<f64> {
    let mut diag = vec![0.0; n];
    blocks(&mut |dofs, g, k| {
        for (&i, &gi) in dofs.iter().zip(g) {
            diag[i] += k * gi * gi;
        }
    });
    // Row sums of |K| scaled by `scale`: Σj |Kij| / √(si·sj).
    let scaled_rows = |scale: &[f64]| {
        let mut rows = vec![0.0; n];
        blocks(&mut |dofs, g, k| {
            let total: f64 = dofs
                .iter()
                .zip(g)
                .filter(|(&j, _)| scale[j] > 0.0)
                .map(|(&j, &gj)| gj.abs() / scale[j].sqrt())
                .sum();
            for (&i, &gi) in dofs.iter().zip(g) {
                if scale[i] > 0.0 {
                    rows[i] += k * gi.abs() / scale[i].sqrt() * total;
                }
            }
        });
        rows
    };
    let jacobi = scaled_rows(&diag);
    let mass: Vec<f64> = diag.iter().zip(&jacobi).map(|(d, s)| d * s).collect();
    let bound = scaled_rows(&mass).into_iter().fold(0.0, f64::max);
    mass.iter().map(|m| m * bound / STABLE_EIGENVALUE).collect()
}

/// Visits the `springs` of the model and the platens' as rank-1 pieces k·g·gᵀ over the
/// degrees of freedom the solver integrates.
fn stiffness_blocks(model: &Model, springs: Springs, platens: &[Platen], visit: &mut BlockVisitor) {
    model.for_each_stiffness_block(springs, &mut *visit);
    for p in platens {
        p.for_each_stiffness_block(|dofs, g, k| {
            model
                .kinematics
                .restrict_row(dofs, g, |dofs, g| visit(dofs, g, k));
        });
    }
}

/// Inverse density-scaled masses of the model's degrees of freedom with its platens.
fn inverse_masses(model: &Model, platens: &[Platen]) -> Vec<f64> {
    scaled_masses(model.dof_count(), |visit| {
        stiffness_blocks(model, Springs::Stiffest, platens, visit)
    })
    .iter()
    .map(|&m| if m > 0.0 { 1.0 / m } else { 0.0 })
    .collect()
}

/// A solver's state saved by [`Solver::save`].
#[derive(Clone)]
pub struct Saved {
    model: Model,
    q: Vec<f64>,
    platens: Vec<Platen>,
    pressures: Vec<Pressure>,
    cracks: usize,
}

impl Saved {
    /// The degrees of freedom as they were saved.
    pub fn q(&self) -> &[f64] {
        &self.q
    }
}

/// The dynamic state of a model under its boundary conditions.
pub struct Solver {
    pub model: Model,
    /// The degrees of freedom the model's kinematics integrates, their velocities and
    /// out-of-balance forces.
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub f: Vec<f64>,
    /// Nodal displacements of `q` (what contacts, gauges and outputs read), kept current by
    /// every step and prescription, and the nodal forces they give.
    pub u: Vec<f64>,
    nodal_forces: Vec<f64>,
    inv_mass: Vec<f64>,
    /// Degrees of freedom held at their current value (displacement control).
    fixed: Vec<bool>,
    pub damping: f64,
    pub platens: Vec<Platen>,
    pub pressures: Vec<Pressure>,
    /// Cracks since the start, in order.
    pub cracks: Vec<CrackEvent>,
    pub steps: u64,
    /// Force evaluations of the iterations to equilibrium without time steps.
    pub iterations: u64,
}

impl Solver {
    pub fn new(model: Model, platens: Vec<Platen>, pressures: Vec<Pressure>) -> Self {
        let n = model.dof_count();
        let nodal = model.mesh.dof_count();
        let inv_mass = inverse_masses(&model, &platens);
        Self {
            model,
            q: vec![0.0; n],
            v: vec![0.0; n],
            f: vec![0.0; n],
            u: vec![0.0; nodal],
            nodal_forces: vec![0.0; nodal],
            inv_mass,
            fixed: vec![false; n],
            damping: LOCAL_DAMPING,
            platens,
            pressures,
            cracks: Vec::new(),
            steps: 0,
            iterations: 0,
        }
    }

    /// Holds degree of freedom `dof` at `value` from now on.
    pub fn prescribe(&mut self, dof: usize, value: f64) {
        self.fixed[dof] = true;
        self.q[dof] = value;
        self.v[dof] = 0.0;
        self.model.kinematics.expand(&self.q, &mut self.u);
    }

    /// Evaluates the out-of-balance forces at the current displacements `q`.
    pub fn compute_forces(&mut self) {
        self.model.kinematics.expand(&self.q, &mut self.u);
        self.forces_at_nodes();
    }

    /// The out-of-balance forces at the nodal displacements `u`, which every step and
    /// prescription keeps equal to those of `q`.
    fn forces_at_nodes(&mut self) {
        let (u, f) = (&self.u, &mut self.nodal_forces);
        f.fill(0.0);
        let on_nodes = !self.model.kinematics.is_uniform_strain();
        if on_nodes {
            self.model.add_grain_forces(u, f);
        }
        self.model.add_contact_forces(u, f, &mut self.cracks);
        for p in &mut self.platens {
            p.add_forces(u, f);
        }
        for p in &self.pressures {
            p.add_forces(f);
        }
        self.model.kinematics.restrict(f, &mut self.f);
        if !on_nodes {
            self.model.add_uniform_strain_forces(&self.q, &mut self.f);
        }
    }

    /// Sets the free degrees of freedom moving at `velocity` (per step), from a state at rest
    /// whose boundaries move on at the matching speed. A step evaluates the forces with the
    /// boundaries already moved on, so in steady motion the degrees of freedom are one step's
    /// motion ahead of the rest state that matches the boundaries; they take that step now
    /// (left behind, they would meet a platen as stiff as steel one step's travel deep: 38 MPa
    /// of excess stress on the LdB fit, and a ringing as from a start at rest).
    pub fn start_moving(&mut self, velocity: impl IntoIterator<Item = f64>) {
        for (i, v) in velocity.into_iter().enumerate() {
            if !self.fixed[i] {
                self.v[i] = v;
                self.q[i] += v;
            }
        }
        self.compute_forces();
    }

    /// One explicit step.
    pub fn step(&mut self) {
        self.forces_at_nodes();
        let alpha = self.damping;
        for i in 0..self.q.len() {
            if self.fixed[i] {
                continue;
            }
            let f = self.f[i];
            let v = self.v[i];
            // Local damping opposes the motion with a fraction of the unbalanced force.
            let damped = f - alpha * f.abs() * v.signum() * (v != 0.0) as u8 as f64;
            let v = v + damped * self.inv_mass[i];
            self.v[i] = v;
            self.q[i] += v;
        }
        // Gauges, outputs and the next step's forces read the nodes where this step left them.
        self.model.kinematics.expand(&self.q, &mut self.u);
        self.steps += 1;
        // New contacts stiffen the nodes they hold: the masses follow, to stay stable.
        if self.steps.is_multiple_of(DETECTION_INTERVAL) && self.model.detect_contacts(&self.u) {
            self.inv_mass = inverse_masses(&self.model, &self.platens);
        }
    }

    /// Ratio of the mean unbalanced force on a grain (the sum over its nodes, as on a rigid
    /// grain's translation) to the mean force carried per grain across the load path
    /// (platens, pressures and reactions of prescribed degrees of freedom): below ~1e-3 the
    /// state is in equilibrium.
    pub fn unbalanced_ratio(&self) -> f64 {
        let n = self.model.grain_count();
        let (mut unbalanced, mut reactions) = (0.0, 0.0);
        let kinematics = &self.model.kinematics;
        for g in 0..n {
            let mut net = [0.0; 2];
            for i in self.model.grain_dofs(g) {
                let Some(axis) = kinematics.translation_axis(i) else {
                    continue;
                };
                if self.fixed[i] {
                    reactions += self.f[i].abs();
                } else {
                    net[axis] += self.f[i];
                }
            }
            unbalanced += net[0].abs() + net[1].abs();
        }
        let applied: f64 = reactions
            + self.platens.iter().map(|p| p.force).sum::<f64>()
            + self
                .pressures
                .iter()
                .map(|p| p.magnitude * p.points.iter().map(|x| x.weight).sum::<f64>())
                .sum::<f64>();
        // Each grain on a load path carries about the applied force over the grains across.
        let across = (n as f64).sqrt();
        (unbalanced / n as f64) / (applied / across).max(f64::MIN_POSITIVE)
    }

    /// Iterates to equilibrium at the present boundary conditions without time steps, by a
    /// modified Newton iteration on `stiffness`: until the unbalanced ratio is below `tol`
    /// and a correction's energy Δq·f has fallen below [`CORRECTION_ENERGY_TOL`] of the
    /// first's (the ratio weighs only the grains' net forces, which a uniform pressure on
    /// every face of every grain leaves at zero while it strains them); false if
    /// `max_iterations` do not get there or a contact cracks on the way (the caller takes
    /// such a state back: a crack's history is the time steps'). Where [`REFRESH_ITERATIONS`]
    /// have not converged, the stiffness is taken afresh at the state reached (open
    /// microcracks stiffen as they close, and the stiffest springs would converge as slowly as
    /// they are too stiff); where a correction's energy then grows, the state's stiffness was
    /// too soft for the way left and the stiffest springs, which cannot overshoot, take over
    /// again. The state is left at rest.
    pub fn equilibrate(
        &mut self,
        stiffness: &mut Stiffness,
        tol: f64,
        max_iterations: usize,
    ) -> bool {
        self.v.fill(0.0);
        // Only open microcracks make the state's springs other than the stiffest.
        let softened = self.model.laws.iter().any(|l| l.crack_compliance > 0.0);
        let cracks = self.cracks.len();
        let (mut first, mut last) = (None, f64::INFINITY);
        for k in 1..=max_iterations {
            self.compute_forces();
            self.iterations += 1;
            if self.cracks.len() > cracks {
                return false;
            }
            let dq = stiffness.solve(&self.f);
            let energy: f64 = dq.iter().zip(&self.f).map(|(d, f)| d * f).sum();
            let first = *first.get_or_insert(energy);
            if energy <= CORRECTION_ENERGY_TOL * first && self.unbalanced_ratio() < tol {
                return true;
            }
            let diverging = energy > last && energy > DIVERGENCE_FLOOR * first;
            if diverging && stiffness.springs() == Springs::Current {
                let Some(stiffest) = stiffness.refreshed(self, Springs::Stiffest) else {
                    return false;
                };
                (*stiffness, last) = (stiffest, f64::INFINITY);
                continue;
            }
            last = energy;
            for (q, d) in self.q.iter_mut().zip(dq) {
                *q += d;
            }
            if softened && k % REFRESH_ITERATIONS == 0 {
                if let Some(current) = stiffness.refreshed(self, Springs::Current) {
                    *stiffness = current;
                }
            }
        }
        self.compute_forces();
        false
    }

    /// Equilibrium at the present boundary conditions to an unbalanced ratio `tol`: without
    /// time steps where `stiffness` gets there with no contact cracked, else (from where
    /// it started) by at most `max_steps` steps; whether it got there.
    pub fn settle(&mut self, stiffness: Option<&mut Stiffness>, tol: f64, max_steps: u64) -> bool {
        if let Some(k) = stiffness {
            let before = self.save();
            if self.equilibrate(k, tol, SETTLE_ITERATIONS) {
                return true;
            }
            self.restore(before);
        }
        self.relax(tol, max_steps)
    }

    /// What an attempt that may fail changes: see [`Solver::restore`].
    pub fn save(&self) -> Saved {
        Saved {
            model: self.model.clone(),
            q: self.q.clone(),
            platens: self.platens.clone(),
            pressures: self.pressures.clone(),
            cracks: self.cracks.len(),
        }
    }

    /// Back to the `saved` state: the contacts' histories, displacements, boundaries and
    /// cracks as they were, at rest.
    pub fn restore(&mut self, saved: Saved) {
        (self.model, self.q) = (saved.model, saved.q);
        (self.platens, self.pressures) = (saved.platens, saved.pressures);
        self.cracks.truncate(saved.cracks);
        self.v.fill(0.0);
        self.compute_forces();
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
