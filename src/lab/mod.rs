//! Laboratory tests: each turns a setup into an outcome (properties plus the recordings).

pub mod analysis;
pub mod bench;
pub mod biaxial;
pub mod brazilian;
pub mod cscbd;
pub mod hydrostatic;
pub mod loading;
pub mod permeability;
pub mod ucs;

use crate::flow::network::FlowNetwork;
use crate::flow::steady::Hydraulics;
use crate::flow::PressureField;
use crate::model::params::MicroParams;
use crate::model::physics::MechanismId;
use crate::model::Model;
use crate::solver::Solver;
use crate::specimen::mineral::Mineral;
use crate::specimen::{Shape, Specimen, SpecimenSpec};
use loading::{Loading, Record};
use serde::Serialize;
use std::collections::BTreeMap;

/// The laboratory tests. Written in files and on the command line by [`TestKind::name`],
/// and ordered by it (a targets file's tests run and print in that order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TestKind {
    Brazilian,
    Ucs,
    Biaxial,
    /// Biaxial tests at several σ3 and the strength envelope through their peaks.
    Envelope,
    CscbdI,
    CscbdII,
    /// Biaxial test with axial steady flow measured along the way.
    Permeability,
    Undrained,
    Drained,
    Unjacketed,
    /// The three hydrostatic tests and α.
    Poroelastic,
}

impl TestKind {
    pub const ALL: [TestKind; 11] = [
        TestKind::Brazilian,
        TestKind::Ucs,
        TestKind::Biaxial,
        TestKind::Envelope,
        TestKind::CscbdI,
        TestKind::CscbdII,
        TestKind::Permeability,
        TestKind::Undrained,
        TestKind::Drained,
        TestKind::Unjacketed,
        TestKind::Poroelastic,
    ];

    pub fn name(self) -> &'static str {
        match self {
            TestKind::Brazilian => "brazilian",
            TestKind::Ucs => "ucs",
            TestKind::Biaxial => "biaxial",
            TestKind::Envelope => "envelope",
            TestKind::CscbdI => "cscbd-i",
            TestKind::CscbdII => "cscbd-ii",
            TestKind::Permeability => "permeability",
            TestKind::Undrained => "undrained",
            TestKind::Drained => "drained",
            TestKind::Unjacketed => "unjacketed",
            TestKind::Poroelastic => "poroelastic",
        }
    }

    /// The hydrostatic tests: no platens, no loading curve.
    pub fn is_hydrostatic(self) -> bool {
        matches!(
            self,
            TestKind::Undrained | TestKind::Drained | TestKind::Unjacketed | TestKind::Poroelastic
        )
    }

    /// Tests on a rectangular specimen between platens (the others are discs or hydrostatic).
    pub fn is_rectangle(self) -> bool {
        matches!(
            self,
            TestKind::Ucs | TestKind::Biaxial | TestKind::Envelope | TestKind::Permeability
        )
    }

    /// Tests whose results depend on the joints' fluid.
    pub fn is_hydraulic(self) -> bool {
        self == TestKind::Permeability || self.is_hydrostatic()
    }

    /// Whether mechanism `m` can change this test's results (where it cannot, the test
    /// gives exactly the base model's).
    pub fn feels(self, m: MechanismId) -> bool {
        match m {
            MechanismId::MatrixStorage => {
                matches!(self, TestKind::Undrained | TestKind::Poroelastic)
            }
            MechanismId::PlatenFriction => !self.is_hydrostatic(),
            MechanismId::CrackClosure
            | MechanismId::BilinearEnvelope
            | MechanismId::ShearDilation
            | MechanismId::Heterogeneity => true,
        }
    }

    /// Tests on a disc.
    pub fn is_disc(self) -> bool {
        matches!(
            self,
            TestKind::Brazilian | TestKind::CscbdI | TestKind::CscbdII
        )
    }
}

impl std::fmt::Display for TestKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TestKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        TestKind::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = TestKind::ALL.iter().map(|t| t.name()).collect();
                format!("unknown test {s:?}; expected one of {}", names.join(", "))
            })
    }
}

impl PartialOrd for TestKind {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for TestKind {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.name().cmp(other.name())
    }
}

