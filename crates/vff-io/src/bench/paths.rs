//! Free space as a grid of small cells, and shortest paths through it.
//!
//! A cell is free when a disc of the robot's radius centred on the cell centre clears every
//! obstacle (at `t = 0`). The shortest path is found by Theta* over the 8-connected free
//! cells (a diagonal step only where both orthogonal neighbours are free, so it never
//! squeezes between two touching obstacles): an any-angle search whose path bends only at
//! obstacles, within a few percent of the true shortest path. Its length is the reference
//! path length of the generated and TurtleBot3 worlds (`t_opt` of the score), and its
//! existence is the solvability check of the generated worlds.

use std::collections::BinaryHeap;

use vff_core::Vec2;
use vff_core::math::norm;
use vff_core::world::World;

/// Side of a free-space cell, m.
pub const RESOLUTION: f64 = 0.05;

/// Free space for a disc robot, sampled on a grid.
#[derive(Debug, Clone)]
pub struct FreeGrid {
    origin: Vec2,
    res: f64,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
}

impl FreeGrid {
    /// Sample the free space of `world` for a disc of `radius` m over the box `min..max` (m),
    /// in cells of `res` m.
    pub fn of_world(world: &World, min: Vec2, max: Vec2, res: f64, radius: f64) -> Self {
        Self::new(min, max, res, |c| world.clearance(c, radius, 0.0) > 0.0)
    }

