//! The targets file: the laboratory values to match, the tests that produce them, and the
//! micro-parameters free to move. Parsed strictly (unknown fields are errors with their path)
//! and validated before anything runs.

pub mod curves;
pub mod misfit;
pub mod reach;
pub mod simulate;
pub mod space;

pub use space::{ParamName, Parameter, Scale};

use crate::error::{parse_json, Error, Result};
use crate::lab::TestKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A whole targets file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Targets {
    pub material: String,
    /// Specimen seed of the calibration.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Mean grain size of the specimens (mm); coarser grains give a fast first pass.
    #[serde(default = "default_grain_size")]
    pub grain_size_mm: f64,
    /// Zone faces per grain side: each grain's fan of triangles from its centroid, each
    /// divided into this many squared zones; 0 for uniform-strain grains.
    #[serde(default = "default_zone_divisions")]
    pub zones_per_side: usize,
    /// The tests to run, by name, with their conditions.
    pub tests: BTreeMap<TestKind, TestSpec>,
    pub targets: Vec<Target>,
    /// Laboratory curves; on reading, each becomes point targets appended to `targets`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub curves: Vec<curves::CurveTarget>,
    pub parameters: Vec<Parameter>,
}

fn default_seed() -> u64 {
    1
}

fn default_grain_size() -> f64 {
    3.2
}

fn default_zone_divisions() -> usize {
    crate::model::mesh::DEFAULT_DIVISIONS
}

/// Conditions of one test.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestSpec {
    /// Confining stresses (MPa): one for biaxial and permeability, a series for envelope.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sigma3_mpa: Vec<f64>,
    /// Pressure difference across the specimen (MPa), permeability.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dp_mpa: Option<f64>,
    /// Joint pore pressure (MPa), biaxial.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pore_pressure_mpa: Option<f64>,
    /// The laboratory's specimen (mm): width and height of a rectangle (ucs, biaxial,
    /// envelope, permeability), diameter of a disc (brazilian, cscbd-i, cscbd-ii); the
    /// defaults otherwise (60 × 150 mm, 80 mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter_mm: Option<f64>,
}

/// A field of an item of the targets file that is wrong, and what was expected there.
type Invalid = (String, String);

/// Fewest mean grain sizes across a specimen: fewer, and the grains are the specimen.
const MIN_GRAINS_ACROSS: f64 = 8.0;

impl TestSpec {
    /// The lab conditions these settings give (SI units).
    pub fn conditions(&self) -> crate::lab::Conditions {
        crate::lab::Conditions {
            sigma3: self.sigma3_mpa.iter().map(|s| s * 1e6).collect(),
            dp: self.dp_mpa.map(|d| d * 1e6),
            pore_pressure: self.pore_pressure_mpa.unwrap_or(0.0) * 1e6,
        }
    }

    /// `setup` with this test's specimen size where the file states one.
    pub fn sized(&self, setup: &crate::lab::LabSetup) -> crate::lab::LabSetup {
        let mut s = setup.clone();
        let mm = |v: Option<f64>, default: f64| v.map_or(default, |v| v * 1e-3);
        s.rect_width = mm(self.width_mm, s.rect_width);
        s.rect_height = mm(self.height_mm, s.rect_height);
        s.disc_diameter = mm(self.diameter_mm, s.disc_diameter);
        s
    }

    /// Checks the conditions and the size of `test` on grains of `grain_mm`: the field that
    /// is wrong, and what was expected.
    fn validate(&self, test: TestKind, grain_mm: f64) -> std::result::Result<(), Invalid> {
        let bad = |f: &str, msg: String| Err((f.to_string(), msg));
        for (k, &s) in self.sigma3_mpa.iter().enumerate() {
            if !(s.is_finite() && (0.0..=200.0).contains(&s)) {
                return bad(
                    &format!("sigma3_mpa[{k}]"),
                    format!("expected 0..200 MPa, got {s}"),
                );
            }
        }
        self.validate_size(test, grain_mm)?;
        if test == TestKind::Envelope && self.sigma3_mpa.len() == 1 {
            return bad(
                "sigma3_mpa",
                "expected at least two values for envelope".into(),
            );
        }
        if let Some(dp) = self.dp_mpa {
            if !(dp.is_finite() && dp > 0.0) {
                return bad("dp_mpa", format!("expected a pressure > 0 MPa, got {dp}"));
            }
        }
        if let Some(p) = self.pore_pressure_mpa {
            let s3 = self.sigma3_mpa.first().copied().unwrap_or(10.0);
            if !(p.is_finite() && (0.0..=s3).contains(&p)) {
                return bad(
                    "pore_pressure_mpa",
                    format!("expected 0..σ3 = {s3} MPa, got {p}"),
                );
            }
        }
        Ok(())
    }

