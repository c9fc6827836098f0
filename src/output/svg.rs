//! The picture an engineer looks at first: the specimen's grains coloured by mineral and its
//! cracks coloured by mode.

use crate::model::contact_law::CrackMode;
use crate::solver::Solver;
use crate::specimen::mineral::Mineral;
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
    let grains = &model.specimen.grains;
    let (mut lo, mut hi) = (grains[0].polygon[0], grains[0].polygon[0]);
    for p in grains.iter().flat_map(|g| g.polygon.iter()) {
        lo = crate::specimen::geometry::Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = crate::specimen::geometry::Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    let px = |x: f64| MARGIN + (x - lo.x) * 1e3 * SCALE;
    let py = |y: f64| MARGIN + 20.0 + (hi.y - y) * 1e3 * SCALE;
    let w = (hi.x - lo.x) * 1e3 * SCALE + 2.0 * MARGIN + LEGEND;
    let h = ((hi.y - lo.y) * 1e3 * SCALE + 2.0 * MARGIN + 20.0).max(260.0);
    let mut s = String::new();
    let _ = writeln!(s, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\" font-family=\"sans-serif\">");
    let _ = writeln!(s, "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>");
    let _ = writeln!(
        s,
        "<text x=\"{MARGIN}\" y=\"20\" font-size=\"11\">{}</text>",
        escape(title)
    );
    for g in grains {
        let pts: Vec<String> = g
            .polygon
            .iter()
            .map(|p| format!("{:.2},{:.2}", px(p.x), py(p.y)))
            .collect();
        let _ = writeln!(
            s,
            "<polygon points=\"{}\" fill=\"{}\" stroke=\"#9a9a9a\" stroke-width=\"0.4\"/>",
            pts.join(" "),
            mineral_colour(g.mineral)
        );
    }
    // Microcracks (past peak) thin, contacts broken through (damage 1) thick.
    let broken = model.broken_mask();
    for (c, contact) in model.contacts.iter().enumerate() {
        if contact.mode == CrackMode::Intact {
            continue;
        }
        let _ = writeln!(
            s,
            "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke=\"{}\" stroke-width=\"{}\" stroke-linecap=\"round\"/>",
            px(contact.p0.x),
            py(contact.p0.y),
            px(contact.p1.x),
            py(contact.p1.y),
            mode_colour(contact.mode),
            if broken[c] { 3.0 } else { 1.0 }
        );
    }
    if let Some((a, b)) = model.specimen.spec.shape.slit() {
        let _ = writeln!(
            s,
            "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke=\"black\" stroke-width=\"3\"/>",
            px(a.x),
            py(a.y),
            px(b.x),
            py(b.y)
        );
    }
    let (t, sh, m) = model.crack_counts();
    let lx = w - LEGEND + 10.0;
    let entry = |s: &mut String, y: &mut f64, colour: &str, label: String, line: bool| {
        let y0 = *y;
        if line {
            let _ = writeln!(s, "<line x1=\"{lx}\" y1=\"{y0}\" x2=\"{}\" y2=\"{y0}\" stroke=\"{colour}\" stroke-width=\"3\"/>", lx + 18.0);
        } else {
            let _ = writeln!(s, "<rect x=\"{lx}\" y=\"{}\" width=\"18\" height=\"10\" fill=\"{colour}\" stroke=\"#9a9a9a\"/>", y0 - 5.0);
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"11\">{}</text>",
            lx + 24.0,
            y0 + 4.0,
            label
        );
        *y += 18.0;
    };
    let mut y = MARGIN + 30.0;
    entry(
        &mut s,
        &mut y,
        mode_colour(CrackMode::Tensile),
        format!("tensile ({t})"),
        true,
    );
    entry(
        &mut s,
        &mut y,
        mode_colour(CrackMode::Shear),
        format!("shear ({sh})"),
        true,
    );
    entry(
        &mut s,
        &mut y,
        mode_colour(CrackMode::Mixed),
        format!("mixed ({m})"),
        true,
    );
    let _ = writeln!(
        s,
        "<text x=\"{lx}\" y=\"{}\" font-size=\"10\">thin: microcrack, thick: broken</text>",
        y
    );
    y += 22.0;
    for mineral in Mineral::ALL {
        entry(
            &mut s,
            &mut y,
            mineral_colour(mineral),
            mineral.name().replace('_', "-"),
            false,
        );
    }
    y += 10.0;
    for note in notes {
        let _ = writeln!(
            s,
            "<text x=\"{lx}\" y=\"{y}\" font-size=\"11\">{}</text>",
            escape(note)
        );
        y += 15.0;
    }
    s.push_str("</svg>\n");
    s
}
