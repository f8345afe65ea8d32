//! The grid's parameters ([`GridConfig`]) and the update rules' settings.

use core::f64::consts::FRAC_PI_2;

use super::MAX_CELLS;
use crate::error::{ParamError, positive};
use crate::math::Vec2;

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
