//! The cells a segment crosses: an exact grid DDA ([`RayCells`]).

use super::{CORNER_EPS, CertaintyGrid};
use crate::math::{Vec2, floor, sin_cos};

/// One cell visited by a [`RayCells`] traversal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RayCell {
    /// Column of the cell.
    pub ix: usize,
    /// Row of the cell.
    pub iy: usize,
    /// Whether the segment's end point lies in this cell (it is then the last one visited).
    pub contains_end: bool,
}

/// The cells a segment crosses, in order from its start: an exact grid DDA (Amanatides &
/// Woo, 1987). Made by [`CertaintyGrid::ray_cells`]; it does not borrow the grid.
///
/// Conventions:
/// - The first cell is the one containing the start point when it lies in the map;
///   otherwise the traversal starts where the segment enters the map, in the cell the
///   segment goes into (an entry point on a cell edge or corner does not start it in a cell
///   it only touches there). Cells outside the map are never yielded, and the traversal
///   ends when the segment leaves the map.
/// - Each crossed cell is yielded exactly once; consecutive cells share an edge, or a corner
///   when the ray passes exactly (within [`CORNER_EPS`] cell sizes) through that corner. At
///   such a corner the traversal steps **diagonally** and visits neither of the two side
///   cells, which the ray only touches at a point. The chain is therefore 8-connected.
/// - Along the ray a cell covers `[t_enter, t_exit)`: an end point exactly on a cell boundary
///   belongs to the cell beyond the boundary.
/// - The loop is bounded by `width + height` steps, so it always terminates.
#[derive(Debug, Clone)]
pub struct RayCells {
    ix: i64,
    iy: i64,
    step_x: i64,
    step_y: i64,
    t_max_x: f64,
    t_max_y: f64,
    t_delta_x: f64,
    t_delta_y: f64,
    t_end: f64,
    width: i64,
    height: i64,
    budget: usize,
}

impl RayCells {
    fn empty() -> Self {
        Self {
            ix: 0,
            iy: 0,
            step_x: 0,
            step_y: 0,
            t_max_x: f64::INFINITY,
            t_max_y: f64::INFINITY,
            t_delta_x: f64::INFINITY,
            t_delta_y: f64::INFINITY,
            t_end: 0.0,
            width: 0,
            height: 0,
            budget: 0,
        }
    }
}

impl Iterator for RayCells {
    type Item = RayCell;

    fn next(&mut self) -> Option<RayCell> {
        if self.budget == 0 {
            return None;
        }
        if self.ix < 0 || self.iy < 0 || self.ix >= self.width || self.iy >= self.height {
            self.budget = 0;
            return None;
        }
        let t_exit = self.t_max_x.min(self.t_max_y);
        // A NaN ends the traversal too.
        let contains_end = t_exit > self.t_end || t_exit.is_nan();
        let cell = RayCell {
            ix: self.ix as usize,
            iy: self.iy as usize,
            contains_end,
        };
        if contains_end {
            self.budget = 0;
        } else {
            self.budget -= 1;
            let diff = self.t_max_x - self.t_max_y;
            if diff.abs() <= CORNER_EPS {
                self.ix += self.step_x;
                self.iy += self.step_y;
                self.t_max_x += self.t_delta_x;
                self.t_max_y += self.t_delta_y;
            } else if diff < 0.0 {
                self.ix += self.step_x;
                self.t_max_x += self.t_delta_x;
            } else {
                self.iy += self.step_y;
                self.t_max_y += self.t_delta_y;
            }
        }
        Some(cell)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (0, Some(self.budget))
    }
}

impl core::iter::FusedIterator for RayCells {}

/// The cell index along one axis of a point at grid coordinate `p` where a ray with
/// direction component `d` enters: `floor(p)`, except on a cell edge (`p` whole) with the
/// ray going toward lower indices, where the cell is the one below the edge.
fn entry_index(p: f64, d: f64) -> f64 {
    let f = floor(p);
    if d < 0.0 && f == p { f - 1.0 } else { f }
}

