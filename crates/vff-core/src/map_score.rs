//! How good the robot's map is: [`MapScore`], an [`Observer`] that measures the certainty
//! grid against the true world while a run goes on, and [`MapQuality`], what it measured.
//!
//! The outcome of a run says *whether* the robot got through; these figures say what its map
//! believed on the way, so that a stuck run can be told apart: stopped by a phantom (a cell
//! marked where nothing is) or by a real wall that its map drew faithfully.
//!
//! # Definitions
//!
//! Units are SI: metres, seconds, radians. `s` is the grid's cell size (m). "Within `d` of an
//! obstacle surface" means [`World::distance`] `<= d` at the time of the check, so a point
//! inside a solid obstacle is within any distance of its surface.
//!
//! - **Covered area**: the union over every reading of its beam cone, the sector from the
//!   reading's origin about its world bearing with half-angle `beam_half_angle`, out to the
//!   echo's range plus `s / 2`, or to `max_range` without an echo (a cell is in the sector
//!   when its centre is; the sensor's own cell and the cell of the axis point at the range
//!   always are). With `beam_half_angle = 0` (the ideal sensor's exact rays, the paper's
//!   axis update) a reading covers the cells its axis crosses out to that distance
//!   ([`CertaintyGrid::ray_cells`]). Cells never covered are left out of precision and
//!   recall: the sensor never had a chance to map them.
//! - **Marked** cell: a CV above 0.
//! - **Truly occupied** cell: its centre lies within `s * sqrt(2) / 2` of an obstacle surface
//!   (the obstacle reaches into the cell, approximately).
//! - **map precision**: of the marked covered cells of the final grid, the fraction whose
//!   centre lies within `s` of an obstacle surface (at the run's end time). NaN when no
//!   covered cell is marked. A phantom far from every obstacle lowers it.
//! - **map recall**: of the truly occupied covered cells (at the run's end time), the fraction
//!   with a marked cell of the final grid within one cell (Chebyshev distance `<= 1`). NaN
//!   when no covered cell is truly occupied.
//! - **Corridor**: the cells whose centre lies within `robot_radius` of the reference path
//!   (a polyline from start to goal), minus the truly occupied cells of the static obstacles
//!   dilated by one cell (the 8 neighbours). With moving obstacles, a corridor cell whose 3 x 3
//!   neighbourhood is truly occupied by the world at the time of a check is left out of that
//!   check.
//! - **false blocking**: every [`CHECK_PERIOD`] s of simulated time (on the first sample at
//!   or after each whole period, from `t = 0`), the corridor cells whose centre lies within
//!   [`NEAR_RADIUS`] of the robot's centre are considered and those the current grid marks
//!   are counted; false blocking is the sum of the counts over the sum of the considered
//!   cells over the whole run. NaN when no cell was ever considered (no reference path, or
//!   the robot never came near it).
//!
//! # Cost
//!
//! [`MapScore::new`] allocates three masks the size of the grid and computes the corridor;
//! after that no call allocates. A reading visits the cells of its sector's bounding box
//! (about what the grid's cone update visits), a check the cells within [`NEAR_RADIUS`]
//! (one world query each only with moving obstacles), and [`MapScore::finish`] makes one world
//! query per covered cell.

use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::{FRAC_PI_2, SQRT_2};

use crate::grid::{CertaintyGrid, sector_extent};
use crate::math::{Vec2, floor, sin_cos};
use crate::metrics::Sample;
use crate::navigator::Navigator;
use crate::sim::{Observer, ReadingRecord};
use crate::world::World;

/// How often false blocking is checked, s of simulated time.
pub const CHECK_PERIOD: f64 = 1.0;

/// The corridor cells within this distance of the robot's centre are checked, m.
pub const NEAR_RADIUS: f64 = 2.0;

/// What a [`MapScore`] measured over a run (see the [module docs](self) for the
/// definitions). Ratios are in `[0, 1]`, NaN when their denominator is 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapQuality {
    /// Marked covered cells near an obstacle surface over the marked covered cells.
    pub precision: f64,
    /// Truly occupied covered cells with a marked cell within one cell, over the truly
    /// occupied covered cells.
    pub recall: f64,
    /// Corridor cells near the robot found marked, over the corridor cells considered, summed
    /// over the checks.
    pub false_blocking: f64,
    /// Cells covered by at least one reading.
    pub covered_cells: usize,
    /// Marked covered cells of the final grid (the precision's denominator).
    pub marked_cells: usize,
    /// Of those, the cells within one cell size of an obstacle surface.
    pub marked_near_obstacle: usize,
    /// Truly occupied covered cells (the recall's denominator).
    pub occupied_cells: usize,
    /// Of those, the cells with a marked cell within one cell.
    pub occupied_found: usize,
    /// Cells of the corridor.
    pub corridor_cells: usize,
    /// Corridor cells considered, summed over the checks (false blocking's denominator).
    pub corridor_considered: u64,
    /// Of those, the cells the grid marked at the time of their check.
    pub corridor_blocked: u64,
    /// Checks made (one per [`CHECK_PERIOD`] of the run).
    pub checks: u64,
    /// Readings seen.
    pub readings: u64,
}

