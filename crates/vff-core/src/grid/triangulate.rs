//! Points where the arcs meet: triangulation of point-like reflectors from recent echoes
//! taken from different places (Wijk & Christensen 2000), a feature of the Bayesian update
//! ([`super::Triangulation`]).

use super::bayes::cv_of;
use super::{CertaintyGrid, Triangulation};
use crate::math::{Vec2, angle_diff, atan2, sqrt};

/// Echoes kept for triangulation.
pub(super) const WINDOW: usize = 24;

/// One echo: where it was heard from, along which axis, at which range, when.
#[derive(Debug, Clone, Copy)]
pub(super) struct Echo {
    origin: Vec2,
    bearing: f64,
    range: f64,
    time: f64,
}

/// The recent echoes, oldest overwritten first.
#[derive(Debug, Clone)]
pub(super) struct Recent {
    echoes: [Option<Echo>; WINDOW],
    next: usize,
}

impl Default for Recent {
    fn default() -> Self {
        Self {
            echoes: [None; WINDOW],
            next: 0,
        }
    }
}

/// The points where the circles of radius `ra` about `a` and `rb` about `b` meet.
fn circle_intersections(a: Vec2, ra: f64, b: Vec2, rb: f64) -> [Option<Vec2>; 2] {
    let d = b - a;
    let dist = d.norm();
    if dist.is_nan() || dist <= 1e-9 || dist > ra + rb || dist < (ra - rb).abs() {
        return [None, None];
    }
    let x = (ra * ra - rb * rb + dist * dist) / (2.0 * dist);
    let h2 = ra * ra - x * x;
    let h = if h2 > 0.0 { sqrt(h2) } else { 0.0 };
    let u = d / dist;
    let n = Vec2::new(-u.y, u.x);
    let m = a + u * x;
    [Some(m + n * h), Some(m - n * h)]
}

impl CertaintyGrid {
    /// Triangulate the echo at `range` (m) from `origin` along `bearing` (rad) at `time` (s)
    /// with the recent echoes ([`Triangulation`]), then keep it for the next ones.
    pub(super) fn triangulate(
        &mut self,
        t: Triangulation,
        origin: Vec2,
        bearing: f64,
        range: f64,
        time: f64,
        half_angle: f64,
    ) {
        let Triangulation {
            baseline,
            max_age,
            confirm,
            boost,
        } = t;
        let s = self.cfg.cell_size;
        let occupied_cv = self.cfg.occupied_cv;
        let Some(ev) = self.evidence.as_mut() else {
            return;
        };
        // At most two points per kept echo: on the stack, no allocation.
        let mut points = [Vec2::zeros(); 2 * WINDOW];
        let mut n = 0;
        for e in ev.recent.echoes.iter().flatten() {
            let fresh = time - e.time <= max_age;
            if !fresh || (e.origin - origin).norm() < baseline {
                continue;
            }
            for p in circle_intersections(origin, range, e.origin, e.range)
                .into_iter()
                .flatten()
            {
                let to_new = p - origin;
                let to_old = p - e.origin;
                let in_new = angle_diff(atan2(to_new.y, to_new.x), bearing).abs() <= half_angle;
                let in_old = angle_diff(atan2(to_old.y, to_old.x), e.bearing).abs() <= half_angle;
                if in_new && in_old && n < points.len() {
                    points[n] = p;
                    n += 1;
                }
            }
        }
        let tol2 = (1.5 * s) * (1.5 * s);
        let mut done = [false; 2 * WINDOW];
        for i in 0..n {
            if done[i] {
                continue;
            }
            let mut sum = points[i];
            let mut count = 1;
            for j in (i + 1)..n {
                let d = points[j] - points[i];
                if d.x * d.x + d.y * d.y <= tol2 {
                    sum += points[j];
                    count += 1;
                    done[j] = true;
                }
            }
            if count < usize::from(confirm) {
                continue;
            }
            let centre = sum / count as f64;
            let fx = (centre.x - self.cfg.origin.x) / s;
            let fy = (centre.y - self.cfg.origin.y) / s;
            if fx.is_nan() || fy.is_nan() || fx < 0.0 || fy < 0.0 {
                continue;
            }
            let (ix, iy) = (fx as usize, fy as usize);
            if ix >= self.cfg.width || iy >= self.cfg.height {
                continue;
            }
            let idx = iy * self.cfg.width + ix;
            if let Some(l) = ev.logodds.get_mut(idx) {
                *l = (*l + boost).clamp(ev.min, ev.max);
                if let Some(c) = self.cells.get_mut(idx) {
                    *c = cv_of(*l, ev.max, occupied_cv);
                }
            }
        }
        ev.recent.echoes[ev.recent.next] = Some(Echo {
            origin,
            bearing,
            range,
            time,
        });
        ev.recent.next = (ev.recent.next + 1) % WINDOW;
    }
}
