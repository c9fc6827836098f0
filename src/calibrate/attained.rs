//! What the search itself attained: which targets it ever brought inside their tolerance, and
//! which others were out at every point where one of them was in.
//!
//! The conflict check (`conflict`) asks a local question, on the sensitivities at the best
//! fit. This one asks the run's own record, with no new simulation: every parameter point the
//! run simulated (each stage's steps, the Jacobian's, the conflict check's) is a sample of
//! what the base model does. A target never within tolerance at any of them, or within only
//! where another target was out, is a trade the search measured, not one assumed. And where
//! the record holds a point that keeps every target the least-squares minimum has within and
//! brings more inside, that point is the fit ([`widest`]).

use super::evaluator::Evaluator;
use crate::targets::misfit::{misfit, residual, Residual};
use crate::targets::ParamName;
use crate::targets::{Target, Targets};
use serde::{Deserialize, Serialize};

/// Another target that was outside tolerance at every point where this one was within.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Excluded {
    pub name: String,
    /// The points where both were simulated and this one within.
    pub points: usize,
    /// Its signed z nearest to zero at those points.
    pub closest_z: f64,
}

/// One target outside tolerance at the best fit, over the run's simulated points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attained {
    pub name: String,
    /// Points of the run that simulated this target's test.
    pub points: usize,
    /// Of them, those where it was within tolerance.
    pub within: usize,
    /// Its signed z nearest to zero over all points.
    pub closest_z: f64,
    /// Targets outside tolerance at every point where this one was within.
    pub excluded_by: Vec<Excluded>,
    /// Points where it was within and so was every target within at the best fit: it could
    /// come inside at no cost to those.
    #[serde(default)]
    pub keeping: usize,
}

/// The run's record: the parameters of every base-model point it has asked for on its
/// specimen seed, and the residual of every fitted target there (None where its test was
/// not simulated). Built once per state of the cache and read by both questions below.
pub struct Record<'t> {
    file: &'t Targets,
    fitted: Vec<&'t Target>,
    points: Vec<(Vec<f64>, Vec<Option<Residual>>)>,
}

impl<'t> Record<'t> {
    pub fn of(eval: &Evaluator<'t>, fitted: &[&'t Target]) -> Self {
        let points = eval
            .points(eval.targets.seed)
            .into_iter()
            .map(|(params, props)| {
                let res = fitted
                    .iter()
                    .map(|t| props.contains_key(&t.test).then(|| residual(t, &props)))
                    .collect();
                (params, res)
            })
            .collect();
        Self {
            file: eval.targets,
            fitted: fitted.to_vec(),
            points,
        }
    }
}

/// The point of the record with the most fitted targets within tolerance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MostWithin {
    /// Every parameter's value there.
    #[serde(default)]
    pub params: Vec<(ParamName, f64)>,
    pub within: usize,
    /// Its misfit over the fitted targets.
    pub misfit: f64,
    /// The fitted targets outside there, with their z.
    pub outside: Vec<(String, f64)>,
}

impl Record<'_> {
    /// The points where every fitted target was simulated, with their residuals.
    fn full(&self) -> impl Iterator<Item = (&[f64], Vec<Residual>)> + '_ {
        self.points.iter().filter_map(|(params, row)| {
            Some((
                params.as_slice(),
                row.iter().cloned().collect::<Option<Vec<_>>>()?,
            ))
        })
    }
}

/// Of the points where every `fitted` target was simulated, the one with the most within
/// (of equals, the lowest misfit): least squares may trade a target's coming inside for
/// smaller residuals elsewhere, and the engineer should see that point too.
pub fn most_within(record: &Record) -> Option<MostWithin> {
    record
        .full()
        .map(|(params, res)| MostWithin {
            params: record.file.named(params),
            within: res.iter().filter(|r| r.within).count(),
            misfit: misfit(&res),
            outside: res
                .iter()
                .filter(|r| !r.within)
                .map(|r| (r.name.clone(), r.z))
                .collect(),
        })
        .min_by(|a, b| b.within.cmp(&a.within).then(a.misfit.total_cmp(&b.misfit)))
}

