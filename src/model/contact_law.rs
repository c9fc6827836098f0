//! The cohesive crack law of one contact integration point (docs/reference/physics.md §1).
//!
//! Inputs are the normal opening `u` (opening positive) and slip `s` at the point; output the
//! normal stress σ (tension positive) and shear stress τ. The law:
//! - compression is carried by the normal spring, intact or broken: linear kn, or with crack
//!   closure the bond spring kn in series with the Bandis closure of open microcracks;
//! - open microcracks soften tension too: in series with the bond, with their zero-stress
//!   compliance θ/kn, so the tension branch starts at the same tangent kn/(1 + θ) as
//!   compression at zero stress and peaks at Tc at an opening (e + θ)·Tc/kn;
//! - peak shear strength fsh = cc + σn·tanφc under the normal stress σn (compression
//!   positive) down to the tension cut-off σn = −Tc, bilinear above a transition stress when
//!   set (UDEC's Coulomb slip with tension cut-off);
//! - pre-peak branches σ = Tc·g(u/up), τ = fsh·g(s/sp) with g(x) = x·e^(1−x), whose initial
//!   slopes are the stiffnesses and whose maxima are Tc and fsh;
//! - softening with the Evans–Marathe curve χ(D) of the mixed-mode damage
//!   D = √(D_I² + D_II²); the largest D reached is kept (damage never heals);
//! - unloading and reloading of a damaged point follow the pre-peak shape stretched to pass
//!   through the softening curve at the damage reached: σ = Tc·χ(D)·g(u/u*), with
//!   u* = up + D·(ures − up) (likewise in shear). Work is dissipated only on the softening
//!   curve, so the energy to break is path independent;
//! - residual openings from the fracture energies: ures = up + GIc/(∫χ·Tc),
//!   sres = sp + GIIc/(∫χ·(fsh − fres)); the shear softening runs from fsh down to the
//!   residual friction fres = σc·tanφres, so the work beyond friction is exactly GIIc;
//! - at D = 1 the point is broken: no tension, Coulomb friction fres with elastic stiffness ks;
//! - shear dilation ψ: under compression, slip past the shear peak (softening, then sliding
//!   once broken) opens the point by tan ψ per unit of slip, up to a critical slip, and the
//!   opening is kept on reversal. The normal spring and the tension branch both see
//!   u − dilation: where the grains cannot move apart the dilation is taken up as normal
//!   stress, and an opening made by dilation is no mode-I damage.
//!
//! A point counts as cracked from the moment it passes its peak (D > 0), with the mode of the
//! damage that took it there; that is when a laboratory would hear the microcrack. When it
//! breaks through (D = 1) its mode is settled by the shares of D² the two modes made:
//! tensile or shear where one made three quarters of it, mixed otherwise.

use super::params::{ContactLaw, SOFTENING_INTEGRAL};
use super::physics::DILATION_SLIP;
use serde::Serialize;
use std::f64::consts::E;

/// How a contact point cracked: by the damage that first took it past its peak strength.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CrackMode {
    #[default]
    Intact,
    Tensile,
    Shear,
    Mixed,
}

impl CrackMode {
    /// Mode of damage made of mode-I part `d1` and mode-II part `d2`: the mode that made at
    /// least three quarters of D² = d1² + d2², mixed when neither did.
    pub fn of(d1: f64, d2: f64) -> Self {
        let (i, ii) = (d1 * d1, d2 * d2);
        if i >= 3.0 * ii {
            CrackMode::Tensile
        } else if ii >= 3.0 * i {
            CrackMode::Shear
        } else {
            CrackMode::Mixed
        }
    }
}

