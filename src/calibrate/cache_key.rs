//! Which simulation a cached result is: the exact parameter bits, the test, the specimen seed
//! and the simulator's version. The evaluation log writes it as one string,
//! `bits,bits,…|test|seed|version`, with a mechanism switched on as `id=bits`.

use crate::lab::TestKind;
use crate::model::physics::MechanismId;
use crate::targets::Parameter;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

/// The version at which a simulated result last changed. Bump it with any change that can
/// move a property a test reports at given parameters and seed (the guard is
/// `tests::a_simulation_the_cache_holds_is_what_the_simulator_gives`); changes to the
/// optimisers, the diagnosis or the reports leave it, and the caches of earlier runs stay good.
pub const SIMULATOR_VERSION: &str = "0.7.3";

/// One coordinate of the parameter point.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Coordinate {
    /// A base-model parameter's bits.
    Base(u64),
    /// A mechanism switched on: its id and magnitude's bits.
    Mechanism(MechanismId, u64),
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CacheKey {
    /// In the parameter space's order. A mechanism switched off is left out, so the base
    /// model has one key whichever mechanisms a space lists (the diagnosis extends the
    /// calibration's space and reuses its simulations).
    point: Vec<Coordinate>,
    pub test: TestKind,
    pub seed: u64,
    version: String,
}

impl CacheKey {
    pub fn new(space: &[Parameter], params: &[f64], test: TestKind, seed: u64) -> Self {
        let point = space
            .iter()
            .zip(params)
            .filter_map(|(p, v)| match p.name.mechanism() {
                Some(_) if *v == 0.0 => None,
                Some(m) => Some(Coordinate::Mechanism(m, v.to_bits())),
                None => Some(Coordinate::Base(v.to_bits())),
            })
            .collect();
        CacheKey {
            point,
            test,
            seed,
            version: SIMULATOR_VERSION.into(),
        }
    }

    /// The base model's parameter bits, or `None` where a mechanism is switched on.
    pub fn base_point(&self) -> Option<Vec<u64>> {
        self.point
            .iter()
            .map(|c| match c {
                Coordinate::Base(b) => Some(*b),
                Coordinate::Mechanism(..) => None,
            })
            .collect()
    }
}

impl fmt::Display for CacheKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, c) in self.point.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            match c {
                Coordinate::Base(b) => write!(f, "{b:016x}")?,
                Coordinate::Mechanism(m, b) => write!(f, "{m}={b:016x}")?,
            }
        }
        write!(f, "|{}|{}|{}", self.test, self.seed, self.version)
    }
}

impl FromStr for CacheKey {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("expected a cache key `bits,…|test|seed|version`, got {s:?}");
        let fields: Vec<&str> = s.split('|').collect();
        let [point, test, seed, version] = fields[..] else {
            return Err(bad());
        };
        let hex = |b: &str| u64::from_str_radix(b, 16).map_err(|_| bad());
        let point = point
            .split(',')
            .filter(|c| !c.is_empty())
            .map(|c| match c.split_once('=') {
                Some((m, b)) => Ok(Coordinate::Mechanism(m.parse()?, hex(b)?)),
                None => Ok(Coordinate::Base(hex(c)?)),
            })
            .collect::<Result<_, String>>()?;
        Ok(CacheKey {
            point,
            test: test.parse()?,
            seed: seed.parse().map_err(|_| bad())?,
            version: version.into(),
        })
    }
}

impl Serialize for CacheKey {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for CacheKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::{run, Conditions, LabSetup};

    fn space() -> Vec<Parameter> {
        [
            "contact.tensile_mpa",
            "physics.crack_closure",
            "physics.heterogeneity",
        ]
        .iter()
        .map(|n| Parameter {
            name: n.parse().expect("a parameter name"),
            initial: 0.0,
            bounds: [0.0, 1.0],
            scale: Default::default(),
            free: true,
        })
        .collect()
    }

    #[test]
    fn a_key_reads_back_from_its_string_and_a_mechanism_off_is_not_in_it() {
        let key = CacheKey::new(&space(), &[18.0, 0.0, 0.3], TestKind::Ucs, 2);
        let text = key.to_string();
        assert_eq!(
            text,
            format!(
                "{:016x},heterogeneity={:016x}|ucs|2|{SIMULATOR_VERSION}",
                18f64.to_bits(),
                0.3f64.to_bits()
            )
        );
        assert_eq!(text.parse::<CacheKey>(), Ok(key.clone()));
        assert_eq!(key.base_point(), None);
        let base = CacheKey::new(&space(), &[18.0, 0.0, 0.0], TestKind::Ucs, 2);
        assert_eq!(base.base_point(), Some(vec![18f64.to_bits()]));
        assert!("12|ucs".parse::<CacheKey>().is_err());
        assert!("zz|ucs|1|0.6.0".parse::<CacheKey>().is_err());
    }

    /// The bits of one small simulation at [`SIMULATOR_VERSION`]. When this fails, a change
    /// moved what the simulator gives: bump the version (every cached result is then
    /// simulated again) and record the new bits here.
    #[test]
    fn a_simulation_the_cache_holds_is_what_the_simulator_gives() {
        let setup = LabSetup {
            grain_size: 8e-3,
            ..LabSetup::default()
        };
        let bits: Vec<(String, u64)> = [TestKind::Brazilian, TestKind::Ucs, TestKind::Undrained]
            .into_iter()
            .flat_map(|test| run(test, &setup, &Conditions::default()).properties)
            .map(|(k, v)| (k, v.to_bits()))
            .collect();
        let recorded = [
            ("Ti_MPa", 4625955552150195181),
            ("CD_MPa", 4641070309804050723),
            ("CI_MPa", 4633398396327667591),
            ("E_GPa", 4633648400509863987),
            ("E_plane_GPa", 4634176445283996279),
            ("UCS_MPa", 4641128672406051507),
            ("nu", 4597904892104554769),
            ("nu_plane", 4599438508453694892),
            ("B_plane", 4607112607914425151),
            ("G_GPa", 4627887483420647087),
            ("Ku_GPa", 4632086613261813835),
            ("Ku_plane_GPa", 4633285657551566867),
        ];
        let recorded: Vec<(String, u64)> = recorded.iter().map(|&(k, b)| (k.into(), b)).collect();
        assert_eq!(bits, recorded);
    }
}
