//! Voronoi tessellation of a convex outline by half-plane clipping, with Lloyd smoothing.
//!
//! Each cell is the outline clipped by the bisectors of its nearby seeds, so every cell edge
//! knows which neighbour (or which outline edge) lies across it: the grain-boundary graph
//! comes out of the construction itself, and non-rectangular outlines need no special case.

use super::geometry::{polygon_centroid, Side, TaggedPolygon, Vec2};

/// A uniform bucket grid over the seeds, for neighbour queries.
struct SeedGrid {
    origin: Vec2,
    cell: f64,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<usize>>,
}

impl SeedGrid {
    fn new(seeds: &[Vec2], cell: f64) -> Self {
        let (mut lo, mut hi) = (seeds[0], seeds[0]);
        for p in seeds {
            lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        let nx = ((hi.x - lo.x) / cell).floor() as usize + 1;
        let ny = ((hi.y - lo.y) / cell).floor() as usize + 1;
        let mut buckets = vec![Vec::new(); nx * ny];
        let mut grid = Self {
            origin: lo,
            cell,
            nx,
            ny,
            buckets: Vec::new(),
        };
        for (i, &p) in seeds.iter().enumerate() {
            let (bx, by) = grid.bucket(p);
            buckets[by * nx + bx].push(i);
        }
        grid.buckets = buckets;
        grid
    }

    fn bucket(&self, p: Vec2) -> (usize, usize) {
        let bx = ((p.x - self.origin.x) / self.cell).floor().max(0.0) as usize;
        let by = ((p.y - self.origin.y) / self.cell).floor().max(0.0) as usize;
        (bx.min(self.nx - 1), by.min(self.ny - 1))
    }

    /// Seeds within `radius` of `p` (bucket-exact superset filtered by distance).
    fn within(&self, p: Vec2, radius: f64, out: &mut Vec<usize>, seeds: &[Vec2]) {
        out.clear();
        let r = (radius / self.cell).ceil() as isize;
        let (bx, by) = self.bucket(p);
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (bx as isize + dx, by as isize + dy);
                if x < 0 || y < 0 || x >= self.nx as isize || y >= self.ny as isize {
                    continue;
                }
                for &j in &self.buckets[y as usize * self.nx + x as usize] {
                    if (seeds[j] - p).norm() <= radius {
                        out.push(j);
                    }
                }
            }
        }
    }
}

/// The Voronoi cells of `seeds` inside the convex counter-clockwise `outline`.
/// `spacing` is the typical seed spacing (it sizes the neighbour search).
pub fn voronoi_cells(seeds: &[Vec2], outline: &[Vec2], spacing: f64) -> Vec<TaggedPolygon> {
    let grid = SeedGrid::new(seeds, spacing);
    let base = TaggedPolygon::outline(outline.to_vec());
    let mut near = Vec::new();
    seeds
        .iter()
        .enumerate()
        .map(|(i, &si)| {
            let mut radius = 3.0 * spacing;
            loop {
                grid.within(si, radius, &mut near, seeds);
                near.sort_by(|&a, &b| {
                    let (da, db) = ((seeds[a] - si).norm(), (seeds[b] - si).norm());
                    da.total_cmp(&db).then(a.cmp(&b))
                });
                let mut cell = base.clone();
                for &j in &near {
                    if j == i {
                        continue;
                    }
                    let d = seeds[j] - si;
                    // A seed farther than twice the cell's reach cannot cut it any more.
                    let reach = cell
                        .pts
                        .iter()
                        .map(|&p| (p - si).norm())
                        .fold(0.0, f64::max);
                    if d.norm() > 2.0 * reach {
                        break;
                    }
                    cell = cell.clip(si + d * 0.5, d, Side::Cell(j));
                }
                let reach = cell
                    .pts
                    .iter()
                    .map(|&p| (p - si).norm())
                    .fold(0.0, f64::max);
                if 2.0 * reach <= radius {
                    return cell;
                }
                radius *= 2.0;
            }
        })
        .collect()
}

/// Lloyd smoothing: `iterations` times, move each free seed to its cell's area centroid.
/// Seeds with `fixed[i]` stay where they are (they carry geometry such as a notch).
pub fn lloyd(
    seeds: &mut [Vec2],
    fixed: &[bool],
    outline: &[Vec2],
    spacing: f64,
    iterations: usize,
) {
    for _ in 0..iterations {
        let cells = voronoi_cells(seeds, outline, spacing);
        for (i, cell) in cells.iter().enumerate() {
            if !fixed[i] && cell.pts.len() >= 3 {
                seeds[i] = polygon_centroid(&cell.pts);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_tile_the_outline() {
        let outline = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        let mut seeds = Vec::new();
        for k in 0..50 {
            // A deterministic scatter.
            let t = k as f64;
            seeds.push(Vec2::new(
                (t * 0.618_034).fract(),
                (t * 0.414_214 + 0.05).fract(),
            ));
        }
        let cells = voronoi_cells(&seeds, &outline, 0.15);
        let total: f64 = cells.iter().map(|c| c.area()).sum();
        assert!(
            (total - 1.0).abs() < 1e-12,
            "cells cover the square: {total}"
        );
        // Neighbour tags are mutual.
        for (i, c) in cells.iter().enumerate() {
            for s in &c.sides {
                if let Side::Cell(j) = *s {
                    assert!(cells[j].sides.contains(&Side::Cell(i)));
                }
            }
        }
    }
}
