//! A calibration run's directory: `manifest.json` (options, seed, version, the targets' hash),
//! `targets.json` (the targets as run), `evaluations.jsonl` (the checkpoint: every simulation's
//! result), `best.json` and `report.md`. Every file but the append-only log is written
//! atomically.

use super::alone::{self, Alone};
use super::attained::{attained, most_within, widest, Record};
use super::conflict::{self, Linearised};
use super::convergence;
use super::evaluator::{log_path, read_log, Evaluator};
use super::evidence;
use super::job::TestRecord;
use super::record::{read_json, Best, LeastSquares, Manifest};
use super::report::report_md;
use super::{calibrate, plots, stages, Fit, Method};
use crate::error::{Error, Result};
use crate::lab::TestKind;
use crate::output::write_atomic;
use crate::targets::misfit::{misfit, Residual, TestProperties};
use crate::targets::reach::{is_set_aside, out_of_reach, OutOfReach};
use crate::targets::{tests_of, Target, Targets};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

pub(crate) fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

/// Starts a new run in `dir` (which must not hold one already).
pub fn start(
    targets_path: &Path,
    dir: &Path,
    method: Method,
    max_evals: usize,
    diagnose: bool,
    budget_minutes: f64,
) -> Result<PathBuf> {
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
    let text = self_contained(&text, &targets)?;
    let manifest = Manifest {
        version: env!("CARGO_PKG_VERSION").into(),
        method,
        max_evals,
        seed: targets.seed,
        targets_hash: fnv1a(text.as_bytes()),
        targets_source: targets_path.display().to_string(),
        diagnose,
        budget_minutes,
    };
    write_atomic(&dir.join("targets.json"), text.as_bytes())?;
    let m = serde_json::to_string_pretty(&manifest).map_err(|e| Error::Internal(e.to_string()))?;
    write_atomic(&dir.join("manifest.json"), m.as_bytes())?;
    Ok(dir.to_path_buf())
}

/// The manifest and targets of the run in `dir`, refusing targets changed since it started.
pub fn load_run(dir: &Path) -> Result<(Manifest, Targets)> {
    let manifest: Manifest = read_json(dir, "manifest.json", "no run here")?;
    let targets_text = std::fs::read_to_string(dir.join("targets.json")).map_err(io(dir))?;
    if fnv1a(targets_text.as_bytes()) != manifest.targets_hash {
        return Err(Error::bad(
            dir.display().to_string(),
            "targets.json",
            "changed since the run started",
        ));
    }
    let targets = Targets::from_file(&dir.join("targets.json"))?;
    Ok((manifest, targets))
}

/// The targets file's text with every curve's CSV read into inline points, so the run
/// directory holds all it needs.
fn self_contained(text: &str, targets: &Targets) -> Result<String> {
    if targets.curves.iter().all(|c| c.csv.is_none()) {
        return Ok(text.to_string());
    }
    let mut v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| Error::Internal(e.to_string()))?;
    if let Some(curves) = v.get_mut("curves").and_then(|c| c.as_array_mut()) {
        for (c, spec) in curves.iter_mut().zip(&targets.curves) {
            if let (Some(obj), Some(_)) = (c.as_object_mut(), &spec.csv) {
                let points: Vec<[f64; 2]> = targets
                    .targets
                    .iter()
                    .filter_map(|t| {
                        t.curve
                            .as_ref()
                            .filter(|p| p.curve == spec.name)
                            .map(|p| [p.x, t.value.unwrap_or(f64::NAN)])
                    })
                    .collect();
                obj.remove("csv");
                obj.insert("points".into(), serde_json::json!(points));
            }
        }
    }
    serde_json::to_string_pretty(&v).map_err(|e| Error::Internal(e.to_string()))
}

