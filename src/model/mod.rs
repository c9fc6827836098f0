//! The mechanical model: zoned grains and the cohesive contacts between them.
//!
//! Every grain is meshed into constant-strain triangles ([`mesh`]) with nodes of its own; the
//! nodes move freely (zoned grains) or on one uniform-strain field per grain
//! ([`kinematics`]). Grains deform in small strain; their boundaries, once broken through,
//! slide and separate in the current geometry ([`sliding`]), and fragments that meet again
//! get new frictional contacts ([`detection`]).
//!
//! Contacts sit on every shared grain edge; each zone face along it carries two Gauss points,
//! so a face transmits a moment and can open at one end, and every point carries the cohesive
//! law of [`contact_law`].

pub mod contact_law;
pub mod detection;
pub mod kinematics;
pub mod mesh;
pub mod params;
pub mod physics;
mod sliding;
pub mod wetted;

use crate::specimen::geometry::Vec2;
use crate::specimen::mineral::{contact_type, CONTACT_TYPES};
use crate::specimen::Specimen;
use contact_law::{CrackMode, PointState, PreparedLaw};
use detection::Detection;
use kinematics::Kinematics;
use mesh::{Anchor, Mesh, NODE_DOF};
use params::{ContactLaw, MicroParams};
use physics::Physics;

/// Gauss points per zone face of a contact, at ±1/√3 of the half-length.
pub const POINTS_PER_FACE: usize = 2;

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
    pub kind: ContactKind,
}

/// What a contact is between its grains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactKind {
    /// A grain boundary of the tessellation, bonded.
    Bond,
    /// The faces of a notch's slit: no bond, frictionless, carrying only compression.
    Slit,
    /// Formed where fragments met after large displacements: no bond, residual friction.
    Fresh,
}

/// Contact integration points, structure of arrays for the hot loop.
#[derive(Clone, Debug, Default)]
pub struct Points {
    pub contact: Vec<u32>,
    /// Where the point sits on grain a's and on grain b's boundary.
    pub anchor_a: Vec<Anchor>,
    pub anchor_b: Vec<Anchor>,
    /// The face of grain b's boundary ([`Mesh::faces`]) that `anchor_b` is on.
    pub face_b: Vec<u32>,
    /// A sliding point's opening less its geometric one, fixed when it started sliding
    /// ([`sliding`]); zero for others.
    pub gap: Vec<f64>,
    /// From a to b: the contact's for intact points, the current face's for sliding ones.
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
/// Every grain-boundary edge as a bonded contact (a slit as a cut) with two Gauss points on
/// each zone face along it, each point with its law: its contact's own when the strengths are
/// `scattered`, else its contact type's.
fn bonded_contacts(specimen: &Specimen, mesh: &Mesh, scattered: bool) -> (Vec<Contact>, Points) {
    let mut contacts = Vec::with_capacity(specimen.edges.len());
    let mut points = Points::default();
    let gauss = 0.5 / 3f64.sqrt();
    let faces = mesh.divisions;
    for (ci, e) in specimen.edges.iter().enumerate() {
        let ctype = contact_type(specimen.grains[e.a].mineral, specimen.grains[e.b].mineral);
        let along = (e.p1 - e.p0) * (1.0 / faces as f64);
        for f in 0..faces {
            let mid = e.p0 + along * (f as f64 + 0.5);
            for t in [-gauss, gauss] {
                let x = mid + along * t;
                let (face_b, anchor_b) = mesh.anchor_on_face(e.b, x);
                points.contact.push(ci as u32);
                points.anchor_a.push(mesh.anchor(e.a, x));
                points.anchor_b.push(anchor_b);
                points.face_b.push(face_b as u32);
                points.normal.push(e.normal);
                points.weight.push(0.5 * along.norm());
                points.law.push(if scattered { ci } else { ctype } as u32);
            }
        }
        contacts.push(Contact {
            a: e.a,
            b: e.b,
            ctype,
            p0: e.p0,
            p1: e.p1,
            normal: e.normal,
            mode: CrackMode::Intact,
            kind: if e.slit {
                ContactKind::Slit
            } else {
                ContactKind::Bond
            },
        });
    }
    let n = points.contact.len();
    points.state = vec![PointState::default(); n];
    points.opening = vec![0.0; n];
    points.slip = vec![0.0; n];
    points.sigma = vec![0.0; n];
    points.tau = vec![0.0; n];
    points.gap = vec![0.0; n];
    (contacts, points)
}

/// The laws the points index, and the index of each contact type's own law: the type laws, or
/// with scatter one law per contact first and the type laws after them. New contacts take
/// their type's law (a scattered law differs only in strengths, which a broken point no
/// longer has).
fn contact_laws(
    type_laws: Vec<ContactLaw>,
    contacts: &[Contact],
    scatter: f64,
    seed: u64,
) -> (Vec<ContactLaw>, [u32; CONTACT_TYPES]) {
    if scatter > 0.0 {
        let mut laws = strength_scatter(&type_laws, contacts, scatter, seed);
        let base = laws.len() as u32;
        laws.extend_from_slice(&type_laws);
        (laws, std::array::from_fn(|t| base + t as u32))
    } else {
        (type_laws, std::array::from_fn(|t| t as u32))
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
        if contacts[points.contact[k] as usize].kind != ContactKind::Slit {
            continue;
        }
        let mut face = laws[points.law[k] as usize];
        face.tan_phi_res = 0.0;
        face.tan_psi = 0.0;
        points.law[k] = laws.len() as u32;
        laws.push(face);
        points.state[k] = PointState::broken();
    }
}

/// Which stiffness the contacts' springs have in [`Model::for_each_stiffness_block`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Springs {
    /// kn and ks: the stiffest any state gives them.
    Stiffest,
    /// Their tangent under the normal stress they carried at the last evaluation of the
    /// contact forces, the open microcracks closed by it (the shear spring's by the largest
    /// it has carried; the pre-peak shape's softening left out).
    Current,
}

