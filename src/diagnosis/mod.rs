//! Discrepancy diagnosis of a calibrated run (docs/diagnosis.md): locate where the model
//! misses, score every mechanism of the catalogue by what its parameter can explain beyond
//! the fitted ones (a score test at its null value), switch the best-supported one on, refit
//! (warm start), and accept it only when BIC improves and it predicts a specimen neither fit
//! has seen better than the base model; then look again for a second one.
//!
//! Noise scale: each residual is divided by √(1 + s²), s the seed-to-seed spread of its
//! property in tolerance units (from the calibration's evidence), so what the specimen's
//! grain pattern makes uncertain counts for less. Every simulation goes through the run's
//! evaluator and log: re-running a diagnosis is free.

mod budget;
mod confirm;
pub mod intervals;
pub mod locate;
mod rank;
mod refit;
pub mod report;
pub mod score;

use crate::calibrate::convergence::Convergence;
use crate::calibrate::evaluator::{log_path, read_log, Evaluator};
use crate::calibrate::evidence::{affects, sample_variance};
use crate::calibrate::record::Best;
use crate::error::{Error, Result};
use crate::lab::TestKind;
use crate::model::physics::{MechanismId, MECHANISMS};
use crate::targets::misfit::{misfit, residual, Residual, FAILED_Z};
use crate::targets::space::{from_unit, to_unit};
use crate::targets::{tests_of, ParamName, Parameter, Scale, Target, Targets};
use budget::{polish_and_rank_evals, polish_budget, RANK_EVALS};
use intervals::{magnitude_intervals, Interval};
use locate::Mismatch;
use refit::{polish, Trial};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::{Duration, Instant};

/// Familywise false-alarm rate of one round's ranking: the chance, with nothing missing, that
/// any mechanism's score passes and it is tried (Holm's step-down over the catalogue). 6 %
/// is what trying each of six mechanisms at p < 1 % implied (1 − 0.99⁶); Holm keeps that
/// rate and tries at least as much. A tried mechanism is accepted only where BIC and the
/// unseen specimens agree.
pub const ALPHA: f64 = 0.06;
/// Share of the remaining χ² a mechanism must explain before it is tried.
pub const MIN_EXPLAINED: f64 = 0.1;
/// A BIC difference below this is barely worth a mention (Kass & Raftery 1995): a refit
/// must lower BIC by more to pass.
pub const DECISIVE_BIC: f64 = 2.0;
/// Candidates refitted per round before concluding that none is missing.
pub const TRIES_PER_ROUND: usize = 3;
/// The first unseen specimen of the held-out check, past the evidence's spread seeds.
pub const FRESH_SEED_OFFSET: u64 = crate::calibrate::evidence::SPREAD_SEEDS + 1;
/// Unseen specimens of the held-out check. One alone is a noisy judge where the specimens
/// scatter: with crack closure and a bilinear envelope hidden (8 mm grains, envelope peaks
/// recorded), the envelope's χ² fell on two specimens (34 → 6, 94 → 8) and rose on the
/// third (33 → 39), which alone had rejected it.
pub const FRESH_SEEDS: u64 = 3;

/// How far to look.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Evaluations of each refit (the polish with all targets gets half as many more).
    pub refit_evals: usize,
    /// Mechanisms to add at most, one per round.
    pub max_mechanisms: usize,
    /// The time the diagnosis must keep to, if any.
    pub budget: Option<TimeBudget>,
}

/// A polish or refit that would not end by `deadline`, at `pace`, is not started.
#[derive(Clone, Copy, Debug)]
pub struct TimeBudget {
    pub deadline: Instant,
    /// Wall time of one evaluation (all the tests at one point), as the calibration before
    /// measured it.
    pub pace: std::time::Duration,
}

/// One mechanism's standing in a round.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Candidate {
    pub mechanism: MechanismId,
    /// The LM statistic: first-order fall of χ².
    pub score: f64,
    pub p_value: f64,
    /// Share of the remaining χ² it explains.
    pub explained: f64,
    /// Tests whose residuals carry its evidence, largest share first.
    pub evidence: Vec<(TestKind, f64)>,
    pub words: String,
    /// The smallest magnitude (its own unit) that would score enough to be tried nine times
    /// in ten, had it made these recordings alone, to first order (another specimen and the
    /// free parameters can hide more); None beyond its range.
    #[serde(default)]
    pub detectable: Option<f64>,
    /// Whether that limit held when checked by simulation (the mechanism on at
    /// [`rank::LIMIT_CHECK`] times it must still score enough); None when unchecked (a round
    /// that found a candidate significant, or no time).
    #[serde(default)]
    pub limit_held: Option<bool>,
    /// After confirmation: "accepted", "rejected" (refitted, and failed BIC or the held-out
    /// check, or a rival fitted better), "undecided" (the time budget left no held-out check
    /// or no interval) or "untried".
    #[serde(default)]
    pub status: String,
    /// An evaluation's simulated wall with it at its probe over the round's model's: what
    /// the time budget expects its refit's evaluations to cost (not a result, so not
    /// written).
    #[serde(skip)]
    pub pace: f64,
}

