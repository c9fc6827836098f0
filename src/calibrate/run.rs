//! A calibration run's directory: `manifest.json` (options, seed, version, the targets' hash),
//! `targets.json` (the targets as run), `evaluations.jsonl` (the checkpoint: every simulation's
//! result), `best.json` and `report.md`. Every file but the append-only log is written
//! atomically.

use super::evaluator::{log_path, read_log, Evaluator};
use super::{calibrate, stages, Fit, Method};
use crate::error::{parse_json, Error, Result};
use crate::output::write_atomic;
use crate::targets::misfit::{residual, Residual};
use crate::targets::{tests_of, Targets};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub version: String,
    pub method: Method,
    pub max_evals: usize,
    pub seed: u64,
    /// FNV-1a of the targets file as run.
    pub targets_hash: String,
    pub targets_source: String,
}

/// What `best.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Best {
    pub params: Vec<(String, f64)>,
    pub misfit: f64,
    pub stages: Vec<(String, f64)>,
    pub targets: Vec<Residual>,
    pub evaluations: usize,
    pub simulations_run: usize,
    pub wall_s: f64,
}

fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

/// Starts a new run in `dir` (which must not hold one already).
pub fn start(targets_path: &Path, dir: &Path, method: Method, max_evals: usize) -> Result<PathBuf> {
    let text = std::fs::read_to_string(targets_path).map_err(|e| {
        Error::bad(
            targets_path.display().to_string(),
            "(file)",
            format!("cannot be read: {e}"),
        )
    })?;
    let targets = Targets::from_file(targets_path)?;
    if dir.join("manifest.json").exists() {
        return Err(Error::bad(
            "command line",
            "--run",
            format!("{} already holds a run; use --resume", dir.display()),
        ));
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let manifest = Manifest {
        version: env!("CARGO_PKG_VERSION").into(),
        method,
        max_evals,
        seed: targets.seed,
        targets_hash: fnv1a(text.as_bytes()),
        targets_source: targets_path.display().to_string(),
    };
    write_atomic(&dir.join("targets.json"), text.as_bytes())?;
    let m = serde_json::to_string_pretty(&manifest).map_err(|e| Error::Internal(e.to_string()))?;
    write_atomic(&dir.join("manifest.json"), m.as_bytes())?;
    Ok(dir.to_path_buf())
}

/// Runs (or resumes) the calibration of the run in `dir`.
pub fn execute(dir: &Path, quiet: bool) -> Result<Best> {
    let src = dir.join("manifest.json");
    let text = std::fs::read_to_string(&src).map_err(|e| {
        Error::bad(
            dir.display().to_string(),
            "manifest.json",
            format!("no run here: {e}"),
        )
    })?;
    let manifest: Manifest = parse_json(&src.display().to_string(), &text)?;
    let targets_text = std::fs::read_to_string(dir.join("targets.json")).map_err(io(dir))?;
    if fnv1a(targets_text.as_bytes()) != manifest.targets_hash {
        return Err(Error::bad(
            dir.display().to_string(),
            "targets.json",
            "changed since the run started",
        ));
    }
    let targets = Targets::from_file(&dir.join("targets.json"))?;

    // The log is the checkpoint: keep its complete records, rewrite it without a torn tail.
    let log = log_path(dir);
    let (previous, torn) = read_log(&log);
    if let Some(msg) = &torn {
        eprintln!("warning: {msg}");
        let mut clean = String::new();
        for r in &previous {
            let _ = writeln!(
                clean,
                "{}",
                serde_json::to_string(r).expect("records serialise")
            );
        }
        write_atomic(&log, clean.as_bytes())?;
    }
    let resumed = previous.len();
    let eval = Evaluator::new(&targets, Some(&log), previous)?;
    let start = std::time::Instant::now();
    let plan = stages(&targets, manifest.method, manifest.max_evals);
    let say = |m: &str| {
        if !quiet {
            eprintln!("{m}");
        }
    };
    if resumed > 0 {
        say(&format!(
            "resuming: {resumed} simulation results in the log"
        ));
    }
    let fit: Fit = calibrate(&eval, &plan, say).map_err(|e| Error::Internal(e.to_string()))?;
    let props = eval.properties(&fit.params, &tests_of(&targets.targets));
    let residuals: Vec<Residual> = targets
        .targets
        .iter()
        .map(|t| residual(t, &props))
        .collect();
    let best = Best {
        params: targets
            .parameters
            .iter()
            .map(|p| p.name.clone())
            .zip(fit.params.iter().copied())
            .collect(),
        misfit: fit.misfit,
        stages: fit.stages,
        targets: residuals,
        evaluations: eval.history.lock().expect("history").len(),
        simulations_run: *eval.runs.lock().expect("runs"),
        wall_s: start.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&best).map_err(|e| Error::Internal(e.to_string()))?;
    write_atomic(&dir.join("best.json"), json.as_bytes())?;
    write_atomic(
        &dir.join("report.md"),
        report_md(&targets, &best).as_bytes(),
    )?;
    Ok(best)
}

/// Reads a finished run's `best.json`.
pub fn load_best(dir: &Path) -> Result<Best> {
    let p = dir.join("best.json");
    let text = std::fs::read_to_string(&p).map_err(|e| {
        Error::bad(
            dir.display().to_string(),
            "best.json",
            format!("no finished run here: {e}"),
        )
    })?;
    parse_json(&p.display().to_string(), &text)
}

/// The report an engineer reads: fitted parameters, every target against its value.
pub fn report_md(targets: &Targets, best: &Best) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Calibration report\n\n{}\n", targets.material);
    let within = best.targets.iter().filter(|r| r.within).count();
    let _ = writeln!(
        s,
        "Misfit {:.4} (weighted mean of squared standardised residuals); {within} of {} targets within tolerance; {} evaluations, {} simulations run, {:.0} s.\n",
        best.misfit,
        best.targets.len(),
        best.evaluations,
        best.simulations_run,
        best.wall_s
    );
    let _ = writeln!(
        s,
        "## Fitted micro-parameters (all contact types)\n\n| parameter | value |\n|---|---|"
    );
    for (n, v) in &best.params {
        let _ = writeln!(s, "| {n} | {v:.5} |");
    }
    let _ = writeln!(s, "\n## Targets\n\n| target | value | tol | achieved | z | within | source |\n|---|---|---|---|---|---|---|");
    for (r, t) in best.targets.iter().zip(&targets.targets) {
        let _ = writeln!(
            s,
            "| {} | {:.4} | {:.4} | {:.4} | {:.2} | {} | {} |",
            r.name,
            r.target,
            r.tol,
            r.achieved,
            r.z,
            if r.within { "yes" } else { "**no**" },
            t.source
        );
    }
    let _ = writeln!(
        s,
        "\n## Stages\n\n| stage | best misfit of its targets |\n|---|---|"
    );
    for (n, m) in &best.stages {
        let _ = writeln!(s, "| {n} | {m:.4} |");
    }
    let missed: Vec<&str> = best
        .targets
        .iter()
        .filter(|r| !r.within)
        .map(|r| r.name.as_str())
        .collect();
    if !missed.is_empty() {
        let _ = writeln!(
            s,
            "\n## Not reached\n\n{}. Where E, ν and the hydrostatic K cannot all be met, the base model lacks crack closure (ldb-granite.md §3.2); `calibrate diagnose` (coming) looks for what is missing.",
            missed.join(", ")
        );
    }
    s
}
