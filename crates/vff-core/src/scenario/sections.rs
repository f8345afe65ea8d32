//! The serde section types of a scenario file: one struct per `[section]`, its choice enums.
//!
//! Each section's keys are written once, in a `section!` invocation: it makes the serde
//! struct (every key an `Option`, `None` = the default) and the section's schema table
//! (`FIELDS`: each key's name, TOML type and documentation), which the checker, the
//! overrides and the robot configuration read. A choice enum (`choice!`) likewise carries the
//! strings a file may write.

use alloc::string::String;
use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

use super::keys::{Field, KeyType, Ty};

/// A section: the serde struct (each key `Option<T>`, skipped when `None`; unknown keys are
/// rejected) and its schema table `FIELDS`, from one list of documented keys.
macro_rules! section {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty,
            )*
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                #[serde(skip_serializing_if = "Option::is_none")]
                pub $field: Option<$ty>,
            )*
        }

        impl $name {
            /// The section's keys in the schema, in the order they are declared.
            pub(crate) const FIELDS: &'static [Field] = &[
                $(Field {
                    key: stringify!($field),
                    ty: <$ty as KeyType>::TY,
                    doc: concat!($($doc, "\n",)*),
                },)*
            ];
        }
    };
}

/// A choice enum: its variants and the string each is written as in a file.
macro_rules! choice {
    (
        $(#[doc = $edoc:literal])*
        pub enum $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $variant:ident = $text:literal,
            )*
        }
    ) => {
        $(#[doc = $edoc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
        pub enum $name {
            $(
                $(#[doc = $doc])*
                #[serde(rename = $text)]
                $variant,
            )*
        }

        impl $name {
            /// Every value as a file writes it, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($text),*];

            /// The value as a file writes it.
            pub fn name(&self) -> &'static str {
                match self {
                    $(Self::$variant => $text,)*
                }
            }
        }

        impl KeyType for $name {
            const TY: Ty = Ty::Choice(Self::NAMES);
        }
    };
}

section! {
    /// `[robot]`: the start pose and the footprint.
    pub struct RobotSection {
        /// `start = [x, y, theta]`, m, m, rad. Default `[0, 0, 0]`.
        start: [f64; 3],
        /// Disc radius, m. Default 0.15.
        radius: f64,
    }
}

section! {
    /// `[target]`: where to go.
    pub struct TargetSection {
        /// `position = [x, y]`, m. Required.
        position: [f64; 2],
        /// Arrival distance, m (the controller's `goal_tolerance`). Default 0.1.
        tolerance: f64,
    }
}

section! {
    /// `[controller]`: the steering and speed law.
    pub struct ControllerSection {
        /// Velocity constant, (m/s) per force unit. Default 0.5.
        k1: f64,
        /// Steering constant, 1/s. Default 3.0.
        k2: f64,
        /// Speed limit, m/s. Default 0.3.
        v_max: f64,
        /// Turn-rate limit, rad/s. Default 2.0.
        omega_max: f64,
        /// Time constant of the turn-rate low-pass, s. Default none (no filter).
        steer_filter_tau: f64,
        /// Slow down in sharp turns. Default false.
        turn_slowdown: bool,
        /// Repulsion magnitude (force units) at which the obstacle slow-down is full. Default
        /// none (no obstacle slow-down).
        slowdown_repulsion: f64,
        /// Lowest speed fraction the slow-downs may leave, in `[0, 1]`. Default 0.1.
        min_speed_fraction: f64,
        /// Arrival distance, m. Default 0.1. Robot configuration only: a scenario gives it
        /// as `target.tolerance`.
        goal_tolerance: f64,
    }
}

choice! {
    /// `vff.force_source` as written.
    pub enum ForceSourceName {
        /// `"grid"`.
        Grid = "grid",
        /// `"readings"`.
        Readings = "readings",
        /// `"both"`.
        Both = "both",
    }
}

