//! Grain-boundary faces too short for a contact ([`Specimen::wetted_edges`]): no bond and no
//! stiffness, but the joint fluid there pushes their two grains apart as on any joint.
//! Without them a pore pressure would load each grain on less than its whole boundary, and
//! a pressure equal to the confinement (the unjacketed test) would leave contacts loaded
//! where an assembly of one mineral carries nothing.

use super::mesh::{Anchor, Mesh};
use super::Contact;
use crate::specimen::geometry::Vec2;
use crate::specimen::Specimen;

/// A short face between grains a and b, loaded by its joints' fluid at its midpoint.
#[derive(Clone, Debug)]
pub struct WettedFace {
    a: Anchor,
    b: Anchor,
    /// From a into b.
    normal: Vec2,
    length: f64,
    /// The contacts that meet it at its ends: its fluid is theirs.
    joints: Vec<u32>,
}

/// The wetted faces of `specimen` on `mesh`, each with the contacts at its ends.
pub fn wetted_faces(specimen: &Specimen, mesh: &Mesh, contacts: &[Contact]) -> Vec<WettedFace> {
    let tol = 1e-6 * specimen.spec.grain_size;
    let near = |p: Vec2, q: Vec2| (p - q).norm() < tol;
    specimen
        .wetted_edges
        .iter()
        .map(|e| {
            let mid = (e.p0 + e.p1) * 0.5;
            let joints = contacts
                .iter()
                .enumerate()
                .filter(|(_, c)| [c.p0, c.p1].iter().any(|&p| near(p, e.p0) || near(p, e.p1)))
                .map(|(i, _)| i as u32)
                .collect();
            WettedFace {
                a: mesh.anchor(e.a, mid),
                b: mesh.anchor(e.b, mid),
                normal: e.normal,
                length: (e.p1 - e.p0).norm(),
                joints,
            }
        })
        .collect()
}

impl WettedFace {
    /// Mean pressure of its joints (Pa); those without one (a field not solved there) left
    /// out.
    fn pressure(&self, joint_pressure: &[f64]) -> f64 {
        let (sum, n) = self
            .joints
            .iter()
            .map(|&c| joint_pressure[c as usize])
            .filter(|p| p.is_finite())
            .fold((0.0, 0), |(s, n), p| (s + p, n + 1));
        if n == 0 {
            0.0
        } else {
            sum / n as f64
        }
    }

    /// Adds the push of its fluid on grains a and b to the nodal forces `f`.
    pub fn add_force(&self, joint_pressure: &[f64], f: &mut [f64]) {
        let pore = self.pressure(joint_pressure);
        if pore == 0.0 {
            return;
        }
        let force = self.normal * (-pore * self.length);
        self.a.add_force(f, force);
        self.b.add_force(f, -force);
    }
}