    /// Checks the size fields of `test` against its specimen's shape and the grains.
    fn validate_size(&self, test: TestKind, grain_mm: f64) -> std::result::Result<(), Invalid> {
        let rectangle: fn(TestKind) -> bool = TestKind::is_rectangle;
        let disc: fn(TestKind) -> bool = TestKind::is_disc;
        let fields = [
            ("width_mm", self.width_mm, rectangle),
            ("height_mm", self.height_mm, rectangle),
            ("diameter_mm", self.diameter_mm, disc),
        ];
        for (field, value, takes) in fields {
            let Some(v) = value else { continue };
            if !takes(test) {
                let those: Vec<&str> = TestKind::ALL
                    .iter()
                    .filter(|t| takes(**t))
                    .map(|t| t.name())
                    .collect();
                return Err((
                    field.into(),
                    format!(
                        "a size the {test} test does not take; expected it only for {}",
                        those.join(", ")
                    ),
                ));
            }
            let least = MIN_GRAINS_ACROSS * grain_mm;
            if !(v.is_finite() && (least..=1000.0).contains(&v)) {
                return Err((
                    field.into(),
                    format!("expected {least}..1000 mm (at least {MIN_GRAINS_ACROSS} grains of {grain_mm} mm across), got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// One scalar target: a property of a test (optionally over another property of it, or in
/// log10), its laboratory value with tolerance, or bounds where no value is known.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub name: String,
    pub test: TestKind,
    /// A property key of the test, as `simulate --json` prints it (e.g. `UCS_MPa`).
    pub property: String,
    /// Divide by this property of the same test (e.g. CI over UCS).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub over: Option<String>,
    /// Compare log10 of the (relative) value, as permeabilities are.
    #[serde(default)]
    pub log10: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Half-width of acceptance, in the target's unit (log10 units with `log10`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tol: Option<f64>,
    /// Acceptable range where no value is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds: Option<[f64; 2]>,
    /// Which basis `value` is on: the 3-D laboratory's (default) or the model's plane
    /// strain. Only the moduli, ν, α and B differ between the two.
    #[serde(default, skip_serializing_if = "Basis::is_three_d")]
    pub basis: Basis,
    /// Unit of `value`, `tol` and `bounds`; must agree with the property's own.
    pub unit: String,
    pub source: String,
    #[serde(default = "one")]
    pub weight: f64,
    /// Set on the point targets a curve expands into.
    #[serde(skip)]
    pub curve: Option<curves::CurvePoint>,
}

fn one() -> f64 {
    1.0
}

/// The basis a target's value is on (docs/reference/physics.md §6).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Basis {
    /// A 3-D laboratory specimen's: what the tests report under the plain property keys.
    #[default]
    #[serde(rename = "3d")]
    ThreeD,
    /// The model's plane-strain slice: the `*_plane` keys.
    #[serde(rename = "plane")]
    Plane,
}

impl Basis {
    fn is_three_d(&self) -> bool {
        *self == Basis::ThreeD
    }

    /// The key under which a test reports `property` on this basis: `E_GPa` →
    /// `E_plane_GPa`, `nu` → `nu_plane` and so on; stresses, strengths, toughness and
    /// permeability are the same on both.
    pub fn key(self, property: &str) -> String {
        if self == Basis::ThreeD {
            return property.to_string();
        }
        match property.split_once('_') {
            Some((q, unit)) if PLANE_MODULI.contains(&q) && unit == "GPa" => {
                format!("{q}_plane_GPa")
            }
            None if PLANE_RATIOS.contains(&property) => format!("{property}_plane"),
            _ => property.to_string(),
        }
    }
}

/// The properties reported on both bases: moduli (`<q>_GPa`) and ratios.
const PLANE_MODULI: [&str; 4] = ["E", "K", "Ku", "Ks"];
const PLANE_RATIOS: [&str; 3] = ["nu", "alpha", "B"];

impl Target {
    /// Checks the target against the file's `tests`: the field that is wrong, and what was
    /// expected.
    fn validate(&self, tests: &BTreeMap<TestKind, TestSpec>) -> std::result::Result<(), Invalid> {
        let bad = |f: &str, msg: String| Err((f.to_string(), msg));
        if !tests.contains_key(&self.test) {
            let names: Vec<&str> = tests.keys().map(|t| t.name()).collect();
            return bad(
                "test",
                format!(
                    "`{}` is not among the file's tests ({})",
                    self.test,
                    names.join(", ")
                ),
            );
        }
        if self.test == TestKind::Undrained && self.key() == "B" {
            return bad(
                "property",
                "the 3-D B needs the drained and unjacketed moduli as well: use the poroelastic test, or \"basis\": \"plane\" for the undrained test's in-plane ΔP/Δσ".into(),
            );
        }
        let reported = crate::lab::properties(self.test, &tests[&self.test].conditions());
        for (field, key) in [("property", Some(self.key())), ("over", self.over_key())] {
            let Some(key) = key else { continue };
            if !reported.contains(&key) {
                return bad(
                    field,
                    format!(
                        "`{key}` is not a property of the {} test{}; expected one of {}",
                        self.test,
                        if self.basis.is_three_d() {
                            ""
                        } else {
                            " on the plane basis"
                        },
                        reported.join(", ")
                    ),
                );
            }
        }
        let own = match (&self.over, self.log10) {
            (_, true) => "log10",
            (Some(_), false) => "-",
            (None, false) => unit_of(&self.property),
        };
        if self.unit != own {
            return bad(
                "unit",
                format!(
                    "expected \"{own}\" for {}{}{}, got \"{}\"",
                    if self.log10 { "log10 " } else { "" },
                    self.property,
                    self.over
                        .as_ref()
                        .map_or(String::new(), |o| format!(" over {o}")),
                    self.unit
                ),
            );
        }
        self.validate_value()?;
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            return bad(
                "weight",
                format!("expected a weight >= 0, got {}", self.weight),
            );
        }
        Ok(())
    }

    /// A value with its tolerance, or bounds.
    fn validate_value(&self) -> std::result::Result<(), Invalid> {
        let bad = |f: &str, msg: String| Err((f.to_string(), msg));
        match (self.value, self.tol, self.bounds) {
            (Some(v), Some(tol), None) => {
                if !v.is_finite() {
                    return bad("value", format!("expected a finite number, got {v}"));
                }
                if !(tol.is_finite() && tol > 0.0) {
                    return bad("tol", format!("expected a tolerance > 0, got {tol}"));
                }
                Ok(())
            }
            (None, None, Some([lo, hi])) if !(lo.is_finite() && hi.is_finite() && lo < hi) => bad(
                "bounds",
                format!("expected [low, high] with low < high, got [{lo}, {hi}]"),
            ),
            (None, None, Some(_)) => Ok(()),
            _ => bad("value", "expected either value and tol, or bounds".into()),
        }
    }

    /// The test's property key this target reads (on its basis).
    pub fn key(&self) -> String {
        self.basis.key(&self.property)
    }

    /// The key of the property it is divided by, if any.
    pub fn over_key(&self) -> Option<String> {
        self.over.as_deref().map(|o| self.basis.key(o))
    }
}

/// The tests `targets` need, each once, in name order.
pub fn tests_of<'a>(targets: impl IntoIterator<Item = &'a Target>) -> Vec<TestKind> {
    let mut tests: Vec<TestKind> = targets.into_iter().map(|t| t.test).collect();
    tests.sort();
    tests.dedup();
    tests
}

/// The unit a property key carries as one of its `_`-separated words (`MPa`, `GPa`, `m2`,
/// `deg`, `MPa_m05`); a key with none is dimensionless, "-".
fn unit_of(property: &str) -> &'static str {
    let words: Vec<&str> = property.split('_').collect();
    let has = |w: &str| words.contains(&w);
    if has("MPa") && has("m05") {
        "MPa m^0.5"
    } else if has("MPa") {
        "MPa"
    } else if has("GPa") {
        "GPa"
    } else if has("m2") {
        "m2"
    } else if has("deg") {
        "deg"
    } else {
        "-"
    }
}

impl Targets {
    /// Every parameter by name, with its value in `values` (in the file's order).
    /// The indices of the free parameters, in the file's order.
    pub fn free(&self) -> Vec<usize> {
        (0..self.parameters.len())
            .filter(|&i| self.parameters[i].free)
            .collect()
    }

    pub fn named(&self, values: &[f64]) -> Vec<(ParamName, f64)> {
        self.parameters
            .iter()
            .map(|p| p.name)
            .zip(values.iter().copied())
            .collect()
    }

    pub fn from_file(path: &Path) -> Result<Self> {
        let src = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::bad(&src, "(file)", format!("cannot be read: {e}")))?;
        let mut t: Targets = parse_json(&src, &text)?;
        t.validate(&src)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let points = curves::expand(&t.curves, &t.tests, dir, &src)?;
        t.targets.extend(points);
        Ok(t)
    }

    /// Checks names, units and ranges, naming the first bad field.
    pub fn validate(&self, src: &str) -> Result<()> {
        let bad = |field: String, msg: String| Err(Error::bad(src, field, msg));
        if !(self.grain_size_mm.is_finite() && (0.5..=12.0).contains(&self.grain_size_mm)) {
            return bad(
                "grain_size_mm".into(),
                format!("expected 0.5..12 mm, got {}", self.grain_size_mm),
            );
        }
        if self.zones_per_side > crate::model::mesh::MAX_DIVISIONS {
            return bad(
                "zones_per_side".into(),
                format!(
                    "expected 0 (uniform-strain grains) to {} zone faces per grain side, got {}",
                    crate::model::mesh::MAX_DIVISIONS,
                    self.zones_per_side
                ),
            );
        }
        if self.tests.is_empty() {
            return bad("tests".into(), "expected at least one test".into());
        }
        for (name, spec) in &self.tests {
            if let Err((f, msg)) = spec.validate(*name, self.grain_size_mm) {
                return bad(format!("tests.{name}.{f}"), msg);
            }
        }
        if self.targets.is_empty() {
            return bad("targets".into(), "expected at least one target".into());
        }
        for (i, t) in self.targets.iter().enumerate() {
            if let Err((f, msg)) = t.validate(&self.tests) {
                return bad(format!("targets[{i}].{f}"), msg);
            }
        }
        for (i, p) in self.parameters.iter().enumerate() {
            if let Err((f, msg)) = p.validate() {
                return bad(format!("parameters[{i}].{f}"), msg);
            }
        }
        // Reports and the search find targets and parameters by name: one name, one item.
        let targets = self.targets.iter().map(|t| t.name.to_string());
        let parameters = self.parameters.iter().map(|p| p.name.to_string());
        for (list, names) in [
            ("targets", targets.collect::<Vec<_>>()),
            ("parameters", parameters.collect()),
        ] {
            if let Some((i, first)) = first_repeat(&names) {
                return bad(
                    format!("{list}[{i}].name"),
                    format!(
                        "`{}` is already {list}[{first}]'s; expected each name once",
                        names[i]
                    ),
                );
            }
        }
        Ok(())
    }
}

/// The first name in `names` that an earlier one repeats: its index and the earlier one's.
fn first_repeat(names: &[String]) -> Option<(usize, usize)> {
    names.iter().enumerate().find_map(|(i, n)| {
        names[..i]
            .iter()
            .position(|m| m == n)
            .map(|first| (i, first))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stated_specimen_size_replaces_the_default() {
        let spec = TestSpec {
            width_mm: Some(61.0),
            height_mm: Some(152.5),
            diameter_mm: Some(54.0),
            ..TestSpec::default()
        };
        let setup = spec.sized(&crate::lab::LabSetup::default());
        assert_eq!(
            (setup.rect_width, setup.rect_height, setup.disc_diameter),
            (0.061, 0.1525, 0.054)
        );
        let plain = TestSpec::default().sized(&crate::lab::LabSetup::default());
        assert_eq!((plain.rect_width, plain.disc_diameter), (0.06, 0.08));
    }

    #[test]
    fn a_plane_basis_reads_the_plane_strain_keys() {
        for (p, plane) in [
            ("E_GPa", "E_plane_GPa"),
            ("nu", "nu_plane"),
            ("K_GPa", "K_plane_GPa"),
            ("Ks_GPa", "Ks_plane_GPa"),
            ("alpha", "alpha_plane"),
            ("B", "B_plane"),
            ("UCS_MPa", "UCS_MPa"),
        ] {
            assert_eq!(Basis::Plane.key(p), plane);
            assert_eq!(Basis::ThreeD.key(p), p);
        }
    }
}