section! {
    /// `[vff]`: the force law.
    pub struct VffSection {
        /// Attractive force magnitude `Fct`. Default 1.0.
        fct: f64,
        /// Repulsive constant `Fcr`. Default 0.01.
        fcr: f64,
        /// Active window side, cells, odd. Default 33.
        window: i64,
        /// `"grid"` (default), `"readings"` or `"both"`.
        force_source: ForceSourceName,
        /// Smallest distance in `C / d^2`, m. Default 0.05.
        min_distance: f64,
        /// Goal-scaled repulsion (Ge & Cui 2000): within this distance of the target (m) the
        /// repulsion is scaled by `(d_goal / D)^2`. Default none (off).
        goal_repulsion_distance: f64,
    }
}

choice! {
    /// `schedule.targeted_center` as written.
    pub enum TargetedCenterName {
        /// `"target"`: about the line to the target (the paper's).
        Target = "target",
        /// `"travel"`: about the direction the robot is steering to.
        Travel = "travel",
    }
}

choice! {
    /// `navigator.method` as written.
    pub enum MethodName {
        /// `"vff"`: the paper's Virtual Force Field.
        Vff = "vff",
        /// `"vfh+"`: VFH+ on the same grid.
        VfhPlus = "vfh+",
    }
}

section! {
    /// `[navigator]`: which method turns the grid into a heading.
    pub struct NavigatorSection {
        /// `"vff"` (default) or `"vfh+"`.
        method: MethodName,
    }
}

section! {
    /// `[vfh]`: VFH+ (see `vff_core::vfh`). Every key defaults to [`VfhParams::default`]'s value.
    ///
    /// [`VfhParams::default`]: crate::vfh::VfhParams::default
    pub struct VfhSection {
        /// Sector width, rad. Default 5 degrees.
        sector_width: f64,
        /// `sector_width` in degrees.
        sector_width_deg: f64,
        /// Active window side, cells, odd. Default 21.
        window: i64,
        /// Clearance added to the robot radius, m. Default 0.1.
        safety_distance: f64,
        /// Below this a sector is free. Default 40.
        threshold_low: f64,
        /// Above this a sector is blocked. Default 80.
        threshold_high: f64,
        /// Openings wider than this many sectors are wide. Default 16.
        wide_sectors: i64,
        /// Weight of the angle to the target. Default 5.
        mu1: f64,
        /// Weight of the angle to the heading. Default 2.
        mu2: f64,
        /// Weight of the angle to the previous direction. Default 2.
        mu3: f64,
        /// Histogram value in the chosen direction at which the speed reaches its floor.
        /// Default 200.
        speed_density: f64,
    }
}

choice! {
    /// `escape.mode` as written.
    pub enum EscapeModeName {
        /// `"off"`: the published VFF.
        Off = "off",
        /// `"wall-follow"`: boundary following with Bug2's leaving rule.
        WallFollow = "wall-follow",
    }
}

section! {
    /// `[safety]`: the safety governor (see `vff_core::safety`). Every key defaults to
    /// [`SafetyConfig::default`]'s value.
    ///
    /// [`SafetyConfig::default`]: crate::safety::SafetyConfig::default
    pub struct SafetySection {
        /// Limit the speed to what the readings back. Default true (false in continuous mode).
        enabled: bool,
        /// Braking deceleration, m/s^2. Default 0.5.
        deceleration: f64,
        /// Clearance kept at the stopping point, m. Default 0.05.
        margin: f64,
        /// Time before braking takes effect, s. Default 0.1.
        reaction_time: f64,
        /// Readings older than this show nothing free, s. Default 12.
        max_age: f64,
        /// Speed at which something unseen may enter space seen free, m/s. Default 0.05.
        obstacle_speed: f64,
        /// How far a reading without echo counts as free, m. Default 2.0.
        no_echo_range: f64,
        /// The free range of a reading stops this short of its echo, m. Default 0.05.
        echo_margin: f64,
        /// The farthest any reading counts as free, m. Default: the sonar's diffuse range with
        /// the acoustic echo model, no limit otherwise.
        free_range: f64,
        /// Certainty value from which a grid cell is an obstacle to the governor. Default 3.
        occupied_cv: i64,
    }
}

