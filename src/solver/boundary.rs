//! Boundary conditions on the specimen outline: rigid platens, pressure, displacement gauges.

use crate::model::mesh::Anchor;
use crate::model::Model;
use crate::specimen::geometry::Vec2;

/// A point on the outline: its grain, where it sits on the grain's boundary, reference
/// position, outward normal and tributary length.
#[derive(Clone, Copy, Debug)]
pub struct OutlinePoint {
    pub grain: usize,
    pub anchor: Anchor,
    pub position: Vec2,
    pub normal: Vec2,
    pub weight: f64,
}

/// Two Gauss points on each zone face of the outline edges whose outward normal satisfies
/// `select`.
pub fn outline_points(model: &Model, select: impl Fn(Vec2, Vec2) -> bool) -> Vec<OutlinePoint> {
    let gauss = 0.5 / 3f64.sqrt();
    let faces = model.mesh.divisions;
    let mut out = Vec::new();
    for e in &model.specimen.outline_edges {
        if !select((e.p0 + e.p1) * 0.5, e.normal) {
            continue;
        }
        let along = (e.p1 - e.p0) * (1.0 / faces as f64);
        for f in 0..faces {
            let mid = e.p0 + along * (f as f64 + 0.5);
            for t in [-gauss, gauss] {
                let x = mid + along * t;
                out.push(OutlinePoint {
                    grain: e.grain,
                    anchor: model.mesh.anchor(e.grain, x),
                    position: x,
                    normal: e.normal,
                    weight: 0.5 * along.norm(),
                });
            }
        }
    }
    out
}

/// Which end of the specimen a platen loads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    Top,
    Bottom,
}

impl End {
    /// Unit vector from the specimen towards this platen.
    pub fn outward(self) -> Vec2 {
        match self {
            End::Top => Vec2::new(0.0, 1.0),
            End::Bottom => Vec2::new(0.0, -1.0),
        }
    }
}

/// A rigid, flat platen normal to the y axis that pushes on the outline points facing it
/// (unilateral contact: it never pulls); frictionless unless `friction` > 0, then each point
/// in contact sticks with a tangential spring until Coulomb's limit μ·N lets it slide.
#[derive(Clone, Debug)]
pub struct Platen {
    pub end: End,
    /// Face position along its outward axis (m), measured from the specimen's extreme point.
    pub advance: f64,
    face0: f64,
    pub stiffness: f64,
    pub points: Vec<OutlinePoint>,
    /// Compressive force transmitted at the last evaluation (N per m of thickness).
    pub force: f64,
    /// Coulomb friction coefficient μ against the specimen's end.
    pub friction: f64,
    /// Per point: tangential force (N/m) and the tangential displacement it was updated at.
    shear: Vec<f64>,
    slide_prev: Vec<f64>,
}

impl Platen {
    pub fn new(model: &Model, end: End, stiffness: f64, friction: f64) -> Self {
        let dir = end.outward();
        let points = outline_points(model, |_, n| n.dot(dir) > 0.3);
        let face0 = points
            .iter()
            .map(|p| p.position.dot(dir))
            .fold(f64::MIN, f64::max);
        Self {
            end,
            advance: 0.0,
            face0,
            stiffness,
            shear: vec![0.0; points.len()],
            slide_prev: vec![0.0; points.len()],
            points,
            force: 0.0,
            friction,
        }
    }

    /// Adds the platen's push on the grains to `f`.
    pub fn add_forces(&mut self, q: &[f64], f: &mut [f64]) {
        let dir = self.end.outward();
        let face = self.face0 - self.advance;
        let along = dir.perp();
        let mut total = 0.0;
        for (i, p) in self.points.iter().enumerate() {
            let moved = p.anchor.displacement(q);
            let penetration = (p.position + moved).dot(dir) - face;
            let push = if penetration > 0.0 {
                let push = self.stiffness * penetration * p.weight;
                total += push;
                p.anchor.add_force(f, dir * -push);
                push
            } else {
                0.0
            };
            if self.friction > 0.0 {
                let slide = moved.dot(along);
                let limit = self.friction * push;
                let trial =
                    self.shear[i] + self.stiffness * p.weight * (slide - self.slide_prev[i]);
                self.shear[i] = trial.clamp(-limit, limit);
                self.slide_prev[i] = slide;
                p.anchor.add_force(f, along * -self.shear[i]);
            }
        }
        self.force = total;
    }

    /// Visits the platen's contact springs as rank-1 stiffness pieces (see
    /// [`Model::for_each_stiffness_block`]).
    pub fn for_each_stiffness_block(&self, mut visit: impl FnMut(&[usize], &[f64], f64)) {
        let dir = self.end.outward();
        for p in &self.points {
            let (dofs, g) = p.anchor.gradient(dir);
            visit(&dofs, &g, self.stiffness * p.weight);
            if self.friction > 0.0 {
                let (dofs, g) = p.anchor.gradient(dir.perp());
                visit(&dofs, &g, self.stiffness * p.weight);
            }
        }
    }
}

/// A uniform pressure on a set of outline points (confinement).
#[derive(Clone, Debug)]
pub struct Pressure {
    pub points: Vec<OutlinePoint>,
    /// Pa, compression positive.
    pub magnitude: f64,
}

impl Pressure {
    pub fn add_forces(&self, f: &mut [f64]) {
        if self.magnitude == 0.0 {
            return;
        }
        for p in &self.points {
            p.anchor
                .add_force(f, p.normal * (-self.magnitude * p.weight));
        }
    }
}

/// Weighted mean displacement of a set of outline points along `dir`: a displacement gauge.
pub fn gauge(points: &[OutlinePoint], q: &[f64], dir: Vec2) -> f64 {
    let (mut sum, mut w) = (0.0, 0.0);
    for p in points {
        sum += p.anchor.displacement(q).dot(dir) * p.weight;
        w += p.weight;
    }
    sum / w
}
