//! Synthetic recordings: the model's own laboratory results (with any mechanisms switched
//! on), with noise, written in the targets format as a laboratory's would be: tolerances of
//! one standard deviation of the noise, and a specimen seed for the fit other than the
//! recordings' (no real rock matches the model's packing). The file says nothing of the
//! physics or the specimen that made it; the truth goes to a separate file.

use crate::error::{Error, Result};
use crate::farm::{self, Work};
use crate::lab::loading::Loading;
use crate::lab::{self, LabSetup, TestKind};
use crate::model::params::MicroParams;
use crate::random::normal;
use crate::targets::curves::{resample, series};
use crate::targets::TestSpec;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// What to synthesise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recipe {
    pub params: MicroParams,
    /// Relative noise (standard deviation over the value; decades for log10 quantities).
    pub noise: f64,
    /// Specimen (and noise) seed of the recordings.
    pub seed: u64,
    /// Specimen seed the written file asks the fit to use.
    pub fit_seed: u64,
    pub grain_size_mm: f64,
    /// Tests to record (default: all that the diagnosis reads).
    pub tests: Vec<TestKind>,
    /// σ3 of the envelope's biaxial tests (MPa).
    pub envelope: Vec<f64>,
}

/// What a recording keeps of one simulated test: its properties and the series its curves
/// are drawn from.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Recorded {
    #[serde(deserialize_with = "crate::output::json::non_finite::nan_map")]
    pub properties: BTreeMap<String, f64>,
    #[serde(deserialize_with = "crate::output::json::non_finite::nan_series")]
    pub series: BTreeMap<String, Vec<(f64, f64)>>,
}

/// Synth's kind of work for the farm: one test of the recipe, answered by its recording.
pub struct Recordings;

impl Work for Recordings {
    const KIND: u8 = 1;
    type File = Recipe;
    type Job = TestKind;
    type Answer = Recorded;

    fn write_file(recipe: &Recipe) -> Vec<u8> {
        serde_json::to_vec(recipe).expect("recipes serialise")
    }

    fn read_file(text: &[u8]) -> std::result::Result<Recipe, serde_json::Error> {
        serde_json::from_slice(text)
    }

    fn run(recipe: &Recipe, &test: &TestKind) -> Recorded {
        let setup = LabSetup {
            params: recipe.params.clone(),
            seed: recipe.seed,
            grain_size: recipe.grain_size_mm * 1e-3,
            loading: Loading::default().up_to_failure(),
            ..LabSetup::default()
        };
        let o = lab::run(test, &setup, &spec(test, &recipe.envelope).conditions());
        let series = CURVES
            .iter()
            .filter(|c| c.1 == test)
            .filter_map(|&(_, _, k, _)| series(&o, k).map(|pts| (k.to_string(), pts)))
            .collect();
        Recorded {
            properties: o.properties,
            series,
        }
    }

    fn describe(test: &TestKind) -> String {
        format!("the {test} recording")
    }
}

/// The tests recorded by default, with their conditions.
pub fn default_tests() -> Vec<TestKind> {
    vec![
        TestKind::Ucs,
        TestKind::Brazilian,
        TestKind::Envelope,
        TestKind::Permeability,
        TestKind::Poroelastic,
    ]
}

/// σ3 series of the recorded envelope when none is given (MPa).
pub const DEFAULT_ENVELOPE: [f64; 3] = [5.0, 10.0, 20.0];

fn spec(test: TestKind, envelope: &[f64]) -> TestSpec {
    match test {
        TestKind::Envelope => TestSpec {
            sigma3_mpa: envelope.to_vec(),
            ..TestSpec::default()
        },
        TestKind::Permeability => TestSpec {
            sigma3_mpa: vec![10.0],
            dp_mpa: Some(5.0),
            ..TestSpec::default()
        },
        _ => TestSpec::default(),
    }
}

/// A scalar the synthesiser records.
struct Scalar<'a> {
    name: &'a str,
    test: TestKind,
    property: &'a str,
    over: Option<&'a str>,
    log10: bool,
    unit: &'a str,
}

const fn scalar(
    name: &'static str,
    test: TestKind,
    property: &'static str,
    over: Option<&'static str>,
    log10: bool,
    unit: &'static str,
) -> Scalar<'static> {
    Scalar {
        name,
        test,
        property,
        over,
        log10,
        unit,
    }
}

