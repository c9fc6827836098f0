//! Discrepancy diagnosis of a calibrated run (architecture.md §6): locate where the model
//! misses, score every mechanism of the catalogue by what its parameter can explain beyond
//! the fitted ones (a score test at its null value), switch the best-supported one on, refit
//! (warm start), and accept it only when BIC improves and it predicts a specimen neither fit
//! has seen better than the base model; then look again for a second one.
//!
//! Noise scale: each residual is divided by √(1 + s²), s the seed-to-seed spread of its
//! property in tolerance units (from the calibration's evidence), so what the specimen's
//! grain pattern makes uncertain counts for less. Every simulation goes through the run's
//! evaluator and log: re-running a diagnosis is free.

pub mod intervals;
pub mod locate;
pub mod report;
pub mod score;

use crate::calibrate::evaluator::{log_path, read_log, Evaluator};
use crate::calibrate::evidence::{affects, jacobian, jacobian_with_steps};
use crate::calibrate::record::Best;
use crate::calibrate::{calibrate, Method, Stage};
use crate::error::{Error, Result};
use crate::lab::TestKind;
use crate::model::physics::{MechanismId, MECHANISMS};
use crate::targets::misfit::{misfit, residual, Residual, FAILED_Z};
use crate::targets::space::{from_unit, to_unit};
use crate::targets::{tests_of, ParamName, Parameter, Scale, Target, Targets};
use intervals::{magnitude_intervals, room, Interval};
use locate::Mismatch;
use rayon::prelude::*;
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
/// A BIC difference below this is barely worth a mention (Kass & Raftery 1995).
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
    /// The smallest magnitude (its own unit) that could score enough to be tried, had it made
    /// these recordings alone, to first order: a lower bound on what they can show (another
    /// specimen and the free parameters can hide more); None beyond its range.
    #[serde(default)]
    pub detectable: Option<f64>,
    /// After confirmation: "accepted", "rejected" (refitted, and failed BIC or the held-out
    /// check, or a rival fitted better) or "untried".
    #[serde(default)]
    pub status: String,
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
    pub passed: bool,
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
}

impl Round {
    /// A round that ends without refitting anything.
    fn untried(candidates: Vec<Candidate>, before: &Standing, verdict: String) -> Self {
        Self {
            candidates,
            tried: None,
            before: before.clone(),
            after: None,
            held_out: None,
            value: None,
            accepted: false,
            verdict,
        }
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
    base_free: Vec<usize>,
    budget: Option<TimeBudget>,
}

impl Context<'_> {
    /// Evaluations that still end before the deadline at `pace` (the calibration's where
    /// None, or slower); None without a deadline.
    fn evals_left(&self, pace: Option<Duration>) -> Option<usize> {
        self.budget.map(|b| {
            let pace = pace.map_or(b.pace, |p| p.max(b.pace));
            let left = b.deadline.saturating_duration_since(Instant::now());
            (left.as_secs_f64() / pace.as_secs_f64().max(1e-9)) as usize
        })
    }

    /// Whether `evals` more evaluations end before the deadline.
    fn in_time(&self, evals: usize) -> bool {
        self.evals_left(None).is_none_or(|left| evals <= left)
    }

    fn residuals(&self, x: &[f64]) -> Vec<Residual> {
        self.residuals_on(x, self.targets.seed)
    }

