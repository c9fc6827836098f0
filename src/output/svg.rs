//! The picture an engineer looks at first: the specimen's grains coloured by mineral and its
//! cracks coloured by mode.

use crate::model::contact_law::CrackMode;
use crate::model::Model;
use crate::solver::Solver;
use crate::specimen::geometry::Vec2;
use crate::specimen::mineral::Mineral;
use crate::specimen::Grain;
use std::fmt::Write;

/// Pixels per millimetre.
const SCALE: f64 = 5.0;
const MARGIN: f64 = 30.0;
const LEGEND: f64 = 190.0;

pub fn mineral_colour(m: Mineral) -> &'static str {
    match m {
        Mineral::KFeldspar => "#f2c4b8",
        Mineral::Plagioclase => "#ecebe4",
        Mineral::Quartz => "#c8d4e0",
        Mineral::Biotite => "#5a5444",
    }
}

pub fn mode_colour(m: CrackMode) -> &'static str {
    match m {
        CrackMode::Tensile => "#d62728",
        CrackMode::Shear => "#1f5fd6",
        CrackMode::Mixed => "#2ca02c",
        CrackMode::Intact => "#000000",
    }
}

/// Escapes text for SVG.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `title` heads the picture; `notes` are listed under the legend (one property a line).
pub fn specimen(solver: &Solver, title: &str, notes: &[String]) -> String {
    let model = &solver.model;
    let frame = Frame::around(&model.specimen.grains);
    let (w, h) = (frame.width(), frame.height());
    let mut s = String::new();
    let _ = writeln!(s, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\" font-family=\"sans-serif\">");
    let _ = writeln!(s, "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>");
    let _ = writeln!(
        s,
        "<text x=\"{MARGIN}\" y=\"20\" font-size=\"11\">{}</text>",
        escape(title)
    );
    grains(&mut s, &frame, model);
    cracks(&mut s, &frame, model);
    legend(&mut s, w - LEGEND + 10.0, model, notes);
    s.push_str("</svg>\n");
    s
}

/// Model coordinates (m) to the picture's pixels, the specimen's extent framed.
struct Frame {
    lo: Vec2,
    hi: Vec2,
}

impl Frame {
    fn around(grains: &[Grain]) -> Self {
        let (mut lo, mut hi) = (grains[0].polygon[0], grains[0].polygon[0]);
        for p in grains.iter().flat_map(|g| g.polygon.iter()) {
            lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        Frame { lo, hi }
    }

    fn x(&self, x: f64) -> f64 {
        MARGIN + (x - self.lo.x) * 1e3 * SCALE
    }

    fn y(&self, y: f64) -> f64 {
        MARGIN + 20.0 + (self.hi.y - y) * 1e3 * SCALE
    }

    fn width(&self) -> f64 {
        (self.hi.x - self.lo.x) * 1e3 * SCALE + 2.0 * MARGIN + LEGEND
    }

    fn height(&self) -> f64 {
        ((self.hi.y - self.lo.y) * 1e3 * SCALE + 2.0 * MARGIN + 20.0).max(260.0)
    }

    /// A segment from `a` to `b`; crack traces have round caps, the slit square ones.
    fn line(&self, s: &mut String, (a, b): (Vec2, Vec2), colour: &str, width: f64, round: bool) {
        let _ = writeln!(
            s,
            "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke=\"{colour}\" stroke-width=\"{width}\"{}/>",
            self.x(a.x),
            self.y(a.y),
            self.x(b.x),
            self.y(b.y),
            if round { " stroke-linecap=\"round\"" } else { "" }
        );
    }
}

/// Every grain, filled with its mineral's colour.
fn grains(s: &mut String, frame: &Frame, model: &Model) {
    for g in &model.specimen.grains {
        let pts: Vec<String> = g
            .polygon
            .iter()
            .map(|p| format!("{:.2},{:.2}", frame.x(p.x), frame.y(p.y)))
            .collect();
        let _ = writeln!(
            s,
            "<polygon points=\"{}\" fill=\"{}\" stroke=\"#9a9a9a\" stroke-width=\"0.4\"/>",
            pts.join(" "),
            mineral_colour(g.mineral)
        );
    }
}

/// Microcracks (past peak) thin, contacts broken through (damage 1) thick; a CSCBD's slit black.
fn cracks(s: &mut String, frame: &Frame, model: &Model) {
    let broken = model.broken_mask();
    for (c, contact) in model.contacts.iter().enumerate() {
        if contact.mode != CrackMode::Intact {
            let width = if broken[c] { 3.0 } else { 1.0 };
            frame.line(
                s,
                (contact.p0, contact.p1),
                mode_colour(contact.mode),
                width,
                true,
            );
        }
    }
    if let Some(slit) = model.specimen.spec.shape.slit() {
        frame.line(s, slit, "black", 3.0, false);
    }
}

/// The legend at `x`: crack modes with their counts, minerals, then the notes.
fn legend(s: &mut String, x: f64, model: &Model, notes: &[String]) {
    let mut y = MARGIN + 30.0;
    let entry = |s: &mut String, y: &mut f64, colour: &str, label: String, line: bool| {
        let y0 = *y;
        if line {
            let _ = writeln!(s, "<line x1=\"{x}\" y1=\"{y0}\" x2=\"{}\" y2=\"{y0}\" stroke=\"{colour}\" stroke-width=\"3\"/>", x + 18.0);
        } else {
            let _ = writeln!(s, "<rect x=\"{x}\" y=\"{}\" width=\"18\" height=\"10\" fill=\"{colour}\" stroke=\"#9a9a9a\"/>", y0 - 5.0);
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\">{}</text>",
            x + 24.0,
            y0 + 4.0,
            label
        );
        *y += 18.0;
    };
    let (t, sh, m) = model.crack_counts();
    for (mode, label) in [
        (CrackMode::Tensile, format!("tensile ({t})")),
        (CrackMode::Shear, format!("shear ({sh})")),
        (CrackMode::Mixed, format!("mixed ({m})")),
    ] {
        entry(s, &mut y, mode_colour(mode), label, true);
    }
    let _ = writeln!(
        s,
        "<text x=\"{x}\" y=\"{}\" font-size=\"10\">thin: microcrack, thick: broken</text>",
        y
    );
    y += 22.0;
    for mineral in Mineral::ALL {
        let label = mineral.name().replace('_', "-");
        entry(s, &mut y, mineral_colour(mineral), label, false);
    }
    y += 10.0;
    for note in notes {
        let _ = writeln!(
            s,
            "<text x=\"{x}\" y=\"{y}\" font-size=\"11\">{}</text>",
            escape(note)
        );
        y += 15.0;
    }
}
