//! Large displacements of broken boundaries: once a contact point is broken through, its
//! faces slide and separate in the current geometry, as UDEC's contacts do.
//!
//! A sliding point is a material point of grain a pressed against the current line of one
//! face of grain b. Its opening is a's point's distance to that line along the face's current
//! normal, so the normal turns with the face; its slip is the tangential motion of a's point
//! relative to the point of b it faced at the last evaluation, which is then moved to where it
//! faces now (onto the next face of b when it slides past a face's end). A point that has slid
//! past a corner of b faces nothing there: it is open by its distance to the corner (grains
//! are convex, so a corner is one that b's boundary turns away at).
//!
//! Intact points stay small-strain (their relative displacements are of the order of the
//! bond's elastic range); a point switches to sliding when it breaks, with its opening and
//! slip continuous across the switch.

use super::mesh::{Anchor, Mesh};
use crate::specimen::geometry::Vec2;

/// Where a sliding point meets grain b now.
pub struct Meeting {
    /// Opening (positive apart) along `normal`.
    pub opening: f64,
    /// Slip since the last evaluation, along `normal.perp()`.
    pub slip: f64,
    /// The face's current normal, pointing into b.
    pub normal: Vec2,
}

/// Meets the point of grain a at `xa` (current position) with grain `b`, whose face `face`
/// carries `facing` (the point of b it faced at the last evaluation); moves both to where the
/// point faces b now. `gap` is the point's reference opening offset: what its opening was,
/// less the geometric one, when it started sliding.
#[inline]
pub fn meet(
    mesh: &Mesh,
    b: usize,
    face: &mut u32,
    facing: &mut Anchor,
    xa: Vec2,
    gap: f64,
    q: &[f64],
) -> Meeting {
    let (y0, y1) = (mesh.position(facing.n0, q), mesh.position(facing.n1, q));
    let along = y1 - y0;
    let tangent = along * (1.0 / along.norm());
    let normal = tangent.perp();
    let jump = y0 + along * facing.t - xa;
    let slip = jump.dot(normal.perp());
    let mut opening = jump.dot(normal) + gap;
    let faces = mesh.faces(b);
    let m = faces.len();
    let foot = |f: usize| {
        let [n0, n1] = faces[f];
        let (p0, p1) = (mesh.position(n0, q), mesh.position(n1, q));
        let d = p1 - p0;
        ((xa - p0).dot(d) / d.dot(d), n0, n1)
    };
    // The facing point lies on its face: its line is the one measured above.
    let mut f = *face as usize;
    let mut t = if faces[f] == [facing.n0, facing.n1] {
        (
            (xa - y0).dot(along) / along.dot(along),
            facing.n0,
            facing.n1,
        )
    } else {
        foot(f)
    };
    // Slide along b's boundary while a's point faces the next face; grains are convex, so
    // where it faces neither, it is past a corner.
    for _ in 0..m {
        let next = if t.0 > 1.0 {
            (f + 1) % m
        } else if t.0 < 0.0 {
            (f + m - 1) % m
        } else {
            break;
        };
        let tn = foot(next);
        let beyond = if t.0 > 1.0 { tn.0 < 0.0 } else { tn.0 > 1.0 };
        if beyond {
            let corner = mesh.position(if t.0 > 1.0 { t.2 } else { t.1 }, q);
            opening = opening.max((xa - corner).norm());
            break;
        }
        (t, f) = (tn, next);
    }
    *face = f as u32;
    *facing = Anchor {
        n0: t.1,
        n1: t.2,
        t: t.0.clamp(0.0, 1.0),
    };
    Meeting {
        opening,
        slip,
        normal,
    }
}
