//! New contacts between fragments. Where a boundary node of a grain comes within reach of a
//! face of a grain it shared no boundary with, a frictional point forms there (a node against
//! a face, both ways round, as UDEC detects contacts after large displacements). Only grains
//! with a bond broken through can move apart, so only their neighbourhoods are searched, on a
//! grid of cells one grain across: never all pairs.

use super::contact_law::PointState;
use super::mesh::Anchor;
use super::{Contact, ContactKind, Model};
use crate::specimen::geometry::Vec2;
use crate::specimen::mineral::{contact_type, CONTACT_TYPES};
use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

/// Steps between two searches: at quasi-static rates a node moves a few nanometres in them.
pub const DETECTION_INTERVAL: u64 = 50;

/// A node this close outside a face (fraction of the grain size) gets its point before it
/// touches, so the point carries force from first contact.
const REACH_FRACTION: f64 = 0.002;

/// A node deeper behind a face than this fraction of the grain size is across the grain,
/// not against that face. A node found behind a face (moved in since the last search, or
/// left there by the mesh's merged corners at a junction) takes that depth as its point's
/// reference: contact forms without an impulse.
const DEPTH_FRACTION: f64 = 0.05;

/// What the search needs to know of the model's history.
#[derive(Clone, Debug)]
pub struct Detection {
    /// Per grain: whether a bond of it is broken through, or it has none.
    loose: Vec<bool>,
    any_loose: bool,
    /// Grain pairs that share a boundary of the tessellation (their points slide along it) or
    /// touch at a junction in the reference state (their boundary too short to carry a
    /// contact): never new contacts.
    neighbours: IntSet<(u32, u32)>,
    /// (node, grain) pairs that have a point already.
    met: IntSet<(u32, u32)>,
    /// Per contact type, the law a new point takes.
    type_law: [u32; CONTACT_TYPES],
}

impl Detection {
    pub fn new(grains: usize, contacts: &[Contact], type_law: [u32; CONTACT_TYPES]) -> Self {
        let mut loose = vec![true; grains];
        for c in contacts.iter().filter(|c| c.kind == ContactKind::Bond) {
            loose[c.a] = false;
            loose[c.b] = false;
        }
        Self {
            any_loose: loose.contains(&true),
            loose,
            neighbours: contacts.iter().map(|c| pair(c.a, c.b)).collect(),
            met: IntSet::default(),
            type_law,
        }
    }

    /// Adds grain pairs that are never to get new contacts.
    pub fn add_neighbours(&mut self, pairs: Vec<(u32, u32)>) {
        self.neighbours.extend(pairs);
    }

    /// Marks the grains of a contact whose bond broke through.
    pub fn loosen(&mut self, a: usize, b: usize) {
        self.loose[a] = true;
        self.loose[b] = true;
        self.any_loose = true;
    }

    /// Whether any grain can have moved apart from its neighbours.
    pub fn any_loose(&self) -> bool {
        self.any_loose
    }
}

/// A multiplicative hash for the search's integer keys (cells, grain pairs, node–grain
/// pairs): SipHash's guard against chosen keys buys nothing here, and it cost more than the
/// lookups it served. Only looked up, never iterated, so no result depends on it.
#[derive(Default)]
struct IntHasher(u64);

impl Hasher for IntHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u32(&mut self, i: u32) {
        self.write_u64(u64::from(i));
    }

    fn write_i64(&mut self, i: i64) {
        self.write_u64(i as u64);
    }

    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

type IntMap<K, V> = HashMap<K, V, BuildHasherDefault<IntHasher>>;
type IntSet<K> = HashSet<K, BuildHasherDefault<IntHasher>>;

fn pair(a: usize, b: usize) -> (u32, u32) {
    (a.min(b) as u32, a.max(b) as u32)
}

/// Which grains a search for touches covers.
#[derive(Clone, Copy, PartialEq)]
enum Search {
    /// Those with a bond broken through, on a grid of the cells they reach.
    Loose,
    /// The same on a grid of every cell: what [`Search::Loose`] must find (tests).
    #[cfg(test)]
    LooseWholeGrid,
    /// All of them.
    Everyone,
}

