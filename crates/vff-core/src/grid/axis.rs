//! HIMM along the acoustic axis (Borenstein & Koren 1991) and its unweighted arc
//! ([`super::ConicalUpdate`]).

use super::CertaintyGrid;
use crate::math::{Vec2, sin_cos};

impl CertaintyGrid {
    pub(super) fn update_axis(
        &mut self,
        origin: Vec2,
        bearing: f64,
        echo: Option<f64>,
        max_range: f64,
    ) {
        let length = echo.unwrap_or(max_range);
        for cell in self.ray_cells(origin, bearing, length) {
            if echo.is_some() && cell.contains_end {
                self.raise(cell.ix, cell.iy);
            } else {
                self.lower(cell.ix, cell.iy);
            }
        }
    }

    /// The conical update: iterate over the cells of the sector's bounding box and classify
    /// each by its centre (angle to the axis within the half-angle, distance to the sensor).
    /// The cell containing the axis point at the range is always on the arc and the sensor's
    /// own cell is always inside, so a narrow cone never misses the echo cell.
    pub(super) fn update_cone(
        &mut self,
        origin: Vec2,
        bearing: f64,
        echo: Option<f64>,
        max_range: f64,
    ) {
        let s = self.cfg.cell_size;
        let half_cell = 0.5 * s;
        let (sin_b, cos_b) = sin_cos(bearing);
        let axis = Vec2::new(cos_b, sin_b);
        let half_angle = self.cfg.conical.map_or(0.0, |c| c.half_angle);
        let reach = match echo {
            Some(r) => r + half_cell,
            None => max_range,
        };
        let Some((x0, x1, y0, y1)) =
            self.sector_box(origin, bearing, half_angle, self.cone_cos2, reach)
        else {
            return;
        };
        let o = self.cfg.origin;
        // Linear indices of the always-classified cells (usize::MAX = none).
        let width = self.cfg.width;
        let linear = |c: Option<(usize, usize)>| c.map_or(usize::MAX, |(ix, iy)| iy * width + ix);
        let own = linear(self.world_to_cell(origin));
        let hit = linear(echo.and_then(|r| self.world_to_cell(origin + axis * r)));
        // Squared radii of the classes: the arc is `arc_in2 <= d2 <= arc_out2`, the cleared
        // inside `d2 <= clear2` (strictly nearer than the arc with an echo).
        let (arc_in2, arc_out2, clear2) = match echo {
            Some(r) => {
                let inner = r - half_cell;
                let inner2 = if inner > 0.0 { inner * inner } else { 0.0 };
                (
                    inner2,
                    (r + half_cell) * (r + half_cell),
                    inner2.next_down(),
                )
            }
            None => (f64::INFINITY, f64::NEG_INFINITY, max_range * max_range),
        };
        let cos2 = self.cone_cos2;
        let (inc, dec, max) = (self.cfg.increment, self.cfg.decrement, self.cfg.cv_max);
        for iy in y0..=y1 {
            let vy = o.y + (iy as f64 + 0.5) * s - origin.y;
            let row_start = iy * width;
            let Some(row) = self.cells.get_mut(row_start + x0..=row_start + x1) else {
                return;
            };
            for (k, c) in row.iter_mut().enumerate() {
                let idx = row_start + x0 + k;
                let vx = o.x + ((x0 + k) as f64 + 0.5) * s - origin.x;
                let d2 = vx * vx + vy * vy;
                let dot = vx * axis.x + vy * axis.y;
                // Non-short-circuit `&` / `|`: the classification compiles to selects, not
                // branches that mispredict along the cone's edges.
                let in_cone = (dot >= 0.0) & (dot * dot >= cos2 * d2);
                let on_arc = (idx == hit) | (in_cone & (d2 >= arc_in2) & (d2 <= arc_out2));
                let cleared = (idx == own) | (in_cone & (d2 <= clear2));
                let v = *c;
                *c = if on_arc {
                    v.saturating_add(inc).min(max)
                } else if cleared {
                    v.saturating_sub(dec)
                } else {
                    v
                };
            }
        }
    }
}