/// A ratio, NaN for an empty denominator.
fn ratio(num: u64, den: u64) -> f64 {
    if den == 0 {
        f64::NAN
    } else {
        num as f64 / den as f64
    }
}

/// The measuring instrument: an [`Observer`] that builds the covered area reading by reading
/// and checks the corridor near the robot once per [`CHECK_PERIOD`]; [`MapScore::finish`]
/// compares the final grid with the world. Hook it in beside other observers, e.g.
/// `run(&setup, &mut (&mut cancel, &mut score))`.
///
/// ```
/// use vff_core::grid::{CertaintyGrid, GridConfig};
/// use vff_core::map_score::MapScore;
/// use vff_core::sim::{run, RobotConfig, SensorKind, Setup, SimConfig};
/// use vff_core::navigator::NavigatorConfig;
/// use vff_core::sonar::SonarModel;
/// use vff_core::world::{Obstacle, Shape, World};
/// use vff_core::{Pose2, Vec2};
/// let post = Shape::circle(Vec2::new(2.0, 1.3), 0.1).unwrap();
/// let grid = GridConfig { width: 40, height: 30, origin: Vec2::zeros(), ..GridConfig::default() };
/// let setup = Setup {
///     world: World::new(vec![Obstacle::fixed(post)]).unwrap(),
///     robot: RobotConfig { start: Pose2::new(0.5, 1.0, 0.0), radius: 0.15 },
///     target: Vec2::new(3.5, 1.0),
///     navigator: NavigatorConfig { grid, ..NavigatorConfig::default() },
///     sensor: SensorKind::Ideal { count: 12 },
///     sonar: SonarModel::default(),
///     sim: SimConfig::default(),
/// };
/// let path = [Vec2::new(0.5, 1.0), Vec2::new(3.5, 1.0)];
/// let mut score = MapScore::new(
///     &setup.world,
///     &CertaintyGrid::new(grid).unwrap(),
///     &path,
///     setup.robot.radius,
///     0.0, // the ideal sensor's rays: the axis only
///     setup.sonar.max_range,
/// );
/// let result = run(&setup, &mut score).unwrap();
/// let q = score.finish(&result.grid, result.outcome.time());
/// assert!(q.covered_cells > 0 && q.precision > 0.5, "{q:?}");
/// ```
#[derive(Debug, Clone)]
pub struct MapScore<'w> {
    world: &'w World,
    /// Whether some obstacle moves.
    has_movers: bool,
    /// The static obstacles alone, when the world also has moving ones.
    statics: Option<World>,
    /// The grid's geometry (its CVs are never read).
    geometry: CertaintyGrid,
    half_angle: f64,
    /// `cos^2` of the half-angle, for the sector test.
    cos2_half: f64,
    max_range: f64,
    covered: Vec<bool>,
    corridor: Vec<bool>,
    corridor_cells: usize,
    next_check: f64,
    checks: u64,
    considered: u64,
    blocked: u64,
    readings: u64,
}

