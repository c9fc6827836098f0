//! The parameter space of a targets file: which micro-parameter each of its parameters sets
//! ([`ParamName`], parsed once from its name), the unit cube the optimisers move in, and the
//! lab setup a point of the space describes.

use super::Targets;
use crate::lab::loading::Loading;
use crate::lab::LabSetup;
use crate::model::params::CONTACT_FIELDS;
use crate::model::physics::{MechanismId, MECHANISMS};
use crate::specimen::mineral::{contact_type_name, CONTACT_TYPES};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

/// The admissible ranges of the base model's calibratable micro-parameters, by the name
/// that sets them for every contact type. The mechanisms of the diagnosis's catalogue are
/// calibratable too, as `physics.<id>` within [0, limit] (0 = off).
pub const PARAMETERS: [(&str, f64, f64); 10] = [
    ("contact.stiffness_n", 0.1, 1e4),
    ("contact.ks_kn", 0.01, 2.0),
    ("contact.tensile_mpa", 0.1, 500.0),
    ("contact.cc_tc", 0.1, 20.0),
    ("contact.phi_c_deg", 0.0, 89.0),
    ("contact.phi_res_deg", 0.0, 89.0),
    ("contact.kic_scale", 0.01, 20.0),
    ("contact.closure_stress_mpa", 0.5, 200.0),
    ("hydraulics.a0_um", 1e-3, 100.0),
    ("hydraulics.ares_um", 1e-4, 100.0),
];

/// What a parameter of the targets file sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParamName {
    /// `contact.<field>`: a contact field (of the params file) for every contact type.
    Contact(&'static str),
    /// `types.<type>.<field>`: a contact field for one contact type (its index).
    ContactType(usize, &'static str),
    /// `hydraulics.a0_um`: the joints' initial hydraulic aperture (µm).
    InitialAperture,
    /// `hydraulics.ares_um`: their residual aperture (µm).
    ResidualAperture,
    /// `physics.<id>`: a mechanism's magnitude (0 is off).
    Physics(MechanismId),
}

impl ParamName {
    /// The mechanism it switches on, if it is one.
    pub fn mechanism(self) -> Option<MechanismId> {
        match self {
            ParamName::Physics(m) => Some(m),
            _ => None,
        }
    }

    /// An aperture: it matters only where there is fluid.
    pub fn is_hydraulic(self) -> bool {
        matches!(
            self,
            ParamName::InitialAperture | ParamName::ResidualAperture
        )
    }

    /// The contact field it sets, if it sets one.
    pub fn contact_field(self) -> Option<&'static str> {
        match self {
            ParamName::Contact(f) | ParamName::ContactType(_, f) => Some(f),
            _ => None,
        }
    }

    /// Its physically admissible range. One contact type's field has the range of the field
    /// for all of them.
    pub fn admissible(self) -> (f64, f64) {
        let every = match self {
            ParamName::Physics(m) => return (0.0, m.mechanism().limit),
            ParamName::Contact(f) | ParamName::ContactType(_, f) => format!("contact.{f}"),
            other => other.to_string(),
        };
        PARAMETERS
            .iter()
            .find(|(n, _, _)| *n == every)
            .map(|&(_, lo, hi)| (lo, hi))
            .expect("every contact field and aperture has its range")
    }
}

impl fmt::Display for ParamName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamName::Contact(field) => write!(f, "contact.{field}"),
            ParamName::ContactType(t, field) => {
                write!(f, "types.{}.{field}", contact_type_name(*t))
            }
            ParamName::InitialAperture => f.write_str("hydraulics.a0_um"),
            ParamName::ResidualAperture => f.write_str("hydraulics.ares_um"),
            ParamName::Physics(m) => write!(f, "physics.{m}"),
        }
    }
}

impl FromStr for ParamName {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        let field = |f: &str| CONTACT_FIELDS.iter().copied().find(|c| *c == f);
        let parsed = if let Some(f) = name.strip_prefix("contact.") {
            field(f).map(ParamName::Contact)
        } else if let Some(rest) = name.strip_prefix("types.") {
            rest.split_once('.').and_then(|(ty, f)| {
                let t = (0..CONTACT_TYPES).find(|&t| contact_type_name(t) == ty)?;
                field(f).map(|f| ParamName::ContactType(t, f))
            })
        } else if let Some(id) = name.strip_prefix("physics.") {
            id.parse().ok().map(ParamName::Physics)
        } else {
            match name {
                "hydraulics.a0_um" => Some(ParamName::InitialAperture),
                "hydraulics.ares_um" => Some(ParamName::ResidualAperture),
                _ => None,
            }
        };
        parsed.ok_or_else(|| {
            let names: Vec<String> = PARAMETERS
                .iter()
                .map(|p| p.0.to_string())
                .chain(MECHANISMS.iter().map(|m| format!("physics.{}", m.id)))
                .collect();
            let types: Vec<String> = (0..CONTACT_TYPES).map(contact_type_name).collect();
            format!(
                "unknown parameter `{name}`; expected one of {}, or types.<type>.<field> for one contact type, with a type of {} and a field of {}",
                names.join(", "),
                types.join(", "),
                CONTACT_FIELDS.join(", ")
            )
        })
    }
}

