//! Curve targets: laboratory curves (points inline or a CSV beside the targets file) compared
//! point by point with the model's curve resampled at the laboratory abscissae. Each curve
//! becomes one point target per laboratory point, so the misfit, the cache and the diagnosis
//! treat a curve's points like any other standardised residual; the points know their curve
//! and abscissa, so reports and the diagnosis can speak of segments.

use super::Target;
use crate::error::{Error, Result};
use crate::lab::{Outcome, TestKind};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A laboratory curve in the targets file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveTarget {
    pub name: String,
    pub test: TestKind,
    /// Which curve of the test: see [`KINDS`].
    pub curve: String,
    /// (x, y) points in the curve's units.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<[f64; 2]>>,
    /// Or a CSV file (x,y per line; a header line is skipped) relative to the targets file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub csv: Option<String>,
    /// Tolerance on y, in its unit.
    pub tol: f64,
    /// Unit of y; must be the curve's.
    pub unit: String,
    pub source: String,
    /// Weight of the whole curve: each of its n points weighs weight/√n (points along one
    /// curve are not independent).
    #[serde(default = "super::one")]
    pub weight: f64,
}

/// Where a point target sits on its curve.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CurvePoint {
    /// The curve's name in the targets file.
    pub curve: String,
    /// The curve kind (see [`KINDS`]).
    pub kind: String,
    pub x: f64,
}

/// The curves the model records: (tests, name, x and its unit, y unit).
pub const KINDS: [(&[TestKind], &str, &str, &str); 7] = [
    (
        &[TestKind::Ucs, TestKind::Biaxial],
        "axial_strain",
        "axial stress (MPa)",
        "1e-3",
    ),
    (
        &[TestKind::Ucs, TestKind::Biaxial],
        "lateral_strain",
        "axial stress (MPa)",
        "1e-3",
    ),
    (
        &[TestKind::Ucs, TestKind::Biaxial],
        "volumetric_strain",
        "axial stress (MPa)",
        "1e-3",
    ),
    (
        &[TestKind::Permeability],
        "log10_k",
        "deviatoric stress (MPa)",
        "log10",
    ),
    // Cumulative cracks (acoustic emission events) over their number at the peak.
    (
        &[TestKind::Ucs, TestKind::Biaxial],
        "crack_fraction",
        "axial stress (MPa)",
        "-",
    ),
    (
        &[TestKind::Drained, TestKind::Poroelastic],
        "drained_volumetric_strain",
        "confining stress (MPa)",
        "1e-3",
    ),
    (
        &[TestKind::Undrained, TestKind::Poroelastic],
        "undrained_pore_pressure",
        "confining stress (MPa)",
        "MPa",
    ),
];

/// The property key under which a test stores its curve `kind` resampled at `x`.
pub fn key(kind: &str, x: f64) -> String {
    format!("curve:{kind}@{x}")
}

fn read_points(c: &CurveTarget, dir: &Path, src: &str, field: &str) -> Result<Vec<[f64; 2]>> {
    match (&c.points, &c.csv) {
        (Some(p), None) => Ok(p.clone()),
        (None, Some(csv)) => {
            let path = dir.join(csv);
            let text = std::fs::read_to_string(&path).map_err(|e| {
                Error::bad(
                    src,
                    format!("{field}.csv"),
                    format!("cannot read {}: {e}", path.display()),
                )
            })?;
            let mut out = Vec::new();
            for (i, line) in text.lines().enumerate() {
                let cells: Vec<&str> = line.split(',').map(str::trim).collect();
                match cells.as_slice() {
                    [x, y] => match (x.parse::<f64>(), y.parse::<f64>()) {
                        (Ok(x), Ok(y)) => out.push([x, y]),
                        _ if i == 0 => {} // header
                        _ => {
                            return Err(Error::bad(
                                path.display().to_string(),
                                format!("line {}", i + 1),
                                format!("expected two numbers x,y, got `{line}`"),
                            ))
                        }
                    },
                    [""] => {}
                    _ => {
                        return Err(Error::bad(
                            path.display().to_string(),
                            format!("line {}", i + 1),
                            format!("expected two columns x,y, got `{line}`"),
                        ))
                    }
                }
            }
            Ok(out)
        }
        _ => Err(Error::bad(
            src,
            field,
            "expected exactly one of points or csv",
        )),
    }
}

