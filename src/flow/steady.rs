//! Steady flow through the joint network: cubic law per pipe, fixed pressures on some domains,
//! no flow elsewhere, one sparse symmetric positive-definite solve (faer's Cholesky with its
//! fill-reducing ordering).

use super::network::FlowNetwork;
use crate::model::Model;
use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};

/// Hydraulic properties of the joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hydraulics {
    /// Initial hydraulic aperture a0 (m), the paper's calibrated 0.2 µm.
    pub initial_aperture: f64,
    /// Residual aperture ares (m), the paper's 0.05 µm: joints never close below it.
    pub residual_aperture: f64,
    /// Water viscosity at 25 °C (Pa·s); the paper's 0.0001 is a typo. Steady k does not
    /// depend on it.
    pub viscosity: f64,
    /// Largest hydraulic aperture (m). Joints opened wider belong to loose fragments; the cap
    /// keeps the conductance contrast (a³) within what a double-precision solve resolves.
    pub max_aperture: f64,
}

impl Default for Hydraulics {
    fn default() -> Self {
        Self {
            initial_aperture: 0.2e-6,
            residual_aperture: 0.05e-6,
            viscosity: 8.9e-4,
            max_aperture: 50e-6,
        }
    }
}

/// Per contact, the mean over its points of the normal displacement the bond takes (the
/// total opening less the open microcracks' closure) and of the microcracks'
/// remaining void.
struct ContactMeans {
    bond_opening: Vec<f64>,
    crack_void: Vec<f64>,
}

fn contact_means(model: &Model) -> ContactMeans {
    let n = model.contacts.len();
    let mut m = ContactMeans {
        bond_opening: vec![0.0; n],
        crack_void: vec![0.0; n],
    };
    let mut count = vec![0u32; n];
    let p = &model.points;
    for (k, &c) in p.contact.iter().enumerate() {
        let (c, law) = (c as usize, &model.laws[p.law[k] as usize]);
        // The microcracks close under the normal spring's compression, which shear
        // dilation has moved by the opening it gave.
        let void = law.crack_void(p.opening[k] - p.state[k].dilation);
        m.bond_opening[c] += p.opening[k] + law.crack_opening() - void;
        m.crack_void[c] += void;
        count[c] += 1;
    }
    for (c, &k) in count.iter().enumerate() {
        let k = k.max(1) as f64;
        m.bond_opening[c] /= k;
        m.crack_void[c] /= k;
    }
    m
}

/// Hydraulic aperture of every pipe, a = max(ares, a0 + u) (at most `max_aperture`), from
/// its contact's mean normal opening u at the last force evaluation (closure negative; shear
/// dilation opens broken contacts mechanically, so u includes it). The open microcracks of
/// crack closure are thin, dead-end voids: they store fluid ([`joint_volume`]) but do not
/// carry the flow, so u here is the bond's share.
pub fn apertures(net: &FlowNetwork, model: &Model, h: &Hydraulics) -> Vec<f64> {
    apertures_of(net, h, &contact_means(model))
}

fn apertures_of(net: &FlowNetwork, h: &Hydraulics, m: &ContactMeans) -> Vec<f64> {
    net.pipes
        .iter()
        .map(|p| {
            (h.initial_aperture + m.bond_opening[p.contact])
                .clamp(h.residual_aperture, h.max_aperture)
        })
        .collect()
}

/// Fluid volume of the joints per unit thickness (m²): the pipes' apertures and the open
/// microcracks' void along them.
pub fn joint_volume(net: &FlowNetwork, model: &Model, h: &Hydraulics) -> f64 {
    let m = contact_means(model);
    net.pipes
        .iter()
        .zip(apertures_of(net, h, &m))
        .map(|(p, a)| (a + m.crack_void[p.contact]) * p.length)
        .sum()
}

/// Cubic-law conductance of a joint of aperture `a` and length `length`, per unit thickness:
/// q = a³/(12 μ) · ΔP / L.
pub fn conductance(a: f64, length: f64, viscosity: f64) -> f64 {
    a * a * a / (12.0 * viscosity * length)
}

