//! The beam-aware cone update ([`super::ConeUpdate`]).

use super::{Beam, CertaintyGrid, ConeUpdate};
use crate::beam;
use crate::math::{Vec2, atan2};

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
        let half = cone.half_angle;
        let Some(Beam {
            axis,
            cos2,
            x0,
            x1,
            y0,
            y1,
            own,
            hit,
            arc_in2,
            arc_out2,
            inner2,
        }) = self.beam(origin, bearing, half, echo, max_range)
        else {
            return;
        };
        let o = self.cfg.origin;
        let width = self.cfg.width;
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
