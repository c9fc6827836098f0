//! `cargo bench`: throughput of the embedded simulator on the default tests (one thread each).
//! `calibrate bench --json` prints the same UCS figures as one JSON object.

use gbm_calibrate::lab::{self, bench, Conditions, LabSetup, TestKind};

fn main() {
    divan::main();
}

/// The default UCS test, to post-peak.
#[divan::bench(sample_count = 3)]
fn ucs_default() -> f64 {
    let b = bench::ucs_throughput(&LabSetup::default());
    eprintln!(
        "ucs: {} grains, {} contacts, {} points, {} steps, {:.2} s, {:.3e} point updates/s",
        b.grains, b.contacts, b.points, b.steps, b.wall_s, b.point_updates_per_s
    );
    b.ucs_mpa
}

/// The default Brazilian test, to post-peak.
#[divan::bench(sample_count = 3)]
fn brazilian_default() -> f64 {
    lab::run(
        TestKind::Brazilian,
        &LabSetup::default(),
        &Conditions::default(),
    )
    .properties["Ti_MPa"]
}

/// One explicit step of the default UCS specimen under load (contact law, grains, platens).
#[divan::bench(sample_count = 20, sample_size = 200)]
fn ucs_step(bencher: divan::Bencher) {
    use gbm_calibrate::solver::Solver;
    let setup = LabSetup::default();
    let model = setup.model(setup.rectangle());
    let platens = gbm_calibrate::lab::loading::platens(&model);
    let mut solver = Solver::new(model, platens, vec![]);
    for p in &mut solver.platens {
        p.advance = 1e-4;
    }
    bencher.bench_local(|| solver.step());
}

/// One steady flow solve (assembly, Cholesky, back-substitution) on the default 60 × 150 mm
/// specimen's joint network.
#[divan::bench(sample_count = 20)]
fn steady_flow_solve(bencher: divan::Bencher) {
    use gbm_calibrate::flow::{steady::Hydraulics, Permeameter};
    let setup = LabSetup::default();
    let model = setup.model(setup.rectangle());
    let meter = Permeameter::new(
        &model,
        Hydraulics::default(),
        5e6,
        setup.rect_width,
        setup.rect_height,
    );
    bencher.bench_local(|| meter.measure(&model).unwrap().0.k);
}

/// `kind` at σ3 = 10 MPa with the default setup; the property `key` of its outcome.
fn at_ten_mpa(kind: TestKind, key: &str) -> f64 {
    let cond = Conditions {
        sigma3: vec![10e6],
        ..Conditions::default()
    };
    lab::run(kind, &LabSetup::default(), &cond).properties[key]
}

/// The default permeability test (biaxial at σ3 = 10 MPa with flow), to compare with
/// `biaxial_default`.
#[divan::bench(sample_count = 1)]
fn permeability_default() -> f64 {
    at_ten_mpa(TestKind::Permeability, "kpost_m2")
}

/// The plain biaxial test at σ3 = 10 MPa.
#[divan::bench(sample_count = 1)]
fn biaxial_default() -> f64 {
    at_ten_mpa(TestKind::Biaxial, "peak_MPa")
}