/// Grains, contacts and contact points of one specimen with one set of micro-parameters.
#[derive(Clone, Debug)]
pub struct Model {
    pub specimen: Specimen,
    /// The grains' nodes and zones.
    pub mesh: Mesh,
    /// How the nodes move: the degrees of freedom the solver integrates.
    pub kinematics: Kinematics,
    /// One law per contact type, or per contact under `heterogeneity`.
    pub laws: Vec<ContactLaw>,
    /// `laws` with their derived constants, for the hot loop.
    prepared: Vec<PreparedLaw>,
    /// The mechanisms beyond the base model that the tests apply (platen friction, dilation,
    /// matrix storage); the contact laws already include theirs.
    pub physics: Physics,
    /// Per grain, its mineral's elasticity (every zone of the grain has it).
    pub elasticity: Vec<GrainElasticity>,
    pub contacts: Vec<Contact>,
    pub points: Points,
    /// Fluid pressure in each contact's joint (Pa): it pushes the two grain faces apart, so
    /// the contact law sees the effective stress (Terzaghi; docs/reference/physics.md §3).
    pub joint_pressure: Vec<f64>,
    /// Faces too short for a contact, loaded only by their joints' fluid.
    wetted: Vec<wetted::WettedFace>,
    /// Which grains have come loose, for the search for new contacts.
    detection: Detection,
}

impl Model {
    /// The model with grains of [`mesh::DEFAULT_DIVISIONS`] zone faces per side.
    pub fn new(specimen: Specimen, params: &MicroParams) -> Model {
        Self::zoned(specimen, params, mesh::DEFAULT_DIVISIONS)
    }

