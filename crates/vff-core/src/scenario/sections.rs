//! The serde section types of a scenario file: one struct per `[section]`, its choice enums.

use alloc::string::String;
use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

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
///
/// [`VfhParams::default`]: crate::vfh::VfhParams::default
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
///
/// [`SafetyConfig::default`]: crate::safety::SafetyConfig::default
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
///
/// [`EscapeConfig::default`]: crate::escape::EscapeConfig::default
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

    pub(super) fn keys(&self) -> &'static [&'static str] {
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
    pub(super) fn given(&self) -> Vec<&'static str> {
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
