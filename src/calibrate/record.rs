//! The records of a calibration run, plain data that the calibration writes and the
//! diagnosis, the report and the pipeline read: `manifest.json` and `best.json`.

use super::alone::Alone;
use super::attained::{Attained, MostWithin};
use super::conflict::Conflict;
use super::convergence::Convergence;
use super::evidence::{Sensitivity, Spread};
use super::Method;
use crate::error::{parse_json, Error, Result};
use crate::targets::misfit::Residual;
use crate::targets::reach::OutOfReach;
use crate::targets::ParamName;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Default wall time (minutes) of a calibration with its automatic diagnosis.
pub const COMMAND_BUDGET_MINUTES: f64 = 15.0;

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
    /// Diagnose the fit at the end when it leaves targets outside tolerance.
    #[serde(default = "yes")]
    pub diagnose: bool,
    /// Wall time (minutes) the calibration and its automatic diagnosis should take at most.
    #[serde(default = "command_budget")]
    pub budget_minutes: f64,
}

fn yes() -> bool {
    true
}

fn command_budget() -> f64 {
    COMMAND_BUDGET_MINUTES
}

/// What `best.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Best {
    /// The fit: the least-squares minimum, or the point of the run that keeps every target
    /// within there and brings more inside (`least_squares` then holds the minimum).
    pub params: Vec<(ParamName, f64)>,
    pub misfit: f64,
    pub stages: Vec<(String, f64)>,
    pub targets: Vec<Residual>,
    pub evaluations: usize,
    pub simulations_run: usize,
    pub wall_s: f64,
    /// Each target at the fit on several specimen seeds.
    pub spread: Vec<Spread>,
    /// At the least-squares minimum.
    pub sensitivity: Sensitivity,
    /// Targets left out of the fit: no parameters of the model can meet them together with
    /// the others (`targets::reach`).
    #[serde(default)]
    pub out_of_reach: Vec<OutOfReach>,
    /// Whether the targets outside tolerance at the least-squares minimum could come inside
    /// together with the rest, or conflict (`conflict`); absent when every fitted target is
    /// within there.
    #[serde(default)]
    pub conflict: Option<Conflict>,
    /// The targets outside tolerance at the fit over every point the run simulated: how near
    /// each came, and which others were out wherever it was in (`attained`).
    #[serde(default)]
    pub attained: Vec<Attained>,
    /// Each target the search never brought inside, sought alone: whether the base model
    /// reaches it at all within the file's bounds (`alone`).
    #[serde(default)]
    pub alone: Vec<Alone>,
    /// Targets never within that were not sought alone: a calibration that a diagnosis under
    /// a time budget follows seeks them after it, in the time it leaves (`run::seek_alone`).
    #[serde(default)]
    pub not_sought: Vec<String>,
    /// Wall (s) of one evaluation of every test, as the search's last stage took them: the
    /// pace a diagnosis after the calibration budgets with (0: not recorded).
    #[serde(default)]
    pub pace_s: f64,
    /// The point of the run with the most fitted targets within (`attained::most_within`).
    #[serde(default)]
    pub most_within: Option<MostWithin>,
    /// The least-squares minimum, when the fit is another point (`attained::widest`).
    #[serde(default)]
    pub least_squares: Option<LeastSquares>,
    /// Whether the search had levelled off when its budget ended (`convergence`).
    #[serde(default)]
    pub convergence: Option<Convergence>,
}

/// The least-squares minimum of a run whose fit is a point that brings more targets inside.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LeastSquares {
    pub params: Vec<(ParamName, f64)>,
    pub misfit: f64,
    pub targets: Vec<Residual>,
    /// The targets within at the fit and outside here.
    pub gained: Vec<String>,
}

impl Best {
    /// The least-squares minimum's parameters, misfit and every target's residual: the fit's,
    /// unless the fit is another point.
    pub fn minimum(&self) -> (&[(ParamName, f64)], f64, &[Residual]) {
        self.least_squares
            .as_ref()
            .map_or((&self.params, self.misfit, &self.targets), |l| {
                (&l.params, l.misfit, &l.targets)
            })
    }
}

/// Reads a finished run's `best.json`.
pub fn load_best(dir: &Path) -> Result<Best> {
    read_json(dir, "best.json", "no finished run here")
}

/// A JSON file of the run in `dir`; a missing one is bad input saying `missing`.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(
    dir: &Path,
    name: &str,
    missing: &str,
) -> Result<T> {
    let p = dir.join(name);
    let text = std::fs::read_to_string(&p)
        .map_err(|e| Error::bad(dir.display().to_string(), name, format!("{missing}: {e}")))?;
    parse_json(&p.display().to_string(), &text)
}