impl<'w> MapScore<'w> {
    /// An instrument for a run in `world` whose grid has the geometry of `grid` (its cell
    /// size, size and origin; its CVs are not read, the navigator's initial grid will do).
    ///
    /// - `reference_path`: the reference path, a polyline in metres (empty: no corridor, and
    ///   false blocking is NaN);
    /// - `robot_radius`: the corridor's half-width, m;
    /// - `beam_half_angle`: the half-angle of the cone a reading covers, rad (the one the
    ///   grid update uses; `<= 0` for the axis only; at most pi);
    /// - `max_range`: the sensor's maximum range, m (how far a reading without an echo
    ///   covers).
    ///
    /// Allocates three masks of the grid's size and computes the corridor (one world query
    /// per cell near the path and its neighbours).
    pub fn new(
        world: &'w World,
        grid: &CertaintyGrid,
        reference_path: &[Vec2],
        robot_radius: f64,
        beam_half_angle: f64,
        max_range: f64,
    ) -> Self {
        let n = grid.width() * grid.height();
        let half_angle = if beam_half_angle.is_finite() {
            beam_half_angle.clamp(0.0, core::f64::consts::PI)
        } else {
            0.0
        };
        let (_, cos_half) = sin_cos(half_angle);
        let has_movers = world.obstacles().iter().any(|o| !o.motion().is_static());
        let statics = if has_movers {
            World::new(
                world
                    .obstacles()
                    .iter()
                    .filter(|o| o.motion().is_static())
                    .cloned()
                    .collect(),
            )
            .ok()
        } else {
            None
        };
        let mut score = Self {
            world,
            has_movers,
            statics,
            geometry: grid.clone(),
            half_angle,
            cos2_half: cos_half * cos_half,
            max_range,
            covered: vec![false; n],
            corridor: vec![false; n],
            corridor_cells: 0,
            next_check: 0.0,
            checks: 0,
            considered: 0,
            blocked: 0,
            readings: 0,
        };
        score.build_corridor(reference_path, robot_radius);
        score
    }

