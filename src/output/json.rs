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

/// serde_json writes a non-finite number as `null`; these read such a `null` back (for
/// `#[serde(deserialize_with = …)]`), as NaN (undefined) or infinity (unbounded).
pub mod non_finite {
    use serde::{Deserialize, Deserializer};
    use std::collections::BTreeMap;

    pub fn nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    pub fn nans<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(read(Vec::deserialize(d)?, f64::NAN))
    }

    pub fn infinities<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(read(Vec::deserialize(d)?, f64::INFINITY))
    }

    pub fn nan_rows<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
        let rows: Vec<Vec<Option<f64>>> = Vec::deserialize(d)?;
        Ok(rows.into_iter().map(|r| read(r, f64::NAN)).collect())
    }

    /// Named values (a test's properties: one it could not measure is NaN).
    pub fn nan_map<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
        let m = BTreeMap::<String, Option<f64>>::deserialize(d)?;
        Ok(m.into_iter()
            .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
            .collect())
    }

    /// Named series of (x, y) points.
    #[allow(clippy::type_complexity)]
    pub fn nan_series<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<BTreeMap<String, Vec<(f64, f64)>>, D::Error> {
        let m = BTreeMap::<String, Vec<(Option<f64>, Option<f64>)>>::deserialize(d)?;
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        Ok(m.into_iter()
            .map(|(k, pts)| (k, pts.into_iter().map(|(x, y)| (nan(x), nan(y))).collect()))
            .collect())
    }

    fn read(v: Vec<Option<f64>>, null: f64) -> Vec<f64> {
        v.into_iter().map(|x| x.unwrap_or(null)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::non_finite;

    #[derive(serde::Serialize, serde::Deserialize)]
    struct Row {
        #[serde(deserialize_with = "non_finite::infinities")]
        std: Vec<f64>,
        #[serde(deserialize_with = "non_finite::nan_rows")]
        correlation: Vec<Vec<f64>>,
    }

    #[test]
    fn non_finite_numbers_survive_a_round_trip() {
        let row = Row {
            std: vec![0.5, f64::INFINITY],
            correlation: vec![vec![1.0, f64::NAN]],
        };
        let text = serde_json::to_string(&row).unwrap();
        assert_eq!(text, r#"{"std":[0.5,null],"correlation":[[1.0,null]]}"#);
        let back: Row = serde_json::from_str(&text).unwrap();
        assert_eq!(back.std, [0.5, f64::INFINITY]);
        assert!(back.correlation[0][1].is_nan());
    }
}
