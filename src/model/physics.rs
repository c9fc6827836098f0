//! Physics the base model leaves out, each behind one parameter whose null value (zero) gives
//! exactly the base model: the base model is one point of every extended one (the
//! diagnosis's catalogue, docs/diagnosis.md).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Normal stress above which the bilinear envelope takes its second friction angle (the
/// paper's σT ≈ 30 MPa, after Backers 2005).
pub const TRANSITION_STRESS: f64 = 30e6;

/// Slip over which a broken grain boundary dilates (m), UDEC's critical shear displacement
/// zdil: once its asperities are ridden over, further slip opens it no more.
pub const DILATION_SLIP: f64 = 5e-6;

/// Mechanism parameters; zero is off.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Physics {
    /// Pre-existing microcrack closure: θ, the zero-stress compliance of open microcracks over
    /// the grain boundary's own, in series with it and closing along a Bandis hyperbola (four
    /// times stiffer at 10 MPa). Low-stress compliance: concave-up stress–strain, low
    /// hydrostatic K.
    pub crack_closure: f64,
    /// Bilinear peak envelope: the share of the friction angle lost above
    /// [`TRANSITION_STRESS`], 1 − φc,2nd/φc (the paper's φc/φc,2nd ≈ 4 is 0.75). Flattens the
    /// strength envelope at high confinement.
    pub bilinear_envelope: f64,
    /// Shear dilation of cracked contacts: under compression, slip past the shear peak opens
    /// them by tan ψ per unit of slip (ψ in degrees), up to [`DILATION_SLIP`] of slip.
    /// Against the confinement of the grains around, the opening raises the normal stress
    /// and the friction; the hydraulic aperture follows the opening. A stronger specimen
    /// than its bonds suggest (UCS against Ti), larger strains past CI.
    pub shear_dilation: f64,
    /// Fluid stored in the grains' own pores: matrix porosity (fraction of the grain area,
    /// rigid pores). Lowers Skempton's B.
    pub matrix_storage: f64,
    /// Scatter of contact strengths within a contact type: coefficient of variation of a
    /// mean-one lognormal factor on Tc and cc, drawn per contact from the specimen seed.
    /// Earlier, more gradual cracking: lower CI, rounder peak.
    pub heterogeneity: f64,
    /// Coulomb friction coefficient between the platens and the specimen ends. End
    /// restraint: higher peak, lateral strain held back near the platens.
    pub platen_friction: f64,
}

impl Physics {
    /// The base model: every mechanism off.
    pub fn is_base(&self) -> bool {
        *self == Self::default()
    }

    /// Refuses values outside each mechanism's physical range; `prefix` is the field path.
    pub fn validate(&self, src: &str, prefix: &str) -> Result<()> {
        for m in &MECHANISMS {
            let mut copy = *self;
            let v = *(m.field)(&mut copy);
            if !(v.is_finite() && (0.0..=m.limit).contains(&v)) {
                return Err(Error::bad(
                    src,
                    format!("{prefix}{}", m.id),
                    format!("expected 0 <= value <= {}, got {v}", m.limit),
                ));
            }
        }
        Ok(())
    }
}

/// Which mechanism of the catalogue: written by [`MechanismId::name`] in files, reports and
/// on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MechanismId {
    CrackClosure,
    BilinearEnvelope,
    ShearDilation,
    MatrixStorage,
    Heterogeneity,
    PlatenFriction,
}

impl MechanismId {
    pub fn name(self) -> &'static str {
        match self {
            MechanismId::CrackClosure => "crack_closure",
            MechanismId::BilinearEnvelope => "bilinear_envelope",
            MechanismId::ShearDilation => "shear_dilation",
            MechanismId::MatrixStorage => "matrix_storage",
            MechanismId::Heterogeneity => "heterogeneity",
            MechanismId::PlatenFriction => "platen_friction",
        }
    }

    /// Its entry in the catalogue.
    pub fn mechanism(self) -> &'static Mechanism {
        MECHANISMS
            .iter()
            .find(|m| m.id == self)
            .expect("every id is in the catalogue")
    }
}

impl std::fmt::Display for MechanismId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for MechanismId {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        MECHANISMS
            .iter()
            .map(|m| m.id)
            .find(|id| id.name() == s)
            .ok_or_else(|| {
                let ids: Vec<&str> = MECHANISMS.iter().map(|m| m.id.name()).collect();
                format!(
                    "unknown mechanism {s:?}; expected one of {}",
                    ids.join(", ")
                )
            })
    }
}

