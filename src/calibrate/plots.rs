//! The figures of a calibration report (runs/NAME/plots/*.svg): the best model's curves
//! against the laboratory targets, and the misfit history.

use super::job::Tests;
use crate::farm::Work;
use crate::lab::{Outcome, TestKind};
use crate::output::plot::{LinePlot, RatioBars, Series};
use crate::targets::misfit::{achieved, TestProperties};
use crate::targets::simulate::run_outcome;
use crate::targets::space::setup_for;
use crate::targets::{Target, Targets};

/// The target on `test`'s `property` (not a ratio), if the file has one.
fn target<'a>(targets: &'a Targets, test: TestKind, property: &str) -> Option<&'a Target> {
    targets
        .targets
        .iter()
        .find(|t| t.test == test && t.property == property)
}

/// The laboratory value of a stress target in MPa, resolving "fraction of UCS" targets with
/// the UCS target.
fn stress_target(targets: &Targets, property: &str) -> Option<f64> {
    let t = target(targets, TestKind::Ucs, property)?;
    let v = t.value?;
    match t.over.as_deref() {
        None => Some(v),
        Some(over) => Some(v * target(targets, TestKind::Ucs, over)?.value?),
    }
}

fn horizontal(name: &str, y: f64, x: (f64, f64)) -> Series {
    Series::dashed(name, vec![(x.0, y), (x.1, y)])
}

/// UCS stress–strain (axial, lateral, volumetric) with the target modulus line and the target
/// CI, CD and UCS levels.
pub fn ucs_curves(ucs: &Outcome, targets: &Targets) -> String {
    let Some(r) = ucs.records.first() else {
        return String::new();
    };
    let pts = |f: &dyn Fn(&crate::lab::loading::Sample) -> f64| {
        r.samples
            .iter()
            .map(|s| (f(s) * 1e3, s.axial_stress / 1e6))
            .collect::<Vec<_>>()
    };
    let axial = pts(&|s| s.axial_strain);
    let lateral = pts(&|s| s.lateral_strain);
    let span = lateral
        .iter()
        .chain(&axial)
        .fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.0), hi.max(p.0)));
    let mut series = vec![
        Series::line("model: axial", axial),
        Series::line("model: lateral", lateral),
        Series::line("model: volumetric", pts(&|s| s.volumetric_strain)),
    ];
    if let (Some(e), Some(ucs_t)) = (
        target(targets, TestKind::Ucs, "E_GPa").and_then(|t| t.value),
        stress_target(targets, "UCS_MPa"),
    ) {
        series.push(Series::dashed(
            format!("target E = {e} GPa"),
            vec![(0.0, 0.0), (ucs_t / e, ucs_t)],
        ));
    }
    for (key, label) in [
        ("CI_MPa", "target CI"),
        ("CD_MPa", "target CD"),
        ("UCS_MPa", "target UCS"),
    ] {
        if let Some(v) = stress_target(targets, key) {
            series.push(horizontal(&format!("{label} = {v:.0} MPa"), v, span));
        }
    }
    LinePlot {
        title: "UCS: best model against the laboratory targets".into(),
        x_label: "strain (10⁻³; lateral negative)".into(),
        y_label: "axial stress (MPa)".into(),
        series,
    }
    .to_svg()
}

