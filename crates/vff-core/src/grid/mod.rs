//! The certainty grid (CMU histogram grid) with the HIMM update.
//!
//! A [`CertaintyGrid`] divides a rectangle of the world into square cells of side
//! [`GridConfig::cell_size`] metres. Each cell holds a *certainty value* (CV), a `u8` in
//! `0..=cv_max`, that counts how often a sonar echo placed an obstacle there.
//!
//! # Layout and conventions
//! - Cell `(ix, iy)` covers the half-open square
//!   `[origin.x + ix*s, origin.x + (ix+1)*s) x [origin.y + iy*s, origin.y + (iy+1)*s)`, where
//!   `s` is the cell size and `origin` the world position of the lower-left corner of cell
//!   `(0, 0)`. `ix` grows with world x, `iy` with world y.
//! - Storage is row-major: the CV of `(ix, iy)` is `cells()[iy * width + ix]`, and row
//!   `iy = 0` is the row with the **lowest** y. This is the order of a `foxglove.Grid`
//!   message (row 0 nearest the grid's pose origin) and of a ROS occupancy grid's `data`; a
//!   ROS map_server PGM image has its top row at the highest y, so image row `k` is grid row
//!   `height - 1 - k` (the row flip happens when a map file is read or written).
//!
//! # HIMM (Borenstein & Koren 1991)
//! Each reading updates only the cells along the sonar's acoustic axis
//! ([`CertaintyGrid::update_ray`]): the cell at the measured range gains
//! [`GridConfig::increment`] (+3 in the paper), every cell the axis crosses in front of it
//! loses [`GridConfig::decrement`] (-1), and values saturate at `0` and `cv_max` (15). The
//! optional [`ConicalUpdate`] spreads the same rule unweighted over the whole beam, the
//! optional [`GridUpdate::Cone`] ([`ConeUpdate`]) weights it by the beam pattern
//! ([`crate::beam`]), [`GridUpdate::Bayes`] ([`BayesUpdate`]) keeps log-odds evidence
//! that tells unknown from free, and the optional [`Decay`] lets old evidence fade with time
//! ([`CertaintyGrid::apply_decay`]).
//!
//! # Files
//! One file per concern: `config` (the parameters and their validation), `ray` (the cells a
//! segment crosses), one file per update rule (`axis`: HIMM along the axis and its
//! unweighted arc; `cone`: the beam-aware cone; `bayes`: log-odds evidence with an unknown
//! state, and `triangulate`, its points where the arcs meet), `truth` (the simulator's
//! oracle) and `decay`.

use alloc::vec;
use alloc::vec::Vec;

use crate::error::ParamError;
use crate::math::{Vec2, floor, sin_cos};

mod axis;
mod bayes;
mod cone;
mod config;
mod decay;
mod ray;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_bayes;
mod triangulate;
mod truth;

pub use config::{
    BayesUpdate, ConeUpdate, ConicalUpdate, Decay, GridConfig, GridSource, GridUpdate,
    Triangulation,
};
pub use ray::{RayCell, RayCells};

/// Largest number of cells a grid may have (`2^26`, 64 MiB of CVs).
pub const MAX_CELLS: usize = 1 << 26;

/// Two crossing parameters closer than this (in cell sizes along the ray) count as one:
/// the ray passes through the cell corner and steps diagonally (see [`RayCells`]).
pub const CORNER_EPS: f64 = 1e-9;

/// A rectangle of cells, half-open: `ix0 <= ix < ix1`, `iy0 <= iy < iy1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CellRect {
    /// First column (inclusive).
    pub ix0: usize,
    /// First row (inclusive).
    pub iy0: usize,
    /// One past the last column (exclusive).
    pub ix1: usize,
    /// One past the last row (exclusive).
    pub iy1: usize,
}

impl CellRect {
    /// Number of columns.
    pub fn width(&self) -> usize {
        self.ix1.saturating_sub(self.ix0)
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.iy1.saturating_sub(self.iy0)
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.width() * self.height()
    }

    /// Whether cell `(ix, iy)` lies in the rectangle.
    pub fn contains(&self, ix: usize, iy: usize) -> bool {
        ix >= self.ix0 && ix < self.ix1 && iy >= self.iy0 && iy < self.iy1
    }
}

