//! Scenario files: a whole simulation [`Setup`] written as TOML.
//!
//! A scenario names the robot, the target, the world of obstacles and every parameter of the
//! navigator, the sensor and the simulator. Every key is optional except
//! `target.position`; an omitted key takes the engine's default (the `Default` impls of the
//! config structs), so a file only says what it changes. All values are SI: metres, seconds,
//! radians. Scalar angle keys may instead be written in degrees with a `_deg` suffix
//! (`full_step_deg = 36`); giving both forms of one key is an error.
//!
//! ```
//! use vff_core::scenario::Scenario;
//! let text = "[target]\nposition = [2.0, 0.0]\n[sensor]\nkind = \"ideal\"\n";
//! let mut s = Scenario::from_toml_str(text, "demo.toml").unwrap();
//! s.set_override("controller.k1", "2").unwrap();
//! let setup = s.to_setup().unwrap();
//! assert_eq!(setup.navigator.controller.k1, 2.0);
//! let e = Scenario::from_toml_str("[controller]\nk3 = 1\n", "demo.toml").unwrap_err();
//! assert_eq!(e.to_string(), "demo.toml:2:1: unknown key `controller.k3`; did you mean `k2`?");
//! ```
//!
//! # How a file is read
//! 1. The text is parsed into a spanned TOML tree; syntax errors carry the parser's position.
//! 2. The tree is checked against the schema: unknown keys and sections (with an edit-distance
//!    suggestion), wrong value types, unknown choice strings. Each error carries the file
//!    name, the 1-based line and column, the key path (`world.obstacles[2].radius`), the
//!    value as written and what is allowed.
//! 3. The tree is deserialized with serde into the plain-data [`Scenario`]; the position of
//!    every key is kept beside it (it takes no part in equality).
//! 4. [`Scenario::to_setup`] builds the [`World`] and the configs, runs the engine's own
//!    validations and maps their errors ([`ParamError`] names, [`WorldError`] obstacle
//!    indices, [`SimError`]s) back to the key's position in the file.
//!
//! The scenario layer does no I/O: `world.map` is only recorded; the caller loads the ROS map
//! and hands it to [`Scenario::to_setup_with_map`].
#![allow(
    clippy::result_large_err,
    reason = "errors are built once on the cold set-up path; a flat struct is easiest to match"
)]

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt;

use serde::{Deserialize, Serialize};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::control::{ControllerParams, ObstacleSlowdown};
use crate::error::{ParamError, positive};
use crate::escape::{EscapeConfig, EscapeMode};
use crate::grid::{ConeUpdate, ConicalUpdate, Decay, GridConfig, GridUpdate};
use crate::math::{Pose2, Vec2};
use crate::navigator::{Method, NavigatorConfig, SensorLayoutConfig};
use crate::readings::ReadingConfig;
use crate::rosmap::OccupancyMap;
use crate::safety::SafetyConfig;
use crate::schedule::{ScheduleConfig, TargetedCenter};
use crate::sim::{RobotConfig, SensorKind, Setup, SimConfig, SimError, SimMode};
use crate::sonar::{EchoModel, SonarModel};
use crate::vff::{ForceSource, VffParams};
use crate::vfh::VfhParams;
use crate::world::{Motion, Obstacle, PathMode, Shape, World, WorldError, WorldErrorKind};

// ---------------------------------------------------------------------------------------------
// The data
// ---------------------------------------------------------------------------------------------

/// A scenario: the plain data of a scenario file. Every field is optional; `None` means the
/// engine's default. Build one with [`Scenario::from_toml_str`] (which also remembers where
/// each key was written, for error messages) or in code.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name, e.g. `"paper-fig2b"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// What the scenario shows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// `[robot]`.
    #[serde(skip_serializing_if = "is_default")]
    pub robot: RobotSection,
    /// `[target]`.
    #[serde(skip_serializing_if = "is_default")]
    pub target: TargetSection,
    /// `[controller]`.
    #[serde(skip_serializing_if = "is_default")]
    pub controller: ControllerSection,
    /// `[vff]`.
    #[serde(skip_serializing_if = "is_default")]
    pub vff: VffSection,
    /// `[sensor]`.
    #[serde(skip_serializing_if = "is_default")]
    pub sensor: SensorSection,
    /// `[schedule]` (scan schedule, sensor timing and the reading table).
    #[serde(skip_serializing_if = "is_default")]
    pub schedule: ScheduleSection,
    /// `[grid]`.
    #[serde(skip_serializing_if = "is_default")]
    pub grid: GridSection,
    /// `[sim]`.
    #[serde(skip_serializing_if = "is_default")]
    pub sim: SimSection,
    /// `[safety]`: the safety governor.
    #[serde(skip_serializing_if = "is_default")]
    pub safety: SafetySection,
    /// `[escape]`: trap detection and escape.
    #[serde(skip_serializing_if = "is_default")]
    pub escape: EscapeSection,
    /// `[navigator]`: the method.
    #[serde(skip_serializing_if = "is_default")]
    pub navigator: NavigatorSection,
    /// `[vfh]`: VFH+ parameters.
    #[serde(skip_serializing_if = "is_default")]
    pub vfh: VfhSection,
    /// `[world]` and `[[world.obstacles]]`.
    #[serde(skip_serializing_if = "is_default")]
    pub world: WorldSection,
    /// Where each key was written (not part of the data: always compares equal).
    #[serde(skip)]
    origin: Origin,
}

fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
}

/// `[robot]`: the start pose and the footprint.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// `start = [x, y, theta]`, m, m, rad. Default `[0, 0, 0]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<[f64; 3]>,
    /// Disc radius, m. Default 0.15.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
}

/// `[target]`: where to go.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetSection {
    /// `position = [x, y]`, m. Required.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<[f64; 2]>,
    /// Arrival distance, m (the controller's `goal_tolerance`). Default 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
}

/// `[controller]`: the steering and speed law.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Velocity constant, (m/s) per force unit. Default 0.5.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k1: Option<f64>,
    /// Steering constant, 1/s. Default 3.0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k2: Option<f64>,
    /// Speed limit, m/s. Default 0.3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v_max: Option<f64>,
    /// Turn-rate limit, rad/s. Default 2.0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub omega_max: Option<f64>,
    /// Time constant of the turn-rate low-pass, s. Default none (no filter).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steer_filter_tau: Option<f64>,
    /// Slow down in sharp turns. Default false.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turn_slowdown: Option<bool>,
    /// Repulsion magnitude (force units) at which the obstacle slow-down is full. Default
    /// none (no obstacle slow-down).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slowdown_repulsion: Option<f64>,
    /// Lowest speed fraction the slow-downs may leave, in `[0, 1]`. Default 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_speed_fraction: Option<f64>,
}

/// `vff.force_source` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ForceSourceName {
    /// `"grid"`.
    Grid,
    /// `"readings"`.
    Readings,
    /// `"both"`.
    Both,
}

/// `[vff]`: the force law.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VffSection {
    /// Attractive force magnitude `Fct`. Default 1.0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fct: Option<f64>,
    /// Repulsive constant `Fcr`. Default 0.01.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fcr: Option<f64>,
    /// Active window side, cells, odd. Default 33.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<i64>,
    /// `"grid"` (default), `"readings"` or `"both"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_source: Option<ForceSourceName>,
    /// Smallest distance in `C / d^2`, m. Default 0.05.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_distance: Option<f64>,
    /// Goal-scaled repulsion (Ge & Cui 2000): within this distance of the target (m) the
    /// repulsion is scaled by `(d_goal / D)^2`. Default none (off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_repulsion_distance: Option<f64>,
}

/// `schedule.targeted_center` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetedCenterName {
    /// `"target"`: about the line to the target (the paper's).
    Target,
    /// `"travel"`: about the direction the robot is steering to.
    Travel,
}

/// `navigator.method` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MethodName {
    /// `"vff"`: the paper's Virtual Force Field.
    #[serde(rename = "vff")]
    Vff,
    /// `"vfh+"`: VFH+ on the same grid.
    #[serde(rename = "vfh+")]
    VfhPlus,
}

/// `[navigator]`: which method turns the grid into a heading.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigatorSection {
    /// `"vff"` (default) or `"vfh+"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<MethodName>,
}

/// `[vfh]`: VFH+ (see `vff_core::vfh`). Every key defaults to [`VfhParams::default`]'s value.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VfhSection {
    /// Sector width, rad. Default 5 degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sector_width: Option<f64>,
    /// `sector_width` in degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sector_width_deg: Option<f64>,
    /// Active window side, cells, odd. Default 21.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<i64>,
    /// Clearance added to the robot radius, m. Default 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safety_distance: Option<f64>,
    /// Below this a sector is free. Default 40.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threshold_low: Option<f64>,
    /// Above this a sector is blocked. Default 80.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threshold_high: Option<f64>,
    /// Openings wider than this many sectors are wide. Default 16.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wide_sectors: Option<i64>,
    /// Weight of the angle to the target. Default 5.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu1: Option<f64>,
    /// Weight of the angle to the heading. Default 2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu2: Option<f64>,
    /// Weight of the angle to the previous direction. Default 2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu3: Option<f64>,
    /// Histogram value in the chosen direction at which the speed reaches its floor.
    /// Default 200.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed_density: Option<f64>,
}

/// `escape.mode` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EscapeModeName {
    /// `"off"`: the published VFF.
    Off,
    /// `"wall-follow"`: boundary following with Bug2's leaving rule.
    WallFollow,
}

/// `[safety]`: the safety governor (see `vff_core::safety`). Every key defaults to
/// [`SafetyConfig::default`]'s value.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySection {
    /// Limit the speed to what the readings back. Default true (false in continuous mode).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub enabled: Option<bool>,
    /// Braking deceleration, m/s^2. Default 0.5.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deceleration: Option<f64>,
    /// Clearance kept at the stopping point, m. Default 0.05.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
    /// Time before braking takes effect, s. Default 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reaction_time: Option<f64>,
    /// Readings older than this show nothing free, s. Default 12.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_age: Option<f64>,
    /// Speed at which something unseen may enter space seen free, m/s. Default 0.05.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub obstacle_speed: Option<f64>,
    /// How far a reading without echo counts as free, m. Default 2.0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub no_echo_range: Option<f64>,
    /// The free range of a reading stops this short of its echo, m. Default 0.05.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub echo_margin: Option<f64>,
    /// The farthest any reading counts as free, m. Default: the sonar's diffuse range with
    /// the acoustic echo model, no limit otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_range: Option<f64>,
    /// Certainty value from which a grid cell is an obstacle to the governor. Default 3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub occupied_cv: Option<i64>,
}

/// `[escape]`: trap detection and escape (see `vff_core::escape`). Every key defaults to
/// [`EscapeConfig::default`]'s value.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EscapeSection {
    /// `"off"` (default) or `"wall-follow"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<EscapeModeName>,
    /// Seconds without progress that make a trap. Default 8.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<f64>,
    /// Progress toward the target that counts, m. Default 0.25.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub progress: Option<f64>,
    /// Distance kept between the robot's disc and the boundary, m. Default 0.2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub follow_distance: Option<f64>,
    /// How far around the robot the boundary is looked for, m. Default 2.0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sense_range: Option<f64>,
    /// Distance from the hit-target line that counts as on it, m. Default 0.15.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line_tolerance: Option<f64>,
    /// How much closer than the hit point the robot must be to leave, m. Default 0.2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leave_gain: Option<f64>,
    /// Following longer than this counts as going all the way round, s. Default 60.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_follow_time: Option<f64>,
    /// Speed while following, fraction of `controller.v_max`. Default 0.6.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub follow_speed: Option<f64>,
    /// Certainty value from which a cell is part of a boundary. Default 3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub occupied_cv: Option<i64>,
}

/// `sensor.kind` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorKindName {
    /// `"rotating"`: one sonar on a stepper turret.
    Rotating,
    /// `"ring"`: `count` fixed sonars.
    Ring,
    /// `"ideal"`: `count` exact instantaneous rays.
    Ideal,
}

/// `[sensor]`: the sensor arrangement and the sonar model.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSection {
    /// `"rotating"` (default), `"ring"` or `"ideal"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kind: Option<SensorKindName>,
    /// Number of sonars / rays for `ring` and `ideal`, 1..=360. Default 12.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count: Option<i64>,
    /// Full beam width, rad. Default 55 degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beam_width: Option<f64>,
    /// `beam_width` in degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beam_width_deg: Option<f64>,
    /// Sub-rays sampling the cone. Default 15.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rays: Option<i64>,
    /// Minimum range, m. Default 0.03.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_range: Option<f64>,
    /// Maximum range, m. Default 6.0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_range: Option<f64>,
    /// Reading resolution, m. Default 0.01.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quantum: Option<f64>,
    /// Gaussian range noise, m. Default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_std: Option<f64>,
    /// Probability of a lost echo. Default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub miss_probability: Option<f64>,
    /// `"acoustic"` (default: specular surfaces, edges, corners, the beam pattern, ring
    /// crosstalk) or `"nearest"` (the nearest surface anywhere in the cone).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub echo_model: Option<EchoModelName>,
    /// Largest angle between a sub-ray and a surface normal that still answers, rad.
    /// Default 10 degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub critical_angle: Option<f64>,
    /// `critical_angle` in degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub critical_angle_deg: Option<f64>,
    /// Relative strength of an edge's echo, in [0, 1]. Default 0.25.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edge_strength: Option<f64>,
    /// Relative strength of the diffuse echo every surface gives, in [0, 1]. Default 0.25.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diffuse_strength: Option<f64>,
    /// A ring fired in this many interleaved groups. Default 1 (all together).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub firing_groups: Option<i64>,
}

/// `sensor.echo_model` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EchoModelName {
    /// `"acoustic"`.
    Acoustic,
    /// `"nearest"`.
    Nearest,
}

/// `[schedule]`: the scan schedule, the sensor timing and the reading table.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleSection {
    /// A full scan every n-th cycle. Default 5.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub full_every: Option<i64>,
    /// Full-scan step, rad. Default 36 degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub full_step: Option<f64>,
    /// `full_step` in degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub full_step_deg: Option<f64>,
    /// Readings per targeted cycle. Default 3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub targeted_count: Option<i64>,
    /// Span of a targeted cycle, rad. Default 54 degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub targeted_span: Option<f64>,
    /// `targeted_span` in degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub targeted_span_deg: Option<f64>,
    /// Angular resolution of the reading table: a reading supersedes the earlier cycles'
    /// entries within half of 360 / `directions` degrees of its bearing. Default 10 for the
    /// rotating sonar, `sensor.count` for a ring or the ideal sensor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub directions: Option<i64>,
    /// Weight of a reading-table entry not refreshed this cycle. Default 0.5.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extrapolated_weight: Option<f64>,
    /// Readings older than this (s) are dropped from the table. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_age: Option<f64>,
    /// Time of one ranging, s. Default 0.065.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ranging_time: Option<f64>,
    /// Turret motor steps per turn. Default 4096.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turret_steps_per_turn: Option<f64>,
    /// Turret step rate, steps/s. Default 800.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turret_step_rate: Option<f64>,
    /// Settle time after a turret move, s. Default 0.02.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settle_time: Option<f64>,
    /// What targeted readings are centred on: `"target"` (the paper's) or `"travel"` (the
    /// direction the robot steers to). Default `"travel"` with the safety governor on,
    /// `"target"` with it off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub targeted_center: Option<TargetedCenterName>,
}

