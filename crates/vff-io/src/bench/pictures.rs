//! The benchmark's pictures, as SVG text: `outcomes.svg` (the outcome rates of every suite
//! and configuration side by side, with their 95 % intervals) and a contact sheet per suite
//! and configuration (every world small, with the robot's final map over the true obstacles
//! and the path driven, coloured by outcome).

use core::fmt::Write as _;

use vff_core::Vec2;
use vff_core::grid::CertaintyGrid;
use vff_core::world::{Geometry, World};

use super::report::OUTCOMES;
use super::{Row, SuiteWorld, Summary};

/// The colour of each outcome (and of `error`).
pub fn outcome_colour(outcome: &str) -> &'static str {
    match outcome {
        "reached" => "#2a9d5c",
        "collided" => "#d1342f",
        "timeout" => "#e8a33d",
        "stuck" => "#7a7a7a",
        _ => "#8e44ad",
    }
}

const OBSTACLE: &str = "#283a5c";

/// The colour of the robot's final map on the contact sheets (its opacity grows with the CV).
pub const MAP_COLOUR: &str = "#c026d3";

/// The shades of the final map on the contact sheets: CVs are binned into this many levels.
pub const MAP_SHADES: u8 = 4;

/// A row of cells of one CV in a [`FinalMap`]: `len` cells from column `ix` in row `iy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRun {
    /// The first column.
    pub ix: u32,
    /// The row (0 at the lowest y).
    pub iy: u32,
    /// Number of cells, `>= 1`.
    pub len: u32,
    /// Their CV, `>= 1`.
    pub cv: u8,
}

/// A run's final certainty grid, kept small for the contact sheets: the grid's geometry and
/// its marked cells (CV > 0) as runs of equal CV along each row (an empty map is a few
/// bytes).
#[derive(Debug, Clone, PartialEq)]
pub struct FinalMap {
    /// World position of the lower-left corner of cell `(0, 0)`, m.
    pub origin: Vec2,
    /// Side of a cell, m.
    pub cell_size: f64,
    /// The grid's largest CV.
    pub cv_max: u8,
    /// The marked cells, row by row from the lowest, left to right.
    pub runs: Vec<CellRun>,
}

impl FinalMap {
    /// The marked cells of `grid`.
    pub fn of_grid(grid: &CertaintyGrid) -> Self {
        let w = grid.width().max(1);
        let mut runs = Vec::new();
        for (iy, row) in grid.cells().chunks(w).enumerate() {
            let mut ix = 0;
            while ix < row.len() {
                let cv = row[ix];
                let start = ix;
                while ix < row.len() && row[ix] == cv {
                    ix += 1;
                }
                if cv > 0 {
                    runs.push(CellRun {
                        ix: start as u32,
                        iy: iy as u32,
                        len: (ix - start) as u32,
                        cv,
                    });
                }
            }
        }
        runs.shrink_to_fit();
        Self {
            origin: grid.origin(),
            cell_size: grid.cell_size(),
            cv_max: grid.cv_max(),
            runs,
        }
    }

    /// Number of marked cells.
    pub fn marked_cells(&self) -> usize {
        self.runs.iter().map(|r| r.len as usize).sum()
    }

    /// The shade (`1..=MAP_SHADES`) of `cv`.
    fn shade(&self, cv: u8) -> u8 {
        let max = u32::from(self.cv_max.max(1));
        let level = (u32::from(cv.min(self.cv_max)) * u32::from(MAP_SHADES)).div_ceil(max);
        level.clamp(1, u32::from(MAP_SHADES)) as u8
    }

