//! Log-odds evidence with an unknown state ([`super::BayesUpdate`]): the per-cell store and
//! the update of one reading.

use super::{BayesUpdate, Beam, CertaintyGrid, GridConfig, GridSource, GridUpdate};
use crate::beam;
use crate::math::{Vec2, atan2};
use alloc::vec;
use alloc::vec::Vec;

/// The log-odds of every cell and what tells one viewpoint's readings apart.
#[derive(Debug, Clone)]
pub(super) struct Evidence {
    /// Log-odds that the cell is occupied, row-major like the CVs; `prior` = unknown.
    pub(super) logodds: Vec<f32>,
    /// The log-odds of a cell nobody has seen.
    pub(super) prior: f32,
    /// The viewpoint that last gave the cell free evidence (0 = none).
    free_view: Vec<u16>,
    /// The viewpoint that last gave the cell occupied evidence (0 = none).
    occupied_view: Vec<u16>,
    /// The current viewpoint (1.., wrapping back to 1 after clearing the stamps).
    view: u16,
    view_origin: Vec2,
    view_start: f64,
    /// Clamps of the log-odds.
    pub(super) min: f32,
    pub(super) max: f32,
    /// Recent echoes, for triangulation.
    pub(super) recent: super::triangulate::Recent,
    /// The arc of the reading in progress: (cell index, `p_detect * gain`, log-odds change);
    /// allocated at set-up for an arc across the whole map.
    arc: Vec<(u32, f64, f64)>,
}

impl Evidence {
    /// The store for `cfg`, or `None` when neither the update nor the source needs one.
    pub(super) fn for_config(cfg: &GridConfig) -> Option<Self> {
        let limits = match (cfg.update, cfg.source) {
            (GridUpdate::Bayes(b), _) => b,
            (_, GridSource::Truth { .. }) => BayesUpdate::default(),
            _ => return None,
        };
        let n = cfg.width * cfg.height;
        let prior = limits.prior_logodds() as f32;
        Some(Self {
            logodds: vec![prior; n],
            prior,
            free_view: vec![0; n],
            occupied_view: vec![0; n],
            view: 0,
            view_origin: Vec2::new(f64::NAN, f64::NAN),
            view_start: f64::NAN,
            min: limits.logodds_min,
            max: limits.logodds_max,
            recent: super::triangulate::Recent::default(),
            arc: Vec::with_capacity(4 * (cfg.width + cfg.height)),
        })
    }

    /// Forget everything: every cell unknown, no viewpoint.
    pub(super) fn clear(&mut self) {
        self.logodds.fill(self.prior);
        self.free_view.fill(0);
        self.occupied_view.fill(0);
        self.view = 0;
        self.recent = super::triangulate::Recent::default();
    }

    /// Start a new viewpoint when the sensor at `origin` (m) has left the current one's cell
    /// or the current one is older than [`BayesUpdate::VIEWPOINT_TIME`] at `time` (s; a
    /// non-finite time only compares positions).
    fn enter_viewpoint(&mut self, origin: Vec2, time: f64, cell: f64) {
        // NaN (no viewpoint yet, or no clock) compares false: a new viewpoint.
        let stayed = (origin - self.view_origin).norm() < cell;
        let young = time - self.view_start < BayesUpdate::VIEWPOINT_TIME && time >= self.view_start;
        let moved = !stayed;
        let aged = time.is_finite() && !young;
        if self.view != 0 && !moved && !aged {
            return;
        }
        self.view = self.view.wrapping_add(1);
        if self.view == 0 {
            // After 65535 viewpoints the stamps would repeat: forget them.
            self.free_view.fill(0);
            self.occupied_view.fill(0);
            self.view = 1;
        }
        self.view_origin = origin;
        self.view_start = time;
    }
}

/// The CV of log-odds `l` on a grid whose known-occupied cells read `occupied_cv` at the
/// clamp `max`: `round(occupied_cv * l / max)` for `l > 0`, else 0.
pub(super) fn cv_of(l: f32, max: f32, occupied_cv: u8) -> u8 {
    if l > 0.0 {
        let v = libm::roundf(f32::from(occupied_cv) * (l / max));
        v.clamp(0.0, f32::from(occupied_cv)) as u8
    } else {
        0
    }
}

/// The probability of log-odds `l`.
pub(super) fn probability_of(l: f64) -> f64 {
    1.0 / (1.0 + libm::exp(-l))
}

