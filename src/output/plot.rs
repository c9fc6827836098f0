//! Minimal SVG line plots (axes, ticks, legend), enough for engineering figures.

use super::svg::escape;
use crate::lab::Outcome;
use std::fmt::Write;

const W: f64 = 640.0;
const H: f64 = 420.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 55.0;
/// Height of a legend row, and of a row of a [`ResidualRows`] chart.
const LEGEND_ROW: f64 = 15.0;
const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#555555",
];

/// How a series is drawn.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    /// Targets and reference lines.
    Dashed,
    /// Laboratory points.
    Markers,
}

pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
}

impl Series {
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
            style: Style::Line,
        }
    }
    pub fn dashed(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            style: Style::Dashed,
            ..Self::line(name, points)
        }
    }
    pub fn markers(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            style: Style::Markers,
            ..Self::line(name, points)
        }
    }
}

pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// An axis range at least a ten-thousandth of its magnitude wide (one wide unit about a
/// constant), so its ticks advance in floating point.
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    let least = 1e-4 * lo.abs().max(hi.abs());
    if hi - lo > least && hi - lo > 1e-30 {
        (lo, hi)
    } else {
        let half = (0.05 * lo.abs().max(hi.abs())).max(0.5);
        (lo - half, hi + half)
    }
}

/// "Nice" tick spacing for a span.
fn tick_step(span: f64) -> f64 {
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    mag * if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    }
}

impl LinePlot {
    pub fn to_svg(&self) -> String {
        let all = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in all {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let ((x0, x1), (y0, y1)) = (widen(x0, x1), widen(y0, y1));
        let (xs, ys) = (tick_step(x1 - x0), tick_step(y1 - y0));
        let (x0, x1) = ((x0 / xs).floor() * xs, (x1 / xs).ceil() * xs);
        let (y0, y1) = ((y0 / ys).floor() * ys, (y1 / ys).ceil() * ys);
        let px = |x: f64| LEFT + (x - x0) / (x1 - x0) * (W - LEFT - RIGHT);
        let py = |y: f64| H - BOTTOM - (y - y0) / (y1 - y0) * (H - TOP - BOTTOM);
        let rows = self.series.iter().filter(|x| !x.name.is_empty()).count() as f64;
        let mut s = header(&self.title, W, H + LEGEND_ROW * rows);
        let _ = writeln!(s, "<rect x=\"{LEFT}\" y=\"{TOP}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>", W - LEFT - RIGHT, H - TOP - BOTTOM);
        let mut x = x0;
        while x <= x1 + 0.5 * xs {
            let _ = writeln!(s, "<line x1=\"{0:.1}\" y1=\"{1}\" x2=\"{0:.1}\" y2=\"{2}\" stroke=\"#dddddd\"/><text x=\"{0:.1}\" y=\"{3}\" text-anchor=\"middle\">{4}</text>", px(x), TOP, H - BOTTOM, H - BOTTOM + 15.0, fmt_tick(x, xs));
            x += xs;
        }
        let mut y = y0;
        while y <= y1 + 0.5 * ys {
            let _ = writeln!(s, "<line x1=\"{0}\" y1=\"{1:.1}\" x2=\"{2}\" y2=\"{1:.1}\" stroke=\"#dddddd\"/><text x=\"{3}\" y=\"{4:.1}\" text-anchor=\"end\">{5}</text>", LEFT, py(y), W - RIGHT, LEFT - 5.0, py(y) + 4.0, fmt_tick(y, ys));
            y += ys;
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            (LEFT + W - RIGHT) / 2.0,
            H - 15.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            s,
            "<text transform=\"translate(18,{}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
            (TOP + H - BOTTOM) / 2.0,
            escape(&self.y_label)
        );
        for (k, series) in self.series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let pts: Vec<(f64, f64)> = series
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| (px(x), py(y)))
                .collect();
            if series.style == Style::Markers {
                for (x, y) in &pts {
                    let _ = writeln!(s, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>");
                }
            } else {
                let dash = if series.style == Style::Dashed {
                    " stroke-dasharray=\"6 4\""
                } else {
                    ""
                };
                let line: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let _ = writeln!(
                    s,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"{dash}/>",
                    line.join(" ")
                );
            }
        }
        legend(&mut s, &self.series, H);
        s.push_str("</svg>\n");
        s
    }
}

/// Model values against laboratory ranges, each as a ratio to the laboratory value, so that
/// quantities of different units share one axis.
pub struct RatioBars {
    pub title: String,
    /// (label, model ÷ lab, lab range low ÷ lab, lab range high ÷ lab).
    pub bars: Vec<(String, f64, f64, f64)>,
}

