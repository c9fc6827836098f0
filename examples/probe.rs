use gbm_calibrate::lab::LabSetup;
use gbm_calibrate::solver::boundary::{End, Platen};
use gbm_calibrate::solver::Solver;
use gbm_calibrate::specimen::Shape;
fn main() {
    let mut setup = LabSetup::default();
    setup.params.contact.tensile_mpa = 1e6;
    let model = setup.model(Shape::Disc { diameter: 0.08 });
    let k = 2.0 * model.laws.iter().map(|l| l.kn).fold(0.0, f64::max);
    let platens = vec![
        Platen::new(&model, End::Top, k),
        Platen::new(&model, End::Bottom, k),
    ];
    let mut s = Solver::new(model, platens, vec![]);
    for p in &mut s.platens {
        p.advance = 1e-5;
    }
    for k in 0..30001 {
        s.step();
        if k % 3000 == 0 {
            let n = s.model.grain_count();
            let mx = (0..n)
                .map(|g| s.f[6 * g].hypot(s.f[6 * g + 1]))
                .fold(0.0, f64::max);
            println!(
                "{k} F {:.4e} {:.4e} ratio {:.3e} max grain force {:.3e} vx0 {:.3e}",
                s.platens[0].force,
                s.platens[1].force,
                s.unbalanced_ratio(),
                mx,
                s.v[0]
            );
        }
    }
}