    /// Sample free space over the box `min..max` (m) in cells of `res` m: a cell is free when
    /// `clear(centre)` says the robot's disc at its centre touches nothing.
    pub fn new(min: Vec2, max: Vec2, res: f64, clear: impl Fn(Vec2) -> bool) -> Self {
        let nx = (((max.x - min.x) / res).ceil().max(1.0)) as usize;
        let ny = (((max.y - min.y) / res).ceil().max(1.0)) as usize;
        let mut free = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let c = Vec2::new(
                    min.x + (ix as f64 + 0.5) * res,
                    min.y + (iy as f64 + 0.5) * res,
                );
                free.push(clear(c));
            }
        }
        Self {
            origin: min,
            res,
            nx,
            ny,
            free,
        }
    }

    /// Free space among discs: every cell whose centre is within `reach` (m) of one of
    /// `centres` is blocked, every other cell free. For cylinders of radius `r_o` and a robot
    /// of radius `r`, `reach = r_o + r`. Cost: proportional to the discs' area, not to the
    /// number of discs times the number of cells.
    pub fn from_discs(min: Vec2, max: Vec2, res: f64, centres: &[Vec2], reach: f64) -> Self {
        let mut g = Self::new(min, max, res, |_| true);
        let r2 = reach * reach;
        let span = (reach / res).ceil() as i64 + 1;
        for c in centres {
            let cx = ((c.x - min.x) / res).floor() as i64;
            let cy = ((c.y - min.y) / res).floor() as i64;
            for iy in (cy - span).max(0)..=(cy + span).min(g.ny as i64 - 1) {
                for ix in (cx - span).max(0)..=(cx + span).min(g.nx as i64 - 1) {
                    let (ix, iy) = (ix as usize, iy as usize);
                    if (g.center(ix, iy) - *c).norm_squared() <= r2 {
                        g.free[iy * g.nx + ix] = false;
                    }
                }
            }
        }
        g
    }

    /// Cells along x and y.
    pub fn size(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Whether cell `(ix, iy)` is free (cells outside are not).
    pub fn is_free(&self, ix: usize, iy: usize) -> bool {
        ix < self.nx && iy < self.ny && self.free[iy * self.nx + ix]
    }

    /// Mark cell `(ix, iy)` blocked (for tests that close a passage).
    pub fn block(&mut self, ix: usize, iy: usize) {
        if ix < self.nx && iy < self.ny {
            self.free[iy * self.nx + ix] = false;
        }
    }

    /// The cell holding `p`, if inside.
    pub fn cell_of(&self, p: Vec2) -> Option<(usize, usize)> {
        let fx = ((p.x - self.origin.x) / self.res).floor();
        let fy = ((p.y - self.origin.y) / self.res).floor();
        if fx >= 0.0 && fy >= 0.0 && (fx as usize) < self.nx && (fy as usize) < self.ny {
            Some((fx as usize, fy as usize))
        } else {
            None
        }
    }

    /// The centre of cell `(ix, iy)`, m.
    pub fn center(&self, ix: usize, iy: usize) -> Vec2 {
        Vec2::new(
            self.origin.x + (ix as f64 + 0.5) * self.res,
            self.origin.y + (iy as f64 + 0.5) * self.res,
        )
    }

    /// Whether the straight segment from `a` to `b` stays on free cells (sampled every
    /// half cell; the end points' own cells count as free).
    pub fn segment_free(&self, a: Vec2, b: Vec2) -> bool {
        let len = norm(b - a);
        let n = (len / (0.5 * self.res)).ceil().max(1.0) as usize;
        let (ca, cb) = (self.cell_of(a), self.cell_of(b));
        (0..=n).all(|k| {
            let c = self.cell_of(a + (b - a) * (k as f64 / n as f64));
            c.is_some_and(|(x, y)| self.is_free(x, y) || c == ca || c == cb)
        })
    }

    /// The shortest path from `start` to `goal` (m) through the free cells, by Lazy Theta*
    /// (Nash, Koenig & Tovey, 2010): A* over the 8-connected cells in which a cell takes its
    /// predecessor's parent as its own parent, so the path bends only at obstacles instead
    /// of at every cell; the line of sight that this assumes is checked once, when the cell
    /// is expanded, and repaired from its expanded neighbours when it fails. A diagonal step
    /// needs both orthogonal neighbours free. The cells of `start` and `goal` count as free.
    /// `None` when the goal cannot be reached.
    pub fn shortest_path(&self, start: Vec2, goal: Vec2) -> Option<Vec<Vec2>> {
        let (sx, sy) = self.cell_of(start)?;
        let (gx, gy) = self.cell_of(goal)?;
        let nx = self.nx;
        let idx = |x: usize, y: usize| y * nx + x;
        let (s, g) = (idx(sx, sy), idx(gx, gy));
        let pos = |i: usize| {
            if i == s {
                start
            } else if i == g {
                goal
            } else {
                self.center(i % nx, i / nx)
            }
        };
        let open = |i: usize| i == s || i == g || self.free[i];
        let n = nx * self.ny;
        let mut dist = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        dist[s] = 0.0;
        parent[s] = s;
        heap.push(Entry {
            cost: norm(goal - start),
            index: s,
        });
        // The neighbours of `u` that a step may reach.
        let neighbours = |u: usize| {
            let (x, y) = ((u % nx) as i64, (u / nx) as i64);
            STEPS.into_iter().filter_map(move |(dx, dy)| {
                let (vx, vy) = (x + dx, y + dy);
                if vx < 0 || vy < 0 || vx >= nx as i64 || vy >= self.ny as i64 {
                    return None;
                }
                let v = idx(vx as usize, vy as usize);
                if !open(v) {
                    return None;
                }
                if dx != 0 && dy != 0 {
                    let a = idx((x + dx) as usize, y as usize);
                    let b = idx(x as usize, (y + dy) as usize);
                    if !(open(a) && open(b)) {
                        return None;
                    }
                }
                Some(v)
            })
        };
        while let Some(Entry { index: u, .. }) = heap.pop() {
            if closed[u] {
                continue;
            }
            // The lazily assumed line of sight from the parent: check it now, and if it
            // fails, take the best expanded neighbour as the parent instead.
            let p = parent[u];
            if p != u && !self.segment_free(pos(p), pos(u)) {
                let mut best = (f64::INFINITY, usize::MAX);
                for v in neighbours(u) {
                    if closed[v] {
                        let c = dist[v] + norm(pos(u) - pos(v));
                        if c < best.0 {
                            best = (c, v);
                        }
                    }
                }
                dist[u] = best.0;
                parent[u] = best.1;
            }
            closed[u] = true;
            if u == g {
                break;
            }
            for v in neighbours(u) {
                if closed[v] {
                    continue;
                }
                // Assume the line of sight from u's parent (checked when v is expanded).
                let pu = parent[u];
                let cand = dist[pu] + norm(pos(v) - pos(pu));
                if cand < dist[v] {
                    dist[v] = cand;
                    parent[v] = pu;
                    heap.push(Entry {
                        cost: cand + norm(goal - pos(v)),
                        index: v,
                    });
                }
            }
        }
        if !closed[g] || !dist[g].is_finite() {
            return None;
        }
        let mut path = vec![goal];
        let mut i = g;
        while i != s {
            i = parent[i];
            path.push(pos(i));
        }
        path.reverse();
        Some(path)
    }
}