/// A fit's standing: χ² of the noise-scaled residuals, the calibration misfit, BIC.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Standing {
    pub chi2: f64,
    pub misfit: f64,
    pub bic: f64,
    pub free: usize,
    pub within: usize,
}

/// The held-out check of a refit: what it was tested on, χ² before and after.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HeldOut {
    pub test: String,
    pub chi2_before: f64,
    pub chi2_after: f64,
    /// χ² before and after on each unseen specimen.
    #[serde(default)]
    pub specimens: Vec<(f64, f64)>,
    /// The fall that another packing alone could give: √n times the standard deviation of
    /// the base model's χ² across the specimens.
    #[serde(default)]
    pub margin: f64,
    pub passed: bool,
}

impl HeldOut {
    /// Passed when χ², summed over the specimens, falls by more than its margin, and most
    /// specimens each fall by more than their equal share of it: a fall one specimen carries
    /// alone is that packing's, not the mechanism's (hidden bilinear 0.4 refitted as
    /// heterogeneity fell 59.5, 12.1 and 1.5 against a margin of 59.2; every true mechanism's
    /// falls were within 20 % of each other). The margin is the base model's scatter, not that
    /// of the per-specimen falls: with three specimens one odd fall sets the latter alone and
    /// rejects a true mechanism (docs/diagnosis.md).
    fn judge(test: String, specimens: Vec<(f64, f64)>) -> Self {
        let n = specimens.len() as f64;
        let (chi2_before, chi2_after) = specimens
            .iter()
            .fold((0.0, 0.0), |(sb, sa), (b, a)| (sb + b, sa + a));
        let before: Vec<f64> = specimens.iter().map(|(b, _)| *b).collect();
        let margin = (n * sample_variance(&before)).sqrt();
        let mut h = HeldOut {
            test,
            chi2_before,
            chi2_after,
            specimens,
            margin,
            passed: false,
        };
        h.passed = chi2_before - chi2_after > margin && 2 * h.sharing() > h.specimens.len();
        h
    }

    /// How many specimens fall by more than their equal share of the margin.
    pub fn sharing(&self) -> usize {
        let share = self.margin / self.specimens.len() as f64;
        self.specimens.iter().filter(|(b, a)| b - a > share).count()
    }
}

/// One round: the ranking, the candidate tried, and what its refit gave.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Round {
    pub candidates: Vec<Candidate>,
    pub tried: Option<MechanismId>,
    pub before: Standing,
    pub after: Option<Standing>,
    pub held_out: Option<HeldOut>,
    /// The mechanism's fitted value, in its unit.
    pub value: Option<f64>,
    pub accepted: bool,
    pub verdict: String,
    /// Evaluations the tried mechanism's refit searched with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub searched: Option<usize>,
    /// The tried mechanism's BIC fell, but the time left no held-out check, or it passed
    /// and could not be told from none in the time left.
    #[serde(default)]
    pub undecided: bool,
    /// Whether the fit it started from was polished: where the time budget skipped the
    /// polish, `before` is no profile at none (a refit's fall holds the base parameters'
    /// own optimisation).
    #[serde(default = "polished_by_default")]
    pub polished: bool,
    /// Every target at the tried mechanism's refit (the report shows an undecided one's
    /// beside the base model's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub residuals: Vec<Residual>,
}

/// Diagnoses written before rounds said so always polished first.
fn polished_by_default() -> bool {
    true
}

impl Round {
    /// A round that ends without refitting anything.
    fn untried(
        candidates: Vec<Candidate>,
        before: &Standing,
        polished: bool,
        verdict: String,
    ) -> Self {
        Self {
            candidates,
            tried: None,
            before: before.clone(),
            after: None,
            held_out: None,
            value: None,
            accepted: false,
            verdict,
            searched: None,
            undecided: false,
            polished,
            residuals: Vec::new(),
        }
    }
}

/// The optimisation behind the comparison: whether the calibration had levelled off, and
/// the base model's polish before anything was scored, against what each refit had.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Effort {
    /// The calibration's fall over its last evaluations.
    pub calibration: Option<Convergence>,
    /// Evaluations of the base model's polish (0: no time was left for it), and χ² at the
    /// calibrated fit and after the polish.
    pub base_polish: usize,
    pub chi2_calibrated: f64,
    pub chi2_polished: f64,
    /// Evaluations the final fit was polished again with from a better profile point, after
    /// the rounds had decided (`settle`).
    #[serde(default)]
    pub continued: usize,
}

impl Effort {
    /// Whether a mechanism's gain may be optimisation the base fit lacked: the calibration
    /// was still falling and nothing polished it.
    pub fn unequal(&self) -> bool {
        self.base_polish == 0 && self.calibration.as_ref().is_some_and(|c| c.still_falling)
    }
}

