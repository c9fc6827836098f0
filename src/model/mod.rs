//! The mechanical model: deformable grains and the cohesive contacts between them.
//!
//! Grains are first-order (uniform-strain) bodies: six degrees of freedom each, translation
//! (ux, uy), rotation θ and strain (εxx, εyy, γxy), so a point at offset d from the centroid
//! moves by u = (ux − θ·dy + εxx·dx + ½γ·dy, uy + θ·dx + ½γ·dx + εyy·dy). Small displacements:
//! geometry stays the reference geometry, which holds to well past peak for strains of ~1 %.
//!
//! Contacts sit on every shared grain edge with two Gauss points, so an edge transmits a
//! moment and can open at one end; every point carries the cohesive law of [`contact_law`].

pub mod contact_law;
pub mod params;
pub mod physics;

use crate::specimen::geometry::Vec2;
use crate::specimen::mineral::{contact_type, CONTACT_TYPES};
use crate::specimen::Specimen;
use contact_law::{CrackMode, PointState, PreparedLaw};
use params::{ContactLaw, MicroParams};
use physics::Physics;

/// Degrees of freedom per grain.
pub const DOF: usize = 6;
/// Gauss points per contact, at ±1/√3 of the half-length.
pub const POINTS_PER_CONTACT: usize = 2;

/// Generalised displacement of a point at offset `d` of a grain with dofs `q`.
#[inline]
pub fn point_displacement(q: &[f64], d: Vec2) -> Vec2 {
    let half_gamma = 0.5 * q[5];
    Vec2::new(
        q[0] - q[2] * d.y + q[3] * d.x + half_gamma * d.y,
        q[1] + q[2] * d.x + half_gamma * d.x + q[4] * d.y,
    )
}

/// Adds the generalised force of a point force `force` at offset `d` (the transpose of
/// [`point_displacement`]).
#[inline]
pub fn add_point_force(f: &mut [f64], d: Vec2, force: Vec2) {
    f[0] += force.x;
    f[1] += force.y;
    f[2] += d.x * force.y - d.y * force.x;
    f[3] += d.x * force.x;
    f[4] += d.y * force.y;
    f[5] += 0.5 * (d.y * force.x + d.x * force.y);
}

/// |∂(u·dir)/∂q| for a point at offset `d`: the row of the point's shape for direction `dir`.
pub fn point_gradient(d: Vec2, dir: Vec2) -> [f64; DOF] {
    let mut g = [0.0; DOF];
    add_point_force(&mut g, d, dir);
    g
}

/// A contact: the interface on one shared edge.
#[derive(Clone, Debug)]
pub struct Contact {
    pub a: usize,
    pub b: usize,
    pub ctype: usize,
    pub p0: Vec2,
    pub p1: Vec2,
    pub normal: Vec2,
    /// Mode of its first cracked point (`Intact` while none cracked).
    pub mode: CrackMode,
    /// The faces of a notch's slit: no bond, frictionless, carrying only compression.
    pub slit: bool,
}

/// Contact integration points, structure of arrays for the hot loop.
#[derive(Clone, Debug, Default)]
pub struct Points {
    pub contact: Vec<u32>,
    pub grain_a: Vec<u32>,
    pub grain_b: Vec<u32>,
    pub offset_a: Vec<Vec2>,
    pub offset_b: Vec<Vec2>,
    pub normal: Vec<Vec2>,
    /// Tributary length (m).
    pub weight: Vec<f64>,
    /// Index into [`Model::laws`]: the contact type, or the contact itself when strengths
    /// scatter within a type.
    pub law: Vec<u32>,
    pub state: Vec<PointState>,
    /// Last opening, slip and tractions (for output).
    pub opening: Vec<f64>,
    pub slip: Vec<f64>,
    pub sigma: Vec<f64>,
    pub tau: Vec<f64>,
}

/// A crack: the first point of a contact to pass its peak strength (`previous` is
/// `Intact`), or its mode settled by a point of it that breaks through (`previous` the mode
/// it was counted under).
#[derive(Clone, Copy, Debug)]
pub struct CrackEvent {
    pub contact: usize,
    pub mode: CrackMode,
    pub previous: CrackMode,
}