/// Runs (or resumes) the calibration of the run in `dir`.
/// Calibrates the run in `dir` (resuming from its log) and writes `best.json`, `report.md`
/// and the plots.
pub fn execute(dir: &Path, quiet: bool) -> Result<Best> {
    let (manifest, targets) = load_run(dir)?;
    let log = log_path(dir);
    let previous = resume_log(&log)?;
    let resumed = previous.len();
    let mut eval = Evaluator::new(&targets, Some(&log), previous)?;
    let start = std::time::Instant::now();
    let aside = out_of_reach(&targets);
    let plan = stages(&targets, manifest.method, manifest.max_evals, &aside);
    eval.progress = progress_bar(quiet, manifest.max_evals as u64);
    let bar = eval.progress.clone();
    let say = |m: &str| {
        if !quiet {
            bar.suspend(|| eprintln!("{m}"));
        }
    };
    if resumed > 0 {
        say(&format!(
            "resuming: {resumed} simulation results in the log"
        ));
    }
    for o in &aside {
        say(&format!(
            "set aside from the fit, out of the base model's reach: {} ({})",
            o.target, o.reason
        ));
    }
    let start_at = targets.parameters.iter().map(|p| p.initial).collect();
    let fit: Fit = calibrate(&eval, &plan, manifest.method, start_at, say)
        .map_err(|e| Error::Internal(e.to_string()))?;
    // The fit's evaluations; the searches on single targets below are not full ones.
    let evaluations = eval.history.lock().expect("history").len();
    // The bar counts the fit's evaluations, as the final line does: it ends at their number.
    bar.set_length(evaluations as u64);
    bar.set_position(evaluations as u64);
    bar.set_message("evidence");
    say("evidence: the sensitivities at the least-squares minimum, and the fit on more specimen seeds");
    let final_stage = plan.last().map_or("all", |s| s.name);
    // Before a diagnosis the targets never within are left to be sought alone after it: the
    // diagnosis says more of them, and under the command's time budget it goes first.
    let reach = if manifest.diagnose {
        Reach::Later
    } else {
        Reach::Now
    };
    let (mut best, props) = evidence_and_fit(&eval, fit, final_stage, aside, reach)?;
    best.evaluations = evaluations;
    if let Some(c) = best.convergence.as_ref().filter(|c| c.still_falling) {
        say(&format!(
            "the fit {}: more evaluations (--max-evals) would likely lower it",
            c.words()
        ));
    }
    best.wall_s = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let params: Vec<f64> = best.params.iter().map(|p| p.1).collect();
    write_plots(
        dir,
        &targets,
        &params,
        &props,
        &eval.history.lock().expect("history"),
    )?;
    let json = serde_json::to_string_pretty(&best).map_err(|e| Error::Internal(e.to_string()))?;
    write_atomic(&dir.join("best.json"), json.as_bytes())?;
    write_atomic(
        &dir.join("report.md"),
        report_md(&targets, &best).as_bytes(),
    )?;
    // The results are written; a log that could not keep them is still the user's to know.
    if let Some(e) = eval.checkpoint_error() {
        return Err(e);
    }
    Ok(best)
}

/// The run's log, its complete records kept: the log is the checkpoint, and a torn tail
/// (a run killed mid-write) is reported and the log rewritten without it.
fn resume_log(log: &Path) -> Result<Vec<TestRecord>> {
    let (previous, torn) = read_log(log);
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
        write_atomic(log, clean.as_bytes())?;
    }
    Ok(previous)
}

/// When the targets the search never brought within are sought alone.
#[derive(Clone, Copy)]
enum Reach {
    /// Before the fit is chosen: a point where one comes within may be the fit.
    Now,
    /// After the diagnosis ([`seek_alone`]); the fit is chosen from the search's record.
    Later,
}