/// `diagnosis.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Diagnosis {
    pub mismatches: Vec<Mismatch>,
    /// The first round's ranking.
    pub candidates: Vec<Candidate>,
    /// The first mechanism accepted, if any.
    pub chosen: Option<MechanismId>,
    /// Every mechanism accepted, in order.
    pub accepted: Vec<MechanismId>,
    pub misfit_before: f64,
    pub misfit_after: f64,
    pub bic_before: f64,
    pub bic_after: f64,
    pub rounds: Vec<Round>,
    /// All parameters (mechanisms included) of the final model.
    pub params: Vec<(ParamName, f64)>,
    /// How closely the recordings fix each accepted mechanism's magnitude (empty where the
    /// time budget left no room for the Jacobian it needs).
    #[serde(default)]
    pub intervals: Vec<Interval>,
    pub targets_before: Vec<Residual>,
    pub targets_after: Vec<Residual>,
    /// Mismatches left by the final model.
    pub mismatches_after: Vec<Mismatch>,
    pub verdict: String,
    /// What the base model was optimised with before the comparison.
    #[serde(default)]
    pub effort: Option<Effort>,
    pub simulations_run: usize,
    pub wall_s: f64,
}

/// The run's targets with every mechanism's parameter appended, off and fixed.
fn extended(targets: &Targets) -> Targets {
    let mut ext = targets.clone();
    for m in &MECHANISMS {
        let name = ParamName::Physics(m.id);
        if !ext.parameters.iter().any(|p| p.name == name) {
            ext.parameters.push(Parameter {
                name,
                initial: 0.0,
                bounds: m.bounds,
                scale: Scale::Linear,
                free: false,
            });
        }
    }
    ext
}

/// Residual noise scales and weights: e_j = √w_j·z_j/√(1 + s_j²).
struct Scales {
    weight: Vec<f64>,
    noise: Vec<f64>,
}

impl Scales {
    fn e(&self, res: &[Residual]) -> Vec<f64> {
        res.iter()
            .enumerate()
            .map(|(j, r)| self.weight[j].sqrt() * r.z / self.noise[j])
            .collect()
    }
    fn unweighted(&self, res: &[Residual]) -> Vec<f64> {
        res.iter()
            .enumerate()
            .map(|(j, r)| r.z / self.noise[j])
            .collect()
    }
    fn rows(&self, jac: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        jac.into_iter()
            .enumerate()
            .map(|(j, row)| {
                let f = self.weight[j].sqrt() / self.noise[j];
                row.into_iter().map(|v| v * f).collect()
            })
            .collect()
    }
    fn effective_n(&self) -> f64 {
        self.weight.iter().sum::<f64>().max(1.0)
    }
}

struct Context<'a> {
    eval: Evaluator<'a>,
    targets: &'a Targets,
    scales: Scales,
    /// The targets as χ² weighs them (each weight over its noise scale squared): the polish
    /// and the refits minimise the χ² that BIC, the score and the intervals judge them by.
    judged: Vec<Target>,
    base_free: Vec<usize>,
    /// The mechanisms' parameters, appended to the base model's.
    mechanisms: std::ops::Range<usize>,
    /// The laboratory CI and CD (MPa), where the UCS curves are cut.
    ci_cd: Option<(f64, f64)>,
    budget: Option<TimeBudget>,
}