/// Scalar recordings (the envelope's peaks come from its σ3 series).
const SCALARS: [Scalar<'static>; 14] = [
    scalar("E", TestKind::Ucs, "E_GPa", None, false, "GPa"),
    scalar("nu", TestKind::Ucs, "nu", None, false, "-"),
    scalar("UCS", TestKind::Ucs, "UCS_MPa", None, false, "MPa"),
    scalar(
        "CI/UCS",
        TestKind::Ucs,
        "CI_MPa",
        Some("UCS_MPa"),
        false,
        "-",
    ),
    scalar(
        "CD/UCS",
        TestKind::Ucs,
        "CD_MPa",
        Some("UCS_MPa"),
        false,
        "-",
    ),
    scalar("Ti", TestKind::Brazilian, "Ti_MPa", None, false, "MPa"),
    scalar("k0", TestKind::Permeability, "k0_m2", None, true, "log10"),
    scalar(
        "kmin/k0",
        TestKind::Permeability,
        "kmin_m2",
        Some("k0_m2"),
        true,
        "log10",
    ),
    scalar(
        "kpost/k0",
        TestKind::Permeability,
        "kpost_m2",
        Some("k0_m2"),
        true,
        "log10",
    ),
    scalar(
        "K (drained)",
        TestKind::Poroelastic,
        "K_GPa",
        None,
        false,
        "GPa",
    ),
    scalar(
        "Ku (undrained)",
        TestKind::Poroelastic,
        "Ku_GPa",
        None,
        false,
        "GPa",
    ),
    scalar("Ks", TestKind::Poroelastic, "Ks_GPa", None, false, "GPa"),
    scalar("B", TestKind::Poroelastic, "B", None, false, "-"),
    scalar("alpha", TestKind::Poroelastic, "alpha", None, false, "-"),
];

/// Curve recordings: (name, test, curve kind, unit).
const CURVES: [(&str, TestKind, &str, &str); 6] = [
    ("UCS axial strain", TestKind::Ucs, "axial_strain", "1e-3"),
    (
        "UCS lateral strain",
        TestKind::Ucs,
        "lateral_strain",
        "1e-3",
    ),
    (
        "UCS acoustic emission (cumulative cracks / cracks at peak)",
        TestKind::Ucs,
        "crack_fraction",
        "-",
    ),
    ("k under load", TestKind::Permeability, "log10_k", "log10"),
    (
        "drained volumetric strain",
        TestKind::Poroelastic,
        "drained_volumetric_strain",
        "1e-3",
    ),
    (
        "undrained pore pressure",
        TestKind::Poroelastic,
        "undrained_pore_pressure",
        "MPa",
    ),
];

/// Smallest tolerance, relative (absolute decades for log10 values): below it, a low-noise
/// file would ask for more than one specimen of the model reproduces of another.
const MIN_TOL: f64 = 0.05;
const MIN_TOL_DECADES: f64 = 0.25;

/// The default parameter space of a synthesised file: every contact scalar and both
/// apertures free over LdB-wide bounds, starting at the defaults.
fn parameter_space() -> Value {
    json!([
        { "name": "contact.stiffness_n", "initial": 5.0, "bounds": [1.0, 30.0], "scale": "log" },
        { "name": "contact.ks_kn", "initial": 0.5, "bounds": [0.1, 1.0] },
        { "name": "contact.tensile_mpa", "initial": 18.0, "bounds": [3.0, 50.0], "scale": "log" },
        { "name": "contact.cc_tc", "initial": 1.6, "bounds": [0.5, 5.0], "scale": "log" },
        { "name": "contact.phi_c_deg", "initial": 40.0, "bounds": [30.0, 70.0] },
        { "name": "contact.phi_res_deg", "initial": 25.0, "bounds": [10.0, 30.0] },
        { "name": "contact.kic_scale", "initial": 2.0, "bounds": [0.5, 5.0], "scale": "log" },
        { "name": "hydraulics.a0_um", "initial": 0.2, "bounds": [0.05, 1.0], "scale": "log" },
        { "name": "hydraulics.ares_um", "initial": 0.05, "bounds": [0.01, 0.2], "scale": "log" }
    ])
}

/// Stress levels of a curve's recorded points: 10 % … 90 % of its largest abscissa.
fn levels(pts: &[(f64, f64)]) -> Vec<f64> {
    let top = pts.iter().map(|p| p.0).fold(0.0, f64::max);
    (1..=9)
        .map(|k| (top * k as f64 / 10.0 * 10.0).round() / 10.0)
        .collect()
}

/// Runs the recipe's tests and writes (targets file, truth file) as JSON.
pub fn synthesise(recipe: &Recipe) -> Result<(Value, Value)> {
    recipe.validate()?;
    let recorded: BTreeMap<TestKind, Recorded> = recipe
        .tests
        .iter()
        .copied()
        .zip(farm::run::<Recordings>(recipe, &recipe.tests))
        .collect();
    // One stream of noise: the scalars draw first, then the curves.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(recipe.seed ^ 0x0005_1a7e_u64);
    let targets = scalar_targets(recipe, &recorded, &mut rng);
    let curves = curve_targets(recipe.noise, &recorded, &mut rng);
    let tests: BTreeMap<TestKind, TestSpec> = recipe
        .tests
        .iter()
        .map(|&t| (t, spec(t, &recipe.envelope)))
        .collect();
    let file = json!({
        "material": "Synthetic recordings",
        "seed": recipe.fit_seed,
        "grain_size_mm": recipe.grain_size_mm,
        "tests": tests,
        "targets": targets,
        "curves": curves,
        "parameters": parameter_space(),
    });
    let truth = json!({
        "params": recipe.params,
        "physics": crate::model::physics::MECHANISMS.iter()
            .filter(|m| *(m.field)(&mut recipe.params.physics.clone()) > 0.0)
            .map(|m| m.id).collect::<Vec<_>>(),
        "noise": recipe.noise,
        "seed": recipe.seed,
        "fit_seed": recipe.fit_seed,
    });
    Ok((file, truth))
}