/// History of one integration point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointState {
    /// Largest damage reached, 0..1.
    pub damage: f64,
    /// χ(damage), kept so the hot loop evaluates the softening curve only when damage grows.
    pub chi: f64,
    /// up / u*: how far the damage has stretched the normal pre-peak shape.
    pub stretch: f64,
    /// Set when the point first passes its peak (a microcrack forms, as an acoustic emission
    /// would record it); the point is broken when `damage` reaches 1.
    pub mode: CrackMode,
    /// Friction stress and the slip at which it was last updated (broken points only).
    pub friction: f64,
    pub slip_prev: f64,
    /// Normal opening gained by slip past the shear peak (shear dilation).
    pub dilation: f64,
    /// Largest compressive stress the point has carried: its open microcracks' closure
    /// under it sets the shear spring's stiffening ([`ContactLaw::closure_factor`]).
    pub closed: f64,
}

impl Default for PointState {
    fn default() -> Self {
        Self {
            damage: 0.0,
            chi: 1.0,
            stretch: 1.0,
            mode: CrackMode::Intact,
            friction: 0.0,
            slip_prev: 0.0,
            dilation: 0.0,
            closed: 0.0,
        }
    }
}

impl PointState {
    /// A point with no bond: broken through from the start.
    pub fn broken() -> Self {
        Self {
            damage: 1.0,
            chi: 0.0,
            ..Self::default()
        }
    }
}

/// Evans–Marathe softening curve, χ(0) = 1, χ(1) = 0.
pub fn softening(d: f64) -> f64 {
    const A: f64 = 0.63;
    const B: f64 = 1.8;
    const C: f64 = 6.0;
    let d = d.clamp(0.0, 1.0);
    let e = (d * (A + C * B) / ((A + B) * (1.0 - A - B))).exp();
    let r = 1.0 - d;
    (1.0 - (A + B - 1.0) / (A + B) * e) * (A * r + B * r.powi(6))
}

/// Pre-peak shape g(x) = x·e^(1−x) on 0 ≤ x ≤ 1: g(1) = 1, g'(0) = e.
#[inline]
fn pre_peak(x: f64) -> f64 {
    let (x, e) = pre_peak_parts(x);
    x * e
}

/// x clamped to [0, 1] and e^(1−x): g(x) is their product.
#[inline]
fn pre_peak_parts(x: f64) -> (f64, f64) {
    let x = x.clamp(0.0, 1.0);
    (x, exp_unit(1.0 - x))
}

/// e^y for 0 ≤ y ≤ 1, to ~1e-15 relative: Taylor series of e^(y/8) to degree 9, squared three
/// times. The hot loop's own arithmetic, so it is both faster than libm's `exp` (a quarter of
/// the run time otherwise) and bit-identical on every platform. Estrin's scheme: the
/// polynomial's chain of dependent operations is four deep instead of Horner's nine, and the
/// point's tractions wait on it.
#[inline]
fn exp_unit(y: f64) -> f64 {
    const C: [f64; 10] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362_880.0,
    ];
    let z = 0.125 * y;
    let z2 = z * z;
    let z4 = z2 * z2;
    let low = (C[0] + C[1] * z) + z2 * (C[2] + C[3] * z);
    let mid = (C[4] + C[5] * z) + z2 * (C[6] + C[7] * z);
    let high = C[8] + C[9] * z;
    let p = low + z4 * (mid + z4 * high);
    let p2 = p * p;
    let p4 = p2 * p2;
    p4 * p4
}

impl ContactLaw {
    /// Compressive normal stress (positive) for a closure `c` > 0. With crack compliance θ the
    /// bond spring kn is in series with a Bandis closure of open microcracks,
    /// c_crack = umax·σ/(σ + σ*) with umax = θ·σ*/kn (zero-stress compliance θ/kn, vanishing
    /// as the cracks close), so c = σ/kn + c_crack(σ): the positive root of
    /// σ² + (σ*(1 + θ) − kn·c)·σ − kn·c·σ* = 0.
    pub fn closure_stress(&self, c: f64) -> f64 {
        let x = self.kn * c;
        if self.crack_compliance <= 0.0 || x <= 0.0 {
            return x;
        }
        let closure = self.sigma_closure;
        let b = closure * (1.0 + self.crack_compliance) - x;
        let root = (b * b + 4.0 * x * closure).sqrt();
        // Both forms of the root, each where it does not cancel.
        if b > 0.0 {
            2.0 * x * closure / (root + b)
        } else {
            0.5 * (root - b)
        }
    }