/// A point of the record that keeps every target within at the least-squares minimum and
/// brings more inside.
#[derive(Clone, Debug, PartialEq)]
pub struct Widest {
    /// Every parameter's value there.
    pub params: Vec<f64>,
    /// The fitted targets within there that were outside at the minimum.
    pub gained: Vec<String>,
}

/// The fit an engineer accepts a calibration by: of the record's points where every fitted
/// target was simulated and every target within at the least-squares minimum (`least`, its
/// fitted residuals in the record's order) is within, the one with the most target weight
/// within, of equals the least misfit; None when no point brings any other target inside.
/// Least squares trades a target's coming inside for smaller residuals on targets outside
/// either way; a laboratory tolerance is what says a property is met.
pub fn widest(record: &Record, least: &[Residual]) -> Option<Widest> {
    let inside =
        |res: &[Residual]| -> f64 { res.iter().filter(|r| r.within).map(|r| r.weight).sum() };
    let floor = inside(least);
    record
        .full()
        .filter(|(_, res)| least.iter().zip(res).all(|(l, r)| r.within || !l.within))
        .map(|(params, res)| (params, inside(&res), misfit(&res), res))
        .filter(|(_, w, _, _)| *w > floor)
        .min_by(|a, b| b.1.total_cmp(&a.1).then(a.2.total_cmp(&b.2)))
        .map(|(params, _, _, res)| Widest {
            params: params.to_vec(),
            gained: least
                .iter()
                .zip(&res)
                .filter(|(l, r)| r.within && !l.within)
                .map(|(_, r)| r.name.clone())
                .collect(),
        })
}

