//! Zoned grains against closed forms: the patch test and a cantilever of grains against beam
//! theory (docs/reference/physics.md §5; the Brazilian disc's centre stress is in elastic.rs).

mod common;

use common::unbreakable;
use gbm_calibrate::lab::LabSetup;
use gbm_calibrate::model::mesh::NODE_DOF;
use gbm_calibrate::model::Model;
use gbm_calibrate::solver::Solver;
use gbm_calibrate::specimen::mineral::Mineral;

fn quartz_bar(width: f64, height: f64, grain_size: f64, divisions: usize) -> Model {
    let mut setup = LabSetup {
        params: unbreakable(),
        rect_width: width,
        rect_height: height,
        grain_size,
        mineral: Some(Mineral::Quartz),
        zone_divisions: divisions,
        ..LabSetup::default()
    };
    setup.params.contact.stiffness_n = 2000.0;
    setup.model(setup.rectangle())
}

/// Nodes on the outline line x = `x` (the specimen is centred on the origin).
fn nodes_at_x(model: &Model, x: f64) -> Vec<usize> {
    (0..model.mesh.nodes.len())
        .filter(|&n| (model.mesh.nodes[n].x - x).abs() < 1e-9)
        .collect()
}

/// Any uniform strain, imposed as its linear displacement field, is reproduced exactly: every
/// zone carries that strain, no contact opens or slips, and every node off the outline is
/// in equilibrium. A mesh that failed it could not converge to the continuum.
#[test]
fn patch_test_any_uniform_strain_is_exact() {
    for divisions in [1, 2, 3] {
        let model = quartz_bar(0.02, 0.03, 0.004, divisions);
        let mut solver = Solver::new(model, vec![], vec![]);
        // u = H·x with εxx = 1e-4, εyy = −3e-5, γxy = 5e-5 and a rotation of 2e-5.
        let h = [[1e-4, 2.5e-5 - 2e-5], [2.5e-5 + 2e-5, -3e-5]];
        for (n, x) in solver.model.mesh.nodes.iter().enumerate() {
            solver.q[n * NODE_DOF] = h[0][0] * x.x + h[0][1] * x.y;
            solver.q[n * NODE_DOF + 1] = h[1][0] * x.x + h[1][1] * x.y;
        }
        solver.compute_forces();
        let m = &solver.model;
        let zones = &m.mesh.zones;
        for z in 0..zones.nodes.len() {
            let e = zones.strain(z, &solver.q);
            for (got, want) in e.iter().zip([1e-4, -3e-5, 5e-5]) {
                assert!((got - want).abs() < 1e-10 * 1e-4, "zone {z}: {e:?}");
            }
        }
        let jump = m.points.opening.iter().chain(&m.points.slip);
        assert!(jump.into_iter().all(|j| j.abs() < 1e-10 * 1e-4 * 0.004));
        // The zones' nodal forces are the consistent loads of the uniform stress σ on each
        // grain's boundary, −½·σ·n·L from each face at each of its nodes, and nothing inside.
        let mut expected = vec![0.0; solver.f.len()];
        for g in 0..m.grain_count() {
            let s = m.elasticity[g].stress([1e-4, -3e-5, 5e-5]);
            for &[n0, n1] in m.mesh.faces(g) {
                let (a, b) = (m.mesh.nodes[n0 as usize], m.mesh.nodes[n1 as usize]);
                // Outward normal times length of a counter-clockwise face.
                let (nx, ny) = (b.y - a.y, a.x - b.x);
                let t = (s[0] * nx + s[2] * ny, s[2] * nx + s[1] * ny);
                for n in [n0, n1] {
                    expected[n as usize * NODE_DOF] -= 0.5 * t.0;
                    expected[n as usize * NODE_DOF + 1] -= 0.5 * t.1;
                }
            }
        }
        // Nodal forces scale as σ·(zone size) = E·ε·d.
        let scale = Mineral::Quartz.data().young * 1e-4 * 0.004;
        for (i, (got, want)) in solver.f.iter().zip(&expected).enumerate() {
            assert!(
                (got - want).abs() < 1e-10 * scale,
                "dof {i}: {got:.6e} vs {want:.6e}, d = {divisions}"
            );
        }
    }
}

/// A column of grains (5:1, four grains deep), clamped at one end and its other end
/// moved sideways, takes the load of a Timoshenko cantilever of the grains' plane-strain
/// modulus: P/δ = 1 / (L³/(3E'I) + L/(κGA)). Two zone faces per grain side: with one
/// (the fan alone) constant-strain zones lock in bending, 6 % stiff at 10:1.
#[test]
fn cantilever_of_grains_follows_beam_theory() {
    let (length, depth) = (0.03, 0.006);
    // The bar lies along x: the rectangle is `length` wide and `depth` high.
    let model = quartz_bar(length, depth, 0.0015, 2);
    let clamp = nodes_at_x(&model, -0.5 * length);
    let tip = nodes_at_x(&model, 0.5 * length);
    assert!(clamp.len() >= 4 && tip.len() >= 4);
    let mut solver = Solver::new(model, vec![], vec![]);
    let deflection = 1e-6;
    for &n in &clamp {
        solver.prescribe(n * NODE_DOF, 0.0);
        solver.prescribe(n * NODE_DOF + 1, 0.0);
    }
    for &n in &tip {
        solver.prescribe(n * NODE_DOF + 1, deflection);
    }
    assert!(solver.relax(1e-6, 200_000), "equilibrium reached");
    solver.compute_forces();
    // The reaction the tip's supports carry: minus the internal force on its nodes.
    let load: f64 = -tip.iter().map(|&n| solver.f[n * NODE_DOF + 1]).sum::<f64>();
    let q = Mineral::Quartz.data();
    let e = q.young / (1.0 - q.poisson * q.poisson);
    let g = q.young / (2.0 * (1.0 + q.poisson));
    let inertia = depth.powi(3) / 12.0;
    let compliance = length.powi(3) / (3.0 * e * inertia) + length / (5.0 / 6.0 * g * depth);
    let beam = deflection / compliance;
    assert!(
        (load / beam - 1.0).abs() < 0.05,
        "tip load {load:.4e} N/m, beam theory {beam:.4e}"
    );
}
