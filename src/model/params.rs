//! Contact micro-parameters: a compact, calibratable set, expanded per contact type.
//!
//! The calibrator tunes a handful of global scalars; per-mineral factors (tensile strength,
//! toughness, stiffness through the minerals' moduli) spread them over the ten contact types,
//! and any type may override any scalar. Units in the file are engineering units (MPa, °).

use super::physics::{Physics, TRANSITION_STRESS};
use crate::error::{parse_json, Error, Result};
use crate::specimen::mineral::{contact_type_minerals, contact_type_name, CONTACT_TYPES};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::f64::consts::E;

/// ∫₀¹ χ(D) dD of the Evans–Marathe curve (A = 0.63, B = 1.8, C = 6), by Simpson's rule with
/// 2·10⁵ intervals; makes the softening energy equal G exactly.
pub const SOFTENING_INTEGRAL: f64 = 0.386_307_294_743_945;

/// The scalars that define one contact type (file units); missing fields take the defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactScalars {
    /// Normal stiffness multiplier n: kn = n · M / d, M the pair's mean P-wave modulus
    /// (K + 4G/3), d the mean grain size (the UDEC rule with d for the zone width).
    pub stiffness_n: f64,
    /// ks / kn.
    pub ks_kn: f64,
    /// Tensile strength Tc of a contact between minerals of strength factor 1 (MPa).
    pub tensile_mpa: f64,
    /// Cohesion over tensile strength, cc / Tc.
    pub cc_tc: f64,
    /// Peak friction angle φc (degrees).
    pub phi_c_deg: f64,
    /// Residual friction angle φres (degrees).
    pub phi_res_deg: f64,
    /// Multiplier on the interface toughness KIc (GIc = KIc²(1 − ν²)/E, GIIc = 2 GIc).
    pub kic_scale: f64,
    /// Normal stress at which open microcracks (crack closure) are four times stiffer than
    /// at zero stress, the Bandis hyperbola's σ* (MPa); inert without crack closure. Crack
    /// closure in granites is mostly done by 10–20 % of the UCS.
    pub closure_stress_mpa: f64,
}

impl Default for ContactScalars {
    /// Plausible, uncalibrated starting values for LdB granite (docs/results/ for what they
    /// give). They differ from F&D 2021's (cc/Tc = 2.7, φc ≈ 59°): with this law a cohesion
    /// that high keeps grain boundaries from sliding until the peak, and a φc that high makes
    /// the strength envelope several times too steep.
    fn default() -> Self {
        Self {
            stiffness_n: 5.0,
            ks_kn: 0.5,
            tensile_mpa: 18.0,
            cc_tc: 1.6,
            phi_c_deg: 40.0,
            phi_res_deg: 25.0,
            kic_scale: 2.0,
            closure_stress_mpa: 10.0,
        }
    }
}

/// Partial override for one contact type.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactOverride {
    pub stiffness_n: Option<f64>,
    pub ks_kn: Option<f64>,
    pub tensile_mpa: Option<f64>,
    pub cc_tc: Option<f64>,
    pub phi_c_deg: Option<f64>,
    pub phi_res_deg: Option<f64>,
    pub kic_scale: Option<f64>,
    pub closure_stress_mpa: Option<f64>,
}

/// All micro-parameters of the model.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MicroParams {
    /// Scalars of every contact type unless overridden.
    #[serde(default)]
    pub contact: ContactScalars,
    /// Overrides keyed by contact type name, e.g. `"quartz-biotite"`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub types: BTreeMap<String, ContactOverride>,
    /// Mechanisms beyond the base model (all off by default).
    #[serde(default, skip_serializing_if = "Physics::is_base")]
    pub physics: Physics,
}

/// Contact law constants of one contact type, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLaw {
    /// Normal and shear stiffness (Pa/m).
    pub kn: f64,
    pub ks: f64,
    /// Tensile strength (Pa).
    pub tc: f64,
    /// Cohesion (Pa).
    pub cc: f64,
    pub tan_phi: f64,
    pub tan_phi_res: f64,
    /// Fracture energies (J/m²).
    pub gic: f64,
    pub giic: f64,
    /// Zero-stress compliance of open microcracks over the bond's, θ (0: a linear normal
    /// spring), and the normal stress σ* at which they are four times stiffer (Pa); see
    /// `closure_stress`.
    pub crack_compliance: f64,
    pub sigma_closure: f64,
    /// Normal stress where the peak envelope changes slope (Pa); infinite for one line.
    pub sigma_transition: f64,
    pub tan_phi_2nd: f64,
    /// Shear dilation past the shear peak: tan ψ (0: no dilation).
    pub tan_psi: f64,
}

