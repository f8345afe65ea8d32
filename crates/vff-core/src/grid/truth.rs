//! The simulator's oracle ([`super::GridSource::Truth`]): the true occupancy written into
//! each reading's cone.

use core::f64::consts::FRAC_PI_2;

use super::bayes::cv_of;
use super::{CertaintyGrid, GridSource};
use crate::math::{Vec2, sin_cos};

impl CertaintyGrid {
    /// **The diagnostic oracle** of [`GridSource::Truth`]: write the true occupancy into the
    /// cells of one reading's cone instead of the sensor's evidence. The cone is the
    /// source's half-angle about `bearing` (radians, world frame) from `origin` (m), out to
    /// an echo's `range` and half a cell, or to `max_range` (m) without one (a range beyond
    /// it counts as none); with a half-angle of 0 the cells the axis crosses. Each cell is
    /// asked `occupied(ix, iy, centre)`: an occupied one reads log-odds at the upper clamp and
    /// CV [`GridConfig::occupied_cv`](super::GridConfig::occupied_cv), any other the lower
    /// clamp and CV 0.
    ///
    /// Does nothing unless the grid's source is the truth, or for a reading
    /// [`update_ray`](Self::update_ray) would ignore (non-finite input, a NaN or negative
    /// range).
    pub fn write_truth(
        &mut self,
        origin: Vec2,
        bearing: f64,
        range: Option<f64>,
        max_range: f64,
        mut occupied: impl FnMut(usize, usize, Vec2) -> bool,
    ) {
        let GridSource::Truth { half_angle } = self.cfg.source else {
            return;
        };
        if !(max_range.is_finite() && max_range > 0.0) {
            return;
        }
        if !(origin.x.is_finite() && origin.y.is_finite() && bearing.is_finite()) {
            return;
        }
        let reach = match range {
            Some(r) if r.is_nan() || r < 0.0 => return,
            Some(r) if r <= max_range => r + 0.5 * self.cfg.cell_size,
            _ => max_range,
        };
        self.revision += 1;
        if half_angle <= 0.0 {
            for c in self.ray_cells(origin, bearing, reach) {
                let centre = self.cell_center(c.ix, c.iy);
                let occ = occupied(c.ix, c.iy, centre);
                self.write_known(c.iy * self.cfg.width + c.ix, occ);
            }
            return;
        }
        let wide = (half_angle * (1.0 + 1e-9)).min(FRAC_PI_2);
        let (_, cos_wide) = sin_cos(wide);
        let cos2 = cos_wide * cos_wide;
        let Some((x0, x1, y0, y1)) = self.sector_box(origin, bearing, wide, cos2, reach) else {
            return;
        };
        let (sin_b, cos_b) = sin_cos(bearing);
        let own = self
            .world_to_cell(origin)
            .map_or(usize::MAX, |(ix, iy)| iy * self.cfg.width + ix);
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                let centre = self.cell_center(ix, iy);
                let v = centre - origin;
                let d2 = v.x * v.x + v.y * v.y;
                let dot = v.x * cos_b + v.y * sin_b;
                let idx = iy * self.cfg.width + ix;
                let inside =
                    (dot >= 0.0 && dot * dot >= cos2 * d2 && d2 <= reach * reach) || idx == own;
                if inside {
                    let occ = occupied(ix, iy, centre);
                    self.write_known(idx, occ);
                }
            }
        }
    }

    /// Set cell `idx` to known occupied or known free (log-odds at a clamp).
    fn write_known(&mut self, idx: usize, occupied: bool) {
        let occupied_cv = self.cfg.occupied_cv;
        let Some(ev) = self.evidence.as_mut() else {
            return;
        };
        let l = if occupied { ev.max } else { ev.min };
        if let Some(e) = ev.logodds.get_mut(idx) {
            *e = l;
        }
        if let Some(c) = self.cells.get_mut(idx) {
            *c = cv_of(l, ev.max, occupied_cv);
        }
    }
}