/// `grid.conical`: `true` (the SRF-08's 27.5 degree half-angle), `false`, or a half-angle (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ConicalSetting {
    /// `true` / `false`.
    Enabled(bool),
    /// A half-angle, rad.
    HalfAngle(f64),
}

/// `grid.update` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GridUpdateName {
    /// `"axis"`: HIMM along the acoustic axis (the paper); with `grid.conical`, the
    /// unweighted arc.
    Axis,
    /// `"cone"`: the beam-aware update over the whole cone ([`crate::grid::ConeUpdate`]).
    Cone,
}

/// The grid update a sensor of `kind` gets when `grid.update` is not given: `"cone"` for the
/// two sonars (the rotating one and the ring, whose beam is 55 degrees wide), `"axis"` for
/// the ideal sensor's exact rays (the paper's update).
///
/// ```
/// use vff_core::scenario::{GridUpdateName, SensorKindName, default_grid_update};
/// assert_eq!(default_grid_update(SensorKindName::Ideal), GridUpdateName::Axis);
/// assert_eq!(default_grid_update(SensorKindName::Rotating), GridUpdateName::Cone);
/// ```
pub fn default_grid_update(kind: SensorKindName) -> GridUpdateName {
    match kind {
        // Measured on the generated suite (issue 17): with the acoustic sensor and the
        // governor the cone update reaches 0.28 against the axis update's 0.16 for the
        // rotating sonar with VFF (0.24 against 0.18 with VFH+); the ring ties (0.00 and
        // 0.02 either way), and its transducers are the same SRF-08s, so it takes the same
        // update.
        SensorKindName::Rotating | SensorKindName::Ring => GridUpdateName::Cone,
        // The ideal sensor's exact rays: the paper's axis update.
        SensorKindName::Ideal => GridUpdateName::Axis,
    }
}

/// `[grid]`: the certainty grid.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridSection {
    /// Cell side, m. Default 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cell_size: Option<f64>,
    /// Largest certainty value, 1..=255. Default 15.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cv_max: Option<i64>,
    /// HIMM increment. Default 3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub increment: Option<i64>,
    /// HIMM decrement. Default 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decrement: Option<i64>,
    /// Lower-left corner `[x, y]`, m. Default: automatic (see [`GridSection::margin`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 2]>,
    /// Cells along x. Default: automatic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<i64>,
    /// Cells along y. Default: automatic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<i64>,
    /// Margin (m) of the automatic grid around the world's bounds, the start and the target.
    /// Default 2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
    /// Conical (beam-wide) update. Default false.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub conical: Option<ConicalSetting>,
    /// Conical update with this half-angle in degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub conical_deg: Option<f64>,
    /// The update rule: `"axis"` or `"cone"` (half-angle `sensor.beam_width / 2`). Default:
    /// [`default_grid_update`] of `sensor.kind`. `"cone"` excludes `conical`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub update: Option<GridUpdateName>,
    /// CV removed per decay interval; giving it (or `decay_interval`) enables decay.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decay_amount: Option<i64>,
    /// Decay interval, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decay_interval: Option<f64>,
}

/// `sim.mode` as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SimModeName {
    /// `"sampled"`.
    Sampled,
    /// `"continuous"`.
    Continuous,
}

/// `[sim]`: the simulator.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSection {
    /// `"sampled"` (default) or `"continuous"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<SimModeName>,
    /// Control period, s. Default 0.05.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    /// Time limit, s. Default 120.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_max: Option<f64>,
    /// RK23 relative tolerance. Default 1e-3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    /// RK23 absolute tolerance. Default 1e-6.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atol: Option<f64>,
    /// Noise seed, `>= 0`. Default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<i64>,
    /// Stuck detection time, s. Default 20.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stuck_time: Option<f64>,
    /// Stuck detection progress, m. Default 0.05.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stuck_distance: Option<f64>,
    /// Time simulated after arrival, s. Default 2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub after_arrival: Option<f64>,
    /// Turn rate counted by the zigzag index, rad/s. Default 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zigzag_threshold: Option<f64>,
}

/// `[world]`: a ROS map and a list of obstacles.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldSection {
    /// Path of a ROS `map.yaml` (relative to the scenario file); loaded by the caller.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub map: Option<String>,
    /// Whether the map's unknown cells are obstacles. Default false.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unknown_is_obstacle: Option<bool>,
    /// `[[world.obstacles]]`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<ObstacleSpec>,
}

/// An obstacle's (or a cluster shape's) `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObstacleKind {
    /// `center`, `radius`.
    Circle,
    /// `center`, `size = [w, h]` or `half_extents`, `angle`.
    Box,
    /// A wall `from` -> `to`.
    Segment,
    /// Walls through `points`, `closed` or not.
    Polyline,
    /// A solid simple polygon through `points` (convex or not).
    Polygon,
    /// Several `shapes` moved together.
    Cluster,
}

impl ObstacleKind {
    /// The name in scenario files.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Circle => "circle",
            Self::Box => "box",
            Self::Segment => "segment",
            Self::Polyline => "polyline",
            Self::Polygon => "polygon",
            Self::Cluster => "cluster",
        }
    }

    fn keys(&self) -> &'static [&'static str] {
        match self {
            Self::Circle => &["center", "radius"],
            Self::Box => &["center", "size", "half_extents", "angle", "angle_deg"],
            Self::Segment => &["from", "to"],
            Self::Polyline => &["points", "closed"],
            Self::Polygon => &["points"],
            Self::Cluster => &["shapes"],
        }
    }
}

/// `world.obstacles.mode`: how a waypoint path continues.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PathModeName {
    /// `"loop"` (default).
    Loop,
    /// `"pingpong"`.
    Pingpong,
}

/// One `[[world.obstacles]]` entry, or one shape of a cluster (which takes no `name`,
/// motion or `shapes`). Only the keys of its `kind` may be given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// The shape kind.
    pub kind: ObstacleKind,
    /// Optional name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Centre `[x, y]`, m (circle, box).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<[f64; 2]>,
    /// Radius, m (circle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Full side lengths `[w, h]`, m (box).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f64; 2]>,
    /// Half side lengths, m (box; instead of `size`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_extents: Option<[f64; 2]>,
    /// Rotation, rad (box). Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<f64>,
    /// Rotation in degrees (box).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    /// Wall start `[x, y]`, m (segment).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<[f64; 2]>,
    /// Wall end `[x, y]`, m (segment).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<[f64; 2]>,
    /// Vertices, m (polyline, polygon).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<[f64; 2]>>,
    /// Closed polyline (a room). Default false.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closed: Option<bool>,
    /// The shapes of a cluster.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shapes: Option<Vec<ObstacleSpec>>,
    /// Constant velocity `[vx, vy]`, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 2]>,
    /// Waypoint path `[[x, y], ...]`, m; the obstacle is where it is written at the first one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoints: Option<Vec<[f64; 2]>>,
    /// Speed along the waypoints, m/s (required with `waypoints`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// `"loop"` (default) or `"pingpong"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<PathModeName>,
}

impl ObstacleSpec {
    /// An obstacle of `kind` with no other key given.
    pub fn new(kind: ObstacleKind) -> Self {
        Self {
            kind,
            name: None,
            center: None,
            radius: None,
            size: None,
            half_extents: None,
            angle: None,
            angle_deg: None,
            from: None,
            to: None,
            points: None,
            closed: None,
            shapes: None,
            velocity: None,
            waypoints: None,
            speed: None,
            mode: None,
        }
    }

    /// The keys given (not `None`), besides `kind`.
    fn given(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        let mut add = |on: bool, k: &'static str| {
            if on {
                v.push(k);
            }
        };
        add(self.name.is_some(), "name");
        add(self.center.is_some(), "center");
        add(self.radius.is_some(), "radius");
        add(self.size.is_some(), "size");
        add(self.half_extents.is_some(), "half_extents");
        add(self.angle.is_some(), "angle");
        add(self.angle_deg.is_some(), "angle_deg");
        add(self.from.is_some(), "from");
        add(self.to.is_some(), "to");
        add(self.points.is_some(), "points");
        add(self.closed.is_some(), "closed");
        add(self.shapes.is_some(), "shapes");
        add(self.velocity.is_some(), "velocity");
        add(self.waypoints.is_some(), "waypoints");
        add(self.speed.is_some(), "speed");
        add(self.mode.is_some(), "mode");
        v
    }
}

// ---------------------------------------------------------------------------------------------
// Where keys were written
// ---------------------------------------------------------------------------------------------

/// Where one key's value was written.
#[derive(Debug, Clone)]
struct Loc {
    /// Key path, e.g. `controller.k1` or `world.obstacles[0]`.
    path: String,
    /// File name (or `--set` for an override).
    file: String,
    /// 1-based line.
    line: usize,
    /// 1-based column (characters).
    column: usize,
    /// The value's text as written.
    raw: String,
}

/// The positions of a scenario's keys. Always compares equal: it is not part of the data.
#[derive(Debug, Clone, Default)]
struct Origin {
    file: String,
    locs: Vec<Loc>,
}

impl PartialEq for Origin {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Origin {
    fn exact(&self, path: &str) -> Option<&Loc> {
        self.locs.iter().find(|l| l.path == path)
    }

    /// The location of `path`, or of its nearest written ancestor (then without the raw text).
    fn lookup(&self, path: &str) -> (Option<&Loc>, bool) {
        if let Some(l) = self.exact(path) {
            return (Some(l), true);
        }
        let mut p = path;
        while let Some(cut) = p.rfind(['.', '[']) {
            p = &p[..cut];
            if let Some(l) = self.exact(p) {
                return (Some(l), false);
            }
        }
        (None, false)
    }

    /// Forget `path` and everything under it.
    fn forget(&mut self, path: &str) {
        self.locs.retain(|l| {
            !(l.path == path
                || (l.path.starts_with(path)
                    && matches!(l.path.as_bytes().get(path.len()), Some(b'.' | b'['))))
        });
    }
}

/// The line starts of a text, built once, so that the line and column of each of the
/// checker's many offsets costs a binary search instead of a scan from the start of the
/// file (which made `vff check` quadratic in the number of values).
struct LineIndex<'a> {
    text: &'a str,
    /// Byte offset where each line starts (the first is 0).
    starts: Vec<usize>,
    /// The last position asked for: `(byte offset, its line's start, its column)`. Offsets
    /// come mostly in increasing order, so a column on a long line (a 1e6-point polygon
    /// written on one line) is counted on from there, not from the line's start.
    last: core::cell::Cell<(usize, usize, usize)>,
}

impl<'a> LineIndex<'a> {
    fn new(text: &'a str) -> Self {
        let mut starts = Vec::with_capacity(text.len() / 32 + 1);
        starts.push(0);
        starts.extend(
            text.bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i + 1),
        );
        Self {
            text,
            starts,
            last: core::cell::Cell::new((0, 0, 1)),
        }
    }

    /// 1-based line and column (in characters) of byte `offset`.
    fn line_col(&self, offset: usize) -> (usize, usize) {
        let text = self.text;
        let mut off = offset.min(text.len());
        while !text.is_char_boundary(off) {
            off -= 1;
        }
        // The line: the last start at or before `off`.
        let line = self.starts.partition_point(|&s| s <= off);
        let start = self.starts[line - 1];
        let (last_off, last_start, last_col) = self.last.get();
        let column = if last_start == start && last_off <= off {
            last_col + text[last_off..off].chars().count()
        } else {
            text[start..off].chars().count() + 1
        };
        self.last.set((off, start, column));
        (line, column)
    }
}

/// The value text in `span`, shortened to one line of at most 60 characters.
fn raw_text(text: &str, span: core::ops::Range<usize>) -> String {
    let s = text.get(span).unwrap_or("").trim();
    let first = s.lines().next().unwrap_or("");
    if first.chars().count() > 60 || first.len() < s.len() {
        let short: String = first.chars().take(57).collect();
        format!("{short}...")
    } else {
        first.to_owned()
    }
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// What kind of problem a [`ScenarioError`] reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScenarioErrorKind {
    /// The text is not valid TOML.
    Syntax,
    /// A key or section not in the schema; `suggestion` is the nearest known key.
    UnknownKey {
        /// The nearest known key at that level, if one is close.
        suggestion: Option<String>,
    },
    /// A value of the wrong TOML type.
    WrongType,
    /// A required key is missing.
    Missing,
    /// Two keys that exclude each other, or a key that does not apply here.
    Conflict,
    /// A value out of its allowed range (the engine's validations included).
    Invalid,
}

/// An error in a scenario, located in its file.
///
/// Displays as `file:line:column: key = value: message`, e.g.
/// `paper.toml:12:6: controller.k1 = -3: expected a finite number >= 0`; the position is left
/// out when unknown (a key that was not written), the value when it was not written.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file name (`--set` for a command-line override).
    pub file: String,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// 1-based column (in characters), if known.
    pub column: Option<usize>,
    /// The key path, e.g. `controller.k1` or `world.obstacles[2].radius` (empty for syntax
    /// errors).
    pub key: String,
    /// The value as written, if it was written.
    pub value: Option<String>,
    /// What went wrong / what is allowed, e.g. `expected a finite number >= 0`.
    pub message: String,
    /// The kind of problem.
    pub kind: ScenarioErrorKind,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        write!(f, ": ")?;
        match (&self.kind, &self.value) {
            (ScenarioErrorKind::Syntax | ScenarioErrorKind::UnknownKey { .. }, _) => {
                write!(f, "{}", self.message)
            }
            _ if self.key.is_empty() => write!(f, "{}", self.message),
            (_, Some(v)) => write!(f, "{} = {}: {}", self.key, v, self.message),
            (_, None) => write!(f, "{}: {}", self.key, self.message),
        }
    }
}

impl core::error::Error for ScenarioError {}

// ---------------------------------------------------------------------------------------------
// The schema
// ---------------------------------------------------------------------------------------------

/// The TOML type a key takes.
#[derive(Debug, Clone, Copy)]
enum Ty {
    Num,
    Int,
    Bool,
    Str,
    Choice(&'static [&'static str]),
    Vec2,
    Pose,
    NumOrBool,
    Points,
    Table(&'static [Field]),
    Obstacles,
    Shapes,
}

impl Ty {
    fn expected(&self) -> String {
        match self {
            Ty::Num => "a number".into(),
            Ty::Int => "an integer".into(),
            Ty::Bool => "a boolean (true or false)".into(),
            Ty::Str => "a string".into(),
            Ty::Choice(c) => {
                let list: Vec<String> = c.iter().map(|s| format!("\"{s}\"")).collect();
                format!("one of {}", list.join(", "))
            }
            Ty::Vec2 => "an array of 2 numbers [x, y]".into(),
            Ty::Pose => "an array of 3 numbers [x, y, theta]".into(),
            Ty::NumOrBool => "true, false or a half-angle in radians".into(),
            Ty::Points => "an array of [x, y] points".into(),
            Ty::Table(_) => "a table".into(),
            Ty::Obstacles => "an array of tables ([[world.obstacles]])".into(),
            Ty::Shapes => "an array of shape tables ({ kind = ..., ... })".into(),
        }
    }
}

/// One key of the schema.
#[derive(Debug, Clone, Copy)]
struct Field {
    key: &'static str,
    ty: Ty,
}

const fn f(key: &'static str, ty: Ty) -> Field {
    Field { key, ty }
}