/// Cumulative crack counts against axial stress in the UCS test, CI and CD (model and target)
/// marked.
pub fn crack_counts(ucs: &Outcome, targets: &Targets) -> String {
    let Some(r) = ucs.records.first() else {
        return String::new();
    };
    // Up to the peak: after it the stress falls and the counts would fold back.
    let pre = &r.samples[..=r.peak.min(r.samples.len().saturating_sub(1))];
    let count = |f: &dyn Fn(&crate::lab::loading::Sample) -> usize| {
        pre.iter()
            .map(|s| (s.axial_stress / 1e6, f(s) as f64))
            .collect::<Vec<_>>()
    };
    let top = pre.last().map_or(1.0, |s| {
        (s.tensile_cracks + s.shear_cracks + s.mixed_cracks) as f64
    });
    let mut series = vec![
        Series::line("tensile", count(&|s| s.tensile_cracks)),
        Series::line("shear", count(&|s| s.shear_cracks)),
        Series::line(
            "all",
            count(&|s| s.tensile_cracks + s.shear_cracks + s.mixed_cracks),
        ),
    ];
    let vertical = |name: String, x: f64| Series::dashed(name, vec![(x, 0.0), (x, top)]);
    for key in ["CI_MPa", "CD_MPa"] {
        let short = key.trim_end_matches("_MPa");
        if let Some(&v) = ucs.properties.get(key) {
            series.push(vertical(format!("model {short} = {v:.0} MPa"), v));
        }
        if let Some(v) = stress_target(targets, key) {
            series.push(vertical(format!("target {short} = {v:.0} MPa"), v));
        }
    }
    LinePlot {
        title: "UCS: cumulative cracks against axial stress (to the peak)".into(),
        x_label: "axial stress (MPa)".into(),
        y_label: "cracks".into(),
        series,
    }
    .to_svg()
}

/// Peak strength against confinement: the model's biaxial (and UCS) peaks against the
/// laboratory points with their tolerances.
pub fn envelope(props: &TestProperties, targets: &Targets) -> String {
    use crate::lab::biaxial::PEAK_KEY as KEY;
    let mut model: Vec<(f64, f64)> = props
        .get(&TestKind::Ucs)
        .and_then(|p| p.get("UCS_MPa"))
        .map(|&v| (0.0, v))
        .into_iter()
        .collect();
    if let Some(p) = props.get(&TestKind::Envelope) {
        for (k, &v) in p {
            if let Some(s3) = k.strip_prefix(KEY).and_then(|s| s.parse::<f64>().ok()) {
                model.push((s3, v));
            }
        }
    }
    model.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut lab = Vec::new();
    let mut bars = Vec::new();
    for t in &targets.targets {
        let s3 = match (t.test, t.property.as_str()) {
            (TestKind::Ucs, "UCS_MPa") => Some(0.0),
            (TestKind::Envelope, p) => p.strip_prefix(KEY).and_then(|s| s.parse::<f64>().ok()),
            _ => None,
        };
        if let (Some(s3), Some(v), Some(tol), None) = (s3, t.value, t.tol, &t.over) {
            lab.push((s3, v));
            bars.push(Series::dashed("", vec![(s3, v - tol), (s3, v + tol)]));
        }
    }
    let mut series = vec![
        Series::line("model peak", model),
        Series::markers("laboratory (± tolerance)", lab),
    ];
    series.extend(bars);
    LinePlot {
        title: "strength envelope: peak axial stress against confinement".into(),
        x_label: "σ3 (MPa)".into(),
        y_label: "peak σ1 (MPa)".into(),
        series,
    }
    .to_svg()
}

/// log10 k against deviatoric stress with the laboratory stages (k0, the fall before CI, the
/// post-peak rise) as levels.
pub fn permeability(perm: &Outcome, targets: &Targets) -> String {
    let Some(c) = perm.curves.iter().find(|c| c.name == "permeability") else {
        return String::new();
    };
    let pts: Vec<(f64, f64)> = c.rows.iter().map(|r| (r[2], r[4])).collect();
    let span = pts
        .iter()
        .fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.0), hi.max(p.0)));
    let mut series = vec![Series::line("model k (steady flow)", pts)];
    let k0 = target(targets, TestKind::Permeability, "k0_m2").and_then(|t| t.value);
    if let Some(k0) = k0 {
        series.push(horizontal(&format!("target k0 = 1e{k0}"), k0, span));
        for t in targets.targets.iter().filter(|t| {
            t.test == TestKind::Permeability && t.over.as_deref() == Some("k0_m2") && t.log10
        }) {
            if let Some(v) = t.value {
                series.push(horizontal(&format!("target {}", t.name), k0 + v, span));
            }
        }
    }
    LinePlot {
        title: "permeability under load: best model against the laboratory stages".into(),
        x_label: "deviatoric stress σ1 − σ3 (MPa)".into(),
        y_label: "log10 k (m²)".into(),
        series,
    }
    .to_svg()
}