/// Plane-strain elasticity of a grain: σ = D·ε with D = [[c11, c12, 0], [c12, c11, 0], [0, 0, c33]].
#[derive(Clone, Copy, Debug)]
pub struct GrainElasticity {
    pub c11: f64,
    pub c12: f64,
    pub c33: f64,
}

impl GrainElasticity {
    pub fn plane_strain(young: f64, nu: f64) -> Self {
        let lambda = young * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let g = young / (2.0 * (1.0 + nu));
        Self {
            c11: lambda + 2.0 * g,
            c12: lambda,
            c33: g,
        }
    }

    /// Stress (tension positive) from strain (εxx, εyy, γxy).
    pub fn stress(&self, e: [f64; 3]) -> [f64; 3] {
        [
            self.c11 * e[0] + self.c12 * e[1],
            self.c12 * e[0] + self.c11 * e[1],
            self.c33 * e[2],
        ]
    }
}

/// One law per contact: its type's with Tc and cc scaled by a mean-one lognormal factor of
/// coefficient of variation `cv`, drawn in contact order from a stream of the specimen seed
/// (same specimen, same strengths). The fracture energies scale with them (GIc ∝ Tc, as
/// Mahabadi et al. 2012 take it), so a weak contact is not also a more ductile one: its
/// softening spans the same openings.
fn strength_scatter(
    types: &[ContactLaw],
    contacts: &[Contact],
    cv: f64,
    seed: u64,
) -> Vec<ContactLaw> {
    use rand::SeedableRng;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5eed_5ca7_7e40_0001);
    let s2 = (1.0 + cv * cv).ln();
    contacts
        .iter()
        .map(|c| {
            let z = crate::random::normal(&mut rng);
            let factor = (s2.sqrt() * z - 0.5 * s2).exp();
            let mut law = types[c.ctype];
            law.tc *= factor;
            law.cc *= factor;
            law.gic *= factor;
            law.giic *= factor;
            law
        })
        .collect()
}

/// The points of a slit's faces start broken through, each with a frictionless copy of its
/// law that does not dilate: a cut carries compression where its faces close (as in mode II,
/// where they would otherwise interpenetrate) and nothing else, the traction-free faces of
/// Atkinson et al.'s (1982) solution.
fn slit_faces(contacts: &[Contact], laws: &mut Vec<ContactLaw>, points: &mut Points) {
    for k in 0..points.contact.len() {
        if !contacts[points.contact[k] as usize].slit {
            continue;
        }
        let mut face = laws[points.law[k] as usize];
        face.tan_phi_res = 0.0;
        face.tan_psi = 0.0;
        points.law[k] = laws.len() as u32;
        laws.push(face);
        points.state[k] = PointState {
            damage: 1.0,
            chi: 0.0,
            ..PointState::default()
        };
    }
}

/// Grains, contacts and contact points of one specimen with one set of micro-parameters.
#[derive(Clone, Debug)]
pub struct Model {
    pub specimen: Specimen,
    /// One law per contact type, or per contact under `heterogeneity`.
    pub laws: Vec<ContactLaw>,
    /// `laws` with their derived constants, for the hot loop.
    prepared: Vec<PreparedLaw>,
    /// The mechanisms beyond the base model that the tests apply (platen friction, dilation,
    /// matrix storage); the contact laws already include theirs.
    pub physics: Physics,
    pub elasticity: Vec<GrainElasticity>,
    pub contacts: Vec<Contact>,
    pub points: Points,
    /// Fluid pressure in each contact's joint (Pa): it pushes the two grain faces apart, so
    /// the contact law sees the effective stress (Terzaghi; physics.md §3).
    pub joint_pressure: Vec<f64>,
}