impl CertaintyGrid {
    /// The Bayesian update of one reading ([`BayesUpdate`]); `echo` is an echo within the
    /// maximum range, `time` the reading's time (s).
    pub(super) fn update_bayes(
        &mut self,
        b: BayesUpdate,
        origin: Vec2,
        bearing: f64,
        echo: Option<f64>,
        max_range: f64,
        time: f64,
    ) {
        let s = self.cfg.cell_size;
        let half = b.half_angle;
        let clear = b.clear_range.min(max_range);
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
        }) = self.beam(origin, bearing, half, echo, clear)
        else {
            return;
        };
        let width = self.cfg.width;
        let o = self.cfg.origin;
        let occupied_cv = self.cfg.occupied_cv;
        let Some(ev) = self.evidence.as_mut() else {
            return;
        };
        ev.enter_viewpoint(origin, time, s);
        let view = ev.view;
        let (lo, hi) = (ev.min, ev.max);
        ev.arc.clear();
        // Pass 1: free evidence where it applies; the arc's cells are kept for pass 2.
        for iy in y0..=y1 {
            let vy = o.y + (iy as f64 + 0.5) * s - origin.y;
            let row_start = iy * width;
            for ix in x0..=x1 {
                let idx = row_start + ix;
                let vx = o.x + (ix as f64 + 0.5) * s - origin.x;
                let d2 = vx * vx + vy * vy;
                let dot = vx * axis.x + vy * axis.y;
                let gain = if dot >= 0.0 && dot * dot >= cos2 * d2 {
                    let cross = axis.x * vy - axis.y * vx;
                    beam::gain(atan2(cross.abs(), dot), half)
                } else {
                    0.0
                };
                if idx == hit || (gain > 0.0 && d2 >= arc_in2 && d2 <= arc_out2) {
                    let g = if idx == hit {
                        gain.max(beam::gain(0.0, half))
                    } else {
                        gain
                    };
                    ev.arc.push((idx as u32, b.p_detect * g, 0.0));
                    continue;
                }
                let reach = clear * gain;
                let free = idx == own || (gain > 0.0 && d2 < inner2 && d2 <= reach * reach);
                if !free {
                    continue;
                }
                let (Some(l), Some(stamp)) = (ev.logodds.get_mut(idx), ev.free_view.get_mut(idx))
                else {
                    continue;
                };
                if *stamp == view {
                    continue;
                }
                *stamp = view;
                // The sensor's own cell: nothing is there (the robot stands in it).
                let g = if idx == own { 1.0 } else { gain };
                let delta = libm::log(1.0 - b.p_detect * g) as f32;
                *l = (*l + delta).clamp(lo, hi);
                if let Some(c) = self.cells.get_mut(idx) {
                    *c = cv_of(*l, hi, occupied_cv);
                }
            }
        }
        if ev.arc.is_empty() {
            return;
        }
        // Pass 2: the arc. The echo came from arc cell `i` with the chance `q_i`, its share
        // of `a_j p_j` over the arc and the chance `p_false` that it came from none; the
        // cell is then occupied, else it keeps its probability: `p_i' = q_i + (1 - q_i) p_i`.
        let logodds = &ev.logodds;
        let prior = ev.prior;
        let p_of = |idx: u32| {
            probability_of(f64::from(
                logodds.get(idx as usize).copied().unwrap_or(prior),
            ))
        };
        let total = ev.arc.iter().map(|&(idx, a, _)| a * p_of(idx)).sum::<f64>() + b.p_false;
        for (idx, a, delta) in ev.arc.iter_mut() {
            let p = p_of(*idx);
            let q = *a * p / total;
            let after = q + (1.0 - q) * p;
            *delta = libm::log(after / (1.0 - after)) - libm::log(p / (1.0 - p));
        }
        for &(idx, _, delta) in &ev.arc {
            let idx = idx as usize;
            let (Some(l), Some(stamp)) = (ev.logodds.get_mut(idx), ev.occupied_view.get_mut(idx))
            else {
                continue;
            };
            if *stamp == view {
                continue;
            }
            *stamp = view;
            *l = (*l + delta as f32).clamp(lo, hi);
            if let Some(c) = self.cells.get_mut(idx) {
                *c = cv_of(*l, hi, occupied_cv);
            }
        }
    }
}
