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
//! ([`crate::beam`]), and the optional [`Decay`] lets old evidence fade with time
//! ([`CertaintyGrid::apply_decay`]).

use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::FRAC_PI_2;

use crate::beam;
use crate::error::{ParamError, positive};
use crate::math::{Vec2, atan2, floor, sin_cos};

/// Largest number of cells a grid may have (`2^26`, 64 MiB of CVs).
pub const MAX_CELLS: usize = 1 << 26;

/// Two crossing parameters closer than this (in cell sizes along the ray) count as one:
/// the ray passes through the cell corner and steps diagonally (see [`RayCells`]).
pub const CORNER_EPS: f64 = 1e-9;

/// Beam-wide ("conical") variant of the HIMM update.
///
/// When [`GridConfig::conical`] is set, [`CertaintyGrid::update_ray`] treats a reading as a
/// cone of half-angle `half_angle` about the bearing instead of a single ray. Each cell is
/// classified by its centre (angle to the axis at most `half_angle`, distance `d` to the
/// sensor) and touched at most once per reading:
/// - echo at `r`: cells in the cone with `|d - r| <= cell_size / 2` (the range arc) gain the
///   increment; cells in the cone with `d < r - cell_size / 2` lose the decrement;
/// - no echo: cells in the cone with `d <= max_range` lose the decrement.
///
/// The cell containing the axis point at `r` always counts as on the arc and the sensor's
/// own cell as inside (its centre may lie behind the sensor), so even a cone narrower than a
/// cell marks the echo. Only the cells of the sector's bounding box are visited; no
/// allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConicalUpdate {
    /// Half of the beam's opening angle, radians, in `(0, pi/2]`. The SRF-08's beam is about
    /// 55 degrees wide, hence the default of 27.5 degrees.
    pub half_angle: f64,
}

impl Default for ConicalUpdate {
    fn default() -> Self {
        Self {
            half_angle: 27.5_f64.to_radians(),
        }
    }
}

/// How a reading updates the grid (`grid.update` in a scenario or the robot config).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum GridUpdate {
    /// `"axis"`: HIMM along the acoustic axis (the paper), or with [`GridConfig::conical`]
    /// set the unweighted arc of [`ConicalUpdate`].
    #[default]
    Axis,
    /// `"cone"`: the beam-aware update of [`ConeUpdate`]; excludes [`GridConfig::conical`].
    Cone(ConeUpdate),
}

/// Beam-aware ("cone") update, in the spirit of Moravec & Elfes (1985): a reading at range
/// `r` says "something on the arc at `r`, somewhere in the cone" and "free space before `r`
/// in the whole cone, as far as a reflector would have answered".
///
/// Each cell is classified by its centre, at angle `theta` from the axis and distance `d`
/// from the sensor, with the beam's two-way gain `g = beam::gain(theta, half_angle)` (in the
/// cone iff `g > 0`) and the detection range `D = beam::detection_range(theta, half_angle,
/// max_range, 1.0)` (`max_range` on the axis, half of it at the -6 dB edge); each cell is
/// touched at most once per reading:
/// - echo at `r`, on the arc (`|d - r| <= cell_size / 2`): the cell holding the axis point at
///   `r` gains the full increment; any other arc cell gains `round(increment * g^2)` (3 near
///   the axis, 1 at the edge with HIMM's +3), but only if its CV is above 0 before the
///   reading: an echo is most likely from where evidence already is, so new evidence goes
///   on the axis (HIMM's assumption) and the arc does not smear a post across the beam;
/// - echo at `r`, inside (`d < r - cell_size / 2` and `d <= D`): lose the decrement; beyond
///   `D` nothing would have answered at that angle, so the cell is not known to be free;
/// - no echo: cells in the cone with `d <= D` lose the decrement.
///
/// The sensor's own cell counts as inside (its centre may lie behind the sensor) unless it
/// holds the echo. Only the cells of the sector's bounding box are visited; no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeUpdate {
    /// The beam's -6 dB half-angle, radians, in `(0, pi/2]`: half of `sensor.beam_width`
    /// (default 27.5 degrees, the SRF-08's 55 degree beam).
    pub half_angle: f64,
}

impl Default for ConeUpdate {
    fn default() -> Self {
        Self {
            half_angle: 27.5_f64.to_radians(),
        }
    }
}

/// Time decay of the grid: obstacles that moved away fade even if no reading clears them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decay {
    /// CV subtracted from every nonzero cell per elapsed interval (saturating at 0), `>= 1`.
    pub amount: u8,
    /// Length of one decay interval, seconds, `> 0`.
    pub interval: f64,
}

/// Parameters of a [`CertaintyGrid`].
///
/// The default is the published VFF setting on a 20 m x 20 m map centred on the world
/// origin: 10 cm cells, `200 x 200` cells from `(-10, -10)`, CV `0..=15`, HIMM `+3 / -1`
/// along the axis, no decay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridConfig {
    /// Side of a square cell, metres, `> 0`.
    pub cell_size: f64,
    /// Number of cells along world x, `>= 1`.
    pub width: usize,
    /// Number of cells along world y, `>= 1`; `width * height <= MAX_CELLS`.
    pub height: usize,
    /// World position of the lower-left corner of cell `(0, 0)`, metres.
    pub origin: Vec2,
    /// Largest certainty value, `>= 1` (15 in the paper).
    pub cv_max: u8,
    /// CV added to the cell at the measured range, `1..=cv_max` (3 in HIMM).
    pub increment: u8,
    /// CV removed from the cells in front of the echo, `0..=cv_max` (1 in HIMM).
    pub decrement: u8,
    /// Beam-wide unweighted update instead of the acoustic axis only; `None` = axis only
    /// (the paper). Only with [`GridUpdate::Axis`].
    pub conical: Option<ConicalUpdate>,
    /// The update rule: along the axis (the paper, default) or the beam-aware cone.
    pub update: GridUpdate,
    /// Time decay of all cells; `None` = no decay (the paper).
    pub decay: Option<Decay>,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            cell_size: 0.1,
            width: 200,
            height: 200,
            origin: Vec2::new(-10.0, -10.0),
            cv_max: 15,
            increment: 3,
            decrement: 1,
            conical: None,
            update: GridUpdate::Axis,
            decay: None,
        }
    }
}

