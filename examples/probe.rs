use gbm_calibrate::lab::LabSetup;
use gbm_calibrate::solver::boundary::{End, Platen};
use gbm_calibrate::solver::Solver;
fn main() {
    let mut setup = LabSetup::default();
    let a: Vec<f64> = std::env::args().skip(1).map(|s| s.parse().unwrap()).collect();
    setup.params.contact.phi_c_deg = 40.0;
    setup.params.contact.phi_res_deg = 25.0;
    setup.params.contact.tensile_mpa = 1e4;
    setup.params.contact.cc_tc = 3.5;
    setup.params.contact.stiffness_n = a[1];
    setup.params.contact.ks_kn = a[2];
    let model = setup.model(setup.rectangle());
    let k = 2.0 * model.laws.iter().map(|l| l.kn).fold(0.0, f64::max);
    let platens = vec![Platen::new(&model, End::Top, k), Platen::new(&model, End::Bottom, k)];
    let mut s = Solver::new(model, platens, vec![]);
    for p in &mut s.platens { p.advance = 0.5 * a[0] * 0.15; }
    s.relax(1e-6, 20000);
    let f = 0.5 * (s.platens[0].force + s.platens[1].force) / 0.06 / 1e6;
    let mut sig: Vec<f64> = s.model.points.sigma.iter().map(|x| x / 1e6).collect();
    sig.sort_by(|a, b| b.total_cmp(a));
    let tens = sig.iter().filter(|&&x| x > 0.0).count();
    let mut tau: Vec<f64> = s.model.points.tau.iter().map(|x| x.abs() / 1e6).collect();
    tau.sort_by(|a, b| b.total_cmp(a));
    let mut idx: Vec<usize> = (0..s.model.points.sigma.len()).collect();
    idx.sort_by(|&a, &b| s.model.points.sigma[b].total_cmp(&s.model.points.sigma[a]));
    for &k in &idx[..8] { let c = &s.model.contacts[s.model.points.contact[k] as usize]; let ga = &s.model.specimen.grains[c.a]; let gb = &s.model.specimen.grains[c.b];
      println!("sigma {:.1} at {:?} n {:?} len {:.2}mm minerals {:?} {:?} nverts {} {}", s.model.points.sigma[k]/1e6, (c.p0+c.p1)*0.5e3, c.normal, (c.p1-c.p0).norm()*1e3, ga.mineral, gb.mineral, ga.polygon.len(), gb.polygon.len()); }
    println!("stress {f:.2} MPa; points in tension {tens}/{}; top sigma {:?}; top tau {:?}", sig.len(), &sig[..8].iter().map(|x| (x*10.0).round()/10.0).collect::<Vec<_>>(), &tau[..5].iter().map(|x| x.round()).collect::<Vec<_>>());
}