/// The geometry of one reading's beam on the grid, shared by the beam-aware update rules
/// (`cone`, `bayes`): the sector's bounding box, the sensor's and the echo's cells, the
/// range arc and the inside, and a cheap `cos^2` test a hair wider than the cone.
#[derive(Debug, Clone, Copy)]
struct Beam {
    /// The acoustic axis, a unit vector.
    axis: Vec2,
    /// `cos^2` of the widened half-angle: a cell centre outside it is outside the cone.
    cos2: f64,
    /// Inclusive column and row ranges of the sector's bounding box.
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
    /// Linear index of the sensor's own cell and of the echo's axis cell (`usize::MAX`:
    /// none).
    own: usize,
    hit: usize,
    /// Squared radii: the arc is `arc_in2 <= d2 <= arc_out2`, the inside `d2 < inner2`.
    arc_in2: f64,
    arc_out2: f64,
    inner2: f64,
}

/// The certainty grid: CVs `0..=cv_max` on a rectangle of square cells (see the module docs
/// for the layout).
#[derive(Debug, Clone)]
pub struct CertaintyGrid {
    cfg: GridConfig,
    cells: Vec<u8>,
    /// `cos^2` of the conical half-angle (0 when there is no conical update).
    cone_cos2: f64,
    last_decay: Option<f64>,
    /// Counts the calls that may have changed a cell.
    revision: u64,
    /// Log-odds evidence ([`GridUpdate::Bayes`], [`GridSource::Truth`]).
    evidence: Option<bayes::Evidence>,
    /// Time of the last reading (s), for [`update_ray`](Self::update_ray).
    last_time: f64,
}

impl CertaintyGrid {
    /// An empty grid (all CVs 0) after validating `cfg`.
    ///
    /// ```
    /// use vff_core::grid::{CertaintyGrid, GridConfig};
    /// let g = CertaintyGrid::new(GridConfig::default()).unwrap();
    /// assert_eq!(g.cells().len(), 200 * 200);
    /// assert!(CertaintyGrid::new(GridConfig { cell_size: 0.0, ..GridConfig::default() }).is_err());
    /// ```
    pub fn new(cfg: GridConfig) -> Result<Self, ParamError> {
        cfg.validate()?;
        let cone_cos2 = match cfg.conical {
            Some(c) => {
                let (_, cos) = sin_cos(c.half_angle);
                cos * cos
            }
            None => 0.0,
        };
        Ok(Self {
            cfg,
            cells: vec![0; cfg.width * cfg.height],
            cone_cos2,
            last_decay: None,
            revision: 0,
            evidence: bayes::Evidence::for_config(&cfg),
            last_time: f64::NAN,
        })
    }

    /// The configuration the grid was built with.
    pub fn config(&self) -> &GridConfig {
        &self.cfg
    }

    /// Number of columns (cells along world x).
    pub fn width(&self) -> usize {
        self.cfg.width
    }

    /// Number of rows (cells along world y).
    pub fn height(&self) -> usize {
        self.cfg.height
    }

    /// Side of a cell, metres.
    pub fn cell_size(&self) -> f64 {
        self.cfg.cell_size
    }

    /// World position of the lower-left corner of cell `(0, 0)`, metres.
    pub fn origin(&self) -> Vec2 {
        self.cfg.origin
    }

    /// Largest certainty value.
    pub fn cv_max(&self) -> u8 {
        self.cfg.cv_max
    }

    /// A number that changes whenever a call may have changed a CV (an update, a decay
    /// step, [`set_cv`](Self::set_cv), [`clear`](Self::clear)): while it stays the same, so
    /// do [`cells`](Self::cells), so an observer compares the cells only when it changed.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// All CVs, row-major, row 0 at the lowest y: index `iy * width + ix`.
    pub fn cells(&self) -> &[u8] {
        &self.cells
    }

    /// The CVs of row `iy` (`width` values, column 0 first); empty when `iy` is outside.
    pub fn row(&self, iy: usize) -> &[u8] {
        if iy >= self.cfg.height {
            return &[];
        }
        let start = iy * self.cfg.width;
        self.cells.get(start..start + self.cfg.width).unwrap_or(&[])
    }

    fn index(&self, ix: usize, iy: usize) -> Option<usize> {
        if ix < self.cfg.width && iy < self.cfg.height {
            Some(iy * self.cfg.width + ix)
        } else {
            None
        }
    }

    /// The cell containing world point `p` (metres), or `None` outside the map or for a
    /// non-finite point.
    pub fn world_to_cell(&self, p: Vec2) -> Option<(usize, usize)> {
        let fx = (p.x - self.cfg.origin.x) / self.cfg.cell_size;
        let fy = (p.y - self.cfg.origin.y) / self.cfg.cell_size;
        // The comparisons are false for NaN.
        if fx >= 0.0 && fx < self.cfg.width as f64 && fy >= 0.0 && fy < self.cfg.height as f64 {
            let ix = (fx as usize).min(self.cfg.width - 1);
            let iy = (fy as usize).min(self.cfg.height - 1);
            Some((ix, iy))
        } else {
            None
        }
    }