/// A solved steady state.
#[derive(Clone, Debug)]
pub struct SteadyFlow {
    /// Pressure of every node (Pa); NaN for nodes not connected to any fixed node.
    pub pressure: Vec<f64>,
    /// Net flow out of the network at each fixed node, in the order given (m²/s per m).
    pub boundary_flow: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum FlowError {
    #[error("no node has a fixed pressure")]
    NoBoundary,
    #[error("the flow matrix is not positive definite: {0}")]
    Factorisation(String),
}

/// Steady flow with `fixed` (node, pressure) pairs and the pipes' `apertures`.
pub fn solve(
    net: &FlowNetwork,
    apertures: &[f64],
    viscosity: f64,
    fixed: &[(usize, f64)],
) -> Result<SteadyFlow, FlowError> {
    if fixed.is_empty() {
        return Err(FlowError::NoBoundary);
    }
    let n = net.nodes.len();
    let mut fixed_p = vec![f64::NAN; n];
    for &(i, p) in fixed {
        fixed_p[i] = p;
    }
    let cond: Vec<f64> = net
        .pipes
        .iter()
        .zip(apertures)
        .map(|(p, &a)| conductance(a, p.length, viscosity))
        .collect();
    let (index, unknowns) = number_unknowns(net, &fixed_p, fixed);
    let mut pressure = fixed_p.clone();
    if unknowns > 0 {
        let x = solve_unknowns(net, &cond, &fixed_p, &index, unknowns)?;
        for i in 0..n {
            if index[i] != usize::MAX {
                pressure[i] = x[index[i]];
            }
        }
    }
    // Net outflow at each fixed node: Σ C·(P_node − P_neighbour).
    let mut out = vec![0.0; n];
    for (k, p) in net.pipes.iter().enumerate() {
        if pressure[p.a].is_nan() || pressure[p.b].is_nan() {
            continue;
        }
        let q = cond[k] * (pressure[p.a] - pressure[p.b]);
        out[p.a] += q;
        out[p.b] -= q;
    }
    Ok(SteadyFlow {
        pressure,
        boundary_flow: fixed.iter().map(|&(i, _)| out[i]).collect(),
    })
}

/// Each free node connected to a fixed one gets an unknown's number (isolated clusters carry
/// no flow; their nodes keep `usize::MAX`): (numbers, how many).
fn number_unknowns(
    net: &FlowNetwork,
    fixed_p: &[f64],
    fixed: &[(usize, f64)],
) -> (Vec<usize>, usize) {
    let n = net.nodes.len();
    let mut adjacency = vec![Vec::new(); n];
    for (k, p) in net.pipes.iter().enumerate() {
        adjacency[p.a].push(k);
        adjacency[p.b].push(k);
    }
    let mut reached = vec![false; n];
    let mut stack: Vec<usize> = fixed.iter().map(|f| f.0).collect();
    while let Some(i) = stack.pop() {
        if std::mem::replace(&mut reached[i], true) {
            continue;
        }
        for &k in &adjacency[i] {
            let p = &net.pipes[k];
            stack.push(if p.a == i { p.b } else { p.a });
        }
    }
    let mut index = vec![usize::MAX; n];
    let mut unknowns = 0;
    for i in 0..n {
        if reached[i] && fixed_p[i].is_nan() {
            index[i] = unknowns;
            unknowns += 1;
        }
    }
    (index, unknowns)
}

/// The unknown pressures: the pipes' conductances assembled into a sparse symmetric system
/// (lower triangle), the fixed pressures on its right-hand side, solved by Cholesky.
fn solve_unknowns(
    net: &FlowNetwork,
    cond: &[f64],
    fixed_p: &[f64],
    index: &[usize],
    unknowns: usize,
) -> Result<Col<f64>, FlowError> {
    let mut triplets = Vec::with_capacity(4 * net.pipes.len());
    let mut rhs = Col::<f64>::zeros(unknowns);
    for (k, p) in net.pipes.iter().enumerate() {
        let c = cond[k];
        let (ia, ib) = (index[p.a], index[p.b]);
        match (ia != usize::MAX, ib != usize::MAX) {
            (true, true) => {
                triplets.push(Triplet::new(ia, ia, c));
                triplets.push(Triplet::new(ib, ib, c));
                triplets.push(Triplet::new(ia.max(ib), ia.min(ib), -c));
            }
            (true, false) if !fixed_p[p.b].is_nan() => {
                triplets.push(Triplet::new(ia, ia, c));
                rhs[ia] += c * fixed_p[p.b];
            }
            (false, true) if !fixed_p[p.a].is_nan() => {
                triplets.push(Triplet::new(ib, ib, c));
                rhs[ib] += c * fixed_p[p.a];
            }
            _ => {}
        }
    }
    // The lower triangle is all the factorisation reads.
    let matrix = SparseColMat::<usize, f64>::try_new_from_triplets(unknowns, unknowns, &triplets)
        .map_err(|e| FlowError::Factorisation(format!("{e:?}")))?;
    let llt = matrix
        .sp_cholesky(faer::Side::Lower)
        .map_err(|e| FlowError::Factorisation(format!("{e:?}")))?;
    Ok(llt.solve(&rhs))
}