    /// Largest closure of the open microcracks, umax = θ·σ*/kn: their void at zero stress.
    pub fn crack_opening(&self) -> f64 {
        self.crack_compliance * self.sigma_closure / self.kn
    }

    /// What is left of the open microcracks' void at normal displacement `u` (closure
    /// negative): umax until compressed, umax·σ*/(σ + σ*) under σ. The rest of a closure is
    /// the bond's elastic compression.
    pub fn crack_void(&self, u: f64) -> f64 {
        if self.crack_compliance <= 0.0 {
            return 0.0;
        }
        let sc = self.closure_stress((-u).max(0.0));
        self.crack_opening() * self.sigma_closure / (sc + self.sigma_closure)
    }

    /// Tangent normal stiffness over kn under compressive stress `sc` ≥ 0:
    /// 1/(1 + θ·(σ*/(σ + σ*))²), 1 for a contact without open microcracks. The shear spring
    /// stiffens by the same factor — the asperity contact area that closure grows carries
    /// shear as it carries compression (Mindlin: ks/kn depends on the grains only) — so
    /// closure leaves ν of a closed boundary unchanged.
    #[inline]
    pub fn closure_factor(&self, sc: f64) -> f64 {
        if self.crack_compliance <= 0.0 {
            return 1.0;
        }
        let r = self.sigma_closure / (sc.max(0.0) + self.sigma_closure);
        1.0 / (1.0 + self.crack_compliance * r * r)
    }

    /// Peak shear strength under normal stress `sn` (compression positive), down to the
    /// tension cut-off −Tc. Where the Coulomb line reaches zero before the cut-off (cc < Tc·tan
    /// φc) it is kept at a vanishing 10⁻³·cc, a scale for the softening that follows.
    pub fn shear_strength(&self, sn: f64) -> f64 {
        let sn = sn.max(-self.tc);
        let f = if sn <= self.sigma_transition {
            self.cc + sn * self.tan_phi
        } else {
            self.cc
                + self.sigma_transition * self.tan_phi
                + (sn - self.sigma_transition) * self.tan_phi_2nd
        };
        f.max(1e-3 * self.cc)
    }
}

/// A contact law with the constants its hot loop needs computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreparedLaw {
    pub law: ContactLaw,
    up: f64,
    inv_up: f64,
    /// ures − up and its inverse.
    du: f64,
    inv_du: f64,
    /// e/ks: sp = (e/ks)·fsh.
    e_over_ks: f64,
    /// ∫χ/GIIc: 1/(sres − sp) = (∫χ/GIIc)·(fsh − fres).
    i_over_giic: f64,
    /// The largest opening shear dilation gives, tan ψ · [`DILATION_SLIP`].
    dilation_limit: f64,
    /// No open microcracks: an undamaged point takes [`Self::undamaged`]'s path.
    plain: bool,
}

impl From<ContactLaw> for PreparedLaw {
    fn from(law: ContactLaw) -> Self {
        let up = law.peak_opening();
        let du = law.residual_opening() - up;
        Self {
            law,
            up,
            inv_up: 1.0 / up,
            du,
            inv_du: 1.0 / du,
            e_over_ks: E / law.ks,
            i_over_giic: SOFTENING_INTEGRAL / law.giic,
            dilation_limit: law.tan_psi * DILATION_SLIP,
            plain: law.crack_compliance <= 0.0,
        }
    }
}

impl PreparedLaw {
    /// Tractions (σ tension positive, τ) at opening `u` and slip `s`, updating the history.
    #[inline]
    pub fn traction(&self, st: &mut PointState, u: f64, s: f64) -> (f64, f64) {
        if self.plain && st.damage == 0.0 && st.dilation == 0.0 {
            if let Some(t) = self.undamaged(u, s) {
                return t;
            }
        }
        self.full_traction(st, u, s)
    }