/// After the search: the evidence at the least-squares minimum (sensitivities, whether the
/// search ended at one, conflicts, the reach of each target unless `reach` leaves it for
/// later), the choice of the fit, and the run's record of it with the properties of every
/// test there. `final_stage`: the search's last. Its evaluation count and wall time are the
/// caller's.
fn evidence_and_fit(
    eval: &Evaluator,
    fit: Fit,
    final_stage: &str,
    aside: Vec<OutOfReach>,
    reach: Reach,
) -> Result<(Best, TestProperties)> {
    let targets = eval.targets;
    let sensitivity = evidence::sensitivity(eval, &fit.params);
    let every: Vec<&Target> = targets.targets.iter().collect();
    let minimum = eval.residuals(&fit.params, &every);
    let convergence = {
        let fitted: Vec<usize> = (0..minimum.len())
            .filter(|&j| !is_set_aside(&aside, &minimum[j].name))
            .collect();
        let local = Linearised::at(targets, &fit.params, &sensitivity, &minimum, &fitted);
        let step = local.least_excess(0.0);
        let history = eval.history.lock().expect("history");
        convergence::judge(
            &history,
            final_stage,
            local.misfit(&vec![0.0; step.len()]),
            local.misfit(&step),
            local.weight(),
        )
    };
    let conflict = conflict::analyse(eval, &fit.params, &sensitivity, &minimum, &aside);
    let (alone, not_sought, record) = match reach {
        Reach::Now => {
            let (alone, record) = reach_check(eval, &fit.params, &minimum, &aside)?;
            (alone, Vec::new(), record)
        }
        Reach::Later => {
            let record = Record::of(eval, &fitted_targets(targets, &aside));
            let never = never_within(targets, &record, &minimum, &aside);
            let names = never.iter().map(|t| t.name.clone()).collect();
            (Vec::new(), names, record)
        }
    };
    let fitted = |res: &[Residual]| -> Vec<Residual> {
        res.iter()
            .filter(|r| !is_set_aside(&aside, &r.name))
            .cloned()
            .collect()
    };
    // The least-squares minimum, or the record's point that keeps its targets within and
    // brings more inside, with the minimum kept beside it.
    let (params, residuals, least_squares) = match widest(&record, &fitted(&minimum)) {
        Some(w) => {
            let least = LeastSquares {
                params: targets.named(&fit.params),
                misfit: fit.misfit,
                targets: minimum,
                gained: w.gained,
            };
            (
                w.params.clone(),
                eval.residuals(&w.params, &every),
                Some(least),
            )
        }
        None => (fit.params.clone(), minimum, None),
    };
    let spread = evidence::spread(eval, &params);
    let attained = attained(&record, &missed(targets, &residuals, &aside));
    let most_within = most_within(&record);
    let props = eval.properties(&params, &tests_of(&targets.targets));
    let best = Best {
        params: targets.named(&params),
        misfit: misfit(&fitted(&residuals)),
        stages: fit.stages,
        targets: residuals,
        evaluations: 0,
        simulations_run: eval.simulations_run(),
        wall_s: 0.0,
        spread,
        sensitivity,
        out_of_reach: aside,
        conflict,
        attained,
        alone,
        not_sought,
        pace_s: fit.pace_s,
        most_within,
        least_squares,
        convergence: Some(convergence),
    };
    Ok((best, props))
}

/// The fitted targets of `targets` outside tolerance by `residuals` (every target's, in the
/// file's order): those not set aside (`aside`) and not within.
fn missed<'t>(
    targets: &'t Targets,
    residuals: &[Residual],
    aside: &[OutOfReach],
) -> Vec<&'t Target> {
    targets
        .targets
        .iter()
        .zip(residuals)
        .filter(|(t, r)| !r.within && !is_set_aside(aside, &t.name))
        .map(|(t, _)| t)
        .collect()
}

/// The targets the fit is judged on: all but those set aside.
fn fitted_targets<'t>(targets: &'t Targets, aside: &[OutOfReach]) -> Vec<&'t Target> {
    targets
        .targets
        .iter()
        .filter(|t| !is_set_aside(aside, &t.name))
        .collect()
}

/// The fitted targets outside tolerance by `residuals` that `record` never had within.
fn never_within<'t>(
    targets: &'t Targets,
    record: &Record,
    residuals: &[Residual],
    aside: &[OutOfReach],
) -> Vec<&'t Target> {
    let missed = missed(targets, residuals, aside);
    missed
        .iter()
        .zip(attained(record, &missed))
        .filter(|(_, a)| a.within == 0)
        .map(|(t, _)| *t)
        .collect()
}