/// A node of grain `a` within reach of face `face` of grain `b`.
struct Touch {
    node: u32,
    a: usize,
    b: usize,
    face: usize,
    facing: Anchor,
    normal: Vec2,
    depth: f64,
}

impl Model {
    /// Adds a frictional point for every node within reach of a face of a grain it has no
    /// boundary or point with, at nodal displacements `q`. Returns whether any was added.
    pub fn detect_contacts(&mut self, q: &[f64]) -> bool {
        if !self.detection.any_loose {
            return false;
        }
        let touches = self.touches(q, Search::Loose);
        for t in &touches {
            self.add_fresh_point(t, q);
        }
        !touches.is_empty()
    }

    /// Grain pairs that touch at a junction in the reference state, without a contact.
    pub(super) fn junction_pairs(&self) -> Vec<(u32, u32)> {
        let rest = vec![0.0; self.mesh.dof_count()];
        let touches = self.touches(&rest, Search::Everyone);
        touches.iter().map(|t| pair(t.a, t.b)).collect()
    }

    /// Nodes within reach of a face of a grain they have no contact or point with, at nodal
    /// displacements `q`, of the grains `search` names.
    fn touches(&self, q: &[f64], search: Search) -> Vec<Touch> {
        let everyone = search == Search::Everyone;
        let d = self.specimen.spec.grain_size;
        let (reach, depth_limit) = (REACH_FRACTION * d, DEPTH_FRACTION * d);
        let cell = |p: Vec2| ((p.x / d).floor() as i64, (p.y / d).floor() as i64);
        // Cells a face's box covers, in floating point first: a face longer than a grain, or
        // nowhere (a specimen blown apart), meets nothing worth a contact.
        let span = |a: f64, b: f64| {
            let (lo, hi) = ((a.min(b) - reach) / d, (a.max(b) + reach) / d);
            (hi.floor() - lo.floor() <= 2.0).then(|| (lo.floor() as i64, hi.floor() as i64))
        };
        let mesh = &self.mesh;
        let det = &self.detection;
        let cells_of = |y0: Vec2, y1: Vec2| {
            let (Some(xs), Some(ys)) = (span(y0.x, y1.x), span(y0.y, y1.y)) else {
                return None;
            };
            Some((xs.0..=xs.1).flat_map(move |i| (ys.0..=ys.1).map(move |j| (i, j))))
        };
        // A fresh touch has a loose grain on one side: the node's cell is a loose grain's
        // node's, or a loose grain's face covers it. The grid holds only those cells (all of
        // each one's faces, in the same order), so it finds the same touches in a fraction
        // of the time while few grains are loose.
        let wanted: Option<IntSet<(i64, i64)>> = (search == Search::Loose).then(|| {
            let mut cells = IntSet::default();
            for g in (0..self.grain_count()).filter(|&g| det.loose[g]) {
                for &[n0, n1] in mesh.faces(g) {
                    let (y0, y1) = (mesh.position(n0, q), mesh.position(n1, q));
                    // A face's cells hold its ends' but for a face too long for the grid.
                    cells.insert(cell(y0));
                    cells.extend(cells_of(y0, y1).into_iter().flatten());
                }
            }
            cells
        });
        let mut grid: IntMap<(i64, i64), Vec<(usize, usize)>> = IntMap::default();
        for b in 0..self.grain_count() {
            for (f, &[n0, n1]) in mesh.faces(b).iter().enumerate() {
                let (y0, y1) = (mesh.position(n0, q), mesh.position(n1, q));
                for c in cells_of(y0, y1).into_iter().flatten() {
                    if wanted.as_ref().is_none_or(|w| w.contains(&c)) {
                        grid.entry(c).or_default().push((b, f));
                    }
                }
            }
        }
        let mut touches: Vec<Touch> = Vec::new();
        for a in 0..self.grain_count() {
            for &[node, _] in mesh.faces(a) {
                let x = mesh.position(node, q);
                let Some(faces) = grid.get(&cell(x)) else {
                    continue;
                };
                for &(b, f) in faces {
                    let fresh = b != a
                        && (everyone || det.loose[a] || det.loose[b])
                        && !det.neighbours.contains(&pair(a, b))
                        && !det.met.contains(&(node, b as u32));
                    if !fresh || touches.iter().any(|t| t.node == node && t.b == b) {
                        continue;
                    }
                    let [n0, n1] = mesh.faces(b)[f];
                    let (y0, y1) = (mesh.position(n0, q), mesh.position(n1, q));
                    let along = y1 - y0;
                    let t = (x - y0).dot(along) / along.dot(along);
                    // The face's normal into b: faces run counter-clockwise.
                    let normal = along.perp() * (1.0 / along.norm());
                    let depth = (x - y0).dot(normal);
                    if (0.0..=1.0).contains(&t) && depth > -reach && depth < depth_limit {
                        touches.push(Touch {
                            node,
                            a,
                            b,
                            face: f,
                            facing: Anchor { n0, n1, t },
                            normal,
                            depth,
                        });
                    }
                }
            }
        }
        touches
    }