    /// The model with grains of `divisions` zone faces per side (`divisions²` zones per fan
    /// triangle), or uniform-strain grains for 0 (their nodes on the fan's mesh).
    pub fn zoned(specimen: Specimen, params: &MicroParams, divisions: usize) -> Model {
        let d = specimen.spec.grain_size;
        let mesh = Mesh::new(&specimen, divisions.max(1));
        let kinematics = if divisions == 0 {
            Kinematics::uniform_strain(&specimen, &mesh)
        } else {
            Kinematics::Zoned
        };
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
        let (contacts, mut points) = bonded_contacts(&specimen, &mesh, scatter > 0.0);
        let n = points.contact.len();
        let (mut laws, type_law) = contact_laws(type_laws, &contacts, scatter, specimen.spec.seed);
        slit_faces(&contacts, &mut laws, &mut points);
        let wetted = wetted::wetted_faces(&specimen, &mesh, &contacts);
        let mut model = Model {
            detection: Detection::new(specimen.grains.len(), &contacts, type_law),
            wetted,
            specimen,
            mesh,
            kinematics,
            prepared: laws.iter().copied().map(PreparedLaw::from).collect(),
            laws,
            physics: params.physics,
            elasticity,
            joint_pressure: vec![0.0; contacts.len()],
            contacts,
            points,
        };
        let junctions = model.junction_pairs();
        model.detection.add_neighbours(junctions);
        let rest = vec![0.0; model.mesh.dof_count()];
        for k in 0..n {
            if model.points.state[k].damage >= 1.0 {
                model.start_sliding(k, 0.0, &rest);
            }
        }
        model
    }

    pub fn grain_count(&self) -> usize {
        self.specimen.grains.len()
    }

    /// Degrees of freedom the solver integrates.
    pub fn dof_count(&self) -> usize {
        self.kinematics.dof_count(&self.mesh)
    }

    /// The degrees of freedom of grain `g`.
    pub fn grain_dofs(&self, g: usize) -> std::ops::Range<usize> {
        self.kinematics.grain_dofs(&self.mesh, g)
    }

    /// Adds the contact forces for nodal displacements `q` to `f`, updating point histories and
    /// appending new cracks to `cracks`.
    pub fn add_contact_forces(&mut self, q: &[f64], f: &mut [f64], cracks: &mut Vec<CrackEvent>) {
        self.update_tractions(q, cracks);
        // Apart from the tractions: without stores to `f` in it, the law's long dependency
        // chains of consecutive points overlap.
        let p = &self.points;
        for k in 0..p.contact.len() {
            let n = p.normal[k];
            // Tension pulls b back towards a; shear resists the slip of b relative to a; the
            // joint's fluid pushes the faces apart.
            let pore = self.joint_pressure[p.contact[k] as usize];
            let force = (n * (p.sigma[k] - pore) + n.perp() * p.tau[k]) * p.weight[k];
            p.anchor_b[k].add_force(f, -force);
            p.anchor_a[k].add_force(f, force);
        }
        for w in &self.wetted {
            w.add_force(&self.joint_pressure, f);
        }
    }

    /// Every point's opening, slip and tractions for displacements `q`, its history updated.
    /// In passes over the points' arrays: where each point is, what the law makes of it,
    /// then the points that broke through start to slide. No point's tractions depend on
    /// another's, so the order is the loop's.
    fn update_tractions(&mut self, q: &[f64], cracks: &mut Vec<CrackEvent>) {
        for k in 0..self.points.contact.len() {
            let (u, s) = if self.points.state[k].damage >= 1.0 {
                self.slide(k, q)
            } else {
                let p = &self.points;
                let jump = p.anchor_b[k].displacement(q) - p.anchor_a[k].displacement(q);
                let n = p.normal[k];
                (jump.dot(n), jump.dot(n.perp()))
            };
            self.points.opening[k] = u;
            self.points.slip[k] = s;
        }
        let mut broke_through = Vec::new();
        let p = &mut self.points;
        let laws = &self.prepared;
        let contacts = &mut self.contacts;
        let each = p
            .state
            .iter_mut()
            .zip(&p.law)
            .zip(&p.contact)
            .zip(p.opening.iter().zip(&p.slip))
            .zip(p.sigma.iter_mut().zip(p.tau.iter_mut()));
        for (k, ((((state, &law), &c), (&u, &s)), (sigma, tau))) in each.enumerate() {
            let (mode, broken) = (state.mode, state.damage >= 1.0);
            (*sigma, *tau) = laws[law as usize].traction(state, u, s);
            let (cracked, broke) = (state.mode != mode, !broken && state.damage >= 1.0);
            // Only a point that cracks or breaks this step looks at its contact: a contact
            // cracks with its first point, and a point that breaks through settles its mode.
            if cracked || broke {
                let c = c as usize;
                let previous = contacts[c].mode;
                if (cracked && previous == CrackMode::Intact) || (broke && previous != state.mode) {
                    contacts[c].mode = state.mode;
                    cracks.push(CrackEvent {
                        contact: c,
                        mode: state.mode,
                        previous,
                    });
                }
            }
            if broke {
                broke_through.push(k);
            }
        }
        for k in broke_through {
            self.start_sliding(k, self.points.opening[k], q);
        }
    }