impl Context<'_> {
    /// Evaluations taking `pace` times the calibration's wall each that still end before the
    /// deadline; None without a deadline.
    fn evals_left(&self, pace: f64) -> Option<usize> {
        self.budget.map(|b| {
            let wall = b.pace.as_secs_f64().max(1e-9) * pace.max(1.0);
            let left = b.deadline.saturating_duration_since(Instant::now());
            (left.as_secs_f64() / wall) as usize
        })
    }

    /// Whether `evals` more evaluations at the calibration's pace end before the deadline.
    fn in_time(&self, evals: usize) -> bool {
        self.in_time_at(evals, 1.0)
    }

    /// Whether `evals` more evaluations, each taking `pace` times the calibration's wall (an
    /// extended model's: crack closure's compliant contacts take twice the steps), end
    /// before the deadline.
    fn in_time_at(&self, evals: usize, pace: f64) -> bool {
        self.evals_left(pace).is_none_or(|left| evals <= left)
    }

    /// A measured `wall` per evaluation as a multiple of the calibration's (1 without a
    /// deadline).
    fn relative_pace(&self, wall: Duration) -> f64 {
        self.budget
            .map_or(1.0, |b| wall.as_secs_f64() / b.pace.as_secs_f64().max(1e-9))
    }

    fn residuals(&self, x: &[f64]) -> Vec<Residual> {
        self.residuals_on(x, self.targets.seed)
    }

    /// Every target's residual at `x` on the specimens of `seed`.
    fn residuals_on(&self, x: &[f64], seed: u64) -> Vec<Residual> {
        self.residuals_of(&[(x, seed)]).remove(0)
    }

    /// [`Context::residuals_on`] at each point (parameters, seed), simulated in one batch.
    fn residuals_of(&self, points: &[(&[f64], u64)]) -> Vec<Vec<Residual>> {
        let tests = tests_of(&self.targets.targets);
        let requests: Vec<_> = points.iter().map(|&(x, s)| (x, &tests[..], s)).collect();
        self.eval
            .properties_of(&requests)
            .iter()
            .map(|props| {
                self.targets
                    .targets
                    .iter()
                    .map(|t| residual(t, props))
                    .collect()
            })
            .collect()
    }

    fn standing(&self, x: &[f64], free: usize) -> (Standing, Vec<Residual>) {
        let res = self.residuals(x);
        let chi2: f64 = self.scales.e(&res).iter().map(|v| v * v).sum();
        let s = Standing {
            chi2,
            misfit: misfit(&res),
            bic: chi2 + free as f64 * self.scales.effective_n().ln(),
            free,
            within: res.iter().filter(|r| r.within).count(),
        };
        (s, res)
    }

    /// χ² at `a` and at `b` on each of the [`FRESH_SEEDS`] unseen specimens from `first`
    /// (simulated side by side), over the targets of the tests that parameter `name` acts on
    /// and that both produced on every specimen: a simulation that fails on one specimen
    /// says nothing about the physics. Each residual is scaled by the larger of two
    /// seed-to-seed spreads: the evidence's at the calibrated fit, and the one these
    /// specimens show around either model. A prediction on another specimen carries that
    /// specimen's scatter; a point near a peak, where one packing fails a little earlier,
    /// would otherwise outweigh every target the mechanism changes (docs/diagnosis.md).
    fn chi2_pairs_unseen(
        &self,
        a: &[f64],
        b: &[f64],
        first: u64,
        name: ParamName,
    ) -> Vec<(f64, f64)> {
        let points: Vec<_> = (first..first + FRESH_SEEDS)
            .flat_map(|s| [(a, s), (b, s)])
            .collect();
        let mut each = self.residuals_of(&points).into_iter();
        let res: Vec<[Vec<Residual>; 2]> =
            std::iter::from_fn(|| Some([each.next()?, each.next()?])).collect();
        self.scales
            .unseen_pairs(&res, |j| affects(name, self.targets.targets[j].test))
    }
}

impl Scales {
    /// χ² of each specimen's residuals pair `res` (two models on one unseen specimen), over
    /// the targets `counted` that both models produced on every specimen, each scaled by
    /// the larger of the evidence's spread and the spread `res` shows around either model.
    fn unseen_pairs(
        &self,
        res: &[[Vec<Residual>; 2]],
        counted: impl Fn(usize) -> bool,
    ) -> Vec<(f64, f64)> {
        // Each target counted, with its scale.
        let kept: Vec<(usize, f64)> = (0..self.noise.len())
            .filter(|&j| counted(j) && res.iter().flatten().all(|r| r[j].z.abs() < FAILED_Z))
            .map(|j| {
                let around = |m: usize| {
                    let z: Vec<f64> = res.iter().map(|r| r[m][j].z).collect();
                    sample_variance(&z)
                };
                let unseen = 0.5 * (around(0) + around(1));
                (j, self.noise[j].max((1.0 + unseen).sqrt()))
            })
            .collect();
        let chi2 = |r: &[Residual]| -> f64 {
            kept.iter()
                .map(|&(j, scale)| self.weight[j] * (r[j].z / scale).powi(2))
                .sum()
        };
        res.iter().map(|[ra, rb]| (chi2(ra), chi2(rb))).collect()
    }
}

/// `x` with the `free` parameters moved by `moves` (unit of each range), inside their
/// bounds.
fn moved_by(targets: &Targets, x: &[f64], free: &[usize], moves: &[f64]) -> Vec<f64> {
    let mut y = x.to_vec();
    for (&i, d) in free.iter().zip(moves) {
        let p = &targets.parameters[i];
        y[i] = from_unit(p, to_unit(p, x[i]) + d);
    }
    y
}

/// The laboratory CI and CD (MPa) where the targets give them, to cut the UCS curves.
fn lab_ci_cd(targets: &Targets) -> Option<(f64, f64)> {
    let find = |p: &str| {
        targets
            .targets
            .iter()
            .find(|t| t.test == TestKind::Ucs && t.property == p && t.curve.is_none())
    };
    let ucs = find("UCS_MPa")?.value?;
    let level = |p: &str| -> Option<f64> {
        let t = find(p)?;
        Some(if t.over.is_some() {
            t.value? * ucs
        } else {
            t.value?
        })
    };
    Some((level("CI_MPa")?, level("CD_MPa")?))
}

/// `v` to three significant figures.
pub(crate) fn three_figures(v: f64) -> String {
    let decimals = if v == 0.0 || !v.is_finite() {
        0
    } else {
        (2 - v.abs().log10().floor() as i32).max(0) as usize
    };
    format!("{v:.decimals$}")
}

