//! The grid's parameters ([`GridConfig`]) and the update rules' settings.

use core::f64::consts::FRAC_PI_2;

use super::MAX_CELLS;
use crate::error::{ParamError, positive};
use crate::math::Vec2;

/// Beam-wide ("conical") variant of the HIMM update.
///
/// When [`GridConfig::conical`] is set, [`CertaintyGrid::update_ray`](super::CertaintyGrid::update_ray) treats a reading as a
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
    /// `"bayes"`: log-odds evidence with an unknown state ([`BayesUpdate`]); excludes
    /// [`GridConfig::conical`].
    Bayes(BayesUpdate),
}

/// Where the grid's evidence comes from (`grid.source`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum GridSource {
    /// `"sensor"`: each reading updates the grid by [`GridConfig::update`] (default).
    #[default]
    Sensor,
    /// `"truth"`: **a diagnostic oracle, for the simulator only.** Each reading writes the
    /// world's true occupancy into the cells of its cone up to its range (an echo's range
    /// and half a cell, or the maximum range without one) instead of the sensor's evidence
    /// ([`CertaintyGrid::write_truth`](super::CertaintyGrid::write_truth)): a cell that an
    /// obstacle reaches into reads [`GridConfig::occupied_cv`], any other 0. Same sensor,
    /// same schedule, same coverage: the ceiling of a perfect mapper. `update` is not
    /// applied.
    Truth {
        /// Half-angle of the cone written, radians, in `[0, pi/2]`; 0 writes the cells the
        /// axis crosses (exact rays).
        half_angle: f64,
    },
}

/// Log-odds evidence with an unknown state (`grid.update = "bayes"`), after Moravec & Elfes
/// (1985) and Elfes (1989): each cell holds the log-odds `L = ln(p / (1 - p))` that it is
/// occupied, clamped to `[logodds_min, logodds_max]`; a cell no reading has reached holds
/// the prior's, `ln(prior / (1 - prior))`, and is "unknown".
///
/// A reading from `origin` along `bearing` classifies each cell of its cone by its centre,
/// at angle `theta` from the axis and distance `d`, with the beam's two-way gain
/// `g = beam::gain(theta, half_angle)` ([`crate::beam`]):
/// - **free** (`d < r - cell_size / 2` with an echo at `r`, any `d` without one) and within
///   the reach of a small reflector there, `d <= clear_range * g`: had the cell been
///   occupied it would have answered with probability `p_detect * g`, and it did not:
///   `L += ln(1 - p_detect * g)`;
/// - **on the arc** (`|d - r| <= cell_size / 2`, and the cell holding the axis point at `r`):
///   the echo came from one reflector on the arc (Elfes 1989). Arc cell `i` answers with
///   the weight `a_i p_i` (`a_i = p_detect * g_i`, `p_i` its probability before the
///   reading), and with `p_false` the echo came from none (multipath, crosstalk): the echo is
///   `i`'s with the chance `q_i = a_i p_i / (p_false + sum_j a_j p_j)`, and then `i` is
///   occupied, else it keeps what it had: `p_i' = q_i + (1 - q_i) p_i`. An echo from an arc
///   of unknown cells is shared out over them; where the free evidence of other readings
///   has already emptied most of the arc, it condenses on the cells that are left.
///
/// Readings from one viewpoint are not independent (Konolige 1997, "Improved occupancy grids
/// for map building"): a turret's overlapping cones, or a ring's, see the same cells from
/// the same place. A viewpoint lasts while the sensor stays within one cell of where it
/// began and for at most [`BayesUpdate::VIEWPOINT_TIME`]; within one viewpoint each cell takes at most
/// one free and one occupied update, so standing still does not harden a phantom.
///
/// What the navigators read stays a certainty value: `CV = round(occupied_cv * L /
/// logodds_max)` for `L > 0` (more likely occupied than not), 0 otherwise: monotone in the
/// probability, and unknown cells read 0 like free ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BayesUpdate {
    /// The beam's -6 dB half-angle, radians, in `(0, pi/2]`: half of `sensor.beam_width`.
    pub half_angle: f64,
    /// Chance that an occupied cell on the axis, within reach, answers; in `(0, 1)`.
    pub p_detect: f64,
    /// Weight of "the echo came from no arc cell" (multipath, crosstalk) against an arc
    /// cell's `p_detect * gain * p`; in `(0, 1)`.
    pub p_false: f64,
    /// Probability that a cell nobody has seen is occupied, in `(0, 1)`: most of a world is
    /// free.
    pub prior: f64,
    /// On-axis range (m, `> 0`) out to which a small reflector answers: free evidence reaches
    /// `clear_range * g` at gain `g`, and never past the reading's maximum range. Default
    /// `+inf`: the sensor's maximum range.
    pub clear_range: f64,
    /// Lower clamp of the log-odds, below the prior's (default -4, p = 0.018): a cell known
    /// free becomes occupied again after a few echoes when something moves in.
    pub logodds_min: f32,
    /// Upper clamp of the log-odds, `> 0` (default 3.5, p = 0.97); the CV scale's top.
    pub logodds_max: f32,
    /// Triangulation of point-like reflectors (`grid.triangulate`); `None` = off (the
    /// default: on 800 generated worlds it moved VFH+ from 0.54 to 0.57 of arrivals and VFF
    /// not at all, inside the intervals).
    pub triangulation: Option<Triangulation>,
}

