//! Verification of steady flow in the joint network against closed forms (docs/reference/physics.md §3).

use gbm_calibrate::flow::steady::Hydraulics;
use gbm_calibrate::flow::Permeameter;
use gbm_calibrate::lab::loading::platens;
use gbm_calibrate::lab::LabSetup;
use gbm_calibrate::model::params::MicroParams;
use gbm_calibrate::model::Model;
use gbm_calibrate::solver::Solver;
use gbm_calibrate::specimen::geometry::Vec2;
use gbm_calibrate::specimen::mineral::Mineral;
use gbm_calibrate::specimen::{Shape, Specimen, SpecimenSpec};

fn lattice(nx: usize, ny: usize, spacing: f64) -> Model {
    let (w, h) = (nx as f64 * spacing, ny as f64 * spacing);
    let spec = SpecimenSpec {
        shape: Shape::Rectangle {
            width: w,
            height: h,
        },
        grain_size: spacing,
        seed: 0,
        lloyd_iterations: 0,
        mineral: Some(Mineral::Quartz),
    };
    let seeds: Vec<Vec2> = (0..nx)
        .flat_map(|i| {
            (0..ny).map(move |j| {
                Vec2::new(
                    (i as f64 + 0.5) * spacing - w / 2.0,
                    (j as f64 + 0.5) * spacing - h / 2.0,
                )
            })
        })
        .collect();
    let specimen = Specimen::from_seeds(&spec, &seeds, |a| vec![Mineral::Quartz; a.len()]);
    Model::new(specimen, &MicroParams::default())
}

fn hydraulics(a0: f64) -> Hydraulics {
    Hydraulics {
        initial_aperture: a0,
        ..Hydraulics::default()
    }
}

/// One straight joint between two grains: Q = a³/(12μ)·ΔP/L exactly; twice the aperture,
/// eight times the flow.
#[test]
fn single_joint_follows_the_cubic_law() {
    let model = lattice(2, 1, 0.002);
    assert_eq!(model.contacts.len(), 1);
    let (dp, a0, length) = (5e6, 0.2e-6, 0.002);
    let h = hydraulics(a0);
    let m = Permeameter::new(&model, h, dp, 0.004, 0.002)
        .measure(&model)
        .unwrap()
        .0;
    let cubic = a0.powi(3) / (12.0 * h.viscosity) * dp / length;
    assert!(
        (m.inflow / cubic - 1.0).abs() < 1e-12,
        "{} vs {cubic}",
        m.inflow
    );
    let twice = Permeameter::new(&model, hydraulics(2.0 * a0), dp, 0.004, 0.002)
        .measure(&model)
        .unwrap()
        .0;
    assert!((twice.inflow / m.inflow - 8.0).abs() < 1e-10);
}

/// A square lattice of identical joints: the nx − 1 interior vertical joints carry all the
/// flow, k = (nx − 1)·a³/(12·W).
#[test]
fn regular_network_matches_its_closed_form() {
    let (nx, ny, s, a0) = (6, 10, 0.001, 0.3e-6);
    let model = lattice(nx, ny, s);
    let w = nx as f64 * s;
    let m = Permeameter::new(&model, hydraulics(a0), 1e6, w, ny as f64 * s)
        .measure(&model)
        .unwrap()
        .0;
    let closed = (nx - 1) as f64 * a0.powi(3) / (12.0 * w);
    assert!(
        (m.k / closed - 1.0).abs() < 1e-9,
        "k {:.6e} vs {closed:.6e}",
        m.k
    );
}

/// Inflow equals outflow to solver precision on a loaded, heterogeneous specimen, and the
/// intact permeability has the cubic-law order a0³/(12·s) of docs/reference/ldb-granite.md §4.1.
#[test]
fn mass_balance_and_intact_order_of_magnitude() {
    let setup = LabSetup::default();
    let model = setup.model(setup.rectangle());
    let (w, h) = (setup.rect_width, setup.rect_height);
    let meter = Permeameter::new(&model, Hydraulics::default(), 5e6, w, h);
    let intact = meter.measure(&model).unwrap().0;
    assert!((intact.inflow - intact.outflow).abs() < 1e-9 * intact.inflow);
    assert!(intact.k > 1e-20 && intact.k < 1e-18, "k0 {:.3e}", intact.k);

    let platens = platens(&model);
    let mut solver = Solver::new(model, platens, vec![]);
    for _ in 0..20 {
        for p in &mut solver.platens {
            p.advance += 0.5 * 5e-5 * h;
        }
        solver.relax(1e-4, 2_000);
    }
    let loaded = meter.measure(&solver.model).unwrap().0;
    assert!((loaded.inflow - loaded.outflow).abs() < 1e-9 * loaded.inflow);
    // Axial load closes the horizontal joints more than the vertical ones: k falls.
    assert!(
        loaded.k < intact.k,
        "{:.3e} then {:.3e}",
        intact.k,
        loaded.k
    );
}

/// With the paper's apertures (a0 = 0.2 µm, ares = 0.05 µm) the axial permeability of a
/// biaxial test at σ3 = 10 MPa shows the paper's three stages: a fall before CI (joints
/// close), a plateau between CI and CD (isolated cracks), and a rise of orders of magnitude
/// past CD (cracks connect).
#[test]
fn permeability_under_load_has_three_stages() {
    use gbm_calibrate::lab::{self, Conditions, TestKind};
    let setup = LabSetup::default();
    let cond = Conditions {
        sigma3: vec![10e6],
        dp: Some(5e6),
        pore_pressure: 0.0,
    };
    let out = lab::run(TestKind::Permeability, &setup, &cond);
    let p = &out.properties;
    let (k0, kmin, kpost) = (p["k0_m2"], p["kmin_m2"], p["kpost_m2"]);
    assert_eq!(p["failed_flow_solves"], 0.0);
    assert!(
        kmin < k0 / 3.0,
        "fall before CI: k0 {k0:.3e}, kmin {kmin:.3e}"
    );
    let rows = &out.curves[0].rows;
    let s3 = p["sigma3_MPa"];
    // The rise past CD: the largest k after it. The last one, kpost, is what the band holds
    // at the end, open or locked again by the small-displacement contacts (v0.3.0 default:
    // 1.7·10⁻¹⁴ m² once through, 3.7·10⁻¹⁹ at the end; docs/model.md, Known limitations).
    let cd_row = rows.iter().position(|r| r[2] >= p["CD_MPa"] - s3).unwrap();
    let k_past_cd = rows[cd_row..].iter().map(|r| r[3]).fold(0.0, f64::max);
    assert!(
        k_past_cd > 1e3 * kmin && kpost >= kmin,
        "rise past CD: kmin {kmin:.3e}, largest after CD {k_past_cd:.3e}, kpost {kpost:.3e}"
    );
    let between: Vec<f64> = rows
        .iter()
        .filter(|r| {
            r[2] > p["CI_MPa"] - s3
                && r[2] < p["CD_MPa"] - s3
                && r[0] <= out.records[0].peak_sample().step as f64
        })
        .map(|r| r[3])
        .collect();
    assert!(between.len() > 5);
    let (lo, hi) = between
        .iter()
        .fold((f64::MAX, 0.0f64), |(lo, hi), &k| (lo.min(k), hi.max(k)));
    assert!(
        hi < 3.0 * lo,
        "plateau between CI and CD: {lo:.3e}..{hi:.3e}"
    );
    // The fall happens before CI.
    let at_ci = rows.iter().find(|r| r[2] >= p["CI_MPa"] - s3).unwrap()[3];
    assert!(at_ci < k0 / 3.0);
}