const ROBOT: &[Field] = &[f("start", Ty::Pose), f("radius", Ty::Num)];
const TARGET: &[Field] = &[f("position", Ty::Vec2), f("tolerance", Ty::Num)];
const CONTROLLER: &[Field] = &[
    f("k1", Ty::Num),
    f("k2", Ty::Num),
    f("v_max", Ty::Num),
    f("omega_max", Ty::Num),
    f("steer_filter_tau", Ty::Num),
    f("turn_slowdown", Ty::Bool),
    f("slowdown_repulsion", Ty::Num),
    f("min_speed_fraction", Ty::Num),
];
const VFF: &[Field] = &[
    f("fct", Ty::Num),
    f("fcr", Ty::Num),
    f("window", Ty::Int),
    f("force_source", Ty::Choice(&["grid", "readings", "both"])),
    f("min_distance", Ty::Num),
    f("goal_repulsion_distance", Ty::Num),
];
const SENSOR: &[Field] = &[
    f("kind", Ty::Choice(&["rotating", "ring", "ideal"])),
    f("count", Ty::Int),
    f("beam_width", Ty::Num),
    f("beam_width_deg", Ty::Num),
    f("rays", Ty::Int),
    f("min_range", Ty::Num),
    f("max_range", Ty::Num),
    f("quantum", Ty::Num),
    f("noise_std", Ty::Num),
    f("miss_probability", Ty::Num),
    f("echo_model", Ty::Choice(&["acoustic", "nearest"])),
    f("critical_angle", Ty::Num),
    f("critical_angle_deg", Ty::Num),
    f("edge_strength", Ty::Num),
    f("diffuse_strength", Ty::Num),
    f("firing_groups", Ty::Int),
];
const SCHEDULE: &[Field] = &[
    f("full_every", Ty::Int),
    f("full_step", Ty::Num),
    f("full_step_deg", Ty::Num),
    f("targeted_count", Ty::Int),
    f("targeted_span", Ty::Num),
    f("targeted_span_deg", Ty::Num),
    f("directions", Ty::Int),
    f("extrapolated_weight", Ty::Num),
    f("max_age", Ty::Num),
    f("ranging_time", Ty::Num),
    f("turret_steps_per_turn", Ty::Num),
    f("turret_step_rate", Ty::Num),
    f("settle_time", Ty::Num),
    f("targeted_center", Ty::Choice(&["target", "travel"])),
];
const SAFETY: &[Field] = &[
    f("enabled", Ty::Bool),
    f("deceleration", Ty::Num),
    f("margin", Ty::Num),
    f("reaction_time", Ty::Num),
    f("max_age", Ty::Num),
    f("obstacle_speed", Ty::Num),
    f("no_echo_range", Ty::Num),
    f("echo_margin", Ty::Num),
    f("free_range", Ty::Num),
    f("occupied_cv", Ty::Int),
];
const NAVIGATOR: &[Field] = &[f("method", Ty::Choice(&["vff", "vfh+"]))];
const VFH: &[Field] = &[
    f("sector_width", Ty::Num),
    f("sector_width_deg", Ty::Num),
    f("window", Ty::Int),
    f("safety_distance", Ty::Num),
    f("threshold_low", Ty::Num),
    f("threshold_high", Ty::Num),
    f("wide_sectors", Ty::Int),
    f("mu1", Ty::Num),
    f("mu2", Ty::Num),
    f("mu3", Ty::Num),
    f("speed_density", Ty::Num),
];
const ESCAPE: &[Field] = &[
    f("mode", Ty::Choice(&["off", "wall-follow"])),
    f("window", Ty::Num),
    f("progress", Ty::Num),
    f("follow_distance", Ty::Num),
    f("sense_range", Ty::Num),
    f("line_tolerance", Ty::Num),
    f("leave_gain", Ty::Num),
    f("max_follow_time", Ty::Num),
    f("follow_speed", Ty::Num),
    f("occupied_cv", Ty::Int),
];
const GRID: &[Field] = &[
    f("cell_size", Ty::Num),
    f("cv_max", Ty::Int),
    f("increment", Ty::Int),
    f("decrement", Ty::Int),
    f("origin", Ty::Vec2),
    f("width", Ty::Int),
    f("height", Ty::Int),
    f("margin", Ty::Num),
    f("conical", Ty::NumOrBool),
    f("conical_deg", Ty::Num),
    f("update", Ty::Choice(&["axis", "cone"])),
    f("decay_amount", Ty::Int),
    f("decay_interval", Ty::Num),
];
const SIM: &[Field] = &[
    f("mode", Ty::Choice(&["sampled", "continuous"])),
    f("control_period", Ty::Num),
    f("t_max", Ty::Num),
    f("rtol", Ty::Num),
    f("atol", Ty::Num),
    f("seed", Ty::Int),
    f("stuck_time", Ty::Num),
    f("stuck_distance", Ty::Num),
    f("after_arrival", Ty::Num),
    f("zigzag_threshold", Ty::Num),
];
const WORLD: &[Field] = &[
    f("map", Ty::Str),
    f("unknown_is_obstacle", Ty::Bool),
    f("obstacles", Ty::Obstacles),
];
const KINDS: &[&str] = &["circle", "box", "segment", "polyline", "polygon", "cluster"];
const OBSTACLE: &[Field] = &[
    f("kind", Ty::Choice(KINDS)),
    f("name", Ty::Str),
    f("center", Ty::Vec2),
    f("radius", Ty::Num),
    f("size", Ty::Vec2),
    f("half_extents", Ty::Vec2),
    f("angle", Ty::Num),
    f("angle_deg", Ty::Num),
    f("from", Ty::Vec2),
    f("to", Ty::Vec2),
    f("points", Ty::Points),
    f("closed", Ty::Bool),
    f("shapes", Ty::Shapes),
    f("velocity", Ty::Vec2),
    f("waypoints", Ty::Points),
    f("speed", Ty::Num),
    f("mode", Ty::Choice(&["loop", "pingpong"])),
];
const TOP: &[Field] = &[
    f("name", Ty::Str),
    f("description", Ty::Str),
    f("robot", Ty::Table(ROBOT)),
    f("target", Ty::Table(TARGET)),
    f("controller", Ty::Table(CONTROLLER)),
    f("vff", Ty::Table(VFF)),
    f("sensor", Ty::Table(SENSOR)),
    f("schedule", Ty::Table(SCHEDULE)),
    f("grid", Ty::Table(GRID)),
    f("sim", Ty::Table(SIM)),
    f("safety", Ty::Table(SAFETY)),
    f("escape", Ty::Table(ESCAPE)),
    f("navigator", Ty::Table(NAVIGATOR)),
    f("vfh", Ty::Table(VFH)),
    f("world", Ty::Table(WORLD)),
];

/// Levenshtein distance between `a` and `b` (characters).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = alloc::vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        core::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The nearest of `candidates` to `word`, if it is close (at most 2 edits, or a third of
/// the word).
fn suggest<'a>(word: &str, candidates: impl Iterator<Item = &'a str>) -> Option<String> {
    let limit = 2.max(word.chars().count() / 3);
    // Ties go to the candidate whose characters are nearest in code point (`k3` -> `k2`).
    let gap = |c: &str| -> u32 {
        word.chars()
            .zip(c.chars())
            .map(|(a, b)| u32::from(a).abs_diff(u32::from(b)))
            .sum()
    };
    candidates
        .map(|c| (edit_distance(word, c), gap(c), c))
        .filter(|(d, _, _)| *d <= limit)
        .min_by_key(|(d, g, _)| (*d, *g))
        .map(|(_, _, c)| c.to_owned())
}

fn type_name(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a datetime",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

fn join_key(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_owned()
    } else {
        format!("{parent}.{key}")
    }
}

/// Checks a spanned TOML tree against the schema and records where every key was written.
struct Checker<'a> {
    text: &'a str,
    lines: LineIndex<'a>,
    file: &'a str,
    locs: Vec<Loc>,
}

impl Checker<'_> {
    fn error(
        &self,
        offset: usize,
        key: &str,
        value: Option<String>,
        kind: ScenarioErrorKind,
        message: String,
    ) -> ScenarioError {
        let (line, column) = self.lines.line_col(offset);
        ScenarioError {
            file: self.file.to_owned(),
            line: Some(line),
            column: Some(column),
            key: key.to_owned(),
            value,
            message,
            kind,
        }
    }

    /// Remember where `path` was written; `leaf` values keep their text for messages.
    fn record(&mut self, path: &str, span: core::ops::Range<usize>, leaf: bool) {
        let (line, column) = self.lines.line_col(span.start);
        self.locs.push(Loc {
            path: path.to_owned(),
            file: self.file.to_owned(),
            line,
            column,
            raw: if leaf {
                raw_text(self.text, span)
            } else {
                String::new()
            },
        });
    }

    fn table(
        &mut self,
        path: &str,
        table: &DeTable<'_>,
        fields: &[Field],
    ) -> Result<(), ScenarioError> {
        // Check in the order written, so the first problem in the file is reported.
        let mut entries: Vec<_> = table.iter().collect();
        entries.sort_by_key(|(k, _)| k.span().start);
        for (k, v) in entries {
            let key: &str = k.get_ref();
            let full = join_key(path, key);
            let Some(field) = fields.iter().find(|fd| fd.key == key) else {
                let suggestion = suggest(key, fields.iter().map(|fd| fd.key));
                let what = if path.is_empty() && matches!(v.get_ref(), DeValue::Table(_)) {
                    format!("unknown section `[{full}]`")
                } else {
                    format!("unknown key `{full}`")
                };
                let message = match &suggestion {
                    Some(s) => format!("{what}; did you mean `{s}`?"),
                    None => {
                        let known: Vec<&str> = fields.iter().map(|fd| fd.key).collect();
                        format!("{what}; known keys here: {}", known.join(", "))
                    }
                };
                return Err(self.error(
                    k.span().start,
                    &full,
                    None,
                    ScenarioErrorKind::UnknownKey { suggestion },
                    message,
                ));
            };
            self.value(&full, v, field.ty)?;
        }
        Ok(())
    }

    fn wrong_type(&self, path: &str, v: &Spanned<DeValue<'_>>, ty: Ty) -> ScenarioError {
        self.error(
            v.span().start,
            path,
            Some(raw_text(self.text, v.span())),
            ScenarioErrorKind::WrongType,
            format!("expected {}, got {}", ty.expected(), type_name(v.get_ref())),
        )
    }

    fn numbers(v: &Spanned<DeValue<'_>>, n: usize) -> bool {
        match v.get_ref() {
            DeValue::Array(a) if a.len() == n => a
                .iter()
                .all(|x| matches!(x.get_ref(), DeValue::Integer(_) | DeValue::Float(_))),
            _ => false,
        }
    }

    fn value(&mut self, path: &str, v: &Spanned<DeValue<'_>>, ty: Ty) -> Result<(), ScenarioError> {
        let ok = match (ty, v.get_ref()) {
            (Ty::Num, DeValue::Integer(_) | DeValue::Float(_))
            | (Ty::Int, DeValue::Integer(_))
            | (Ty::Bool, DeValue::Boolean(_))
            | (Ty::Str, DeValue::String(_))
            | (Ty::NumOrBool, DeValue::Integer(_) | DeValue::Float(_) | DeValue::Boolean(_)) => {
                true
            }
            (Ty::Choice(options), DeValue::String(s)) => {
                if !options.contains(&s.as_ref()) {
                    let hint = match suggest(s, options.iter().copied()) {
                        Some(c) => format!("; did you mean \"{c}\"?"),
                        None => String::new(),
                    };
                    return Err(self.error(
                        v.span().start,
                        path,
                        Some(raw_text(self.text, v.span())),
                        ScenarioErrorKind::Invalid,
                        format!("expected {}{hint}", ty.expected()),
                    ));
                }
                true
            }
            (Ty::Vec2, _) => Self::numbers(v, 2),
            (Ty::Pose, _) => Self::numbers(v, 3),
            (Ty::Points, DeValue::Array(a)) => {
                for (i, p) in a.iter().enumerate() {
                    self.value(&format!("{path}[{i}]"), p, Ty::Vec2)?;
                }
                true
            }
            (Ty::Table(fields), DeValue::Table(t)) => {
                self.record(path, v.span(), false);
                return self.table(path, t, fields);
            }
            (Ty::Obstacles | Ty::Shapes, DeValue::Array(a)) => {
                self.record(path, v.span(), false);
                for (i, item) in a.iter().enumerate() {
                    let p = format!("{path}[{i}]");
                    match item.get_ref() {
                        DeValue::Table(t) => {
                            self.record(&p, item.span(), false);
                            self.table(&p, t, OBSTACLE)?;
                        }
                        _ => return Err(self.wrong_type(&p, item, Ty::Table(OBSTACLE))),
                    }
                }
                return Ok(());
            }
            _ => false,
        };
        if !ok {
            return Err(self.wrong_type(path, v, ty));
        }
        self.record(path, v.span(), true);
        Ok(())
    }
}

