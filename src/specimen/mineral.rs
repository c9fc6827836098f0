//! The four LdB minerals, their elastic data and modal composition, and the ten contact types.
//!
//! Sources (docs/reference/ldb-granite.md §2): composition Zhao 2016 (27/38/31/4 %, provisional until the
//! F&D 2021 Table 1 is recovered); elastic moduli the "practical GBM set" of §2.2.

use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Mineral {
    KFeldspar = 0,
    Plagioclase = 1,
    Quartz = 2,
    Biotite = 3,
}

/// Elastic and physical data of one mineral.
#[derive(Clone, Copy, Debug)]
pub struct MineralData {
    pub name: &'static str,
    /// Young's modulus (Pa).
    pub young: f64,
    pub poisson: f64,
    /// Density (kg/m³).
    pub density: f64,
    /// Area fraction in LdB granite.
    pub fraction: f64,
    /// Indicative mode-I toughness of the mineral (Pa·m½), docs/reference/ldb-granite.md §2.3 [R-low]; it
    /// sets the relative fracture energies of interfaces, whose overall level is calibrated.
    pub toughness: f64,
    /// Relative tensile strength of interfaces with this mineral (biotite cleaves easily).
    pub strength_factor: f64,
}

impl Mineral {
    pub const ALL: [Mineral; 4] = [
        Mineral::KFeldspar,
        Mineral::Plagioclase,
        Mineral::Quartz,
        Mineral::Biotite,
    ];

    pub fn data(self) -> MineralData {
        match self {
            Mineral::KFeldspar => MineralData {
                name: "k_feldspar",
                young: 68.6e9,
                poisson: 0.256,
                density: 2570.0,
                fraction: 0.27,
                toughness: 1.3e6,
                strength_factor: 1.0,
            },
            Mineral::Plagioclase => MineralData {
                name: "plagioclase",
                young: 69.0e9,
                poisson: 0.30,
                density: 2630.0,
                fraction: 0.38,
                toughness: 1.3e6,
                strength_factor: 1.0,
            },
            Mineral::Quartz => MineralData {
                name: "quartz",
                young: 94.5e9,
                poisson: 0.074,
                density: 2650.0,
                fraction: 0.31,
                toughness: 1.6e6,
                strength_factor: 1.1,
            },
            Mineral::Biotite => MineralData {
                name: "biotite",
                young: 33.8e9,
                poisson: 0.363,
                density: 3050.0,
                fraction: 0.04,
                toughness: 0.7e6,
                strength_factor: 0.6,
            },
        }
    }

    pub fn name(self) -> &'static str {
        self.data().name
    }
}

/// Number of distinct mineral pairs.
pub const CONTACT_TYPES: usize = 10;

/// Index (0..10) of the unordered mineral pair.
pub fn contact_type(a: Mineral, b: Mineral) -> usize {
    let (i, j) = if (a as usize) <= (b as usize) {
        (a as usize, b as usize)
    } else {
        (b as usize, a as usize)
    };
    // Row-major upper triangle of the 4 × 4 pair table.
    i * 4 - i * (i + 1) / 2 + j
}

/// The two minerals of contact type `t`.
pub fn contact_type_minerals(t: usize) -> (Mineral, Mineral) {
    for a in Mineral::ALL {
        for b in Mineral::ALL {
            if (a as usize) <= (b as usize) && contact_type(a, b) == t {
                return (a, b);
            }
        }
    }
    panic!("contact type {t} out of range 0..{CONTACT_TYPES}")
}

/// Name such as `quartz-biotite`.
pub fn contact_type_name(t: usize) -> String {
    let (a, b) = contact_type_minerals(t);
    format!("{}-{}", a.name(), b.name())
}

/// Assigns minerals to grains so that area fractions follow the modal composition: grains are
/// taken in random order and each goes to the mineral furthest below its target area.
pub fn assign_minerals(areas: &[f64], rng: &mut impl Rng) -> Vec<Mineral> {
    let total: f64 = areas.iter().sum();
    let mut order: Vec<usize> = (0..areas.len()).collect();
    order.shuffle(rng);
    let mut assigned = [0.0; 4];
    let mut out = vec![Mineral::Quartz; areas.len()];
    for g in order {
        let m = Mineral::ALL
            .iter()
            .copied()
            .max_by(|&a, &b| {
                let da = a.data().fraction * total - assigned[a as usize];
                let db = b.data().fraction * total - assigned[b as usize];
                da.total_cmp(&db).then((b as usize).cmp(&(a as usize)))
            })
            .expect("four minerals");
        assigned[m as usize] += areas[g];
        out[g] = m;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_distinct_pair_types() {
        let mut seen = std::collections::BTreeSet::new();
        for a in Mineral::ALL {
            for b in Mineral::ALL {
                assert_eq!(contact_type(a, b), contact_type(b, a));
                seen.insert(contact_type(a, b));
            }
        }
        assert_eq!(seen.len(), CONTACT_TYPES);
        assert_eq!(*seen.iter().max().unwrap(), CONTACT_TYPES - 1);
        for t in 0..CONTACT_TYPES {
            let (a, b) = contact_type_minerals(t);
            assert_eq!(contact_type(a, b), t);
        }
    }

    #[test]
    fn fractions_sum_to_one() {
        let s: f64 = Mineral::ALL.iter().map(|m| m.data().fraction).sum();
        assert!((s - 1.0).abs() < 1e-12);
    }
}
