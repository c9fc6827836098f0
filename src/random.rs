//! Random deviates the crate needs beyond `rand`'s uniforms, from seeded streams only.

use rand::Rng;

/// One standard normal deviate (Box–Muller, one of the pair).
pub fn normal(rng: &mut impl Rng) -> f64 {
    let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