/// Diagnoses the finished run in `dir` (its targets and best fit), writing `diagnosis.json`.
pub fn diagnose(
    dir: &Path,
    base_targets: &Targets,
    best: &Best,
    opts: Options,
    mut say: impl FnMut(&str),
) -> Result<Diagnosis> {
    let start = Instant::now();
    let targets = extended(base_targets);
    let ctx = context(dir, base_targets, &targets, best, opts, &mut say)?;
    // From the least-squares minimum: the score test and BIC compare likelihoods, which are
    // greatest there, whichever point the calibration reports as its fit.
    let calibrated_x: Vec<f64> = targets
        .parameters
        .iter()
        .map(|p| {
            best.minimum()
                .0
                .iter()
                .find(|(n, _)| n == &p.name)
                .map_or(p.initial, |(_, v)| *v)
        })
        .collect();
    let (x, effort) = polish_first(&ctx, calibrated_x.clone(), best, opts, &mut say)?;
    let (standing, residuals) = ctx.standing(&x, ctx.base_free.len());
    let mismatches = locate::locate(
        &targets.targets,
        &ctx.scales.unweighted(&residuals),
        ctx.ci_cd,
    );
    let systematic = mismatches.iter().filter(|m| m.systematic).count();
    say(&format!(
        "diagnosis: χ² {:.1}, {systematic} systematic mismatches",
        standing.chi2
    ));
    let base = Baseline {
        standing,
        residuals,
        mismatches,
    };
    // What the first round's polish started from: a refit may start there as well.
    let polished = effort.base_polish > 0;
    let search = search(&ctx, [x, calibrated_x], polished, &base, opts, &mut say)?;
    let (search, intervals, continued) = settle(&ctx, search, opts, &mut say)?;
    let effort = Effort {
        continued,
        ..effort
    };
    let d = conclude(&ctx, search, intervals, base, effort, start);
    let json = serde_json::to_string_pretty(&d).map_err(|e| Error::Internal(e.to_string()))?;
    crate::output::write_atomic(&dir.join("diagnosis.json"), json.as_bytes())?;
    // Written; a log that could not keep its simulations is still the user's to know.
    if let Some(e) = ctx.eval.checkpoint_error() {
        return Err(e);
    }
    Ok(d)
}

/// The diagnosis's context: the extended `targets`' evaluator on the run's log in `dir`
/// and the noise scale of the calibration's evidence in `best`.
fn context<'a>(
    dir: &Path,
    base_targets: &Targets,
    targets: &'a Targets,
    best: &Best,
    opts: Options,
    say: &mut dyn FnMut(&str),
) -> Result<Context<'a>> {
    let (previous, torn) = read_log(&log_path(dir));
    if let Some(msg) = torn {
        say(&format!("warning: {msg}"));
    }
    let eval = Evaluator::new(targets, Some(&log_path(dir)), previous)?;
    let noise: Vec<f64> = (0..targets.targets.len())
        .map(|j| {
            let s = best.spread.get(j).map_or(0.0, |r| r.std_over_tol);
            (1.0 + if s.is_finite() { s * s } else { 0.0 }).sqrt()
        })
        .collect();
    let judged = targets
        .targets
        .iter()
        .zip(&noise)
        .map(|(t, n)| Target {
            weight: t.weight / (n * n),
            ..t.clone()
        })
        .collect();
    Ok(Context {
        eval,
        targets,
        scales: Scales {
            weight: targets.targets.iter().map(|t| t.weight).collect(),
            noise,
        },
        judged,
        base_free: base_targets.free(),
        mechanisms: base_targets.parameters.len()..targets.parameters.len(),
        ci_cd: lab_ci_cd(targets),
        budget: opts.budget,
    })
}

/// The base model polished at the calibrated point `x` before anything is scored: the
/// extended model's refit gets a fresh budget, and the base model the same first, so what
/// the comparison credits to a mechanism is not simply more optimisation. With the effort
/// it took, and the calibration's own convergence from `best`.
fn polish_first(
    ctx: &Context,
    x: Vec<f64>,
    best: &Best,
    opts: Options,
    say: &mut dyn FnMut(&str),
) -> Result<(Vec<f64>, Effort)> {
    let free = ctx.base_free.len();
    let (calibrated, _) = ctx.standing(&x, free);
    let mut effort = Effort {
        calibration: best.convergence.clone(),
        base_polish: 0,
        chi2_calibrated: calibrated.chi2,
        chi2_polished: calibrated.chi2,
        continued: 0,
    };
    if !ctx.in_time(polish_and_rank_evals(free, opts)) {
        say("no time left to polish the base model first: diagnosing at the calibrated fit");
        return Ok((x, effort));
    }
    let evaluations = || ctx.eval.history.lock().expect("history").len();
    let before = evaluations();
    let polished = polish(ctx, x, &ctx.base_free, opts)?;
    effort.base_polish = evaluations() - before;
    let (first, _) = ctx.standing(&polished, free);
    effort.chi2_polished = first.chi2;
    if first.chi2 < calibrated.chi2 {
        say(&format!(
            "base model polished first with {} evaluations: χ² {:.1} → {:.1}",
            effort.base_polish, calibrated.chi2, first.chi2
        ));
    }
    Ok((polished, effort))
}

