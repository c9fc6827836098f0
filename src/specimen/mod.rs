//! Specimens: seeded Voronoi tessellations of the laboratory shapes, with minerals assigned.
//!
//! Geometry only: a specimen knows its grains (polygons, mineral), the edges they share and
//! the edges on the outline. It knows nothing of contacts, loads or tests.

pub mod geometry;
pub mod mineral;
pub mod tessellation;

use geometry::{
    polygon_area, polygon_centroid, polygon_second_moments, segment_distance, Side, Vec2,
};
use mineral::{assign_minerals, Mineral};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;
use std::f64::consts::PI;

/// Sides of the polygon that stands in for a circular outline.
const DISC_SIDES: usize = 240;
/// Edges shorter than this fraction of the grain size carry no contact: they are near-four-fold
/// junctions of the Voronoi tessellation, where the diagonal grains would wedge apart with
/// unphysical tension concentrations.
const MIN_EDGE_FRACTION: f64 = 0.1;
/// Edges shorter than this fraction of the grain size are clipping round-off.
const DEGENERATE_EDGE_FRACTION: f64 = 1e-6;

/// The outline of a laboratory specimen (metres).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Shape {
    /// UCS and biaxial specimen, centred on the origin.
    Rectangle { width: f64, height: f64 },
    /// Brazilian disc, centred on the origin.
    Disc { diameter: f64 },
    /// CSCBD disc with a central straight slit of half-length `half_length`, at `angle` (rad)
    /// from the loading (vertical) axis.
    NotchedDisc {
        diameter: f64,
        half_length: f64,
        angle: f64,
    },
}

impl Shape {
    /// Counter-clockwise outline polygon.
    pub fn outline(&self) -> Vec<Vec2> {
        match *self {
            Shape::Rectangle { width, height } => {
                let (w, h) = (width / 2.0, height / 2.0);
                vec![
                    Vec2::new(-w, -h),
                    Vec2::new(w, -h),
                    Vec2::new(w, h),
                    Vec2::new(-w, h),
                ]
            }
            Shape::Disc { diameter } | Shape::NotchedDisc { diameter, .. } => {
                // Rotated by half a side so that flat sides face the platens at top and bottom.
                let r = diameter / 2.0;
                (0..DISC_SIDES)
                    .map(|k| {
                        let t = -PI / 2.0 + (k as f64 + 0.5) * 2.0 * PI / DISC_SIDES as f64;
                        Vec2::new(r * t.cos(), r * t.sin())
                    })
                    .collect()
            }
        }
    }

    fn contains(&self, p: Vec2) -> bool {
        let o = self.outline();
        (0..o.len()).all(|k| (o[(k + 1) % o.len()] - o[k]).cross(p - o[k]) > 0.0)
    }

    /// The slit of a notched disc: end points.
    pub fn slit(&self) -> Option<(Vec2, Vec2)> {
        match *self {
            Shape::NotchedDisc {
                half_length, angle, ..
            } => {
                let u = Vec2::new(angle.sin(), angle.cos());
                Some((u * -half_length, u * half_length))
            }
            _ => None,
        }
    }
}

/// One grain: a convex polygon of one mineral.
#[derive(Clone, Debug)]
pub struct Grain {
    /// Counter-clockwise vertices.
    pub polygon: Vec<Vec2>,
    pub centroid: Vec2,
    pub area: f64,
    /// Second moments of area about the centroid (∫x², ∫y², ∫xy).
    pub moments: (f64, f64, f64),
    pub mineral: Mineral,
}

/// An edge shared by grains `a < b`; the unit `normal` points from `a` into `b`.
#[derive(Clone, Debug)]
pub struct SharedEdge {
    pub a: usize,
    pub b: usize,
    pub p0: Vec2,
    pub p1: Vec2,
    pub normal: Vec2,
    /// On a notched disc's slit: the two faces of a cut, not a bond.
    pub slit: bool,
}

/// A grain edge on the specimen outline; `normal` points out of the specimen.
#[derive(Clone, Debug)]
pub struct OutlineEdge {
    pub grain: usize,
    pub p0: Vec2,
    pub p1: Vec2,
    pub normal: Vec2,
}

/// How to build a specimen.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpecimenSpec {
    pub shape: Shape,
    /// Mean grain size as equivalent-circle diameter (m).
    pub grain_size: f64,
    pub seed: u64,
    pub lloyd_iterations: usize,
    /// All grains of one mineral instead of LdB's modal composition (verification tests).
    pub mineral: Option<Mineral>,
}

