//! Curves and crack lists as CSV (compression positive, MPa, strains dimensionless).

use crate::lab::loading::Record;
use crate::lab::Curve;
use crate::model::contact_law::CrackMode;
use std::fmt::Write;

pub fn curve(record: &Record) -> String {
    let mut s = String::from(
        "step,axial_strain,lateral_strain,volumetric_strain,axial_stress_MPa,force_kN_per_m,tensile_cracks,shear_cracks,mixed_cracks,unbalanced_ratio\n",
    );
    for p in &record.samples {
        let _ = writeln!(
            s,
            "{},{:.6e},{:.6e},{:.6e},{:.4},{:.4},{},{},{},{:.3e}",
            p.step,
            p.axial_strain,
            p.lateral_strain,
            p.volumetric_strain,
            p.axial_stress / 1e6,
            p.force / 1e3,
            p.tensile_cracks,
            p.shear_cracks,
            p.mixed_cracks,
            p.unbalanced
        );
    }
    s
}

/// Every crack, once: the mode it formed in (as the acoustic emission and CI count it) and
/// the mode its contact's breakage settled (as the crack counts and the `.vtu` show it).
pub fn cracks(record: &Record) -> String {
    let mut s = String::from("contact,mode,settled_mode,step,axial_stress_MPa,x_mm,y_mm\n");
    let contacts = &record.solver.model.contacts;
    let name = |m: CrackMode| {
        serde_json::to_value(m)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    };
    for c in &record.cracks {
        let contact = &contacts[c.contact];
        let mid = (contact.p0 + contact.p1) * 0.5;
        let _ = writeln!(
            s,
            "{},{},{},{},{:.4},{:.3},{:.3}",
            c.contact,
            name(c.mode),
            name(contact.mode),
            c.step,
            c.axial_stress / 1e6,
            mid.x * 1e3,
            mid.y * 1e3
        );
    }
    s
}

/// A measured table, full precision.
pub fn table(curve: &Curve) -> String {
    let mut s = curve.columns.join(",");
    s.push('\n');
    for row in &curve.rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}