    /// Opening and slip of sliding point `k` at displacements `q`, its face and normal
    /// moved to where it is now. Out of line: few points slide, and the intact points' loop
    /// stays tight without this path in it.
    #[inline(never)]
    fn slide(&mut self, k: usize, q: &[f64]) -> (f64, f64) {
        let m = self.meet(k, self.points.gap[k], q);
        // The broken law takes slip in increments from the last one it saw.
        (m.opening, self.points.state[k].slip_prev + m.slip)
    }

    /// Where sliding point `k` with opening offset `gap` meets grain b at displacements `q`;
    /// its face, facing point and normal follow.
    fn meet(&mut self, k: usize, gap: f64, q: &[f64]) -> sliding::Meeting {
        let p = &mut self.points;
        let b = self.contacts[p.contact[k] as usize].b;
        let xa = p.anchor_a[k].position(&self.mesh, q);
        let (face, facing) = (&mut p.face_b[k], &mut p.anchor_b[k]);
        let m = sliding::meet(&self.mesh, b, face, facing, xa, gap, q);
        p.normal[k] = m.normal;
        m
    }

    /// Saws through contact `c` of a model at rest: no bond is left, and its points slide
    /// with their residual friction from the start (a saw-cut joint).
    pub fn cut(&mut self, c: usize) {
        let rest = vec![0.0; self.mesh.dof_count()];
        for k in 0..self.points.contact.len() {
            if self.points.contact[k] as usize == c {
                self.points.state[k] = PointState::broken();
                self.start_sliding(k, 0.0, &rest);
            }
        }
    }

    /// Point `k`, broken through at opening `u` (small-strain), slides from now on in the
    /// current geometry, continuing from that opening; its bond's grains come loose.
    fn start_sliding(&mut self, k: usize, u: f64, q: &[f64]) {
        let m = self.meet(k, 0.0, q);
        self.points.gap[k] = u - m.opening;
        let contact = &self.contacts[self.points.contact[k] as usize];
        if contact.kind == ContactKind::Bond {
            self.detection.loosen(contact.a, contact.b);
        }
    }

    /// Adds the zones' elastic resistance to strain, −A·Bᵀ·D·B·u, to `f`.
    pub fn add_grain_forces(&self, q: &[f64], f: &mut [f64]) {
        let z = &self.mesh.zones;
        for k in 0..z.nodes.len() {
            let s = self.elasticity[z.grain[k] as usize].stress(z.strain(k, q));
            let a = z.area[k];
            for (&n, b) in z.nodes[k].iter().zip(&z.gradients[k]) {
                let o = n as usize * NODE_DOF;
                f[o] -= a * (b.x * s[0] + b.y * s[2]);
                f[o + 1] -= a * (b.y * s[1] + b.x * s[2]);
            }
        }
    }

    /// Adds the uniform-strain grains' elastic resistance −A·D·ε to their strain degrees of
    /// freedom of `f` (εxx, εyy, γxy with `q`'s layout, [`kinematics`]): what their zones'
    /// nodal forces restrict to, in one term per grain instead of a pass over the zones.
    pub fn add_uniform_strain_forces(&self, q: &[f64], f: &mut [f64]) {
        use kinematics::GRAIN_DOF;
        for (g, grain) in self.specimen.grains.iter().enumerate() {
            let o = g * GRAIN_DOF;
            let s = self.elasticity[g].stress([q[o + 3], q[o + 4], q[o + 5]]);
            for i in 0..3 {
                f[o + 3 + i] -= grain.area * s[i];
            }
        }
    }