    /// Every target's residual at `x` on the specimens of `seed`.
    fn residuals_on(&self, x: &[f64], seed: u64) -> Vec<Residual> {
        let props = self
            .eval
            .properties_on(x, &tests_of(&self.targets.targets), seed);
        self.targets
            .targets
            .iter()
            .map(|t| residual(t, &props))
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

    /// χ² at `a` and at `b` summed over the [`FRESH_SEEDS`] unseen specimens from `first`
    /// (simulated side by side).
    fn chi2_pair_unseen(&self, a: &[f64], b: &[f64], first: u64, name: ParamName) -> (f64, f64) {
        let pairs: Vec<(f64, f64)> = (first..first + FRESH_SEEDS)
            .into_par_iter()
            .map(|seed| self.chi2_pair_on(a, b, seed, name))
            .collect();
        pairs
            .iter()
            .fold((0.0, 0.0), |(sa, sb), (pa, pb)| (sa + pa, sb + pb))
    }

    /// χ² at `a` and at `b` on the specimens of `seed`, over the targets of the tests that
    /// parameter `name` acts on and that both produced: a simulation that fails on one
    /// specimen says nothing about the physics.
    fn chi2_pair_on(&self, a: &[f64], b: &[f64], seed: u64, name: ParamName) -> (f64, f64) {
        let (ra, rb) = (self.residuals_on(a, seed), self.residuals_on(b, seed));
        let (ea, eb) = (self.scales.e(&ra), self.scales.e(&rb));
        let both = |j: &usize| {
            affects(name, self.targets.targets[*j].test)
                && ra[*j].z.abs() < FAILED_Z
                && rb[*j].z.abs() < FAILED_Z
        };
        let sum = |e: &[f64]| -> f64 { (0..e.len()).filter(both).map(|j| e[j] * e[j]).sum() };
        (sum(&ea), sum(&eb))
    }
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

fn candidate_words(id: MechanismId, s: &score::Score, evidence: &[(TestKind, f64)]) -> String {
    let m = id.mechanism();
    let tests: Vec<String> = evidence
        .iter()
        .take(3)
        .map(|(t, f)| format!("{t} {:.0} %", 100.0 * f))
        .collect();
    format!(
        "{}: explains {:.0} % of the remaining misfit (LM = {:.1}, p = {:.2e}); signature: {}; evidence from {}",
        m.what,
        100.0 * s.explained,
        s.lm,
        s.p_value,
        m.signature,
        if tests.is_empty() { "none".into() } else { tests.join(", ") }
    )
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

/// Holm's step-down at `alpha` over one round's p values, sorted ascending: how many lead
/// the list significantly (the j-th smallest of m passes below alpha/(m − j), and the first
/// that fails stops the list).
fn holm_significant(p_sorted: &[f64], alpha: f64) -> usize {
    let m = p_sorted.len();
    p_sorted
        .iter()
        .enumerate()
        .take_while(|(j, p)| **p < alpha / (m - j) as f64)
        .count()
}

/// What the recordings could have shown: each mechanism's smallest detectable magnitude.
/// The systematic mismatches of `mismatches` in words ("ucs CD/UCS (all, z −4.2), …"), or
/// None where there are none.
fn unexplained(mismatches: &[locate::Mismatch]) -> Option<String> {
    let list: Vec<String> = mismatches
        .iter()
        .filter(|m| m.systematic)
        .map(|m| format!("{} {} ({}, z {:+.1})", m.test, m.quantity, m.range, m.z))
        .collect();
    (!list.is_empty()).then(|| list.join(", "))
}

fn detection_limits(candidates: &[Candidate]) -> String {
    let limit = |c: &Candidate| {
        let unit = match c.mechanism.mechanism().unit {
            "deg" => "°",
            "-" => "",
            u => u,
        };
        c.detectable
            .map(|v| format!("{} below {}{unit}", c.mechanism, three_figures(v)))
    };
    let mut hidden: Vec<String> = candidates.iter().filter_map(limit).collect();
    let beyond: Vec<&str> = candidates
        .iter()
        .filter(|c| c.detectable.is_none())
        .map(|c| c.mechanism.name())
        .collect();
    if !beyond.is_empty() {
        hidden.push(format!("{} anywhere in its range", beyond.join(" or ")));
    }
    format!(
        "to first order these recordings could not have shown {} (lower bounds: another specimen and the free parameters may hide more)",
        hidden.join(", ")
    )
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
    let (previous, torn) = read_log(&log_path(dir));
    if let Some(msg) = torn {
        say(&format!("warning: {msg}"));
    }
    let eval = Evaluator::new(&targets, Some(&log_path(dir)), previous)?;
    let noise: Vec<f64> = (0..targets.targets.len())
        .map(|j| {
            let s = best.spread.get(j).map_or(0.0, |r| r.std_over_tol);
            (1.0 + if s.is_finite() { s * s } else { 0.0 }).sqrt()
        })
        .collect();
    let ctx = Context {
        eval,
        targets: &targets,
        scales: Scales {
            weight: targets.targets.iter().map(|t| t.weight).collect(),
            noise,
        },
        base_free: base_targets.free(),
        budget: opts.budget,
    };
    // From the least-squares minimum: the score test and BIC compare likelihoods, which are
    // greatest there, whichever point the calibration reports as its fit.
    let mut x: Vec<f64> = targets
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
    let ci_cd = lab_ci_cd(&targets);
    let (calibrated, _) = ctx.standing(&x, ctx.base_free.len());
    // What each round's polish started from: a refit may start there as well.
    let mut unpolished = x.clone();
    // The extended model's refit gets a fresh budget; the base model gets the same first, so
    // what the comparison credits to a mechanism is not simply more optimisation.
    if ctx.in_time(polish_and_rank_evals(ctx.base_free.len(), opts)) {
        x = polish(&ctx, x, &ctx.base_free, opts)?;
    } else {
        say("no time left to polish the base model first: diagnosing at the calibrated fit");
    }
    let (first, res0) = ctx.standing(&x, ctx.base_free.len());
    if first.chi2 < calibrated.chi2 {
        say(&format!(
            "base model polished first: χ² {:.1} → {:.1}",
            calibrated.chi2, first.chi2
        ));
    }
    let mismatches = locate::locate(&targets.targets, &ctx.scales.unweighted(&res0), ci_cd);
    let systematic = mismatches.iter().filter(|m| m.systematic).count();
    say(&format!(
        "diagnosis: χ² {:.1}, {systematic} systematic mismatches",
        first.chi2
    ));
    let mut active: Vec<usize> = Vec::new();
    let mut rounds: Vec<Round> = Vec::new();
    let mut current = first.clone();
    let mut current_res = res0.clone();
    for _ in 0..opts.max_mechanisms {
        let free: Vec<usize> = ctx.base_free.iter().chain(&active).copied().collect();
        if !active.is_empty() {
            // A score is only as good as the fit it is taken at: converge the extended
            // model before asking what else it lacks.
            if !ctx.in_time(polish_and_rank_evals(free.len(), opts)) {
                break;
            }
            unpolished = x.clone();
            x = polish(&ctx, x, &free, opts)?;
            (current, current_res) = ctx.standing(&x, free.len());
        }
        // The whole command keeps to its budget: short of time for the ranking, the
        // mismatches located above stand alone.
        if !ctx.in_time(RANK_EVALS) {
            let verdict = "time budget spent before the mechanisms could be ranked: `calibrate diagnose` on this run ranks and refits them (the simulations so far are cached)".to_string();
            say(&verdict);
            rounds.push(Round::untried(Vec::new(), &current, verdict));
            break;
        }
        let idle: Vec<usize> = (base_targets.parameters.len()..targets.parameters.len())
            .filter(|i| !active.contains(i))
            .collect();
        let e = ctx.scales.e(&current_res);
        let jac = ctx.scales.rows(jacobian(&ctx.eval, &x, &free));
        let room = room(&targets, &x, &free);
        // Each mechanism's signature is the secant to its probe magnitude: several of them
        // (friction, scatter, dilation) act only past a threshold, so a small step can miss
        // them.
        let steps: Vec<f64> = idle
            .iter()
            .map(|&i| {
                let p = &targets.parameters[i];
                let probe = p
                    .name
                    .mechanism()
                    .map_or(p.bounds[1] * 0.1, |m| m.mechanism().probe);
                to_unit(p, probe).clamp(0.01, 1.0)
            })
            .collect();
        let sens = ctx
            .scales
            .rows(jacobian_with_steps(&ctx.eval, &x, &idle, &steps));
        // What a mechanism must score to be tried had it made the recordings alone on top of
        // what is left: significant at Holm's first (strictest) threshold, and its share of
        // the grown misfit large enough.
        let lm_needed = score::lm_for_p(ALPHA / idle.len().max(1) as f64)
            .max(score::sq(&e) * MIN_EXPLAINED / (1.0 - MIN_EXPLAINED));
        let mut candidates: Vec<(usize, Candidate, score::Score)> = idle
            .iter()
            .enumerate()
            .map(|(c, &i)| {
                let g: Vec<f64> = sens.iter().map(|row| row[c]).collect();
                let s = score::score(&e, &jac, &room, &g);
                let p = &targets.parameters[i];
                let detectable =
                    score::detectable(&jac, &room, &g, lm_needed).map(|u| from_unit(p, u));
                let mut evidence: Vec<(TestKind, f64)> = Vec::new();
                for (share, t) in s.shares.iter().zip(&targets.targets) {
                    match evidence.iter_mut().find(|(n, _)| *n == t.test) {
                        Some(entry) => entry.1 += share,
                        None => evidence.push((t.test, *share)),
                    }
                }
                evidence.retain(|(_, f)| *f > 0.0);
                evidence.sort_by(|a, b| b.1.total_cmp(&a.1));
                let id = p
                    .name
                    .mechanism()
                    .expect("an idle parameter is a mechanism's");
                let words = candidate_words(id, &s, &evidence);
                let cand = Candidate {
                    mechanism: id,
                    score: s.lm,
                    p_value: s.p_value,
                    explained: s.explained,
                    evidence,
                    words,
                    detectable,
                    status: "untried".into(),
                };
                (i, cand, s)
            })
            .collect();
        candidates.sort_by(|a, b| b.1.score.total_cmp(&a.1.score));
        let listed: Vec<Candidate> = candidates.iter().map(|c| c.1.clone()).collect();
        // The scores have one degree of freedom each: best score first is smallest p first.
        let p_sorted: Vec<f64> = candidates.iter().map(|c| c.2.p_value).collect();
        let significant: Vec<&(usize, Candidate, score::Score)> = candidates
            .iter()
            .take(holm_significant(&p_sorted, ALPHA))
            .filter(|c| c.2.explained >= MIN_EXPLAINED)
            .take(TRIES_PER_ROUND)
            .collect();
        if significant.is_empty() {
            // Systematic mismatches with nothing in the catalogue to explain them are physics
            // outside it, never "nothing missing".
            let systematic = locate::locate(
                &targets.targets,
                &ctx.scales.unweighted(&current_res),
                ci_cd,
            );
            let head = match unexplained(&systematic) {
                Some(list) => format!(
                    "the misfit in {list} is not explained by any mechanism of the catalogue: none explains"
                ),
                None => "nothing missing: no mechanism explains".to_string(),
            };
            let verdict = format!(
                "{head} at least {:.0} % of the remaining misfit at p < {} (familywise {ALPHA}: Holm over {} mechanisms); {}",
                100.0 * MIN_EXPLAINED,
                three_figures(ALPHA / p_sorted.len().max(1) as f64),
                p_sorted.len(),
                detection_limits(&listed)
            );
            rounds.push(Round::untried(listed, &current, verdict));
            break;
        }
        // Confirm the candidates by refitting each (best score first) and take, of those that
        // pass, the one that fits best: the score is first order, and two mechanisms with
        // alike signatures (closure's and dilation's compliance) are told apart by their fits.
        let mut trials: Vec<Trial> = Vec::new();
        // Each refit frees one parameter more than this round fits: every search has one budget.
        let full = refit_budget(free.len() + 1, opts);
        for (m_idx, top, top_score) in significant {
            // Every candidate adds one parameter, so none can beat a passing refit's BIC by
            // more than the χ² that refit leaves.
            if trials
                .iter()
                .any(|t| t.passes && t.refit.after.chi2 < DECISIVE_BIC)
            {
                break;
            }
            // Short of time a refit searches with what its starts and held-out check leave
            // (see `refit`): a first confirmation now beats none, and `calibrate diagnose`
            // goes on from the cached simulations.
            if !ctx.in_time(REFIT_OVERHEAD) {
                let verdict = format!(
                    "time budget spent before {} could be refitted: `calibrate diagnose` on this run confirms it (the simulations so far are cached)",
                    top.mechanism
                );
                say(&verdict);
                if trials.is_empty() {
                    rounds.push(Round::untried(listed.clone(), &current, verdict));
                }
                break;
            }
            say(&format!("trying {}", top.words));
            let refitted = refit(&ctx, [&x, &unpolished], &free, *m_idx, top_score, full)?;
            trials.push(Trial {
                index: *m_idx,
                mechanism: top.mechanism,
                passes: refitted.after.bic < current.bic && refitted.held_out.passed,
                refit: refitted,
            });
        }
        let best = trials
            .iter()
            .enumerate()
            .filter(|(_, t)| t.passes)
            .min_by(|a, b| a.1.refit.after.bic.total_cmp(&b.1.refit.after.bic))
            .map(|(k, _)| k);
        for (k, t) in trials.iter().enumerate() {
            let (after, held_out) = (&t.refit.after, &t.refit.held_out);
            let accepted = best == Some(k);
            let outcome = match (accepted, t.passes, best) {
                (true, ..) => "accepted".to_string(),
                (false, true, Some(b)) => {
                    format!("passes, but {} fits better", trials[b].mechanism)
                }
                _ => "rejected".to_string(),
            };
            let mut verdict = format!(
                "{} {outcome}: BIC {:.1} → {:.1}, held-out {} χ² {:.1} → {:.1}",
                t.mechanism,
                current.bic,
                after.bic,
                held_out.test,
                held_out.chi2_before,
                held_out.chi2_after
            );
            if t.refit.searched < full {
                let search = match t.refit.searched {
                    0 => format!("its best start, without the search's {full} evaluations"),
                    had => format!("{had} of its search's {full} evaluations"),
                };
                verdict += &format!(
                    " (a short refit, what the time budget left: {search}; `calibrate diagnose` on this run refits in full from the cached simulations)"
                );
            }
            say(&verdict);
            rounds.push(Round {
                candidates: listed.clone(),
                tried: Some(t.mechanism),
                before: current.clone(),
                after: Some(after.clone()),
                held_out: Some(held_out.clone()),
                value: Some(t.refit.value),
                accepted,
                verdict,
            });
        }
        let Some(Trial {
            index,
            refit: refitted,
            ..
        }) = best.map(|k| trials.swap_remove(k))
        else {
            break;
        };
        active.push(index);
        x = refitted.params;
        current = refitted.after;
        current_res = refitted.residuals;
        if current_res.iter().all(|r| r.within) {
            break;
        }
    }
    let accepted: Vec<MechanismId> = active
        .iter()
        .filter_map(|&i| targets.parameters[i].name.mechanism())
        .collect();
    let mismatches_after = locate::locate(
        &targets.targets,
        &ctx.scales.unweighted(&current_res),
        ci_cd,
    );
    let free: Vec<usize> = ctx.base_free.iter().chain(&active).copied().collect();
    let intervals = if active.is_empty() {
        Vec::new()
    } else if ctx.in_time(free.len() + FRESH_SEEDS as usize) {
        magnitude_intervals(&ctx, &x, &free, &active, current.chi2)
    } else {
        say("no time left for the recovered magnitudes' intervals");
        Vec::new()
    };
    let found: Vec<String> = accepted
        .iter()
        .map(|id| match intervals.iter().find(|i| &i.mechanism == id) {
            Some(i) => format!("{id} ({})", i.words()),
            None => id.to_string(),
        })
        .collect();
    let verdict = match found.as_slice() {
        [] => rounds
            .last()
            .map_or("nothing to diagnose".to_string(), |r| r.verdict.clone()),
        ids => {
            let mut v = format!(
                "the model lacked {}; with it the misfit falls {:.3} → {:.3} and BIC {:.1} → {:.1}",
                ids.join(" and "),
                first.misfit,
                current.misfit,
                first.bic,
                current.bic
            );
            if let Some(list) = unexplained(&mismatches_after) {
                v += &format!(
                    "; the misfit left in {list} is not explained by any mechanism of the catalogue"
                );
            }
            v
        }
    };
    let d = Diagnosis {
        mismatches,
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
        targets_before: res0,
        targets_after: current_res,
        mismatches_after,
        verdict,
        simulations_run: ctx.eval.simulations_run(),
        wall_s: start.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&d).map_err(|e| Error::Internal(e.to_string()))?;
    crate::output::write_atomic(&dir.join("diagnosis.json"), json.as_bytes())?;
    // Written; a log that could not keep its simulations is still the user's to know.
    if let Some(e) = ctx.eval.checkpoint_error() {
        return Err(e);
    }
    Ok(d)
}

/// The first round's ranking after confirmation by refitting: the accepted mechanisms first
/// (in the order found), then the untried ones by score, then those a refit rejected.
fn confirmed_ranking(rounds: &[Round], accepted: &[MechanismId]) -> Vec<Candidate> {
    let Some(first) = rounds.first() else {
        return Vec::new();
    };
    let rejected: Vec<&MechanismId> = rounds
        .iter()
        .filter(|r| !r.accepted)
        .filter_map(|r| r.tried.as_ref())
        .filter(|t| !accepted.contains(t))
        .collect();
    let status = |c: &Candidate| {
        if accepted.contains(&c.mechanism) {
            "accepted"
        } else if rejected.contains(&&c.mechanism) {
            "rejected"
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
        "untried" => accepted.len(),
        _ => accepted.len() + 1,
    };
    // Stable: within a class the score order stays.
    out.sort_by_key(order);
    out
}

/// Evaluations of a polish of `free` parameters.
fn polish_budget(free: usize, opts: Options) -> usize {
    (opts.refit_evals / 2).max(3 * (free + 1))
}

/// Evaluations a polish takes with the ranking that must follow it: at the polished point
/// the ranking needs a fresh Jacobian and every mechanism's secant, so a polish is only
/// started when both fit in the time left.
fn polish_and_rank_evals(free: usize, opts: Options) -> usize {
    polish_budget(free, opts) + free + RANK_EVALS
}

/// Evaluations, at the calibration's pace, that the ranking's mechanism columns take: one per
/// mechanism and half as much again, since the probes run slower than the base model (on LdB
/// the six took 8.1 of the calibration's evaluations, shear dilation's 4× the others).
const RANK_EVALS: usize = MECHANISMS.len() * 3 / 2;

/// Evaluations of a refit of `free` parameters (the mechanism's among them) before its
/// polish.
fn refit_budget(free: usize, opts: Options) -> usize {
    // A Jacobian and a step or two at the least.
    opts.refit_evals.max(3 * (free + 1))
}

/// Evaluations of a refit's held-out check: both models on each unseen specimen.
const HELD_OUT_EVALS: usize = 2 * FRESH_SEEDS as usize;
/// Evaluations a refit takes besides its search: its three starts and the held-out check.
const REFIT_OVERHEAD: usize = 3 + HELD_OUT_EVALS;

/// The search a refit of `free` parameters gets, its starts done, out of the `left`
/// evaluations the deadline allows (None: no deadline): its `full` budget, or what the
/// held-out check leaves, down to one Levenberg–Marquardt iteration (its start, a Jacobian
/// and two trial steps); 0 when not even that fits, and the best start stands.
fn refit_share(full: usize, free: usize, left: Option<usize>) -> usize {
    let share = left.map_or(full, |l| full.min(l.saturating_sub(HELD_OUT_EVALS)));
    if share >= free + 3 {
        share
    } else {
        0
    }
}

fn polish(ctx: &Context, x: Vec<f64>, free: &[usize], opts: Options) -> Result<Vec<f64>> {
    let stage = Stage {
        name: "polish before scoring",
        params: free.to_vec(),
        targets: ctx.targets.targets.iter().collect(),
        budget: polish_budget(free.len(), opts),
    };
    let fit = calibrate(&ctx.eval, &[stage], Method::Lm, x.clone(), |_| {})
        .map_err(|e| Error::Internal(e.to_string()))?;
    let chi2 = |p: &[f64]| ctx.standing(p, free.len()).0.chi2;
    Ok(if chi2(&fit.params) < chi2(&x) {
        fit.params
    } else {
        x
    })
}

/// A candidate refitted in a round: its parameter's index, its id, what the refit gave and
/// whether it passed both BIC and the held-out check.
struct Trial {
    index: usize,
    mechanism: MechanismId,
    refit: Refit,
    passes: bool,
}

/// What a refit with a mechanism gave.
struct Refit {
    /// The mechanism's fitted value.
    value: f64,
    after: Standing,
    held_out: HeldOut,
    params: Vec<f64>,
    residuals: Vec<Residual>,
    /// Evaluations its search had: fewer than its full budget where the time budget cut it
    /// short.
    searched: usize,
}

/// Refits with mechanism `m` free on every target and checks it on unseen specimens. It
/// warm-starts at the best of three: the score's first-order step of the mechanism alone and
/// its Gauss–Newton step with the fitted parameters' moves, both from the polished fit `x`,
/// and the step alone from the fit before that polish. The polish fits the base model to
/// every target, so it gives up the targets the mechanism is needed for (on LdB it trades E
/// for the hydrostatic K); the unpolished fit kept them, and the mechanism may reconcile both.
fn refit(
    ctx: &Context,
    [x, unpolished]: [&[f64]; 2],
    free: &[usize],
    m: usize,
    s: &score::Score,
    full: usize,
) -> Result<Refit> {
    let targets = ctx.targets;
    let p = &targets.parameters[m];
    let step = from_unit(p, s.step.clamp(0.05, 1.0));
    let mut alone = x.to_vec();
    alone[m] = step;
    let mut kept = unpolished.to_vec();
    kept[m] = step;
    let mut joint = alone.clone();
    for (&i, d) in free.iter().zip(&s.shift) {
        let q = &targets.parameters[i];
        joint[i] = from_unit(q, (to_unit(q, x[i]) + d).clamp(0.0, 1.0));
    }
    let mut all_free: Vec<usize> = free.to_vec();
    all_free.push(m);
    let all: Vec<&Target> = targets.targets.iter().collect();
    let mut starts = vec![alone, joint];
    if kept != starts[0] {
        starts.push(kept);
    }
    let started = Instant::now();
    let costs = ctx.eval.misfits(&starts, &all, "refit");
    // The extended model's evaluations may be slower than the calibration's (crack closure's
    // compliant contacts take more steps): the starts measure them.
    let pace = started.elapsed() / starts.len() as u32;
    let budget = refit_share(full, all_free.len(), ctx.evals_left(Some(pace)));
    let (start, _) = starts
        .into_iter()
        .zip(costs)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least two starts");
    let stage = Stage {
        name: "refit",
        params: all_free.clone(),
        targets: all,
        budget,
    };
    let polished = if budget == 0 {
        start
    } else {
        calibrate(&ctx.eval, &[stage], Method::Lm, start, |_| {})
            .map(|f| f.params)
            .map_err(|e| Error::Internal(e.to_string()))?
    };
    // The held-out check: the extended model's prediction on specimens neither fit has seen,
    // over the tests the mechanism acts on. Leaving a test out instead fails where it matters
    // most: a mechanism that resolves a conflict between two tests (closure: the UCS test's
    // E against the hydrostatic K) has no evidence left in either alone.
    let fresh = targets.seed + FRESH_SEED_OFFSET;
    let (before, after) = ctx.chi2_pair_unseen(x, &polished, fresh, p.name);
    let held_out = HeldOut {
        test: format!(
            "the tests it acts on, on {FRESH_SEEDS} unseen specimens (seeds {fresh}–{})",
            fresh + FRESH_SEEDS - 1
        ),
        chi2_before: before,
        chi2_after: after,
        passed: after < before,
    };
    let (after, res) = ctx.standing(&polished, all_free.len());
    Ok(Refit {
        value: polished[m],
        after,
        held_out,
        params: polished,
        residuals: res,
        searched: budget,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_steps_down_and_stops_at_the_first_failure() {
        // Six mechanisms at 1 %: thresholds 0.00167, 0.002, 0.0025, 0.00333, 0.005, 0.01.
        assert_eq!(
            holm_significant(&[1e-4, 1.9e-3, 3e-3, 0.2, 0.3, 0.4], 0.01),
            2
        );
        // The fourth would pass its own threshold, but the third failed first.
        assert_eq!(
            holm_significant(&[1e-4, 1e-4, 0.003, 0.003, 0.3, 0.4], 0.01),
            2
        );
        assert_eq!(holm_significant(&[0.004, 0.009], 0.01), 2);
        assert_eq!(holm_significant(&[0.006, 0.009], 0.01), 0);
        assert_eq!(holm_significant(&[], 0.01), 0);
    }

    #[test]
    fn a_refit_short_of_time_searches_with_what_is_left_down_to_one_iteration() {
        // Ten parameters: one iteration is its start, ten Jacobian columns and two steps.
        assert_eq!(refit_share(33, 10, None), 33);
        assert_eq!(refit_share(33, 10, Some(100)), 33);
        assert_eq!(refit_share(33, 10, Some(HELD_OUT_EVALS + 20)), 20);
        assert_eq!(refit_share(33, 10, Some(HELD_OUT_EVALS + 13)), 13);
        // Short of one iteration the best start stands.
        assert_eq!(refit_share(33, 10, Some(HELD_OUT_EVALS + 12)), 0);
        assert_eq!(refit_share(33, 10, Some(0)), 0);
    }
}