impl Serialize for ParamName {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ParamName {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = std::borrow::Cow::<str>::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// A calibratable micro-parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    pub name: ParamName,
    pub initial: f64,
    pub bounds: [f64; 2],
    #[serde(default)]
    pub scale: Scale,
    #[serde(default = "yes")]
    pub free: bool,
}

impl Parameter {
    /// Checks the bounds and the initial value: the field that is wrong, and what was
    /// expected.
    pub(super) fn validate(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, msg: String| Err((f.to_string(), msg));
        let (lo_ok, hi_ok) = self.name.admissible();
        let [lo, hi] = self.bounds;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return bad(
                "bounds",
                format!("expected [low, high] with low < high, got [{lo}, {hi}]"),
            );
        }
        if lo < lo_ok || hi > hi_ok {
            return bad(
                "bounds",
                format!("expected within the admissible [{lo_ok}, {hi_ok}], got [{lo}, {hi}]"),
            );
        }
        if self.scale == Scale::Log && lo <= 0.0 {
            return bad("bounds", "expected low > 0 on a log scale".into());
        }
        if !(lo..=hi).contains(&self.initial) {
            return bad(
                "initial",
                format!("expected within bounds [{lo}, {hi}], got {}", self.initial),
            );
        }
        Ok(())
    }
}

fn yes() -> bool {
    true
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    #[default]
    Linear,
    Log,
}

/// Sets the parameter `name` to `value` on a setup.
pub fn apply(setup: &mut LabSetup, name: ParamName, value: f64) {
    const KNOWN: &str = "a parsed name's field is a contact field";
    let params = &mut setup.params;
    match name {
        ParamName::Contact(f) => *params.contact.field_mut(f).expect(KNOWN) = value,
        ParamName::ContactType(t, f) => {
            let o = params.types.entry(contact_type_name(t)).or_default();
            *o.field_mut(f).expect(KNOWN) = Some(value);
        }
        ParamName::InitialAperture => setup.hydraulics.initial_aperture = value * 1e-6,
        ParamName::ResidualAperture => setup.hydraulics.residual_aperture = value * 1e-6,
        ParamName::Physics(m) => *(m.mechanism().field)(&mut params.physics) = value,
    }
}

/// Position of a parameter value in [0, 1] of its bounds, on its scale (what optimisers move).
pub fn to_unit(p: &Parameter, value: f64) -> f64 {
    let [lo, hi] = p.bounds;
    match p.scale {
        Scale::Linear => (value - lo) / (hi - lo),
        Scale::Log => (value / lo).ln() / (hi / lo).ln(),
    }
}

/// Inverse of [`to_unit`], clamped to the bounds.
pub fn from_unit(p: &Parameter, x: f64) -> f64 {
    let [lo, hi] = p.bounds;
    let x = x.clamp(0.0, 1.0);
    match p.scale {
        Scale::Linear => lo + x * (hi - lo),
        Scale::Log => lo * (hi / lo).powf(x),
    }
}

/// The setup the targets file describes with every parameter at `values`.
pub fn setup_for(targets: &Targets, values: &[f64]) -> LabSetup {
    let mut setup = LabSetup {
        seed: targets.seed,
        grain_size: targets.grain_size_mm * 1e-3,
        zone_divisions: targets.zones_per_side,
        loading: Loading::default().up_to_failure(),
        ..LabSetup::default()
    };
    for (p, &v) in targets.parameters.iter().zip(values) {
        apply(&mut setup, p.name, v);
    }
    setup
}

#[cfg(test)]
mod tests {
    use super::*;

    fn name(s: &str) -> ParamName {
        s.parse().expect(s)
    }

    #[test]
    fn every_name_reads_back_from_what_it_writes() {
        for s in [
            "contact.tensile_mpa",
            "types.quartz-biotite.ks_kn",
            "hydraulics.a0_um",
            "hydraulics.ares_um",
            "physics.crack_closure",
        ] {
            assert_eq!(name(s).to_string(), s);
        }
        for bad in [
            "contact.kskn",
            "types.quartz-granite.ks_kn",
            "physics.magic",
            "a0_um",
        ] {
            assert!(bad.parse::<ParamName>().is_err(), "{bad}");
        }
        assert_eq!(
            name("types.quartz-biotite.tensile_mpa").admissible(),
            (0.1, 500.0)
        );
        assert_eq!(name("physics.platen_friction").admissible(), (0.0, 1.0));
    }

    #[test]
    fn a_contact_type_parameter_sets_that_type_alone() {
        let mut setup = LabSetup::default();
        apply(&mut setup, name("contact.tensile_mpa"), 20.0);
        apply(&mut setup, name("types.quartz-biotite.tensile_mpa"), 5.0);
        let g = setup.grain_size;
        let plain = LabSetup::default().params;
        for t in 0..CONTACT_TYPES {
            let (now, was) = (setup.params.law(t, g).tc, plain.law(t, g).tc);
            let expect = if contact_type_name(t) == "quartz-biotite" {
                5.0
            } else {
                20.0
            };
            // The mineral factors still scale the type's strength.
            let ratio = now / was * plain.contact.tensile_mpa;
            assert!(
                (ratio - expect).abs() < 1e-9,
                "{}: {ratio}",
                contact_type_name(t)
            );
        }
    }

    #[test]
    fn unit_cube_round_trip() {
        let p = Parameter {
            name: name("contact.tensile_mpa"),
            initial: 18.0,
            bounds: [3.0, 50.0],
            scale: Scale::Log,
            free: true,
        };
        for v in [3.0, 18.0, 50.0] {
            assert!((from_unit(&p, to_unit(&p, v)) / v - 1.0).abs() < 1e-12);
        }
        assert_eq!(from_unit(&p, 2.0), 50.0);
    }
}