    /// [`Self::traction`] by the whole law, whatever the point's history.
    #[inline]
    fn full_traction(&self, st: &mut PointState, u: f64, s: f64) -> (f64, f64) {
        let l = &self.law;
        // Both normal branches see the opening less what shear dilation made.
        let un = u - st.dilation;
        let sc = l.closure_stress((-un).max(0.0));
        // The shear spring stiffens with the largest closure the point has carried, not the
        // present one: one that followed the present normal stress would make the tractions
        // non-conservative (∂τ/∂u ≠ ∂σ/∂s), and in the time steps that coupling fed a flutter
        // (a Brazilian disc of the LdB fit with closure stayed 5 % out of balance to its
        // step limit). Loaded monotonically, as the tests load, the two are the same.
        st.closed = st.closed.max(sc);
        let stiffening = l.closure_factor(st.closed);
        let fres = sc * l.tan_phi_res;
        if st.damage >= 1.0 {
            let k = stiffening * l.ks;
            let trial = st.friction + k * (s - st.slip_prev);
            st.friction = trial.clamp(-fres, fres);
            st.slip_prev = s;
            if sc > 0.0 && st.dilation < self.dilation_limit {
                // The slip taken by sliding, not by the spring, rides the asperities.
                let slid = (trial.abs() - fres) / k;
                if slid > 0.0 {
                    st.dilation = (st.dilation + l.tan_psi * slid).min(self.dilation_limit);
                }
            }
            return (-sc, st.friction);
        }

        // The normal stress at the damage reached so far sets the shear strength; in tension
        // the bond takes the opening its open microcracks leave it.
        let mut bond = self.bond_opening(st, un);
        let mut sigma = if un > 0.0 {
            self.tension(st, bond)
        } else {
            -sc
        };
        let fsh = l.shear_strength(-sigma);
        let sp = self.e_over_ks * fsh / stiffening;
        let cohesive = (fsh - fres).max(1e-6 * l.cc);
        let inv_ds = self.i_over_giic * cohesive;
        let a = s.abs();
        let d1 = ((bond - self.up) * self.inv_du).max(0.0);
        let d2 = ((a - sp) * inv_ds).max(0.0);
        if d2 > 0.0 && sc > 0.0 && l.tan_psi > 0.0 {
            // Past its peak in shear the boundary rides its asperities.
            let ridden = (l.tan_psi * (a - sp)).min(self.dilation_limit);
            st.dilation = st.dilation.max(ridden);
        }
        if d1 > 0.0 || d2 > 0.0 {
            if st.mode == CrackMode::Intact {
                st.mode = CrackMode::of(d1, d2);
            }
            let d = (d1 * d1 + d2 * d2).sqrt().min(1.0);
            if d > st.damage {
                st.damage = d;
                st.chi = softening(d);
                st.stretch = self.up / (self.up + d * self.du);
                if d >= 1.0 {
                    st.mode = CrackMode::of(d1, d2);
                    st.friction = s.signum() * fres;
                    st.slip_prev = s;
                    return (-sc, st.friction);
                }
                if un > 0.0 {
                    bond = self.bond_opening(st, un);
                    sigma = self.tension(st, bond);
                }
            }
        }

        let tau_env = fres + (fsh - fres) * st.chi;
        let s_star = sp + st.damage / inv_ds;
        let tau = tau_env * pre_peak(a / s_star);
        (sigma, tau.copysign(s))
    }

    /// [`Self::traction`] of an undamaged point of a law without open microcracks (no
    /// dilation, no stiffening, χ = 1), or `None` past either peak, where damage starts.
    /// The same operations as the full law's on the values it would have, so the same
    /// tractions to the bit, without its divisions by one and of zero.
    #[inline]
    fn undamaged(&self, u: f64, s: f64) -> Option<(f64, f64)> {
        let l = &self.law;
        let sc = l.kn * (-u).max(0.0);
        let sigma = if u > 0.0 {
            if u > self.up {
                return None;
            }
            let (x, e) = pre_peak_parts(u * self.inv_up);
            l.tc * (x * e)
        } else {
            -sc
        };
        let fsh = l.shear_strength(-sigma);
        let sp = self.e_over_ks * fsh;
        let a = s.abs();
        if a > sp {
            return None;
        }
        let fres = sc * l.tan_phi_res;
        let tau_env = fres + (fsh - fres);
        Some((sigma, (tau_env * pre_peak(a / sp)).copysign(s)))
    }