/// A tessellated specimen.
#[derive(Clone, Debug)]
pub struct Specimen {
    pub spec: SpecimenSpec,
    pub grains: Vec<Grain>,
    pub edges: Vec<SharedEdge>,
    /// Shared edges too short for a contact: no bond, but their joint fluid still pushes
    /// the two grains apart, so that a pore pressure loads every grain on all its boundary.
    pub wetted_edges: Vec<SharedEdge>,
    pub outline_edges: Vec<OutlineEdge>,
}

impl Specimen {
    /// Builds the specimen; the same spec gives the same specimen bit for bit.
    pub fn build(spec: &SpecimenSpec) -> Specimen {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(spec.seed);
        let outline = spec.shape.outline();
        let (mut seeds, fixed) = place_seeds(spec, &outline, &mut rng);
        tessellation::lloyd(
            &mut seeds,
            &fixed,
            &outline,
            spec.grain_size,
            spec.lloyd_iterations,
        );
        Self::from_seeds(spec, &seeds, |areas| match spec.mineral {
            Some(m) => vec![m; areas.len()],
            None => assign_minerals(areas, &mut rng),
        })
    }

    /// The Voronoi specimen of given seeds; `minerals` assigns a mineral to each cell given
    /// the cells' areas.
    pub fn from_seeds(
        spec: &SpecimenSpec,
        seeds: &[Vec2],
        minerals: impl FnOnce(&[f64]) -> Vec<Mineral>,
    ) -> Specimen {
        let outline = spec.shape.outline();
        let d = spec.grain_size;
        let cells = tessellation::voronoi_cells(seeds, &outline, d);
        let min_edge = MIN_EDGE_FRACTION * d;
        let mut grains = Vec::with_capacity(cells.len());
        let mut edges = Vec::new();
        let mut wetted_edges = Vec::new();
        let mut outline_edges = Vec::new();
        let areas: Vec<f64> = cells.iter().map(|c| polygon_area(&c.pts)).collect();
        let minerals = minerals(&areas);
        let slit = spec.shape.slit();
        for (i, cell) in cells.iter().enumerate() {
            let n = cell.pts.len();
            for k in 0..n {
                let (p0, p1) = (cell.pts[k], cell.pts[(k + 1) % n]);
                let len = (p1 - p0).norm();
                // Degenerate slivers of the clipping carry nothing, wherever they are.
                if len < DEGENERATE_EDGE_FRACTION * d {
                    continue;
                }
                let normal = Vec2::new(p1.y - p0.y, p0.x - p1.x) * (1.0 / len);
                match cell.sides[k] {
                    Side::Cell(j) if j > i && len >= min_edge => {
                        // The slit is a cut between its tips: its faces touch, no bond.
                        let on_slit = slit.is_some_and(|(s0, s1)| {
                            let tol = 1e-6 * d;
                            let line = |p: Vec2| (p - s0).cross((s1 - s0).unit()).abs();
                            line(p0) < tol
                                && line(p1) < tol
                                && segment_distance((p0 + p1) * 0.5, s0, s1) < tol
                        });
                        edges.push(SharedEdge {
                            a: i,
                            b: j,
                            p0,
                            p1,
                            normal,
                            slit: on_slit,
                        });
                    }
                    Side::Cell(j) if j > i => wetted_edges.push(SharedEdge {
                        a: i,
                        b: j,
                        p0,
                        p1,
                        normal,
                        slit: false,
                    }),
                    Side::Cell(_) => {}
                    Side::Outline(_) => outline_edges.push(OutlineEdge {
                        grain: i,
                        p0,
                        p1,
                        normal,
                    }),
                }
            }
            let centroid = polygon_centroid(&cell.pts);
            grains.push(Grain {
                polygon: cell.pts.clone(),
                centroid,
                area: areas[i],
                moments: polygon_second_moments(&cell.pts, centroid),
                mineral: minerals[i],
            });
        }
        Specimen {
            spec: spec.clone(),
            grains,
            edges,
            wetted_edges,
            outline_edges,
        }
    }

    /// Total area of the grains (m² per metre of thickness).
    pub fn area(&self) -> f64 {
        self.grains.iter().map(|g| g.area).sum()
    }
}

