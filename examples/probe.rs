use gbm_calibrate::flow::network::FlowNetwork;
use gbm_calibrate::flow::steady::{apertures, conductance, solve, Hydraulics};
use gbm_calibrate::lab::loading::platens;
use gbm_calibrate::lab::LabSetup;
use gbm_calibrate::solver::Solver;
fn main() {
    let setup = LabSetup::default();
    let model = setup.model(setup.rectangle());
    let platens = platens(&model);
    let mut solver = Solver::new(model, platens, vec![]);
    for p in &mut solver.platens {
        p.advance = 0.5 * 1e-3 * 0.15;
    }
    solver.relax(1e-4, 20_000);
    let m = &solver.model;
    let net = FlowNetwork::new(m);
    let h = Hydraulics::default();
    let a = apertures(&net, m, &h);
    let (mn, mx) = a
        .iter()
        .fold((f64::MAX, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    println!(
        "nodes {} pipes {} a in [{mn:.3e}, {mx:.3e}] nan {}",
        net.nodes.len(),
        net.pipes.len(),
        a.iter().filter(|x| x.is_nan()).count()
    );
    let top = net.nodes_where(|p| p.y > 0.075 - 1e-10);
    let bot = net.nodes_where(|p| p.y < -0.075 + 1e-10);
    let mut fixed: Vec<(usize, f64)> = top.iter().map(|&i| (i, 5e6)).collect();
    fixed.extend(bot.iter().map(|&i| (i, 0.0)));
    let f = solve(&net, &a, h.viscosity, &fixed).unwrap();
    let mut bal = vec![0.0; net.nodes.len()];
    let mut scale = vec![0.0; net.nodes.len()];
    for (k, p) in net.pipes.iter().enumerate() {
        if f.pressure[p.a].is_nan() || f.pressure[p.b].is_nan() {
            continue;
        }
        let q = conductance(a[k], p.length, h.viscosity) * (f.pressure[p.a] - f.pressure[p.b]);
        bal[p.a] += q;
        bal[p.b] -= q;
        scale[p.a] += q.abs();
        scale[p.b] += q.abs();
    }
    let fixedset: std::collections::HashSet<usize> = fixed.iter().map(|x| x.0).collect();
    let worst = (0..net.nodes.len())
        .filter(|i| !fixedset.contains(i) && scale[*i] > 0.0)
        .map(|i| bal[i].abs() / scale[i])
        .fold(0.0, f64::max);
    let pmax = f
        .pressure
        .iter()
        .filter(|x| !x.is_nan())
        .fold(f64::MIN, |a, &b| a.max(b));
    let pmin = f
        .pressure
        .iter()
        .filter(|x| !x.is_nan())
        .fold(f64::MAX, |a, &b| a.min(b));
    println!(
        "top {} bottom {} worst interior imbalance {worst:.3e} p in [{pmin:.3e},{pmax:.3e}]",
        top.len(),
        bot.len()
    );
}