/// The base model where the diagnosis starts: its standing, residuals and mismatches.
struct Baseline {
    standing: Standing,
    residuals: Vec<Residual>,
    mismatches: Vec<Mismatch>,
}

/// Where the rounds ended: the final point, the mechanisms switched on (their parameters'
/// indices) and each round's record.
struct Search {
    x: Vec<f64>,
    active: Vec<usize>,
    current: Standing,
    current_res: Vec<Residual>,
    rounds: Vec<Round>,
    /// The final model's wall per evaluation as a multiple of the calibration's.
    pace: f64,
}

/// Up to `opts.max_mechanisms` rounds from `x` (`unpolished` the point before its polish;
/// `polished` whether it had one): polish, rank, confirm; each accepted mechanism stays on.
fn search(
    ctx: &Context,
    [mut x, mut unpolished]: [Vec<f64>; 2],
    mut polished: bool,
    base: &Baseline,
    opts: Options,
    say: &mut dyn FnMut(&str),
) -> Result<Search> {
    let mut active: Vec<usize> = Vec::new();
    let mut rounds: Vec<Round> = Vec::new();
    let mut current = base.standing.clone();
    let mut current_res = base.residuals.clone();
    let mut pace = 1.0;
    for _ in 0..opts.max_mechanisms {
        let free: Vec<usize> = ctx.base_free.iter().chain(&active).copied().collect();
        if !active.is_empty() {
            // A score is only as good as the fit it is taken at: converge the extended
            // model before asking what else it lacks.
            if !ctx.in_time_at(polish_and_rank_evals(free.len(), opts), pace) {
                break;
            }
            unpolished = x.clone();
            x = polish(ctx, x, &free, opts)?;
            polished = true;
            (current, current_res) = ctx.standing(&x, free.len());
        }
        // The whole command keeps to its budget: short of time for the ranking, the
        // mismatches located above stand alone.
        if !ctx.in_time_at(RANK_EVALS, pace) {
            let verdict = "time budget spent before the mechanisms could be ranked: `calibrate diagnose` on this run ranks and refits them (the simulations so far are cached)".to_string();
            say(&verdict);
            rounds.push(Round::untried(Vec::new(), &current, polished, verdict));
            break;
        }
        let (tried, accepted) = round(
            ctx,
            &active,
            confirm::RoundAt {
                x: &x,
                unpolished: &unpolished,
                free: &free,
                current: &current,
                polished,
                pace,
            },
            &current_res,
            opts,
            say,
        )?;
        rounds.extend(tried);
        let Some(Trial {
            index,
            refit: refitted,
            ..
        }) = accepted
        else {
            break;
        };
        active.push(index);
        pace = refitted.pace;
        x = refitted.params;
        current = refitted.after;
        current_res = refitted.residuals;
        if current_res.iter().all(|r| r.within) {
            break;
        }
    }
    Ok(Search {
        x,
        active,
        current,
        current_res,
        rounds,
        pace,
    })
}

/// One round at `at`: the mechanisms not yet `active` ranked on the residuals `res`, and
/// the significant ones tried; the rounds it adds (one saying so when none is significant),
/// and the trial accepted.
fn round(
    ctx: &Context,
    active: &[usize],
    at: confirm::RoundAt,
    res: &[Residual],
    opts: Options,
    say: &mut dyn FnMut(&str),
) -> Result<(Vec<Round>, Option<Trial>)> {
    let idle: Vec<usize> = ctx
        .mechanisms
        .clone()
        .filter(|i| !active.contains(i))
        .collect();
    let ranked = rank::rank(ctx, at.x, at.free, &idle, res, at.pace);
    if rank::significant(&ranked).is_empty() {
        let left = locate::locate(&ctx.targets.targets, &ctx.scales.unweighted(res), ctx.ci_cd);
        let verdict = rank::none_significant(&ranked, &left);
        let listed = ranked.into_iter().map(|c| c.1).collect();
        return Ok((
            vec![Round::untried(listed, at.current, at.polished, verdict)],
            None,
        ));
    }
    confirm::confirm(ctx, at, &ranked, opts, say)
}

/// Most times the final fit is polished again from a better profile point (see [`settle`]).
const CONTINUATIONS: usize = 2;

