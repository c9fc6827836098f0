//! How the grains' nodes move: freely (zoned grains, UDEC's deformable blocks) or as one
//! uniform-strain body per grain, the coarse option.
//!
//! Forces are always evaluated on the nodes (contacts, zones, platens); a uniform-strain
//! grain is its nodes constrained to the linear field of six degrees of freedom per grain,
//! (ux, uy, θ, εxx, εyy, γxy): a node at offset d from the centroid moves by
//! u = (ux − θ·dy + εxx·dx + ½γ·dy, uy + θ·dx + ½γ·dx + εyy·dy). The solver integrates those
//! six, and the nodal forces reach them through the transpose of that map. Its zones then
//! all carry the grain's strain, so their sum is the grain's elasticity A·D·ε exactly: one
//! simulator, two kinematics.

use super::mesh::{Mesh, NODE_DOF};
use crate::specimen::geometry::Vec2;
use crate::specimen::Specimen;
use std::ops::Range;

/// Degrees of freedom of a uniform-strain grain.
pub const GRAIN_DOF: usize = 6;

#[derive(Clone, Debug)]
pub enum Kinematics {
    /// Every node free: the degrees of freedom are the nodal displacements.
    Zoned,
    /// Every grain's nodes on its linear field.
    UniformStrain {
        /// Per node: its offset from its grain's centroid.
        offset: Vec<Vec2>,
        /// Per grain: its nodes, contiguous and in order ([`Mesh::grain_nodes`]).
        nodes: Vec<Range<usize>>,
    },
}

impl Kinematics {
    pub fn uniform_strain(specimen: &Specimen, mesh: &Mesh) -> Kinematics {
        let mut offset = vec![Vec2::default(); mesh.nodes.len()];
        for (g, range) in mesh.grain_nodes.iter().enumerate() {
            for n in range.clone() {
                offset[n] = mesh.nodes[n] - specimen.grains[g].centroid;
            }
        }
        Kinematics::UniformStrain {
            offset,
            nodes: mesh.grain_nodes.clone(),
        }
    }

    pub fn is_uniform_strain(&self) -> bool {
        matches!(self, Kinematics::UniformStrain { .. })
    }

    pub fn dof_count(&self, mesh: &Mesh) -> usize {
        match self {
            Kinematics::Zoned => mesh.dof_count(),
            Kinematics::UniformStrain { .. } => GRAIN_DOF * mesh.grain_nodes.len(),
        }
    }

    /// The degrees of freedom of grain `g`.
    pub fn grain_dofs(&self, mesh: &Mesh, g: usize) -> Range<usize> {
        match self {
            Kinematics::Zoned => mesh.grain_dofs(g),
            Kinematics::UniformStrain { .. } => GRAIN_DOF * g..GRAIN_DOF * (g + 1),
        }
    }

    /// For each degree of freedom of grain `g`, its value in a rigid translation (ux, uy).
    pub fn translation(&self, mesh: &Mesh, g: usize, ux: f64, uy: f64) -> Vec<(usize, f64)> {
        let dofs = self.grain_dofs(mesh, g);
        let start = dofs.start;
        dofs.map(|i| {
            let value = match (self, (i - start) % NODE_DOF, i - start) {
                (Kinematics::UniformStrain { .. }, _, k) if k >= NODE_DOF => 0.0,
                (_, 0, _) => ux,
                _ => uy,
            };
            (i, value)
        })
        .collect()
    }

    /// Which translation a degree of freedom moves (0: x, 1: y), if it is one: the rows whose
    /// sum over a grain is the net force on it.
    pub fn translation_axis(&self, dof: usize) -> Option<usize> {
        match self {
            Kinematics::Zoned => Some(dof % NODE_DOF),
            Kinematics::UniformStrain { .. } => (dof % GRAIN_DOF < 2).then_some(dof % GRAIN_DOF),
        }
    }