/// Each target outside tolerance at the least-squares minimum `best` (every parameter's
/// value; `residuals` of every target there) that the run's record never brought inside,
/// sought alone; and the record then, with those searches in it.
fn reach_check<'t>(
    eval: &Evaluator<'t>,
    best: &[f64],
    residuals: &[Residual],
    aside: &[OutOfReach],
) -> Result<(Vec<Alone>, Record<'t>)> {
    let fitted = fitted_targets(eval.targets, aside);
    let never = never_within(eval.targets, &Record::of(eval, &fitted), residuals, aside);
    let alone =
        alone::alone(eval, best, &never, None).map_err(|e| Error::Internal(e.to_string()))?;
    Ok((alone, Record::of(eval, &fitted)))
}

/// The reach check a calibration left for after its diagnosis: each target of
/// `best.not_sought` sought alone from the least-squares minimum while `deadline` leaves time
/// for one more search (its steps and one evaluation of every test, at the calibration's
/// pace). The fit and the record's tables (`attained`) stay as the calibration left them.
/// `targets` and `best`: the run's in `dir`.
pub fn seek_alone(
    dir: &Path,
    targets: &Targets,
    mut best: Best,
    deadline: Option<Instant>,
) -> Result<Best> {
    if best.not_sought.is_empty() {
        return Ok(best);
    }
    let log = log_path(dir);
    let eval = Evaluator::new(targets, Some(&log), resume_log(&log)?)?;
    let at: Vec<f64> = best.minimum().0.iter().map(|p| p.1).collect();
    let never: Vec<&Target> = targets
        .targets
        .iter()
        .filter(|t| best.not_sought.contains(&t.name))
        .collect();
    let one_search = Duration::from_secs_f64(best.pace_s * (alone::STEPS + 1) as f64);
    let until = deadline.map(|d| (d, one_search));
    let alone =
        alone::alone(&eval, &at, &never, until).map_err(|e| Error::Internal(e.to_string()))?;
    best.not_sought
        .retain(|n| alone.iter().all(|a| &a.name != n));
    best.alone = alone;
    best.simulations_run += eval.simulations_run();
    let json = serde_json::to_string_pretty(&best).map_err(|e| Error::Internal(e.to_string()))?;
    write_atomic(&dir.join("best.json"), json.as_bytes())?;
    if let Some(e) = eval.checkpoint_error() {
        return Err(e);
    }
    Ok(best)
}

/// Evaluations done of the budget, the stage, its best misfit, elapsed and ETA; hidden with
/// `--quiet` (indicatif also hides it when stderr is not a terminal).
fn progress_bar(quiet: bool, len: u64) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        "[{elapsed_precise}] {bar:30} {pos}/{len} evaluations, ETA {eta} | {msg}",
    ) {
        bar.set_style(style);
    }
    bar
}

/// The report's figures in `dir/plots/`: the UCS and permeability tests are re-run at the best
/// parameters for their curves (the log keeps properties only), side by side or on the ranks.
fn write_plots(
    dir: &Path,
    targets: &Targets,
    params: &[f64],
    props: &crate::targets::misfit::TestProperties,
    history: &[(String, f64)],
) -> Result<()> {
    let plots_dir = dir.join("plots");
    std::fs::create_dir_all(&plots_dir).map_err(io(&plots_dir))?;
    let drawn: Vec<TestKind> = [TestKind::Ucs, TestKind::Permeability]
        .into_iter()
        .filter(|t| targets.tests.contains_key(t))
        .collect();
    let file = (targets.clone(), params.to_vec());
    let mut files: Vec<(String, String)> = crate::farm::run::<plots::Figures>(&file, &drawn)
        .into_iter()
        .flatten()
        .collect();
    if targets.tests.contains_key(&TestKind::Envelope) {
        files.push(("envelope.svg".into(), plots::envelope(props, targets)));
    }
    files.push(("poroelastic.svg".into(), plots::poroelastic(props, targets)));
    files.push(("misfit-history.svg".into(), plots::misfit_history(history)));
    for (name, svg) in files {
        write_atomic(&plots_dir.join(name), svg.as_bytes())?;
    }
    Ok(())
}
