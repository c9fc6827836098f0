//! The grain-boundary flow network: domains (nodes) at the junctions of grain edges, pipes
//! along the shared edges (docs/reference/physics.md §3). Fluid lives in the joints only, so the specimen's
//! outline carries no pipe.

use crate::model::Model;
use crate::specimen::geometry::Vec2;
use std::collections::HashMap;

/// Junctions closer than this fraction of the grain size are one domain: the short edges that
/// carry no contact (see `specimen`) collapse into their junction, so the network stays
/// connected through them.
const WELD_FRACTION: f64 = 0.1;

/// A pipe along the joint of one contact.
#[derive(Clone, Copy, Debug)]
pub struct Pipe {
    pub a: usize,
    pub b: usize,
    pub contact: usize,
    /// Length of the joint between the two domains (m).
    pub length: f64,
}

/// Domains and pipes of a model's joints.
#[derive(Clone, Debug)]
pub struct FlowNetwork {
    pub nodes: Vec<Vec2>,
    pub pipes: Vec<Pipe>,
}

impl FlowNetwork {
    pub fn new(model: &Model) -> Self {
        let tol = WELD_FRACTION * model.specimen.spec.grain_size;
        let mut weld = Weld::new(tol);
        let mut pipes = Vec::with_capacity(model.contacts.len());
        for (c, contact) in model.contacts.iter().enumerate() {
            let (a, b) = (weld.node(contact.p0), weld.node(contact.p1));
            if a != b {
                pipes.push(Pipe {
                    a,
                    b,
                    contact: c,
                    length: (contact.p1 - contact.p0).norm(),
                });
            }
        }
        Self {
            nodes: weld.nodes,
            pipes,
        }
    }

    /// Nodes with `select(position)`, e.g. those on one face of the specimen.
    pub fn nodes_where(&self, select: impl Fn(Vec2) -> bool) -> Vec<usize> {
        (0..self.nodes.len())
            .filter(|&i| select(self.nodes[i]))
            .collect()
    }
}

/// Merges points closer than a tolerance into numbered nodes, in order of first appearance.
struct Weld {
    tol: f64,
    nodes: Vec<Vec2>,
    grid: HashMap<(i64, i64), Vec<usize>>,
}

impl Weld {
    fn new(tol: f64) -> Self {
        Self {
            tol,
            nodes: Vec::new(),
            grid: HashMap::new(),
        }
    }

    fn cell(&self, p: Vec2) -> (i64, i64) {
        (
            (p.x / self.tol).floor() as i64,
            (p.y / self.tol).floor() as i64,
        )
    }

    /// The node at `p`, created if none lies within the tolerance.
    fn node(&mut self, p: Vec2) -> usize {
        let (cx, cy) = self.cell(p);
        let mut best: Option<(f64, usize)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &i in self.grid.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                    let d = (self.nodes[i] - p).norm();
                    if d < self.tol && best.is_none_or(|(bd, bi)| (d, i) < (bd, bi)) {
                        best = Some((d, i));
                    }
                }
            }
        }
        if let Some((_, i)) = best {
            return i;
        }
        self.nodes.push(p);
        let i = self.nodes.len() - 1;
        self.grid.entry((cx, cy)).or_default().push(i);
        i
    }
}
