//! Plane geometry used by the tessellation: points, convex polygons, half-plane clipping.

use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Neg, Sub};

/// A point or vector in the specimen plane (metres).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z-component of the cross product.
    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }
    pub fn unit(self) -> Self {
        self * (1.0 / self.norm())
    }
    /// Rotated by +90°.
    pub fn perp(self) -> Self {
        Self::new(-self.y, self.x)
    }
}

impl Add for Vec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for Vec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for Vec2 {
    type Output = Self;
    fn mul(self, s: f64) -> Self {
        Self::new(self.x * s, self.y * s)
    }
}
impl Neg for Vec2 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

/// What lies on the other side of a polygon edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// Another cell of the tessellation (its index).
    Cell(usize),
    /// Edge `k` of the domain outline.
    Outline(usize),
}

/// A convex polygon, counter-clockwise, whose edge `k` runs from `pts[k]` to `pts[k+1]` and
/// borders `sides[k]`.
#[derive(Clone, Debug)]
pub struct TaggedPolygon {
    pub pts: Vec<Vec2>,
    pub sides: Vec<Side>,
}

impl TaggedPolygon {
    /// A polygon from an outline; each edge is tagged as its own outline edge.
    pub fn outline(pts: Vec<Vec2>) -> Self {
        let sides = (0..pts.len()).map(Side::Outline).collect();
        Self { pts, sides }
    }

    /// Keeps the part where `(x - origin)·normal <= 0`; the new edge is tagged `side`.
    pub fn clip(&self, origin: Vec2, normal: Vec2, side: Side) -> Self {
        let n = self.pts.len();
        let dist: Vec<f64> = self.pts.iter().map(|&p| (p - origin).dot(normal)).collect();
        let mut pts = Vec::with_capacity(n + 1);
        let mut sides = Vec::with_capacity(n + 1);
        for k in 0..n {
            let k1 = (k + 1) % n;
            let (d0, d1) = (dist[k], dist[k1]);
            if d0 <= 0.0 {
                pts.push(self.pts[k]);
                if d1 > 0.0 {
                    // Leaving the kept half: the rest of this edge is cut, the new edge starts.
                    sides.push(self.sides[k]);
                    pts.push(lerp(self.pts[k], self.pts[k1], d0 / (d0 - d1)));
                    sides.push(side);
                } else {
                    sides.push(self.sides[k]);
                }
            } else if d1 <= 0.0 {
                // Entering the kept half: the original edge resumes at the crossing.
                pts.push(lerp(self.pts[k], self.pts[k1], d0 / (d0 - d1)));
                sides.push(self.sides[k]);
            }
        }
        Self { pts, sides }
    }

    pub fn area(&self) -> f64 {
        polygon_area(&self.pts)
    }
}

fn lerp(a: Vec2, b: Vec2, t: f64) -> Vec2 {
    a + (b - a) * t
}

/// Signed area (positive for counter-clockwise).
pub fn polygon_area(pts: &[Vec2]) -> f64 {
    let n = pts.len();
    (0..n).map(|k| pts[k].cross(pts[(k + 1) % n])).sum::<f64>() * 0.5
}

/// Area centroid.
pub fn polygon_centroid(pts: &[Vec2]) -> Vec2 {
    let n = pts.len();
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (p, q) = (pts[k], pts[(k + 1) % n]);
        let w = p.cross(q);
        a += w;
        cx += (p.x + q.x) * w;
        cy += (p.y + q.y) * w;
    }
    Vec2::new(cx / (3.0 * a), cy / (3.0 * a))
}

/// Second moments of area about `c`: (∫x², ∫y², ∫xy) with x, y measured from `c`.
pub fn polygon_second_moments(pts: &[Vec2], c: Vec2) -> (f64, f64, f64) {
    let n = pts.len();
    let (mut ixx, mut iyy, mut ixy) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (p, q) = (pts[k] - c, pts[(k + 1) % n] - c);
        let w = p.cross(q);
        ixx += w * (p.x * p.x + p.x * q.x + q.x * q.x);
        iyy += w * (p.y * p.y + p.y * q.y + q.y * q.y);
        ixy += w * (p.x * q.y + 2.0 * p.x * p.y + 2.0 * q.x * q.y + q.x * p.y);
    }
    (ixx / 12.0, iyy / 12.0, ixy / 24.0)
}

/// Distance from `p` to the segment `a`–`b`.
pub fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.dot(ab)).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> TaggedPolygon {
        TaggedPolygon::outline(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(2.0, 2.0),
            Vec2::new(0.0, 2.0),
        ])
    }

    #[test]
    fn square_properties() {
        let s = square();
        assert!((s.area() - 4.0).abs() < 1e-12);
        let c = polygon_centroid(&s.pts);
        assert!((c.x - 1.0).abs() < 1e-12 && (c.y - 1.0).abs() < 1e-12);
        let (ixx, iyy, ixy) = polygon_second_moments(&s.pts, c);
        // b h³/12 for a 2 × 2 square.
        assert!((ixx - 16.0 / 12.0).abs() < 1e-12);
        assert!((iyy - 16.0 / 12.0).abs() < 1e-12);
        assert!(ixy.abs() < 1e-12);
    }

    #[test]
    fn clipping_keeps_tags() {
        let s = square().clip(Vec2::new(1.0, 0.0), Vec2::new(1.0, 0.0), Side::Cell(7));
        assert!((s.area() - 2.0).abs() < 1e-12);
        assert_eq!(s.pts.len(), 4);
        assert_eq!(s.sides.iter().filter(|&&t| t == Side::Cell(7)).count(), 1);
        // The cut edge runs along x = 1.
        let k = s.sides.iter().position(|&t| t == Side::Cell(7)).unwrap();
        let (a, b) = (s.pts[k], s.pts[(k + 1) % 4]);
        assert!((a.x - 1.0).abs() < 1e-12 && (b.x - 1.0).abs() < 1e-12);
    }
}