/// The point targets of the file's curves, checked (test, kind, unit, tolerance, points).
pub fn expand(
    curves: &[CurveTarget],
    tests: &BTreeMap<TestKind, super::TestSpec>,
    dir: &Path,
    src: &str,
) -> Result<Vec<Target>> {
    let mut out = Vec::new();
    for (i, c) in curves.iter().enumerate() {
        let field = format!("curves[{i}]");
        let bad = |f: &str, msg: String| Error::bad(src, format!("{field}.{f}"), msg);
        c.validate(tests).map_err(|(f, msg)| bad(f, msg))?;
        let points = read_points(c, dir, src, &field)?;
        check_points(&points).map_err(|(f, msg)| bad(&f, msg))?;
        out.extend(c.point_targets(&points));
    }
    Ok(out)
}

impl CurveTarget {
    /// The curve's test, kind, unit, tolerance and weight; an error names the field.
    fn validate(
        &self,
        tests: &BTreeMap<TestKind, super::TestSpec>,
    ) -> std::result::Result<(), (&'static str, String)> {
        if !tests.contains_key(&self.test) {
            let msg = format!("`{}` is not among the file's tests", self.test);
            return Err(("test", msg));
        }
        let Some(kind) = KINDS.iter().find(|k| k.1 == self.curve) else {
            let names: Vec<&str> = KINDS.iter().map(|k| k.1).collect();
            let msg = format!(
                "unknown curve `{}`; expected one of {}",
                self.curve,
                names.join(", ")
            );
            return Err(("curve", msg));
        };
        if !kind.0.contains(&self.test) {
            let recording: Vec<&str> = kind.0.iter().map(|t| t.name()).collect();
            let msg = format!(
                "the {} test does not record {}; tests that do: {}",
                self.test,
                self.curve,
                recording.join(", ")
            );
            return Err(("curve", msg));
        }
        if self.unit != kind.3 {
            let msg = format!(
                "expected \"{}\" for {}, got \"{}\"",
                kind.3, self.curve, self.unit
            );
            return Err(("unit", msg));
        }
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(("tol", format!("expected a tolerance > 0, got {}", self.tol)));
        }
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            let msg = format!("expected a weight >= 0, got {}", self.weight);
            return Err(("weight", msg));
        }
        Ok(())
    }

    /// One point target per laboratory point, each weighing weight/√n.
    fn point_targets<'a>(&'a self, points: &'a [[f64; 2]]) -> impl Iterator<Item = Target> + 'a {
        let w = self.weight / (points.len() as f64).sqrt();
        points.iter().map(move |p| Target {
            name: format!("{} @ {}", self.name, p[0]),
            test: self.test,
            property: key(&self.curve, p[0]),
            over: None,
            log10: false,
            value: Some(p[1]),
            tol: Some(self.tol),
            bounds: None,
            basis: Default::default(),
            unit: self.unit.clone(),
            source: self.source.clone(),
            weight: w,
            curve: Some(CurvePoint {
                curve: self.name.clone(),
                kind: self.curve.clone(),
                x: p[0],
            }),
        })
    }
}

/// At least two points, each finite with x ≥ 0; an error names the point.
fn check_points(points: &[[f64; 2]]) -> std::result::Result<(), (String, String)> {
    if points.len() < 2 {
        let msg = format!("expected at least two points, got {}", points.len());
        return Err(("points".into(), msg));
    }
    for (k, p) in points.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite() && p[0] >= 0.0) {
            let msg = format!("expected finite [x >= 0, y], got [{}, {}]", p[0], p[1]);
            return Err((format!("points[{k}]"), msg));
        }
    }
    Ok(())
}