impl Serialize for TestKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for TestKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = std::borrow::Cow::<str>::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// Everything a test needs besides its own conditions.
#[derive(Clone, Debug)]
pub struct LabSetup {
    pub params: MicroParams,
    pub seed: u64,
    /// Mean grain size (m).
    pub grain_size: f64,
    /// UCS / biaxial specimen (m).
    pub rect_width: f64,
    pub rect_height: f64,
    /// Brazilian and CSCBD disc diameter (m).
    pub disc_diameter: f64,
    pub lloyd_iterations: usize,
    /// Zone faces per grain side (the grains' mesh, [`crate::model::mesh`]).
    pub zone_divisions: usize,
    pub hydraulics: Hydraulics,
    /// One mineral for every grain (verification); None for LdB's composition.
    pub mineral: Option<Mineral>,
    pub loading: Loading,
}

impl Default for LabSetup {
    fn default() -> Self {
        Self {
            params: MicroParams::default(),
            seed: 1,
            grain_size: 0.0032,
            rect_width: 0.06,
            rect_height: 0.15,
            disc_diameter: 0.08,
            lloyd_iterations: 5,
            zone_divisions: crate::model::mesh::DEFAULT_DIVISIONS,
            hydraulics: Hydraulics::default(),
            mineral: None,
            loading: Loading::default(),
        }
    }
}

impl LabSetup {
    /// The model of a specimen of `shape` with these parameters.
    pub fn model(&self, shape: Shape) -> Model {
        let spec = SpecimenSpec {
            shape,
            grain_size: self.grain_size,
            seed: self.seed,
            lloyd_iterations: self.lloyd_iterations,
            mineral: self.mineral,
        };
        Model::zoned(Specimen::build(&spec), &self.params, self.zone_divisions)
    }

    pub fn rectangle(&self) -> Shape {
        Shape::Rectangle {
            width: self.rect_width,
            height: self.rect_height,
        }
    }
}

/// A table measured alongside a test (written as CSV).
pub struct Curve {
    pub name: String,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

/// What a test produced: named properties (keys carry units), its recordings and any curves
/// measured alongside.
pub struct Outcome {
    pub test: TestKind,
    pub properties: BTreeMap<String, f64>,
    pub records: Vec<Record>,
    pub curves: Vec<Curve>,
    /// The flow network and its last pressure field, for tests with flow.
    pub flow: Option<(FlowNetwork, PressureField)>,
    /// Final states of runs that are not platen recordings (hydrostatic tests).
    pub states: Vec<Solver>,
}

impl Outcome {
    pub fn new(test: TestKind, records: Vec<Record>) -> Self {
        Self {
            test,
            properties: BTreeMap::new(),
            records,
            curves: Vec::new(),
            flow: None,
            states: Vec::new(),
        }
    }

    pub fn set(&mut self, key: &str, value: f64) {
        self.properties.insert(key.to_string(), value);
    }

    /// Totals over the recordings: grains, contacts, steps, tensile and shear cracks.
    pub fn counts(&self) -> BTreeMap<&'static str, u64> {
        let mut c = BTreeMap::new();
        let solvers: Vec<&Solver> = self
            .records
            .iter()
            .map(|r| &r.solver)
            .chain(self.states.iter())
            .collect();
        let first = solvers.first().map(|s| &s.model);
        c.insert("grains", first.map_or(0, |m| m.grain_count()) as u64);
        c.insert("contacts", first.map_or(0, |m| m.contacts.len()) as u64);
        let mut steps = 0;
        let (mut t, mut s, mut m, mut broken) = (0, 0, 0, 0);
        for solver in solvers {
            steps += solver.steps;
            let k = solver.model.crack_counts();
            t += k.0;
            s += k.1;
            m += k.2;
            broken += solver.model.broken_contacts();
        }
        c.insert("steps", steps);
        c.insert("tensile_cracks", t as u64);
        c.insert("shear_cracks", s as u64);
        c.insert("mixed_cracks", m as u64);
        c.insert("broken_contacts", broken as u64);
        c
    }
}