    /// Tension of the bond at its opening `bond` > 0 at the damage of `st`.
    #[inline]
    fn tension(&self, st: &PointState, bond: f64) -> f64 {
        self.tension_parts(st, bond).0
    }

    /// [`Self::tension`] with its shape's clamped argument x and e^(1−x).
    #[inline]
    fn tension_parts(&self, st: &PointState, bond: f64) -> (f64, f64, f64) {
        let (x, e) = pre_peak_parts(bond * self.inv_up * st.stretch);
        (self.law.tc * st.chi * (x * e), x, e)
    }

    /// The bond's share of a normal opening `un`: all of it, or with open microcracks in
    /// series (θ) what their linear compliance θ/kn leaves, un = bond + θ·σ(bond)/kn. The
    /// tension branch then starts at kn/(1 + θ), the compression tangent at zero stress, and
    /// peaks at Tc at an opening (e + θ)·Tc/kn; the bond alone softens, so GIc is unchanged.
    /// Newton's method on the increasing un(bond), kept inside [0, un].
    #[inline]
    fn bond_opening(&self, st: &PointState, un: f64) -> f64 {
        let theta = self.law.crack_compliance;
        if theta <= 0.0 || un <= 0.0 {
            return un;
        }
        let c = theta / self.law.kn;
        let scale = self.inv_up * st.stretch;
        let mut b = un / (1.0 + theta);
        for _ in 0..8 {
            // The tension's shape and the slope's share one exponential wherever their
            // arguments agree to the bit (every undamaged point: its stretch is 1).
            let (tension, xt, et) = self.tension_parts(st, b);
            let residual = b + c * tension - un;
            let x = (b * scale).min(1.0);
            let e = if x == xt { et } else { exp_unit(1.0 - x) };
            let slope = 1.0 + c * self.law.tc * st.chi * (1.0 - x) * e * scale;
            let next = (b - residual / slope).clamp(0.0, un);
            if (next - b).abs() <= 1e-12 * un {
                return next;
            }
            b = next;
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::MicroParams;

    fn law() -> PreparedLaw {
        MicroParams::default().law(0, 0.0032).into()
    }

    #[test]
    fn softening_curve_ends_and_area() {
        assert!((softening(0.0) - 1.0).abs() < 1e-14);
        assert!(softening(1.0).abs() < 1e-14);
        let n = 10_000;
        let area: f64 = (0..n)
            .map(|k| softening((k as f64 + 0.5) / n as f64) / n as f64)
            .sum();
        assert!((area - SOFTENING_INTEGRAL).abs() < 1e-7, "{area}");
    }

    /// Wherever the undamaged path is taken (below both peaks, under a Coulomb and a
    /// bilinear envelope) its tractions are the whole law's to the bit; past a peak it
    /// leaves the point to the whole law, which damages it.
    #[test]
    fn the_undamaged_path_is_the_whole_law_to_the_bit_below_the_peaks() {
        let coulomb = MicroParams::default().law(0, 0.0032);
        let mut bilinear = coulomb;
        bilinear.sigma_transition = 30e6;
        bilinear.tan_phi_2nd = 0.25 * coulomb.tan_phi;
        for law in [PreparedLaw::from(coulomb), PreparedLaw::from(bilinear)] {
            let (mut taken, mut left) = (0, 0);
            for i in -60..=12 {
                let u = law.up * i as f64 / 10.0;
                let sigma = law.full_traction(&mut PointState::default(), u, 0.0).0;
                let sp = law.e_over_ks * law.law.shear_strength(-sigma);
                for j in -15..=15 {
                    let s = sp * j as f64 / 10.0;
                    let whole = law.full_traction(&mut PointState::default(), u, s);
                    match law.undamaged(u, s) {
                        Some(t) => {
                            let bits = |t: (f64, f64)| (t.0.to_bits(), t.1.to_bits());
                            assert_eq!(bits(t), bits(whole), "u {u}, s {s}");
                            taken += 1;
                        }
                        None => {
                            let mut st = PointState::default();
                            law.full_traction(&mut st, u, s);
                            assert!(st.damage > 0.0, "u {u}, s {s}");
                            left += 1;
                        }
                    }
                }
            }
            assert!(taken > 1000 && left > 100, "{taken} {left}");
        }
    }

    #[test]
    fn initial_slopes_are_the_stiffnesses() {
        let l = law();
        let h = 1e-12;
        let (s1, _) = l.traction(&mut PointState::default(), h, 0.0);
        let (_, t1) = l.traction(&mut PointState::default(), 0.0, h);
        assert!((s1 / h / l.law.kn - 1.0).abs() < 1e-4);
        assert!((t1 / h / l.law.ks - 1.0).abs() < 1e-4);
        let (sc, _) = l.traction(&mut PointState::default(), -h, 0.0);
        assert!((-sc / h / l.law.kn - 1.0).abs() < 1e-12);
    }

    #[test]
    fn unit_exponential_is_accurate() {
        for k in 0..=1000 {
            let y = k as f64 / 1000.0;
            assert!((exp_unit(y) / y.exp() - 1.0).abs() < 1e-13, "{y}");
        }
    }

    #[test]
    fn peak_tension_is_tc() {
        let l = law();
        let (s, _) = l.traction(&mut PointState::default(), l.law.peak_opening(), 0.0);
        assert!((s / l.law.tc - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_broken_point_dilates_by_tan_psi_per_unit_of_slid_slip_up_to_the_critical_slip() {
        let psi = 15f64.to_radians();
        let mut law = MicroParams::default().law(0, 0.0032);
        law.tan_psi = psi.tan();
        let l: PreparedLaw = law.into();
        // Held at a closure c (the grains cannot move apart), sliding in small steps.
        let c = 1e6 / law.kn;
        let broken = PointState {
            damage: 1.0,
            mode: CrackMode::Shear,
            ..PointState::default()
        };
        let mut st = broken;
        let ds = DILATION_SLIP / 400.0;
        let mut s = 0.0;
        for _ in 0..200 {
            s += ds;
            l.traction(&mut st, -c, s);
        }
        // The slip the spring does not take, s − τ/ks, was slid: d = tan ψ·(s − τ/ks), and
        // the normal spring, seeing u − d, carries kn·(c + d).
        let (sigma, tau) = l.traction(&mut st, -c, s);
        let d = psi.tan() * (s - tau / law.ks);
        assert!(
            (st.dilation / d - 1.0).abs() < 1e-9,
            "{} vs {d}",
            st.dilation
        );
        assert!((-sigma / (law.kn * (c + d)) - 1.0).abs() < 1e-9);
        assert!(
            tau > 1.5 * 1e6 * law.tan_phi_res,
            "the friction rises with it"
        );
        // Past the critical slip it dilates no more.
        for _ in 0..400 {
            s += ds;
            l.traction(&mut st, -c, s);
        }
        assert!((st.dilation / (psi.tan() * DILATION_SLIP) - 1.0).abs() < 1e-12);
        // An open point slides freely without riding asperities.
        let mut open = broken;
        l.traction(&mut open, 1e-7, DILATION_SLIP);
        assert_eq!(open.dilation, 0.0);
        // ψ = 0: the base law.
        let base: PreparedLaw = MicroParams::default().law(0, 0.0032).into();
        let mut st = broken;
        for k in 1..=200 {
            base.traction(&mut st, -c, k as f64 * ds);
        }
        assert_eq!(st.dilation, 0.0);
        assert!((-base.traction(&mut st, -c, 200.0 * ds).0 / 1e6 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn crack_closure_is_a_bandis_spring_in_series_with_the_bond() {
        let mut law = MicroParams::default().law(0, 0.0032);
        law.crack_compliance = 3.0;
        let prepared: PreparedLaw = law.into();
        let umax = law.crack_opening();
        for sigma in [1e5, 1e6, 1e7, 5e7, 2e8] {
            // The closure the two springs in series take at σ gives σ back ...
            let c = sigma / law.kn + umax * sigma / (sigma + law.sigma_closure);
            let back = law.closure_stress(c);
            assert!((back / sigma - 1.0).abs() < 1e-10, "σ {sigma}: {back}");
            // ... the tangent is the series one, kn·factor ...
            let h = 1e-7 * c;
            let tangent = (law.closure_stress(c + h) - law.closure_stress(c - h)) / (2.0 * h);
            let f = law.closure_factor(sigma);
            assert!((tangent / (f * law.kn) - 1.0).abs() < 1e-5, "σ {sigma}");
            // ... and the intact shear tangent at that closure is f·ks, so ks/kn stays.
            let (_, tau) = prepared.traction(&mut PointState::default(), -c, h);
            assert!((tau / h / (f * law.ks) - 1.0).abs() < 1e-3, "σ {sigma}");
            // The cracks' share of the closure is what they lose of their void.
            let crack = umax * sigma / (sigma + law.sigma_closure);
            assert!(
                ((umax - law.crack_void(-c)) / crack - 1.0).abs() < 1e-9,
                "σ {sigma}"
            );
        }
        // (1 + θ) times softer at zero stress, the bond's kn once closed.
        assert!((law.closure_factor(0.0) - 0.25).abs() < 1e-12);
        assert!(law.closure_factor(1e10) > 0.999);
        // Without open microcracks, the linear spring.
        let linear = MicroParams::default().law(0, 0.0032);
        assert_eq!(linear.closure_stress(1e-5), linear.kn * 1e-5);
        assert_eq!(linear.closure_factor(1e7), 1.0);
        assert_eq!(linear.crack_void(-1e-5), 0.0);
        // Open in tension, the cracks keep all their void.
        assert!((law.crack_void(1e-6) / umax - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_cycle_of_closure_and_slip_inside_the_largest_closure_does_no_work() {
        let mut law = MicroParams::default().law(0, 0.0032);
        law.crack_compliance = 18.0;
        let l: PreparedLaw = law.into();
        let mut st = PointState::default();
        // Closed once to 20 MPa, then around a rectangle inside that closure: 2 MPa → 10 MPa
        // unslipped, a slip well inside the peak, back to 2 MPa and back unslipped.
        let closure =
            |sigma: f64| sigma / law.kn + law.crack_opening() * sigma / (sigma + law.sigma_closure);
        l.traction(&mut st, -closure(2e7), 0.0);
        let (c1, c2) = (closure(2e6), closure(1e7));
        // The peak slip is e·fsh/ks at the least.
        let s1 = 0.01 * law.cc / law.ks;
        let corners = [(-c1, 0.0), (-c2, 0.0), (-c2, s1), (-c1, s1), (-c1, 0.0)];
        let (mut work, mut shear_work) = (0.0, 0.0);
        let mut last = l.traction(&mut st, -c1, 0.0);
        for w in corners.windows(2) {
            let ((u0, s0), (u1, s1)) = (w[0], w[1]);
            for k in 1..=2000 {
                let t = k as f64 / 2000.0;
                let (u, s) = (u0 + t * (u1 - u0), s0 + t * (s1 - s0));
                let now = l.traction(&mut st, u, s);
                let (du, ds) = ((u1 - u0) / 2000.0, (s1 - s0) / 2000.0);
                work += 0.5 * (last.0 + now.0) * du + 0.5 * (last.1 + now.1) * ds;
                shear_work += (0.5 * (last.1 + now.1) * ds).max(0.0);
                last = now;
            }
        }
        // Elastic: what the slip stores at 10 MPa comes back at 2 MPa, but for the Coulomb
        // strength's hold on the pre-peak shape (1.4·10⁻⁴ of it). A shear spring that
        // followed the present stress kept 59 % (and, run the other way round, gave it out).
        assert_eq!(st.damage, 0.0);
        assert!(work.abs() < 1e-3 * shear_work, "{work} of {shear_work}");
    }

    #[test]
    fn open_microcracks_soften_tension_at_the_compression_tangent() {
        let mut law = MicroParams::default().law(0, 0.0032);
        law.crack_compliance = 4.0;
        let l: PreparedLaw = law.into();
        let h = 1e-12;
        let (t, _) = l.traction(&mut PointState::default(), h, 0.0);
        let (c, _) = l.traction(&mut PointState::default(), -h, 0.0);
        let soft = law.kn / 5.0;
        assert!(
            (t / h / soft - 1.0).abs() < 1e-4,
            "tension {}",
            t / h / soft
        );
        assert!(
            (-c / h / soft - 1.0).abs() < 1e-4,
            "compression {}",
            -c / h / soft
        );
        // The bond in series with the cracks' linear compliance θ/kn: Tc at the bond's peak
        // opening plus the cracks' θ·Tc/kn, below Tc on either side.
        let at = |u: f64| l.traction(&mut PointState::default(), u, 0.0).0;
        let peak = law.peak_opening() + 4.0 * law.tc / law.kn;
        assert!(
            (at(peak) / law.tc - 1.0).abs() < 1e-9,
            "{}",
            at(peak) / law.tc
        );
        assert!(at(0.97 * peak) < at(peak) && at(0.97 * peak) > 0.99 * law.tc);
        // Half way up: the bond's opening and the cracks' add up.
        let sigma = at(0.5 * peak);
        let bond = l.bond_opening(&PointState::default(), 0.5 * peak);
        assert!((bond + 4.0 * sigma / law.kn - 0.5 * peak).abs() < 1e-12 * peak);
        assert!((sigma / (law.tc * pre_peak(bond / law.peak_opening())) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn an_opening_made_by_dilation_is_no_mode_one_damage() {
        let l = law();
        let up = l.law.peak_opening();
        let mut st = PointState {
            dilation: 3.0 * up,
            ..PointState::default()
        };
        // Opened past up in all, but only half of up beyond the dilation.
        let (sigma, _) = l.traction(&mut st, 3.5 * up, 0.0);
        assert_eq!(st.damage, 0.0);
        assert_eq!(st.mode, CrackMode::Intact);
        assert!((sigma / (l.law.tc * pre_peak(0.5)) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn cracks_are_settled_by_their_damage_shares_at_breakage() {
        let l = law();
        let (up, ures) = (l.law.peak_opening(), l.law.residual_opening());
        let fsh = l.law.cc;
        let sp = E * fsh / l.law.ks;
        let sres = sp + l.law.giic / (SOFTENING_INTEGRAL * fsh);
        // Opening and slip taken past their peaks in proportion: D_I = D_II.
        let mut st = PointState::default();
        let n = 200;
        for k in 0..=n {
            let t = 1.05 * k as f64 / n as f64;
            l.traction(
                &mut st,
                up + t * (ures - up) / 2f64.sqrt(),
                sp + t * (sres - sp) / 2f64.sqrt(),
            );
        }
        assert_eq!(st.damage, 1.0);
        assert_eq!(st.mode, CrackMode::Mixed);
        // A pure pull breaks in mode I, a pure slip under compression in mode II.
        let mut pulled = PointState::default();
        l.traction(&mut pulled, 1.01 * ures, 0.0);
        assert_eq!(pulled.mode, CrackMode::Tensile);
        let mut sheared = PointState::default();
        let c = 1e6 / l.law.kn;
        for k in 0..=n {
            l.traction(&mut sheared, -c, 3.0 * sres * k as f64 / n as f64);
        }
        assert_eq!((sheared.damage, sheared.mode), (1.0, CrackMode::Shear));
    }
}