impl Model {
    pub fn new(specimen: Specimen, params: &MicroParams) -> Model {
        let d = specimen.spec.grain_size;
        let type_laws: Vec<ContactLaw> = (0..CONTACT_TYPES).map(|t| params.law(t, d)).collect();
        let scatter = params.physics.heterogeneity;
        let elasticity = specimen
            .grains
            .iter()
            .map(|g| {
                let m = g.mineral.data();
                GrainElasticity::plane_strain(m.young, m.poisson)
            })
            .collect();
        let mut contacts = Vec::with_capacity(specimen.edges.len());
        let mut points = Points::default();
        let gauss = 0.5 / 3f64.sqrt();
        for (ci, e) in specimen.edges.iter().enumerate() {
            let (ga, gb) = (&specimen.grains[e.a], &specimen.grains[e.b]);
            let ctype = contact_type(ga.mineral, gb.mineral);
            let mid = (e.p0 + e.p1) * 0.5;
            let along = e.p1 - e.p0;
            let len = along.norm();
            for t in [-gauss, gauss] {
                let x = mid + along * t;
                points.contact.push(ci as u32);
                points.grain_a.push(e.a as u32);
                points.grain_b.push(e.b as u32);
                points.offset_a.push(x - ga.centroid);
                points.offset_b.push(x - gb.centroid);
                points.normal.push(e.normal);
                points.weight.push(0.5 * len);
                points
                    .law
                    .push(if scatter > 0.0 { ci } else { ctype } as u32);
            }
            contacts.push(Contact {
                a: e.a,
                b: e.b,
                ctype,
                p0: e.p0,
                p1: e.p1,
                normal: e.normal,
                mode: CrackMode::Intact,
                slit: e.slit,
            });
        }
        let n = points.contact.len();
        points.state = vec![PointState::default(); n];
        points.opening = vec![0.0; n];
        points.slip = vec![0.0; n];
        points.sigma = vec![0.0; n];
        points.tau = vec![0.0; n];
        let mut laws = if scatter > 0.0 {
            strength_scatter(&type_laws, &contacts, scatter, specimen.spec.seed)
        } else {
            type_laws
        };
        slit_faces(&contacts, &mut laws, &mut points);
        Model {
            specimen,
            prepared: laws.iter().copied().map(PreparedLaw::from).collect(),
            laws,
            physics: params.physics,
            elasticity,
            joint_pressure: vec![0.0; contacts.len()],
            contacts,
            points,
        }
    }

    pub fn grain_count(&self) -> usize {
        self.specimen.grains.len()
    }

    pub fn dof_count(&self) -> usize {
        DOF * self.grain_count()
    }

    /// Adds the contact forces for displacements `q` to `f`, updating point histories and
    /// appending new cracks to `cracks`.
    pub fn add_contact_forces(&mut self, q: &[f64], f: &mut [f64], cracks: &mut Vec<CrackEvent>) {
        self.update_tractions(q, cracks);
        // Apart from the tractions: without stores to `f` in it, the law's long dependency
        // chains of consecutive points overlap.
        let p = &self.points;
        for k in 0..p.contact.len() {
            let (ga, gb) = (p.grain_a[k] as usize * DOF, p.grain_b[k] as usize * DOF);
            let n = p.normal[k];
            // Tension pulls b back towards a; shear resists the slip of b relative to a; the
            // joint's fluid pushes the faces apart.
            let pore = self.joint_pressure[p.contact[k] as usize];
            let force = (n * (p.sigma[k] - pore) + n.perp() * p.tau[k]) * p.weight[k];
            add_point_force(&mut f[gb..gb + DOF], p.offset_b[k], -force);
            add_point_force(&mut f[ga..ga + DOF], p.offset_a[k], force);
        }
    }

    /// Every point's opening, slip and tractions for displacements `q`, its history updated.
    fn update_tractions(&mut self, q: &[f64], cracks: &mut Vec<CrackEvent>) {
        let p = &mut self.points;
        for k in 0..p.contact.len() {
            let (ga, gb) = (p.grain_a[k] as usize * DOF, p.grain_b[k] as usize * DOF);
            let jump = point_displacement(&q[gb..gb + DOF], p.offset_b[k])
                - point_displacement(&q[ga..ga + DOF], p.offset_a[k]);
            let n = p.normal[k];
            let (u, s) = (jump.dot(n), jump.dot(n.perp()));
            let law = &self.prepared[p.law[k] as usize];
            let state = &mut p.state[k];
            let (mode, broken) = (state.mode, state.damage >= 1.0);
            let (sigma, tau) = law.traction(state, u, s);
            let (cracked, broke) = (state.mode != mode, !broken && state.damage >= 1.0);
            // Only a point that cracks or breaks this step looks at its contact: a contact
            // cracks with its first point, and a point that breaks through settles its mode.
            if cracked || broke {
                let c = p.contact[k] as usize;
                let previous = self.contacts[c].mode;
                if (cracked && previous == CrackMode::Intact) || (broke && previous != state.mode) {
                    self.contacts[c].mode = state.mode;
                    cracks.push(CrackEvent {
                        contact: c,
                        mode: state.mode,
                        previous,
                    });
                }
            }
            p.opening[k] = u;
            p.slip[k] = s;
            p.sigma[k] = sigma;
            p.tau[k] = tau;
        }
    }