/// Test conditions given on the command line.
#[derive(Clone, Debug, Default)]
pub struct Conditions {
    /// Confining stresses (Pa); biaxial and permeability use the first, envelope all.
    pub sigma3: Vec<f64>,
    /// Pressure difference across the specimen (Pa) for permeability.
    pub dp: Option<f64>,
    /// Pore pressure the joints are held at in a biaxial test (Pa).
    pub pore_pressure: f64,
}

/// Runs `test` under `setup`.
pub fn run(test: TestKind, setup: &LabSetup, cond: &Conditions) -> Outcome {
    let first = cond
        .sigma3
        .first()
        .copied()
        .unwrap_or(biaxial::DEFAULT_SIGMA3);
    match test {
        TestKind::Ucs => ucs::run(setup),
        TestKind::Biaxial => biaxial::run(setup, first, cond.pore_pressure),
        TestKind::Envelope => biaxial::envelope(setup, &cond.sigma3),
        TestKind::Brazilian => brazilian::run(setup),
        TestKind::CscbdI => cscbd::run(setup, cscbd::Mode::I),
        TestKind::CscbdII => cscbd::run(setup, cscbd::Mode::II),
        TestKind::Permeability => {
            permeability::run(setup, first, cond.dp.unwrap_or(permeability::DEFAULT_DP))
        }
        TestKind::Undrained => hydrostatic::run(setup, hydrostatic::Drainage::Undrained),
        TestKind::Drained => hydrostatic::run(setup, hydrostatic::Drainage::Drained),
        TestKind::Unjacketed => hydrostatic::run(setup, hydrostatic::Drainage::Unjacketed),
        TestKind::Poroelastic => hydrostatic::poroelastic(setup),
    }
}

/// The property keys [`run`] reports for `test` under `cond`: what a target may name. A test
/// leaves one out where it could not be measured (kmin where k never fell, the envelope's
/// line where fewer than two peaks were reached), never reports another.
pub fn properties(test: TestKind, cond: &Conditions) -> Vec<String> {
    const COMPRESSION: [&str; 4] = ["sigma3_MPa", "peak_MPa", "CI_MPa", "CD_MPa"];
    let keys: Vec<&str> = match test {
        TestKind::Ucs => vec![
            "E_GPa",
            "nu",
            "E_plane_GPa",
            "nu_plane",
            "UCS_MPa",
            "CI_MPa",
            "CD_MPa",
        ],
        TestKind::Biaxial if cond.pore_pressure != 0.0 => [
            &COMPRESSION[..],
            &["pore_pressure_MPa", "effective_peak_MPa"],
        ]
        .concat(),
        TestKind::Biaxial => COMPRESSION.to_vec(),
        TestKind::Envelope => {
            let peaks = biaxial::envelope_series(&cond.sigma3)
                .into_iter()
                .map(biaxial::peak_key);
            let line = ["sigma_c_MPa", "q", "c_MPa", "phi_deg"].map(String::from);
            return peaks.chain(line).collect();
        }
        TestKind::Brazilian => vec!["Ti_MPa"],
        TestKind::CscbdI => vec!["KIc_MPa_m05"],
        TestKind::CscbdII => vec!["KIIc_MPa_m05"],
        TestKind::Permeability => [
            &COMPRESSION[..],
            &[
                "k0_m2",
                "kmin_m2",
                "kpeak_m2",
                "kpost_m2",
                "failed_flow_solves",
            ],
        ]
        .concat(),
        TestKind::Undrained => vec!["Ku_GPa", "Ku_plane_GPa", "G_GPa", "B_plane"],
        TestKind::Drained => vec!["K_GPa", "K_plane_GPa", "G_GPa"],
        TestKind::Unjacketed => vec!["Ks_GPa", "Ks_plane_GPa"],
        TestKind::Poroelastic => vec![
            "K_GPa",
            "K_plane_GPa",
            "Ku_GPa",
            "Ku_plane_GPa",
            "Ks_GPa",
            "Ks_plane_GPa",
            "G_GPa",
            "B_plane",
            "B",
            "alpha",
            "alpha_plane",
            "K_check_GPa",
            "porosity",
        ],
    };
    keys.into_iter().map(String::from).collect()
}

const MPA: f64 = 1e6;