/// The eight steps to a cell's neighbours.
const STEPS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// The length of a polyline, m.
pub fn path_length(points: &[Vec2]) -> f64 {
    points.windows(2).map(|w| norm(w[1] - w[0])).sum()
}

/// A search queue entry, smallest cost first.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    cost: f64,
    index: usize,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> core::cmp::Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then(other.index.cmp(&self.index))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<core::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vff_core::world::{Obstacle, Shape};

    fn wall_with_gap(gap: f64) -> World {
        // A wall along y = 0 from x = -3 to 3 with a gap of `gap` m centred on x = 0.
        let h = 0.5 * gap;
        World::new(vec![
            Obstacle::fixed(Shape::segment(Vec2::new(-3.0, 0.0), Vec2::new(-h, 0.0)).unwrap()),
            Obstacle::fixed(Shape::segment(Vec2::new(h, 0.0), Vec2::new(3.0, 0.0)).unwrap()),
        ])
        .unwrap()
    }

    #[test]
    fn free_space_straight_line_is_the_shortest_path() {
        let world = World::empty();
        let g = FreeGrid::of_world(
            &world,
            Vec2::new(-2.0, -2.0),
            Vec2::new(2.0, 2.0),
            0.05,
            0.2,
        );
        let p = g
            .shortest_path(Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.5))
            .unwrap();
        assert_eq!(p.len(), 2, "{p:?}");
        let l = path_length(&p);
        assert!((l - (4.0f64 + 6.25).sqrt()).abs() < 1e-12, "{l}");
    }

    #[test]
    fn a_gap_wider_than_the_robot_is_passed_and_a_narrower_one_is_not() {
        let (start, goal) = (Vec2::new(0.0, -1.0), Vec2::new(0.0, 1.0));
        let (min, max) = (Vec2::new(-3.5, -2.0), Vec2::new(3.5, 2.0));
        let wide = wall_with_gap(0.6);
        let g = FreeGrid::of_world(&wide, min, max, 0.05, 0.2);
        let p = g.shortest_path(start, goal).unwrap();
        assert!((path_length(&p) - 2.0).abs() < 1e-9, "{p:?}");
        let narrow = wall_with_gap(0.38);
        let g = FreeGrid::of_world(&narrow, min, max, 0.05, 0.2);
        // The only way round is past the wall's ends, 3 m out.
        let p = g.shortest_path(start, goal).unwrap();
        let l = path_length(&p);
        assert!(l > 6.0, "went round: {l}");
        // Closed at both ends by the box: no path.
        let closed = World::new(vec![Obstacle::fixed(
            Shape::segment(Vec2::new(-4.0, 0.0), Vec2::new(4.0, 0.0)).unwrap(),
        )])
        .unwrap();
        let g = FreeGrid::of_world(&closed, min, max, 0.05, 0.2);
        assert!(g.shortest_path(start, goal).is_none());
    }

    #[test]
    fn the_path_never_leaves_free_space() {
        let world = World::new(vec![Obstacle::fixed(
            Shape::circle(Vec2::new(0.0, 0.0), 0.5).unwrap(),
        )])
        .unwrap();
        let g = FreeGrid::of_world(
            &world,
            Vec2::new(-2.0, -2.0),
            Vec2::new(2.0, 2.0),
            0.05,
            0.2,
        );
        let p = g
            .shortest_path(Vec2::new(-1.5, 0.0), Vec2::new(1.5, 0.0))
            .unwrap();
        for w in p.windows(2) {
            assert!(g.segment_free(w[0], w[1]), "{w:?}");
            // Free cells are at least the robot's radius from the disc, to within a cell.
            for k in 0..=20 {
                let p = w[0] + (w[1] - w[0]) * (f64::from(k) / 20.0);
                assert!(world.clearance(p, 0.2, 0.0) > -0.05, "{p:?}");
            }
        }
        // Round the disc of radius 0.7 (obstacle + robot): at least the arc's length.
        let l = path_length(&p);
        let around = 2.0 * (1.5f64.powi(2) - 0.49).sqrt()
            + 0.7 * (core::f64::consts::PI - 2.0 * (0.7f64 / 1.5).acos());
        assert!(l > around - 1e-9 && l < around + 0.1, "{l} vs {around}");
    }
}
