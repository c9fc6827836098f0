//! The whole command, top to bottom: calibrate (with its evidence and the choice of the
//! fit) → diagnosis → report. The calibration and the diagnosis know nothing of each other;
//! both read the run's records (`calibrate::record`).

use crate::calibrate::record::{load_best, Best};
use crate::calibrate::report::report_md;
use crate::calibrate::run::{execute, io, load_run, seek_alone};
use crate::diagnosis::{self, Diagnosis, Options, TimeBudget};
use crate::error::Result;
use crate::output::write_atomic;
use std::path::Path;

/// Evaluations of each refit of the diagnosis that ends a calibration.
pub const DIAGNOSIS_REFIT_EVALS: usize = 24;

/// Calibrates the run in `dir`, then diagnoses a fit that leaves targets outside tolerance
/// when its manifest asks for it, within the command's time budget.
pub fn calibrate_and_diagnose(dir: &Path, quiet: bool, mut say: impl FnMut(&str)) -> Result<Best> {
    let started = std::time::Instant::now();
    let best = execute(dir, quiet)?;
    let (manifest, _) = load_run(dir)?;
    if manifest.diagnose && best.targets.iter().any(|r| !r.within) {
        // The whole command keeps to its time budget: the diagnosis gets what the
        // calibration left, and `calibrate diagnose` goes further without one.
        let left = std::time::Duration::from_secs_f64(
            (60.0 * manifest.budget_minutes - started.elapsed().as_secs_f64()).max(0.0),
        );
        let opts = Options {
            refit_evals: DIAGNOSIS_REFIT_EVALS,
            max_mechanisms: 2,
            budget: Some(TimeBudget {
                deadline: std::time::Instant::now() + left,
                pace: std::time::Duration::from_secs_f64(best.pace_s),
            }),
        };
        diagnose_run(dir, opts, &mut say)?;
    }
    Ok(best)
}

/// Diagnoses the finished run in `dir`: `diagnosis.json`, the report's diagnosis section and
/// the before/after figures; then the targets its calibration left to be sought alone, in
/// the time the budget leaves.
pub fn diagnose_run(dir: &Path, opts: Options, mut say: impl FnMut(&str)) -> Result<Diagnosis> {
    let (_, targets) = load_run(dir)?;
    let best = load_best(dir)?;
    let d = diagnosis::diagnose(dir, &targets, &best, opts, &mut say)?;
    let best = seek_alone(dir, &targets, best, opts.budget.map(|b| b.deadline))?;
    if !best.not_sought.is_empty() {
        say(&format!(
            "not sought alone in the time budget: {} (`calibrate diagnose` on this run seeks them)",
            best.not_sought.join(", ")
        ));
    }
    let mut report = report_md(&targets, &best);
    report.push_str(&diagnosis::report::markdown(&d));
    write_atomic(&dir.join("report.md"), report.as_bytes())?;
    let plots_dir = dir.join("plots");
    std::fs::create_dir_all(&plots_dir).map_err(io(&plots_dir))?;
    for (name, svg) in diagnosis::report::plots(&d, &targets) {
        write_atomic(&plots_dir.join(name), svg.as_bytes())?;
    }
    Ok(d)
}

/// A serving MPI rank's answer to a job of any kind the commands farm out.
pub fn answer(kind: u8, file: &[u8], job: &[u8]) -> std::result::Result<Vec<u8>, String> {
    use crate::farm::{answer, Work};
    match kind {
        crate::calibrate::job::Tests::KIND => answer::<crate::calibrate::job::Tests>(file, job),
        crate::synth::Recordings::KIND => answer::<crate::synth::Recordings>(file, job),
        crate::calibrate::plots::Figures::KIND => {
            answer::<crate::calibrate::plots::Figures>(file, job)
        }
        k => return Err(format!("no kind of work {k}")),
    }
    .map_err(|e| e.to_string())
}