impl Recipe {
    /// Refuses a recipe that cannot make recordings, before anything runs.
    fn validate(&self) -> Result<()> {
        let recipe = self;
        recipe.params.validate("--params")?;
        if !(recipe.noise.is_finite() && (0.0..=0.5).contains(&recipe.noise)) {
            return Err(Error::bad(
                "command line",
                "--noise",
                format!("expected 0..0.5, got {}", recipe.noise),
            ));
        }
        if recipe.envelope.len() < 2
            || recipe
                .envelope
                .iter()
                .any(|s| !(s.is_finite() && (0.0..=200.0).contains(s)))
        {
            return Err(Error::bad(
                "command line",
                "--sigma3",
                "expected at least two confining stresses of 0..200 MPa",
            ));
        }
        Ok(())
    }
}

/// The scalar targets of the recordings, each value with its noise drawn from `rng`.
fn scalar_targets(
    recipe: &Recipe,
    recorded: &BTreeMap<TestKind, Recorded>,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<Value> {
    let noise = recipe.noise;
    let peaks: Vec<(String, String)> = recipe
        .envelope
        .iter()
        .map(|s3| {
            (
                format!("peak at sigma3 = {s3}"),
                // The key the envelope reports for this σ3, as its conditions give it.
                lab::biaxial::peak_key(s3 * 1e6),
            )
        })
        .collect();
    let envelope_scalars = peaks.iter().map(|(name, property)| Scalar {
        name,
        test: TestKind::Envelope,
        property,
        over: None,
        log10: false,
        unit: "MPa",
    });
    let mut targets = Vec::new();
    for Scalar {
        name,
        test,
        property,
        over,
        log10,
        unit,
    } in SCALARS.into_iter().chain(envelope_scalars)
    {
        let Some(o) = recorded.get(&test) else {
            continue;
        };
        let Some(&v) = o.properties.get(property) else {
            continue;
        };
        let v = match over {
            Some(d) => v / o.properties.get(d).copied().unwrap_or(f64::NAN),
            None => v,
        };
        let v = if log10 { v.log10() } else { v };
        if !v.is_finite() {
            continue;
        }
        let (value, tol) = if log10 {
            (v + noise * normal(rng), noise.max(MIN_TOL_DECADES))
        } else {
            (
                v * (1.0 + noise * normal(rng)),
                noise.max(MIN_TOL) * v.abs(),
            )
        };
        let mut t = json!({ "name": name, "test": test, "property": property,
            "value": round(value), "tol": round(tol), "unit": unit, "source": "synthetic recording" });
        if let Some(d) = over {
            t["over"] = json!(d);
        }
        if log10 {
            t["log10"] = json!(true);
        }
        targets.push(t);
    }
    targets
}

/// The curve targets of the recordings, each point with its noise drawn from `rng`.
fn curve_targets(
    noise: f64,
    recorded: &BTreeMap<TestKind, Recorded>,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<Value> {
    let mut curves = Vec::new();
    for (name, test, kind, unit) in CURVES {
        let Some(pts) = recorded.get(&test).and_then(|r| r.series.get(kind)) else {
            continue;
        };
        let xs = if kind.starts_with("drained") || kind.starts_with("undrained") {
            pts.iter().map(|p| p.0).filter(|&x| x > 0.0).collect()
        } else {
            levels(pts)
        };
        let ys: Vec<f64> = xs.iter().filter_map(|&x| resample(pts, x)).collect();
        let scale = ys.iter().map(|y| y.abs()).fold(0.0, f64::max);
        let tol = if unit == "log10" {
            noise.max(MIN_TOL_DECADES)
        } else {
            noise.max(MIN_TOL) * scale
        };
        let points: Vec<[f64; 2]> = xs
            .iter()
            .zip(&ys)
            .map(|(&x, &y)| {
                let e = normal(rng);
                let y = if unit == "log10" {
                    y + noise * e
                } else {
                    y + noise * e * y.abs()
                };
                [x, round(y)]
            })
            .collect();
        if tol > 0.0 && points.len() >= 2 {
            curves.push(
                json!({ "name": name, "test": test, "curve": kind, "points": points,
                "tol": round(tol), "unit": unit, "source": "synthetic recording" }),
            );
        }
    }
    curves
}

/// Six significant digits: recordings, not bit patterns.
fn round(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let mag = 10f64.powi(5 - v.abs().log10().floor() as i32);
    (v * mag).round() / mag
}