section! {
    /// `[escape]`: trap detection and escape (see `vff_core::escape`). Every key defaults to
    /// [`EscapeConfig::default`]'s value.
    ///
    /// [`EscapeConfig::default`]: crate::escape::EscapeConfig::default
    pub struct EscapeSection {
        /// `"off"` (default) or `"wall-follow"`.
        mode: EscapeModeName,
        /// Seconds without progress that make a trap. Default 8.
        window: f64,
        /// Progress toward the target that counts, m. Default 0.25.
        progress: f64,
        /// Distance kept between the robot's disc and the boundary, m. Default 0.2.
        follow_distance: f64,
        /// How far around the robot the boundary is looked for, m. Default 2.0.
        sense_range: f64,
        /// Distance from the hit-target line that counts as on it, m. Default 0.15.
        line_tolerance: f64,
        /// How much closer than the hit point the robot must be to leave, m. Default 0.2.
        leave_gain: f64,
        /// Following longer than this counts as going all the way round, s. Default 60.
        max_follow_time: f64,
        /// Speed while following, fraction of `controller.v_max`. Default 0.6.
        follow_speed: f64,
        /// Certainty value from which a cell is part of a boundary. Default 3.
        occupied_cv: i64,
    }
}

choice! {
    /// `sensor.kind` as written.
    pub enum SensorKindName {
        /// `"rotating"`: one sonar on a stepper turret.
        Rotating = "rotating",
        /// `"ring"`: `count` fixed sonars.
        Ring = "ring",
        /// `"ideal"`: `count` exact instantaneous rays.
        Ideal = "ideal",
    }
}

section! {
    /// `[sensor]`: the sensor arrangement and the sonar model.
    pub struct SensorSection {
        /// `"rotating"` (default), `"ring"` or `"ideal"`.
        kind: SensorKindName,
        /// Number of sonars / rays for `ring` and `ideal`, 1..=360. Default 12.
        count: i64,
        /// Full beam width, rad. Default 55 degrees.
        beam_width: f64,
        /// `beam_width` in degrees.
        beam_width_deg: f64,
        /// Sub-rays sampling the cone. Default 15.
        rays: i64,
        /// Minimum range, m. Default 0.03.
        min_range: f64,
        /// Maximum range, m. Default 6.0.
        max_range: f64,
        /// Reading resolution, m. Default 0.01.
        quantum: f64,
        /// Gaussian range noise, m. Default 0.
        noise_std: f64,
        /// Probability of a lost echo. Default 0.
        miss_probability: f64,
        /// `"acoustic"` (default: specular surfaces, edges, corners, the beam pattern, ring
        /// crosstalk) or `"nearest"` (the nearest surface anywhere in the cone).
        echo_model: EchoModelName,
        /// Largest angle between a sub-ray and a surface normal that still answers, rad.
        /// Default 10 degrees.
        critical_angle: f64,
        /// `critical_angle` in degrees.
        critical_angle_deg: f64,
        /// Relative strength of an edge's echo, in [0, 1]. Default 0.25.
        edge_strength: f64,
        /// Relative strength of the diffuse echo every surface gives, in [0, 1]. Default 0.25.
        diffuse_strength: f64,
        /// A ring fired in this many interleaved groups. Default 1 (all together).
        firing_groups: i64,
    }
}

choice! {
    /// `sensor.echo_model` as written.
    pub enum EchoModelName {
        /// `"acoustic"`.
        Acoustic = "acoustic",
        /// `"nearest"`.
        Nearest = "nearest",
    }
}

