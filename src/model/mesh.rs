//! Zoned grains: every grain meshed into constant-strain triangles (zones) that share nodes
//! inside it, as UDEC's deformable blocks are. A grain bends, wedges and strains unevenly
//! around a crack; neighbouring grains have nodes of their own, joined only by contacts.
//!
//! The mesh of a grain is its fan from the centroid (one zone per side), each fan triangle
//! divided into `divisions²` similar ones: a side of the grain is then `divisions` zone faces,
//! each bounded by two nodes. A point on a grain's boundary moves as the linear
//! interpolation of the two nodes of its face ([`Anchor`]).

use crate::specimen::geometry::Vec2;
use crate::specimen::Specimen;
use std::collections::HashMap;
use std::ops::Range;

/// Degrees of freedom per node: its displacement (ux, uy).
pub const NODE_DOF: usize = 2;

/// Zone faces per grain side by default; 0 is the coarse option, uniform-strain grains
/// ([`super::kinematics`]). Zoned grains cost 1.8 (one face per side) to 6 times (two) as
/// much per UCS test and load less quasi-statically at the default rate
/// (docs/results/2026-12-18-v0.4.0.md).
pub const DEFAULT_DIVISIONS: usize = 0;

/// The finest mesh accepted: 4² zones per fan triangle, ~100 per grain.
pub const MAX_DIVISIONS: usize = 4;

/// Polygon vertices closer than this fraction of the grain size are one node: the
/// tessellation's near-four-fold junctions would otherwise leave slivers of a zone whose
/// stiffness across dwarfs the grain's.
const MERGE_FRACTION: f64 = 0.02;

/// A point on a grain's boundary: displacement (1 − t)·u(n0) + t·u(n1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    pub n0: u32,
    pub n1: u32,
    pub t: f64,
}

impl Anchor {
    /// The boundary point at node `n` itself.
    pub fn at_node(n: u32) -> Self {
        Self {
            n0: n,
            n1: n,
            t: 0.0,
        }
    }

    /// Current position of the point under nodal displacements `q`.
    #[inline]
    pub fn position(&self, mesh: &Mesh, q: &[f64]) -> Vec2 {
        let (a, b) = (mesh.position(self.n0, q), mesh.position(self.n1, q));
        a + (b - a) * self.t
    }

    #[inline]
    pub fn displacement(&self, q: &[f64]) -> Vec2 {
        let (a, b) = (self.n0 as usize * NODE_DOF, self.n1 as usize * NODE_DOF);
        let s = 1.0 - self.t;
        Vec2::new(s * q[a] + self.t * q[b], s * q[a + 1] + self.t * q[b + 1])
    }

    /// Adds a point force applied here to the nodal forces `f` (the transpose of
    /// [`Anchor::displacement`]).
    #[inline]
    pub fn add_force(&self, f: &mut [f64], force: Vec2) {
        let (a, b) = (self.n0 as usize * NODE_DOF, self.n1 as usize * NODE_DOF);
        let s = 1.0 - self.t;
        f[a] += s * force.x;
        f[a + 1] += s * force.y;
        f[b] += self.t * force.x;
        f[b + 1] += self.t * force.y;
    }

    /// The degrees of freedom and the row ∂(u·dir)/∂q of this point.
    pub fn gradient(&self, dir: Vec2) -> ([usize; 4], [f64; 4]) {
        let (a, b) = (self.n0 as usize * NODE_DOF, self.n1 as usize * NODE_DOF);
        let s = 1.0 - self.t;
        (
            [a, a + 1, b, b + 1],
            [s * dir.x, s * dir.y, self.t * dir.x, self.t * dir.y],
        )
    }
}

/// The zones of every grain, structure of arrays for the hot loop.
#[derive(Clone, Debug, Default)]
pub struct Zones {
    pub nodes: Vec<[u32; 3]>,
    pub grain: Vec<u32>,
    pub area: Vec<f64>,
    /// Shape-function gradients (∂N/∂x, ∂N/∂y) of the three nodes: ε = Σ B·u.
    pub gradients: Vec<[Vec2; 3]>,
}

impl Zones {
    /// Strain (εxx, εyy, γxy) of zone `z` for nodal displacements `q`.
    #[inline]
    pub fn strain(&self, z: usize, q: &[f64]) -> [f64; 3] {
        let mut e = [0.0; 3];
        for (&n, b) in self.nodes[z].iter().zip(&self.gradients[z]) {
            let (ux, uy) = (q[n as usize * NODE_DOF], q[n as usize * NODE_DOF + 1]);
            e[0] += b.x * ux;
            e[1] += b.y * uy;
            e[2] += b.y * ux + b.x * uy;
        }
        e
    }
}