/// Random seeds with a minimum spacing, plus mirrored pairs along a slit (so that Voronoi
/// edges lie exactly on it). Returns the seeds and which of them Lloyd must not move.
fn place_seeds(
    spec: &SpecimenSpec,
    outline: &[Vec2],
    rng: &mut impl Rng,
) -> (Vec<Vec2>, Vec<bool>) {
    let d = spec.grain_size;
    let area = polygon_area(outline);
    let count = (area / (PI * d * d / 4.0)).round().max(2.0) as usize;
    let (lo, hi) = outline.iter().fold(
        (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN)),
        |(lo, hi), p| {
            (
                Vec2::new(lo.x.min(p.x), lo.y.min(p.y)),
                Vec2::new(hi.x.max(p.x), hi.y.max(p.y)),
            )
        },
    );
    let mut seeds = Vec::with_capacity(count);
    let mut fixed = Vec::with_capacity(count);
    let slit = spec.shape.slit();
    if let Some((s0, s1)) = slit {
        let along = (s1 - s0).unit();
        let across = along.perp();
        let len = (s1 - s0).norm();
        let pairs = ((len / (0.8 * d)).round() as usize).max(1);
        let step = len / pairs as f64;
        for k in 0..pairs {
            let c = s0 + along * ((k as f64 + 0.5) * step);
            for side in [1.0, -1.0] {
                seeds.push(c + across * (side * 0.4 * d));
                fixed.push(true);
            }
        }
    }
    // Dart throwing with a minimum distance; relaxed if the specimen is crowded.
    let mut min_dist = 0.6 * d;
    let mut misses = 0;
    while seeds.len() < count {
        let p = Vec2::new(
            lo.x + (hi.x - lo.x) * rng.random::<f64>(),
            lo.y + (hi.y - lo.y) * rng.random::<f64>(),
        );
        let clear_of_slit = slit.is_none_or(|(s0, s1)| segment_distance(p, s0, s1) > 0.7 * d);
        if spec.shape.contains(p)
            && clear_of_slit
            && seeds.iter().all(|&q| (q - p).norm() >= min_dist)
        {
            seeds.push(p);
            fixed.push(false);
            misses = 0;
        } else {
            misses += 1;
            if misses > 200 {
                min_dist *= 0.9;
                misses = 0;
            }
        }
    }
    (seeds, fixed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ucs_spec(seed: u64) -> SpecimenSpec {
        SpecimenSpec {
            shape: Shape::Rectangle {
                width: 0.06,
                height: 0.15,
            },
            grain_size: 0.0032,
            seed,
            lloyd_iterations: 5,
            mineral: None,
        }
    }

    #[test]
    fn rectangle_is_tiled_and_seeded() {
        let s = Specimen::build(&ucs_spec(1));
        assert!((s.area() - 0.06 * 0.15).abs() < 1e-12);
        assert!(
            s.grains.len() > 1000 && s.grains.len() < 1250,
            "{}",
            s.grains.len()
        );
        let again = Specimen::build(&ucs_spec(1));
        assert_eq!(s.edges.len(), again.edges.len());
        assert!(s
            .grains
            .iter()
            .zip(&again.grains)
            .all(|(a, b)| a.centroid == b.centroid && a.mineral == b.mineral));
        let other = Specimen::build(&ucs_spec(2));
        assert_ne!(s.grains[0].centroid, other.grains[0].centroid);
    }

    #[test]
    fn mean_grain_size_is_as_asked() {
        let s = Specimen::build(&ucs_spec(3));
        let mean_area = s.area() / s.grains.len() as f64;
        let d = (4.0 * mean_area / PI).sqrt();
        assert!((d - 0.0032).abs() < 0.0032 * 0.02, "{d}");
    }

    #[test]
    fn modal_composition_by_area() {
        let s = Specimen::build(&ucs_spec(4));
        for m in Mineral::ALL {
            let a: f64 = s
                .grains
                .iter()
                .filter(|g| g.mineral == m)
                .map(|g| g.area)
                .sum();
            let frac = a / s.area();
            assert!((frac - m.data().fraction).abs() < 0.01, "{m:?}: {frac}");
        }
    }

    #[test]
    fn notch_removes_contacts_along_the_slit() {
        let spec = |shape| SpecimenSpec {
            shape,
            grain_size: 0.0032,
            seed: 5,
            lloyd_iterations: 5,
            mineral: None,
        };
        let notched = Specimen::build(&spec(Shape::NotchedDisc {
            diameter: 0.08,
            half_length: 0.012,
            angle: 0.0,
        }));
        // No bond crosses or lies on the slit's interior: the edges there are its faces.
        let (s0, s1) = notched.spec.shape.slit().unwrap();
        assert!(notched.edges.iter().any(|e| e.slit));
        for e in notched.edges.iter().filter(|e| !e.slit) {
            let mid = (e.p0 + e.p1) * 0.5;
            let inside = segment_distance(mid, s0 * 0.9, s1 * 0.9) < 1e-9;
            assert!(!inside, "contact on the slit at {mid:?}");
        }
        let disc = Specimen::build(&spec(Shape::Disc { diameter: 0.08 }));
        assert!((disc.area() - notched.area()).abs() < 1e-12);
    }
}