    /// The cells of the corridor: near the path, and not truly occupied by a static obstacle
    /// within one cell.
    fn build_corridor(&mut self, path: &[Vec2], radius: f64) {
        if path.is_empty() || !(radius.is_finite() && radius >= 0.0) {
            return;
        }
        let g = &self.geometry;
        let (w, h) = (g.width(), g.height());
        let mut near = vec![false; w * h];
        let segments = path.windows(2).map(|p| (p[0], p[1]));
        let single = (path.len() == 1).then(|| (path[0], path[0]));
        for (a, b) in segments.chain(single) {
            if !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite()) {
                continue;
            }
            let lo = Vec2::new(a.x.min(b.x) - radius, a.y.min(b.y) - radius);
            let hi = Vec2::new(a.x.max(b.x) + radius, a.y.max(b.y) + radius);
            let Some((x0, x1, y0, y1)) = self.cell_box(lo, hi) else {
                continue;
            };
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let c = g.cell_center(ix, iy);
                    if segment_distance2(c, a, b) <= radius * radius {
                        near[iy * w + ix] = true;
                    }
                }
            }
        }
        let statics = self.statics.as_ref().unwrap_or(self.world);
        let reach = 0.5 * SQRT_2 * g.cell_size();
        let mut count = 0;
        for iy in 0..h {
            for ix in 0..w {
                let i = iy * w + ix;
                if near[i] && !neighbourhood_occupied(statics, g, ix, iy, reach, 0.0) {
                    self.corridor[i] = true;
                    count += 1;
                }
            }
        }
        self.corridor_cells = count;
    }

    /// Inclusive cell ranges `(x0, x1, y0, y1)` of the box `[lo, hi]` (m) clipped to the
    /// grid; `None` when it misses the grid or is not finite.
    fn cell_box(&self, lo: Vec2, hi: Vec2) -> Option<(usize, usize, usize, usize)> {
        let g = &self.geometry;
        let (s, o) = (g.cell_size(), g.origin());
        let clip = |lo: f64, hi: f64, org: f64, n: usize| -> Option<(usize, usize)> {
            let i0 = floor((lo - org) / s).max(0.0);
            let i1 = floor((hi - org) / s).min((n - 1) as f64);
            // False for NaN.
            if i0 <= i1 {
                Some((i0 as usize, i1 as usize))
            } else {
                None
            }
        };
        let (x0, x1) = clip(lo.x, hi.x, o.x, g.width())?;
        let (y0, y1) = clip(lo.y, hi.y, o.y, g.height())?;
        Some((x0, x1, y0, y1))
    }

    /// Add one reading to the covered area: taken at `origin` (m) along the world `bearing`
    /// (rad), with the echo at `range` (m; `None`, or a range beyond `max_range`: no echo).
    /// A reading with a negative or NaN range, or a non-finite origin or bearing, covers
    /// nothing (the grid ignores it too). No allocation.
    pub fn reading(&mut self, origin: Vec2, bearing: f64, range: Option<f64>) {
        self.readings += 1;
        if !(origin.x.is_finite() && origin.y.is_finite() && bearing.is_finite()) {
            return;
        }
        if !(self.max_range.is_finite() && self.max_range > 0.0) {
            return;
        }
        let echo = match range {
            Some(r) if r.is_nan() || r < 0.0 => return,
            Some(r) if r <= self.max_range => Some(r),
            _ => None,
        };
        let s = self.geometry.cell_size();
        let reach = echo.map_or(self.max_range, |r| r + 0.5 * s);
        let w = self.geometry.width();
        if self.half_angle <= 0.0 {
            for c in self.geometry.ray_cells(origin, bearing, reach) {
                if let Some(v) = self.covered.get_mut(c.iy * w + c.ix) {
                    *v = true;
                }
            }
            return;
        }
        let (sin_b, cos_b) = sin_cos(bearing);
        let axis = Vec2::new(cos_b, sin_b);
        for p in [Some(origin), echo.map(|r| origin + axis * r)]
            .into_iter()
            .flatten()
        {
            if let Some((ix, iy)) = self.geometry.world_to_cell(p)
                && let Some(v) = self.covered.get_mut(iy * w + ix)
            {
                *v = true;
            }
        }
        let Some((x0, x1, y0, y1)) = self.sector_box(origin, bearing, reach) else {
            return;
        };
        let o = self.geometry.origin();
        let reach2 = reach * reach;
        let cos2 = self.cos2_half;
        let wide = self.half_angle > FRAC_PI_2;
        for iy in y0..=y1 {
            let vy = o.y + (iy as f64 + 0.5) * s - origin.y;
            let Some(row) = self.covered.get_mut(iy * w + x0..=iy * w + x1) else {
                return;
            };
            for (k, c) in row.iter_mut().enumerate() {
                let vx = o.x + ((x0 + k) as f64 + 0.5) * s - origin.x;
                let d2 = vx * vx + vy * vy;
                let dot = vx * axis.x + vy * axis.y;
                // The angle to the axis is at most the half-angle.
                let in_cone = if wide {
                    dot >= 0.0 || dot * dot <= cos2 * d2
                } else {
                    dot >= 0.0 && dot * dot >= cos2 * d2
                };
                *c |= in_cone & (d2 <= reach2);
            }
        }
    }

    /// The inclusive cell ranges of the bounding box of the sector from `origin` about
    /// `bearing` out to `reach` m (the apex, the edges' end points and the arc's axis-aligned
    /// extremes inside the cone), clipped to the grid.
    fn sector_box(
        &self,
        origin: Vec2,
        bearing: f64,
        reach: f64,
    ) -> Option<(usize, usize, usize, usize)> {
        let (lo, hi) = sector_extent(origin, bearing, self.half_angle, self.cos2_half, reach);
        self.cell_box(lo, hi)
    }

    /// A trajectory sample at time `t` (s), the robot's centre at `position` (m), with the
    /// navigator's `current` grid: on the first sample at or after each whole
    /// [`CHECK_PERIOD`], count the corridor cells within [`NEAR_RADIUS`] of the robot and
    /// those `current` marks. A grid of another size is not checked. No allocation.
    pub fn sample(&mut self, t: f64, position: Vec2, current: &CertaintyGrid) {
        if !(t.is_finite() && t >= self.next_check) {
            return;
        }
        self.next_check = (floor(t / CHECK_PERIOD) + 1.0) * CHECK_PERIOD;
        if !(position.x.is_finite() && position.y.is_finite()) {
            return;
        }
        let (w, h) = (self.geometry.width(), self.geometry.height());
        let cells = current.cells();
        if current.width() != w || current.height() != h || cells.len() != w * h {
            return;
        }
        self.checks += 1;
        let near = Vec2::new(NEAR_RADIUS, NEAR_RADIUS);
        let Some((x0, x1, y0, y1)) = self.cell_box(position - near, position + near) else {
            return;
        };
        let movers = self.has_movers;
        let reach = 0.5 * SQRT_2 * self.geometry.cell_size();
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                let i = iy * w + ix;
                if !self.corridor[i] {
                    continue;
                }
                let d = self.geometry.cell_center(ix, iy) - position;
                if d.x * d.x + d.y * d.y > NEAR_RADIUS * NEAR_RADIUS {
                    continue;
                }
                if movers && neighbourhood_occupied(self.world, &self.geometry, ix, iy, reach, t) {
                    continue;
                }
                self.considered += 1;
                if cells[i] > 0 {
                    self.blocked += 1;
                }
            }
        }
    }

    /// The covered area so far: one flag per cell, row-major like [`CertaintyGrid::cells`].
    pub fn covered(&self) -> &[bool] {
        &self.covered
    }

    /// The corridor: one flag per cell, row-major like [`CertaintyGrid::cells`].
    pub fn corridor(&self) -> &[bool] {
        &self.corridor
    }

    /// Compare `final_grid` (the grid at the end of the run) with the world at `t_end` (s)
    /// over the covered area, and close the false-blocking count. A grid of another size
    /// than the one given to [`MapScore::new`] gives NaN precision and recall. At most one
    /// world query per covered cell.
    pub fn finish(&self, final_grid: &CertaintyGrid, t_end: f64) -> MapQuality {
        let g = &self.geometry;
        let (w, h) = (g.width(), g.height());
        let s = g.cell_size();
        let cells = final_grid.cells();
        let same = final_grid.width() == w && final_grid.height() == h && cells.len() == w * h;
        let marked = |ix: usize, iy: usize| cells.get(iy * w + ix).is_some_and(|&c| c > 0);
        let t = if t_end.is_finite() { t_end } else { 0.0 };
        let occupied_reach = 0.5 * SQRT_2 * s;
        let (mut covered, mut m_all, mut m_near, mut o_all, mut o_found) = (0, 0, 0, 0, 0);
        for iy in 0..h {
            // The distance to the nearest surface changes by at most `s` from one cell to the
            // next: after a cell at distance `d`, the cells `j < (d - s) / s` further along
            // the row lie farther than `s`, so they are neither near an obstacle nor truly
            // occupied, and need no query of their own.
            let mut far = 0.0_f64;
            for ix in 0..w {
                far -= 1.0;
                if !self.covered[iy * w + ix] {
                    continue;
                }
                covered += 1;
                if !same {
                    continue;
                }
                let d = if far > 0.0 {
                    f64::INFINITY
                } else {
                    let d = self.world.distance(g.cell_center(ix, iy), t);
                    far = (d - s) / s;
                    d
                };
                if marked(ix, iy) {
                    m_all += 1;
                    if d <= s {
                        m_near += 1;
                    }
                }
                if d <= occupied_reach {
                    o_all += 1;
                    let found = (iy.saturating_sub(1)..=(iy + 1).min(h - 1)).any(|y| {
                        (ix.saturating_sub(1)..=(ix + 1).min(w - 1)).any(|x| marked(x, y))
                    });
                    if found {
                        o_found += 1;
                    }
                }
            }
        }
        let (precision, recall) = if same {
            (
                ratio(m_near as u64, m_all as u64),
                ratio(o_found as u64, o_all as u64),
            )
        } else {
            (f64::NAN, f64::NAN)
        };
        MapQuality {
            precision,
            recall,
            false_blocking: ratio(self.blocked, self.considered),
            covered_cells: covered,
            marked_cells: m_all,
            marked_near_obstacle: m_near,
            occupied_cells: o_all,
            occupied_found: o_found,
            corridor_cells: self.corridor_cells,
            corridor_considered: self.considered,
            corridor_blocked: self.blocked,
            checks: self.checks,
            readings: self.readings,
        }
    }
}