    /// Whether world point `p` lies in the map.
    pub fn contains(&self, p: Vec2) -> bool {
        self.world_to_cell(p).is_some()
    }

    /// World position of the centre of cell `(ix, iy)`, metres. Pure geometry: indices
    /// outside the map give the centre of the virtual cell there.
    pub fn cell_center(&self, ix: usize, iy: usize) -> Vec2 {
        let s = self.cfg.cell_size;
        Vec2::new(
            self.cfg.origin.x + (ix as f64 + 0.5) * s,
            self.cfg.origin.y + (iy as f64 + 0.5) * s,
        )
    }

    /// The CV of cell `(ix, iy)`; 0 outside the map.
    pub fn cv(&self, ix: usize, iy: usize) -> u8 {
        self.index(ix, iy)
            .and_then(|i| self.cells.get(i).copied())
            .unwrap_or(0)
    }

    /// Set the CV of cell `(ix, iy)`, clamped to `cv_max`; ignored outside the map.
    pub fn set_cv(&mut self, ix: usize, iy: usize, cv: u8) {
        let v = cv.min(self.cfg.cv_max);
        self.revision += 1;
        let Some(i) = self.index(ix, iy) else {
            return;
        };
        if let Some(c) = self.cells.get_mut(i) {
            *c = v;
        }
        // The evidence follows: the log-odds whose CV is `v`.
        let occupied_cv = self.cfg.occupied_cv;
        if let Some(ev) = self.evidence.as_mut()
            && let Some(l) = ev.logodds.get_mut(i)
        {
            *l = if v == 0 {
                ev.prior.min(0.0)
            } else {
                ev.max * f32::from(v.min(occupied_cv)) / f32::from(occupied_cv)
            };
        }
    }

    /// Set every CV to 0 (the decay clock is kept).
    pub fn clear(&mut self) {
        self.revision += 1;
        self.cells.fill(0);
        if let Some(ev) = self.evidence.as_mut() {
            ev.clear();
        }
    }

    /// The log-odds that each cell is occupied, row-major like [`cells`](Self::cells); an
    /// unknown cell holds the prior's ([`prior_logodds`](Self::prior_logodds)). `None` unless
    /// the grid keeps evidence ([`GridUpdate::Bayes`] or [`GridSource::Truth`]).
    pub fn logodds(&self) -> Option<&[f32]> {
        self.evidence.as_ref().map(|e| e.logodds.as_slice())
    }

    /// The log-odds of a cell no reading has reached (the prior's); `None` without evidence.
    pub fn prior_logodds(&self) -> Option<f32> {
        self.evidence.as_ref().map(|e| e.prior)
    }

    /// The probability that cell `(ix, iy)` is occupied (the prior when unknown); `None`
    /// outside the map or without evidence (see [`logodds`](Self::logodds)).
    pub fn probability(&self, ix: usize, iy: usize) -> Option<f64> {
        let i = self.index(ix, iy)?;
        let l = self.evidence.as_ref()?.logodds.get(i)?;
        Some(bayes::probability_of(f64::from(*l)))
    }

    /// Whether no reading has said anything about cell `(ix, iy)` yet (its log-odds are
    /// exactly the prior's); `None` outside the map or without evidence: the axis and cone
    /// updates cannot tell unknown from free.
    pub fn is_unknown(&self, ix: usize, iy: usize) -> Option<bool> {
        let i = self.index(ix, iy)?;
        let ev = self.evidence.as_ref()?;
        Some(*ev.logodds.get(i)? == ev.prior)
    }

    /// Number of unknown cells (see [`is_unknown`](Self::is_unknown)); `None` without
    /// evidence.
    pub fn unknown_count(&self) -> Option<usize> {
        let ev = self.evidence.as_ref()?;
        Some(ev.logodds.iter().filter(|&&l| l == ev.prior).count())
    }

    /// Number of cells with a CV above 0.
    pub fn occupied_count(&self) -> usize {
        self.cells.iter().filter(|&&c| c > 0).count()
    }