/// The parameter interval `[lo, hi]` (in cells along the ray) during which the coordinate
/// `g + t*d` lies in `[0, n)`; `None` when it never does.
fn slab(g: f64, d: f64, n: f64) -> Option<(f64, f64)> {
    if d == 0.0 {
        if g >= 0.0 && g < n {
            Some((f64::NEG_INFINITY, f64::INFINITY))
        } else {
            None
        }
    } else {
        let a = -g / d;
        let b = (n - g) / d;
        Some((a.min(b), a.max(b)))
    }
}

impl CertaintyGrid {
    /// The cells crossed by the segment from `start` (metres) along `bearing` (radians, world
    /// frame) for `length` metres, clipped to the map; see [`RayCells`] for the conventions.
    /// A non-finite input or a negative length gives no cells.
    ///
    /// ```
    /// use vff_core::{Vec2, grid::{CertaintyGrid, GridConfig}};
    /// let g = CertaintyGrid::new(GridConfig {
    ///     cell_size: 1.0, width: 10, height: 10, origin: Vec2::zeros(), ..GridConfig::default()
    /// }).unwrap();
    /// let cells: Vec<_> = g.ray_cells(Vec2::new(0.5, 0.5), 0.0, 2.0).map(|c| (c.ix, c.iy)).collect();
    /// assert_eq!(cells, [(0, 0), (1, 0), (2, 0)]);
    /// ```
    pub fn ray_cells(&self, start: Vec2, bearing: f64, length: f64) -> RayCells {
        if !(start.x.is_finite()
            && start.y.is_finite()
            && bearing.is_finite()
            && length.is_finite()
            && length >= 0.0)
        {
            return RayCells::empty();
        }
        let s = self.cfg.cell_size;
        let (dy, dx) = sin_cos(bearing);
        // Grid coordinates: cell units, origin at the map's lower-left corner.
        let gx = (start.x - self.cfg.origin.x) / s;
        let gy = (start.y - self.cfg.origin.y) / s;
        let t_end = length / s;
        if !(gx.is_finite() && gy.is_finite() && t_end.is_finite()) {
            return RayCells::empty();
        }
        let w = self.cfg.width as f64;
        let h = self.cfg.height as f64;
        let inside = gx >= 0.0 && gx < w && gy >= 0.0 && gy < h;
        let (ix, iy) = if inside {
            (floor(gx), floor(gy))
        } else {
            let (Some((ax, bx)), Some((ay, by))) = (slab(gx, dx, w), slab(gy, dy, h)) else {
                return RayCells::empty();
            };
            let t0 = ax.max(ay).max(0.0);
            let t1 = bx.min(by).min(t_end);
            // Strict: a segment that only touches the map's boundary crosses no cell.
            if t0.partial_cmp(&t1) != Some(core::cmp::Ordering::Less) {
                return RayCells::empty();
            }
            let px = gx + t0 * dx;
            let py = gy + t0 * dy;
            // The entry point lies on the map's edge, and may lie on a cell edge too (at a
            // whole coordinate): take the cell on the side the ray goes on, not `floor`'s
            // side, which the ray would only touch along that edge or at a corner.
            (
                entry_index(px, dx).clamp(0.0, w - 1.0),
                entry_index(py, dy).clamp(0.0, h - 1.0),
            )
        };
        let axis = |i: f64, g: f64, d: f64| -> (i64, f64, f64) {
            if d > 0.0 {
                (1, (i + 1.0 - g) / d, 1.0 / d)
            } else if d < 0.0 {
                (-1, (i - g) / d, -1.0 / d)
            } else {
                (0, f64::INFINITY, f64::INFINITY)
            }
        };
        let (step_x, t_max_x, t_delta_x) = axis(ix, gx, dx);
        let (step_y, t_max_y, t_delta_y) = axis(iy, gy, dy);
        RayCells {
            ix: ix as i64,
            iy: iy as i64,
            step_x,
            step_y,
            t_max_x,
            t_max_y,
            t_delta_x,
            t_delta_y,
            t_end,
            width: self.cfg.width as i64,
            height: self.cfg.height as i64,
            budget: self.cfg.width + self.cfg.height,
        }
    }
}