impl Serialize for MechanismId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for MechanismId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let name = std::borrow::Cow::<str>::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// One mechanism of the catalogue: its parameter (`physics.<id>` in a targets file), the
/// range a refit searches, the value `--physics <id>` switches on, and what it looks like.
pub struct Mechanism {
    pub id: MechanismId,
    /// What it is, in a rock engineer's words.
    pub what: &'static str,
    /// Where in the recordings it shows.
    pub signature: &'static str,
    pub unit: &'static str,
    pub bounds: [f64; 2],
    /// The largest value a rock can have (a targets file's bounds must stay within it).
    pub limit: f64,
    pub typical: f64,
    /// The magnitude the diagnosis's score probes it at: its typical value, or past it
    /// where the mechanism shows only beyond a threshold.
    pub probe: f64,
    pub field: fn(&mut Physics) -> &mut f64,
}

/// The catalogue.
pub const MECHANISMS: [Mechanism; 6] = [
    Mechanism {
        id: MechanismId::CrackClosure,
        what: "pre-existing microcrack closure (open microcracks in series with the grain boundaries, closing along a Bandis hyperbola)",
        signature: "low-stress compliance: concave-up start of the UCS curves, low hydrostatic K and high α against the uniaxial E",
        unit: "-",
        bounds: [0.0, 50.0],
        limit: 50.0,
        typical: 5.0,
        probe: 5.0,
        field: |p| &mut p.crack_closure,
    },
    Mechanism {
        id: MechanismId::BilinearEnvelope,
        what: "bilinear peak-strength envelope (a friction angle φc/ratio above a transition normal stress of 30 MPa; the magnitude is 1 − 1/ratio)",
        signature: "strength rising less with confinement than the linear envelope allows; UCS matched but high-σ3 peaks too high",
        unit: "-",
        bounds: [0.0, 0.9],
        limit: 0.95,
        typical: 0.4,
        probe: 0.4,
        field: |p| &mut p.bilinear_envelope,
    },
    Mechanism {
        id: MechanismId::ShearDilation,
        what: "shear dilation of cracked grain boundaries (they open as they slide, against the confinement)",
        signature: "UCS too low for the bonds that give Ti; axial and lateral strains too small past CI; cracking too late against the peak (CI/UCS high)",
        unit: "deg",
        bounds: [0.0, 30.0],
        limit: 45.0,
        typical: 10.0,
        // Dilation hardens a specimen only once enough boundaries slide: UCS +7 % at 10°,
        // +25 % at 20° (8 mm grains).
        probe: 20.0,
        field: |p| &mut p.shear_dilation,
    },
    Mechanism {
        id: MechanismId::MatrixStorage,
        what: "fluid storage in the grains' own pores (matrix porosity)",
        signature: "Skempton B too high; undrained pore pressure rising too fast",
        unit: "-",
        bounds: [0.0, 0.02],
        limit: 0.3,
        typical: 0.004,
        probe: 0.004,
        field: |p| &mut p.matrix_storage,
    },
    Mechanism {
        id: MechanismId::Heterogeneity,
        what: "scatter of grain-boundary strengths within each contact type",
        signature: "cracking starting earlier (low CI/UCS) and more gradually than the model's; Ti and UCS not both met",
        unit: "-",
        bounds: [0.0, 0.8],
        limit: 2.0,
        typical: 0.3,
        probe: 0.3,
        field: |p| &mut p.heterogeneity,
    },
    Mechanism {
        id: MechanismId::PlatenFriction,
        what: "end friction between the loading platens and the specimen",
        signature: "lateral strain held back (ν low for the contacts' stiffness ratio); cracking from the gripped ends (CI early); failed specimens still carrying load",
        unit: "-",
        bounds: [0.0, 0.5],
        limit: 1.0,
        typical: 0.2,
        probe: 0.2,
        field: |p| &mut p.platen_friction,
    },
];

/// The mechanism named `id`.
pub fn mechanism(id: &str) -> Option<&'static Mechanism> {
    id.parse::<MechanismId>().ok().map(MechanismId::mechanism)
}

/// Switches on the mechanisms of a `--physics` list: `id` at its typical value, or
/// `id=value`.
pub fn parse_list(list: &[String], physics: &mut Physics) -> Result<()> {
    for item in list {
        let (id, value) = match item.split_once('=') {
            Some((id, v)) => (id, Some(v)),
            None => (item.as_str(), None),
        };
        let Some(m) = mechanism(id) else {
            let ids: Vec<&str> = MECHANISMS.iter().map(|m| m.id.name()).collect();
            return Err(Error::bad(
                "command line",
                "--physics",
                format!(
                    "unknown mechanism `{id}`; expected one of {}",
                    ids.join(", ")
                ),
            ));
        };
        let v = match value {
            None => m.typical,
            Some(v) => v.parse::<f64>().map_err(|_| {
                Error::bad(
                    "command line",
                    "--physics",
                    format!("expected {id}=NUMBER, got `{item}`"),
                )
            })?,
        };
        *(m.field)(physics) = v;
    }
    physics.validate("command line", "--physics ")
}