    /// The nodal displacements `u` of the degrees of freedom `q`.
    pub fn expand(&self, q: &[f64], u: &mut [f64]) {
        match self {
            Kinematics::Zoned => u.copy_from_slice(q),
            Kinematics::UniformStrain { offset, nodes, .. } => {
                for (g, range) in nodes.iter().enumerate() {
                    let q = &q[g * GRAIN_DOF..(g + 1) * GRAIN_DOF];
                    let half_gamma = 0.5 * q[5];
                    for n in range.clone() {
                        let d = offset[n];
                        u[n * NODE_DOF] = q[0] - q[2] * d.y + q[3] * d.x + half_gamma * d.y;
                        u[n * NODE_DOF + 1] = q[1] + q[2] * d.x + half_gamma * d.x + q[4] * d.y;
                    }
                }
            }
        }
    }

    /// The generalised forces `f` of the nodal forces `fu` (the transpose of
    /// [`Kinematics::expand`]).
    pub fn restrict(&self, fu: &[f64], f: &mut [f64]) {
        match self {
            Kinematics::Zoned => f.copy_from_slice(fu),
            Kinematics::UniformStrain { offset, nodes, .. } => {
                // Summed grain by grain in a register, not in `f`: adding a node's share to the
                // entries the last node just wrote waits on that store every time.
                for (g, range) in nodes.iter().enumerate() {
                    let mut sum = [0.0; GRAIN_DOF];
                    for n in range.clone() {
                        let force = Vec2::new(fu[n * NODE_DOF], fu[n * NODE_DOF + 1]);
                        add_grain_force(&mut sum, offset[n], force);
                    }
                    f[g * GRAIN_DOF..(g + 1) * GRAIN_DOF].copy_from_slice(&sum);
                }
            }
        }
    }

    /// The rank-1 stiffness piece k·g·gᵀ over nodal degrees of freedom `dofs`, as the one
    /// over the degrees of freedom it constrains them to: (dofs, g) mapped through the
    /// transpose of the expansion, entries of one grain summed, handed to `visit`. On the
    /// stack: the masses visit every piece three times whenever contacts are made.
    pub fn restrict_row(&self, dofs: &[usize], g: &[f64], visit: impl FnOnce(&[usize], &[f64])) {
        match self {
            Kinematics::Zoned => visit(dofs, g),
            Kinematics::UniformStrain { offset, nodes } => {
                // A piece spans at most four nodes (a contact point's two faces), so four
                // grains.
                const MOST: usize = 4 * GRAIN_DOF;
                debug_assert!(
                    dofs.len() <= 4 * NODE_DOF,
                    "a piece over more than four nodes"
                );
                let (mut out_dofs, mut out_g) = ([0usize; MOST], [0.0; MOST]);
                let mut len = 0;
                for (&i, &gi) in dofs.iter().zip(g) {
                    let n = i / NODE_DOF;
                    // The grain whose contiguous range holds node n.
                    let start = nodes.partition_point(|r| r.end <= n) * GRAIN_DOF;
                    let dir = if i % NODE_DOF == 0 {
                        Vec2::new(gi, 0.0)
                    } else {
                        Vec2::new(0.0, gi)
                    };
                    let mut row = [0.0; GRAIN_DOF];
                    add_grain_force(&mut row, offset[n], dir);
                    let at = match out_dofs[..len].iter().position(|&d| d == start) {
                        Some(k) => k,
                        None => {
                            for (k, d) in (start..start + GRAIN_DOF).enumerate() {
                                out_dofs[len + k] = d;
                            }
                            len += GRAIN_DOF;
                            len - GRAIN_DOF
                        }
                    };
                    for (k, r) in row.iter().enumerate() {
                        out_g[at + k] += r;
                    }
                }
                visit(&out_dofs[..len], &out_g[..len])
            }
        }
    }
}

/// Adds the generalised force of a point force at offset `d` to a grain's six entries.
#[inline]
fn add_grain_force(f: &mut [f64], d: Vec2, force: Vec2) {
    f[0] += force.x;
    f[1] += force.y;
    f[2] += d.x * force.y - d.y * force.x;
    f[3] += d.x * force.x;
    f[4] += d.y * force.y;
    f[5] += 0.5 * (d.y * force.x + d.x * force.y);
}