impl RatioBars {
    pub fn to_svg(&self) -> String {
        let top = self
            .bars
            .iter()
            .flat_map(|b| [b.1, b.3])
            .filter(|v| v.is_finite())
            .fold(1.5f64, f64::max)
            .min(10.0);
        let ys = tick_step(top);
        let top = (top / ys).ceil() * ys;
        let py = |y: f64| H - BOTTOM - y.clamp(0.0, top) / top * (H - TOP - BOTTOM);
        let slot = (W - LEFT - RIGHT) / self.bars.len().max(1) as f64;
        let mut s = header(&self.title, W, H);
        let mut y = 0.0;
        while y <= top + 0.5 * ys {
            let _ = writeln!(s, "<line x1=\"{LEFT}\" y1=\"{0:.1}\" x2=\"{1}\" y2=\"{0:.1}\" stroke=\"#dddddd\"/><text x=\"{2}\" y=\"{3:.1}\" text-anchor=\"end\">{4}</text>", py(y), W - RIGHT, LEFT - 5.0, py(y) + 4.0, fmt_tick(y, ys));
            y += ys;
        }
        let _ = writeln!(
            s,
            "<text transform=\"translate(18,{}) rotate(-90)\" text-anchor=\"middle\">model ÷ laboratory</text>",
            (TOP + H - BOTTOM) / 2.0
        );
        for (k, (label, model, lo, hi)) in self.bars.iter().enumerate() {
            let x = LEFT + slot * (k as f64 + 0.5);
            let within = (lo..=hi).contains(&model);
            let colour = if within { COLOURS[2] } else { COLOURS[1] };
            let _ = writeln!(s, "<rect x=\"{:.1}\" y=\"{lo_y:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#cccccc\"/>", x - slot * 0.3, slot * 0.6, py(*lo) - py(*hi), lo_y = py(*hi));
            let _ = writeln!(s, "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{colour}\"/>", x - slot * 0.12, py(*model), slot * 0.24, py(0.0) - py(*model));
            let _ = writeln!(s, "<text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text><text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{model:.2}</text>", H - BOTTOM + 15.0, escape(label), py(*model) - 4.0);
        }
        let _ = writeln!(s, "<line x1=\"{LEFT}\" y1=\"{0:.1}\" x2=\"{1}\" y2=\"{0:.1}\" stroke=\"black\" stroke-dasharray=\"6 4\"/>", py(1.0), W - RIGHT);
        let _ = writeln!(s, "<text x=\"{}\" y=\"{}\">grey: laboratory value ± tolerance (or range); bar: model (green within)</text>", LEFT, H - 15.0);
        s.push_str("</svg>\n");
        s
    }
}

/// Each target's standardised residual on a row of its own, named: the rows down the page,
/// z across, one marker per series (models) on each row, the tolerance band |z| ≤ 1 shaded.
pub struct ResidualRows {
    pub title: String,
    pub x_label: String,
    pub rows: Vec<String>,
    /// Markers; each series' points are (row index, z).
    pub series: Vec<Series>,
}

impl ResidualRows {
    /// Room for the row names left of the frame.
    const NAMES: f64 = 230.0;

