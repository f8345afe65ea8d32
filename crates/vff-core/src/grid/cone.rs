//! The beam-aware cone update ([`super::ConeUpdate`]).

use core::f64::consts::FRAC_PI_2;

use super::{CertaintyGrid, ConeUpdate};
use crate::beam;
use crate::math::{Vec2, atan2, sin_cos};

impl CertaintyGrid {
    /// The beam-aware cone update ([`ConeUpdate`]): one pass over the sector's bounding box;
    /// a cheap `cos^2` test (a hair wider than the cone) skips the cells outside, and the
    /// beam's gain at each remaining centre decides whether it is in the cone, the arc
    /// weight and how far a reflector there would have answered.
    pub(super) fn update_cone_weighted(
        &mut self,
        cone: ConeUpdate,
        origin: Vec2,
        bearing: f64,
        echo: Option<f64>,
        max_range: f64,
    ) {
        let s = self.cfg.cell_size;
        let half_cell = 0.5 * s;
        let half = cone.half_angle;
        let (sin_b, cos_b) = sin_cos(bearing);
        let axis = Vec2::new(cos_b, sin_b);
        let wide = (half * (1.0 + 1e-9)).min(FRAC_PI_2);
        let (_, cos_wide) = sin_cos(wide);
        let cos2 = cos_wide * cos_wide;
        let reach = match echo {
            Some(r) => r + half_cell,
            None => max_range,
        };
        let Some((x0, x1, y0, y1)) = self.sector_box(origin, bearing, wide, cos2, reach) else {
            return;
        };
        let o = self.cfg.origin;
        let width = self.cfg.width;
        let linear = |c: Option<(usize, usize)>| c.map_or(usize::MAX, |(ix, iy)| iy * width + ix);
        let own = linear(self.world_to_cell(origin));
        let hit = linear(echo.and_then(|r| self.world_to_cell(origin + axis * r)));
        // Squared radii: the arc is `arc_in2 <= d2 <= arc_out2`; inside is `d2 < inner2`.
        let (arc_in2, arc_out2, inner2) = match echo {
            Some(r) => {
                let inner = r - half_cell;
                let inner2 = if inner > 0.0 { inner * inner } else { 0.0 };
                (inner2, (r + half_cell) * (r + half_cell), inner2)
            }
            None => (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY),
        };
        let (inc, dec, max) = (self.cfg.increment, self.cfg.decrement, self.cfg.cv_max);
        for iy in y0..=y1 {
            let vy = o.y + (iy as f64 + 0.5) * s - origin.y;
            let row_start = iy * width;
            let Some(row) = self.cells.get_mut(row_start + x0..=row_start + x1) else {
                return;
            };
            for (k, c) in row.iter_mut().enumerate() {
                let idx = row_start + x0 + k;
                let v = *c;
                if idx == hit {
                    *c = v.saturating_add(inc).min(max);
                    continue;
                }
                let vx = o.x + ((x0 + k) as f64 + 0.5) * s - origin.x;
                let d2 = vx * vx + vy * vy;
                let dot = vx * axis.x + vy * axis.y;
                let gain = if dot >= 0.0 && dot * dot >= cos2 * d2 {
                    let cross = axis.x * vy - axis.y * vx;
                    beam::gain(atan2(cross.abs(), dot), half)
                } else {
                    0.0
                };
                if gain > 0.0 && d2 >= arc_in2 && d2 <= arc_out2 {
                    // Off the axis, new evidence only where evidence already is: without this
                    // rule the arc smears each post across the beam (measured on the
                    // generated suite, issue 17: rotating sonar 0.36 -> 0.00 reached).
                    if v > 0 {
                        let w = gain * gain;
                        let add = libm::round(f64::from(inc) * w) as u8;
                        *c = v.saturating_add(add).min(max);
                    }
                    continue;
                }
                let reach = max_range * gain;
                let cleared = gain > 0.0 && d2 < inner2 && d2 <= reach * reach;
                if cleared || idx == own {
                    *c = v.saturating_sub(dec);
                }
            }
        }
    }
}