/// The accepted mechanisms' intervals at the rounds' final fit, and that fit settled where
/// the intervals' simulated profile found it short of its minimum: a profile point that fits
/// better by more than a standard error's rise (the refit stopped in a curved valley, as
/// closure's with the contacts' stiffness) starts a polish of every free parameter, and the
/// intervals are taken again at the lower χ² it reaches, at most [`CONTINUATIONS`] times.
/// The rounds' decisions stand (each was taken at equal effort); the evaluations the
/// continuation took are returned, to be shown with the effort.
fn settle(
    ctx: &Context,
    mut search: Search,
    opts: Options,
    say: &mut dyn FnMut(&str),
) -> Result<(Search, Vec<Interval>, usize)> {
    let free: Vec<usize> = ctx
        .base_free
        .iter()
        .chain(&search.active)
        .copied()
        .collect();
    let intervals_in_time = free.len() + FRESH_SEEDS as usize;
    if search.active.is_empty() {
        return Ok((search, Vec::new(), 0));
    }
    if !ctx.in_time_at(intervals_in_time, search.pace) {
        say("no time left for the recovered magnitudes' intervals");
        return Ok((search, Vec::new(), 0));
    }
    let evaluations = || ctx.eval.history.lock().expect("history").len();
    let before = evaluations();
    let take = |s: &Search| final_intervals(ctx, s, &free);
    let mut intervals = take(&search);
    for _ in 0..CONTINUATIONS {
        let Some(start) = intervals.iter().find_map(|i| i.better.clone()) else {
            break;
        };
        if !ctx.in_time_at(
            polish_budget(free.len(), opts) + intervals_in_time,
            search.pace,
        ) {
            break;
        }
        let polished = polish(ctx, start, &free, opts)?;
        let (current, res) = ctx.standing(&polished, free.len());
        if current.chi2 >= search.current.chi2 {
            break;
        }
        say(&format!(
            "a profile point fitted better than the refit: polished again from it, χ² {:.1} → {:.1}",
            search.current.chi2, current.chi2
        ));
        (search.x, search.current, search.current_res) = (polished, current, res);
        intervals = take(&search);
    }
    Ok((search, intervals, evaluations() - before))
}