    /// The `window x window` cells centred on the cell containing `center` (metres), clipped
    /// to the map; `None` when the window lies fully outside, `window` is 0 or `center` is not
    /// finite. The centre cell itself may lie outside the map. For an even `window` the extra
    /// column and row are on the low side.
    pub fn window_bounds(&self, center: Vec2, window: usize) -> Option<CellRect> {
        if window == 0 {
            return None;
        }
        let gx = floor((center.x - self.cfg.origin.x) / self.cfg.cell_size);
        let gy = floor((center.y - self.cfg.origin.y) / self.cfg.cell_size);
        if !gx.is_finite() || !gy.is_finite() {
            return None;
        }
        let half = (window / 2) as f64;
        let span = (window - 1) as f64;
        let clip = |g: f64, n: usize| -> Option<(usize, usize)> {
            let lo = (g - half).max(0.0);
            let hi = (g - half + span).min((n - 1) as f64);
            if lo > hi {
                None
            } else {
                Some((lo as usize, hi as usize + 1))
            }
        };
        let (ix0, ix1) = clip(gx, self.cfg.width)?;
        let (iy0, iy1) = clip(gy, self.cfg.height)?;
        Some(CellRect { ix0, iy0, ix1, iy1 })
    }

    fn raise(&mut self, ix: usize, iy: usize) {
        let (inc, max) = (self.cfg.increment, self.cfg.cv_max);
        if let Some(c) = self.index(ix, iy).and_then(|i| self.cells.get_mut(i)) {
            *c = c.saturating_add(inc).min(max);
        }
    }

    fn lower(&mut self, ix: usize, iy: usize) {
        let dec = self.cfg.decrement;
        if let Some(c) = self.index(ix, iy).and_then(|i| self.cells.get_mut(i)) {
            *c = c.saturating_sub(dec);
        }
    }

    /// Apply one sonar reading taken at `origin` (metres, the sensor's world position) along
    /// `bearing` (radians, world frame, the acoustic axis).
    ///
    /// - `range = Some(r)` with `0 <= r <= max_range`: an echo at `r` metres. Every cell the
    ///   axis crosses from the sensor's cell up to, not including, the cell containing the
    ///   point at `r` loses `decrement`; that cell gains `increment`. The sensor's own cell is
    ///   decremented like any other crossed cell (the beam leaves through it, so nothing is
    ///   there) unless the echo lies in it.
    /// - `range = None` (no echo), or `Some(r)` with `r > max_range` (also `+inf`): nothing
    ///   within reach, so the cells crossed up to `max_range`, including the cell containing
    ///   the point at `max_range`, only lose `decrement`.
    /// - Values saturate at `0` and `cv_max`; cells outside the map are ignored; a reading
    ///   with a NaN or negative range, a non-finite origin or bearing, or a `max_range` that
    ///   is not finite and `> 0` changes nothing.
    ///
    /// With [`GridConfig::conical`] set the same rule covers the whole beam (see
    /// [`ConicalUpdate`]); with [`GridUpdate::Cone`] the beam-aware rule of [`ConeUpdate`]
    /// applies. No allocation.
    pub fn update_ray(&mut self, origin: Vec2, bearing: f64, range: Option<f64>, max_range: f64) {
        self.update_reading(origin, bearing, range, max_range, self.last_time);
    }

    /// [`update_ray`](Self::update_ray) for a reading taken at `time` (s): the Bayesian
    /// update tells viewpoints apart by time as well as by place ([`BayesUpdate`]). A
    /// non-finite time compares places only.
    pub fn update_reading(
        &mut self,
        origin: Vec2,
        bearing: f64,
        range: Option<f64>,
        max_range: f64,
        time: f64,
    ) {
        if time.is_finite() {
            self.last_time = time;
        }
        if !(max_range.is_finite() && max_range > 0.0) {
            return;
        }
        if !(origin.x.is_finite() && origin.y.is_finite() && bearing.is_finite()) {
            return;
        }
        let echo = match range {
            Some(r) if r.is_nan() || r < 0.0 => return,
            Some(r) if r <= max_range => Some(r),
            _ => None,
        };
        if matches!(self.cfg.source, GridSource::Truth { .. }) {
            // The oracle writes the truth instead (`write_truth`).
            return;
        }
        self.revision += 1;
        match (self.cfg.update, self.cfg.conical) {
            (GridUpdate::Bayes(b), _) => {
                self.update_bayes(b, origin, bearing, echo, max_range, time);
                if let (Some(r), Some(t)) = (echo, b.triangulation) {
                    self.triangulate(t, origin, bearing, r, time, b.half_angle);
                }
            }
            (GridUpdate::Cone(cone), _) => {
                self.update_cone_weighted(cone, origin, bearing, echo, max_range);
            }
            (GridUpdate::Axis, Some(_)) => self.update_cone(origin, bearing, echo, max_range),
            (GridUpdate::Axis, None) => self.update_axis(origin, bearing, echo, max_range),
        }
    }

