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
//!
//! [`Setup`]: crate::sim::Setup
//! [`World`]: crate::world::World
//! [`ParamError`]: crate::error::ParamError
//! [`WorldError`]: crate::world::WorldError
//! [`SimError`]: crate::sim::SimError
#![allow(
    clippy::result_large_err,
    reason = "errors are built once on the cold set-up path; a flat struct is easiest to match"
)]

mod build;
mod build_world;
mod builtin;
mod check;
mod error;
mod keys;
mod locate;
mod location;
mod overrides;
mod sections;
pub mod shared;
#[cfg(test)]
mod test_support;

pub use self::builtin::{BUILTIN_GROUPS, builtin, builtin_group, builtin_names};
pub use self::error::{ScenarioError, ScenarioErrorKind};
pub use self::keys::{KeyInfo, schema_keys};
pub use self::sections::{
    ConicalSetting, ControllerSection, EchoModelName, EscapeModeName, EscapeSection,
    ForceSourceName, GridSection, GridSourceName, GridUpdateName, MethodName, NavigatorSection,
    ObstacleKind, ObstacleSpec, PathModeName, RobotSection, SafetySection, ScheduleSection,
    SensorKindName, SensorSection, SimModeName, SimSection, TargetSection, TargetedCenterName,
    VffSection, VfhSection, WorldSection, default_grid_update,
};

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::String;

use serde::{Deserialize, Serialize};

use self::check::parse_checked;
use self::location::Origin;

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
}

#[cfg(test)]
mod tests {
    use alloc::string::ToString;

    use super::test_support::{parse, setup_of};
    use super::*;
    use crate::math::Vec2;
    use crate::sim::SensorKind;
    use crate::vff::ForceSource;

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
}