/// The model's curve `kind` in `outcome` as (x, y) along the loading path up to its peak
/// (past it the abscissa, a stress, turns back).
pub fn series(outcome: &Outcome, kind: &str) -> Option<Vec<(f64, f64)>> {
    let up_to_peak = |pts: Vec<(f64, f64)>| {
        let peak = pts
            .iter()
            .enumerate()
            .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
            .map_or(0, |(i, _)| i);
        pts[..=peak.min(pts.len().saturating_sub(1))].to_vec()
    };
    let hydrostatic = |name: &str, col: usize, scale: f64| {
        let c = outcome.curves.iter().find(|c| c.name == name)?;
        Some(c.rows.iter().map(|r| (r[0], r[col] * scale)).collect())
    };
    match kind {
        "axial_strain" | "lateral_strain" | "volumetric_strain" => {
            let r = outcome.records.first()?;
            let pts = r.samples[..=r.peak.min(r.samples.len() - 1)]
                .iter()
                .map(|s| {
                    let e = match kind {
                        "axial_strain" => s.axial_strain,
                        "lateral_strain" => s.lateral_strain,
                        _ => s.volumetric_strain,
                    };
                    (s.axial_stress / 1e6, e * 1e3)
                })
                .collect();
            Some(pts)
        }
        "crack_fraction" => {
            let r = outcome.records.first()?;
            let pre = &r.samples[..=r.peak.min(r.samples.len() - 1)];
            let count = |s: &crate::lab::loading::Sample| {
                (s.tensile_cracks + s.shear_cracks + s.mixed_cracks) as f64
            };
            let total = pre.last().map_or(0.0, count).max(1.0);
            Some(
                pre.iter()
                    .map(|s| (s.axial_stress / 1e6, count(s) / total))
                    .collect(),
            )
        }
        "log10_k" => {
            let c = outcome.curves.iter().find(|c| c.name == "permeability")?;
            Some(up_to_peak(c.rows.iter().map(|r| (r[2], r[4])).collect()))
        }
        "drained_volumetric_strain" => hydrostatic("drained", 1, 1e3),
        "undrained_pore_pressure" => hydrostatic("undrained", 2, 1.0),
        _ => None,
    }
}

/// y of `pts` at abscissa `x`: linear between the first pair of samples that brackets it;
/// below the first sample its y, beyond the last (the model failed earlier than the
/// laboratory) the last y.
pub fn resample(pts: &[(f64, f64)], x: f64) -> Option<f64> {
    let first = pts.first()?;
    if x <= first.0 {
        return Some(first.1);
    }
    for w in pts.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if (x0..=x1).contains(&x) && x1 > x0 {
            return Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0));
        }
    }
    pts.last().map(|p| p.1)
}

/// Adds to `outcome`'s properties the resampled points that `targets` ask of it.
pub fn annotate<'a>(outcome: &mut Outcome, targets: impl IntoIterator<Item = &'a Target>) {
    for t in targets {
        if let Some(c) = &t.curve {
            if let Some(y) = series(outcome, &c.kind).and_then(|pts| resample(&pts, c.x)) {
                outcome.properties.insert(t.property.clone(), y);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::resample;

    #[test]
    fn resampling_interpolates_and_holds_the_ends() {
        let pts = [(0.0, 0.0), (10.0, 1.0), (20.0, 3.0)];
        assert_eq!(resample(&pts, 5.0), Some(0.5));
        assert_eq!(resample(&pts, 15.0), Some(2.0));
        assert_eq!(resample(&pts, 25.0), Some(3.0));
        assert_eq!(resample(&pts, -1.0), Some(0.0));
        assert_eq!(resample(&[], 1.0), None);
    }
}