/// Each of the `missed` targets (a subset of the record's fitted ones) against the rest,
/// over every point of the `record`.
pub fn attained(record: &Record, missed: &[&Target]) -> Vec<Attained> {
    let fitted = &record.fitted;
    let z: Vec<Vec<Option<(f64, bool)>>> = record
        .points
        .iter()
        .map(|(_, row)| {
            row.iter()
                .map(|r| r.as_ref().map(|r| (r.z, r.within)))
                .collect()
        })
        .collect();
    // The targets within at the best fit: those not missed.
    let kept: Vec<usize> = (0..fitted.len())
        .filter(|&j| missed.iter().all(|m| m.name != fitted[j].name))
        .collect();
    let closest = |zs: &mut dyn Iterator<Item = f64>| {
        zs.fold(f64::NAN, |a, b| if a.abs() <= b.abs() { a } else { b })
    };
    missed
        .iter()
        .filter_map(|m| fitted.iter().position(|t| t.name == m.name))
        .map(|i| {
            let measured: Vec<usize> = (0..z.len()).filter(|&p| z[p][i].is_some()).collect();
            let inside: Vec<usize> = measured
                .iter()
                .copied()
                .filter(|&p| z[p][i].is_some_and(|(_, w)| w))
                .collect();
            let excluded_by = (0..fitted.len())
                .filter(|&j| j != i)
                .filter_map(|j| {
                    let both: Vec<(f64, bool)> = inside.iter().filter_map(|&p| z[p][j]).collect();
                    (!both.is_empty() && both.iter().all(|&(_, w)| !w)).then(|| Excluded {
                        name: fitted[j].name.clone(),
                        points: both.len(),
                        closest_z: closest(&mut both.iter().map(|&(z, _)| z)),
                    })
                })
                .collect();
            let keeping = inside
                .iter()
                .filter(|&&p| kept.iter().all(|&j| z[p][j].is_some_and(|(_, w)| w)))
                .count();
            Attained {
                name: fitted[i].name.clone(),
                points: measured.len(),
                within: inside.len(),
                keeping,
                closest_z: closest(&mut measured.iter().filter_map(|&p| z[p][i].map(|v| v.0))),
                excluded_by,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::cache_key::CacheKey;
    use crate::calibrate::job::TestRecord;
    use crate::lab::TestKind;
    use crate::targets::Targets;

    fn record(t: &Targets, params: &[f64], test: TestKind, props: &[(&str, f64)]) -> TestRecord {
        TestRecord {
            key: CacheKey::new(&t.parameters, params, test, t.seed),
            test,
            params: params.to_vec(),
            properties: props.iter().map(|&(k, v)| (k.to_string(), v)).collect(),
            wall_s: 0.0,
            failure: None,
        }
    }

    /// UCS and Ti traded against each other at four points (LdB's tolerances: UCS 200 ± 20,
    /// Ti 9.3 ± 1.5); E is met everywhere.
    #[test]
    fn the_record_shows_where_each_target_came_within_what_was_out_there_and_the_widest_fit() {
        let t = Targets::from_file(std::path::Path::new("targets/ldb.json")).expect("ldb");
        let p = |x: f64| {
            let mut v: Vec<f64> = t.parameters.iter().map(|p| p.initial).collect();
            v[0] = x;
            v
        };
        let ucs = |u: f64| [("E_GPa", 69.0), ("nu", 0.26), ("UCS_MPa", u)];
        let mut log = Vec::new();
        let points = [
            (0.5, 150.0, 13.0),
            (1.0, 150.0, 9.0),
            (2.0, 170.0, 10.0),
            (3.0, 200.0, 13.0),
        ];
        for (x, u, ti) in points {
            log.push(record(&t, &p(x), TestKind::Ucs, &ucs(u)));
            log.push(record(&t, &p(x), TestKind::Brazilian, &[("Ti_MPa", ti)]));
        }
        // A point on another seed is another specimen, not a point of the search.
        let mut other = record(&t, &p(4.0), TestKind::Brazilian, &[("Ti_MPa", 9.3)]);
        other.key.seed = 2;
        log.push(other);
        // A point in the log that this run has not asked for (yet) is not in its record.
        log.push(record(&t, &p(5.0), TestKind::Brazilian, &[("Ti_MPa", 9.3)]));
        let eval = Evaluator::new(&t, None, log).expect("evaluator");
        let both = [TestKind::Ucs, TestKind::Brazilian];
        for (x, ..) in points {
            eval.properties(&p(x), &both);
        }
        eval.properties_on(&p(4.0), &both[1..], 2);
        let by = |n: &str| t.targets.iter().find(|x| x.name == n).expect("target");
        let fitted = [by("E"), by("UCS"), by("Ti")];
        let record = Record::of(&eval, &fitted);
        let a = attained(&record, &[by("Ti"), by("UCS")]);
        assert_eq!((a[0].points, a[0].within), (4, 2));
        assert!((a[0].closest_z - (-0.2)).abs() < 1e-9, "{}", a[0].closest_z);
        assert_eq!(a[0].excluded_by.len(), 1, "{:?}", a[0].excluded_by);
        let ex = &a[0].excluded_by[0];
        assert_eq!((ex.name.as_str(), ex.points), ("UCS", 2));
        assert!((ex.closest_z - (-1.5)).abs() < 1e-9, "{}", ex.closest_z);
        // E, within at the best fit, was within at both of Ti's points.
        assert_eq!(a[0].keeping, 2);
        // UCS was within once, where Ti was 2.47 tolerances high.
        assert_eq!((a[1].within, a[1].excluded_by[0].name.as_str()), (1, "Ti"));
        // At most two of three within; of those points, x = 2 has the least misfit.
        let most = most_within(&record).expect("full points");
        assert_eq!(most.within, 2);
        assert_eq!(most.outside.len(), 1);
        assert_eq!(most.outside[0].0, "UCS");
        assert!((most.outside[0].1 - (-1.5)).abs() < 1e-9);
        // From the first point (only E within), the middle point brings Ti in at the least
        // misfit of the three that add one target; from the last (UCS kept) none adds one.
        let least = |x: f64| eval.residuals(&p(x), &fitted);
        let w = widest(&record, &least(0.5)).expect("a point adds a target");
        assert_eq!(
            (w.params[0], w.gained.as_slice()),
            (2.0, &["Ti".to_string()][..])
        );
        assert_eq!(widest(&record, &least(3.0)), None);
    }
}