    /// Adds the grains' elastic resistance to strain, −A·D·ε, to `f`.
    pub fn add_grain_forces(&self, q: &[f64], f: &mut [f64]) {
        for (g, grain) in self.specimen.grains.iter().enumerate() {
            let o = g * DOF;
            let s = self.elasticity[g].stress([q[o + 3], q[o + 4], q[o + 5]]);
            f[o + 3] -= grain.area * s[0];
            f[o + 4] -= grain.area * s[1];
            f[o + 5] -= grain.area * s[2];
        }
    }

    /// Stress in grain `g` (σxx, σyy, σxy), tension positive (Pa).
    pub fn grain_stress(&self, q: &[f64], g: usize) -> [f64; 3] {
        let o = g * DOF;
        self.elasticity[g].stress([q[o + 3], q[o + 4], q[o + 5]])
    }

    /// Calls `visit(dofs, gradient, stiffness)` for rank-1 pieces k·g·gᵀ whose sum bounds the
    /// initial stiffness matrix entry by entry: the normal and shear springs of every contact
    /// point, and the grains' elasticity (split into positive rank-1 parts).
    pub fn for_each_stiffness_block(&self, mut visit: impl FnMut(&[usize], &[f64], f64)) {
        let p = &self.points;
        let mut dofs = [0usize; 2 * DOF];
        let mut grad = [0.0; 2 * DOF];
        for k in 0..p.contact.len() {
            let law = &self.laws[p.law[k] as usize];
            let n = p.normal[k];
            let (ga, gb) = (p.grain_a[k] as usize * DOF, p.grain_b[k] as usize * DOF);
            for i in 0..DOF {
                dofs[i] = ga + i;
                dofs[DOF + i] = gb + i;
            }
            // Open microcracks only soften a contact: kn and ks are its stiffest.
            for (dir, stiff) in [(n, law.kn), (n.perp(), law.ks)] {
                let ra = point_gradient(p.offset_a[k], dir);
                let rb = point_gradient(p.offset_b[k], dir);
                for i in 0..DOF {
                    grad[i] = -ra[i];
                    grad[DOF + i] = rb[i];
                }
                visit(&dofs, &grad, stiff * p.weight[k]);
            }
        }
        for (g, grain) in self.specimen.grains.iter().enumerate() {
            let e = &self.elasticity[g];
            let o = g * DOF;
            // A·D = A·[c12·(1,1,0)(1,1,0)ᵀ + (c11 − c12)·(e1e1ᵀ + e2e2ᵀ) + c33·e3e3ᵀ].
            visit(&[o + 3, o + 4], &[1.0, 1.0], grain.area * e.c12);
            visit(&[o + 3], &[1.0], grain.area * (e.c11 - e.c12));
            visit(&[o + 4], &[1.0], grain.area * (e.c11 - e.c12));
            visit(&[o + 5], &[1.0], grain.area * e.c33);
        }
    }

    /// Per contact: whether a point of it is broken through (damage 1); a slit's faces are no
    /// broken bond.
    pub fn broken_mask(&self) -> Vec<bool> {
        let mut broken = vec![false; self.contacts.len()];
        for (k, st) in self.points.state.iter().enumerate() {
            let c = self.points.contact[k] as usize;
            if st.damage >= 1.0 && !self.contacts[c].slit {
                broken[c] = true;
            }
        }
        broken
    }

    /// Contacts with a point broken through (damage 1).
    pub fn broken_contacts(&self) -> usize {
        self.broken_mask().iter().filter(|&&b| b).count()
    }

    /// Number of cracked contacts by mode: (tensile, shear, mixed).
    pub fn crack_counts(&self) -> (usize, usize, usize) {
        let mut c = (0, 0, 0);
        for contact in &self.contacts {
            match contact.mode {
                CrackMode::Tensile => c.0 += 1,
                CrackMode::Shear => c.1 += 1,
                CrackMode::Mixed => c.2 += 1,
                CrackMode::Intact => {}
            }
        }
        c
    }
}