/// Points where the arcs meet (`grid.triangulate`, a feature of [`BayesUpdate`]): BARN's
/// cylinders, table legs, pillars and wall corners are point-like for a 55 degree beam. The
/// last [`Triangulation::WINDOW`] echoes are kept (pose, bearing, range, time); a new echo's
/// arc is intersected with the arc of each kept echo younger than `max_age` and taken at
/// least `baseline` away (Wijk & Christensen 2000, triangulation-based fusion). The points
/// that lie in both beams and agree within 1.5 cells with at least `confirm - 1` others
/// (`confirm` readings in all) are a reflector: the cell at their mean gains `boost`
/// log-odds, sharp, on top of the arc's share. An unconfirmed echo stays weak on its arc.
/// Walls come out as walls: their echoes' arcs meet along the wall, and the arc update marks
/// them as before.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangulation {
    /// Least distance between the two poses of a pair, m (default 0.15).
    pub baseline: f64,
    /// Oldest echo a new one is paired with, s (default 10).
    pub max_age: f64,
    /// Readings that must agree on a point, 2..: the new one and `confirm - 1` kept ones
    /// (default 2).
    pub confirm: u8,
    /// Log-odds a confirmed point's cell gains (default 1.5).
    pub boost: f32,
}

impl Triangulation {
    /// Echoes kept for pairing.
    pub const WINDOW: usize = super::triangulate::WINDOW;
}

impl Default for Triangulation {
    fn default() -> Self {
        Self {
            baseline: 0.15,
            max_age: 10.0,
            confirm: 2,
            boost: 1.5,
        }
    }
}

impl BayesUpdate {
    /// Longest a viewpoint lasts, s.
    pub const VIEWPOINT_TIME: f64 = 1.0;

    /// The log-odds of the prior, `ln(prior / (1 - prior))`.
    pub fn prior_logodds(&self) -> f64 {
        libm::log(self.prior / (1.0 - self.prior))
    }
}

impl Default for BayesUpdate {
    fn default() -> Self {
        Self {
            half_angle: 27.5_f64.to_radians(),
            p_detect: 0.9,
            p_false: 0.02,
            prior: 0.2,
            clear_range: f64::INFINITY,
            logodds_min: -4.0,
            logodds_max: 3.5,
            triangulation: None,
        }
    }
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

/// Parameters of a [`CertaintyGrid`](super::CertaintyGrid).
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
    /// The update rule: along the axis (the paper, default), the beam-aware cone, or
    /// log-odds evidence.
    pub update: GridUpdate,
    /// Where the evidence comes from: the readings (default) or the simulator's oracle.
    pub source: GridSource,
    /// The CV a cell known occupied reads with [`GridUpdate::Bayes`] or
    /// [`GridSource::Truth`], `1..=cv_max` (default `cv_max`): each navigator reads the CV
    /// on the scale that suits its law.
    pub occupied_cv: u8,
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
            source: GridSource::Sensor,
            occupied_cv: 15,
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
        if let GridUpdate::Bayes(b) = self.update {
            b.validate(self.conical)?;
        }
        if let GridSource::Truth { half_angle } = self.source
            && !(half_angle.is_finite() && (0.0..=FRAC_PI_2).contains(&half_angle))
        {
            return Err(ParamError::new(
                "grid.source.half_angle",
                half_angle,
                "an angle in [0, pi/2] radians",
            ));
        }
        if self.occupied_cv == 0 || self.occupied_cv > self.cv_max {
            return Err(ParamError::new(
                "grid.occupied_cv",
                f64::from(self.occupied_cv),
                "an integer in 1..=cv_max",
            ));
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

impl BayesUpdate {
    /// Check every field; errors name the `grid.*` key. `conical` is the grid's own.
    pub fn validate(&self, conical: Option<ConicalUpdate>) -> Result<(), ParamError> {
        if let Some(arc) = conical {
            return Err(ParamError::new(
                "grid.conical",
                arc.half_angle,
                "none with grid.update = \"bayes\" (the Bayesian update replaces the arc)",
            ));
        }
        let h = self.half_angle;
        if !(h.is_finite() && h > 0.0 && h <= FRAC_PI_2) {
            return Err(ParamError::new(
                "grid.update.half_angle",
                h,
                "an angle in (0, pi/2] radians",
            ));
        }
        for (key, p) in [
            ("grid.p_detect", self.p_detect),
            ("grid.p_false", self.p_false),
            ("grid.prior", self.prior),
        ] {
            if !(p > 0.0 && p < 1.0) {
                return Err(ParamError::new(key, p, "a probability in (0, 1)"));
            }
        }
        if self.clear_range.is_nan() || self.clear_range <= 0.0 {
            return Err(ParamError::new(
                "grid.clear_range",
                self.clear_range,
                "a range > 0 in metres",
            ));
        }
        let (lo, hi) = (self.logodds_min, self.logodds_max);
        let l0 = self.prior_logodds();
        if !(lo.is_finite() && f64::from(lo) < l0) {
            return Err(ParamError::new(
                "grid.logodds_min",
                f64::from(lo),
                "a finite log-odds below the prior's",
            ));
        }
        if !(hi.is_finite() && hi > 0.0) {
            return Err(ParamError::new(
                "grid.logodds_max",
                f64::from(hi),
                "a finite log-odds > 0",
            ));
        }
        if let Some(t) = self.triangulation {
            let _ = crate::error::non_negative("grid.triangulate.baseline", t.baseline)?;
            let _ = positive("grid.triangulate.max_age", t.max_age)?;
            if t.confirm < 2 {
                return Err(ParamError::new(
                    "grid.triangulate.confirm",
                    f64::from(t.confirm),
                    "an integer >= 2 (the new reading and at least one kept one)",
                ));
            }
            if !(t.boost.is_finite() && t.boost > 0.0) {
                return Err(ParamError::new(
                    "grid.triangulate.boost",
                    f64::from(t.boost),
                    "a finite log-odds > 0",
                ));
            }
        }
        Ok(())
    }
}