/// Parse `text` as TOML, check it against the schema and deserialize it.
fn parse_checked(text: &str, file: &str) -> Result<(Scenario, Vec<Loc>), ScenarioError> {
    let syntax = |e: toml::de::Error, text: &str| {
        let (line, column) = match e.span() {
            Some(s) => {
                let (l, c) = LineIndex::new(text).line_col(s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        ScenarioError {
            file: file.to_owned(),
            line,
            column,
            key: String::new(),
            value: None,
            message: e.message().trim().to_owned(),
            kind: ScenarioErrorKind::Syntax,
        }
    };
    let tree = DeTable::parse(text).map_err(|e| syntax(e, text))?;
    let mut checker = Checker {
        text,
        lines: LineIndex::new(text),
        file,
        locs: Vec::new(),
    };
    checker.table("", tree.get_ref(), TOP)?;
    let lines = checker.lines;
    let locs = checker.locs;
    let scenario: Scenario = toml::from_str(text).map_err(|e| {
        // The schema check passed, so this is a value the schema lets through but serde
        // cannot hold (an integer beyond 64 bits, a missing `kind`): locate it by its span.
        let mut err = syntax(e.clone(), text);
        err.kind = ScenarioErrorKind::Invalid;
        if let Some(span) = e.span()
            && let (line, col) = lines.line_col(span.start)
            && let Some(l) = locs
                .iter()
                .filter(|l| (l.line, l.column) == (line, col))
                .max_by_key(|l| l.path.len())
        {
            err.key = l.path.clone();
            err.value = Some(l.raw.clone());
        }
        err
    })?;
    Ok((scenario, locs))
}

// ---------------------------------------------------------------------------------------------
// Key paths of overrides
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// Split `world.obstacles[2].radius` into segments.
fn split_path(path: &str) -> Option<Vec<Seg>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() {
            return None;
        }
        out.push(Seg::Key(name.to_owned()));
        while !rest.is_empty() {
            let close = rest.find(']')?;
            let idx: usize = rest.get(1..close)?.parse().ok()?;
            out.push(Seg::Index(idx));
            rest = &rest[close + 1..];
        }
    }
    Some(out)
}

/// Set the value at `segs` inside `v` (creating missing tables) to `value`.
fn set_in(v: &mut toml::Value, segs: &[Seg], value: toml::Value) -> Result<(), String> {
    let Some((first, rest)) = segs.split_first() else {
        *v = value;
        return Ok(());
    };
    match first {
        Seg::Key(k) => {
            let toml::Value::Table(t) = v else {
                return Err(format!("cannot set `{k}`: its parent is not a table"));
            };
            if rest.is_empty() {
                let _ = t.insert(k.clone(), value);
                return Ok(());
            }
            let next = t
                .entry(k.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            set_in(next, rest, value)
        }
        Seg::Index(i) => {
            let toml::Value::Array(a) = v else {
                return Err("the list does not exist (no entries yet)".to_owned());
            };
            let len = a.len();
            let Some(item) = a.get_mut(*i) else {
                return Err(format!(
                    "index {i} is out of range: the list has {len} entries"
                ));
            };
            set_in(item, rest, value)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Built-in scenarios
// ---------------------------------------------------------------------------------------------

const BUILTINS: &[(&str, &str)] = &[
    (
        "paper-fig1",
        include_str!("../../../scenarios/paper-fig1.toml"),
    ),
    (
        "paper-fig2a",
        include_str!("../../../scenarios/paper-fig2a.toml"),
    ),
    (
        "paper-fig2b",
        include_str!("../../../scenarios/paper-fig2b.toml"),
    ),
    (
        "quadrant-ne",
        include_str!("../../../scenarios/quadrant-ne.toml"),
    ),
    (
        "quadrant-nw",
        include_str!("../../../scenarios/quadrant-nw.toml"),
    ),
    (
        "quadrant-sw",
        include_str!("../../../scenarios/quadrant-sw.toml"),
    ),
    (
        "quadrant-se",
        include_str!("../../../scenarios/quadrant-se.toml"),
    ),
    ("u-trap", include_str!("../../../scenarios/u-trap.toml")),
    (
        "narrow-gap",
        include_str!("../../../scenarios/narrow-gap.toml"),
    ),
    (
        "narrow-gap-fits",
        include_str!("../../../scenarios/narrow-gap-fits.toml"),
    ),
    ("corridor", include_str!("../../../scenarios/corridor.toml")),
    (
        "moving-obstacle",
        include_str!("../../../scenarios/moving-obstacle.toml"),
    ),
    ("ring12", include_str!("../../../scenarios/ring12.toml")),
    ("rotating", include_str!("../../../scenarios/rotating.toml")),
];

/// The TOML text of the built-in scenario `name` (see [`builtin_names`]).
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The names of the built-in scenarios, in a fixed order.
pub fn builtin_names() -> impl Iterator<Item = &'static str> {
    BUILTINS.iter().map(|(n, _)| *n)
}

/// Named groups of built-in scenarios, run together: `quadrants` is the four quadrant
/// scenarios (a scenario has one target, so "targets in each of the four quadrants" is four
/// files).
pub const BUILTIN_GROUPS: &[(&str, &[&str])] = &[(
    "quadrants",
    &["quadrant-ne", "quadrant-nw", "quadrant-sw", "quadrant-se"],
)];

/// The built-in scenarios of group `name`, if it is one.
pub fn builtin_group(name: &str) -> Option<&'static [&'static str]> {
    BUILTIN_GROUPS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, members)| *members)
}

// ---------------------------------------------------------------------------------------------
// Scenario API
// ---------------------------------------------------------------------------------------------

/// Default margin of the automatic grid, m.
pub const DEFAULT_GRID_MARGIN: f64 = 2.0;

/// Default number of sonars / rays of the `ring` and `ideal` sensors.
pub const DEFAULT_SENSOR_COUNT: usize = 12;

impl Scenario {
    /// Parse a scenario from TOML `text`; `file_name` is used in error messages only.
    pub fn from_toml_str(text: &str, file_name: &str) -> Result<Self, ScenarioError> {
        let (mut s, locs) = parse_checked(text, file_name)?;
        s.origin = Origin {
            file: file_name.to_owned(),
            locs,
        };
        Ok(s)
    }

    /// The built-in scenario `name`, parsed (error messages name `<name>.toml`).
    pub fn builtin(name: &str) -> Option<Result<Self, ScenarioError>> {
        builtin(name).map(|t| Self::from_toml_str(t, &format!("{name}.toml")))
    }

    /// The file name the scenario was read from (empty if built in code).
    pub fn file_name(&self) -> &str {
        &self.origin.file
    }

    /// The scenario as TOML text; [`Scenario::from_toml_str`] of it gives back an equal
    /// scenario.
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError {
            file: self.origin.file.clone(),
            line: None,
            column: None,
            key: String::new(),
            value: None,
            message: format!("cannot write the scenario as TOML: {e}"),
            kind: ScenarioErrorKind::Invalid,
        })
    }

    /// Set the key `dotted_key` (e.g. `controller.k1` or `world.obstacles[0].radius`) to
    /// `value_text`, parsed as a TOML value (a bare word is taken as a string where the key
    /// takes a string, so `sim.mode=continuous` works). The key is checked against the
    /// schema (with a suggestion for typos) and the value's type against the key's; range
    /// errors show up in [`Scenario::to_setup`], located at the override (`--set`).
    pub fn set_override(
        &mut self,
        dotted_key: &str,
        value_text: &str,
    ) -> Result<(), ScenarioError> {
        let value_col = dotted_key.chars().count() + 2;
        let err =
            |column: usize, kind: ScenarioErrorKind, message: String, value: Option<String>| {
                ScenarioError {
                    file: "--set".to_owned(),
                    line: Some(1),
                    column: Some(column),
                    key: dotted_key.to_owned(),
                    value,
                    message,
                    kind,
                }
            };
        let segs = split_path(dotted_key).ok_or_else(|| {
            err(
                1,
                ScenarioErrorKind::Syntax,
                format!("`{dotted_key}` is not a key path like `controller.k1` or `world.obstacles[0].radius`"),
                None,
            )
        })?;
        // Walk the schema.
        let mut fields: &[Field] = TOP;
        let mut ty: Option<Ty> = None;
        let mut walked = String::new();
        let mut column = 1;
        for seg in &segs {
            match seg {
                Seg::Key(k) => {
                    if let Some(Ty::Obstacles | Ty::Shapes) = ty {
                        return Err(err(
                            column,
                            ScenarioErrorKind::Syntax,
                            format!("`{walked}` is a list: index it, e.g. `{walked}[0].{k}`"),
                            None,
                        ));
                    }
                    let full = join_key(&walked, k);
                    let Some(fd) = fields.iter().find(|fd| fd.key == k) else {
                        let suggestion = suggest(k, fields.iter().map(|fd| fd.key));
                        let message = match &suggestion {
                            Some(s) => format!("unknown key `{full}`; did you mean `{s}`?"),
                            None => format!("unknown key `{full}`"),
                        };
                        return Err(err(
                            column,
                            ScenarioErrorKind::UnknownKey { suggestion },
                            message,
                            None,
                        ));
                    };
                    if let Some(t) = ty
                        && !matches!(t, Ty::Table(_))
                    {
                        return Err(err(
                            column,
                            ScenarioErrorKind::UnknownKey { suggestion: None },
                            format!("unknown key `{full}`: `{walked}` has no keys"),
                            None,
                        ));
                    }
                    ty = Some(fd.ty);
                    if let Ty::Table(sub) = fd.ty {
                        fields = sub;
                    }
                    column += k.chars().count() + 1;
                    walked = full;
                }
                Seg::Index(i) => {
                    if !matches!(ty, Some(Ty::Obstacles | Ty::Shapes)) {
                        return Err(err(
                            column,
                            ScenarioErrorKind::Syntax,
                            format!("`{walked}` is not a list of obstacles or shapes"),
                            None,
                        ));
                    }
                    ty = Some(Ty::Table(OBSTACLE));
                    fields = OBSTACLE;
                    walked = format!("{walked}[{i}]");
                    column += format!("[{i}]").len();
                }
            }
        }
        let ty = ty.unwrap_or(Ty::Table(TOP));
        // Parse the value; a bare word for a string key is a string.
        let quoted;
        let text = match DeValue::parse(value_text) {
            Ok(_) => value_text,
            Err(_) if matches!(ty, Ty::Str | Ty::Choice(_)) => {
                quoted = toml::Value::String(value_text.to_owned()).to_string();
                quoted.as_str()
            }
            Err(e) => {
                let off = e.span().map_or(0, |s| s.start);
                return Err(err(
                    value_col + value_text.get(..off).map_or(0, |s| s.chars().count()),
                    ScenarioErrorKind::Syntax,
                    format!("`{value_text}` is not a TOML value: {}", e.message().trim()),
                    Some(value_text.to_owned()),
                ));
            }
        };
        let tree = DeValue::parse(text).map_err(|e| {
            err(
                value_col,
                ScenarioErrorKind::Syntax,
                format!("`{value_text}` is not a TOML value: {}", e.message().trim()),
                Some(value_text.to_owned()),
            )
        })?;
        let mut checker = Checker {
            text,
            lines: LineIndex::new(text),
            file: "--set",
            locs: Vec::new(),
        };
        if let Err(mut e) = checker.value(dotted_key, &tree, ty) {
            e.line = Some(1);
            e.column = Some(value_col + e.column.map_or(0, |c| c.saturating_sub(1)));
            return Err(e);
        }
        let value =
            toml::Value::deserialize(toml::de::ValueDeserializer::parse(text).map_err(|e| {
                err(
                    value_col,
                    ScenarioErrorKind::Syntax,
                    e.message().trim().to_owned(),
                    Some(value_text.to_owned()),
                )
            })?)
            .map_err(|e| {
                err(
                    value_col,
                    ScenarioErrorKind::WrongType,
                    e.message().trim().to_owned(),
                    Some(value_text.to_owned()),
                )
            })?;
        // Put it into the scenario's TOML tree and read the scenario back.
        let root = toml::Table::try_from(&*self).map_err(|e| {
            err(
                1,
                ScenarioErrorKind::Invalid,
                format!("cannot apply the override: {e}"),
                None,
            )
        })?;
        let invalid = |m: String| {
            err(
                value_col,
                ScenarioErrorKind::Invalid,
                m,
                Some(value_text.to_owned()),
            )
        };
        let mut root = toml::Value::Table(root);
        set_in(&mut root, &segs, value).map_err(invalid)?;
        let mut next =
            Scenario::deserialize(root).map_err(|e| invalid(e.message().trim().to_owned()))?;
        let mut origin = core::mem::take(&mut self.origin);
        origin.forget(dotted_key);
        for l in checker.locs {
            origin.locs.push(Loc {
                file: "--set".to_owned(),
                line: 1,
                column: value_col + l.column - 1,
                ..l
            });
        }
        next.origin = origin;
        *self = next;
        Ok(())
    }

    /// An error about `key` (a scenario key path), located where the key was written (or its
    /// nearest written parent).
    fn error_at(
        &self,
        key: &str,
        value: Option<String>,
        kind: ScenarioErrorKind,
        message: String,
    ) -> ScenarioError {
        let (loc, exact) = self.origin.lookup(key);
        ScenarioError {
            file: loc.map_or_else(|| self.origin.file.clone(), |l| l.file.clone()),
            line: loc.map(|l| l.line),
            column: loc.map(|l| l.column),
            key: key.to_owned(),
            value: match loc {
                Some(l) if exact && !l.raw.is_empty() => Some(l.raw.clone()),
                _ => value,
            },
            message,
            kind,
        }
    }

    /// The `_deg` twin of `key` if that is what was written.
    fn written_key(&self, key: &str) -> String {
        let deg = format!("{key}_deg");
        if self.origin.exact(key).is_none() && self.origin.exact(&deg).is_some() {
            deg
        } else {
            key.to_owned()
        }
    }

    /// Map an engine [`ParamError`] to the scenario key it names.
    fn param_error(&self, e: &ParamError) -> ScenarioError {
        let key = match e.name {
            "controller.goal_tolerance" => "target.tolerance".to_owned(),
            "grid.conical.half_angle" => {
                if self.grid.conical_deg.is_some() {
                    "grid.conical_deg".to_owned()
                } else {
                    "grid.conical".to_owned()
                }
            }
            "grid.update.half_angle" => self.written_key("sensor.beam_width"),
            "grid.decay.amount" => "grid.decay_amount".to_owned(),
            "grid.decay.interval" => "grid.decay_interval".to_owned(),
            "grid.origin.x" | "grid.origin.y" => "grid.origin".to_owned(),
            other => self.written_key(other),
        };
        let note = if key.ends_with("_deg") {
            " (after conversion from degrees)"
        } else {
            ""
        };
        self.error_at(
            &key,
            Some(format!("{}", e.value)),
            ScenarioErrorKind::Invalid,
            format!("expected {}{note}", e.allowed),
        )
    }

    /// Map a [`SimError`] of a run of this scenario's setup to the key it concerns.
    pub fn locate_sim_error(&self, e: &SimError) -> ScenarioError {
        match e {
            SimError::Param(p) => self.param_error(p),
            SimError::StartInsideObstacle { clearance, .. } => self.error_at(
                "robot.start",
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "the robot's disc (robot.radius) overlaps an obstacle by {:.3} m at the start",
                    -clearance
                ),
            ),
            SimError::TargetInsideObstacle { .. } => self.error_at(
                "target.position",
                None,
                ScenarioErrorKind::Invalid,
                "the target is inside an obstacle".to_owned(),
            ),
            SimError::OutsideGrid { what, .. } => self.error_at(
                what,
                None,
                ScenarioErrorKind::Invalid,
                "outside the certainty grid; enlarge [grid] (origin, width, height) or omit them to size it automatically".to_owned(),
            ),
            SimError::ContinuousNeedsIdealSensor { sensor } => self.error_at(
                "sim.mode",
                None,
                ScenarioErrorKind::Conflict,
                format!("continuous mode needs sensor.kind = \"ideal\" (got \"{sensor}\")"),
            ),
            SimError::NotInContinuousMode { key, why } => self.error_at(
                key,
                None,
                ScenarioErrorKind::Conflict,
                format!("does not apply in sim.mode = \"continuous\": {why}"),
            ),
            other => self.error_at("", None, ScenarioErrorKind::Invalid, other.to_string()),
        }
    }

    fn int(
        &self,
        key: &str,
        v: Option<i64>,
        default: i64,
        lo: i64,
        hi: i64,
        allowed: &str,
    ) -> Result<i64, ScenarioError> {
        let x = v.unwrap_or(default);
        if x < lo || x > hi {
            return Err(self.error_at(
                key,
                Some(x.to_string()),
                ScenarioErrorKind::Invalid,
                format!("expected {allowed}"),
            ));
        }
        Ok(x)
    }

    /// A count: every one of them (sizes, rays, windows, directions) needs at least 1.
    fn usize_of(&self, key: &str, v: Option<i64>, default: usize) -> Result<usize, ScenarioError> {
        let d = i64::try_from(default).unwrap_or(i64::MAX);
        let x = self.int(
            key,
            v,
            d,
            1,
            i64::from(u32::MAX),
            "an integer in 1..=4294967295",
        )?;
        Ok(usize::try_from(x).unwrap_or(usize::MAX))
    }

    fn u8_of(&self, key: &str, v: Option<i64>, default: u8) -> Result<u8, ScenarioError> {
        let x = self.int(key, v, i64::from(default), 0, 255, "an integer in 0..=255")?;
        Ok(u8::try_from(x).unwrap_or(u8::MAX))
    }

    /// An angle given in radians as `key` or in degrees as `key_deg`.
    fn angle(
        &self,
        key: &str,
        rad: Option<f64>,
        deg: Option<f64>,
        default: f64,
    ) -> Result<f64, ScenarioError> {
        match (rad, deg) {
            (Some(_), Some(_)) => Err(self.error_at(
                &format!("{key}_deg"),
                None,
                ScenarioErrorKind::Conflict,
                format!("give either `{key}` (radians) or `{key}_deg` (degrees), not both"),
            )),
            (Some(r), None) => Ok(r),
            (None, Some(d)) => Ok(d.to_radians()),
            (None, None) => Ok(default),
        }
    }

    /// Build the simulation [`Setup`] (no ROS map: `world.map` must be unset).
    pub fn to_setup(&self) -> Result<Setup, ScenarioError> {
        self.to_setup_with_map(None)
    }

    /// Build the simulation [`Setup`], with the ROS map that `world.map` names already loaded
    /// by the caller (its occupied cells become box obstacles after the scenario's own
    /// obstacles, so obstacle indices of the file are kept). Every engine validation runs;
    /// errors point at the key in the file. Start or target inside an obstacle, outside the
    /// grid or outside the map are errors too.
    pub fn to_setup_with_map(&self, map: Option<&OccupancyMap>) -> Result<Setup, ScenarioError> {
        if self.world.map.is_some() && map.is_none() {
            return Err(self.error_at(
                "world.map",
                None,
                ScenarioErrorKind::Missing,
                "the map file is not loaded: the caller must load it and use to_setup_with_map"
                    .to_owned(),
            ));
        }
        // Robot and target.
        let robot_default = RobotConfig::default();
        let start = self
            .robot
            .start
            .map_or(robot_default.start, |s| Pose2::new(s[0], s[1], s[2]));
        let radius = self.robot.radius.unwrap_or(robot_default.radius);
        let _ = positive("robot.radius", radius).map_err(|e| self.param_error(&e))?;
        let target = match self.target.position {
            Some(p) => Vec2::new(p[0], p[1]),
            None => {
                return Err(self.error_at(
                    "target.position",
                    None,
                    ScenarioErrorKind::Missing,
                    "missing: every scenario needs `position = [x, y]` in [target]".to_owned(),
                ));
            }
        };
        // Controller.
        let cd = ControllerParams::default();
        let c = &self.controller;
        let controller = ControllerParams {
            k1: c.k1.unwrap_or(cd.k1),
            k2: c.k2.unwrap_or(cd.k2),
            v_max: c.v_max.unwrap_or(cd.v_max),
            omega_max: c.omega_max.unwrap_or(cd.omega_max),
            goal_tolerance: self.target.tolerance.unwrap_or(cd.goal_tolerance),
            obstacle_slowdown: c
                .slowdown_repulsion
                .map(|r| ObstacleSlowdown { repulsion_full: r })
                .or(cd.obstacle_slowdown),
            turn_slowdown: c.turn_slowdown.unwrap_or(cd.turn_slowdown),
            min_speed_fraction: c.min_speed_fraction.unwrap_or(cd.min_speed_fraction),
            steer_filter_tau: c.steer_filter_tau.or(cd.steer_filter_tau),
        };
        // VFF.
        let vd = VffParams::default();
        let vff = VffParams {
            fcr: self.vff.fcr.unwrap_or(vd.fcr),
            fct: self.vff.fct.unwrap_or(vd.fct),
            window: self.usize_of("vff.window", self.vff.window, vd.window)?,
            force_source: match self.vff.force_source {
                None => vd.force_source,
                Some(ForceSourceName::Grid) => ForceSource::Grid,
                Some(ForceSourceName::Readings) => ForceSource::Readings,
                Some(ForceSourceName::Both) => ForceSource::Both,
            },
            min_distance: self.vff.min_distance.unwrap_or(vd.min_distance),
            goal_repulsion_distance: self
                .vff
                .goal_repulsion_distance
                .or(vd.goal_repulsion_distance),
        };
        // Sensor.
        let s = &self.sensor;
        let count = self.usize_of("sensor.count", s.count, DEFAULT_SENSOR_COUNT)?;
        let sensor = match s.kind.unwrap_or(SensorKindName::Rotating) {
            SensorKindName::Rotating => {
                if s.count.is_some() {
                    return Err(self.error_at(
                        "sensor.count",
                        None,
                        ScenarioErrorKind::Conflict,
                        "applies only to sensor.kind = \"ring\" or \"ideal\"".to_owned(),
                    ));
                }
                SensorKind::Rotating
            }
            SensorKindName::Ring => SensorKind::Ring { count },
            SensorKindName::Ideal => SensorKind::Ideal { count },
        };
        let sd = SonarModel::default();
        let sonar = SonarModel {
            beam_width: self.angle(
                "sensor.beam_width",
                s.beam_width,
                s.beam_width_deg,
                sd.beam_width,
            )?,
            rays: self.usize_of("sensor.rays", s.rays, sd.rays)?,
            min_range: s.min_range.unwrap_or(sd.min_range),
            max_range: s.max_range.unwrap_or(sd.max_range),
            quantum: s.quantum.unwrap_or(sd.quantum),
            noise_std: s.noise_std.unwrap_or(sd.noise_std),
            miss_probability: s.miss_probability.unwrap_or(sd.miss_probability),
            echo_model: match s.echo_model {
                None => sd.echo_model,
                Some(EchoModelName::Acoustic) => EchoModel::Acoustic,
                Some(EchoModelName::Nearest) => EchoModel::Nearest,
            },
            critical_angle: self.angle(
                "sensor.critical_angle",
                s.critical_angle,
                s.critical_angle_deg,
                sd.critical_angle,
            )?,
            edge_strength: s.edge_strength.unwrap_or(sd.edge_strength),
            diffuse_strength: s.diffuse_strength.unwrap_or(sd.diffuse_strength),
            firing_groups: self.usize_of(
                "sensor.firing_groups",
                s.firing_groups,
                sd.firing_groups,
            )?,
        };
        // The sonar first: the grid's cone update takes half its beam width.
        sonar.validate().map_err(|e| self.param_error(&e))?;
        if s.firing_groups.is_some() && !matches!(sensor, SensorKind::Ring { .. }) {
            return Err(self.error_at(
                "sensor.firing_groups",
                None,
                ScenarioErrorKind::Conflict,
                "applies only to sensor.kind = \"ring\"".to_owned(),
            ));
        }
        if let SensorKind::Ring { count } = sensor
            && sonar.firing_groups > count
        {
            return Err(self.error_at(
                "sensor.firing_groups",
                None,
                ScenarioErrorKind::Conflict,
                format!("at most sensor.count ({count})"),
            ));
        }
        // Schedule and reading table.
        let q = &self.schedule;
        let qd = ScheduleConfig::default();
        let schedule = ScheduleConfig {
            full_every: u32::try_from(self.int(
                "schedule.full_every",
                q.full_every,
                i64::from(qd.full_every),
                0,
                i64::from(u32::MAX),
                "an integer >= 1",
            )?)
            .unwrap_or(u32::MAX),
            full_step: self.angle(
                "schedule.full_step",
                q.full_step,
                q.full_step_deg,
                qd.full_step,
            )?,
            targeted_count: self.usize_of(
                "schedule.targeted_count",
                q.targeted_count,
                qd.targeted_count,
            )?,
            targeted_span: self.angle(
                "schedule.targeted_span",
                q.targeted_span,
                q.targeted_span_deg,
                qd.targeted_span,
            )?,
            ranging_time: q.ranging_time.unwrap_or(qd.ranging_time),
            turret_steps_per_turn: q.turret_steps_per_turn.unwrap_or(qd.turret_steps_per_turn),
            turret_step_rate: q.turret_step_rate.unwrap_or(qd.turret_step_rate),
            settle_time: q.settle_time.unwrap_or(qd.settle_time),
            targeted_center: match q.targeted_center {
                // With the safety governor on (the default) the readings go where the robot
                // drives; without it, the paper's schedule.
                None if self.safety.enabled.unwrap_or(true) && !self.is_continuous() => {
                    TargetedCenter::Travel
                }
                None => qd.targeted_center,
                Some(TargetedCenterName::Target) => TargetedCenter::Target,
                Some(TargetedCenterName::Travel) => TargetedCenter::Travel,
            },
        };
        let rd = ReadingConfig::default();
        // A ring or the ideal sensor reads `count` fixed bearings: one table slot each, unless
        // the file says otherwise.
        let default_directions = match sensor {
            SensorKind::Ring { count } | SensorKind::Ideal { count } => count,
            SensorKind::Rotating => rd.directions,
        };
        let readings = ReadingConfig {
            directions: self.usize_of("schedule.directions", q.directions, default_directions)?,
            extrapolated_weight: q.extrapolated_weight.unwrap_or(rd.extrapolated_weight),
            max_age: q.max_age.or(rd.max_age),
        };
        // Simulation.
        let m = &self.sim;
        let md = SimConfig::default();
        let sim = SimConfig {
            mode: match m.mode {
                None => md.mode,
                Some(SimModeName::Sampled) => SimMode::Sampled,
                Some(SimModeName::Continuous) => SimMode::Continuous,
            },
            control_period: m.control_period.unwrap_or(md.control_period),
            t_max: m.t_max.unwrap_or(md.t_max),
            rtol: m.rtol.unwrap_or(md.rtol),
            atol: m.atol.unwrap_or(md.atol),
            seed: u64::try_from(self.int(
                "sim.seed",
                m.seed,
                i64::try_from(md.seed).unwrap_or(0),
                0,
                i64::MAX,
                "an integer >= 0",
            )?)
            .unwrap_or(0),
            stuck_time: m.stuck_time.unwrap_or(md.stuck_time),
            stuck_distance: m.stuck_distance.unwrap_or(md.stuck_distance),
            after_arrival: m.after_arrival.unwrap_or(md.after_arrival),
            zigzag_threshold: m.zigzag_threshold.unwrap_or(md.zigzag_threshold),
        };
        // World.
        let world = self.build_world(map)?;
        // Grid.
        let grid = self.build_grid(&world, start.position(), target, &sonar)?;
        let continuous = sim.mode == SimMode::Continuous;
        // What a reading proves free: with the acoustic model a flat wall at a grazing angle
        // is silent beyond the diffuse echo's reach.
        let free_range = match sensor {
            SensorKind::Rotating | SensorKind::Ring { .. }
                if sonar.echo_model == EchoModel::Acoustic =>
            {
                sonar.diffuse_range()
            }
            _ => SafetyConfig::default().free_range,
        };
        let (safety, escape) = self.build_safety_escape(radius, continuous, free_range)?;
        let h = &self.vfh;
        let hd = VfhParams::default();
        let vfh = VfhParams {
            sector_width: self.angle(
                "vfh.sector_width",
                h.sector_width,
                h.sector_width_deg,
                hd.sector_width,
            )?,
            window: self.usize_of("vfh.window", h.window, hd.window)?,
            safety_distance: h.safety_distance.unwrap_or(hd.safety_distance),
            threshold_low: h.threshold_low.unwrap_or(hd.threshold_low),
            threshold_high: h.threshold_high.unwrap_or(hd.threshold_high),
            wide_sectors: self.usize_of("vfh.wide_sectors", h.wide_sectors, hd.wide_sectors)?,
            mu1: h.mu1.unwrap_or(hd.mu1),
            mu2: h.mu2.unwrap_or(hd.mu2),
            mu3: h.mu3.unwrap_or(hd.mu3),
            speed_density: h.speed_density.unwrap_or(hd.speed_density),
            robot_radius: radius,
        };
        vfh.validate().map_err(|e| self.param_error(&e))?;
        let method = match self.navigator.method {
            None | Some(MethodName::Vff) => Method::Vff,
            Some(MethodName::VfhPlus) => Method::VfhPlus,
        };
        let navigator = NavigatorConfig {
            grid,
            readings,
            schedule,
            layout: SensorLayoutConfig {
                layout: sensor.layout(),
                max_range: sonar.max_range,
                beam_half_angle: sensor.beam_half_angle(&sonar),
            },
            vff,
            controller,
            safety,
            escape,
            method,
            vfh,
        };
        let setup = Setup {
            world,
            robot: RobotConfig { start, radius },
            target,
            navigator,
            sensor,
            sonar,
            sim,
        };
        self.check(&setup, map)?;
        Ok(setup)
    }

    /// The engine's validations of a whole setup ([`sim::check`], the same `sim::run`
    /// makes before running), plus the start and the target inside the ROS map.
    fn check(&self, setup: &Setup, map: Option<&OccupancyMap>) -> Result<(), ScenarioError> {
        if setup.sim.mode == SimMode::Continuous {
            // Written at all, even at its default, a sampled-only key is a mistake here.
            for &(key, why) in &crate::sim::SAMPLED_ONLY {
                let written = match key {
                    "vff.force_source" => self.vff.force_source.is_some(),
                    "vff.window" => self.vff.window.is_some(),
                    "controller.steer_filter_tau" => self.controller.steer_filter_tau.is_some(),
                    _ => false,
                };
                if written {
                    let e = SimError::NotInContinuousMode { key, why };
                    return Err(self.locate_sim_error(&e));
                }
            }
        }
        let _ = crate::sim::check(setup).map_err(|e| self.locate_sim_error(&e))?;
        let Some(m) = map else {
            return Ok(());
        };
        for (what, p) in [
            ("robot.start", setup.robot.start.position()),
            ("target.position", setup.target),
        ] {
            let local = m.origin().to_local(p);
            let w = m.width() as f64 * m.resolution();
            let h = m.height() as f64 * m.resolution();
            if !(local.x >= 0.0 && local.y >= 0.0 && local.x <= w && local.y <= h) {
                return Err(self.error_at(
                    what,
                    None,
                    ScenarioErrorKind::Invalid,
                    format!("outside the map ({w} m x {h} m from its origin)"),
                ));
            }
        }
        Ok(())
    }

    fn is_continuous(&self) -> bool {
        self.sim.mode == Some(SimModeName::Continuous)
    }

    /// `[safety]` and `[escape]` for a robot of `radius` m. In continuous mode (the paper's
    /// model, which has neither) both default to off.
    fn build_safety_escape(
        &self,
        radius: f64,
        continuous: bool,
        free_range: f64,
    ) -> Result<(SafetyConfig, EscapeConfig), ScenarioError> {
        let a = &self.safety;
        let ad = SafetyConfig::default();
        let cv = |key: &str, v: Option<i64>, d: u8| -> Result<u8, ScenarioError> {
            let x = self.int(key, v, i64::from(d), 1, 255, "an integer in 1..=255")?;
            Ok(u8::try_from(x).unwrap_or(d))
        };
        let safety = SafetyConfig {
            enabled: a.enabled.unwrap_or(ad.enabled && !continuous),
            deceleration: a.deceleration.unwrap_or(ad.deceleration),
            margin: a.margin.unwrap_or(ad.margin),
            reaction_time: a.reaction_time.unwrap_or(ad.reaction_time),
            max_age: a.max_age.unwrap_or(ad.max_age),
            obstacle_speed: a.obstacle_speed.unwrap_or(ad.obstacle_speed),
            no_echo_range: a.no_echo_range.unwrap_or(ad.no_echo_range),
            echo_margin: a.echo_margin.unwrap_or(ad.echo_margin),
            free_range: a.free_range.unwrap_or(free_range),
            occupied_cv: cv("safety.occupied_cv", a.occupied_cv, ad.occupied_cv)?,
            robot_radius: radius,
        };
        let e = &self.escape;
        let ed = EscapeConfig::default();
        let escape = EscapeConfig {
            mode: match e.mode {
                None => ed.mode,
                Some(EscapeModeName::Off) => EscapeMode::Off,
                Some(EscapeModeName::WallFollow) => EscapeMode::WallFollow,
            },
            window: e.window.unwrap_or(ed.window),
            progress: e.progress.unwrap_or(ed.progress),
            follow_distance: e.follow_distance.unwrap_or(ed.follow_distance),
            sense_range: e.sense_range.unwrap_or(ed.sense_range),
            line_tolerance: e.line_tolerance.unwrap_or(ed.line_tolerance),
            leave_gain: e.leave_gain.unwrap_or(ed.leave_gain),
            max_follow_time: e.max_follow_time.unwrap_or(ed.max_follow_time),
            follow_speed: e.follow_speed.unwrap_or(ed.follow_speed),
            occupied_cv: cv("escape.occupied_cv", e.occupied_cv, ed.occupied_cv)?,
            robot_radius: radius,
        };
        safety.validate().map_err(|err| self.param_error(&err))?;
        escape.validate().map_err(|err| self.param_error(&err))?;
        Ok((safety, escape))
    }

    fn build_grid(
        &self,
        world: &World,
        start: Vec2,
        target: Vec2,
        sonar: &SonarModel,
    ) -> Result<GridConfig, ScenarioError> {
        let g = &self.grid;
        let gd = GridConfig::default();
        let cell_size = g.cell_size.unwrap_or(gd.cell_size);
        let _ = positive("grid.cell_size", cell_size).map_err(|e| self.param_error(&e))?;
        let margin = g.margin.unwrap_or(DEFAULT_GRID_MARGIN);
        let _ =
            crate::error::non_negative("grid.margin", margin).map_err(|e| self.param_error(&e))?;
        // The automatic box: world bounds, start and target, plus the margin.
        let mut lo = Vec2::new(start.x.min(target.x), start.y.min(target.y));
        let mut hi = Vec2::new(start.x.max(target.x), start.y.max(target.y));
        if let Some(b) = world.bounds() {
            lo = Vec2::new(lo.x.min(b.min.x), lo.y.min(b.min.y));
            hi = Vec2::new(hi.x.max(b.max.x), hi.y.max(b.max.y));
        }
        lo -= Vec2::new(margin, margin);
        hi += Vec2::new(margin, margin);
        let origin = match g.origin {
            Some(o) => Vec2::new(o[0], o[1]),
            None => Vec2::new(
                libm::floor(lo.x / cell_size) * cell_size,
                libm::floor(lo.y / cell_size) * cell_size,
            ),
        };
        let cells = |extent: f64| -> i64 {
            let n = libm::ceil(extent / cell_size - 1e-9);
            if n.is_finite() && n >= 1.0 {
                (n as i64).min(i64::from(u32::MAX))
            } else {
                1
            }
        };
        let auto_w = cells(hi.x - origin.x);
        let auto_h = cells(hi.y - origin.y);
        let conical = match (g.conical, g.conical_deg) {
            (Some(_), Some(_)) => {
                return Err(self.error_at(
                    "grid.conical_deg",
                    None,
                    ScenarioErrorKind::Conflict,
                    "give either `conical` (true/false or radians) or `conical_deg`, not both"
                        .to_owned(),
                ));
            }
            (None, None) | (Some(ConicalSetting::Enabled(false)), None) => None,
            (Some(ConicalSetting::Enabled(true)), None) => Some(ConicalUpdate::default()),
            (Some(ConicalSetting::HalfAngle(h)), None) => Some(ConicalUpdate { half_angle: h }),
            (None, Some(d)) => Some(ConicalUpdate {
                half_angle: d.to_radians(),
            }),
        };
        let kind = self.sensor.kind.unwrap_or(SensorKindName::Rotating);
        let update = match g.update.unwrap_or_else(|| default_grid_update(kind)) {
            GridUpdateName::Axis => GridUpdate::Axis,
            GridUpdateName::Cone => {
                if g.update.is_some() && (g.conical.is_some() || g.conical_deg.is_some()) {
                    let arc = if g.conical_deg.is_some() {
                        "grid.conical_deg"
                    } else {
                        "grid.conical"
                    };
                    return Err(self.error_at(
                        "grid.update",
                        None,
                        ScenarioErrorKind::Conflict,
                        format!(
                            "give either grid.update = \"cone\" or `{arc}` (the old unweighted \
                             arc), not both"
                        ),
                    ));
                }
                if conical.is_some() {
                    // A default of "cone" gives way to the arc the file asks for.
                    GridUpdate::Axis
                } else {
                    GridUpdate::Cone(ConeUpdate {
                        half_angle: 0.5 * sonar.beam_width,
                    })
                }
            }
        };
        let decay = if g.decay_amount.is_some() || g.decay_interval.is_some() {
            let (Some(_), Some(interval)) = (g.decay_amount, g.decay_interval) else {
                let missing = if g.decay_amount.is_none() {
                    "grid.decay_amount"
                } else {
                    "grid.decay_interval"
                };
                return Err(self.error_at(
                    missing,
                    None,
                    ScenarioErrorKind::Missing,
                    "missing: decay needs both grid.decay_amount and grid.decay_interval"
                        .to_owned(),
                ));
            };
            Some(Decay {
                amount: self.u8_of("grid.decay_amount", g.decay_amount, 1)?,
                interval,
            })
        } else {
            None
        };
        let cfg = GridConfig {
            cell_size,
            width: self.usize_of("grid.width", g.width, usize::try_from(auto_w).unwrap_or(1))?,
            height: self.usize_of(
                "grid.height",
                g.height,
                usize::try_from(auto_h).unwrap_or(1),
            )?,
            origin,
            cv_max: self.u8_of("grid.cv_max", g.cv_max, gd.cv_max)?,
            increment: self.u8_of("grid.increment", g.increment, gd.increment)?,
            decrement: self.u8_of("grid.decrement", g.decrement, gd.decrement)?,
            conical,
            update,
            decay,
        };
        cfg.validate().map_err(|e| {
            // A size the user did not write (the automatic grid, saturated at u32::MAX for
            // a huge world) is not theirs to blame: say what made it and what to set.
            let automatic = match e.name {
                "grid.width" => g.width.is_none(),
                "grid.height" => g.height.is_none(),
                _ => false,
            };
            if !automatic {
                return self.param_error(&e);
            }
            let key = if g.cell_size.is_some() {
                "grid.cell_size"
            } else {
                "grid"
            };
            self.error_at(
                key,
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "the automatic grid, {} x {} cells of {} m covering the world, the start \
                     and the target, is larger than the {} cells a grid may have; set a \
                     larger grid.cell_size, or grid.width, grid.height and grid.origin",
                    auto_w,
                    auto_h,
                    crate::error::Number(cell_size),
                    crate::grid::MAX_CELLS
                ),
            )
        })?;
        Ok(cfg)
    }

    fn build_world(&self, map: Option<&OccupancyMap>) -> Result<World, ScenarioError> {
        let mut obstacles = Vec::with_capacity(self.world.obstacles.len());
        for (i, spec) in self.world.obstacles.iter().enumerate() {
            obstacles.push(self.build_obstacle(i, spec)?);
        }
        if let Some(m) = map {
            let mw = m
                .to_world(self.world.unknown_is_obstacle.unwrap_or(false))
                .map_err(|e| self.world_error("world.map", None, &e))?;
            obstacles.extend(mw.obstacles().iter().cloned());
        }
        World::new(obstacles).map_err(|e| self.world_error("world.obstacles", None, &e))
    }

    fn build_obstacle(&self, i: usize, spec: &ObstacleSpec) -> Result<Obstacle, ScenarioError> {
        let path = format!("world.obstacles[{i}]");
        let motion_keys: &[&str] = &["name", "velocity", "waypoints", "speed", "mode"];
        self.check_keys(&path, spec, motion_keys)?;
        let motion = match (&spec.velocity, &spec.waypoints) {
            (Some(_), Some(_)) => {
                return Err(self.error_at(
                    &format!("{path}.waypoints"),
                    None,
                    ScenarioErrorKind::Conflict,
                    "give either `velocity` or `waypoints`, not both".to_owned(),
                ));
            }
            (Some(v), None) => {
                for k in ["speed", "mode"] {
                    if spec.given().contains(&k) {
                        return Err(self.error_at(
                            &format!("{path}.{k}"),
                            None,
                            ScenarioErrorKind::Conflict,
                            "applies only with `waypoints`".to_owned(),
                        ));
                    }
                }
                Motion::ConstantVelocity {
                    velocity: Vec2::new(v[0], v[1]),
                }
            }
            (None, Some(w)) => {
                let Some(speed) = spec.speed else {
                    return Err(self.error_at(
                        &format!("{path}.waypoints"),
                        None,
                        ScenarioErrorKind::Missing,
                        "waypoints need `speed` (m/s)".to_owned(),
                    ));
                };
                Motion::Waypoints {
                    points: w.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
                    speed,
                    mode: match spec.mode {
                        None | Some(PathModeName::Loop) => PathMode::Loop,
                        Some(PathModeName::Pingpong) => PathMode::PingPong,
                    },
                }
            }
            (None, None) => {
                for k in ["speed", "mode"] {
                    if spec.given().contains(&k) {
                        return Err(self.error_at(
                            &format!("{path}.{k}"),
                            None,
                            ScenarioErrorKind::Conflict,
                            "applies only with `waypoints`".to_owned(),
                        ));
                    }
                }
                Motion::Static
            }
        };
        let shapes = if spec.kind == ObstacleKind::Cluster {
            let list = spec.shapes.as_deref().unwrap_or(&[]);
            if spec.shapes.is_none() {
                return Err(self.missing(&path, "shapes", spec.kind));
            }
            let mut shapes = Vec::with_capacity(list.len());
            for (j, s) in list.iter().enumerate() {
                let sp = format!("{path}.shapes[{j}]");
                if s.kind == ObstacleKind::Cluster {
                    return Err(self.error_at(
                        &format!("{sp}.kind"),
                        Some("\"cluster\"".to_owned()),
                        ScenarioErrorKind::Invalid,
                        "a cluster's shapes cannot be clusters".to_owned(),
                    ));
                }
                self.check_keys(&sp, s, &[])?;
                shapes.push(self.build_shape(&sp, s)?);
            }
            shapes
        } else {
            alloc::vec![self.build_shape(&path, spec)?]
        };
        Obstacle::cluster(spec.name.as_deref().unwrap_or(""), shapes, motion)
            .map_err(|e| self.world_error(&path, Some(spec), &e))
    }

    /// Every key given must belong to the kind (or be one of `extra`).
    fn check_keys(
        &self,
        path: &str,
        spec: &ObstacleSpec,
        extra: &[&str],
    ) -> Result<(), ScenarioError> {
        for k in spec.given() {
            if !spec.kind.keys().contains(&k) && !extra.contains(&k) {
                let takes = spec.kind.keys().join(", ");
                let message = if extra.is_empty()
                    && ["name", "velocity", "waypoints", "speed", "mode"].contains(&k)
                {
                    "a shape inside a cluster takes no name or motion: give them to the cluster"
                        .to_owned()
                } else {
                    format!(
                        "does not apply to kind \"{}\" (it takes: {takes})",
                        spec.kind.name()
                    )
                };
                return Err(self.error_at(
                    &format!("{path}.{k}"),
                    None,
                    ScenarioErrorKind::Conflict,
                    message,
                ));
            }
        }
        Ok(())
    }

    fn missing(&self, path: &str, key: &str, kind: ObstacleKind) -> ScenarioError {
        self.error_at(
            path,
            None,
            ScenarioErrorKind::Missing,
            format!(
                "missing key `{key}` (a {} takes: {})",
                kind.name(),
                kind.keys().join(", ")
            ),
        )
    }

    fn build_shape(&self, path: &str, s: &ObstacleSpec) -> Result<Shape, ScenarioError> {
        let v = |p: [f64; 2]| Vec2::new(p[0], p[1]);
        let r = match s.kind {
            ObstacleKind::Circle => {
                let c = s
                    .center
                    .ok_or_else(|| self.missing(path, "center", s.kind))?;
                let radius = s
                    .radius
                    .ok_or_else(|| self.missing(path, "radius", s.kind))?;
                Shape::circle(v(c), radius)
            }
            ObstacleKind::Box => {
                let c = s
                    .center
                    .ok_or_else(|| self.missing(path, "center", s.kind))?;
                let half = match (s.size, s.half_extents) {
                    (Some(_), Some(_)) => {
                        return Err(self.error_at(
                            &format!("{path}.half_extents"),
                            None,
                            ScenarioErrorKind::Conflict,
                            "give either `size` or `half_extents`, not both".to_owned(),
                        ));
                    }
                    (Some(sz), None) => v(sz) * 0.5,
                    (None, Some(h)) => v(h),
                    (None, None) => return Err(self.missing(path, "size", s.kind)),
                };
                let angle = self.angle(&format!("{path}.angle"), s.angle, s.angle_deg, 0.0)?;
                Shape::rectangle(v(c), half, angle)
            }
            ObstacleKind::Segment => {
                let a = s.from.ok_or_else(|| self.missing(path, "from", s.kind))?;
                let b = s.to.ok_or_else(|| self.missing(path, "to", s.kind))?;
                Shape::segment(v(a), v(b))
            }
            ObstacleKind::Polyline | ObstacleKind::Polygon => {
                let pts: Vec<Vec2> = s
                    .points
                    .as_ref()
                    .ok_or_else(|| self.missing(path, "points", s.kind))?
                    .iter()
                    .map(|p| v(*p))
                    .collect();
                if s.kind == ObstacleKind::Polyline {
                    Shape::polyline(&pts, s.closed.unwrap_or(false))
                } else {
                    Shape::polygon(&pts)
                }
            }
            ObstacleKind::Cluster => return Err(self.missing(path, "shapes", s.kind)),
        };
        r.map_err(|e| self.world_error(path, Some(s), &e))
    }

    /// Map a [`WorldError`] about the obstacle or shape at `path` to its key.
    fn world_error(
        &self,
        path: &str,
        spec: Option<&ObstacleSpec>,
        e: &WorldError,
    ) -> ScenarioError {
        if path == "world.map" {
            return self.map_world_error(e);
        }
        let key_of = |field: &str| -> String {
            let f = field.strip_prefix("obstacle.").unwrap_or(field);
            let f = f
                .strip_suffix(".x")
                .or_else(|| f.strip_suffix(".y"))
                .unwrap_or(f);
            let k = match f {
                "a" => "from",
                "b" => "to",
                "rotation" => {
                    if spec.is_some_and(|s| s.angle_deg.is_some()) {
                        "angle_deg"
                    } else {
                        "angle"
                    }
                }
                "half_extents" => {
                    if spec.is_some_and(|s| s.size.is_some()) {
                        "size"
                    } else {
                        "half_extents"
                    }
                }
                "motion.velocity" => "velocity",
                "motion.points" => "waypoints",
                "motion.speed" => "speed",
                other => other,
            };
            format!("{path}.{k}")
        };
        match &e.kind {
            WorldErrorKind::Param(p) => {
                let key = key_of(p.name);
                let shown = if key.ends_with(".size") {
                    2.0 * p.value
                } else {
                    p.value
                };
                self.error_at(
                    &key,
                    Some(format!("{shown}")),
                    ScenarioErrorKind::Invalid,
                    format!("expected {}", p.allowed),
                )
            }
            WorldErrorKind::PointOutOfRange { field, index } => self.error_at(
                &format!("{}[{index}]", key_of(field)),
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "expected finite coordinates within +-{} m",
                    crate::world::MAX_COORD
                ),
            ),
            WorldErrorKind::TooFewPoints { field, got, min } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "has {got} points, a {} needs at least {min}",
                    spec.map_or("shape", |s| s.kind.name())
                ),
            ),
            WorldErrorKind::RepeatedPoint { field, index } => self.error_at(
                &format!("{}[{index}]", key_of(field)),
                None,
                ScenarioErrorKind::Invalid,
                "repeats the point before it (zero-length edge)".to_owned(),
            ),
            WorldErrorKind::ZeroArea { field } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                "the polygon encloses no area".to_owned(),
            ),
            WorldErrorKind::NotConvex { field, vertex } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                format!("not convex at vertex {vertex}"),
            ),
            WorldErrorKind::SelfIntersecting { field, edge, other } => self.error_at(
                &key_of(field),
                None,
                ScenarioErrorKind::Invalid,
                format!("not a simple polygon: edges {edge} and {other} intersect"),
            ),
            WorldErrorKind::EmptyCluster => self.error_at(
                &format!("{path}.shapes"),
                None,
                ScenarioErrorKind::Invalid,
                "a cluster needs at least one shape".to_owned(),
            ),
            WorldErrorKind::TooLarge { .. } => {
                self.error_at(path, None, ScenarioErrorKind::Invalid, e.kind.to_string())
            }
        }
    }

    /// An error in the world made of the loaded map: located at `world.map` (the map has no
    /// keys in the scenario), naming the map file and the map's own field.
    fn map_world_error(&self, e: &WorldError) -> ScenarioError {
        use crate::error::Number;
        let file = self.world.map.as_deref().unwrap_or("");
        let what = match &e.kind {
            WorldErrorKind::TooLarge {
                field: "map.boxes",
                value,
                max,
            } => format!(
                "its occupied cells merge into {value} boxes, more than the {max} a map world \
                 may have (a map this fragmented needs fewer, larger occupied areas)"
            ),
            WorldErrorKind::TooLarge { field, value, max } => format!(
                "its `{}` = {value} is too large (at most {max})",
                field.strip_prefix("map.").unwrap_or(field)
            ),
            // The map's YAML fields, as the file writes them.
            WorldErrorKind::Param(p) if p.name.starts_with("map.") => format!(
                "its `{}` = {} is invalid: expected {}",
                p.name["map.".len()..].replace("origin.yaw", "origin[2]"),
                Number(p.value),
                p.allowed
            ),
            // A cell's box: from the resolution and the origin.
            WorldErrorKind::Param(p) => format!(
                "a cell box gets `{}` = {}, expected {}: check the map's resolution and origin",
                p.name.strip_prefix("obstacle.").unwrap_or(p.name),
                Number(p.value),
                p.allowed
            ),
            other => other.to_string(),
        };
        self.error_at(
            "world.map",
            None,
            ScenarioErrorKind::Invalid,
            format!("map `{file}`: {what}"),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(text, "t.toml")
    }

    fn setup_of(text: &str) -> Result<Setup, ScenarioError> {
        parse(text)?.to_setup()
    }

    const MIN: &str = "[target]\nposition = [2.0, 0.0]\n";

    #[test]
    fn ring_and_ideal_sensors_get_one_table_slot_per_bearing() {
        let text = "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ring\"\ncount = 24\n";
        let setup = Scenario::from_toml_str(text, "t.toml")
            .unwrap()
            .to_setup()
            .unwrap();
        assert_eq!(setup.navigator.readings.directions, 24);
        let text =
            "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ideal\"\n[schedule]\ndirections = 8\n";
        let setup = Scenario::from_toml_str(text, "t.toml")
            .unwrap()
            .to_setup()
            .unwrap();
        assert_eq!(
            setup.navigator.readings.directions, 8,
            "an explicit value wins"
        );
        let text = "[target]\nposition = [2, 0]\n";
        let setup = Scenario::from_toml_str(text, "t.toml")
            .unwrap()
            .to_setup()
            .unwrap();
        assert_eq!(setup.navigator.readings.directions, 10);
    }

    #[test]
    fn builtin_groups_name_existing_scenarios() {
        let members = builtin_group("quadrants").unwrap();
        assert_eq!(members.len(), 4);
        for m in members {
            assert!(builtin(m).is_some(), "{m}");
        }
        assert!(builtin_group("paper-fig1").is_none());
    }

    #[test]
    fn every_builtin_parses_and_builds_a_setup() {
        let names: Vec<&str> = builtin_names().collect();
        assert_eq!(names.len(), 14);
        for name in names {
            let s = Scenario::builtin(name)
                .unwrap()
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.name.as_deref(), Some(name));
            let setup = s.to_setup().unwrap_or_else(|e| panic!("{e}"));
            assert!(setup.navigator.grid.width > 0);
        }
        assert!(builtin("no-such").is_none());
    }

    #[test]
    fn builtins_round_trip_through_toml_text() {
        for name in builtin_names() {
            let s = Scenario::builtin(name).unwrap().unwrap();
            let text = s.to_toml_string().unwrap();
            let back =
                Scenario::from_toml_str(&text, "rt.toml").unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert_eq!(back, s, "{name}");
        }
    }

    #[test]
    fn a_scenario_with_every_key_round_trips() {
        let text = r#"
name = "all"
description = "every key"
[robot]
start = [0.5, -0.5, 0.25]
radius = 0.2
[target]
position = [3.0, 1.0]
tolerance = 0.05
[controller]
k1 = 1.5
k2 = 2.5
v_max = 0.4
omega_max = 1.5
steer_filter_tau = 0.2
turn_slowdown = true
slowdown_repulsion = 3.0
min_speed_fraction = 0.2
[vff]
fct = 2.0
fcr = 0.02
window = 21
force_source = "both"
min_distance = 0.1
[sensor]
kind = "ring"
count = 24
beam_width_deg = 40
rays = 3
min_range = 0.05
max_range = 5.0
quantum = 0.02
noise_std = 0.01
miss_probability = 0.1
[schedule]
full_every = 4
full_step_deg = 30
targeted_count = 5
targeted_span = 1.0
directions = 12
extrapolated_weight = 0.25
max_age = 3.0
ranging_time = 0.07
turret_steps_per_turn = 2048
turret_step_rate = 500
settle_time = 0.01
[grid]
cell_size = 0.05
cv_max = 20
increment = 4
decrement = 2
origin = [-2.0, -3.0]
width = 160
height = 120
margin = 1.0
conical = 0.4
decay_amount = 1
decay_interval = 2.0
[sim]
mode = "sampled"
control_period = 0.1
t_max = 60
rtol = 1e-4
atol = 1e-7
seed = 42
stuck_time = 10
stuck_distance = 0.1
after_arrival = 1
zigzag_threshold = 0.2
[[world.obstacles]]
kind = "box"
name = "b"
center = [1.5, 1.5]
half_extents = [0.2, 0.1]
angle_deg = 30
waypoints = [[1.5, 1.5], [1.5, 2.0]]
speed = 0.1
mode = "pingpong"
[[world.obstacles]]
kind = "cluster"
velocity = [0.0, 0.05]
shapes = [{ kind = "segment", from = [2.0, -2.0], to = [2.5, -2.0] },
          { kind = "polygon", points = [[4, 4], [5, 4], [5, 5], [4.5, 4.2]] },
          { kind = "polyline", points = [[-1, 3], [0, 3], [0, 4]], closed = true }]
"#;
        let s = parse(text).unwrap();
        let back = parse(&s.to_toml_string().unwrap()).unwrap();
        assert_eq!(back, s);
        let setup = s.to_setup().unwrap();
        let n = &setup.navigator;
        assert_eq!(n.controller.k1, 1.5);
        assert_eq!(n.controller.goal_tolerance, 0.05);
        assert_eq!(n.controller.obstacle_slowdown.unwrap().repulsion_full, 3.0);
        assert_eq!(n.vff.force_source, ForceSource::Both);
        assert_eq!(setup.sensor, SensorKind::Ring { count: 24 });
        assert!((setup.sonar.beam_width - 40f64.to_radians()).abs() < 1e-15);
        assert!((n.schedule.full_step - 30f64.to_radians()).abs() < 1e-15);
        assert_eq!(n.readings.directions, 12);
        assert_eq!(n.grid.width, 160);
        assert_eq!(n.grid.origin, Vec2::new(-2.0, -3.0));
        assert_eq!(n.grid.conical.unwrap().half_angle, 0.4);
        assert_eq!(n.grid.decay.unwrap().interval, 2.0);
        assert_eq!(setup.sim.seed, 42);
        assert_eq!(setup.world.len(), 2);
        assert_eq!(setup.world.obstacles()[1].shapes().len(), 3);
        assert_eq!(n.layout.max_range, 5.0);
    }

    #[test]
    fn omitted_keys_take_the_engine_defaults() {
        let setup = setup_of(MIN).unwrap();
        let n = &setup.navigator;
        assert_eq!(n.controller, ControllerParams::default());
        assert_eq!(n.vff, VffParams::default());
        // The navigator's defaults: the governor on, the readings where the robot drives.
        assert_eq!(n.schedule, NavigatorConfig::default().schedule);
        assert!(n.safety.enabled);
        assert_eq!(n.safety.robot_radius, setup.robot.radius);
        assert_eq!(n.escape.mode, EscapeMode::Off);
        assert_eq!(n.readings, ReadingConfig::default());
        assert_eq!(setup.sonar, SonarModel::default());
        assert_eq!(setup.sim, SimConfig::default());
        assert_eq!(setup.robot, RobotConfig::default());
        assert_eq!(setup.sensor, SensorKind::Rotating);
        let g = GridConfig::default();
        assert_eq!(
            (
                n.grid.cell_size,
                n.grid.cv_max,
                n.grid.increment,
                n.grid.decrement
            ),
            (g.cell_size, g.cv_max, g.increment, g.decrement)
        );
        assert_eq!(n.grid.conical, None);
        assert_eq!(n.grid.decay, None);
    }

    #[test]
    fn automatic_grid_covers_world_start_and_target_with_the_margin() {
        let text = "[robot]\nstart = [0, 0, 0]\n[target]\nposition = [3.0, 1.0]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1.0, -2.0]\nradius = 0.5\n";
        let g = setup_of(text).unwrap().navigator.grid;
        // x from 0 - 2 to 3 + 2 (7 m); y from -2.5 - 2 to 1 + 2 (7.5 m), in 0.1 m cells.
        assert!(
            (g.origin.x - -2.0).abs() < 1e-9 && (g.origin.y - -4.5).abs() < 1e-9,
            "{:?}",
            g.origin
        );
        assert_eq!((g.width, g.height), (70, 75));
    }

    #[test]
    fn display_matches_the_documented_format() {
        let e = setup_of("[target]\nposition = [1, 0]\n\n\n\n\n\n\n\n\n[controller]\nk1 = -3\n")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.toml:12:6: controller.k1 = -3: expected a finite number >= 0"
        );
    }

    /// (text, line, column, key, message fragment)
    const BAD: &[(&str, usize, usize, &str, &str)] = &[
        // unknown key, with a suggestion
        (
            "[target]\nposition = [1, 0]\n[controller]\nk3 = 1\n",
            4,
            1,
            "controller.k3",
            "did you mean `k2`?",
        ),
        // unknown section
        (
            "[target]\nposition = [1, 0]\n[controler]\nk1 = 1\n",
            3,
            2,
            "controler",
            "unknown section `[controler]`; did you mean `controller`?",
        ),
        // wrong type
        (
            "[target]\nposition = [1, 0]\n[controller]\nk1 = \"fast\"\n",
            4,
            6,
            "controller.k1",
            "expected a number, got a string",
        ),
        (
            "[target]\nposition = [1, 0]\n[vff]\nwindow = 33.0\n",
            4,
            10,
            "vff.window",
            "expected an integer, got a float",
        ),
        (
            "[target]\nposition = [1]\n",
            2,
            12,
            "target.position",
            "expected an array of 2 numbers",
        ),
        // negative radius
        (
            "[target]\nposition = [3, 0]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1, 1]\nradius = -0.5\n",
            6,
            10,
            "world.obstacles[0].radius",
            "expected",
        ),
        (
            "[robot]\nradius = -1\n[target]\nposition = [3, 0]\n",
            2,
            10,
            "robot.radius",
            "expected a finite number > 0",
        ),
        // even window
        (
            "[target]\nposition = [1, 0]\n[vff]\nwindow = 32\n",
            4,
            10,
            "vff.window",
            "expected an odd integer in 3..=255",
        ),
        // bad force_source string
        (
            "[target]\nposition = [1, 0]\n[vff]\nforce_source = \"grids\"\n",
            4,
            16,
            "vff.force_source",
            "expected one of \"grid\", \"readings\", \"both\"; did you mean \"grid\"?",
        ),
        // polygon with 2 points
        (
            "[target]\nposition = [3, 0]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1, 1]\nradius = 0.1\n[[world.obstacles]]\nkind = \"polygon\"\npoints = [[0, 2], [1, 2]]\n",
            9,
            10,
            "world.obstacles[1].points",
            "has 2 points, a polygon needs at least 3",
        ),
        // start inside an obstacle
        (
            "[target]\nposition = [3, 0]\n[robot]\nstart = [1, 1, 0]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1, 1]\nradius = 0.3\n",
            4,
            9,
            "robot.start",
            "overlaps an obstacle",
        ),
        // target inside an obstacle
        (
            "[target]\nposition = [1, 1]\n[[world.obstacles]]\nkind = \"box\"\ncenter = [1, 1]\nsize = [1, 1]\n",
            2,
            12,
            "target.position",
            "inside an obstacle",
        ),
        // target outside the grid
        (
            "[target]\nposition = [30, 0]\n[grid]\norigin = [-5, -5]\nwidth = 100\nheight = 100\n",
            2,
            12,
            "target.position",
            "outside the certainty grid",
        ),
        // continuous mode with rotating sensor
        (
            "[target]\nposition = [1, 0]\n[sensor]\nkind = \"rotating\"\n[sim]\nmode = \"continuous\"\n",
            6,
            8,
            "sim.mode",
            "needs sensor.kind = \"ideal\" (got \"rotating\")",
        ),
        // bad motion mode
        (
            "[target]\nposition = [3, 0]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1, 1]\nradius = 0.1\nwaypoints = [[1, 1], [2, 1]]\nspeed = 0.2\nmode = \"bounce\"\n",
            9,
            8,
            "world.obstacles[0].mode",
            "expected one of \"loop\", \"pingpong\"",
        ),
        // key of another kind, and a missing key
        (
            "[target]\nposition = [3, 0]\n[[world.obstacles]]\nkind = \"box\"\ncenter = [1, 1]\nradius = 0.1\n",
            6,
            10,
            "world.obstacles[0].radius",
            "does not apply to kind \"box\"",
        ),
        (
            "[target]\nposition = [3, 0]\n[[world.obstacles]]\nkind = \"circle\"\nradius = 0.1\n",
            3,
            1,
            "world.obstacles[0]",
            "missing key `center`",
        ),
        // unknown key inside a cluster shape
        (
            "[target]\nposition = [3, 0]\n[[world.obstacles]]\nkind = \"cluster\"\nshapes = [{ kind = \"circle\", center = [1, 1], radius = 0.1, radus = 2 }]\n",
            5,
            61,
            "world.obstacles[0].shapes[0].radus",
            "did you mean `radius`?",
        ),
        // a degrees key and its radians twin
        (
            "[target]\nposition = [1, 0]\n[schedule]\nfull_step = 0.5\nfull_step_deg = 30\n",
            5,
            17,
            "schedule.full_step_deg",
            "not both",
        ),
        // an engine range error on a degrees key
        (
            "[target]\nposition = [1, 0]\n[sensor]\nbeam_width_deg = 200\n",
            4,
            18,
            "sensor.beam_width_deg",
            "expected an angle in (0, pi) rad",
        ),
        // u8 range
        (
            "[target]\nposition = [1, 0]\n[grid]\ncv_max = 300\n",
            4,
            10,
            "grid.cv_max",
            "an integer in 0..=255",
        ),
        // missing target
        (
            "[robot]\nradius = 0.2\n",
            0,
            0,
            "target.position",
            "missing",
        ),
        // TOML syntax
        ("[target]\nposition = [1, 0\n", 2, 17, "", ""),
    ];

    #[test]
    fn each_bad_scenario_gives_its_precise_error() {
        for (i, (text, line, col, key, frag)) in BAD.iter().enumerate() {
            let e = setup_of(text).expect_err(&format!("case {i} should fail"));
            let shown = e.to_string();
            assert_eq!(e.file, "t.toml", "case {i}: {shown}");
            if *line > 0 {
                assert_eq!(
                    (e.line, e.column),
                    (Some(*line), Some(*col)),
                    "case {i}: {shown}"
                );
            } else {
                assert_eq!(e.line, None, "case {i}: {shown}");
            }
            assert_eq!(e.key, *key, "case {i}: {shown}");
            assert!(shown.contains(frag), "case {i}: `{shown}` lacks `{frag}`");
        }
    }

    #[test]
    fn values_that_would_make_unbounded_work_or_infinite_ranges_are_located() {
        for (text, key, line) in [
            (
                "[target]\nposition = [1, 0]\ntolerance = 1e308\n",
                "target.tolerance",
                3,
            ),
            (
                "[target]\nposition = [1, 0]\n[sim]\nt_max = 10\ncontrol_period = 1e5\n",
                "sim.control_period",
                5,
            ),
            (
                "[target]\nposition = [1, 0]\n[sensor]\nkind = \"ring\"\n\
                 [schedule]\nranging_time = 1e-6\n",
                "schedule.ranging_time",
                6,
            ),
            (
                "[target]\nposition = [1, 0]\n[sensor]\nkind = \"ring\"\nrays = 100000\n",
                "sensor.rays",
                5,
            ),
        ] {
            let e = setup_of(text).expect_err(key);
            assert_eq!((e.key.as_str(), e.line), (key, Some(line)), "{e}");
        }
    }

    #[test]
    fn count_and_automatic_grid_errors_name_what_the_user_wrote() {
        let e = setup_of("[target]\nposition = [1, 0]\n[sensor]\nrays = 4294967296\n").unwrap_err();
        assert_eq!(e.key, "sensor.rays");
        assert!(e.message.contains("1..=4294967295"), "{e}");
        let e = setup_of("[target]\nposition = [1, 0]\n[sensor]\nrays = 0\n").unwrap_err();
        assert!(e.message.contains("1..=4294967295"), "{e}");
        // A target 1e8 m away: the automatic grid cannot be sized.
        let e = setup_of("[target]\nposition = [1e8, 0]\n[grid]\ncell_size = 0.1\n").unwrap_err();
        let shown = e.to_string();
        assert_eq!(
            (e.key.as_str(), e.line),
            ("grid.cell_size", Some(4)),
            "{shown}"
        );
        assert!(
            shown.contains("automatic grid") && !shown.contains("= 4294967295"),
            "{shown}"
        );
        let e = setup_of("[target]\nposition = [1e8, 0]\n").unwrap_err();
        assert_eq!(e.key, "grid", "{e}");
        // A width the user wrote is still theirs.
        let e = setup_of("[target]\nposition = [1, 0]\n[grid]\nwidth = 4294967295\n").unwrap_err();
        assert_eq!(e.key, "grid.width", "{e}");
    }

    #[test]
    fn unknown_key_error_carries_the_suggestion() {
        let e = parse("[sim]\nt_mx = 3\n").unwrap_err();
        assert_eq!(
            e.kind,
            ScenarioErrorKind::UnknownKey {
                suggestion: Some("t_max".into())
            }
        );
        assert_eq!(
            e.to_string(),
            "t.toml:2:1: unknown key `sim.t_mx`; did you mean `t_max`?"
        );
    }

    #[test]
    fn override_sets_a_value_and_keeps_the_rest() {
        let mut s = Scenario::builtin("paper-fig2b").unwrap().unwrap();
        s.set_override("controller.k1", "3").unwrap();
        s.set_override("sim.mode", "continuous").unwrap();
        s.set_override("world.obstacles[0].shapes[0].radius", "0.05")
            .unwrap();
        assert_eq!(s.controller.k1, Some(3.0));
        assert_eq!(s.controller.k2, Some(5.0));
        assert_eq!(s.sim.mode, Some(SimModeName::Continuous));
        let shapes = s.world.obstacles[0].shapes.as_ref().unwrap();
        assert_eq!(shapes[0].radius, Some(0.05));
        assert_eq!(s.to_setup().unwrap().navigator.controller.k1, 3.0);
    }

    #[test]
    fn override_of_a_new_section_creates_it() {
        let mut s = parse(MIN).unwrap();
        s.set_override("grid.conical", "true").unwrap();
        assert_eq!(s.grid.conical, Some(ConicalSetting::Enabled(true)));
    }

    #[test]
    fn override_with_a_typo_suggests_the_key() {
        let mut s = parse(MIN).unwrap();
        let e = s.set_override("controller.k3", "7").unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set:1:12: unknown key `controller.k3`; did you mean `k2`?"
        );
        let e = s.set_override("controler.k1", "7").unwrap_err();
        assert_eq!(
            e.kind,
            ScenarioErrorKind::UnknownKey {
                suggestion: Some("controller".into())
            }
        );
    }

    #[test]
    fn override_with_a_wrong_type_is_rejected_at_the_value() {
        let mut s = parse(MIN).unwrap();
        let e = s.set_override("controller.k1", "[1, 2]").unwrap_err();
        assert_eq!(e.file, "--set");
        assert_eq!(e.column, Some(15));
        assert!(
            e.to_string().contains("expected a number, got an array"),
            "{e}"
        );
        let e = s.set_override("vff.force_source", "grd").unwrap_err();
        assert!(e.to_string().contains("did you mean \"grid\""), "{e}");
        let e = s
            .set_override("world.obstacles[3].radius", "1")
            .unwrap_err();
        assert!(e.to_string().contains("list does not exist"), "{e}");
    }

    #[test]
    fn override_with_a_bad_value_is_located_at_the_override() {
        let mut s = parse("[target]\nposition = [2.0, 0.0]\n[controller]\nk1 = 1\n").unwrap();
        s.set_override("controller.k1", "-3").unwrap();
        let e = s.to_setup().unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set:1:15: controller.k1 = -3: expected a finite number >= 0"
        );
    }

    #[test]
    fn degrees_keys_convert_to_radians() {
        let s = setup_of("[target]\nposition = [2, 0]\n[schedule]\nfull_step_deg = 45\n[grid]\nconical_deg = 20\n").unwrap();
        assert!((s.navigator.schedule.full_step - core::f64::consts::FRAC_PI_4).abs() < 1e-15);
        assert!((s.navigator.grid.conical.unwrap().half_angle - 20f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn grid_update_cone_takes_half_the_beam_width() {
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"cone\"\n").unwrap();
        assert_eq!(
            s.navigator.grid.update,
            GridUpdate::Cone(ConeUpdate {
                half_angle: 0.5 * SonarModel::default().beam_width
            })
        );
        assert_eq!(s.navigator.grid.conical, None);
        let s = setup_of(
            "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ring\"\nbeam_width_deg = 40\n[grid]\nupdate = \"cone\"\n",
        )
        .unwrap();
        let GridUpdate::Cone(c) = s.navigator.grid.update else {
            panic!("expected the cone update");
        };
        assert!((c.half_angle - 20f64.to_radians()).abs() < 1e-15);
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"axis\"\n").unwrap();
        assert_eq!(s.navigator.grid.update, GridUpdate::Axis);
        // As an override, and a value that is neither.
        let mut sc = parse(MIN).unwrap();
        sc.set_override("grid.update", "\"cone\"").unwrap();
        assert!(matches!(
            sc.to_setup().unwrap().navigator.grid.update,
            GridUpdate::Cone(_)
        ));
        let e = parse("[target]\nposition = [2, 0]\n[grid]\nupdate = \"arc\"\n").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("grid.update", Some(4)));
        assert!(e.to_string().contains("\"axis\""), "{e}");
    }

    #[test]
    fn grid_update_cone_with_conical_is_an_error_naming_both() {
        for arc in ["conical = true", "conical = false", "conical_deg = 20"] {
            let text = format!("[target]\nposition = [2, 0]\n[grid]\nupdate = \"cone\"\n{arc}\n");
            let e = setup_of(&text).unwrap_err();
            assert_eq!(e.kind, ScenarioErrorKind::Conflict, "{arc}");
            assert_eq!((e.key.as_str(), e.line), ("grid.update", Some(4)), "{arc}");
            let msg = e.to_string();
            let key = arc.split(' ').next().unwrap();
            assert!(
                msg.contains("grid.update") && msg.contains(&format!("grid.{key}")),
                "{msg}"
            );
        }
        // "axis" with the arc is today's conical update.
        let s =
            setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"axis\"\nconical = true\n")
                .unwrap();
        assert_eq!(s.navigator.grid.update, GridUpdate::Axis);
        assert!(s.navigator.grid.conical.is_some());
    }

    #[test]
    fn grid_update_defaults_per_sensor_kind_and_the_ideal_sensor_keeps_the_axis() {
        for (kind, update) in [
            (SensorKindName::Rotating, GridUpdateName::Cone),
            (SensorKindName::Ring, GridUpdateName::Cone),
            (SensorKindName::Ideal, GridUpdateName::Axis),
        ] {
            assert_eq!(default_grid_update(kind), update, "{kind:?}");
        }
        for (kind, cone) in [("rotating", true), ("ring", true), ("ideal", false)] {
            let text = format!("[target]\nposition = [2, 0]\n[sensor]\nkind = \"{kind}\"\n");
            let s = setup_of(&text).unwrap();
            assert_eq!(
                matches!(s.navigator.grid.update, GridUpdate::Cone(_)),
                cone,
                "{kind}"
            );
        }
        // The sonars' cone takes half the beam; "axis" gives the paper's update back.
        let s = setup_of("[target]\nposition = [2, 0]\n[grid]\nupdate = \"axis\"\n").unwrap();
        assert_eq!(s.navigator.grid.update, GridUpdate::Axis);
        // The user may still ask for the cone with exact rays.
        let s = setup_of(
            "[target]\nposition = [2, 0]\n[sensor]\nkind = \"ideal\"\n[grid]\nupdate = \"cone\"\n",
        )
        .unwrap();
        assert!(matches!(s.navigator.grid.update, GridUpdate::Cone(_)));
    }

    #[test]
    fn a_map_scenario_needs_the_loaded_map_and_adds_its_obstacles() {
        use crate::rosmap::{MapYaml, OccupancyMap, parse_pgm};
        let text = "[world]\nmap = \"m.yaml\"\n[robot]\nstart = [0.25, 0.25, 0]\n[target]\nposition = [1.75, 0.25]\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [1.0, 1.5]\nradius = 0.1\n";
        let s = parse(text).unwrap();
        let e = s.to_setup().unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("world.map", Some(2)));
        let yaml = MapYaml::parse("image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n").unwrap();
        // 4 x 4 pixels, one occupied at the top-left (map cell (0, 3)).
        let mut bytes = b"P5\n4 4\n255\n".to_vec();
        bytes.extend_from_slice(&[0, 254, 254, 254]);
        bytes.extend_from_slice(&[254; 12]);
        let map = OccupancyMap::from_ros(&yaml, &parse_pgm(&bytes).unwrap()).unwrap();
        let setup = s.to_setup_with_map(Some(&map)).unwrap();
        assert_eq!(setup.world.len(), 2);
        assert!(setup.world.contains_point(Vec2::new(0.25, 1.75), 0.0));
        let mut out = s.clone();
        out.set_override("target.position", "[2.5, 0.25]").unwrap();
        let e = out.to_setup_with_map(Some(&map)).unwrap_err();
        assert!(e.to_string().contains("outside the map"), "{e}");
    }

    #[test]
    fn map_world_errors_name_the_map_file_and_its_own_fields() {
        use crate::rosmap::{MapYaml, OccupancyMap, parse_pgm};
        let text = "[world]\nmap = \"m.yaml\"\n[robot]\nstart = [0.25, 0.25, 0]\n[target]\nposition = [1.75, 0.25]\n";
        let s = parse(text).unwrap();
        // A resolution no world can hold, printed short.
        let yaml = MapYaml::parse("image: m.pgm\nresolution: 1e300\norigin: [0, 0, 0]\n").unwrap();
        let mut bytes = b"P5\n2 2\n255\n".to_vec();
        bytes.extend_from_slice(&[0, 254, 254, 254]);
        {
            let map = OccupancyMap::from_ros(&yaml, &parse_pgm(&bytes).unwrap()).unwrap();
            let e = s.to_setup_with_map(Some(&map)).unwrap_err();
            let shown = e.to_string();
            assert_eq!(e.key, "world.map", "{shown}");
            assert!(
                shown.contains("map `m.yaml`") && shown.contains("1e300"),
                "{shown}"
            );
            assert!(
                !shown.contains("world.map.map") && shown.len() < 300,
                "{shown}"
            );
        }
        // A checkerboard: one box per occupied cell, past the limit.
        let mut map = OccupancyMap::new(1024, 1024, 0.05, Pose2::default()).unwrap();
        for iy in 0..1024 {
            for ix in 0..1024 {
                assert!(map.set(ix, iy, if (ix + iy) % 2 == 0 { 100 } else { 0 }));
            }
        }
        let e = s.to_setup_with_map(Some(&map)).unwrap_err();
        let shown = e.to_string();
        assert_eq!((e.key.as_str(), e.line), ("world.map", Some(2)), "{shown}");
        assert!(
            shown.contains("map `m.yaml`") && shown.contains("524288 boxes"),
            "{shown}"
        );
    }

    #[test]
    fn every_builtin_runs_through_the_simulator() {
        // Each takes a few milliseconds in debug. Outcomes are not asserted (the worlds are
        // untuned) except for the obstacle-free paper-fig1, which must arrive.
        for name in builtin_names() {
            let setup = Scenario::builtin(name)
                .unwrap()
                .unwrap()
                .to_setup()
                .unwrap();
            let r = crate::sim::run(&setup, &mut crate::sim::NoObserver)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            if name == "paper-fig1" {
                assert_eq!(r.outcome.name(), "reached");
            }
        }
    }

    #[test]
    fn edit_distance_counts_insertions_deletions_and_substitutions() {
        assert_eq!(edit_distance("k3", "k2"), 1);
        assert_eq!(edit_distance("controler", "controller"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(suggest("zzzzzz", ["k1", "k2"].into_iter()), None);
    }

    #[test]
    fn line_col_counts_characters_from_one() {
        let line_col = |text, off| LineIndex::new(text).line_col(off);
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("é = 1", 4), (1, 4));
    }

    #[test]
    fn one_line_index_answers_every_offset_in_any_order() {
        let text = "a = 1\nbé = [1, 2, 3]\n\n# ü\nc = \"ß\" ";
        let naive = |off: usize| {
            let mut off = off.min(text.len());
            while !text.is_char_boundary(off) {
                off -= 1;
            }
            let before = &text[..off];
            let start = before.rfind('\n').map_or(0, |i| i + 1);
            (
                before.matches('\n').count() + 1,
                before[start..].chars().count() + 1,
            )
        };
        let index = LineIndex::new(text);
        let n = text.len() + 2;
        // Forwards, backwards and jumping about, all from the same index.
        let order = (0..n)
            .chain((0..n).rev())
            .chain((0..n).map(|i| (i * 7) % n));
        for off in order {
            assert_eq!(index.line_col(off), naive(off), "offset {off}");
        }
    }
}