impl Observer for MapScore<'_> {
    fn on_sample(&mut self, sample: &Sample, navigator: &Navigator) {
        self.sample(sample.t, Vec2::new(sample.x, sample.y), navigator.grid());
    }

    fn on_reading(&mut self, reading: &ReadingRecord, _navigator: &Navigator) {
        self.reading(reading.pose.position(), reading.bearing, reading.range);
    }
}

/// Squared distance (m^2) from `p` to the segment `[a, b]`.
fn segment_distance2(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let len2 = ab.dot(&ab);
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let d = p - (a + ab * t);
    d.dot(&d)
}

/// Whether a cell of the 3 x 3 neighbourhood of `(ix, iy)` (cells off the grid included) has
/// its centre within `reach` m of an obstacle surface of `world` at time `t`.
fn neighbourhood_occupied(
    world: &World,
    g: &CertaintyGrid,
    ix: usize,
    iy: usize,
    reach: f64,
    t: f64,
) -> bool {
    let s = g.cell_size();
    let c = g.cell_center(ix, iy);
    // One query answers for all nine when the nearest surface is far enough.
    let d = world.distance(c, t);
    if d > reach + SQRT_2 * s {
        return false;
    }
    (-1..=1).any(|dy: i32| {
        (-1..=1).any(|dx: i32| {
            let p = c + Vec2::new(f64::from(dx) * s, f64::from(dy) * s);
            world.distance(p, t) <= reach
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridConfig;
    use crate::world::{Motion, Obstacle, Shape};
    use alloc::vec;
    use core::f64::consts::PI;

    /// A 4 m x 4 m grid of 0.1 m cells from the origin.
    fn grid() -> CertaintyGrid {
        CertaintyGrid::new(GridConfig {
            cell_size: 0.1,
            width: 40,
            height: 40,
            origin: Vec2::zeros(),
            ..GridConfig::default()
        })
        .unwrap()
    }

    fn post_world(x: f64, y: f64) -> World {
        World::new(vec![Obstacle::fixed(
            Shape::circle(Vec2::new(x, y), 0.12).unwrap(),
        )])
        .unwrap()
    }

    /// Readings without an echo all round from the grid's centre: the whole grid covered.
    fn cover_all(score: &mut MapScore<'_>) {
        for k in 0..8 {
            score.reading(Vec2::new(2.0, 2.0), f64::from(k) * PI / 4.0, None);
        }
    }

    /// Mark the truly occupied cells of `world` (centre within s sqrt(2) / 2 of a surface).
    fn mark_truth(g: &mut CertaintyGrid, world: &World) -> usize {
        let reach = 0.5 * SQRT_2 * g.cell_size();
        let mut n = 0;
        for iy in 0..g.height() {
            for ix in 0..g.width() {
                if world.distance(g.cell_center(ix, iy), 0.0) <= reach {
                    g.set_cv(ix, iy, 3);
                    n += 1;
                }
            }
        }
        n
    }

    #[test]
    fn a_map_of_exactly_the_post_cells_has_precision_and_recall_one() {
        let world = post_world(2.0, 2.0);
        let mut g = grid();
        let mut score = MapScore::new(&world, &g, &[], 0.2, 0.5, 5.0);
        cover_all(&mut score);
        let n = mark_truth(&mut g, &world);
        assert_eq!(n, 12, "the 0.12 m post reaches into 12 cells");
        let q = score.finish(&g, 10.0);
        assert_eq!(q.covered_cells, 1600, "{q:?}");
        assert_eq!((q.precision, q.recall), (1.0, 1.0), "{q:?}");
        assert_eq!((q.marked_cells, q.occupied_cells), (12, 12));
        // Marking only the four centre cells still finds every truly occupied cell within
        // one cell: recall 1, precision 1.
        let mut g = grid();
        for (ix, iy) in [(19, 19), (20, 19), (19, 20), (20, 20)] {
            g.set_cv(ix, iy, 15);
        }
        let q = score.finish(&g, 10.0);
        assert_eq!((q.precision, q.recall), (1.0, 1.0), "{q:?}");
        // An empty map finds nothing: recall 0, and no marked cell leaves precision NaN.
        let q = score.finish(&grid(), 10.0);
        assert_eq!(q.recall, 0.0);
        assert!(q.precision.is_nan(), "{q:?}");
        assert!(q.false_blocking.is_nan(), "no reference path: {q:?}");
    }

    #[test]
    fn a_phantom_far_from_every_obstacle_lowers_precision_not_recall() {
        let world = post_world(2.0, 2.0);
        let mut g = grid();
        let mut score = MapScore::new(&world, &g, &[], 0.2, 0.5, 5.0);
        cover_all(&mut score);
        let _ = mark_truth(&mut g, &world);
        g.set_cv(5, 35, 1);
        let q = score.finish(&g, 0.0);
        assert_eq!(q.marked_cells, 13);
        assert_eq!(q.precision, 12.0 / 13.0);
        assert_eq!(q.recall, 1.0);
        // A mark next to the post (its centre within one cell of the surface) is no phantom.
        let mut g2 = g.clone();
        g2.set_cv(5, 35, 0);
        g2.set_cv(21, 21, 1); // centre (2.15, 2.15): 0.092 m from the surface
        assert_eq!(score.finish(&g2, 0.0).precision, 1.0);
    }

    #[test]
    fn finish_counts_what_a_query_of_every_cell_counts() {
        // Posts, a wall and a box; every cell covered.
        let world = World::new(vec![
            Obstacle::fixed(Shape::circle(Vec2::new(0.7, 0.9), 0.075).unwrap()),
            Obstacle::fixed(Shape::circle(Vec2::new(2.93, 3.1), 0.3).unwrap()),
            Obstacle::fixed(Shape::segment(Vec2::new(0.2, 3.5), Vec2::new(2.4, 2.2)).unwrap()),
            Obstacle::fixed(
                Shape::rectangle(Vec2::new(3.0, 1.0), Vec2::new(0.4, 0.25), 0.3).unwrap(),
            ),
        ])
        .unwrap();
        let mut g = grid();
        let mut score = MapScore::new(&world, &g, &[], 0.2, 0.5, 5.0);
        cover_all(&mut score);
        // A seventh of the truly occupied cells, and marks scattered by a small LCG.
        for iy in 0..40 {
            for ix in 0..40 {
                let d = world.distance(g.cell_center(ix, iy), 0.0);
                if d <= 0.05 * SQRT_2 && (ix + 2 * iy) % 7 == 0 {
                    g.set_cv(ix, iy, 3);
                }
            }
        }
        let mut x: u32 = 12345;
        for _ in 0..300 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            let (ix, iy) = ((x >> 8) as usize % 40, (x >> 20) as usize % 40);
            g.set_cv(ix, iy, if (ix + iy) % 3 == 0 { 0 } else { 2 });
        }
        let q = score.finish(&g, 0.0);
        let (s, reach) = (0.1, 0.05 * SQRT_2);
        let (mut m_all, mut m_near, mut o_all, mut o_found) = (0, 0, 0, 0);
        for iy in 0..40 {
            for ix in 0..40 {
                let d = world.distance(g.cell_center(ix, iy), 0.0);
                if g.cv(ix, iy) > 0 {
                    m_all += 1;
                    m_near += usize::from(d <= s);
                }
                if d <= reach {
                    o_all += 1;
                    let near = |a: usize, b: usize| a.abs_diff(b) <= 1;
                    let found = (0..40)
                        .any(|y| (0..40).any(|x| near(x, ix) && near(y, iy) && g.cv(x, y) > 0));
                    o_found += usize::from(found);
                }
            }
        }
        assert!(
            m_near > 20 && m_all > m_near && o_all > o_found && o_found > 20,
            "{q:?}"
        );
        assert_eq!(
            (
                q.marked_cells,
                q.marked_near_obstacle,
                q.occupied_cells,
                q.occupied_found
            ),
            (m_all, m_near, o_all, o_found)
        );
    }

    #[test]
    fn cells_never_covered_are_ignored() {
        let world = post_world(2.0, 2.0);
        let mut g = grid();
        // The axis only: one ray along the row y = 0.55 for 1 m, no echo.
        let mut score = MapScore::new(&world, &g, &[], 0.2, 0.0, 1.0);
        score.reading(Vec2::new(0.05, 0.55), 0.0, None);
        let _ = mark_truth(&mut g, &world);
        g.set_cv(30, 30, 5); // an uncovered phantom
        let q = score.finish(&g, 0.0);
        assert_eq!(q.covered_cells, 11, "{q:?}");
        assert!(q.precision.is_nan() && q.recall.is_nan(), "{q:?}");
        // A phantom on the ray counts.
        g.set_cv(5, 5, 5);
        let q = score.finish(&g, 0.0);
        assert_eq!((q.marked_cells, q.precision), (1, 0.0), "{q:?}");
        assert!(q.recall.is_nan());
    }

    #[test]
    fn a_cone_covers_its_sector_out_to_the_echo_and_half_a_cell() {
        let world = World::empty();
        let g = grid();
        let mut score = MapScore::new(&world, &g, &[], 0.2, 0.25, 3.0);
        // From (0.55, 2.05) along +x, echo at 1.0 m: out to 1.05 m within 0.25 rad.
        score.reading(Vec2::new(0.55, 2.05), 0.0, Some(1.0));
        let c = score.covered();
        let at = |ix: usize, iy: usize| c[iy * 40 + ix];
        assert!(at(5, 20), "the sensor's own cell");
        assert!(at(15, 20), "the echo's cell, 1.0 m out");
        assert!(!at(16, 20), "1.1 m out is beyond the echo");
        assert!(at(14, 22), "0.2 m off the axis at 0.9 m: 0.22 rad");
        assert!(!at(10, 22), "0.2 m off the axis at 0.5 m: 0.38 rad");
        assert!(!at(4, 20), "behind the sensor");
        // Without an echo the cone reaches the maximum range.
        score.reading(Vec2::new(0.55, 2.05), 0.0, Some(7.0));
        assert!(score.covered()[20 * 40 + 34], "2.9 m out");
        assert!(!score.covered()[20 * 40 + 36], "3.1 m out");
        // Readings the grid ignores cover nothing.
        let before = score.covered().iter().filter(|&&v| v).count();
        score.reading(Vec2::new(0.55, 0.55), 0.0, Some(-1.0));
        score.reading(Vec2::new(f64::NAN, 0.55), 0.0, None);
        assert_eq!(score.covered().iter().filter(|&&v| v).count(), before);
    }

    #[test]
    fn a_marked_corridor_cell_near_the_robot_is_false_blocking_and_one_3_m_away_is_not() {
        // The post lies off the path, at (2, 3.5).
        let world = post_world(2.0, 3.5);
        let path = [Vec2::new(0.2, 2.05), Vec2::new(3.8, 2.05)];
        let g = grid();
        let mut score = MapScore::new(&world, &g, &path, 0.2, 0.5, 5.0);
        // Rows 1.85..2.25 (5 rows) over the 36 + 4 columns whose centre is within 0.2 m.
        assert!(score.corridor()[20 * 40 + 10] && !score.corridor()[23 * 40 + 10]);
        let mut current = grid();
        current.set_cv(36, 20, 4); // (3.65, 2.05): 3.1 m from the robot
        current.set_cv(20, 35, 4); // next to the post: no corridor cell
        let robot = Vec2::new(0.55, 2.05);
        score.sample(0.0, robot, &current);
        let q = score.finish(&current, 0.0);
        assert_eq!((q.checks, q.corridor_blocked), (1, 0), "{q:?}");
        assert!(
            q.corridor_considered > 0 && q.false_blocking == 0.0,
            "{q:?}"
        );
        let considered = q.corridor_considered;
        // Within 2 m: counted at the next whole second, not before.
        current.set_cv(12, 20, 4); // (1.25, 2.05): 0.7 m from the robot
        score.sample(0.5, robot, &current);
        assert_eq!(score.finish(&current, 0.5).checks, 1);
        score.sample(1.02, robot, &current);
        let q = score.finish(&current, 1.02);
        assert_eq!((q.checks, q.corridor_blocked), (2, 1), "{q:?}");
        assert_eq!(q.corridor_considered, 2 * considered);
        assert_eq!(q.false_blocking, 1.0 / (2 * considered) as f64);
        // The robot 1.5 m below the path: a mark 2.12 m away diagonally is not counted, one
        // 1.92 m away is.
        let mut score = MapScore::new(&world, &g, &path, 0.2, 0.5, 5.0);
        let mut current = grid();
        current.set_cv(20, 20, 4); // (2.05, 2.05)
        score.sample(0.0, Vec2::new(0.55, 0.55), &current);
        assert_eq!(score.finish(&current, 0.0).corridor_blocked, 0);
        current.set_cv(17, 20, 4); // (1.75, 2.05)
        score.sample(1.0, Vec2::new(0.55, 0.55), &current);
        assert_eq!(score.finish(&current, 1.0).corridor_blocked, 1);
    }

    #[test]
    fn the_corridor_leaves_out_the_cells_at_and_next_to_an_obstacle() {
        let world = post_world(2.0, 2.0);
        let path = [Vec2::new(0.2, 2.05), Vec2::new(3.8, 2.05)];
        let g = grid();
        let score = MapScore::new(&world, &g, &path, 0.2, 0.5, 5.0);
        let c = score.corridor();
        // Cells (20, 20) and (21, 20) are truly occupied, (22, 20) next to them: all out;
        // (23, 20) is two cells from the nearest truly occupied one: in.
        assert!(!c[20 * 40 + 20] && !c[20 * 40 + 21] && !c[20 * 40 + 22]);
        assert!(c[20 * 40 + 23] && c[20 * 40 + 5]);
        // Marking the post's own cells near the robot is no false blocking.
        let mut current = grid();
        let _ = mark_truth(&mut current, &world);
        let mut score = score;
        score.sample(0.0, Vec2::new(1.5, 2.05), &current);
        let q = score.finish(&current, 0.0);
        assert!(
            q.corridor_considered > 0 && q.corridor_blocked == 0,
            "{q:?}"
        );
    }

    #[test]
    fn a_moving_obstacle_on_the_path_is_not_false_blocking_where_it_is_now() {
        // A post that crosses the path at (2, 2.05) at t = 2 s, going up at 1 m/s.
        let post = Shape::circle(Vec2::new(2.0, 0.05), 0.12).unwrap();
        let motion = Motion::ConstantVelocity {
            velocity: Vec2::new(0.0, 1.0),
        };
        let world = World::new(vec![Obstacle::moving(post, motion).unwrap()]).unwrap();
        let path = [Vec2::new(0.2, 2.05), Vec2::new(3.8, 2.05)];
        let mut score = MapScore::new(&world, &grid(), &path, 0.2, 0.5, 5.0);
        // The corridor is built from the static obstacles: the cell is in it.
        assert!(score.corridor()[20 * 40 + 20]);
        let mut current = grid();
        current.set_cv(20, 20, 5);
        score.sample(2.0, Vec2::new(1.0, 2.05), &current);
        let q = score.finish(&current, 2.0);
        assert_eq!(q.corridor_blocked, 0, "the post is there now: {q:?}");
        score.sample(5.0, Vec2::new(1.0, 2.05), &current);
        assert_eq!(
            score.finish(&current, 5.0).corridor_blocked,
            1,
            "gone at 5 s"
        );
    }
}