/// One list of the contact fields gives their file names, access by name to a scalar and to
/// an override, and the application of an override: the three cannot drift apart.
macro_rules! contact_fields {
    ($($f:ident),*) => {
        /// The fields of [`ContactScalars`] and [`ContactOverride`] by their file names.
        pub const CONTACT_FIELDS: &[&str] = &[$(stringify!($f)),*];

        impl ContactScalars {
            /// The field named `name` (one of [`CONTACT_FIELDS`]).
            pub fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $(stringify!($f) => Some(&mut self.$f),)*
                    _ => None,
                }
            }

            fn apply(&self, o: &ContactOverride) -> Self {
                Self { $($f: o.$f.unwrap_or(self.$f)),* }
            }
        }

        impl ContactOverride {
            /// The override of the field named `name` (one of [`CONTACT_FIELDS`]).
            pub fn field_mut(&mut self, name: &str) -> Option<&mut Option<f64>> {
                match name {
                    $(stringify!($f) => Some(&mut self.$f),)*
                    _ => None,
                }
            }
        }
    };
}

contact_fields!(
    stiffness_n,
    ks_kn,
    tensile_mpa,
    cc_tc,
    phi_c_deg,
    phi_res_deg,
    kic_scale,
    closure_stress_mpa
);

impl ContactScalars {
    /// Refuses values no rock can have; `prefix` is the field path.
    fn validate(&self, src: &str, prefix: &str) -> Result<()> {
        let field = |name: &str| format!("{prefix}{name}");
        let positive = [
            ("stiffness_n", self.stiffness_n),
            ("ks_kn", self.ks_kn),
            ("tensile_mpa", self.tensile_mpa),
            ("cc_tc", self.cc_tc),
            ("kic_scale", self.kic_scale),
            ("closure_stress_mpa", self.closure_stress_mpa),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::bad(
                    src,
                    field(name),
                    format!("expected a finite value > 0, got {v}"),
                ));
            }
        }
        for (name, v) in [
            ("phi_c_deg", self.phi_c_deg),
            ("phi_res_deg", self.phi_res_deg),
        ] {
            if !(v.is_finite() && (0.0..90.0).contains(&v)) {
                return Err(Error::bad(
                    src,
                    field(name),
                    format!("expected an angle 0 <= value < 90 degrees, got {v}"),
                ));
            }
        }
        if self.phi_res_deg > self.phi_c_deg {
            return Err(Error::bad(
                src,
                field("phi_res_deg"),
                format!(
                    "expected at most phi_c_deg = {}, got {}",
                    self.phi_c_deg, self.phi_res_deg
                ),
            ));
        }
        Ok(())
    }
}

impl MicroParams {
    /// Reads and validates a params file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let src = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::bad(&src, "(file)", format!("cannot be read: {e}")))?;
        let p: MicroParams = parse_json(&src, &text)?;
        p.validate(&src)?;
        Ok(p)
    }

    /// Checks every value, naming the field of the first bad one.
    pub fn validate(&self, src: &str) -> Result<()> {
        self.contact.validate(src, "contact.")?;
        self.physics.validate(src, "physics.")?;
        let names: Vec<String> = (0..CONTACT_TYPES).map(contact_type_name).collect();
        for (name, o) in &self.types {
            if !names.contains(name) {
                return Err(Error::bad(
                    src,
                    format!("types.{name}"),
                    format!("unknown contact type; expected one of {}", names.join(", ")),
                ));
            }
            self.contact
                .apply(o)
                .validate(src, &format!("types.{name}."))?;
        }
        Ok(())
    }

    /// The scalars in force for contact type `t`.
    pub fn scalars(&self, t: usize) -> ContactScalars {
        match self.types.get(&contact_type_name(t)) {
            Some(o) => self.contact.apply(o),
            None => self.contact.clone(),
        }
    }

    /// Law constants of contact type `t` for grains of mean size `grain_size` (m).
    pub fn law(&self, t: usize, grain_size: f64) -> ContactLaw {
        let s = self.scalars(t);
        let (a, b) = contact_type_minerals(t);
        let (ma, mb) = (a.data(), b.data());
        let p_wave = |e: f64, nu: f64| e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let modulus = 0.5 * (p_wave(ma.young, ma.poisson) + p_wave(mb.young, mb.poisson));
        let kn = s.stiffness_n * modulus / grain_size;
        let tc = s.tensile_mpa * 1e6 * (ma.strength_factor * mb.strength_factor).sqrt();
        // Interface toughness: geometric mean of the minerals'; elasticity: the pair's mean.
        let kic = s.kic_scale * (ma.toughness * mb.toughness).sqrt();
        let young = 2.0 * ma.young * mb.young / (ma.young + mb.young);
        let nu = 0.5 * (ma.poisson + mb.poisson);
        let gic = kic * kic * (1.0 - nu * nu) / young;
        let physics = &self.physics;
        let (sigma_transition, phi_2nd) = if physics.bilinear_envelope > 0.0 {
            (
                TRANSITION_STRESS,
                s.phi_c_deg * (1.0 - physics.bilinear_envelope),
            )
        } else {
            (f64::INFINITY, s.phi_c_deg)
        };
        ContactLaw {
            kn,
            ks: s.ks_kn * kn,
            tc,
            cc: s.cc_tc * tc,
            tan_phi: s.phi_c_deg.to_radians().tan(),
            tan_phi_res: s.phi_res_deg.to_radians().tan(),
            gic,
            giic: 2.0 * gic,
            crack_compliance: physics.crack_closure,
            sigma_closure: s.closure_stress_mpa * 1e6,
            sigma_transition,
            tan_phi_2nd: phi_2nd.to_radians().tan(),
            tan_psi: physics.shear_dilation.to_radians().tan(),
        }
    }
}