impl GridConfig {
    /// Check every parameter; the error names the offending one (e.g. `"grid.cell_size"`).
    pub fn validate(&self) -> Result<(), ParamError> {
        let cs = positive("grid.cell_size", self.cell_size)?;
        if self.width == 0 || self.width > MAX_CELLS {
            return Err(ParamError::new(
                "grid.width",
                self.width as f64,
                "an integer in 1..=67108864",
            ));
        }
        if self.height == 0 || self.height > MAX_CELLS {
            return Err(ParamError::new(
                "grid.height",
                self.height as f64,
                "an integer in 1..=67108864",
            ));
        }
        if self.width.saturating_mul(self.height) > MAX_CELLS {
            return Err(ParamError::new(
                "grid.height",
                self.height as f64,
                "a value with width * height <= 67108864 (2^26) cells",
            ));
        }
        let extent_x = self.origin.x + cs * self.width as f64;
        if !self.origin.x.is_finite() || !extent_x.is_finite() {
            return Err(ParamError::new(
                "grid.origin.x",
                self.origin.x,
                "a finite number, with a finite far edge",
            ));
        }
        let extent_y = self.origin.y + cs * self.height as f64;
        if !self.origin.y.is_finite() || !extent_y.is_finite() {
            return Err(ParamError::new(
                "grid.origin.y",
                self.origin.y,
                "a finite number, with a finite far edge",
            ));
        }
        if self.cv_max == 0 {
            return Err(ParamError::new("grid.cv_max", 0.0, "an integer in 1..=255"));
        }
        if self.increment == 0 || self.increment > self.cv_max {
            return Err(ParamError::new(
                "grid.increment",
                f64::from(self.increment),
                "an integer in 1..=cv_max",
            ));
        }
        if self.decrement > self.cv_max {
            return Err(ParamError::new(
                "grid.decrement",
                f64::from(self.decrement),
                "an integer in 0..=cv_max",
            ));
        }
        if let Some(c) = self.conical {
            let h = c.half_angle;
            if !(h.is_finite() && h > 0.0 && h <= FRAC_PI_2) {
                return Err(ParamError::new(
                    "grid.conical.half_angle",
                    h,
                    "an angle in (0, pi/2] radians",
                ));
            }
        }
        if let GridUpdate::Cone(c) = self.update {
            if let Some(arc) = self.conical {
                return Err(ParamError::new(
                    "grid.conical",
                    arc.half_angle,
                    "none with grid.update = \"cone\" (the cone update replaces the arc)",
                ));
            }
            let h = c.half_angle;
            if !(h.is_finite() && h > 0.0 && h <= FRAC_PI_2) {
                return Err(ParamError::new(
                    "grid.update.half_angle",
                    h,
                    "an angle in (0, pi/2] radians",
                ));
            }
        }
        if let Some(d) = self.decay {
            if d.amount == 0 {
                return Err(ParamError::new(
                    "grid.decay.amount",
                    0.0,
                    "an integer in 1..=255",
                ));
            }
            let _ = positive("grid.decay.interval", d.interval)?;
        }
        Ok(())
    }
}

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
        if let Some(c) = self.index(ix, iy).and_then(|i| self.cells.get_mut(i)) {
            *c = v;
        }
    }

    /// Set every CV to 0 (the decay clock is kept).
    pub fn clear(&mut self) {
        self.revision += 1;
        self.cells.fill(0);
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
        self.revision += 1;
        match (self.cfg.update, self.cfg.conical) {
            (GridUpdate::Cone(cone), _) => {
                self.update_cone_weighted(cone, origin, bearing, echo, max_range);
            }
            (GridUpdate::Axis, Some(_)) => self.update_cone(origin, bearing, echo, max_range),
            (GridUpdate::Axis, None) => self.update_axis(origin, bearing, echo, max_range),
        }
    }

    fn update_axis(&mut self, origin: Vec2, bearing: f64, echo: Option<f64>, max_range: f64) {
        let length = echo.unwrap_or(max_range);
        for cell in self.ray_cells(origin, bearing, length) {
            if echo.is_some() && cell.contains_end {
                self.raise(cell.ix, cell.iy);
            } else {
                self.lower(cell.ix, cell.iy);
            }
        }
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
            if c >= 0.0 && c * c >= cos2 {
                grow(origin + e * reach);
            }
        }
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

    /// The conical update: iterate over the cells of the sector's bounding box and classify
    /// each by its centre (angle to the axis within the half-angle, distance to the sensor).
    /// The cell containing the axis point at the range is always on the arc and the sensor's
    /// own cell is always inside, so a narrow cone never misses the echo cell.
    fn update_cone(&mut self, origin: Vec2, bearing: f64, echo: Option<f64>, max_range: f64) {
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

    /// The beam-aware cone update ([`ConeUpdate`]): one pass over the sector's bounding box;
    /// a cheap `cos^2` test (a hair wider than the cone) skips the cells outside, and the
    /// beam's gain at each remaining centre decides whether it is in the cone, the arc
    /// weight and how far a reflector there would have answered.
    fn update_cone_weighted(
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

    /// Let old evidence fade: subtract [`Decay::amount`] from every nonzero cell (saturating
    /// at 0) once per whole [`Decay::interval`] elapsed since the last decay, `now` in
    /// seconds. The first call only starts the decay clock; a `now` earlier than the last
    /// decay time restarts the clock there; a non-finite `now` is ignored. Elapsed time that
    /// is not a whole interval carries over to the next call. No-op without
    /// [`GridConfig::decay`].
    pub fn apply_decay(&mut self, now: f64) {
        let Some(decay) = self.cfg.decay else {
            return;
        };
        if !now.is_finite() {
            return;
        }
        let last = match self.last_decay {
            Some(last) if now >= last => last,
            _ => {
                self.last_decay = Some(now);
                return;
            }
        };
        let steps = floor((now - last) / decay.interval);
        if steps < 1.0 {
            return;
        }
        let total = (steps * f64::from(decay.amount)).min(255.0) as u8;
        self.revision += 1;
        for c in &mut self.cells {
            *c = c.saturating_sub(total);
        }
        self.last_decay = Some(last + steps * decay.interval);
    }

    /// Time of the last decay step (seconds), or `None` before the first
    /// [`apply_decay`](Self::apply_decay) call.
    pub fn last_decay_time(&self) -> Option<f64> {
        self.last_decay
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_revision_changes_whenever_the_cells_may_have() {
        let mut g = CertaintyGrid::new(GridConfig {
            decay: Some(Decay {
                amount: 1,
                interval: 1.0,
            }),
            ..GridConfig::default()
        })
        .unwrap();
        let mut seen = (g.revision(), g.cells().to_vec());
        let mut changed = |g: &CertaintyGrid, must: bool| {
            let now = (g.revision(), g.cells().to_vec());
            if now.1 != seen.1 {
                assert_ne!(now.0, seen.0, "the cells changed under the same revision");
            }
            assert_eq!(now.0 != seen.0, must);
            seen = now;
        };
        g.update_ray(Vec2::new(0.0, 0.0), 0.3, Some(1.0), 2.0);
        changed(&g, true);
        let _ = (g.cv(0, 0), g.occupied_count(), g.cells().len());
        changed(&g, false);
        // Readings that change nothing leave it alone.
        g.update_ray(Vec2::new(0.0, 0.0), 0.3, Some(f64::NAN), 2.0);
        changed(&g, false);
        g.set_cv(3, 4, 2);
        changed(&g, true);
        g.apply_decay(0.0);
        changed(&g, false);
        g.apply_decay(2.5);
        changed(&g, true);
        g.clear();
        changed(&g, true);
    }
    use alloc::vec::Vec;
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};
    use proptest::prelude::*;

    /// A 10 x 10 grid of 1 m cells from the world origin: cell (i, j) is [i, i+1) x [j, j+1).
    fn unit_grid() -> CertaintyGrid {
        CertaintyGrid::new(GridConfig {
            cell_size: 1.0,
            width: 10,
            height: 10,
            origin: Vec2::zeros(),
            ..GridConfig::default()
        })
        .unwrap()
    }

    fn filled(cv: u8) -> CertaintyGrid {
        let mut g = unit_grid();
        for iy in 0..10 {
            for ix in 0..10 {
                g.set_cv(ix, iy, cv);
            }
        }
        g
    }

    fn visited(g: &CertaintyGrid, start: Vec2, bearing: f64, length: f64) -> Vec<(usize, usize)> {
        g.ray_cells(start, bearing, length)
            .map(|c| (c.ix, c.iy))
            .collect()
    }

    /// Cells whose CV differs from `base`, with their CV.
    fn changed(g: &CertaintyGrid, base: u8) -> Vec<(usize, usize, u8)> {
        let mut out = Vec::new();
        for iy in 0..g.height() {
            for ix in 0..g.width() {
                if g.cv(ix, iy) != base {
                    out.push((ix, iy, g.cv(ix, iy)));
                }
            }
        }
        out
    }

    /// The cells of a 20 x 20 unit grid that the segment from `(sx, sy)` along `bearing`
    /// for `length` crosses through their inside, at least `MARGIN` from every edge and
    /// for more than `MARGIN` of its length: the cells a traversal must visit (a ray that
    /// only grazes a cell within its corner tolerance may skip it).
    fn crossed_cells(sx: f64, sy: f64, bearing: f64, length: f64) -> Vec<(usize, usize)> {
        const MARGIN: f64 = 1e-6;
        let (s, c) = crate::math::sin_cos(bearing);
        let mut out = Vec::new();
        for ix in 0..20usize {
            for iy in 0..20usize {
                let (mut t0, mut t1) = (0.0f64, length);
                let mut inside = true;
                for (g0, d, lo) in [(sx, c, ix as f64), (sy, s, iy as f64)] {
                    let (lo, hi) = (lo + MARGIN, lo + 1.0 - MARGIN);
                    if d == 0.0 {
                        inside &= g0 > lo && g0 < hi;
                    } else {
                        let (a, b) = ((lo - g0) / d, (hi - g0) / d);
                        t0 = t0.max(a.min(b));
                        t1 = t1.min(a.max(b));
                    }
                }
                if inside && t1 - t0 > MARGIN {
                    out.push((ix, iy));
                }
            }
        }
        out
    }

    #[test]
    fn default_config_is_the_published_setting() {
        let c = GridConfig::default();
        assert_eq!(
            (c.cell_size, c.cv_max, c.increment, c.decrement),
            (0.1, 15, 3, 1)
        );
        assert!(CertaintyGrid::new(c).is_ok());
    }

    #[test]
    fn invalid_parameters_are_named() {
        let d = GridConfig::default();
        let name = |c: GridConfig| CertaintyGrid::new(c).unwrap_err().name;
        assert_eq!(
            name(GridConfig {
                cell_size: -0.1,
                ..d
            }),
            "grid.cell_size"
        );
        assert_eq!(
            name(GridConfig {
                cell_size: f64::NAN,
                ..d
            }),
            "grid.cell_size"
        );
        assert_eq!(name(GridConfig { width: 0, ..d }), "grid.width");
        assert_eq!(name(GridConfig { height: 0, ..d }), "grid.height");
        assert_eq!(
            name(GridConfig {
                width: 1 << 14,
                height: 1 << 13,
                ..d
            }),
            "grid.height"
        );
        assert_eq!(
            name(GridConfig {
                width: usize::MAX,
                height: usize::MAX,
                ..d
            }),
            "grid.width"
        );
        assert_eq!(
            name(GridConfig {
                origin: Vec2::new(f64::INFINITY, 0.0),
                ..d
            }),
            "grid.origin.x"
        );
        assert_eq!(
            name(GridConfig {
                cell_size: 1e308,
                ..d
            }),
            "grid.origin.x"
        );
        assert_eq!(name(GridConfig { cv_max: 0, ..d }), "grid.cv_max");
        assert_eq!(name(GridConfig { increment: 16, ..d }), "grid.increment");
        assert_eq!(name(GridConfig { increment: 0, ..d }), "grid.increment");
        assert_eq!(name(GridConfig { decrement: 16, ..d }), "grid.decrement");
        let cone = |h| Some(ConicalUpdate { half_angle: h });
        assert_eq!(
            name(GridConfig {
                conical: cone(0.0),
                ..d
            }),
            "grid.conical.half_angle"
        );
        assert_eq!(
            name(GridConfig {
                conical: cone(2.0),
                ..d
            }),
            "grid.conical.half_angle"
        );
        let decay = |amount, interval| Some(Decay { amount, interval });
        assert_eq!(
            name(GridConfig {
                decay: decay(0, 1.0),
                ..d
            }),
            "grid.decay.amount"
        );
        assert_eq!(
            name(GridConfig {
                decay: decay(1, 0.0),
                ..d
            }),
            "grid.decay.interval"
        );
    }

    #[test]
    fn storage_is_row_major_from_the_lowest_row() {
        let mut g = unit_grid();
        g.set_cv(3, 0, 7);
        g.set_cv(2, 1, 9);
        assert_eq!(g.cells()[3], 7);
        assert_eq!(g.cells()[10 + 2], 9);
        assert_eq!(g.row(1)[2], 9);
        assert!(g.row(10).is_empty());
        // Row 1 is above row 0 in the world.
        assert!(g.cell_center(2, 1).y > g.cell_center(3, 0).y);
    }

    #[test]
    fn world_to_cell_uses_half_open_cells_and_rejects_outside() {
        let g = unit_grid();
        assert_eq!(g.world_to_cell(Vec2::new(0.0, 0.0)), Some((0, 0)));
        assert_eq!(g.world_to_cell(Vec2::new(1.0, 2.999)), Some((1, 2)));
        assert_eq!(g.world_to_cell(Vec2::new(9.999, 9.999)), Some((9, 9)));
        assert_eq!(g.world_to_cell(Vec2::new(10.0, 5.0)), None);
        assert_eq!(g.world_to_cell(Vec2::new(-0.001, 5.0)), None);
        assert_eq!(g.world_to_cell(Vec2::new(f64::NAN, 5.0)), None);
        assert!(g.contains(Vec2::new(5.0, 5.0)));
        assert!(!g.contains(Vec2::new(5.0, 10.0)));
    }

    #[test]
    fn cv_outside_is_zero_and_set_cv_clamps() {
        let mut g = unit_grid();
        g.set_cv(4, 4, 200);
        assert_eq!(g.cv(4, 4), 15);
        g.set_cv(40, 4, 5);
        assert_eq!(g.cv(40, 4), 0);
        assert_eq!(g.occupied_count(), 1);
        g.clear();
        assert_eq!(g.occupied_count(), 0);
    }

    #[test]
    fn axis_ray_along_plus_x_decrements_in_front_and_increments_the_hit() {
        let mut g = filled(5);
        g.update_ray(Vec2::new(0.5, 0.5), 0.0, Some(3.0), 6.0);
        // End point (3.5, 0.5) lies in cell (3, 0).
        assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 0, 4), (2, 0, 4), (3, 0, 8)]);
    }

    #[test]
    fn axis_ray_along_minus_y_visits_one_column() {
        let mut g = filled(5);
        g.update_ray(Vec2::new(2.5, 7.5), -PI / 2.0, Some(4.0), 6.0);
        // End point (2.5, 3.5) lies in cell (2, 3).
        assert_eq!(
            changed(&g, 5),
            [(2, 3, 8), (2, 4, 4), (2, 5, 4), (2, 6, 4), (2, 7, 4)]
        );
    }

    #[test]
    fn diagonal_ray_through_corners_steps_diagonally() {
        // From a cell centre at 45 degrees the axis passes exactly through every corner; the
        // tie-break steps diagonally and leaves the side cells, touched at a point, alone.
        let g = unit_grid();
        assert_eq!(
            visited(&g, Vec2::new(0.5, 0.5), FRAC_PI_4, 3.0 * SQRT_2),
            [(0, 0), (1, 1), (2, 2), (3, 3)]
        );
        assert_eq!(
            visited(&g, Vec2::new(5.5, 5.5), 3.0 * FRAC_PI_4, 2.0 * SQRT_2),
            [(5, 5), (4, 6), (3, 7)]
        );
        let mut g = filled(5);
        g.update_ray(Vec2::new(0.5, 0.5), FRAC_PI_4, Some(3.0 * SQRT_2), 6.0);
        assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 1, 4), (2, 2, 4), (3, 3, 8)]);
    }

    #[test]
    fn diagonal_ray_off_the_corners_is_a_staircase() {
        // From (0.25, 0.5) at 45 degrees: x = 1 at y = 1.25, y = 1 at x = 0.75, ...
        let g = unit_grid();
        assert_eq!(
            visited(&g, Vec2::new(0.25, 0.5), FRAC_PI_4, 2.0 * SQRT_2),
            // End point (2.25, 2.5).
            [(0, 0), (0, 1), (1, 1), (1, 2), (2, 2)]
        );
    }

    #[test]
    fn steep_ray_visits_the_hand_computed_cells() {
        // From (0.2, 0.1) along (1, 3): y = 1, 2 at s = 0.3, 0.633; x = 1 at s = 0.8;
        // y = 3, 4, 5 at s = 0.967, 1.3, 1.633; the segment ends at s = 1.7, point (1.9, 5.2).
        let g = unit_grid();
        let bearing = libm::atan2(3.0, 1.0);
        let length = 1.7 * libm::sqrt(10.0);
        assert_eq!(
            visited(&g, Vec2::new(0.2, 0.1), bearing, length),
            [(0, 0), (0, 1), (0, 2), (1, 2), (1, 3), (1, 4), (1, 5)]
        );
        let last = g
            .ray_cells(Vec2::new(0.2, 0.1), bearing, length)
            .last()
            .unwrap();
        assert!(last.contains_end);
    }

    #[test]
    fn ray_leaving_the_map_stops_at_the_edge() {
        // From (0.3, 2.6) along (2, -1): x = 1, 2, 3, 4, 5 at s = 0.35, 0.85, 1.35, 1.85, 2.35,
        // y = 2, 1, 0 at s = 0.6, 1.6, 2.6 (the last one leaves the map).
        let g = unit_grid();
        let bearing = libm::atan2(-1.0, 2.0);
        let cells: Vec<_> = g.ray_cells(Vec2::new(0.3, 2.6), bearing, 10.0).collect();
        let ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
        assert_eq!(
            ij,
            [
                (0, 2),
                (1, 2),
                (1, 1),
                (2, 1),
                (3, 1),
                (3, 0),
                (4, 0),
                (5, 0)
            ]
        );
        assert!(cells.iter().all(|c| !c.contains_end));
    }

    #[test]
    fn ray_from_near_the_edge_with_the_echo_outside_only_clears() {
        let mut g = filled(5);
        g.update_ray(Vec2::new(9.95, 5.5), 0.0, Some(2.0), 6.0);
        assert_eq!(changed(&g, 5), [(9, 5, 4)]);
        // Near the left edge pointing out: the own cell only.
        let mut g = filled(5);
        g.update_ray(Vec2::new(0.01, 5.5), PI, Some(2.0), 6.0);
        assert_eq!(changed(&g, 5), [(0, 5, 4)]);
    }

    #[test]
    fn ray_starting_outside_enters_the_map() {
        let g = unit_grid();
        let cells: Vec<_> = g.ray_cells(Vec2::new(-2.5, 0.5), 0.0, 5.0).collect();
        let ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
        assert_eq!(ij, [(0, 0), (1, 0), (2, 0)]);
        assert!(cells[2].contains_end);
        // Entering from above, going down.
        assert_eq!(
            visited(&g, Vec2::new(4.5, 12.0), -PI / 2.0, 3.5),
            [(4, 9), (4, 8)]
        );
        let mut g = filled(5);
        g.update_ray(Vec2::new(-2.5, 0.5), 0.0, Some(5.0), 6.0);
        assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 0, 4), (2, 0, 8)]);
    }

    #[test]
    fn a_ray_entering_on_a_cell_edge_starts_in_the_cell_it_goes_into() {
        let g = unit_grid();
        // From (-2, 3) just below the horizontal: it enters at (0, 3) exactly (3 - 2e-20
        // rounds to 3), on the edge between rows 2 and 3, and runs in row 2. `floor` would
        // start it in (0, 3), which it only touches along that edge.
        let cells = visited(&g, Vec2::new(-2.0, 3.0), -1e-20, 4.5);
        assert_eq!(cells, [(0, 2), (1, 2), (2, 2)]);
        // Just above the horizontal it runs in row 3.
        let cells = visited(&g, Vec2::new(-2.0, 3.0), 1e-20, 4.5);
        assert_eq!(cells, [(0, 3), (1, 3), (2, 3)]);
        // From above, just left of the vertical x = 4 (cos of this bearing is -9.4e-16; the
        // entry point 0.1 further on rounds to x = 4): column 3, not 4.
        let down_left = -PI / 2.0 - 1e-15;
        assert!(libm::cos(down_left) < 0.0);
        let cells = visited(&g, Vec2::new(4.0, 10.1), down_left, 2.6);
        assert_eq!(cells, [(3, 9), (3, 8), (3, 7)]);
        // From the right, entering on the map's edge x = 10: column 9.
        let cells = visited(&g, Vec2::new(12.0, 0.5), PI, 3.5);
        assert_eq!(cells, [(9, 0), (8, 0)]);
    }

    #[test]
    fn ray_missing_the_map_or_with_bad_input_visits_nothing() {
        let g = unit_grid();
        assert!(visited(&g, Vec2::new(-1.0, -1.0), PI, 100.0).is_empty());
        assert!(visited(&g, Vec2::new(-1.0, 5.0), 0.0, 0.5).is_empty());
        // Along the map's top edge (y = 10 is outside).
        assert!(visited(&g, Vec2::new(-1.0, 10.0), 0.0, 20.0).is_empty());
        assert!(visited(&g, Vec2::new(1.0, 1.0), f64::NAN, 1.0).is_empty());
        assert!(visited(&g, Vec2::new(1.0, 1.0), 0.0, -1.0).is_empty());
        assert!(visited(&g, Vec2::new(f64::INFINITY, 1.0), 0.0, 1.0).is_empty());
        // A huge length is bounded by the map.
        assert_eq!(visited(&g, Vec2::new(0.5, 0.5), 0.0, 1e300).len(), 10);
        let mut g = filled(5);
        g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(f64::NAN), 6.0);
        g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(-1.0), 6.0);
        g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(1.0), f64::INFINITY);
        g.update_ray(Vec2::new(1.0, 1.0), 0.0, Some(1.0), 0.0);
        assert!(changed(&g, 5).is_empty());
    }

    #[test]
    fn echo_in_the_own_cell_only_increments_it() {
        let mut g = filled(5);
        g.update_ray(Vec2::new(3.5, 3.5), 0.0, Some(0.2), 6.0);
        assert_eq!(changed(&g, 5), [(3, 3, 8)]);
    }

    #[test]
    fn end_point_on_a_boundary_belongs_to_the_cell_beyond() {
        let g = unit_grid();
        let cells: Vec<_> = g.ray_cells(Vec2::new(0.5, 0.5), 0.0, 1.5).collect();
        assert_eq!(cells.len(), 3);
        assert_eq!((cells[2].ix, cells[2].contains_end), (2, true));
    }

    #[test]
    fn repeated_echoes_saturate_at_cv_max() {
        let mut g = unit_grid();
        for _ in 0..10 {
            g.update_ray(Vec2::new(0.5, 0.5), 0.0, Some(3.0), 6.0);
        }
        assert_eq!(g.cv(3, 0), 15);
        assert_eq!(g.cv(2, 0), 0);
    }

    #[test]
    fn repeated_clearing_saturates_at_zero() {
        let mut g = filled(2);
        for _ in 0..5 {
            g.update_ray(Vec2::new(0.5, 0.5), 0.0, None, 3.0);
        }
        assert_eq!(g.cv(0, 0), 0);
        assert_eq!(g.cv(3, 0), 0);
        assert_eq!(g.cv(4, 0), 2);
    }

    #[test]
    fn no_echo_only_clears_up_to_max_range_including_the_last_cell() {
        let mut g = filled(5);
        g.update_ray(Vec2::new(0.5, 0.5), 0.0, None, 3.0);
        assert_eq!(changed(&g, 5), [(0, 0, 4), (1, 0, 4), (2, 0, 4), (3, 0, 4)]);
    }

    #[test]
    fn range_beyond_max_range_is_treated_as_no_echo() {
        let mut a = filled(5);
        let mut b = filled(5);
        a.update_ray(Vec2::new(0.5, 0.5), 0.3, Some(7.0), 3.0);
        b.update_ray(Vec2::new(0.5, 0.5), 0.3, None, 3.0);
        assert_eq!(a.cells(), b.cells());
        let mut c = filled(5);
        c.update_ray(Vec2::new(0.5, 0.5), 0.3, Some(f64::INFINITY), 3.0);
        assert_eq!(c.cells(), b.cells());
    }

    #[test]
    fn window_is_clipped_at_each_edge() {
        let g = unit_grid();
        let w = |x, y| g.window_bounds(Vec2::new(x, y), 5);
        let r = |ix0, iy0, ix1, iy1| Some(CellRect { ix0, iy0, ix1, iy1 });
        assert_eq!(w(5.5, 5.5), r(3, 3, 8, 8));
        assert_eq!(w(0.5, 5.5), r(0, 3, 3, 8)); // left
        assert_eq!(w(9.5, 5.5), r(7, 3, 10, 8)); // right
        assert_eq!(w(5.5, 0.5), r(3, 0, 8, 3)); // bottom
        assert_eq!(w(5.5, 9.5), r(3, 7, 8, 10)); // top
        assert_eq!(w(0.2, 9.9), r(0, 7, 3, 10)); // corner
        // Centre outside, window still overlapping.
        assert_eq!(w(-0.5, 5.5), r(0, 3, 2, 8));
        assert_eq!(w(-3.5, 5.5), None);
        assert_eq!(w(5.5, 12.5), None);
        assert_eq!(w(f64::NAN, 5.5), None);
        assert_eq!(g.window_bounds(Vec2::new(5.5, 5.5), 0), None);
        assert_eq!(g.window_bounds(Vec2::new(5.5, 5.5), 101), r(0, 0, 10, 10));
        assert_eq!(r(3, 3, 8, 8).unwrap().cell_count(), 25);
    }

    #[test]
    fn decay_subtracts_once_per_elapsed_interval() {
        let mut g = CertaintyGrid::new(GridConfig {
            cell_size: 1.0,
            width: 4,
            height: 1,
            origin: Vec2::zeros(),
            decay: Some(Decay {
                amount: 2,
                interval: 1.0,
            }),
            ..GridConfig::default()
        })
        .unwrap();
        g.set_cv(0, 0, 7);
        g.set_cv(1, 0, 1);
        g.apply_decay(10.0); // starts the clock
        assert_eq!((g.cv(0, 0), g.cv(1, 0)), (7, 1));
        g.apply_decay(10.5);
        assert_eq!(g.cv(0, 0), 7);
        g.apply_decay(11.0);
        assert_eq!((g.cv(0, 0), g.cv(1, 0), g.cv(2, 0)), (5, 0, 0));
        g.apply_decay(13.2); // two intervals, the remainder carries over
        assert_eq!(g.cv(0, 0), 1);
        assert_eq!(g.last_decay_time(), Some(13.0));
        g.apply_decay(13.9);
        assert_eq!(g.cv(0, 0), 1);
        g.apply_decay(14.0);
        assert_eq!(g.cv(0, 0), 0);
    }

    #[test]
    fn decay_without_config_or_with_time_going_back_changes_nothing() {
        let mut g = filled(5);
        g.apply_decay(0.0);
        g.apply_decay(100.0);
        assert!(changed(&g, 5).is_empty());
        let mut g = CertaintyGrid::new(GridConfig {
            decay: Some(Decay {
                amount: 1,
                interval: 1.0,
            }),
            ..GridConfig::default()
        })
        .unwrap();
        g.set_cv(0, 0, 5);
        g.apply_decay(5.0);
        g.apply_decay(2.0); // restarts the clock at 2
        g.apply_decay(f64::NAN);
        assert_eq!(g.cv(0, 0), 5);
        g.apply_decay(3.0);
        assert_eq!(g.cv(0, 0), 4);
    }

    fn cone_grid(half_angle_deg: f64) -> CertaintyGrid {
        let mut g = CertaintyGrid::new(GridConfig {
            cell_size: 1.0,
            width: 21,
            height: 21,
            origin: Vec2::zeros(),
            conical: Some(ConicalUpdate {
                half_angle: half_angle_deg.to_radians(),
            }),
            ..GridConfig::default()
        })
        .unwrap();
        for iy in 0..21 {
            for ix in 0..21 {
                g.set_cv(ix, iy, 5);
            }
        }
        g
    }

    #[test]
    fn conical_update_marks_the_arc_and_clears_the_inside() {
        // Sensor at the centre of cell (10, 10), beam along +x, half-angle 30 degrees, echo
        // at 5 m. Cell offsets (i, j) from the sensor are integers; the arc holds the centres
        // with 4.5 <= |(i, j)| <= 5.5 and |atan(j / i)| <= 30 deg: (5, 0), (5, +-1), (5, +-2).
        // Inside (|(i, j)| < 4.5, in the cone): (0..=4, 0), (2..=4, +-1), (4, +-2).
        let mut g = cone_grid(30.0);
        g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), 6.0);
        let mut arc: Vec<_> = changed(&g, 5)
            .into_iter()
            .filter(|c| c.2 == 8)
            .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10))
            .collect();
        arc.sort();
        assert_eq!(arc, [(5, -2), (5, -1), (5, 0), (5, 1), (5, 2)]);
        let mut inside: Vec<_> = changed(&g, 5)
            .into_iter()
            .filter(|c| c.2 == 4)
            .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10))
            .collect();
        inside.sort();
        assert_eq!(
            inside,
            [
                (0, 0),
                (1, 0),
                (2, -1),
                (2, 0),
                (2, 1),
                (3, -1),
                (3, 0),
                (3, 1),
                (4, -2),
                (4, -1),
                (4, 0),
                (4, 1),
                (4, 2)
            ]
        );
        assert_eq!(changed(&g, 5).len(), 18);
    }

    #[test]
    fn conical_no_echo_only_clears_the_cone() {
        let mut g = cone_grid(30.0);
        g.update_ray(Vec2::new(10.5, 10.5), PI, None, 2.0);
        // |(i, j)| <= 2 with i <= 0 and |j| <= 0.577 |i|: (0, 0), (-1, 0), (-2, 0).
        let mut cells: Vec<_> = changed(&g, 5)
            .into_iter()
            .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10, c.2))
            .collect();
        cells.sort();
        assert_eq!(cells, [(-2, 0, 4), (-1, 0, 4), (0, 0, 4)]);
    }

    #[test]
    fn narrow_cone_still_marks_the_echo_cell() {
        let mut g = cone_grid(0.5);
        g.update_ray(Vec2::new(10.2, 10.7), 0.3, Some(4.0), 6.0);
        let hit = g
            .world_to_cell(Vec2::new(10.2, 10.7) + crate::math::unit(0.3) * 4.0)
            .unwrap();
        assert_eq!(g.cv(hit.0, hit.1), 8);
    }

    #[test]
    fn conical_update_near_the_map_edge_is_clipped() {
        let mut g = cone_grid(27.5);
        g.update_ray(Vec2::new(0.5, 20.5), FRAC_PI_4, Some(5.0), 6.0);
        g.update_ray(Vec2::new(-3.0, -3.0), FRAC_PI_4, Some(5.0), 6.0);
        g.update_ray(Vec2::new(-30.0, -30.0), PI, Some(5.0), 6.0);
        // The own cell is cleared; nothing else of the beam is in the map.
        assert_eq!(g.cv(0, 20), 4);
        assert!(g.occupied_count() > 0);
    }

    /// A 21 x 21 grid of 1 m cells, every CV `cv`, with the beam-aware cone update of
    /// `half_angle_deg`.
    fn beam_grid(half_angle_deg: f64, cv: u8) -> CertaintyGrid {
        let mut g = CertaintyGrid::new(GridConfig {
            cell_size: 1.0,
            width: 21,
            height: 21,
            origin: Vec2::zeros(),
            update: GridUpdate::Cone(ConeUpdate {
                half_angle: half_angle_deg.to_radians(),
            }),
            ..GridConfig::default()
        })
        .unwrap();
        for iy in 0..21 {
            for ix in 0..21 {
                g.set_cv(ix, iy, cv);
            }
        }
        g
    }

    /// The cells whose CV differs from `base`, as offsets from cell (10, 10), sorted.
    fn changed_about_centre(g: &CertaintyGrid, base: u8) -> Vec<(i64, i64, u8)> {
        let mut cells: Vec<_> = changed(g, base)
            .into_iter()
            .map(|c| (c.0 as i64 - 10, c.1 as i64 - 10, c.2))
            .collect();
        cells.sort();
        cells
    }

    #[test]
    fn cone_echo_weights_the_arc_by_the_beam() {
        // Sensor at the centre of cell (10, 10), beam along +x, half-angle 30 degrees, echo at
        // 5 m. The arc (4.5 <= d <= 5.5 in the cone) is (5, 0), (5, +-1) at 11.3 degrees and
        // (5, +-2) at 21.8 degrees: gain^2 = 1, 0.82, 0.48, so +3, +2 and +1.
        let mut g = beam_grid(30.0, 5);
        g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), 8.0);
        let arc: Vec<_> = changed_about_centre(&g, 5)
            .into_iter()
            .filter(|c| c.2 > 5)
            .collect();
        assert_eq!(
            arc,
            [(5, -2, 6), (5, -1, 7), (5, 0, 8), (5, 1, 7), (5, 2, 6)]
        );
    }

    #[test]
    fn cone_echo_clears_the_inside_only_within_the_detection_range() {
        // Inside the cone before 4.5 m: (0..=4, 0), (2..=4, +-1) and (4, +-2). With an 8 m
        // reach all are within the detection range (at (4, 2), 26.6 degrees off the axis, a
        // reflector answers out to 8 * 0.58 = 4.65 m > 4.47 m).
        let inside = |max_range: f64| {
            let mut g = beam_grid(30.0, 5);
            g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), max_range);
            changed_about_centre(&g, 5)
                .into_iter()
                .filter(|c| c.2 < 5)
                .map(|c| (c.0, c.1))
                .collect::<Vec<_>>()
        };
        let near = [
            (0, 0),
            (1, 0),
            (2, -1),
            (2, 0),
            (2, 1),
            (3, -1),
            (3, 0),
            (3, 1),
            (4, -1),
            (4, 0),
            (4, 1),
        ];
        let mut all = near.to_vec();
        all.extend([(4, -2), (4, 2)]);
        all.sort();
        assert_eq!(inside(8.0), all);
        // With a 6 m reach a reflector at (4, 2) answers only out to 3.49 m: not known free.
        assert_eq!(inside(6.0), near);
    }

    #[test]
    fn cone_echo_adds_evidence_off_the_axis_only_where_some_is() {
        // An empty grid but for (5, 1): the echo at 5 m raises the axis cell (5, 0) by the
        // full increment and (5, 1) by its weight; the empty arc cells stay empty.
        let mut g = beam_grid(30.0, 0);
        g.set_cv(15, 11, 4);
        g.update_ray(Vec2::new(10.5, 10.5), 0.0, Some(5.0), 8.0);
        assert_eq!(changed_about_centre(&g, 0), [(5, 0, 3), (5, 1, 6)]);
    }

    #[test]
    fn cone_echo_off_the_cell_centres_still_marks_the_axis_cell() {
        // A cone narrower than a cell holds no cell centre on the arc but the axis cell's.
        let mut g = beam_grid(0.5, 0);
        g.update_ray(Vec2::new(10.2, 10.7), 0.3, Some(4.0), 6.0);
        let hit = g
            .world_to_cell(Vec2::new(10.2, 10.7) + crate::math::unit(0.3) * 4.0)
            .unwrap();
        assert_eq!(g.cv(hit.0, hit.1), 3);
        assert_eq!(g.occupied_count(), 1);
    }

    #[test]
    fn cone_no_echo_clears_to_max_range_on_the_axis_and_half_of_it_at_the_edge() {
        // Half-angle 45 degrees, so the diagonal cells (k, k) lie on the -6 dB edge, where a
        // reflector answers out to 8 / 2 = 4 m: (2, 2) at 2.83 m is cleared, (3, 3) at
        // 4.24 m is not. On the axis (8, 0) at 8 m is cleared, (9, 0) is not.
        let mut g = beam_grid(45.0, 5);
        g.update_ray(Vec2::new(10.5, 10.5), 0.0, None, 8.0);
        let cv = |i: i64, j: i64| g.cv((10 + i) as usize, (10 + j) as usize);
        assert_eq!((cv(0, 0), cv(8, 0), cv(9, 0)), (4, 4, 5));
        assert_eq!((cv(1, 1), cv(2, 2), cv(3, 3)), (4, 4, 5));
        assert_eq!((cv(2, -2), cv(3, -3)), (4, 5));
        // Outside the cone and behind the sensor nothing changes.
        assert_eq!((cv(2, 3), cv(-1, 0), cv(0, 1)), (5, 5, 5));
        // Nothing is raised, and every lowered cell lies in the cone within the reach.
        for (i, j, v) in changed_about_centre(&g, 5) {
            assert_eq!(v, 4);
            let (x, y) = (i as f64, j as f64);
            assert!(i >= 0 && j.abs() <= i && x.hypot(y) <= 8.0, "({i}, {j})");
        }
    }

    #[test]
    fn cone_update_near_the_map_edge_is_clipped_and_clears_the_own_cell() {
        let mut g = beam_grid(27.5, 5);
        // From the top-left corner cell pointing out of the map: only the own cell changes.
        g.update_ray(Vec2::new(0.5, 20.5), 3.0 * FRAC_PI_4, Some(5.0), 6.0);
        assert_eq!(changed(&g, 5), [(0, 20, 4)]);
        // From outside the map nothing is in reach.
        g.update_ray(Vec2::new(-30.0, -30.0), PI, Some(5.0), 6.0);
        assert_eq!(changed(&g, 5), [(0, 20, 4)]);
        // Near the right edge, the beam half out of the map: the arc at 3 m is clipped.
        let mut g = beam_grid(27.5, 5);
        g.update_ray(Vec2::new(18.5, 10.5), 0.0, Some(3.0), 6.0);
        assert!(changed(&g, 5).iter().all(|c| c.0 >= 18));
        assert_eq!(g.cv(20, 10), 4);
        // A sensor near its cell's far edge: the own cell's centre lies behind it, and the
        // cell is cleared anyway.
        let mut g = beam_grid(27.5, 5);
        g.update_ray(Vec2::new(10.95, 10.5), 0.0, Some(3.0), 6.0);
        assert_eq!(g.cv(10, 10), 4);
        assert_eq!(g.cv(13, 10), 8);
    }

    #[test]
    fn cone_update_excludes_the_arc_and_checks_its_half_angle() {
        let d = GridConfig::default();
        let name = |c: GridConfig| CertaintyGrid::new(c).unwrap_err().name;
        let cone = |h| GridUpdate::Cone(ConeUpdate { half_angle: h });
        assert_eq!(d.update, GridUpdate::Axis);
        assert_eq!(
            name(GridConfig {
                update: cone(0.4),
                conical: Some(ConicalUpdate::default()),
                ..d
            }),
            "grid.conical"
        );
        for h in [0.0, -0.1, 1.6, f64::NAN] {
            assert_eq!(
                name(GridConfig {
                    update: cone(h),
                    ..d
                }),
                "grid.update.half_angle"
            );
        }
        assert!(
            CertaintyGrid::new(GridConfig {
                update: cone(FRAC_PI_2),
                ..d
            })
            .is_ok()
        );
    }

    proptest! {
        #[test]
        fn cell_center_maps_back_to_its_cell(
            ix in 0usize..37,
            iy in 0usize..23,
            cs in 0.01f64..2.0,
            ox in -100.0f64..100.0,
            oy in -100.0f64..100.0,
        ) {
            let g = CertaintyGrid::new(GridConfig {
                cell_size: cs, width: 37, height: 23, origin: Vec2::new(ox, oy),
                ..GridConfig::default()
            }).unwrap();
            prop_assert_eq!(g.world_to_cell(g.cell_center(ix, iy)), Some((ix, iy)));
        }

        #[test]
        fn any_point_maps_to_the_cell_containing_it(
            fx in 0.0f64..1.0,
            fy in 0.0f64..1.0,
            cs in 0.01f64..2.0,
            ox in -100.0f64..100.0,
            oy in -100.0f64..100.0,
        ) {
            let g = CertaintyGrid::new(GridConfig {
                cell_size: cs, width: 37, height: 23, origin: Vec2::new(ox, oy),
                ..GridConfig::default()
            }).unwrap();
            let p = Vec2::new(ox + fx * 37.0 * cs, oy + fy * 23.0 * cs);
            let (ix, iy) = g.world_to_cell(p).unwrap();
            let c = g.cell_center(ix, iy);
            let tol = 1e-9 * (1.0 + ox.abs().max(oy.abs()));
            prop_assert!((p.x - c.x).abs() <= 0.5 * cs + tol);
            prop_assert!((p.y - c.y).abs() <= 0.5 * cs + tol);
        }

        #[test]
        fn dda_visits_a_connected_chain_once_ending_at_the_hit_cell(
            sx in 0.0f64..20.0,
            sy in 0.0f64..20.0,
            bearing in -PI..PI,
            length in 0.0f64..30.0,
        ) {
            let g = CertaintyGrid::new(GridConfig {
                cell_size: 1.0, width: 20, height: 20, origin: Vec2::zeros(),
                ..GridConfig::default()
            }).unwrap();
            let start = Vec2::new(sx, sy);
            let cells: Vec<_> = g.ray_cells(start, bearing, length).collect();
            prop_assert!(!cells.is_empty());
            prop_assert_eq!(Some((cells[0].ix, cells[0].iy)), g.world_to_cell(start));
            for w in cells.windows(2) {
                let dx = w[1].ix as i64 - w[0].ix as i64;
                let dy = w[1].iy as i64 - w[0].iy as i64;
                prop_assert!(dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0));
            }
            let mut ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
            ij.sort();
            ij.dedup();
            prop_assert_eq!(ij.len(), cells.len());
            // Every cell the segment crosses is visited.
            for cell in crossed_cells(sx, sy, bearing, length) {
                prop_assert!(ij.binary_search(&cell).is_ok(), "crossed {:?} not visited", cell);
            }
            // Every visited cell's square meets the segment (1e-9 slack).
            let (s, c) = crate::math::sin_cos(bearing);
            for cell in &cells {
                let (lo_x, hi_x) = (cell.ix as f64 - 1e-9, cell.ix as f64 + 1.0 + 1e-9);
                let (lo_y, hi_y) = (cell.iy as f64 - 1e-9, cell.iy as f64 + 1.0 + 1e-9);
                let (mut t0, mut t1) = (0.0f64, length);
                for (g0, d, lo, hi) in [(sx, c, lo_x, hi_x), (sy, s, lo_y, hi_y)] {
                    if d == 0.0 {
                        prop_assert!(g0 >= lo && g0 <= hi);
                    } else {
                        let (a, b) = ((lo - g0) / d, (hi - g0) / d);
                        t0 = t0.max(a.min(b));
                        t1 = t1.min(a.max(b));
                    }
                }
                prop_assert!(t0 <= t1 + 1e-9, "cell {:?} not on the segment", cell);
            }
            let end = start + Vec2::new(c, s) * length;
            let end_cell = g.world_to_cell(end);
            let last = cells[cells.len() - 1];
            prop_assert!(cells[..cells.len() - 1].iter().all(|c| !c.contains_end));
            let near_boundary = (end.x - libm::round(end.x)).abs() < 1e-6
                || (end.y - libm::round(end.y)).abs() < 1e-6;
            if let (Some(e), false) = (end_cell, near_boundary) {
                prop_assert!(last.contains_end);
                prop_assert_eq!((last.ix, last.iy), e);
            } else if end_cell.is_none() {
                prop_assert!(!last.contains_end);
            }
        }

        #[test]
        fn dda_from_anywhere_stays_in_the_map_and_on_the_segment(
            sx in -15.0f64..35.0,
            sy in -15.0f64..35.0,
            bearing in -PI..PI,
            length in 0.0f64..60.0,
        ) {
            let g = CertaintyGrid::new(GridConfig {
                cell_size: 1.0, width: 20, height: 20, origin: Vec2::zeros(),
                ..GridConfig::default()
            }).unwrap();
            let start = Vec2::new(sx, sy);
            let cells: Vec<_> = g.ray_cells(start, bearing, length).collect();
            prop_assert!(cells.len() < 40);
            let (s, c) = crate::math::sin_cos(bearing);
            for w in cells.windows(2) {
                let dx = w[1].ix as i64 - w[0].ix as i64;
                let dy = w[1].iy as i64 - w[0].iy as i64;
                prop_assert!(dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0));
            }
            // Every cell of the map the segment crosses is visited.
            let ij: Vec<_> = cells.iter().map(|c| (c.ix, c.iy)).collect();
            for cell in crossed_cells(sx, sy, bearing, length) {
                prop_assert!(ij.contains(&cell), "crossed {:?} not visited", cell);
            }
            for cell in &cells {
                prop_assert!(cell.ix < 20 && cell.iy < 20);
                // Distance from the cell centre to the segment is at most half a diagonal.
                let v = Vec2::new(cell.ix as f64 + 0.5 - sx, cell.iy as f64 + 0.5 - sy);
                let t = (v.x * c + v.y * s).clamp(0.0, length);
                let gap = (v - Vec2::new(c, s) * t).norm();
                prop_assert!(gap <= 0.5 * SQRT_2 + 1e-9, "cell {:?} is {} away", cell, gap);
            }
            // Starting inside, the first cell is the start's cell.
            if let Some(first) = g.world_to_cell(start) {
                prop_assert_eq!((cells[0].ix, cells[0].iy), first);
            }
        }
    }
}