    /// The map inside the box `[min, max]` (m) as SVG paths, one per shade, each cell run
    /// (adjacent runs of one shade merged) a rectangle; `px` maps metres to the picture.
    fn svg(&self, svg: &mut String, min: Vec2, max: Vec2, px: &impl Fn(Vec2) -> (f64, f64)) {
        let s = self.cell_size;
        for level in 1..=MAP_SHADES {
            let mut d = String::new();
            let mut k = 0;
            while k < self.runs.len() {
                let r = self.runs[k];
                k += 1;
                if self.shade(r.cv) != level {
                    continue;
                }
                let mut end = r.ix + r.len;
                while let Some(n) = self.runs.get(k) {
                    if n.iy != r.iy || n.ix != end || self.shade(n.cv) != level {
                        break;
                    }
                    end += n.len;
                    k += 1;
                }
                let lo = self.origin + Vec2::new(f64::from(r.ix) * s, f64::from(r.iy) * s);
                let hi = self.origin + Vec2::new(f64::from(end) * s, f64::from(r.iy + 1) * s);
                let (lo, hi) = (lo.sup(&min), hi.inf(&max));
                if lo.x >= hi.x || lo.y >= hi.y {
                    continue;
                }
                let (a, b) = (px(lo), px(hi));
                let _ = write!(
                    d,
                    "M{:.1} {:.1}H{:.1}V{:.1}H{:.1}Z",
                    a.0, b.1, b.0, a.1, a.0
                );
            }
            if !d.is_empty() {
                let _ = write!(
                    svg,
                    r#"<path d="{d}" fill="{MAP_COLOUR}" fill-opacity="{:.2}"/>"#,
                    0.15 + 0.7 * f64::from(level) / f64::from(MAP_SHADES)
                );
            }
        }
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn legend(svg: &mut String, x: f64, y: f64) {
    let mut x = x;
    for o in OUTCOMES {
        let _ = write!(
            svg,
            r#"<rect x="{x:.1}" y="{:.1}" width="12" height="12" fill="{}"/><text x="{:.1}" y="{:.1}" font-size="13">{o}</text>"#,
            y - 10.0,
            outcome_colour(o),
            x + 16.0,
            y
        );
        x += 24.0 + 8.0 * o.len() as f64;
    }
}

/// `outcomes.svg`: for each suite a group of configurations, for each configuration the
/// four outcome rates as bars with their 95 % Wilson intervals as whiskers.
pub fn outcomes_svg(summaries: &[Summary]) -> String {
    let bar = 14.0;
    let gap = 10.0;
    let group = 4.0 * bar + gap;
    let suite_gap = 30.0;
    let (left, top, plot_h, bottom) = (60.0, 60.0, 260.0, 150.0);
    let mut x = left + 10.0;
    let mut bars = String::new();
    let mut labels = String::new();
    let mut last_suite = "";
    let mut suite_start = x;
    let mut suite_labels = String::new();
    let flush_suite = |labels: &mut String, name: &str, from: f64, to: f64| {
        if !name.is_empty() {
            let _ = write!(
                labels,
                r##"<text x="{:.1}" y="{:.1}" font-size="15" font-weight="bold" text-anchor="middle">{}</text><line x1="{from:.1}" x2="{to:.1}" y1="{:.1}" y2="{:.1}" stroke="#999"/>"##,
                0.5 * (from + to),
                top + plot_h + bottom - 8.0,
                esc(name),
                top + plot_h + bottom - 26.0,
                top + plot_h + bottom - 26.0
            );
        }
    };
    for s in summaries {
        if s.suite != last_suite {
            if !last_suite.is_empty() {
                flush_suite(&mut suite_labels, last_suite, suite_start, x - gap);
                x += suite_gap;
            }
            last_suite = s.suite;
            suite_start = x;
        }
        for (k, o) in OUTCOMES.iter().enumerate() {
            let r = match *o {
                "reached" => &s.reached,
                "collided" => &s.collided,
                "timeout" => &s.timeout,
                _ => &s.stuck,
            };
            let bx = x + k as f64 * bar;
            let rate = if r.rate.is_finite() { r.rate } else { 0.0 };
            let h = rate * plot_h;
            let _ = write!(
                bars,
                r#"<rect x="{bx:.1}" y="{:.1}" width="{:.1}" height="{h:.1}" fill="{}"><title>{} {}: {:.2} [{:.2}, {:.2}] of {}</title></rect>"#,
                top + plot_h - h,
                bar - 2.0,
                outcome_colour(o),
                esc(&s.configuration),
                o,
                r.rate,
                r.low,
                r.high,
                r.runs
            );
            if r.low.is_finite() {
                let cx = bx + 0.5 * (bar - 2.0);
                let (y0, y1) = (top + plot_h * (1.0 - r.low), top + plot_h * (1.0 - r.high));
                let _ = write!(
                    bars,
                    r#"<path d="M{cx:.1} {y0:.1}V{y1:.1}M{:.1} {y0:.1}h6M{:.1} {y1:.1}h6" stroke="black" stroke-width="1"/>"#,
                    cx - 3.0,
                    cx - 3.0
                );
            }
        }
        let cx = x + 2.0 * bar;
        let _ = write!(
            labels,
            r#"<text transform="translate({cx:.1},{:.1}) rotate(35)" font-size="12">{}</text>"#,
            top + plot_h + 14.0,
            esc(&s.configuration)
        );
        x += group;
    }
    flush_suite(&mut suite_labels, last_suite, suite_start, x - gap);
    let width = (x + 40.0).max(720.0);
    let height = top + plot_h + bottom;
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/><text x="{left}" y="22" font-size="17">Outcome rates per suite and configuration (whiskers: 95 % Wilson intervals)</text>"#
    );
    legend(&mut svg, left, 46.0);
    for k in 0..=4 {
        let f = f64::from(k) / 4.0;
        let y = top + plot_h * (1.0 - f);
        let _ = write!(
            svg,
            r##"<line x1="{left}" x2="{:.1}" y1="{y:.1}" y2="{y:.1}" stroke="#e4e4e4"/><text x="{:.1}" y="{:.1}" font-size="12" text-anchor="end">{f:.2}</text>"##,
            width - 20.0,
            left - 6.0,
            y + 4.0
        );
    }
    svg.push_str(&bars);
    svg.push_str(&labels);
    svg.push_str(&suite_labels);
    svg.push_str("</svg>\n");
    svg
}

/// The box a panel shows: the world's obstacles, the start, the goal and the path.
fn extent(world: &World, start: Vec2, goal: Vec2, rows: &[&Row]) -> (Vec2, Vec2) {
    let mut min = start.inf(&goal);
    let mut max = start.sup(&goal);
    if let Some(b) = world.bounds() {
        min = min.inf(&b.min);
        max = max.sup(&b.max);
    }
    for r in rows {
        for p in &r.path {
            let p = Vec2::new(f64::from(p[0]), f64::from(p[1]));
            if p.x.is_finite() && p.y.is_finite() {
                min = min.inf(&p);
                max = max.sup(&p);
            }
        }
    }
    let pad = Vec2::new(0.3, 0.3);
    (min - pad, max + pad)
}

/// A contact sheet of `rows` (one suite, one configuration): each world in a small panel
/// with its obstacles, the final map of its first run over them (cells with CV > 0, more
/// opaque for a higher CV), its start, goal (the success circle) and the paths of its runs
/// coloured by outcome. `worlds` are the suite worlds the rows came from.
pub fn contact_sheet(title: &str, worlds: &[&SuiteWorld], rows: &[&Row]) -> String {
    let panel_w = 150.0;
    let cols = (worlds.len() as f64).sqrt().ceil().clamp(1.0, 15.0) as usize;
    // One scale for every panel: the largest extent fits.
    let mut panels = Vec::new();
    let mut max_w: f64 = 1e-3;
    let mut max_h: f64 = 1e-3;
    for w in worlds {
        let Ok(setup) = w.scenario.to_setup_with_map(w.map.as_deref()) else {
            continue;
        };
        let mine: Vec<&Row> = rows
            .iter()
            .copied()
            .filter(|r| r.world == w.world)
            .collect();
        let (min, max) = extent(
            &setup.world,
            setup.robot.start.position(),
            setup.target,
            &mine,
        );
        max_w = max_w.max(max.x - min.x);
        max_h = max_h.max(max.y - min.y);
        panels.push((w, setup, mine, min, max));
    }
    let scale = panel_w / max_w;
    let panel_h = (max_h * scale).clamp(60.0, 600.0);
    let scale = scale.min(panel_h / max_h);
    let (label_h, pad, top) = (16.0, 8.0, 56.0);
    let cell_w = panel_w + pad;
    let cell_h = panel_h + label_h + pad;
    let n_rows = panels.len().div_ceil(cols).max(1);
    let width = 2.0 * pad + cell_w * cols as f64;
    let height = top + cell_h * n_rows as f64 + pad;
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/><text x="{pad}" y="22" font-size="16">{}</text>"#,
        esc(title)
    );
    legend(&mut svg, pad, 44.0);
    let x = pad
        + 24.0
        + OUTCOMES
            .iter()
            .map(|o| 24.0 + 8.0 * o.len() as f64)
            .sum::<f64>();
    for k in 1..=MAP_SHADES {
        let _ = write!(
            svg,
            r#"<rect x="{:.1}" y="34" width="6" height="12" fill="{MAP_COLOUR}" fill-opacity="{:.2}"/>"#,
            x + 6.0 * f64::from(k - 1),
            0.15 + 0.7 * f64::from(k) / f64::from(MAP_SHADES)
        );
    }
    let _ = write!(
        svg,
        r#"<text x="{:.1}" y="44" font-size="13">final map by CV</text>"#,
        x + 6.0 * f64::from(MAP_SHADES) + 4.0
    );
    for (i, (w, setup, mine, min, max)) in panels.iter().enumerate() {
        let ox = pad + cell_w * (i % cols) as f64;
        let oy = top + cell_h * (i / cols) as f64;
        // Centre the world in its panel; y up.
        let cx = ox + 0.5 * (panel_w - (max.x - min.x) * scale);
        let cy = oy + label_h + 0.5 * (panel_h + (max.y - min.y) * scale);
        let px = |p: Vec2| (cx + (p.x - min.x) * scale, cy - (p.y - min.y) * scale);
        let outcome = mine.first().map_or("error", |r| r.outcome);
        let _ = write!(
            svg,
            r##"<rect x="{ox:.1}" y="{:.1}" width="{panel_w:.1}" height="{panel_h:.1}" fill="none" stroke="#ccc"/><text x="{:.1}" y="{:.1}" font-size="11" fill="{}">{} {}</text>"##,
            oy + label_h,
            ox + 2.0,
            oy + 12.0,
            outcome_colour(outcome),
            esc(&w.world),
            outcome
        );
        for o in setup.world.obstacles() {
            let d = o.pose_at(0.0);
            for s in o.shapes() {
                draw_shape(&mut svg, s.geometry(), Vec2::new(d.x, d.y), scale, &px);
            }
        }
        if let Some(map) = mine.first().and_then(|r| r.map.as_ref()) {
            map.svg(&mut svg, *min, *max, &px);
        }
        let g = px(setup.target);
        let _ = write!(
            svg,
            r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="#c41c1c" stroke-dasharray="3 2"/>"##,
            g.0,
            g.1,
            setup.navigator.controller.goal_tolerance * scale
        );
        let s = px(setup.robot.start.position());
        let _ = write!(
            svg,
            r#"<circle cx="{:.1}" cy="{:.1}" r="2.5" fill="black"/>"#,
            s.0, s.1
        );
        for r in mine {
            if r.path.len() < 2 {
                continue;
            }
            let mut d = String::new();
            for (k, p) in r.path.iter().enumerate() {
                let q = px(Vec2::new(f64::from(p[0]), f64::from(p[1])));
                let _ = write!(d, "{}{:.1} {:.1}", if k == 0 { 'M' } else { 'L' }, q.0, q.1);
            }
            let _ = write!(
                svg,
                r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.6" stroke-opacity="0.85"/>"#,
                outcome_colour(r.outcome)
            );
        }
    }
    svg.push_str("</svg>\n");
    svg
}

