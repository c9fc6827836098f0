//! Files: CSV curves, JSON reports, VTK (ParaView) final states, SVG pictures and plots.
//! Every file is written atomically (temporary file, fsync, rename).

pub mod csv;
pub mod json;
pub mod plot;
pub mod svg;
pub mod vtk;

use crate::error::{Error, Result};
use crate::lab::Outcome;
use std::io::Write;
use std::path::Path;

/// Writes `contents` to `path` so that a reader sees either the old file or the whole new one.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(contents).map_err(|e| Error::io(&tmp, e))?;
    f.sync_all().map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Writes everything a test produced into `dir`: per recording the curve and the crack list
/// (CSV), the final state (VTK) and a picture of the cracked specimen (SVG), plus a
/// stress–strain plot of all recordings.
pub fn write_outcome(dir: &Path, outcome: &Outcome) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let name = outcome.test.name();
    let many = outcome.records.len() > 1;
    for (k, record) in outcome.records.iter().enumerate() {
        let stem = if many {
            format!("{name}-{}", k + 1)
        } else {
            name.to_string()
        };
        write_atomic(
            &dir.join(format!("{stem}-curve.csv")),
            csv::curve(record).as_bytes(),
        )?;
        write_atomic(
            &dir.join(format!("{stem}-cracks.csv")),
            csv::cracks(record).as_bytes(),
        )?;
        write_atomic(
            &dir.join(format!("{stem}-final.vtu")),
            vtk::final_state(&record.solver).as_bytes(),
        )?;
        let notes: Vec<String> = outcome
            .properties
            .iter()
            .map(|(k, v)| format!("{k} = {v:.3}"))
            .collect();
        let title = format!("{stem}: grains by mineral, cracks by mode");
        write_atomic(
            &dir.join(format!("{stem}-cracks.svg")),
            svg::specimen(&record.solver, &title, &notes).as_bytes(),
        )?;
    }
    if outcome.records.is_empty() {
        let path = dir.join(format!("{name}-hydrostatic.svg"));
        write_atomic(&path, plot::hydrostatic(outcome).as_bytes())?;
    } else {
        let path = dir.join(format!("{name}-stress-strain.svg"));
        write_atomic(&path, plot::stress_strain(outcome).as_bytes())?;
    }
    for curve in &outcome.curves {
        let path = dir.join(format!("{name}-{}.csv", curve.name));
        write_atomic(&path, csv::table(curve).as_bytes())?;
    }
    if let Some((net, field)) = &outcome.flow {
        let path = dir.join(format!("{name}-flow.vtu"));
        write_atomic(&path, vtk::flow_network(net, field).as_bytes())?;
    }
    if outcome.test == crate::lab::TestKind::Permeability {
        let path = dir.join(format!("{name}-k-stress.svg"));
        write_atomic(&path, plot::permeability(outcome).as_bytes())?;
    }
    Ok(())
}