    pub fn to_svg(&self) -> String {
        let zs = self
            .series
            .iter()
            .flat_map(|x| x.points.iter().map(|p| p.1));
        let reach = zs
            .filter(|z| z.is_finite())
            .fold(2.0f64, |m, z| m.max(z.abs()));
        let xs = tick_step(2.0 * reach);
        let reach = (reach / xs).ceil() * xs;
        let left = Self::NAMES;
        let frame_h = LEGEND_ROW * (self.rows.len().max(1) as f64 + 1.0);
        let bottom = TOP + frame_h;
        let px =
            |z: f64| left + (z.clamp(-reach, reach) + reach) / (2.0 * reach) * (W - left - RIGHT);
        let py = |row: f64| TOP + LEGEND_ROW * (row + 1.0);
        let named = self.series.iter().filter(|x| !x.name.is_empty()).count() as f64;
        let height = bottom + BOTTOM + LEGEND_ROW * named;
        let mut s = header(&self.title, W, height);
        let _ = writeln!(
            s,
            "<rect x=\"{:.1}\" y=\"{TOP}\" width=\"{:.1}\" height=\"{frame_h}\" fill=\"#eeeeee\"/>",
            px(-1.0),
            px(1.0) - px(-1.0)
        );
        let _ = writeln!(s, "<rect x=\"{left}\" y=\"{TOP}\" width=\"{}\" height=\"{frame_h}\" fill=\"none\" stroke=\"black\"/>", W - left - RIGHT);
        let mut z = -reach;
        while z <= reach + 0.5 * xs {
            let _ = writeln!(s, "<line x1=\"{0:.1}\" y1=\"{TOP}\" x2=\"{0:.1}\" y2=\"{bottom}\" stroke=\"#dddddd\"/><text x=\"{0:.1}\" y=\"{1}\" text-anchor=\"middle\">{2}</text>", px(z), bottom + 15.0, fmt_tick(z, xs));
            z += xs;
        }
        for (k, name) in self.rows.iter().enumerate() {
            let y = py(k as f64);
            let _ = writeln!(s, "<line x1=\"{left}\" y1=\"{y:.1}\" x2=\"{}\" y2=\"{y:.1}\" stroke=\"#f4f4f4\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>", W - RIGHT, left - 5.0, y + 4.0, escape(name));
        }
        for (k, series) in self.series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            for &(row, z) in series.points.iter().filter(|p| p.1.is_finite()) {
                let _ = writeln!(s, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>", px(z), py(row));
            }
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            (left + W - RIGHT) / 2.0,
            bottom + 35.0,
            escape(&self.x_label)
        );
        legend(&mut s, &self.series, bottom + BOTTOM);
        s.push_str("</svg>\n");
        s
    }
}

/// An empty white figure of `width` × `height` with its title.
fn header(title: &str, width: f64, height: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" font-family=\"sans-serif\" font-size=\"11\">");
    let _ = writeln!(s, "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>");
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"22\" font-size=\"13\" text-anchor=\"middle\">{}</text>",
        width / 2.0,
        escape(title)
    );
    s
}

/// The legend of `series`, one row each below the figure's frame (`top` its first row), so
/// that it never covers a curve; the rows' height in all.
fn legend(s: &mut String, series: &[Series], top: f64) -> f64 {
    let named = series
        .iter()
        .enumerate()
        .filter(|(_, x)| !x.name.is_empty());
    let mut rows = 0.0;
    for (k, x) in named {
        let colour = COLOURS[k % COLOURS.len()];
        let y = top + LEGEND_ROW * rows;
        let mark = match x.style {
            Style::Markers => format!("<circle cx=\"{:.1}\" cy=\"{y}\" r=\"4\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>", LEFT + 20.0),
            Style::Dashed => format!("<line x1=\"{}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{colour}\" stroke-width=\"2\" stroke-dasharray=\"6 4\"/>", LEFT + 10.0, LEFT + 30.0),
            Style::Line => format!("<line x1=\"{}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{colour}\" stroke-width=\"2\"/>", LEFT + 10.0, LEFT + 30.0),
        };
        let _ = writeln!(
            s,
            "{mark}<text x=\"{}\" y=\"{}\">{}</text>",
            LEFT + 35.0,
            y + 4.0,
            escape(&x.name)
        );
        rows += 1.0;
    }
    LEGEND_ROW * rows
}

fn fmt_tick(v: f64, step: f64) -> String {
    let digits = (-step.log10().floor()).max(0.0) as usize;
    format!("{v:.digits$}")
}

/// Axial stress against axial, lateral and volumetric strain (one recording), or against
/// axial strain for each recording of a series. Strains in milli-strain.
pub fn stress_strain(outcome: &Outcome) -> String {
    let mut series = Vec::new();
    let curve = |f: &dyn Fn(&crate::lab::loading::Sample) -> f64,
                 r: &crate::lab::loading::Record| {
        r.samples
            .iter()
            .map(|s| (f(s) * 1e3, s.axial_stress / 1e6))
            .collect::<Vec<_>>()
    };
    if let [r] = outcome.records.as_slice() {
        series.push(Series::line("axial", curve(&|s| s.axial_strain, r)));
        series.push(Series::line("lateral", curve(&|s| s.lateral_strain, r)));
        series.push(Series::line(
            "volumetric",
            curve(&|s| s.volumetric_strain, r),
        ));
    } else {
        for (k, r) in outcome.records.iter().enumerate() {
            series.push(Series::line(
                format!("test {}", k + 1),
                curve(&|s| s.axial_strain, r),
            ));
        }
    }
    LinePlot {
        title: format!(
            "{}: stress against strain (compression positive)",
            outcome.test.name()
        ),
        x_label: "strain (10⁻³)".into(),
        y_label: "axial stress (MPa)".into(),
        series,
    }
    .to_svg()
}