/// Hydro-mechanical constants (B, K, Ks, α, …) as model ÷ laboratory bars.
pub fn poroelastic(props: &TestProperties, targets: &Targets) -> String {
    let bars = targets
        .targets
        .iter()
        .filter(|t| t.test.is_hydrostatic())
        .filter_map(|t| {
            let a = achieved(t, props);
            let (mid, lo, hi) = match (t.value, t.tol, t.bounds) {
                (Some(v), Some(tol), _) => (v, v - tol, v + tol),
                (_, _, Some([lo, hi])) => (0.5 * (lo + hi), lo, hi),
                _ => return None,
            };
            (mid != 0.0).then(|| (t.name.clone(), a / mid, lo / mid, hi / mid))
        })
        .collect();
    RatioBars {
        title: "poroelastic constants: best model against the laboratory".into(),
        bars,
    }
    .to_svg()
}

/// Misfit of every evaluation (log10), stage by stage, with the best so far.
pub fn misfit_history(history: &[(String, f64)]) -> String {
    let mut series: Vec<Series> = Vec::new();
    for (k, (stage, m)) in history.iter().enumerate() {
        let p = (k as f64 + 1.0, m.max(1e-6).log10());
        match series.iter_mut().find(|s| &s.name == stage) {
            Some(s) => s.points.push(p),
            None => series.push(Series::markers(stage.clone(), vec![p])),
        }
    }
    LinePlot {
        title: "misfit of each evaluation (each stage against its own targets)".into(),
        x_label: "evaluation".into(),
        y_label: "log10 misfit".into(),
        series,
    }
    .to_svg()
}

/// The figures drawn from a test's curves, re-run at the fit's parameters (the log keeps
/// properties only): a kind of work for the farm, answered by (file name, SVG) pairs.
pub struct Figures;

impl Work for Figures {
    const KIND: u8 = 2;
    /// The targets file and the parameters to draw at.
    type File = (Targets, Vec<f64>);
    type Job = TestKind;
    type Answer = Vec<(String, String)>;

    fn write_file((targets, params): &(Targets, Vec<f64>)) -> Vec<u8> {
        let file: serde_json::Value =
            serde_json::from_slice(&Tests::write_file(targets)).expect("targets serialise");
        let bits: Vec<u64> = params.iter().map(|v| v.to_bits()).collect();
        serde_json::to_vec(&(file, bits)).expect("figures' file serialises")
    }

    fn read_file(text: &[u8]) -> Result<(Targets, Vec<f64>), serde_json::Error> {
        let (file, bits): (serde_json::Value, Vec<u64>) = serde_json::from_slice(text)?;
        let targets = Tests::read_file(&serde_json::to_vec(&file)?)?;
        Ok((targets, bits.into_iter().map(f64::from_bits).collect()))
    }

    fn run((targets, params): &(Targets, Vec<f64>), test: &TestKind) -> Vec<(String, String)> {
        let Ok(o) = run_outcome(targets, &setup_for(targets, params), *test) else {
            return Vec::new();
        };
        let figures = match test {
            TestKind::Ucs => vec![
                ("ucs-stress-strain.svg", ucs_curves(&o, targets)),
                ("ucs-crack-counts.svg", crack_counts(&o, targets)),
            ],
            TestKind::Permeability => {
                vec![("permeability-k-stress.svg", permeability(&o, targets))]
            }
            _ => Vec::new(),
        };
        figures
            .into_iter()
            .map(|(name, svg)| (name.to_string(), svg))
            .collect()
    }

    fn describe(test: &TestKind) -> String {
        format!("the {test} figures")
    }
}