fn draw_shape(
    svg: &mut String,
    g: &Geometry,
    off: Vec2,
    scale: f64,
    px: &impl Fn(Vec2) -> (f64, f64),
) {
    let poly = |svg: &mut String, pts: &[Vec2], close: bool| {
        let mut d = String::new();
        for (k, p) in pts.iter().enumerate() {
            let q = px(*p + off);
            let _ = write!(d, "{}{:.1} {:.1}", if k == 0 { 'M' } else { 'L' }, q.0, q.1);
        }
        if close {
            let _ = write!(
                svg,
                r#"<path d="{d}Z" fill="{OBSTACLE}" fill-opacity="0.7"/>"#
            );
        } else {
            let _ = write!(
                svg,
                r#"<path d="{d}" fill="none" stroke="{OBSTACLE}" stroke-width="1.5"/>"#
            );
        }
    };
    match g {
        Geometry::Circle { center, radius } => {
            let c = px(*center + off);
            let _ = write!(
                svg,
                r#"<circle cx="{:.1}" cy="{:.1}" r="{:.2}" fill="{OBSTACLE}"/>"#,
                c.0,
                c.1,
                (radius * scale).max(0.6)
            );
        }
        Geometry::Rectangle {
            center,
            half_extents,
            rotation,
        } => {
            let (s, c) = rotation.sin_cos();
            let ex = Vec2::new(c, s) * half_extents.x;
            let ey = Vec2::new(-s, c) * half_extents.y;
            let pts = [
                *center - ex - ey,
                *center + ex - ey,
                *center + ex + ey,
                *center - ex + ey,
            ];
            poly(svg, &pts, true);
        }
        Geometry::Segment { a, b } => poly(svg, &[*a, *b], false),
        Geometry::Polyline { points, closed } => {
            let mut pts = points.clone();
            if *closed && let Some(&f) = points.first() {
                pts.push(f);
            }
            poly(svg, &pts, false);
        }
        Geometry::ConvexPolygon { points } | Geometry::Polygon { points } => {
            poly(svg, points, true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::{stats::wilson, summary};

    #[test]
    fn the_outcomes_picture_has_a_bar_per_outcome_and_configuration() {
        let mk = |suite: &'static str, cfg: &str| Summary {
            suite,
            configuration: cfg.to_owned(),
            runs: 10,
            errors: 0,
            reached: wilson(6, 10),
            collided: wilson(2, 10),
            timeout: wilson(1, 10),
            stuck: wilson(1, 10),
            as_expected: None,
            mean_score: 0.1,
            mean_score_vmax: 0.3,
            median_time_to_goal: 40.0,
            mean_readings_per_second: 1.2,
            mean_map_precision: 0.8,
            mean_map_recall: 0.6,
            mean_false_blocking: 0.01,
        };
        let svg = outcomes_svg(&[mk("barn", "a"), mk("barn", "b"), mk("tb3", "a")]);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<title>").count(), 12);
        assert!(svg.contains("barn") && svg.contains("tb3"));
        let _ = summary(&[]);
    }
}