/// The diagnosis from where the rounds ended: the mechanisms accepted with their
/// `intervals`, what is left unexplained, and the verdict in words.
fn conclude(
    ctx: &Context,
    search: Search,
    intervals: Vec<Interval>,
    base: Baseline,
    effort: Effort,
    start: Instant,
) -> Diagnosis {
    let targets = ctx.targets;
    let Search {
        x,
        active,
        current,
        current_res,
        rounds,
        ..
    } = search;
    let first = base.standing;
    let accepted: Vec<MechanismId> = active
        .iter()
        .filter_map(|&i| targets.parameters[i].name.mechanism())
        .collect();
    let mismatches_after = locate::locate(
        &targets.targets,
        &ctx.scales.unweighted(&current_res),
        ctx.ci_cd,
    );
    let found: Vec<String> = accepted
        .iter()
        .map(|id| match intervals.iter().find(|i| &i.mechanism == id) {
            Some(i) => format!("{id} ({})", i.words()),
            None => id.to_string(),
        })
        .collect();
    let verdict = verdict(
        &found,
        &rounds,
        &first,
        &current,
        &mismatches_after,
        &effort,
    );
    Diagnosis {
        mismatches: base.mismatches,
        candidates: confirmed_ranking(&rounds, &accepted),
        chosen: accepted.first().cloned(),
        accepted,
        misfit_before: first.misfit,
        misfit_after: current.misfit,
        bic_before: first.bic,
        bic_after: current.bic,
        rounds,
        params: targets.named(&x),
        intervals,
        targets_before: base.residuals,
        targets_after: current_res,
        mismatches_after,
        verdict,
        effort: Some(effort),
        simulations_run: ctx.eval.simulations_run(),
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// The verdict in words: the mechanisms `found` with the fall they bring from the `first`
/// fit to the `current` one, what they leave unexplained, and whether the base fit had the
/// same effort; or, with none found, the last round's own verdict.
fn verdict(
    found: &[String],
    rounds: &[Round],
    first: &Standing,
    current: &Standing,
    mismatches_after: &[Mismatch],
    effort: &Effort,
) -> String {
    if found.is_empty() {
        return rounds
            .last()
            .map_or("nothing to diagnose".to_string(), |r| r.verdict.clone());
    }
    let mut v = format!(
        "the model lacked {}; with it the misfit falls {:.3} → {:.3} and BIC {:.1} → {:.1}",
        found.join(" and "),
        first.misfit,
        current.misfit,
        first.bic,
        current.bic
    );
    if let Some(list) = locate::unexplained(mismatches_after) {
        v += &format!(
            "; the misfit left in {list} is not explained by any mechanism of the catalogue"
        );
    }
    if effort.unequal() {
        v += "; but the calibration was still falling and no time was left to polish the base model, so part of that fall may be optimisation the base fit lacked";
    }
    if effort.continued > 0 {
        v += &format!("; after the decision the fit was polished again from a profile point that fitted better than the refit ({} evaluations)", effort.continued);
    }
    v
}

/// The accepted mechanisms' intervals at the rounds' final fit (`free` fitted), each low
/// end checked against the exact profile at none that the round which accepted it measured
/// (its polished fit without it).
fn final_intervals(ctx: &Context, search: &Search, free: &[usize]) -> Vec<Interval> {
    let chi2 = search.current.chi2;
    let needed = intervals::profile_rise(ctx, chi2, free.len());
    let mut found = magnitude_intervals(ctx, &search.x, free, &search.active, chi2, search.pace);
    for i in &mut found {
        let fall = search
            .rounds
            .iter()
            .filter(|r| r.accepted && r.tried == Some(i.mechanism))
            .find_map(|r| fall_from_none(r.polished, &r.before, r.after.as_ref()?.chi2));
        let name = ParamName::Physics(i.mechanism);
        let param = ctx.targets.parameters.iter().find(|p| p.name == name);
        if let (Some(fall), Some(p)) = (fall, param) {
            i.floor_by_profile(p.bounds[0], fall, needed);
        }
    }
    found
}

/// How far a refit's χ² (`after_chi2`) fell from the profile at none: the round's fit
/// `before`, the model without the mechanism with every other parameter refitted, where that
/// fit was `polished`; None where the time budget skipped the polish (the fall then holds
/// the base parameters' own optimisation).
fn fall_from_none(polished: bool, before: &Standing, after_chi2: f64) -> Option<f64> {
    polished.then_some(before.chi2 - after_chi2)
}

/// The first round's ranking after confirmation by refitting: the accepted mechanisms first
/// (in the order found), then the untried ones by score, then those a refit rejected.
fn confirmed_ranking(rounds: &[Round], accepted: &[MechanismId]) -> Vec<Candidate> {
    let Some(first) = rounds.first() else {
        return Vec::new();
    };
    let tried_by = |undecided: bool| -> Vec<&MechanismId> {
        rounds
            .iter()
            .filter(|r| !r.accepted && r.undecided == undecided)
            .filter_map(|r| r.tried.as_ref())
            .filter(|t| !accepted.contains(t))
            .collect()
    };
    let (rejected, undecided) = (tried_by(false), tried_by(true));
    let status = |c: &Candidate| {
        if accepted.contains(&c.mechanism) {
            "accepted"
        } else if rejected.contains(&&c.mechanism) {
            "rejected"
        } else if undecided.contains(&&c.mechanism) {
            "undecided"
        } else {
            "untried"
        }
    };
    let mut out: Vec<Candidate> = first
        .candidates
        .iter()
        .map(|c| Candidate {
            status: status(c).into(),
            ..c.clone()
        })
        .collect();
    let order = |c: &Candidate| match c.status.as_str() {
        "accepted" => accepted.iter().position(|a| *a == c.mechanism).unwrap_or(0),
        "undecided" | "untried" => accepted.len(),
        _ => accepted.len() + 1,
    };
    // Stable: within a class the score order stays.
    out.sort_by_key(order);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn residuals(z: &[f64]) -> Vec<Residual> {
        z.iter()
            .map(|&z| Residual {
                name: String::new(),
                target: 0.0,
                tol: 1.0,
                achieved: z,
                within: z.abs() <= 1.0,
                z,
                weight: 1.0,
            })
            .collect()
    }

    #[test]
    fn a_point_that_scatters_over_the_unseen_specimens_counts_for_less() {
        let scales = Scales {
            weight: vec![1.0; 2],
            noise: vec![1.0; 2],
        };
        // Target 0 is stable and the second model mends it (z 5 → 0); target 1 is a point
        // near a peak that the second model's third specimen passes early (z 1 → −30).
        let res: Vec<[Vec<Residual>; 2]> = [1.0, 1.0, -30.0]
            .into_iter()
            .map(|odd| [residuals(&[5.0, 1.0]), residuals(&[0.0, odd])])
            .collect();
        let pairs = scales.unseen_pairs(&res, |_| true);
        // The variance around the second model on target 1 is 320⅓, pooled with the first's
        // (zero) 160⅙.
        let s2 = 1.0 + (320.0 + 1.0 / 3.0) / 2.0;
        assert!((pairs[2].1 - 900.0 / s2).abs() < 1e-9, "{pairs:?}");
        let fall: f64 = pairs.iter().map(|(b, a)| b - a).sum();
        assert!(fall > 69.0, "the mended target decides: {pairs:?}");
        // Scaled by the noise alone, the odd point would outweigh it.
        let unscaled: f64 = res.iter().map(|[b, a]| sq(b) - sq(a)).sum();
        assert!(unscaled < 0.0);
        // A target that failed on one specimen is left out on every specimen.
        let mut failed = res.clone();
        failed[2][1][0].z = FAILED_Z;
        let pairs = scales.unseen_pairs(&failed, |_| true);
        assert!(
            pairs.iter().all(|(b, _)| (b - 1.0 / s2).abs() < 1e-9),
            "{pairs:?}"
        );
    }

    fn sq(r: &[Residual]) -> f64 {
        r.iter().map(|r| r.z * r.z).sum()
    }
}