    /// Mean stress in grain `g` (σxx, σyy, σxy) over its zones, tension positive (Pa).
    pub fn grain_stress(&self, q: &[f64], g: usize) -> [f64; 3] {
        let z = &self.mesh.zones;
        let mut sum = [0.0; 3];
        let mut area = 0.0;
        for k in self.mesh.grain_zones[g].clone() {
            let s = self.elasticity[g].stress(z.strain(k, q));
            for i in 0..3 {
                sum[i] += z.area[k] * s[i];
            }
            area += z.area[k];
        }
        sum.map(|s| s / area)
    }

    /// Calls `visit(dofs, gradient, stiffness)` for rank-1 pieces k·g·gᵀ whose sum is the
    /// stiffness matrix over the degrees of freedom the solver integrates, with the contacts'
    /// `springs`: the normal and shear springs of every contact point, and the zones'
    /// elasticity (split into positive rank-1 parts). With their stiffest springs the sum
    /// bounds the stiffness of every state entry by entry.
    pub fn for_each_stiffness_block(
        &self,
        springs: Springs,
        mut visit: impl FnMut(&[usize], &[f64], f64),
    ) {
        self.for_each_nodal_stiffness_block(springs, |dofs, g, k| {
            self.kinematics
                .restrict_row(dofs, g, |dofs, g| visit(dofs, g, k));
        });
    }

    /// [`Model::for_each_stiffness_block`] over the nodal degrees of freedom.
    fn for_each_nodal_stiffness_block(
        &self,
        springs: Springs,
        mut visit: impl FnMut(&[usize], &[f64], f64),
    ) {
        let p = &self.points;
        for k in 0..p.contact.len() {
            let law = &self.laws[p.law[k] as usize];
            let n = p.normal[k];
            // Open microcracks only soften a contact: kn and ks are its stiffest. The shear
            // spring stiffens with the largest closure carried (`PointState::closed`).
            let (normal, shear) = match springs {
                Springs::Stiffest => (1.0, 1.0),
                Springs::Current => (
                    law.closure_factor((-p.sigma[k]).max(0.0)),
                    law.closure_factor(p.state[k].closed),
                ),
            };
            for (dir, stiff) in [(n, normal * law.kn), (n.perp(), shear * law.ks)] {
                let (da, ga) = p.anchor_a[k].gradient(dir);
                let (db, gb) = p.anchor_b[k].gradient(dir);
                let dofs: [usize; 8] =
                    std::array::from_fn(|i| if i < 4 { da[i] } else { db[i - 4] });
                let grad: [f64; 8] =
                    std::array::from_fn(|i| if i < 4 { -ga[i] } else { gb[i - 4] });
                visit(&dofs, &grad, stiff * p.weight[k]);
            }
        }
        let z = &self.mesh.zones;
        for k in 0..z.nodes.len() {
            let e = &self.elasticity[z.grain[k] as usize];
            let dofs: [usize; 6] =
                std::array::from_fn(|i| z.nodes[k][i / 2] as usize * NODE_DOF + i % 2);
            let b = &z.gradients[k];
            // Bᵀ·v for the strain directions v of D = c12·(1,1,0)(1,1,0)ᵀ
            // + (c11 − c12)·(e1e1ᵀ + e2e2ᵀ) + c33·e3e3ᵀ.
            let row = |v: [f64; 3]| -> [f64; 6] {
                std::array::from_fn(|i| {
                    let g = b[i / 2];
                    if i % 2 == 0 {
                        g.x * v[0] + g.y * v[2]
                    } else {
                        g.y * v[1] + g.x * v[2]
                    }
                })
            };
            let a = z.area[k];
            visit(&dofs, &row([1.0, 1.0, 0.0]), a * e.c12);
            visit(&dofs, &row([1.0, 0.0, 0.0]), a * (e.c11 - e.c12));
            visit(&dofs, &row([0.0, 1.0, 0.0]), a * (e.c11 - e.c12));
            visit(&dofs, &row([0.0, 0.0, 1.0]), a * e.c33);
        }
    }

    /// Per contact: whether a point of it is broken through (damage 1); a slit's faces are no
    /// broken bond.
    pub fn broken_mask(&self) -> Vec<bool> {
        let mut broken = vec![false; self.contacts.len()];
        for (k, st) in self.points.state.iter().enumerate() {
            let c = self.points.contact[k] as usize;
            if st.damage >= 1.0 && self.contacts[c].kind == ContactKind::Bond {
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