section! {
    /// `[schedule]`: the scan schedule, the sensor timing and the reading table.
    pub struct ScheduleSection {
        /// A full scan every n-th cycle. Default 5.
        full_every: i64,
        /// Full-scan step, rad. Default 36 degrees.
        full_step: f64,
        /// `full_step` in degrees.
        full_step_deg: f64,
        /// Readings per targeted cycle. Default 3.
        targeted_count: i64,
        /// Span of a targeted cycle, rad. Default 54 degrees.
        targeted_span: f64,
        /// `targeted_span` in degrees.
        targeted_span_deg: f64,
        /// Angular resolution of the reading table: a reading supersedes the earlier cycles'
        /// entries within half of 360 / `directions` degrees of its bearing. Default 10 for the
        /// rotating sonar, `sensor.count` for a ring or the ideal sensor.
        directions: i64,
        /// Weight of a reading-table entry not refreshed this cycle. Default 0.5.
        extrapolated_weight: f64,
        /// Readings older than this (s) are dropped from the table. Default none.
        max_age: f64,
        /// Time of one ranging, s. Default 0.065.
        ranging_time: f64,
        /// Turret motor steps per turn. Default 4096.
        turret_steps_per_turn: f64,
        /// Turret step rate, steps/s. Default 800.
        turret_step_rate: f64,
        /// Settle time after a turret move, s. Default 0.02.
        settle_time: f64,
        /// What targeted readings are centred on: `"target"` (the paper's) or `"travel"` (the
        /// direction the robot steers to). Default `"travel"` with the safety governor on,
        /// `"target"` with it off.
        targeted_center: TargetedCenterName,
    }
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

choice! {
    /// `grid.update` as written.
    pub enum GridUpdateName {
        /// `"axis"`: HIMM along the acoustic axis (the paper); with `grid.conical`, the
        /// unweighted arc.
        Axis = "axis",
        /// `"cone"`: the beam-aware update over the whole cone ([`crate::grid::ConeUpdate`]).
        Cone = "cone",
        /// `"bayes"`: log-odds evidence with an unknown state ([`crate::grid::BayesUpdate`]).
        Bayes = "bayes",
    }
}

choice! {
    /// `grid.source` as written.
    pub enum GridSourceName {
        /// `"sensor"`: the readings' evidence (default).
        Sensor = "sensor",
        /// `"truth"`: the simulator's diagnostic oracle, the true occupancy of each reading's
        /// cone ([`crate::grid::GridSource::Truth`]).
        Truth = "truth",
    }
}

/// The grid update a sensor of `kind` gets when `grid.update` is not given: `"bayes"` for the
/// two sonars (the rotating one and the ring, whose beam is 55 degrees wide), `"axis"` for
/// the ideal sensor's exact rays (the paper's update).
///
/// ```
/// use vff_core::scenario::{GridUpdateName, SensorKindName, default_grid_update};
/// assert_eq!(default_grid_update(SensorKindName::Ideal), GridUpdateName::Axis);
/// assert_eq!(default_grid_update(SensorKindName::Rotating), GridUpdateName::Bayes);
/// ```
pub fn default_grid_update(kind: SensorKindName) -> GridUpdateName {
    match kind {
        // Measured on the generated suite (issue 22, generated:count=300,seed=21, acoustic
        // sensor, governor on): the Bayesian update reaches 0.57 against the cone update's
        // 0.29 for the rotating sonar with VFF (0.53 against 0.30 with VFH+), the ring 0.43
        // against 0.00 with VFF (0.69 against 0.05 with VFH+); collisions 0.00-0.01 either
        // way. (Issue 17 chose the cone over the axis update the same way.)
        SensorKindName::Rotating | SensorKindName::Ring => GridUpdateName::Bayes,
        // The ideal sensor's exact rays: the paper's axis update.
        SensorKindName::Ideal => GridUpdateName::Axis,
    }
}

section! {
    /// `[grid]`: the certainty grid.
    pub struct GridSection {
        /// Cell side, m. Default 0.1.
        cell_size: f64,
        /// Largest certainty value, 1..=255. Default 15.
        cv_max: i64,
        /// HIMM increment. Default 3.
        increment: i64,
        /// HIMM decrement. Default 1.
        decrement: i64,
        /// Lower-left corner `[x, y]`, m. Default: automatic (see [`GridSection::margin`]).
        origin: [f64; 2],
        /// Cells along x. Default: automatic.
        width: i64,
        /// Cells along y. Default: automatic.
        height: i64,
        /// Margin (m) of the automatic grid around the world's bounds, the start and the target.
        /// Default 2.
        margin: f64,
        /// Conical (beam-wide) update. Default false.
        conical: ConicalSetting,
        /// Conical update with this half-angle in degrees.
        conical_deg: f64,
        /// The update rule: `"axis"`, `"cone"` or `"bayes"` (half-angle `sensor.beam_width /
        /// 2`). Default: [`default_grid_update`] of `sensor.kind`. `"cone"` and `"bayes"`
        /// exclude `conical`.
        update: GridUpdateName,
        /// Where the evidence comes from: `"sensor"` (default) or `"truth"`, a diagnostic
        /// oracle that writes the true occupancy into each reading's cone (simulator only).
        source: GridSourceName,
        /// The CV a cell known occupied reads with `"bayes"` or `"truth"`, 1..=cv_max.
        /// Default 15 for both navigators (measured on the generated worlds).
        occupied_cv: i64,
        /// `"bayes"`: chance that an occupied cell on the axis answers, in (0, 1). Default 0.9.
        p_detect: f64,
        /// `"bayes"`: chance of an echo from an arc of free cells, in (0, 1). Default 0.05.
        p_false: f64,
        /// `"bayes"`: probability that a cell nobody has seen is occupied, in (0, 1). Default
        /// 0.1.
        prior: f64,
        /// `"bayes"`: on-axis range (m) out to which a small reflector answers; free evidence
        /// reaches it times the beam gain. Default: `sensor.max_range`.
        clear_range: f64,
        /// `"bayes"`: triangulate point-like reflectors where the arcs of echoes from
        /// different places meet ([`crate::grid::Triangulation`]). Default false.
        triangulate: bool,
        /// CV removed per decay interval; giving it (or `decay_interval`) enables decay.
        decay_amount: i64,
        /// Decay interval, s.
        decay_interval: f64,
    }
}

choice! {
    /// `sim.mode` as written.
    pub enum SimModeName {
        /// `"sampled"`.
        Sampled = "sampled",
        /// `"continuous"`.
        Continuous = "continuous",
    }
}

section! {
    /// `[sim]`: the simulator.
    pub struct SimSection {
        /// `"sampled"` (default) or `"continuous"`.
        mode: SimModeName,
        /// Control period, s. Default 0.05.
        control_period: f64,
        /// Time limit, s. Default 120.
        t_max: f64,
        /// RK23 relative tolerance. Default 1e-3.
        rtol: f64,
        /// RK23 absolute tolerance. Default 1e-6.
        atol: f64,
        /// Noise seed, `>= 0`. Default 0.
        seed: i64,
        /// Stuck detection time, s. Default 20.
        stuck_time: f64,
        /// Stuck detection progress, m. Default 0.05.
        stuck_distance: f64,
        /// Time simulated after arrival, s. Default 2.
        after_arrival: f64,
        /// Turn rate counted by the zigzag index, rad/s. Default 0.1.
        zigzag_threshold: f64,
    }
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

choice! {
    /// An obstacle's (or a cluster shape's) `kind`.
    pub enum ObstacleKind {
        /// `center`, `radius`.
        Circle = "circle",
        /// `center`, `size = [w, h]` or `half_extents`, `angle`.
        Box = "box",
        /// A wall `from` -> `to`.
        Segment = "segment",
        /// Walls through `points`, `closed` or not.
        Polyline = "polyline",
        /// A solid simple polygon through `points` (convex or not).
        Polygon = "polygon",
        /// Several `shapes` moved together.
        Cluster = "cluster",
    }
}

impl ObstacleKind {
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

choice! {
    /// `world.obstacles.mode`: how a waypoint path continues.
    pub enum PathModeName {
        /// `"loop"` (default).
        Loop = "loop",
        /// `"pingpong"`.
        Pingpong = "pingpong",
    }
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