/// Nodes and zones of a specimen's grains, and each grain's boundary as a loop of faces.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Zone faces per grain side.
    pub divisions: usize,
    /// Reference positions.
    pub nodes: Vec<Vec2>,
    /// The nodes of grain g are `grain_nodes[g]`, contiguous.
    pub grain_nodes: Vec<Range<usize>>,
    pub zones: Zones,
    /// The zones of grain g are `grain_zones[g]`, contiguous.
    pub grain_zones: Vec<Range<usize>>,
    /// Per grain, its boundary faces counter-clockwise as node pairs.
    faces: Vec<Vec<[u32; 2]>>,
}

/// A node of one grain's lattice: the centroid, a point of spoke k at lattice step i, or a
/// point inside (or on the outer side of) fan triangle k at lattice coordinates (i, j).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
enum LatticeNode {
    Centroid,
    Spoke(usize, usize),
    Inside(usize, usize, usize),
}

impl Mesh {
    pub fn new(specimen: &Specimen, divisions: usize) -> Mesh {
        let d = divisions.max(1);
        let merge = MERGE_FRACTION * specimen.spec.grain_size;
        let mut mesh = Mesh {
            divisions: d,
            nodes: Vec::new(),
            grain_nodes: Vec::new(),
            zones: Zones::default(),
            grain_zones: Vec::new(),
            faces: Vec::new(),
        };
        for (g, grain) in specimen.grains.iter().enumerate() {
            let corners = merged_corners(&grain.polygon, merge);
            let m = corners.len();
            let c = grain.centroid;
            let first_node = mesh.nodes.len();
            let first_zone = mesh.zones.nodes.len();
            let mut index: HashMap<LatticeNode, u32> = HashMap::new();
            // Lattice point (i, j) of fan triangle k: c + (v_k − c)·i/d + (v_k+1 − c)·j/d.
            let mut node = |mesh: &mut Mesh, k: usize, i: usize, j: usize| -> u32 {
                let key = match (i, j) {
                    (0, 0) => LatticeNode::Centroid,
                    (i, 0) => LatticeNode::Spoke(k, i),
                    (0, j) => LatticeNode::Spoke((k + 1) % m, j),
                    (i, j) => LatticeNode::Inside(k, i, j),
                };
                *index.entry(key).or_insert_with(|| {
                    let (v0, v1) = (corners[k] - c, corners[(k + 1) % m] - c);
                    let x = c + v0 * (i as f64 / d as f64) + v1 * (j as f64 / d as f64);
                    mesh.nodes.push(x);
                    (mesh.nodes.len() - 1) as u32
                })
            };
            let mut faces = Vec::with_capacity(m * d);
            for k in 0..m {
                for i in 0..d {
                    for j in 0..d - i {
                        let up = [
                            node(&mut mesh, k, i, j),
                            node(&mut mesh, k, i + 1, j),
                            node(&mut mesh, k, i, j + 1),
                        ];
                        mesh.push_zone(g, up);
                        if i + j + 1 < d {
                            let down = [
                                node(&mut mesh, k, i + 1, j),
                                node(&mut mesh, k, i + 1, j + 1),
                                node(&mut mesh, k, i, j + 1),
                            ];
                            mesh.push_zone(g, down);
                        }
                    }
                }
                // The side from v_k to v_k+1: lattice points (d − s, s).
                for s in 0..d {
                    faces.push([
                        node(&mut mesh, k, d - s, s),
                        node(&mut mesh, k, d - s - 1, s + 1),
                    ]);
                }
            }
            mesh.grain_nodes.push(first_node..mesh.nodes.len());
            mesh.grain_zones.push(first_zone..mesh.zones.nodes.len());
            mesh.faces.push(faces);
        }
        mesh
    }

    fn push_zone(&mut self, grain: usize, nodes: [u32; 3]) {
        let x = nodes.map(|n| self.nodes[n as usize]);
        let twice_area = (x[1] - x[0]).cross(x[2] - x[0]);
        // ∂N_i/∂x = (y_j − y_k)/2A, ∂N_i/∂y = (x_k − x_j)/2A over the cyclic (i, j, k).
        let gradients = std::array::from_fn(|i| {
            let (xj, xk) = (x[(i + 1) % 3], x[(i + 2) % 3]);
            Vec2::new((xj.y - xk.y) / twice_area, (xk.x - xj.x) / twice_area)
        });
        self.zones.nodes.push(nodes);
        self.zones.grain.push(grain as u32);
        self.zones.area.push(0.5 * twice_area);
        self.zones.gradients.push(gradients);
    }

