//! Fluid flow in the grain-boundary network (docs/reference/physics.md §3): domains at joint junctions,
//! cubic-law pipes along the joints, apertures that follow the contacts' normal displacement.

pub mod network;
pub mod steady;

use crate::model::Model;
use network::FlowNetwork;
use steady::{apertures, solve, FlowError, Hydraulics};

/// An axial steady-flow measurement across a rectangular specimen of `width` × `height`.
#[derive(Clone, Copy, Debug)]
pub struct Permeability {
    /// kyy = Q·μ·L/(A·ΔP) (m²).
    pub k: f64,
    /// Inflow at the top and outflow at the bottom (m²/s per m of thickness).
    pub inflow: f64,
    pub outflow: f64,
}

/// The steady state of a measurement: pressure per node, and per contact as the mean of its
/// pipe's two ends (what its joint's faces feel); the pipes' hydraulic apertures.
#[derive(Clone, Debug, Default)]
pub struct PressureField {
    pub nodes: Vec<f64>,
    pub joints: Vec<f64>,
    pub apertures: Vec<f64>,
}

/// A permeameter on a rectangle: pressure `dp` on the top face's domains, 0 on the bottom's,
/// impermeable sides (paper Eq. 23).
pub struct Permeameter {
    pub network: FlowNetwork,
    pub hydraulics: Hydraulics,
    fixed: Vec<(usize, f64)>,
    top: usize,
    dp: f64,
    width: f64,
    height: f64,
}

impl Permeameter {
    pub fn new(model: &Model, hydraulics: Hydraulics, dp: f64, width: f64, height: f64) -> Self {
        let network = FlowNetwork::new(model);
        let tol = 1e-9 * height;
        let top = network.nodes_where(|p| p.y > 0.5 * height - tol);
        let bottom = network.nodes_where(|p| p.y < -0.5 * height + tol);
        let mut fixed: Vec<(usize, f64)> = top.iter().map(|&i| (i, dp)).collect();
        fixed.extend(bottom.iter().map(|&i| (i, 0.0)));
        Self {
            network,
            hydraulics,
            fixed,
            top: top.len(),
            dp,
            width,
            height,
        }
    }

    /// Steady axial permeability of the model's current state, and the pressure field.
    pub fn measure(&self, model: &Model) -> Result<(Permeability, PressureField), FlowError> {
        let a = apertures(&self.network, model, &self.hydraulics);
        let flow = solve(&self.network, &a, self.hydraulics.viscosity, &self.fixed)?;
        let inflow: f64 = flow.boundary_flow[..self.top].iter().sum();
        let outflow: f64 = -flow.boundary_flow[self.top..].iter().sum::<f64>();
        let q = 0.5 * (inflow + outflow);
        // Unconnected domains hold no pressure of their own: they take none.
        let at = |i: usize| {
            if flow.pressure[i].is_nan() {
                0.0
            } else {
                flow.pressure[i]
            }
        };
        let mut joints = vec![0.0; model.contacts.len()];
        for p in &self.network.pipes {
            joints[p.contact] = 0.5 * (at(p.a) + at(p.b));
        }
        let field = PressureField {
            nodes: (0..self.network.nodes.len()).map(at).collect(),
            joints,
            apertures: a,
        };
        let k = Permeability {
            k: q * self.hydraulics.viscosity * self.height / (self.width * self.dp),
            inflow,
            outflow,
        };
        Ok((k, field))
    }
}