impl ContactLaw {
    /// The bond's opening at peak tension, up = e·Tc/kn (open microcracks in series add
    /// their θ·Tc/kn to the point's).
    pub fn peak_opening(&self) -> f64 {
        E * self.tc / self.kn
    }
    /// Residual opening, from GIc = Tc·(ures − up)·∫χ.
    pub fn residual_opening(&self) -> f64 {
        self.peak_opening() + self.gic / (SOFTENING_INTEGRAL * self.tc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_paper_like() {
        let p = MicroParams::default();
        p.validate("test").unwrap();
        let law = p.law(0, 0.0032);
        // GIc of a feldspar interface at unit toughness scale: tens of J/m² (docs/reference/ldb-granite.md
        // §2.3: ≈ 28 for the bulk).
        let full = law.gic / (p.contact.kic_scale * p.contact.kic_scale);
        assert!(full > 10.0 && full < 40.0, "{full}");
        assert!((law.cc / law.tc - 1.6).abs() < 1e-12);
    }

    #[test]
    fn impossible_values_are_refused_by_name() {
        let mut p = MicroParams::default();
        p.contact.phi_c_deg = 95.0;
        let e = p.validate("p.json").unwrap_err().to_string();
        assert!(e.contains("phi_c_deg"), "{e}");
        let mut p = MicroParams::default();
        p.types.insert(
            "quartz-biotite".into(),
            ContactOverride {
                stiffness_n: Some(-1.0),
                ..Default::default()
            },
        );
        let e = p.validate("p.json").unwrap_err().to_string();
        assert!(e.contains("types.quartz-biotite.stiffness_n"), "{e}");
    }

    #[test]
    fn crack_closure_softens_a_contact_by_one_plus_theta_at_zero_stress() {
        let mut p = MicroParams::default();
        let base = p.law(0, 0.0032);
        assert_eq!(base.crack_compliance, 0.0, "off by default");
        p.physics.crack_closure = 2.0;
        let law = p.law(0, 0.0032);
        let h = 1e-12;
        let tangent = law.closure_stress(h) / h;
        assert!(
            (tangent / law.kn - 1.0 / 3.0).abs() < 1e-6,
            "{}",
            tangent / law.kn
        );
        // At σ* the open cracks are 4× stiffer: 1/(1 + θ/4) of kn.
        assert!((law.closure_factor(law.sigma_closure) - 2.0 / 3.0).abs() < 1e-12);
        // Switched off it is the linear spring again.
        assert_eq!(base.closure_stress(1e-5), base.kn * 1e-5);
    }

    #[test]
    fn bilinear_envelope_bends_at_the_transition_stress() {
        let mut p = MicroParams::default();
        // The paper's φc/φc,2nd = 4: three quarters of the friction angle lost above σT.
        p.physics.bilinear_envelope = 0.75;
        let law = p.law(0, 0.0032);
        let st = TRANSITION_STRESS;
        // Continuous at σT, slope tan(φc/4) above it, tan φc below.
        assert!((law.shear_strength(st) - (law.cc + st * law.tan_phi)).abs() < 1e-6);
        let slope = (law.shear_strength(st + 1e6) - law.shear_strength(st)) / 1e6;
        assert!((slope - 10f64.to_radians().tan()).abs() < 1e-9, "{slope}");
        let below = (law.shear_strength(st) - law.shear_strength(st - 1e6)) / 1e6;
        assert!((below - law.tan_phi).abs() < 1e-9);
        let off = MicroParams::default().law(0, 0.0032);
        assert_eq!(
            off.shear_strength(2.0 * st),
            off.cc + 2.0 * st * off.tan_phi
        );
    }

    #[test]
    fn the_closure_stress_is_where_open_microcracks_are_four_times_stiffer() {
        let mut p = MicroParams::default();
        p.physics.crack_closure = 2.0;
        p.contact.closure_stress_mpa = 25.0;
        let law = p.law(0, 0.0032);
        assert!((law.closure_factor(25e6) - 2.0 / 3.0).abs() < 1e-12);
        p.contact.closure_stress_mpa = 0.0;
        assert!(p
            .validate("p.json")
            .unwrap_err()
            .to_string()
            .contains("closure_stress_mpa"));
    }

    #[test]
    fn the_coulomb_line_holds_in_tension_down_to_the_cut_off() {
        let law = MicroParams::default().law(0, 0.0032);
        let half = 0.5 * law.tc;
        assert!((law.shear_strength(-half) - (law.cc - half * law.tan_phi)).abs() < 1e-6);
        // Below −Tc the cut-off holds it.
        assert_eq!(
            law.shear_strength(-2.0 * law.tc),
            law.shear_strength(-law.tc)
        );
    }
}
