//! The JSON printed by `simulate --json` (architecture note §3) and a one-line summary.

use crate::lab::Outcome;
use serde_json::{json, Value};

pub fn simulate_report(outcome: &Outcome, wall_s: f64) -> Value {
    json!({
        "test": outcome.test.name(),
        "properties": outcome.properties,
        "counts": outcome.counts(),
        "stop": outcome.records.iter().map(|r| r.stop).collect::<Vec<_>>(),
        "wall_s": wall_s,
    })
}

/// Properties as `key = value` pairs.
pub fn headline(outcome: &Outcome) -> String {
    outcome
        .properties
        .iter()
        .map(|(k, v)| format!("{k} = {v:.4e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

pub fn summary(outcome: &Outcome, wall_s: f64) -> String {
    let c = outcome.counts();
    format!(
        "{}: {}\n  {} grains, {} contacts, {} steps, {} tensile / {} shear / {} mixed cracks, {:.2} s",
        outcome.test.name(),
        headline(outcome),
        c["grains"],
        c["contacts"],
        c["steps"],
        c["tensile_cracks"],
        c["shear_cracks"],
        c["mixed_cracks"],
        wall_s
    )
}
