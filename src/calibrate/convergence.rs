//! Whether the fit had levelled off when its budget ended. A fit still falling is not yet the
//! base model's best: more evaluations alone would lower its misfit, and a diagnosis that
//! credited a mechanism with that fall would be crediting optimisation, not physics.

use serde::{Deserialize, Serialize};

/// The share of the final stage's evaluations over which the fall is measured.
const TAIL: f64 = 0.25;
/// Fewest evaluations in that tail: one Levenberg–Marquardt iteration's two trials.
const MIN_TAIL: usize = 2;
/// Still falling: the best misfit fell by more than this share of itself over the tail...
const RELATIVE: f64 = 0.02;
/// ...and by more than this on the χ² scale (misfit × the targets' total weight): one
/// target moved by one tolerance, the least a parameter's confidence region notices.
const CHI2: f64 = 1.0;

/// Whether the search had levelled off: its own fall at the end, and what the sensitivities
/// at the least-squares minimum say a further step would give (the first-order check, which
/// also speaks where the final stage was too short for its history to tell).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Convergence {
    /// The final stage's last evaluations, where it had enough to tell.
    pub tail: Option<Tail>,
    /// The fitted targets' misfit at the least-squares minimum (the rows with a slope), and
    /// the misfit its sensitivities predict for the best step of at most
    /// [`super::conflict::TRUST`] of each range there.
    pub at_minimum: f64,
    pub predicted: f64,
    pub still_falling: bool,
}

/// The final stage's fall over its last evaluations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tail {
    pub stage: String,
    /// Evaluations of the final stage, and of them the tail the fall is measured over.
    pub evaluations: usize,
    pub tail: usize,
    /// The stage's best misfit before the tail, and at its end.
    pub from: f64,
    pub to: f64,
}

impl Convergence {
    /// "was still falling when its budget ended (best misfit 0.31 → 0.25 over the last 3 of
    /// the 12 evaluations of stage polish; …)".
    pub fn words(&self) -> String {
        let state = if self.still_falling {
            "was still falling when its budget ended"
        } else {
            "had levelled off"
        };
        let tail = self.tail.as_ref().map_or(String::new(), |t| {
            format!(
                "best misfit {:.4} → {:.4} over the last {} of the {} evaluations of stage {}; ",
                t.from, t.to, t.tail, t.evaluations, t.stage
            )
        });
        format!(
            "{state} ({tail}the sensitivities at the least-squares minimum predict misfit {:.4} → {:.4} for a step of at most {} of each range)",
            self.at_minimum,
            self.predicted,
            super::conflict::TRUST
        )
    }
}

/// Whether a fall from misfit `from` to `to`, over targets of total `weight`, is one.
fn falls(from: f64, to: f64, weight: f64) -> bool {
    let fall = from - to;
    fall > RELATIVE * to && fall * weight > CHI2
}

/// The search's final `stage` in `history` (stage, misfit per evaluation, in order: its last
/// run of that stage's evaluations), and the least-squares minimum's misfit `at_minimum`
/// with the `predicted` one a step gives there, over targets of total `weight`.
pub fn judge(
    history: &[(String, f64)],
    stage: &str,
    at_minimum: f64,
    predicted: f64,
    weight: f64,
) -> Convergence {
    let tail = tail(history, stage);
    let still_falling = tail.as_ref().is_some_and(|t| falls(t.from, t.to, weight))
        || falls(at_minimum, predicted, weight);
    Convergence {
        tail,
        at_minimum,
        predicted,
        still_falling,
    }
}

/// The fall of `stage`'s last run of evaluations in `history` over its last quarter; None
/// when it has too few evaluations to tell.
fn tail(history: &[(String, f64)], stage: &str) -> Option<Tail> {
    let end = history.iter().rposition(|(s, _)| s == stage)? + 1;
    let first = history[..end]
        .iter()
        .rposition(|(s, _)| s != stage)
        .map_or(0, |i| i + 1);
    let misfits: Vec<f64> = history[first..end].iter().map(|(_, m)| *m).collect();
    let n = misfits.len();
    let tail = ((n as f64 * TAIL).ceil() as usize).max(MIN_TAIL);
    if n < 2 * tail {
        return None;
    }
    // f64::min passes over NaN: a failed simulation's misfit is no best.
    let best = |m: &[f64]| m.iter().copied().fold(f64::INFINITY, f64::min);
    Some(Tail {
        stage: stage.to_string(),
        evaluations: n,
        tail,
        from: best(&misfits[..n - tail]),
        to: best(&misfits),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn history(stage: &str, misfits: &[f64]) -> Vec<(String, f64)> {
        misfits.iter().map(|&m| (stage.to_string(), m)).collect()
    }

    #[test]
    fn a_fit_halving_its_misfit_to_the_end_is_still_falling() {
        // The stages before it and the fit's final evaluation after it are not its own.
        let mut h = history("strength", &[9.0, 8.0]);
        let m: Vec<f64> = (0..12).map(|k| 4.0 * 0.8f64.powi(k)).collect();
        h.extend(history("all", &m));
        h.extend(history("final", &[m[11]]));
        let c = judge(&h, "all", m[11], m[11], 10.0);
        let t = c.tail.as_ref().unwrap();
        assert_eq!((t.stage.as_str(), t.evaluations, t.tail), ("all", 12, 3));
        assert_eq!((t.from, t.to), (m[8], m[11]));
        assert!(c.still_falling, "{}", c.words());
    }

    #[test]
    fn a_fit_on_a_plateau_has_levelled_off() {
        // Rejected trials (higher misfits) at the end do not make a fall.
        let m = [5.0, 3.0, 2.0, 1.5, 1.41, 1.405, 1.404, 2.0, 1.7, 1.404];
        assert!(!judge(&history("all", &m), "all", 1.404, 1.40, 10.0).still_falling);
    }

    #[test]
    fn a_step_the_sensitivities_predict_to_lower_the_misfit_means_not_converged() {
        // Too short a stage to tell from its history: the first-order check still speaks.
        let h = history("all", &[3.0, 2.0, 2.0]);
        let c = judge(&h, "all", 2.0, 1.2, 10.0);
        assert!(c.tail.is_none());
        assert!(c.still_falling, "{}", c.words());
        assert!(!judge(&h, "all", 2.0, 1.99, 10.0).still_falling);
    }

    #[test]
    fn a_fall_within_the_noise_is_not_a_fall() {
        // 10 % of itself, but 0.05 on the χ² scale of one target of unit weight.
        let m = [5.0, 1.0, 0.6, 0.55, 0.52, 0.5, 0.5, 0.45];
        let c = judge(&history("all", &m), "all", 0.45, 0.45, 1.0);
        assert!(!c.still_falling, "{}", c.words());
        assert!(judge(&history("all", &m), "all", 0.45, 0.45, 100.0).still_falling);
        assert!(!judge(&[], "all", 0.45, 0.40, 1.0).still_falling);
    }

    #[test]
    fn too_few_evaluations_cannot_tell_and_failures_are_no_best() {
        assert_eq!(tail(&history("all", &[3.0, 2.0, 1.0]), "all"), None);
        assert_eq!(tail(&[], "all"), None);
        let m = [f64::NAN, 4.0, f64::NAN, 3.0, 2.9, f64::NAN, 1.0, f64::NAN];
        let t = tail(&history("all", &m), "all").unwrap();
        assert_eq!((t.from, t.to), (2.9, 1.0));
    }
}