    /// A point of its own contact where node `t.node` of grain a meets grain b: no bond, the
    /// residual friction of their contact type. Its length is half of each face of a at the
    /// node, as projected on b's face, and halved again: the search runs both ways round, so
    /// two parallel faces in contact get each other's corners and together their full length.
    fn add_fresh_point(&mut self, t: &Touch, q: &[f64]) {
        let mesh = &self.mesh;
        let along_b = t.normal.perp();
        let weight: f64 = mesh
            .faces(t.a)
            .iter()
            .filter(|f| f.contains(&t.node))
            .map(|&[n0, n1]| {
                0.25 * (mesh.position(n1, q) - mesh.position(n0, q))
                    .dot(along_b)
                    .abs()
            })
            .sum();
        let grains = &self.specimen.grains;
        let ctype = contact_type(grains[t.a].mineral, grains[t.b].mineral);
        let at = mesh.nodes[t.node as usize];
        self.contacts.push(Contact {
            a: t.a,
            b: t.b,
            ctype,
            p0: at,
            p1: at,
            normal: t.normal,
            mode: Default::default(),
            kind: ContactKind::Fresh,
        });
        self.joint_pressure.push(0.0);
        self.detection.met.insert((t.node, t.b as u32));
        let p = &mut self.points;
        p.contact.push((self.contacts.len() - 1) as u32);
        p.anchor_a.push(Anchor::at_node(t.node));
        p.anchor_b.push(t.facing);
        p.face_b.push(t.face as u32);
        p.gap.push(t.depth.max(0.0));
        p.normal.push(t.normal);
        p.weight.push(weight);
        p.law.push(self.detection.type_law[ctype]);
        p.state.push(PointState::broken());
        p.opening.push(0.0);
        p.slip.push(0.0);
        p.sigma.push(0.0);
        p.tau.push(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::Search;
    use crate::lab::LabSetup;

    /// The grid of the cells loose grains reach finds every touch the whole grid finds: the
    /// default specimen with every tenth boundary sawn through (about half its grains
    /// loose), cut into bands two grains high, every other band slid sideways by 0.6 of a
    /// grain and pressed down by 0.02.
    #[test]
    fn the_loose_grains_cells_hold_every_touch_of_a_loose_grain() {
        let setup = LabSetup::default();
        let mut model = setup.model(setup.rectangle());
        for c in (0..model.contacts.len()).step_by(10) {
            model.cut(c);
        }
        let d = model.specimen.spec.grain_size;
        let mut q = vec![0.0; model.mesh.dof_count()];
        for (g, nodes) in model.mesh.grain_nodes.iter().enumerate() {
            let band = (model.specimen.grains[g].centroid.y / (2.0 * d)).floor() as i64;
            if band.rem_euclid(2) == 1 {
                for n in nodes.clone() {
                    q[2 * n] = 0.6 * d;
                    q[2 * n + 1] = -0.02 * d;
                }
            }
        }
        let key = |search| {
            model
                .touches(&q, search)
                .iter()
                .map(|t| (t.node, t.b, t.face, t.depth.to_bits()))
                .collect::<Vec<_>>()
        };
        let whole = key(Search::LooseWholeGrid);
        assert!(whole.len() > 10, "{} touches", whole.len());
        assert_eq!(key(Search::Loose), whole);
        assert!(key(Search::Everyone).len() > whole.len());
    }
}