/// log10 k against deviatoric stress, with CI, CD and the peak marked as points.
pub fn permeability(outcome: &Outcome) -> String {
    let mut series = Vec::new();
    if let Some(c) = outcome.curves.iter().find(|c| c.name == "permeability") {
        series.push(Series::line(
            "axial k (steady flow)",
            c.rows.iter().map(|r| (r[2], r[4])).collect(),
        ));
    }
    let s3 = outcome.properties.get("sigma3_MPa").copied().unwrap_or(0.0);
    for key in ["CI_MPa", "CD_MPa", "peak_MPa"] {
        if let (Some(&v), Some(first)) = (outcome.properties.get(key), series.first()) {
            let (lo, hi) = first
                .points
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                    (lo.min(p.1), hi.max(p.1))
                });
            series.push(Series::line(
                key.trim_end_matches("_MPa").to_string(),
                vec![(v - s3, lo), (v - s3, hi)],
            ));
        }
    }
    LinePlot {
        title: format!("permeability under load, σ3 = {s3} MPa"),
        x_label: "deviatoric stress σ1 − σ3 (MPa)".into(),
        y_label: "log10 k (m²)".into(),
        series,
    }
    .to_svg()
}

/// Confining stress against volumetric strain for each hydrostatic curve (and pore pressure
/// for the undrained one).
pub fn hydrostatic(outcome: &Outcome) -> String {
    let mut series = Vec::new();
    for c in &outcome.curves {
        series.push(Series::line(
            format!("{}: σ", c.name),
            c.rows.iter().map(|r| (r[1] * 1e3, r[0])).collect(),
        ));
        if c.name == "undrained" {
            series.push(Series::line(
                "undrained: pore pressure",
                c.rows.iter().map(|r| (r[1] * 1e3, r[2])).collect(),
            ));
        }
    }
    LinePlot {
        title: format!("{}: hydrostatic loading", outcome.test.name()),
        x_label: "volumetric strain (10⁻³, 2-D)".into(),
        y_label: "stress (MPa)".into(),
        series,
    }
    .to_svg()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A series that never changes (a stage whose every evaluation failed) still plots.
    #[test]
    fn a_constant_series_plots() {
        let plot = LinePlot {
            title: "flat".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series::markers("s", vec![(1.0, 4.0), (2.0, 4.0)])],
        };
        let svg = plot.to_svg();
        assert!(svg.ends_with("</svg>\n") || svg.trim_end().ends_with("</svg>"));
        assert!(svg.len() < 100_000);
    }

    /// The y of every `<text>` whose content is `label`.
    fn text_y(svg: &str, label: &str) -> Vec<f64> {
        svg.lines()
            .filter(|l| l.contains(&format!(">{label}</text>")))
            .filter_map(|l| {
                let at = l.rfind("<text")?;
                let y = l[at..].split("y=\"").nth(1)?.split('"').next()?;
                y.parse().ok()
            })
            .collect()
    }

    /// The legend sits below the frame, where no curve is drawn, however many series.
    #[test]
    fn the_legend_never_covers_the_curves() {
        let series = (0..5)
            .map(|k| Series::line(format!("series {k}"), vec![(0.0, k as f64), (1.0, 9.0)]))
            .collect();
        let plot = LinePlot {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series,
        };
        let svg = plot.to_svg();
        for k in 0..5 {
            let y = text_y(&svg, &format!("series {k}"));
            assert_eq!(y.len(), 1);
            assert!(
                y[0] > H - BOTTOM,
                "legend row {k} at y = {} inside the frame",
                y[0]
            );
        }
        assert!(svg.contains(&format!("height=\"{}\"", H + 5.0 * LEGEND_ROW)));
    }

    /// Each target's row carries its name, in order down the page.
    #[test]
    fn residual_rows_are_named_by_their_targets() {
        let rows = ResidualRows {
            title: "z".into(),
            x_label: "z".into(),
            rows: vec!["E".into(), "UCS".into(), "ucs axial @ 100".into()],
            series: vec![Series::markers(
                "model",
                vec![(0.0, 0.5), (1.0, -3.0), (2.0, 1.2)],
            )],
        };
        let svg = rows.to_svg();
        let y: Vec<f64> = ["E", "UCS", "ucs axial @ 100"]
            .iter()
            .map(|n| text_y(&svg, n)[0])
            .collect();
        assert!(y[0] < y[1] && y[1] < y[2], "{y:?}");
        assert_eq!(svg.matches("<circle").count(), 3 + 1);
    }
}