    pub fn dof_count(&self) -> usize {
        NODE_DOF * self.nodes.len()
    }

    /// The degrees of freedom of grain `g`'s nodes.
    pub fn grain_dofs(&self, g: usize) -> Range<usize> {
        let r = &self.grain_nodes[g];
        NODE_DOF * r.start..NODE_DOF * r.end
    }

    /// The point `x` of grain `g`'s boundary on the face nearest to it.
    pub fn anchor(&self, g: usize, x: Vec2) -> Anchor {
        self.anchor_on_face(g, x).1
    }

    /// [`Mesh::anchor`] and the index of its face in [`Mesh::faces`].
    pub fn anchor_on_face(&self, g: usize, x: Vec2) -> (usize, Anchor) {
        let mut best = (f64::MAX, 0, Anchor::at_node(0));
        for (i, &[n0, n1]) in self.faces[g].iter().enumerate() {
            let (a, b) = (self.nodes[n0 as usize], self.nodes[n1 as usize]);
            let along = b - a;
            let t = ((x - a).dot(along) / along.dot(along)).clamp(0.0, 1.0);
            let dist = (a + along * t - x).norm();
            if dist < best.0 {
                best = (dist, i, Anchor { n0, n1, t });
            }
        }
        (best.1, best.2)
    }

    /// Current position of node `n` under nodal displacements `q`.
    #[inline]
    pub fn position(&self, n: u32, q: &[f64]) -> Vec2 {
        let o = n as usize * NODE_DOF;
        self.nodes[n as usize] + Vec2::new(q[o], q[o + 1])
    }

    /// The boundary faces of grain `g` as reference-position node pairs, counter-clockwise.
    pub fn faces(&self, g: usize) -> &[[u32; 2]] {
        &self.faces[g]
    }
}

/// The polygon's corners with those closer than `merge` to the last kept one dropped.
fn merged_corners(polygon: &[Vec2], merge: f64) -> Vec<Vec2> {
    let mut kept: Vec<Vec2> = Vec::with_capacity(polygon.len());
    for &p in polygon {
        if kept.last().is_none_or(|&q| (p - q).norm() >= merge) {
            kept.push(p);
        }
    }
    while kept.len() > 3 && (kept[0] - kept[kept.len() - 1]).norm() < merge {
        kept.pop();
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::specimen::{Shape, SpecimenSpec};

    fn specimen() -> Specimen {
        Specimen::build(&SpecimenSpec {
            shape: Shape::Rectangle {
                width: 0.02,
                height: 0.03,
            },
            grain_size: 0.004,
            seed: 3,
            lloyd_iterations: 5,
            mineral: None,
        })
    }

    #[test]
    fn zones_tile_every_grain_counter_clockwise() {
        let s = specimen();
        for d in 1..=3 {
            let mesh = Mesh::new(&s, d);
            for (g, grain) in s.grains.iter().enumerate() {
                let zones = mesh.grain_zones[g].clone();
                assert!(zones.clone().all(|z| mesh.zones.area[z] > 0.0));
                let area: f64 = zones.map(|z| mesh.zones.area[z]).sum();
                assert!((area / grain.area - 1.0).abs() < 0.02, "grain {g}, d = {d}");
                // Every face's nodes belong to the grain and the faces close a loop.
                let faces = mesh.faces(g);
                for (k, f) in faces.iter().enumerate() {
                    assert_eq!(f[1], faces[(k + 1) % faces.len()][0]);
                    assert!(mesh.grain_nodes[g].contains(&(f[0] as usize)));
                }
            }
        }
    }

    #[test]
    fn an_anchor_interpolates_its_face() {
        let s = specimen();
        let mesh = Mesh::new(&s, 2);
        let [n0, n1] = mesh.faces(0)[1];
        let (a, b) = (mesh.nodes[n0 as usize], mesh.nodes[n1 as usize]);
        let anchor = mesh.anchor(0, a + (b - a) * 0.3);
        assert_eq!((anchor.n0, anchor.n1), (n0, n1));
        assert!((anchor.t - 0.3).abs() < 1e-12);
        let mut q = vec![0.0; mesh.dof_count()];
        q[n0 as usize * 2] = 1.0;
        q[n1 as usize * 2 + 1] = 2.0;
        let u = anchor.displacement(&q);
        assert!((u.x - 0.7).abs() < 1e-12 && (u.y - 0.6).abs() < 1e-12);
    }
}