    /// The beam of a reading from `origin` along `bearing` with half-angle `half` (rad), an
    /// echo within range or none, the sector reaching to the echo's arc or to `no_echo`
    /// metres; `None` when the sector misses the map.
    fn beam(
        &self,
        origin: Vec2,
        bearing: f64,
        half: f64,
        echo: Option<f64>,
        no_echo: f64,
    ) -> Option<Beam> {
        let half_cell = 0.5 * self.cfg.cell_size;
        let (sin_b, cos_b) = sin_cos(bearing);
        let axis = Vec2::new(cos_b, sin_b);
        let wide = (half * (1.0 + 1e-9)).min(core::f64::consts::FRAC_PI_2);
        let (_, cos_wide) = sin_cos(wide);
        let cos2 = cos_wide * cos_wide;
        let reach = match echo {
            Some(r) => r + half_cell,
            None => no_echo,
        };
        let (x0, x1, y0, y1) = self.sector_box(origin, bearing, wide, cos2, reach)?;
        let width = self.cfg.width;
        let linear = |c: Option<(usize, usize)>| c.map_or(usize::MAX, |(ix, iy)| iy * width + ix);
        let (arc_in2, arc_out2, inner2) = match echo {
            Some(r) => {
                let inner = r - half_cell;
                let inner2 = if inner > 0.0 { inner * inner } else { 0.0 };
                (inner2, (r + half_cell) * (r + half_cell), inner2)
            }
            None => (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY),
        };
        Some(Beam {
            axis,
            cos2,
            x0,
            x1,
            y0,
            y1,
            own: linear(self.world_to_cell(origin)),
            hit: linear(echo.and_then(|r| self.world_to_cell(origin + axis * r))),
            arc_in2,
            arc_out2,
            inner2,
        })
    }

    /// The cells of the bounding box of the sector from `origin` about `bearing` with
    /// half-angle `half_angle` (whose `cos^2` is `cos2`) out to `reach` metres, clipped to the
    /// map: inclusive column and row ranges `(x0, x1, y0, y1)`, or `None` when it misses the
    /// map. The box holds the apex, the two edge end points and every axis-aligned extreme
    /// point of the arc that lies inside the cone.
    fn sector_box(
        &self,
        origin: Vec2,
        bearing: f64,
        half_angle: f64,
        cos2: f64,
        reach: f64,
    ) -> Option<(usize, usize, usize, usize)> {
        let s = self.cfg.cell_size;
        let (lo, hi) = sector_extent(origin, bearing, half_angle, cos2, reach);
        let o = self.cfg.origin;
        let clip = |lo: f64, hi: f64, org: f64, n: usize| -> Option<(usize, usize)> {
            let i0 = floor((lo - org) / s).max(0.0);
            let i1 = floor((hi - org) / s).min((n - 1) as f64);
            if i0 <= i1 {
                Some((i0 as usize, i1 as usize))
            } else {
                None
            }
        };
        let (x0, x1) = clip(lo.x, hi.x, o.x, self.cfg.width)?;
        let (y0, y1) = clip(lo.y, hi.y, o.y, self.cfg.height)?;
        Some((x0, x1, y0, y1))
    }
}

/// The axis-aligned box (lower-left, upper-right corners, m) of the sector from `origin`
/// about `bearing` with half-angle `half_angle` (whose `cos^2` is `cos2`) out to `reach`
/// metres: the apex, the two edge end points and every axis-aligned extreme point of the arc
/// that lies inside the cone (a hair wide, so a box never misses a cell at the edge).
pub(crate) fn sector_extent(
    origin: Vec2,
    bearing: f64,
    half_angle: f64,
    cos2: f64,
    reach: f64,
) -> (Vec2, Vec2) {
    let (sin_b, cos_b) = sin_cos(bearing);
    let axis = Vec2::new(cos_b, sin_b);
    let mut lo = origin;
    let mut hi = origin;
    let mut grow = |p: Vec2| {
        lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
    };
    for edge in [bearing - half_angle, bearing + half_angle] {
        let (se, ce) = sin_cos(edge);
        grow(origin + Vec2::new(ce, se) * reach);
    }
    for e in [
        Vec2::new(1.0, 0.0),
        Vec2::new(0.0, 1.0),
        Vec2::new(-1.0, 0.0),
        Vec2::new(0.0, -1.0),
    ] {
        let c = axis.dot(&e);
        if c >= 0.0 && c * c >= cos2 - 1e-12 {
            grow(origin + e * reach);
        }
    }
    (lo, hi)
}
