//! Run logs as MCAP files that Foxglove opens (feature `mcap`).
//!
//! A [`Recorder`] is a [`sim::Observer`](vff_core::sim::Observer): hand it to
//! [`sim::run`](vff_core::sim::run) and every trajectory sample, sonar reading and the outcome
//! go into one `.mcap` file, chunked and zstd-compressed, that Foxglove shows in its 3D, Log
//! and Plot panels. [`summarize`] reads a log back (topics, message counts, duration, the
//! scenario it came from), also when the file was cut short.
//!
//! ```no_run
//! # fn demo(setup: &vff_core::sim::Setup) -> Result<(), Box<dyn std::error::Error>> {
//! use vff_io::record::{RecordOptions, Recorder, summarize};
//! let mut recorder = Recorder::create("run.mcap", setup, RecordOptions::default())?;
//! let result = vff_core::sim::run(setup, &mut recorder)?;
//! recorder.finish()?; // writes the summary and the index
//! let log = summarize(&std::fs::read("run.mcap")?)?;
//! println!("{log}");
//! # let _ = result; Ok(()) }
//! ```
//!
//! # What a log holds
//! Every message is JSON (message encoding `json`) against a JSON Schema (schema encoding
//! `jsonschema`) named after Foxglove's well-known schema, so Foxglove recognises it. Times
//! are `{sec, nsec}` objects, byte arrays base64 strings, enums integers. The log time of a
//! message is its simulated time (`t` seconds map to `round(t * 1e9)` ns). Frames: `world`
//! (the simulator's fixed frame, z up), `robot` (x ahead, y to the left) and `sonar` (the
//! sensor, x along the beam axis).
//!
//! | topic | schema | content, rate |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | `world -> robot` every [`RecordOptions::tf_period`] (default 0.1 s) and at the last sample; `robot -> sonar` (rotation = the turret angle) at every reading of the rotating sonar, identity once at the start for the ring and ideal sensors |
//! | `/robot/pose` | `foxglove.PoseInFrame` | the pose in `world` every [`RecordOptions::pose_period`] (default 0: every sample, i.e. every control update) and at the last sample |
//! | `/robot/path` | `foxglove.PosesInFrame` | the path driven so far (poses at least [`RecordOptions::path_resolution`] apart, plus the latest), every [`RecordOptions::path_period`] and at the end |
//! | `/grid` | `foxglove.Grid` | the certainty grid as one `UINT8` field `cv`, every [`RecordOptions::grid_period`], and whenever it changed but at most every [`RecordOptions::grid_min_period`], and the final grid at the end |
//! | `/sonar` | `foxglove.LaserScan` | the rotating sonar: one scan per reading; the ring and ideal sensors: one scan per firing, over the whole ring (see below) |
//! | `/forces` | `foxglove.SceneUpdate` | arrows for the repulsive (red), attractive (green) and resultant (blue) forces at the robot, every [`RecordOptions::forces_period`] (default 0.25 s) and at the last sample |
//! | `/world` | `foxglove.SceneUpdate` | the whole scene: obstacles, the target, the robot's footprint; at the start, and every `path_period` while an obstacle moves |
//! | `/vfh` | `foxglove.LaserScan` | only with `navigator.method = "vfh+"`: VFH+'s masked polar histogram around the robot every [`vff_core::sim::HISTOGRAM_PERIOD`] (0.25 s): `frame_id = "world"`, `pose` = the robot's position with no rotation, ray `k` = sector `k` (world direction `k * sector_width`), range 1 m for a blocked sector, 2 m for an open one, 3 m for the chosen direction's sector; `intensities` = the primary histogram (`CV^2` units) |
//! | `/events` | `foxglove.Log` | `start`, then `arrival` / `collision` / `stuck` / `timeout` (and anything [`Recorder::log`] adds, e.g. sensor faults; a targeted reading skipped at the turret's cable limit, level debug) |
//!
//! Plus one metadata record named [`METADATA_NAME`] (`"vff"`) with the scenario text (key
//! `scenario`, when [`RecordOptions::scenario_toml`] is given), the versions and the run's
//! settings, so a log describes itself and the run can be repeated from it.
//!
//! ## Field choices
//! - **Grid**: `pose` = the grid's lower-left corner in `world` (identity rotation),
//!   `column_count` = width, `cell_size` = `{s, s}`, `row_stride` = width, `cell_stride` = 1,
//!   `fields = [{name: "cv", offset: 0, type: 1 (UINT8)}]`, `data` = the CVs row-major with
//!   row 0 at the lowest y: exactly [`CertaintyGrid::cells`](vff_core::grid::CertaintyGrid::cells).
//! - **Ring and ideal sensors**: all `count` sonars fire at one time from one pose, so a
//!   firing is one scan, as a LaserScan is meant to be: `frame_id = "world"`, `pose` = the
//!   robot at the firing, `start_angle = 0`, `end_angle = (count - 1) * 2 pi / count`, ray `k`
//!   = sonar `k` (robot angle `k * 2 pi / count`) with its range (or the no-echo range) and
//!   intensity 1 (echo) or 0 (none). A firing a run ends inside is written reading by
//!   reading, as below.
//! - **Rotating sonar** (each reading its own beam at its own time): `frame_id = "world"` and
//!   `pose` = the sensor at the pose the reading was taken
//!   from, rotated to the beam's world bearing, so a scan stays where it was measured. The
//!   beam is drawn as a fan of [`RecordOptions::sonar_fan_rays`] equal ranges from
//!   `start_angle = -beam/2` to `end_angle = +beam/2` (the sonar cannot tell where in its cone
//!   the echo came from; an ideal ray re-published extrapolated is a 2-ray fan 2 degrees
//!   wide). No echo: every range is [`no_echo_range`] (the maximum range plus 1 cm: "nothing up to the
//!   maximum range") and the intensities are 0. A fresh reading has intensities 1. At the end
//!   of each scan cycle, every reading-table entry of an earlier cycle (an echo not refreshed
//!   in that cycle) is published again at its original place, stamped with the time the
//!   cycle ended, with intensity = the extrapolated weight
//!   ([`ReadingConfig::extrapolated_weight`](vff_core::readings::ReadingConfig)), so in Foxglove
//!   (colour by intensity, with a decay time) fresh and extrapolated readings are told apart.
//! - **Forces** are in the VFF's force units; an arrow is `|F| * force_scale` metres long
//!   (default scale: the attractive force `Fct` draws 0.5 m). The entity's metadata carries
//!   the components (`repulsive_x`, ..., `resultant_y`) as decimal strings.
//! - **Numbers**: `/robot/pose` and `/tf` carry full `f64` precision (shortest round-trip
//!   decimals), so a pose read back equals the trajectory sample; everything else is only
//!   drawn and is rounded to 1e-6 (micrometres, microradians), which keeps messages short
//!   and cheap to write. The force components in `/forces` metadata are exact.
//! - **World**: circles are cylinders 0.3 m tall, boxes cubes, segments line strips,
//!   polylines line strips or loops, polygons line loops (outline); moving obstacles are
//!   orange and placed where they are at the message's time; the target is a green sphere
//!   of the goal tolerance's radius; the robot's footprint is a `frame_locked` cylinder in
//!   the `robot` frame.
//!
//! # Reliability
//! - [`Recorder::create`] creates the file, writes the header, schemas, channels, metadata
//!   and the first messages, and flushes them to the file before the run starts: a log that
//!   cannot be written (no permission, no such directory, disk full) is an error naming the
//!   path at the start, not a lost run at the end.
//! - Call [`Recorder::finish`]: it writes the last grid and path, the summary and the index,
//!   and reports any write error met during the run (an [`Observer`] cannot return errors, so
//!   the first one is kept and recording stops; the run itself goes on unchanged).
//! - A recorder dropped without `finish` still closes the file (errors ignored). A process
//!   that is killed part way leaves a file without a summary:
//!   every completed chunk in it is readable, and [`summarize`] reads it by scanning the
//!   records and stopping cleanly at the first incomplete one. Smaller
//!   [`RecordOptions::chunk_size`] loses less; [`Recorder::flush`] closes the current chunk.
//! - Recording never changes a run: the recorder only reads what the simulator hands it.
//! - By default the log is written on a thread of the recorder's own
//!   ([`RecordOptions::background`]): the observer calls only copy what the log needs into a
//!   bounded queue, so a slow disk or a compressing chunk never stalls the simulator or the
//!   robot loop. The bytes written are the same as with `background: false`. A write error
//!   on that thread shows in [`Recorder::error`] once its batch has been handed over, and
//!   always in [`Recorder::flush`] and [`Recorder::finish`]. Dropping the recorder waits
//!   for the writer thread to close the log.

use alloc::borrow::ToOwned;
use alloc::boxed::Box;
use alloc::collections::BTreeMap;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt;
use core::sync::atomic::{AtomicU32, Ordering};
use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, mpsc};
use std::thread;

use mcap::records::{MessageHeader, Metadata};
use mcap::{McapError, WriteOptions, Writer};

use vff_core::error::{ParamError, non_negative, positive};
use vff_core::grid::CertaintyGrid;
use vff_core::math::{Pose2, Vec2, angle_diff, atan2, norm, sin_cos, wrap_angle};
use vff_core::metrics::{Outcome, Sample};
use vff_core::navigator::Navigator;
use vff_core::readings::Entry;
use vff_core::sim::{Observer, ReadingRecord, SensorKind, Setup, Severity, SimMode};
use vff_core::vff::Forces;
use vff_core::world::{Geometry, Obstacle};

/// The JSON Schema documents of the schemas (`schema.rs`).
mod schema;
/// Reading a log back (`summary.rs`).
mod summary;

pub use summary::{LogSummary, TopicSummary, summarize};

/// Topic of the frame transforms (`foxglove.FrameTransform`).
pub const TOPIC_TF: &str = "/tf";
/// Topic of the robot's pose at every sample (`foxglove.PoseInFrame`).
pub const TOPIC_POSE: &str = "/robot/pose";
/// Topic of the path driven so far (`foxglove.PosesInFrame`).
pub const TOPIC_PATH: &str = "/robot/path";
/// Topic of the certainty grid (`foxglove.Grid`).
pub const TOPIC_GRID: &str = "/grid";
/// Topic of VFH+'s polar histogram (`foxglove.LaserScan`), in VFH+ runs only.
pub const TOPIC_VFH: &str = "/vfh";
/// Range (m) of a blocked, an open and the chosen sector on [`TOPIC_VFH`].
pub const VFH_RANGES: [f64; 3] = [1.0, 2.0, 3.0];

/// Topic of the sonar readings (`foxglove.LaserScan`).
pub const TOPIC_SONAR: &str = "/sonar";
/// Topic of the force arrows (`foxglove.SceneUpdate`).
pub const TOPIC_FORCES: &str = "/forces";
/// Topic of the obstacles, the target and the robot's footprint (`foxglove.SceneUpdate`).
pub const TOPIC_WORLD: &str = "/world";
/// Topic of the run's events (`foxglove.Log`).
pub const TOPIC_EVENTS: &str = "/events";

/// Every topic of a log with its schema name, in channel order.
pub const TOPICS: [(&str, &str); 8] = [
    (TOPIC_TF, "foxglove.FrameTransform"),
    (TOPIC_POSE, "foxglove.PoseInFrame"),
    (TOPIC_PATH, "foxglove.PosesInFrame"),
    (TOPIC_GRID, "foxglove.Grid"),
    (TOPIC_SONAR, "foxglove.LaserScan"),
    (TOPIC_FORCES, "foxglove.SceneUpdate"),
    (TOPIC_WORLD, "foxglove.SceneUpdate"),
    (TOPIC_EVENTS, "foxglove.Log"),
];

/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// Name of the metadata record describing the run.
pub const METADATA_NAME: &str = "vff";
/// Metadata key of the scenario text.
pub const METADATA_SCENARIO: &str = "scenario";
/// Value of the metadata key `log_format`: bumped when the layout of a log changes.
pub const LOG_FORMAT: &str = "vff-run-log/1";
/// The fixed frame.
pub const FRAME_WORLD: &str = "world";
/// The robot's frame (x ahead, y to the left).
pub const FRAME_ROBOT: &str = "robot";
/// The sonar's frame (x along the beam axis).
pub const FRAME_SONAR: &str = "sonar";

/// Version of this crate, written into every log.
const VERSION: &str = env!("CARGO_PKG_VERSION");
/// Height of the obstacle solids drawn in `/world`, m.
const OBSTACLE_HEIGHT: f64 = 0.3;
/// Height at which wall lines are drawn, m (just above the grid at z = 0).
const LINE_Z: f64 = 0.02;
/// Thickness of wall lines, m.
const LINE_THICKNESS: f64 = 0.03;
/// Height of the robot's footprint cylinder, m.
const ROBOT_HEIGHT: f64 = 0.1;
/// Width of the fan drawn for the ideal sensor's exact ray, rad (2 degrees).
const IDEAL_FAN_WIDTH: f64 = 2.0 * core::f64::consts::PI / 180.0;
/// A path pose is kept when the heading turned at least this much since the last kept one,
/// rad.
const PATH_TURN_RESOLUTION: f64 = 0.1;
/// Margin added to the maximum range for readings without echo, m.
const NO_ECHO_MARGIN: f64 = 0.01;
/// Slack in period comparisons, s (control times are `k * period` in floating point).
const TIME_SLACK: f64 = 1e-9;

const COLOR_STATIC: [f64; 4] = [0.55, 0.55, 0.6, 0.9];
const COLOR_MOVING: [f64; 4] = [1.0, 0.55, 0.1, 0.9];
const COLOR_TARGET: [f64; 4] = [0.1, 0.8, 0.2, 0.6];
const COLOR_ROBOT: [f64; 4] = [0.2, 0.4, 1.0, 0.8];
const COLOR_REPULSIVE: [f64; 4] = [0.9, 0.15, 0.15, 1.0];
const COLOR_ATTRACTIVE: [f64; 4] = [0.1, 0.75, 0.2, 1.0];
const COLOR_RESULTANT: [f64; 4] = [0.15, 0.35, 1.0, 1.0];

/// The range written for a reading without echo by a sensor of maximum range `max_range`
/// (m): `max_range + 0.01`. Readers test `range > max_range` (the maximum range is in the
/// metadata as `sensor.max_range`).
pub fn no_echo_range(max_range: f64) -> f64 {
    max_range + NO_ECHO_MARGIN
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Why a log could not be written or read.
#[derive(Debug)]
pub enum RecordError {
    /// The log file could not be created, or its first records could not be written to it.
    Create {
        /// The path given.
        path: PathBuf,
        /// What the operating system (or the writer) said.
        source: io::Error,
    },
    /// Writing the log failed during the run or while finishing it.
    Write(McapError),
    /// A recording option is out of range.
    Param(ParamError),
    /// The bytes are not an MCAP file (wrong magic).
    NotMcap,
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RecordError::Create { path, source } => {
                write!(f, "cannot write the run log `{}`: {source}", path.display())
            }
            RecordError::Write(e) => match e {
                McapError::Io(io) => write!(f, "writing the run log failed: {io}"),
                other => write!(f, "writing the run log failed: {other}"),
            },
            RecordError::Param(e) => write!(f, "{e}"),
            RecordError::NotMcap => write!(f, "not an MCAP file (the magic bytes are missing)"),
        }
    }
}

impl core::error::Error for RecordError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            RecordError::Create { source, .. } => Some(source),
            RecordError::Write(e) => Some(e),
            RecordError::Param(e) => Some(e),
            RecordError::NotMcap => None,
        }
    }
}

impl From<McapError> for RecordError {
    fn from(e: McapError) -> Self {
        RecordError::Write(e)
    }
}

impl From<ParamError> for RecordError {
    fn from(e: ParamError) -> Self {
        RecordError::Param(e)
    }
}

// ---------------------------------------------------------------------------------------------
// Options and scene
// ---------------------------------------------------------------------------------------------

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Uncompressed chunks.
    None,
    /// zstd at level 1 (its fastest; on these logs also no larger than the default level),
    /// without zstd's own worker threads, so recording costs one core at most (the
    /// recorder's writer thread, see [`RecordOptions::background`]).
    #[default]
    Zstd,
}

/// How a [`Recorder`] writes. Keys in errors are `record.<field>`.
///
/// The periods are simulated time between two messages of a topic; `0` writes at every
/// control update. A topic that skips samples still gets the last sample at the end of the
/// run. The defaults: `/robot/pose` and the sonar scans at every update, `/tf` at 10 Hz
/// (Foxglove interpolates between transforms), the force arrows at 4 Hz, the grid at 1 Hz
/// and on change at most at 2 Hz, the path at 1 Hz. Each message costs the mcap writer a
/// few thousand instructions whatever its size (zstd included), and the simulator is so fast
/// that recording `paper-fig2b` at these rates costs more than simulating it; see the README
/// for the figures.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// `/robot/pose` is written at least this far apart, s (>= 0). Default 0: every control
    /// update, so the poses read back equal the trajectory.
    pub pose_period: f64,
    /// The `world -> robot` transform of `/tf` is written at least this far apart, s
    /// (>= 0). Default 0.1.
    pub tf_period: f64,
    /// `/forces` is written at least this far apart, s (>= 0). Default 0.25.
    pub forces_period: f64,
    /// `/grid` is written at least this often, s (> 0). Default 1.0.
    pub grid_period: f64,
    /// ... and whenever it changed since the last write, but not more often than this, s
    /// (`0..=grid_period`). Default 0.5.
    pub grid_min_period: f64,
    /// `/robot/path` (and `/world` while obstacles move) is written this often, s (> 0).
    /// Default 1.0.
    pub path_period: f64,
    /// Poses of `/robot/path` are kept at least this far apart, m (>= 0; a turn of 0.1 rad
    /// also keeps one). Default 0.05.
    pub path_resolution: f64,
    /// Target size of a chunk before compression, bytes (`1024..=2^30`). A killed run loses at
    /// most the chunk being written. Default 256 KiB.
    pub chunk_size: u64,
    /// Chunk compression. Default zstd.
    pub compression: Compression,
    /// Number of rays of the fan that draws a sonar beam in `/sonar` (`2..=1024`). Default 9.
    pub sonar_fan_rays: usize,
    /// Arrow length per force unit in `/forces`, m (> 0); `None` (default): 0.5 m / `Fct`.
    pub force_scale: Option<f64>,
    /// The scenario's text (TOML), stored in the metadata under `scenario` so the run can be
    /// repeated from its log. Default none.
    pub scenario_toml: Option<String>,
    /// Write the log on a thread of its own (default `true`): the simulator or the robot loop
    /// only copies what the log needs (the sample, the reading, the forces, the grid when it
    /// is due) and goes on, while the writer thread builds the JSON messages, compresses the
    /// chunks and does the file I/O. `false` does all of it on the caller's thread, inside
    /// the observer calls. Both write the same bytes.
    pub background: bool,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            pose_period: 0.0,
            tf_period: 0.1,
            forces_period: 0.25,
            grid_period: 1.0,
            grid_min_period: 0.5,
            path_period: 1.0,
            path_resolution: 0.05,
            chunk_size: 256 * 1024,
            compression: Compression::Zstd,
            sonar_fan_rays: 9,
            force_scale: None,
            scenario_toml: None,
            background: true,
        }
    }
}

impl RecordOptions {
    /// Check every option; the error names it (`record.grid_period`, ...).
    pub fn validate(&self) -> Result<(), ParamError> {
        let _ = non_negative("record.pose_period", self.pose_period)?;
        let _ = non_negative("record.tf_period", self.tf_period)?;
        let _ = non_negative("record.forces_period", self.forces_period)?;
        let _ = positive("record.grid_period", self.grid_period)?;
        let _ = non_negative("record.grid_min_period", self.grid_min_period)?;
        if self.grid_min_period > self.grid_period {
            return Err(ParamError::new(
                "record.grid_min_period",
                self.grid_min_period,
                "a period in s between 0 and record.grid_period",
            ));
        }
        let _ = positive("record.path_period", self.path_period)?;
        let _ = non_negative("record.path_resolution", self.path_resolution)?;
        if !(1024..=1 << 30).contains(&self.chunk_size) {
            return Err(ParamError::new(
                "record.chunk_size",
                self.chunk_size as f64,
                "a size in bytes between 1024 and 2^30",
            ));
        }
        if !(2..=1024).contains(&self.sonar_fan_rays) {
            return Err(ParamError::new(
                "record.sonar_fan_rays",
                self.sonar_fan_rays as f64,
                "an integer in 2..=1024",
            ));
        }
        if let Some(s) = self.force_scale {
            let _ = positive("record.force_scale", s)?;
        }
        Ok(())
    }
}

/// What a log shows besides the navigator's state: the obstacles, the target, the robot and
/// sensor, and settings for the metadata. Built from a simulator [`Setup`] with
/// [`RecordScene::from_setup`] (or `From<&Setup>`); a robot fills it in from its
/// configuration (no obstacles).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordScene {
    /// The obstacles as at `t = 0` (moving ones are placed by their motion).
    pub obstacles: Vec<Obstacle>,
    /// The start pose, m and rad.
    pub start: Pose2,
    /// The target, m.
    pub target: Vec2,
    /// The goal tolerance (radius of the target sphere), m.
    pub goal_tolerance: f64,
    /// The robot's radius, m.
    pub robot_radius: f64,
    /// The sensor arrangement.
    pub sensor: SensorKind,
    /// Full width of the sonar beam, rad, in `(0, pi)`.
    pub beam_width: f64,
    /// The sensor's maximum range, m.
    pub max_range: f64,
    /// The attractive force's magnitude `Fct` (sets the default arrow scale).
    pub fct: f64,
    /// Extra metadata entries (settings of the run), written into the `vff` record.
    pub info: BTreeMap<String, String>,
}

impl RecordScene {
    /// The scene of a simulator setup; `info` holds the `sim.*` and `sensor.*` settings.
    pub fn from_setup(setup: &Setup) -> Self {
        let mut info = BTreeMap::new();
        let mode = match setup.sim.mode {
            SimMode::Sampled => "sampled",
            SimMode::Continuous => "continuous",
        };
        let mut put = |k: &str, v: String| {
            let _ = info.insert(k.to_owned(), v);
        };
        put("sim.mode", mode.to_owned());
        put("sim.seed", setup.sim.seed.to_string());
        put("sim.control_period", setup.sim.control_period.to_string());
        put("sim.t_max", setup.sim.t_max.to_string());
        put("sensor.kind", setup.sensor.name().to_owned());
        if let SensorKind::Ring { count } | SensorKind::Ideal { count } = setup.sensor {
            put("sensor.count", count.to_string());
        }
        Self {
            obstacles: setup.world.obstacles().to_vec(),
            start: setup.robot.start,
            target: setup.target,
            goal_tolerance: setup.navigator.controller.goal_tolerance,
            robot_radius: setup.robot.radius,
            sensor: setup.sensor,
            beam_width: setup.sonar.beam_width,
            max_range: setup.sonar.max_range,
            fct: setup.navigator.vff.fct,
            info,
        }
    }

    /// Check the numbers the log draws with.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("robot.start", self.start.x),
            ("robot.start", self.start.y),
            ("robot.start", self.start.theta),
            ("target.position", self.target.x),
            ("target.position", self.target.y),
        ] {
            let _ = vff_core::error::finite(name, v)?;
        }
        let _ = positive("controller.goal_tolerance", self.goal_tolerance)?;
        let _ = positive("robot.radius", self.robot_radius)?;
        let _ = positive("sensor.max_range", self.max_range)?;
        let _ = non_negative("vff.fct", self.fct)?;
        if !(self.beam_width > 0.0 && self.beam_width < core::f64::consts::PI) {
            return Err(ParamError::new(
                "sensor.beam_width",
                self.beam_width,
                "an angle in (0, pi) radians",
            ));
        }
        Ok(())
    }
}

impl From<&Setup> for RecordScene {
    fn from(setup: &Setup) -> Self {
        RecordScene::from_setup(setup)
    }
}

/// Severity of an `/events` message (the integers of `foxglove.Log`'s `level`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    /// 1.
    Debug = 1,
    /// 2: start, arrival.
    Info = 2,
    /// 3: stuck, timeout, a run without outcome.
    Warning = 3,
    /// 4: collision, sensor faults.
    Error = 4,
    /// 5.
    Fatal = 5,
}

// ---------------------------------------------------------------------------------------------
// Recorder
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
struct ChannelIds {
    /// The `foxglove.LaserScan` schema (for [`TOPIC_VFH`], added when first used).
    laser_schema: u16,
    /// [`TOPIC_VFH`], once a VFH+ histogram came.
    vfh: Option<u16>,
    tf: u16,
    pose: u16,
    path: u16,
    grid: u16,
    sonar: u16,
    forces: u16,
    world: u16,
    events: u16,
}

#[derive(Debug, Clone, Copy)]
struct GridMeta {
    width: usize,
    cell_size: f64,
    origin: Vec2,
}

/// A grid to write: the cells at a time, with the geometry they were taken with.
#[derive(Debug, Clone)]
struct GridFrame {
    /// Time of the message, s.
    t: f64,
    meta: GridMeta,
    cells: Vec<u8>,
}

/// What the front of a [`Recorder`] hands its writer: a copy of everything the log needs
/// from one observer call, so the writer never looks at the navigator.
#[derive(Debug, Clone)]
enum Item {
    /// A trajectory sample with the turret angle and the forces after it, and the grid if it
    /// is due now.
    Sample {
        sample: Sample,
        turret: f64,
        forces: Forces,
        grid: Option<Box<GridFrame>>,
    },
    /// A fresh reading.
    Reading(ReadingRecord),
    /// A reading-table entry used extrapolated in the scan cycle that ended at `t`.
    Extrapolated { t: f64, entry: Entry, weight: f64 },
    /// The outcome, with the last grid if it changed after it was last written.
    Outcome {
        outcome: Outcome,
        grid: Option<Box<GridFrame>>,
    },
    /// An `/events` message.
    Log {
        t: f64,
        level: LogLevel,
        message: String,
    },
    /// VFH+'s histograms after a command.
    Histogram(Box<vff_core::sim::HistogramFrame>),
}

/// Builds the messages and writes them with the mcap writer: the back of a [`Recorder`],
/// on the writer thread or inline.
struct Encoder<W: Write + Seek> {
    writer: Writer<W>,
    ch: ChannelIds,
    sequence: u32,
    opts: RecordOptions,
    scene: RecordScene,
    any_moving: bool,
    force_scale: f64,
    /// Reused JSON text buffer.
    buf: Vec<u8>,
    path: Vec<Pose2>,
    path_written: Option<f64>,
    world_written: f64,
    pose_written: Option<f64>,
    tf_written: Option<f64>,
    forces_written: Option<f64>,
    last_sample: Option<Sample>,
    /// The forces after the last sample (written at the end if `/forces` skipped it).
    last_forces: Forces,
    /// The readings of the ring or ideal sensor's current firing (same time and pose),
    /// written as one scan once all `count` are in.
    batch: Vec<ReadingRecord>,
    /// Reused (range, intensity) per ray of a ring scan.
    ring: Vec<(f64, f64)>,
    outcome_seen: bool,
    t_last: f64,
    error: Option<RecordError>,
}

/// What the writer thread is told.
enum Command {
    /// Items to write, in order.
    Items(Vec<Item>),
    /// Write the items so far, close the chunk, flush the writer, and answer (if asked to).
    Flush(Option<mpsc::SyncSender<Result<(), RecordError>>>),
    /// The run is over: write the end (with the last grid when the run had no outcome), the
    /// summary and the index, and return the writer.
    Finish(Option<Box<GridFrame>>),
}

/// What the writer thread reports as it goes.
#[derive(Debug, Default)]
struct Shared {
    /// Messages written so far.
    messages: AtomicU32,
    /// A copy of the first write error, once there is one.
    error: Mutex<Option<RecordError>>,
}

/// The writer thread of a [`Recorder`] and the items not yet sent to it.
struct Background<W> {
    tx: Option<mpsc::SyncSender<Command>>,
    /// Where the writer thread hands back the writer (or the first error) when it is done.
    done: Option<mpsc::Receiver<Result<W, RecordError>>>,
    shared: Arc<Shared>,
    pending: Vec<Item>,
    /// Time of the first pending item, s.
    pending_since: f64,
}

/// Where a [`Recorder`]'s items go.
enum Sink<W: Write + Seek> {
    Inline(Box<Encoder<W>>),
    Thread(Background<W>),
    /// After `finish`.
    Done,
}

/// The grid as last seen, and when it was last written.
#[derive(Debug, Default)]
struct GridTrack {
    cells: Vec<u8>,
    meta: Option<GridMeta>,
    /// When the cells last changed, s.
    time: f64,
    dirty: bool,
    written: Option<f64>,
}

/// Records a run into an MCAP log; see the [module docs](self) for what goes in.
///
/// Implements [`Observer`], so `sim::run(&setup, &mut recorder)` records a run. Call
/// [`Recorder::finish`] afterwards.
///
/// By default ([`RecordOptions::background`]) the messages are built, compressed and
/// written on a thread of the recorder's own: an observer call only copies the sample or
/// reading (and the grid when it is due) into a queue, so recording barely slows the run
/// or the robot loop, and a slow disk never stalls it. The queue is bounded: a writer that
/// falls far behind makes the observer calls wait rather than eat memory.
pub struct Recorder<W: Write + Seek> {
    sink: Sink<W>,
    grid: GridTrack,
    grid_period: f64,
    grid_min_period: f64,
    cycle: u64,
    skipped: u64,
    outcome_seen: bool,
    /// When the next VFH+ histogram is due, s.
    next_vfh: f64,
    /// The first write error seen by this side (a copy of the writer thread's).
    error: Option<RecordError>,
}

impl<W: Write + Seek> fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mode = match self.sink {
            Sink::Inline(_) => "inline",
            Sink::Thread(_) => "background",
            Sink::Done => "finished",
        };
        f.debug_struct("Recorder")
            .field("mode", &mode)
            .field("error", &self.error)
            .finish_non_exhaustive()
    }
}

impl Recorder<BufWriter<File>> {
    /// Create (or truncate) the log file at `path` and start recording into it.
    ///
    /// Everything that can fail before the run does fail here, with the path in the error:
    /// the file is created and the header, schemas, channels, metadata and first messages are
    /// flushed to it.
    pub fn create(
        path: impl AsRef<Path>,
        scene: impl Into<RecordScene>,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        let path = path.as_ref();
        let scene = scene.into();
        // Check the options before touching the file system.
        options.validate()?;
        scene.validate()?;
        let at = |source: io::Error| RecordError::Create {
            path: path.to_path_buf(),
            source,
        };
        let file = File::create(path).map_err(at)?;
        Recorder::new(BufWriter::new(file), scene, options).map_err(|e| match e {
            RecordError::Write(McapError::Io(source)) => at(source),
            RecordError::Write(other) => at(io::Error::other(other.to_string())),
            other => other,
        })
    }
}

/// Items queued on the caller's side before they go to the writer thread in one batch ...
const BATCH_ITEMS: usize = 256;
/// ... or once the oldest queued item is this old (simulated or loop time), s, so a robot's
/// log lags its loop by at most about this much.
const BATCH_AGE: f64 = 0.5;
/// Batches the writer thread may fall behind before the observer calls wait for it.
const QUEUE_BATCHES: usize = 16;

impl<W: Write + Seek + Send + 'static> Recorder<W> {
    /// Start recording into `writer`: writes the header, the schemas and channels, the
    /// metadata, the `start` event, the scene and (for the ring and ideal sensors) the static
    /// `robot -> sonar` transform, flushes, and then (with [`RecordOptions::background`])
    /// starts the writer thread.
    pub fn new(
        writer: W,
        scene: impl Into<RecordScene>,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        let background = options.background;
        let grid_period = options.grid_period;
        let grid_min_period = options.grid_min_period;
        let encoder = Encoder::new(writer, scene.into(), options)?;
        let sink = if background {
            let shared = Arc::new(Shared::default());
            shared.messages.store(encoder.sequence, Ordering::Relaxed);
            let (tx, rx) = mpsc::sync_channel(QUEUE_BATCHES);
            let theirs = Arc::clone(&shared);
            let (done_tx, done) = mpsc::sync_channel(1);
            run_on_worker(Box::new(move || {
                let result = serve(encoder, &rx, &theirs);
                Box::new(move || {
                    let _ = done_tx.send(result);
                })
            }))
            .map_err(|e| {
                RecordError::Write(McapError::Io(io::Error::new(
                    e.kind(),
                    format!("cannot start the log writer thread: {e}"),
                )))
            })?;
            Sink::Thread(Background {
                tx: Some(tx),
                done: Some(done),
                shared,
                pending: Vec::with_capacity(BATCH_ITEMS),
                pending_since: 0.0,
            })
        } else {
            Sink::Inline(Box::new(encoder))
        };
        Ok(Self {
            sink,
            grid: GridTrack::default(),
            grid_period,
            grid_min_period,
            cycle: 0,
            skipped: 0,
            outcome_seen: false,
            next_vfh: 0.0,
            error: None,
        })
    }

    /// The first write error met so far (recording stopped there), if any. With the writer
    /// thread, an error shows here once the batch it happened in has been handed over (at
    /// most about half a second of run time later) or after [`Recorder::flush`];
    /// [`Recorder::finish`] always reports it.
    pub fn error(&self) -> Option<&RecordError> {
        match &self.sink {
            Sink::Inline(e) => e.error.as_ref(),
            Sink::Thread(_) | Sink::Done => self.error.as_ref(),
        }
    }

    /// Messages written so far (with the writer thread: those it has written, not those still
    /// queued).
    pub fn message_count(&self) -> u32 {
        match &self.sink {
            Sink::Inline(e) => e.sequence,
            Sink::Thread(b) => b.shared.messages.load(Ordering::Relaxed),
            Sink::Done => 0,
        }
    }

    /// Write everything recorded so far, close the current chunk and flush the writer, so it
    /// all survives a crash (a robot may call this every few seconds). With the writer thread
    /// this waits until the thread has done so.
    /// After a write error, returns that error again (recording stays stopped).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        match &mut self.sink {
            Sink::Inline(e) => e.flush(),
            Sink::Thread(b) => {
                b.send(&mut self.error);
                if let Some(e) = &self.error {
                    return Err(copy_error(e));
                }
                let (reply, answer) = mpsc::sync_channel(1);
                let result = if b.tell(Command::Flush(Some(reply)), &mut self.error) {
                    answer.recv().unwrap_or_else(|_| Err(writer_gone()))
                } else {
                    Err(writer_gone())
                };
                if let Err(e) = &result {
                    let _ = self.error.get_or_insert_with(|| copy_error(e));
                }
                result
            }
            Sink::Done => Ok(()),
        }
    }

    /// Ask for a [`Recorder::flush`] without waiting for it: the writer thread writes what
    /// is queued, closes the chunk and flushes the writer when it gets there, while the caller
    /// goes on (a robot's control loop calls this every few seconds). An error it meets shows
    /// in [`Recorder::error`] later and in [`Recorder::finish`]. Without the writer thread
    /// this is [`Recorder::flush`], its error kept the same way.
    pub fn request_flush(&mut self) {
        match &mut self.sink {
            Sink::Inline(e) => {
                let _ = e.flush();
            }
            Sink::Thread(b) => {
                let _ = b.command(Command::Flush(None), &mut self.error);
            }
            Sink::Done => {}
        }
    }

    /// Add an `/events` message at time `t` (s), e.g. a sensor fault.
    pub fn log(&mut self, t: f64, level: LogLevel, message: &str) {
        self.push(
            t,
            Item::Log {
                t,
                level,
                message: message.to_owned(),
            },
        );
    }

    /// Write the final grid and path, the summary and the index, and hand back the writer
    /// (with the writer thread: wait for it to write everything queued, then end it).
    /// Returns the first write error of the run, if any. If the run had no outcome
    /// (cancelled or failed), a warning event says so.
    pub fn finish(mut self) -> Result<W, RecordError> {
        let grid = if self.outcome_seen {
            None
        } else {
            self.final_grid()
        };
        match core::mem::replace(&mut self.sink, Sink::Done) {
            Sink::Inline(e) => e.finish(grid.as_deref()),
            Sink::Thread(mut b) => {
                let sent = b.command(Command::Finish(grid), &mut self.error);
                drop(b.tx.take());
                // No answer: the writer thread panicked (it catches its panics).
                let result = b
                    .done
                    .take()
                    .and_then(|done| done.recv().ok())
                    .unwrap_or_else(|| Err(writer_gone()));
                result.and_then(|w| if sent { Ok(w) } else { Err(writer_gone()) })
            }
            Sink::Done => Err(writer_gone()),
        }
    }

    /// Record one trajectory sample with the navigator's state after it.
    pub fn record_sample(&mut self, sample: &Sample, nav: &Navigator) {
        if nav.method() == vff_core::navigator::Method::VfhPlus
            && sample.t + 1e-9 >= self.next_vfh
            && let Some(d) = nav.vfh().last()
        {
            self.next_vfh = sample.t + vff_core::sim::HISTOGRAM_PERIOD;
            let v = nav.vfh();
            let frame = vff_core::sim::HistogramFrame {
                t: sample.t,
                pose: Pose2::new(sample.x, sample.y, sample.theta),
                sector_width: v.params().sector_width,
                primary: v.primary().iter().map(|&h| h as f32).collect(),
                masked: v.masked().to_vec(),
                direction: d.direction,
            };
            self.push(sample.t, Item::Histogram(Box::new(frame)));
        }
        let grid = self.grid_due(sample.t, nav.grid());
        self.push(
            sample.t,
            Item::Sample {
                sample: *sample,
                turret: nav.turret_angle(),
                forces: *nav.forces(),
                grid,
            },
        );
    }

    /// Record one sonar reading with the navigator's state after it.
    ///
    /// The rotating sonar's reading is written at once, as its own scan. The ring and ideal
    /// sensors fire all `count` directions at one time from one pose: their readings are
    /// collected and written as one scan over the ring when the last one is in (or when
    /// anything else is recorded first).
    pub fn record_reading(&mut self, reading: &ReadingRecord, nav: &Navigator) {
        let t = reading.t;
        self.push(t, Item::Reading(*reading));
        if nav.skipped_readings() > self.skipped {
            let n = nav.skipped_readings() - self.skipped;
            self.skipped = nav.skipped_readings();
            let message = format!(
                "{n} targeted reading{} skipped: across the turret's cable limit ({} so far)",
                if n == 1 { "" } else { "s" },
                self.skipped
            );
            self.log(t, LogLevel::Debug, &message);
        }
        let (cycle, _) = nav.cycle();
        if cycle != self.cycle {
            // The cycle just completed: every echo of an earlier cycle still in the table was
            // used extrapolated in it.
            let table = nav.readings();
            let weight = table.config().extrapolated_weight;
            let done = self.cycle;
            for entry in table.entries() {
                if entry.cycle < done {
                    self.push(
                        t,
                        Item::Extrapolated {
                            t,
                            entry: *entry,
                            weight,
                        },
                    );
                }
            }
            self.cycle = cycle;
        }
    }

    /// Record the run's outcome: its event, the final grid and the final path.
    pub fn record_outcome(&mut self, outcome: &Outcome) {
        let grid = self.final_grid();
        self.push(
            outcome.time(),
            Item::Outcome {
                outcome: *outcome,
                grid,
            },
        );
        self.outcome_seen = true;
    }

    /// Hand `item` (at time `t`, s) to the encoder, or queue it for the writer thread.
    fn push(&mut self, t: f64, item: Item) {
        match &mut self.sink {
            Sink::Inline(e) => e.apply(item),
            Sink::Thread(b) => {
                if b.pending.is_empty() {
                    b.pending_since = t;
                }
                b.pending.push(item);
                if b.pending.len() >= BATCH_ITEMS || t - b.pending_since >= BATCH_AGE {
                    b.send(&mut self.error);
                }
            }
            Sink::Done => {}
        }
    }

    /// Track the grid; a copy of it if `/grid` is due at `t` (every `grid_period`, and when
    /// it changed but at most every `grid_min_period`).
    fn grid_due(&mut self, t: f64, grid: &CertaintyGrid) -> Option<Box<GridFrame>> {
        let track = &mut self.grid;
        let cells = grid.cells();
        if track.meta.is_none() || track.cells.len() != cells.len() {
            track.meta = Some(GridMeta {
                width: grid.width(),
                cell_size: grid.cell_size(),
                origin: grid.origin(),
            });
            track.cells.clear();
            track.cells.extend_from_slice(cells);
            track.dirty = true;
            track.time = t;
        } else if track.cells.as_slice() != cells {
            track.cells.copy_from_slice(cells);
            track.dirty = true;
            track.time = t;
        }
        let due = match track.written {
            None => true,
            Some(tw) => {
                let since = t - tw + TIME_SLACK;
                since >= self.grid_period || (track.dirty && since >= self.grid_min_period)
            }
        };
        if due { self.take_grid(t) } else { None }
    }

    /// The grid as last seen, if it changed after it was last written, stamped with the
    /// time it last changed.
    fn final_grid(&mut self) -> Option<Box<GridFrame>> {
        if self.grid.dirty {
            let t = self.grid.time;
            self.take_grid(t)
        } else {
            None
        }
    }

    /// The grid as a frame at `t` (s), now written.
    fn take_grid(&mut self, t: f64) -> Option<Box<GridFrame>> {
        let track = &mut self.grid;
        let meta = track.meta?;
        track.written = Some(t);
        track.dirty = false;
        Some(Box::new(GridFrame {
            t,
            meta,
            cells: track.cells.clone(),
        }))
    }
}

impl<W: Write + Seek> Drop for Recorder<W> {
    /// A recorder dropped without [`Recorder::finish`] still closes its log: the writer
    /// thread writes what was queued and the end, and the drop waits for it.
    fn drop(&mut self) {
        if let Sink::Thread(b) = &mut self.sink {
            let mut ignored = None;
            b.send(&mut ignored);
            drop(b.tx.take());
            if let Some(done) = b.done.take() {
                let _ = done.recv();
            }
        }
    }
}

impl<W> Background<W> {
    /// Send the pending items to the writer thread; pick up its first error into `error`.
    fn send(&mut self, error: &mut Option<RecordError>) {
        if !self.pending.is_empty() {
            let items = core::mem::replace(&mut self.pending, Vec::with_capacity(BATCH_ITEMS));
            let _ = self.tell(Command::Items(items), error);
        }
        if error.is_none()
            && let Ok(mut theirs) = self.shared.error.lock()
        {
            *error = theirs.take();
        }
    }

    /// Send the pending items, then `command`; whether the writer thread took it (if not,
    /// `error` says the thread is gone).
    fn command(&mut self, command: Command, error: &mut Option<RecordError>) -> bool {
        self.send(error);
        self.tell(command, error)
    }

    /// Send `command` alone; see [`Background::command`].
    fn tell(&self, command: Command, error: &mut Option<RecordError>) -> bool {
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(command).is_ok());
        if !sent && error.is_none() {
            *error = Some(writer_gone());
        }
        sent
    }
}

/// A recorder's writer job: it runs on a worker thread and returns what hands its result
/// over, which the worker calls once it is idle again.
type Job = Box<dyn FnOnce() -> Box<dyn FnOnce() + Send> + Send>;

/// Idle writer threads at most kept for later recorders.
const IDLE_WORKERS: usize = 8;

/// Writer threads waiting for their next recorder: starting a thread for each log cost about
/// as much as writing a short log.
static IDLE: Mutex<Vec<mpsc::Sender<Job>>> = Mutex::new(Vec::new());

/// Run `job` on an idle writer thread, or on a new one.
fn run_on_worker(job: Job) -> io::Result<()> {
    let idle = IDLE.lock().ok().and_then(|mut idle| idle.pop());
    let job = match idle {
        Some(worker) => match worker.send(job) {
            Ok(()) => return Ok(()),
            // That worker is gone; start another.
            Err(mpsc::SendError(job)) => job,
        },
        None => job,
    };
    let (tx, rx) = mpsc::channel::<Job>();
    tx.send(job)
        .map_err(|_| io::Error::other("the new worker's queue closed"))?;
    let _detached = thread::Builder::new()
        .name("vff-record".to_owned())
        .spawn(move || worker(&rx, &tx))?;
    Ok(())
}

/// A writer thread: run jobs, and between them wait in [`IDLE`] (or end if it is full).
fn worker(rx: &mpsc::Receiver<Job>, me: &mpsc::Sender<Job>) {
    while let Ok(job) = rx.recv() {
        // A panic drops the job's result channel: its recorder then reports the writer gone.
        let deliver = std::panic::catch_unwind(core::panic::AssertUnwindSafe(job));
        let parked = match IDLE.lock() {
            Ok(mut idle) if idle.len() < IDLE_WORKERS => {
                idle.push(me.clone());
                true
            }
            _ => false,
        };
        // Deliver after parking, so the recorder that waited can hand its successor this
        // thread.
        if let Ok(deliver) = deliver {
            deliver();
        }
        if !parked {
            return;
        }
    }
}

/// The writer thread: encodes and writes every item it is sent, until told to finish (or
/// until the recorder is dropped, when it finishes too).
fn serve<W: Write + Seek>(
    mut encoder: Encoder<W>,
    rx: &mpsc::Receiver<Command>,
    shared: &Shared,
) -> Result<W, RecordError> {
    let mut reported = false;
    while let Ok(command) = rx.recv() {
        match command {
            Command::Items(items) => {
                for item in items {
                    encoder.apply(item);
                }
            }
            Command::Flush(reply) => {
                let result = encoder.flush();
                if let Some(reply) = reply {
                    let _ = reply.send(result);
                }
            }
            Command::Finish(grid) => return encoder.finish(grid.as_deref()),
        }
        shared.messages.store(encoder.sequence, Ordering::Relaxed);
        if !reported
            && let Some(e) = &encoder.error
            && let Ok(mut slot) = shared.error.lock()
        {
            *slot = Some(copy_error(e));
            reported = true;
        }
    }
    encoder.finish(None)
}

/// The error a recorder reports when its writer thread is gone.
fn writer_gone() -> RecordError {
    RecordError::Write(McapError::Io(io::Error::other(
        "the log writer thread stopped",
    )))
}

/// A copy of a write error (the original stays where it happened), as an I/O error of the
/// same kind and text.
fn copy_error(e: &RecordError) -> RecordError {
    let io = match e {
        RecordError::Write(McapError::Io(io)) => io::Error::new(io.kind(), io.to_string()),
        RecordError::Write(other) => io::Error::other(other.to_string()),
        RecordError::Create { source, .. } => io::Error::new(source.kind(), e.to_string()),
        other => io::Error::other(other.to_string()),
    };
    RecordError::Write(McapError::Io(io))
}

impl<W: Write + Seek> Encoder<W> {
    /// Start the log in `writer` (see [`Recorder::new`]).
    fn new(writer: W, scene: RecordScene, options: RecordOptions) -> Result<Self, RecordError> {
        options.validate()?;
        scene.validate()?;
        // `WriteOptions::new` counts the physical CPUs from /proc/cpuinfo (for zstd threads,
        // which are off here): do that once per process, not once per log.
        static BASE: OnceLock<WriteOptions> = OnceLock::new();
        let base = BASE.get_or_init(|| {
            WriteOptions::new()
                .library(format!("vff-core {VERSION}"))
                .compression_threads(0)
                .compression_level(1)
        });
        let wo = base
            .clone()
            .chunk_size(Some(options.chunk_size))
            .compression(match options.compression {
                Compression::None => None,
                Compression::Zstd => Some(mcap::Compression::Zstd),
            });
        let mut writer = wo.create(writer)?;
        let ch = register_channels(&mut writer)?;
        writer.write_metadata(&metadata(&scene, &options))?;
        let any_moving = scene.obstacles.iter().any(|o| !o.motion().is_static());
        let force_scale = options.force_scale.unwrap_or(if scene.fct > 0.0 {
            0.5 / scene.fct
        } else {
            1.0
        });
        let mut enc = Self {
            writer,
            ch,
            sequence: 0,
            opts: options,
            scene,
            any_moving,
            force_scale,
            buf: Vec::with_capacity(4096),
            path: Vec::new(),
            path_written: None,
            world_written: 0.0,
            pose_written: None,
            tf_written: None,
            forces_written: None,
            last_sample: None,
            last_forces: Forces::default(),
            batch: Vec::new(),
            ring: Vec::new(),
            outcome_seen: false,
            t_last: 0.0,
            error: None,
        };
        let s = enc.scene.start;
        let t = enc.scene.target;
        let msg = format!(
            "start: robot at ({}, {}) heading {} rad, target ({}, {}), sensor {}",
            s.x,
            s.y,
            s.theta,
            t.x,
            t.y,
            enc.scene.sensor.name()
        );
        enc.log(0.0, LogLevel::Info, &msg);
        enc.write_world(0.0);
        if enc.scene.sensor != SensorKind::Rotating {
            enc.write_tf(0.0, FRAME_ROBOT, FRAME_SONAR, Pose2::default());
        }
        if let Some(e) = enc.error.take() {
            return Err(e);
        }
        enc.writer.flush()?;
        Ok(enc)
    }

    /// Encode and write one item.
    fn apply(&mut self, item: Item) {
        match item {
            Item::Sample {
                sample,
                turret,
                forces,
                grid,
            } => self.sample(&sample, turret, forces, grid.as_deref()),
            Item::Reading(r) => self.reading(&r),
            Item::Extrapolated { t, entry, weight } => {
                self.write_scan(t, entry.origin, entry.bearing, Some(entry.range), weight)
            }
            Item::Outcome { outcome, grid } => self.outcome(&outcome, grid.as_deref()),
            Item::Log { t, level, message } => self.log(t, level, &message),
            Item::Histogram(h) => self.histogram(&h),
        }
    }

    /// A [`TOPIC_VFH`] scan of VFH+'s masked histogram (the channel is added at the first).
    fn histogram(&mut self, h: &vff_core::sim::HistogramFrame) {
        if self.error.is_some() || h.masked.is_empty() {
            return;
        }
        let channel = match self.ch.vfh {
            Some(c) => c,
            None => match self.writer.add_channel(
                self.ch.laser_schema,
                TOPIC_VFH,
                MESSAGE_ENCODING,
                &BTreeMap::new(),
            ) {
                Ok(c) => {
                    self.ch.vfh = Some(c);
                    c
                }
                Err(e) => {
                    self.error = Some(RecordError::Write(e));
                    return;
                }
            },
        };
        let n = h.masked.len();
        let chosen = h.direction.map(|d| {
            let k = (wrap_angle(d).rem_euclid(core::f64::consts::TAU) / h.sector_width).round();
            (k as usize) % n
        });
        let ns = nanos(h.t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"pose\":");
        pose(&mut s, fix, h.pose.x, h.pose.y, 0.0, 0.0);
        s.push_str(",\"start_angle\":0,\"end_angle\":");
        fix(&mut s, (n - 1) as f64 * h.sector_width);
        s.push_str(",\"ranges\":[");
        for (k, &blocked) in h.masked.iter().enumerate() {
            if k > 0 {
                s.push(b',');
            }
            let r = if chosen == Some(k) {
                VFH_RANGES[2]
            } else if blocked {
                VFH_RANGES[0]
            } else {
                VFH_RANGES[1]
            };
            fix(&mut s, r);
        }
        s.push_str("],\"intensities\":[");
        for (k, &v) in h.primary.iter().enumerate() {
            if k > 0 {
                s.push(b',');
            }
            fix(&mut s, f64::from(v));
        }
        s.push_str("]}");
        self.emit(channel, ns, &s);
        self.buf = s;
    }

    /// See [`Recorder::flush`].
    fn flush(&mut self) -> Result<(), RecordError> {
        self.flush_batch();
        if let Some(e) = &self.error {
            return Err(copy_error(e));
        }
        if let Err(e) = self.writer.flush() {
            self.error = Some(RecordError::Write(e));
            return Err(self.error.as_ref().map_or_else(writer_gone, copy_error));
        }
        Ok(())
    }

    /// An `/events` message.
    fn log(&mut self, t: f64, level: LogLevel, message: &str) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"level\":");
        int(&mut s, level as u64);
        s.push_str(",\"message\":");
        string(&mut s, message);
        s.push_str(",\"name\":\"vff\",\"file\":\"\",\"line\":0}");
        self.emit(self.ch.events, ns, &s);
        self.buf = s;
    }

    /// See [`Recorder::finish`]; `grid` is the last grid if it changed after it was written.
    fn finish(mut self, grid: Option<&GridFrame>) -> Result<W, RecordError> {
        if !self.outcome_seen {
            let t = self.t_last;
            self.log(
                t,
                LogLevel::Warning,
                "end: the run ended without an outcome (cancelled or failed)",
            );
            self.write_final(grid);
        }
        self.flush_batch();
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let _summary = self.writer.finish()?;
        Ok(self.writer.into_inner())
    }

    /// A trajectory sample, with the turret angle and forces after it and the grid if due.
    fn sample(&mut self, sample: &Sample, turret: f64, forces: Forces, grid: Option<&GridFrame>) {
        let t = sample.t;
        self.flush_batch();
        self.t_last = self.t_last.max(t);
        let pose = Pose2::new(sample.x, sample.y, sample.theta);
        if due(self.tf_written, t, self.opts.tf_period) {
            self.write_tf(t, FRAME_WORLD, FRAME_ROBOT, pose);
            self.tf_written = Some(t);
        }
        if self.last_sample.is_none() && self.scene.sensor == SensorKind::Rotating {
            self.write_tf(t, FRAME_ROBOT, FRAME_SONAR, Pose2::new(0.0, 0.0, turret));
        }
        if due(self.pose_written, t, self.opts.pose_period) {
            self.write_pose(t, pose);
        }
        self.last_forces = forces;
        if due(self.forces_written, t, self.opts.forces_period) {
            self.write_forces(t, pose, self.last_forces);
        }
        if let Some(g) = grid {
            self.write_grid(g);
        }
        self.last_sample = Some(*sample);
        self.extend_path(pose);
        if self
            .path_written
            .is_none_or(|tw| t - tw >= self.opts.path_period - TIME_SLACK)
        {
            self.write_path(t);
        }
        if self.any_moving && t - self.world_written >= self.opts.path_period - TIME_SLACK {
            self.write_world(t);
        }
    }

    /// A fresh reading: the rotating sonar's as its own scan, the ring's and ideal sensor's
    /// into the firing's batch.
    fn reading(&mut self, reading: &ReadingRecord) {
        let t = reading.t;
        self.t_last = self.t_last.max(t);
        match self.scene.sensor {
            SensorKind::Rotating => {
                self.write_tf(
                    t,
                    FRAME_ROBOT,
                    FRAME_SONAR,
                    Pose2::new(0.0, 0.0, reading.angle),
                );
                self.write_scan(
                    t,
                    reading.pose.position(),
                    reading.bearing,
                    reading.range,
                    fresh_intensity(reading),
                );
            }
            SensorKind::Ring { count } | SensorKind::Ideal { count } => {
                if self
                    .batch
                    .first()
                    .is_some_and(|b| b.t != reading.t || b.pose != reading.pose)
                {
                    self.flush_batch();
                }
                self.batch.push(*reading);
                if self.batch.len() >= count {
                    self.flush_batch();
                }
            }
        }
    }

    /// The outcome's event, then the end of every topic.
    fn outcome(&mut self, outcome: &Outcome, grid: Option<&GridFrame>) {
        self.flush_batch();
        let t = outcome.time();
        let msg = match *outcome {
            Outcome::Reached { time } => {
                format!("arrival: reached the target at t = {time:.3} s")
            }
            Outcome::Collided { time, position } => format!(
                "collision: the robot touched an obstacle at ({:.3}, {:.3}) at t = {time:.3} s",
                position.x, position.y
            ),
            Outcome::Stuck { time, position } => format!(
                "stuck: no progress toward the target, at ({:.3}, {:.3}) at t = {time:.3} s",
                position.x, position.y
            ),
            Outcome::Timeout { time } => format!("timeout: t_max reached at t = {time:.3} s"),
        };
        let level = match outcome {
            Outcome::Reached { .. } => LogLevel::Info,
            Outcome::Collided { .. } => LogLevel::Error,
            Outcome::Stuck { .. } | Outcome::Timeout { .. } => LogLevel::Warning,
        };
        self.log(t, level, &msg);
        self.write_final(grid);
        self.outcome_seen = true;
    }

    // -----------------------------------------------------------------------------------------
    // Writers
    // -----------------------------------------------------------------------------------------

    fn emit(&mut self, channel_id: u16, log_time: u64, data: &[u8]) {
        if self.error.is_some() {
            return;
        }
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        match self.writer.write_to_known_channel(&header, data) {
            Ok(()) => self.sequence = self.sequence.wrapping_add(1),
            Err(e) => self.error = Some(RecordError::Write(e)),
        }
    }

    /// The end of every topic: the last firing, the last grid (`grid`, if it changed after
    /// it was last written), the last sample's transform, pose and forces, the path, and the
    /// world if it moves.
    fn write_final(&mut self, grid: Option<&GridFrame>) {
        self.flush_batch();
        if let Some(g) = grid {
            self.write_grid(g);
        }
        let t = self.t_last;
        if let Some(last) = self.last_sample {
            // The topics that skip samples end at the last one.
            let pose = Pose2::new(last.x, last.y, last.theta);
            if self.tf_written != Some(last.t) {
                self.write_tf(last.t, FRAME_WORLD, FRAME_ROBOT, pose);
                self.tf_written = Some(last.t);
            }
            if self.pose_written != Some(last.t) {
                self.write_pose(last.t, pose);
            }
            if self.forces_written != Some(last.t) {
                let f = self.last_forces;
                self.write_forces(last.t, pose, f);
            }
            self.write_path(t);
        }
        if self.any_moving {
            self.write_world(t);
        }
    }

    fn write_tf(&mut self, t: f64, parent: &str, child: &str, p: Pose2) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"parent_frame_id\":");
        string(&mut s, parent);
        s.push_str(",\"child_frame_id\":");
        string(&mut s, child);
        s.push_str(",\"translation\":");
        vec3(&mut s, num, p.x, p.y, 0.0);
        s.push_str(",\"rotation\":");
        quat_yaw(&mut s, num, p.theta);
        s.push(b'}');
        self.emit(self.ch.tf, ns, &s);
        self.buf = s;
    }

    fn write_pose(&mut self, t: f64, p: Pose2) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"pose\":");
        pose(&mut s, num, p.x, p.y, 0.0, p.theta);
        s.push(b'}');
        self.emit(self.ch.pose, ns, &s);
        self.buf = s;
        self.pose_written = Some(t);
    }

    fn extend_path(&mut self, p: Pose2) {
        let keep = match self.path.last() {
            None => true,
            Some(q) => {
                norm(p.position() - q.position()) >= self.opts.path_resolution
                    || angle_diff(q.theta, p.theta).abs() >= PATH_TURN_RESOLUTION
            }
        };
        if keep {
            self.path.push(p);
        }
    }

    fn write_path(&mut self, t: f64) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"poses\":[");
        for (i, p) in self.path.iter().enumerate() {
            if i > 0 {
                s.push(b',');
            }
            pose(&mut s, fix, p.x, p.y, 0.0, p.theta);
        }
        if let Some(last) = self.last_sample {
            let lp = Pose2::new(last.x, last.y, last.theta);
            if self.path.last() != Some(&lp) {
                if !self.path.is_empty() {
                    s.push(b',');
                }
                pose(&mut s, fix, lp.x, lp.y, 0.0, lp.theta);
            }
        }
        s.push_str("]}");
        self.emit(self.ch.path, ns, &s);
        self.buf = s;
        self.path_written = Some(t);
    }

    fn write_grid(&mut self, g: &GridFrame) {
        let meta = g.meta;
        let ns = nanos(g.t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"pose\":");
        pose(&mut s, num, meta.origin.x, meta.origin.y, 0.0, 0.0);
        s.push_str(",\"column_count\":");
        int(&mut s, meta.width as u64);
        s.push_str(",\"cell_size\":{\"x\":");
        num(&mut s, meta.cell_size);
        s.push_str(",\"y\":");
        num(&mut s, meta.cell_size);
        s.push_str("},\"row_stride\":");
        int(&mut s, meta.width as u64);
        s.push_str(
            ",\"cell_stride\":1,\"fields\":[{\"name\":\"cv\",\"offset\":0,\"type\":1}],\"data\":\"",
        );
        base64(&mut s, &g.cells);
        s.push_str("\"}");
        self.emit(self.ch.grid, ns, &s);
        self.buf = s;
    }

    /// One `LaserScan` at time `t`: a fan across the beam from `origin` along the world
    /// `bearing`, at `range` (`None`: no echo).
    fn write_scan(
        &mut self,
        t: f64,
        origin: Vec2,
        bearing: f64,
        range: Option<f64>,
        intensity: f64,
    ) {
        let ns = nanos(t);
        let (rays, width) = match self.scene.sensor {
            SensorKind::Ideal { .. } => (2, IDEAL_FAN_WIDTH),
            _ => (self.opts.sonar_fan_rays, self.scene.beam_width),
        };
        let range = range.unwrap_or(no_echo_range(self.scene.max_range));
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"timestamp\":");
        time(&mut s, ns);
        s.push_str(",\"frame_id\":\"world\",\"pose\":");
        pose(&mut s, fix, origin.x, origin.y, 0.0, bearing);
        s.push_str(",\"start_angle\":");
        fix(&mut s, -0.5 * width);
        s.push_str(",\"end_angle\":");
        fix(&mut s, 0.5 * width);
        s.push_str(",\"ranges\":[");
        for i in 0..rays {
            if i > 0 {
                s.push(b',');
            }
            fix(&mut s, range);
        }
        s.push_str("],\"intensities\":[");
        for i in 0..rays {
            if i > 0 {
                s.push(b',');
            }
            fix(&mut s, intensity);
        }
        s.push_str("]}");
        self.emit(self.ch.sonar, ns, &s);
        self.buf = s;
    }

    /// The readings collected in [`Self::batch`] as one scan over the ring; if they do not
    /// make a whole ring (a run cut inside a firing), each as its own scan instead.
    fn flush_batch(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let batch = core::mem::take(&mut self.batch);
        if !self.write_ring_scan(&batch) {
            for r in &batch {
                self.write_scan(
                    r.t,
                    r.pose.position(),
                    r.bearing,
                    r.range,
                    fresh_intensity(r),
                );
            }
        }
        self.batch = batch;
        self.batch.clear();
    }

    /// One `LaserScan` of a whole ring firing: `pose` = the robot at the readings, so ray
    /// `k` lies at `k * 2 pi / count` in the robot frame, as the ring's sonar `k` does.
    /// Returns `false` (writing nothing) unless `batch` holds exactly one reading per sonar
    /// at one time and pose.
    fn write_ring_scan(&mut self, batch: &[ReadingRecord]) -> bool {
        let n = batch.len();
        let (Some(first), SensorKind::Ring { count } | SensorKind::Ideal { count }) =
            (batch.first(), self.scene.sensor)
        else {
            return false;
        };
        if n != count {
            return false;
        }
        let step = core::f64::consts::TAU / n as f64;
        let no_echo = no_echo_range(self.scene.max_range);
        let mut rays = core::mem::take(&mut self.ring);
        rays.clear();
        rays.resize(n, (f64::NAN, 0.0));
        let mut whole = true;
        for r in batch {
            let mut a = wrap_angle(r.angle);
            if a < 0.0 {
                a += core::f64::consts::TAU;
            }
            let k = (a / step).round();
            let ok =
                r.t == first.t && r.pose == first.pose && (a - k * step).abs() < 1e-6 && k >= 0.0;
            let slot = if ok {
                rays.get_mut(k as usize % n)
            } else {
                None
            };
            match slot {
                Some(slot) if slot.0.is_nan() => {
                    *slot = (r.range.unwrap_or(no_echo), fresh_intensity(r));
                }
                _ => whole = false,
            }
        }
        if whole {
            let ns = nanos(first.t);
            let p = first.pose;
            let mut s = core::mem::take(&mut self.buf);
            s.clear();
            s.push_str("{\"timestamp\":");
            time(&mut s, ns);
            s.push_str(",\"frame_id\":\"world\",\"pose\":");
            pose(&mut s, fix, p.x, p.y, 0.0, p.theta);
            s.push_str(",\"start_angle\":0,\"end_angle\":");
            fix(&mut s, step * (n - 1) as f64);
            s.push_str(",\"ranges\":[");
            for (i, &(range, _)) in rays.iter().enumerate() {
                if i > 0 {
                    s.push(b',');
                }
                fix(&mut s, range);
            }
            s.push_str("],\"intensities\":[");
            for (i, &(_, intensity)) in rays.iter().enumerate() {
                if i > 0 {
                    s.push(b',');
                }
                s.push(if intensity > 0.0 { b'1' } else { b'0' });
            }
            s.push_str("]}");
            self.emit(self.ch.sonar, ns, &s);
            self.buf = s;
        }
        self.ring = rays;
        whole
    }

    fn write_forces(&mut self, t: f64, p: Pose2, f: Forces) {
        self.forces_written = Some(t);
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"deletions\":[],\"entities\":[");
        entity_head(&mut s, ns, FRAME_WORLD, "forces", false);
        s.push_str("\"metadata\":[");
        let parts = [
            ("repulsive", f.repulsive),
            ("attractive", f.attractive),
            ("resultant", f.resultant),
        ];
        for (i, (name, v)) in parts.iter().enumerate() {
            if i > 0 {
                s.push(b',');
            }
            for (j, (axis, c)) in [("x", v.x), ("y", v.y)].into_iter().enumerate() {
                if j > 0 {
                    s.push(b',');
                }
                let _ = write!(s, "{{\"key\":\"{name}_{axis}\",\"value\":\"");
                num(&mut s, c);
                s.push_str("\"}");
            }
        }
        s.push_str("],\"arrows\":[");
        let mut first = true;
        for (v, color) in [
            (f.repulsive, COLOR_REPULSIVE),
            (f.attractive, COLOR_ATTRACTIVE),
            (f.resultant, COLOR_RESULTANT),
        ] {
            let length = norm(v) * self.force_scale;
            if !(length.is_finite() && length > 1e-6) {
                continue;
            }
            if !first {
                s.push(b',');
            }
            first = false;
            arrow(&mut s, p.x, p.y, atan2(v.y, v.x), length, color);
        }
        s.push_str("],");
        empty_lists(&mut s, &["cubes", "spheres", "cylinders", "lines"]);
        s.push_str(",\"triangles\":[],\"texts\":[],\"models\":[]}]}");
        self.emit(self.ch.forces, ns, &s);
        self.buf = s;
    }

    fn write_world(&mut self, t: f64) {
        let ns = nanos(t);
        let mut s = core::mem::take(&mut self.buf);
        s.clear();
        s.push_str("{\"deletions\":[],\"entities\":[");
        for (i, o) in self.scene.obstacles.iter().enumerate() {
            obstacle_entity(&mut s, ns, t, i, o);
            s.push(b',');
        }
        // The target.
        entity_head(&mut s, ns, FRAME_WORLD, "target", false);
        s.push_str("\"metadata\":[],\"arrows\":[],\"cubes\":[],\"spheres\":[{\"pose\":");
        let tg = self.scene.target;
        let d = 2.0 * self.scene.goal_tolerance;
        pose(&mut s, fix, tg.x, tg.y, 0.5 * d, 0.0);
        s.push_str(",\"size\":");
        vec3(&mut s, fix, d, d, d);
        s.push_str(",\"color\":");
        color(&mut s, COLOR_TARGET);
        s.push_str(
            "}],\"cylinders\":[],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]},",
        );
        // The robot's footprint, following the robot frame.
        entity_head(&mut s, ns, FRAME_ROBOT, "robot", true);
        s.push_str("\"metadata\":[],\"arrows\":[");
        let r = self.scene.robot_radius;
        arrow(&mut s, 0.0, 0.0, 0.0, 1.5 * r, COLOR_ROBOT);
        s.push_str("],\"cubes\":[],\"spheres\":[],\"cylinders\":[{\"pose\":");
        pose(&mut s, fix, 0.0, 0.0, 0.5 * ROBOT_HEIGHT, 0.0);
        s.push_str(",\"size\":");
        vec3(&mut s, fix, 2.0 * r, 2.0 * r, ROBOT_HEIGHT);
        s.push_str(",\"bottom_scale\":1,\"top_scale\":1,\"color\":");
        color(&mut s, COLOR_ROBOT);
        s.push_str("}],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]}]}");
        self.emit(self.ch.world, ns, &s);
        self.buf = s;
        self.world_written = t;
    }
}

impl<W: Write + Seek + Send + 'static> Observer for Recorder<W> {
    fn on_sample(&mut self, sample: &Sample, navigator: &Navigator) {
        self.record_sample(sample, navigator);
    }

    fn on_reading(&mut self, reading: &ReadingRecord, navigator: &Navigator) {
        self.record_reading(reading, navigator);
    }

    fn on_message(&mut self, t: f64, severity: Severity, text: &str) {
        self.log(t, LogLevel::from(severity), text);
    }

    fn on_outcome(&mut self, outcome: &Outcome) {
        self.record_outcome(outcome);
    }
}

impl From<Severity> for LogLevel {
    fn from(s: Severity) -> Self {
        match s {
            Severity::Info => Self::Info,
            Severity::Warning => Self::Warning,
            Severity::Error => Self::Error,
            Severity::Fatal => Self::Fatal,
        }
    }
}

fn register_channels<W: Write + Seek>(w: &mut Writer<W>) -> Result<ChannelIds, McapError> {
    let none = BTreeMap::new();
    let mut ids = [0u16; TOPICS.len()];
    let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
    for (slot, (topic, schema)) in ids.iter_mut().zip(TOPICS) {
        let sid = match schema_ids.get(schema) {
            Some(&id) => id,
            None => {
                let text = schema::document_text(schema);
                let id = w.add_schema(schema, SCHEMA_ENCODING, text.as_bytes())?;
                let _ = schema_ids.insert(schema, id);
                id
            }
        };
        *slot = w.add_channel(sid, topic, MESSAGE_ENCODING, &none)?;
    }
    let [tf, pose, path, grid, sonar, forces, world, events] = ids;
    Ok(ChannelIds {
        laser_schema: schema_ids.get("foxglove.LaserScan").copied().unwrap_or(0),
        vfh: None,
        tf,
        pose,
        path,
        grid,
        sonar,
        forces,
        world,
        events,
    })
}

fn metadata(scene: &RecordScene, opts: &RecordOptions) -> Metadata {
    let mut m = scene.info.clone();
    let mut put = |k: &str, v: String| {
        let _ = m.insert(k.to_owned(), v);
    };
    put("log_format", LOG_FORMAT.to_owned());
    put("vff_core_version", VERSION.to_owned());
    put("sensor.max_range", scene.max_range.to_string());
    put("sensor.beam_width", scene.beam_width.to_string());
    put(
        "sonar.no_echo_range",
        no_echo_range(scene.max_range).to_string(),
    );
    put("robot.radius", scene.robot_radius.to_string());
    put("record.grid_period", opts.grid_period.to_string());
    put("record.grid_min_period", opts.grid_min_period.to_string());
    put("record.path_period", opts.path_period.to_string());
    put("record.pose_period", opts.pose_period.to_string());
    put("record.tf_period", opts.tf_period.to_string());
    put("record.forces_period", opts.forces_period.to_string());
    if let Some(text) = &opts.scenario_toml {
        put(METADATA_SCENARIO, text.clone());
    }
    Metadata {
        name: METADATA_NAME.to_owned(),
        metadata: m,
    }
}

// ---------------------------------------------------------------------------------------------
// JSON text helpers (messages are written by hand into a reused buffer: no allocation per
// message once the buffer has grown)
// ---------------------------------------------------------------------------------------------

/// Whether a topic last written at `last` (s) is due again at `t` (s) for `period` (s).
fn due(last: Option<f64>, t: f64, period: f64) -> bool {
    last.is_none_or(|tw| t - tw >= period - TIME_SLACK)
}

/// Intensity of a fresh reading: 1 with an echo, 0 without.
fn fresh_intensity(r: &ReadingRecord) -> f64 {
    if r.range.is_some() { 1.0 } else { 0.0 }
}

/// `t` seconds as nanoseconds (0 for negative or NaN, saturating above).
fn nanos(t: f64) -> u64 {
    if t > 0.0 { (t * 1e9).round() as u64 } else { 0 }
}

/// Appending text to the JSON byte buffer.
trait PushStr {
    /// Append `text`'s bytes.
    fn push_str(&mut self, text: &str);
}

impl PushStr for Vec<u8> {
    fn push_str(&mut self, text: &str) {
        self.extend_from_slice(text.as_bytes());
    }
}

/// A finite number in its shortest round-trip form (full `f64` precision); `null` for NaN
/// and infinities, which JSON cannot carry.
fn num(s: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        s.push_str(zmij::Buffer::new().format_finite(v));
    } else {
        s.push_str("null");
    }
}

/// A number rounded to 1e-6 (micrometres, microradians), as a plain decimal without
/// trailing zeros: shorter and much faster than [`num`]. Used for everything that is only
/// drawn; `/robot/pose` and `/tf` keep full precision. Magnitudes beyond 2^53 * 1e-6 fall
/// back to [`num`].
fn fix(s: &mut Vec<u8>, v: f64) {
    let scaled = v * 1e6;
    if scaled.is_nan() || scaled.abs() >= 9.0e15 {
        num(s, v);
        return;
    }
    // Round half away from zero. Below 2^53 the fraction of a float is exact, so this is
    // `round` without its cost.
    let whole = scaled as i64;
    let frac = scaled - whole as f64;
    let n = if frac >= 0.5 {
        whole + 1
    } else if frac <= -0.5 {
        whole - 1
    } else {
        whole
    };
    // Digits from the right: at most 10 integer digits (|v| < 9e9), the point, 6 decimals
    // and the sign.
    let mut out = [0u8; 24];
    let mut i = out.len();
    let mut put = |byte: u8| {
        i -= 1;
        if let Some(slot) = out.get_mut(i) {
            *slot = byte;
        }
    };
    let u = n.unsigned_abs();
    let mut decimals = u % 1_000_000;
    let mut integer = u / 1_000_000;
    if decimals != 0 {
        let mut count = 6;
        while decimals % 10 == 0 {
            decimals /= 10;
            count -= 1;
        }
        for _ in 0..count {
            put(b'0' + (decimals % 10) as u8);
            decimals /= 10;
        }
        put(b'.');
    }
    loop {
        put(b'0' + (integer % 10) as u8);
        integer /= 10;
        if integer == 0 {
            break;
        }
    }
    if n < 0 {
        put(b'-');
    }
    s.extend_from_slice(out.get(i..).unwrap_or(&[]));
}

/// An unsigned integer.
fn int(s: &mut Vec<u8>, mut v: u64) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    while let Some(d) = i.checked_sub(1).and_then(|j| buf.get_mut(j)) {
        *d = b'0' + (v % 10) as u8;
        i -= 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    s.extend_from_slice(buf.get(i..).unwrap_or(&[]));
}

/// A JSON string literal.
fn string(s: &mut Vec<u8>, text: &str) {
    s.push(b'"');
    for c in text.chars() {
        match c {
            '"' => s.push_str("\\\""),
            '\\' => s.push_str("\\\\"),
            '\n' => s.push_str("\\n"),
            '\r' => s.push_str("\\r"),
            '\t' => s.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(s, "\\u{:04x}", c as u32);
            }
            c => {
                let mut utf8 = [0u8; 4];
                s.push_str(c.encode_utf8(&mut utf8));
            }
        }
    }
    s.push(b'"');
}

/// `{"sec": .., "nsec": ..}` of `ns` nanoseconds.
fn time(s: &mut Vec<u8>, ns: u64) {
    s.push_str("{\"sec\":");
    int(s, ns / 1_000_000_000);
    s.push_str(",\"nsec\":");
    int(s, ns % 1_000_000_000);
    s.push(b'}');
}

/// How numbers are written: [`num`] (exact) or [`fix`] (1e-6).
type Num = fn(&mut Vec<u8>, f64);

fn vec3(s: &mut Vec<u8>, n: Num, x: f64, y: f64, z: f64) {
    s.push_str("{\"x\":");
    n(s, x);
    s.push_str(",\"y\":");
    n(s, y);
    s.push_str(",\"z\":");
    n(s, z);
    s.push(b'}');
}

/// The quaternion of a rotation by `yaw` (rad) about z.
fn quat_yaw(s: &mut Vec<u8>, n: Num, yaw: f64) {
    let (sn, cs) = sin_cos(0.5 * yaw);
    s.push_str("{\"x\":0,\"y\":0,\"z\":");
    n(s, sn);
    s.push_str(",\"w\":");
    n(s, cs);
    s.push(b'}');
}

fn pose(s: &mut Vec<u8>, n: Num, x: f64, y: f64, z: f64, yaw: f64) {
    s.push_str("{\"position\":");
    vec3(s, n, x, y, z);
    s.push_str(",\"orientation\":");
    quat_yaw(s, n, yaw);
    s.push(b'}');
}

fn color(s: &mut Vec<u8>, c: [f64; 4]) {
    let [r, g, b, a] = c;
    s.push_str("{\"r\":");
    fix(s, r);
    s.push_str(",\"g\":");
    fix(s, g);
    s.push_str(",\"b\":");
    fix(s, b);
    s.push_str(",\"a\":");
    fix(s, a);
    s.push(b'}');
}

/// An arrow from `(x, y)` along `yaw`, `length` m long in all.
fn arrow(s: &mut Vec<u8>, x: f64, y: f64, yaw: f64, length: f64, c: [f64; 4]) {
    let head = (0.25 * length).min(0.08);
    s.push_str("{\"pose\":");
    pose(s, fix, x, y, 0.05, yaw);
    s.push_str(",\"shaft_length\":");
    fix(s, length - head);
    s.push_str(",\"shaft_diameter\":0.02,\"head_length\":");
    fix(s, head);
    s.push_str(",\"head_diameter\":0.05,\"color\":");
    color(s, c);
    s.push(b'}');
}

/// The opening fields of a `SceneEntity` up to (and including the comma before) `metadata`.
fn entity_head(s: &mut Vec<u8>, ns: u64, frame: &str, id: &str, frame_locked: bool) {
    s.push_str("{\"timestamp\":");
    time(s, ns);
    s.push_str(",\"frame_id\":");
    string(s, frame);
    s.push_str(",\"id\":");
    string(s, id);
    s.push_str(",\"lifetime\":{\"sec\":0,\"nsec\":0},\"frame_locked\":");
    s.push_str(if frame_locked { "true" } else { "false" });
    s.push(b',');
}

fn empty_lists(s: &mut Vec<u8>, names: &[&str]) {
    for (i, n) in names.iter().enumerate() {
        if i > 0 {
            s.push(b',');
        }
        let _ = write!(s, "\"{n}\":[]");
    }
}

/// The items of `shapes` that `f` writes (it returns `false` for a shape it skips), comma
/// separated.
fn list<T>(s: &mut Vec<u8>, items: &[T], mut f: impl FnMut(&mut Vec<u8>, &T) -> bool) {
    let mut first = true;
    for it in items {
        let mark = s.len();
        if !first {
            s.push(b',');
        }
        if f(s, it) {
            first = false;
        } else {
            s.truncate(mark);
        }
    }
}

fn line(s: &mut Vec<u8>, kind: u8, d: Vec2, points: &[Vec2], c: [f64; 4]) {
    let _ = write!(s, "{{\"type\":{kind},\"pose\":");
    pose(s, fix, d.x, d.y, LINE_Z, 0.0);
    s.push_str(",\"thickness\":");
    fix(s, LINE_THICKNESS);
    s.push_str(",\"scale_invariant\":false,\"points\":[");
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            s.push(b',');
        }
        vec3(s, fix, p.x, p.y, 0.0);
    }
    s.push_str("],\"color\":");
    color(s, c);
    s.push_str(",\"colors\":[],\"indices\":[]}");
}

/// One obstacle as a `SceneEntity` placed as at time `t`.
fn obstacle_entity(s: &mut Vec<u8>, ns: u64, t: f64, index: usize, o: &Obstacle) {
    let moving = !o.motion().is_static();
    let c = if moving { COLOR_MOVING } else { COLOR_STATIC };
    let d = o.pose_at(t).position();
    let id = format!("obstacle/{index}");
    entity_head(s, ns, FRAME_WORLD, &id, false);
    s.push_str("\"metadata\":[{\"key\":\"name\",\"value\":");
    string(s, o.name());
    s.push_str("},{\"key\":\"moving\",\"value\":");
    s.push_str(if moving { "\"true\"" } else { "\"false\"" });
    s.push_str("}],\"arrows\":[],\"cubes\":[");
    let shapes = o.shapes();
    list(s, shapes, |s, sh| match sh.geometry() {
        Geometry::Rectangle {
            center,
            half_extents,
            rotation,
        } => {
            s.push_str("{\"pose\":");
            pose(
                s,
                fix,
                center.x + d.x,
                center.y + d.y,
                0.5 * OBSTACLE_HEIGHT,
                *rotation,
            );
            s.push_str(",\"size\":");
            vec3(
                s,
                fix,
                2.0 * half_extents.x,
                2.0 * half_extents.y,
                OBSTACLE_HEIGHT,
            );
            s.push_str(",\"color\":");
            color(s, c);
            s.push(b'}');
            true
        }
        _ => false,
    });
    s.push_str("],\"spheres\":[],\"cylinders\":[");
    list(s, shapes, |s, sh| match sh.geometry() {
        Geometry::Circle { center, radius } => {
            s.push_str("{\"pose\":");
            pose(
                s,
                fix,
                center.x + d.x,
                center.y + d.y,
                0.5 * OBSTACLE_HEIGHT,
                0.0,
            );
            s.push_str(",\"size\":");
            vec3(s, fix, 2.0 * radius, 2.0 * radius, OBSTACLE_HEIGHT);
            s.push_str(",\"bottom_scale\":1,\"top_scale\":1,\"color\":");
            color(s, c);
            s.push(b'}');
            true
        }
        _ => false,
    });
    s.push_str("],\"lines\":[");
    list(s, shapes, |s, sh| match sh.geometry() {
        Geometry::Segment { a, b } => {
            line(s, 0, d, &[*a, *b], c);
            true
        }
        Geometry::Polyline { points, closed } => {
            line(s, if *closed { 1 } else { 0 }, d, points, c);
            true
        }
        Geometry::ConvexPolygon { points } | Geometry::Polygon { points } => {
            line(s, 1, d, points, c);
            true
        }
        _ => false,
    });
    s.push_str("],\"triangles\":[],\"texts\":[],\"models\":[]}");
}

const BASE64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 (with `=` padding) of `data`, appended to `s`.
fn base64(s: &mut Vec<u8>, data: &[u8]) {
    let sym = |n: u32, shift: u32| BASE64.get(((n >> shift) & 63) as usize).copied();
    let start = s.len();
    s.resize(start + data.len().div_ceil(3) * 4, b'=');
    let Some(out) = s.get_mut(start..) else {
        return;
    };
    let mut quads = out.chunks_exact_mut(4);
    let mut triples = data.chunks_exact(3);
    // Triples first: zip stops on them without taking the quad the remainder needs.
    for (triple, quad) in (&mut triples).zip(&mut quads) {
        if let ([q0, q1, q2, q3], &[b0, b1, b2]) = (quad, triple) {
            let n = (u32::from(b0) << 16) | (u32::from(b1) << 8) | u32::from(b2);
            *q0 = sym(n, 18).unwrap_or(b'=');
            *q1 = sym(n, 12).unwrap_or(b'=');
            *q2 = sym(n, 6).unwrap_or(b'=');
            *q3 = sym(n, 0).unwrap_or(b'=');
        }
    }
    // One or two bytes left: two or three symbols, the rest stays padding.
    let rest = triples.remainder();
    if let (Some(quad), Some(&b0)) = (quads.next(), rest.first()) {
        let b1 = rest.get(1).copied();
        let n = (u32::from(b0) << 16) | (u32::from(b1.unwrap_or(0)) << 8);
        if let [q0, q1, q2, _] = quad {
            *q0 = sym(n, 18).unwrap_or(b'=');
            *q1 = sym(n, 12).unwrap_or(b'=');
            if b1.is_some() {
                *q2 = sym(n, 6).unwrap_or(b'=');
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;
    use serde_json::Value;
    use std::io::Cursor;
    use vff_core::sim::{NoObserver, RunResult, run};
    use vff_core::world::{Motion, Shape, World};

    /// The simulator tests' fixture (vff-core's `sim` tests): start (0, 0, 0), target
    /// (-1, 1), robot radius 0.1 m, an 8 m x 8 m grid, Fcr 0.003, v_max 0.15 m/s.
    fn setup(world: World, sensor: SensorKind) -> Setup {
        use vff_core::grid::GridConfig;
        use vff_core::navigator::NavigatorConfig;
        use vff_core::sim::{RobotConfig, SimConfig};
        use vff_core::sonar::SonarModel;
        let mut navigator = NavigatorConfig {
            grid: GridConfig {
                width: 80,
                height: 80,
                origin: Vec2::new(-4.0, -4.0),
                ..GridConfig::default()
            },
            ..NavigatorConfig::default()
        };
        navigator.vff.fcr = 0.003;
        navigator.controller.v_max = 0.15;
        Setup {
            world,
            robot: RobotConfig {
                start: Pose2::new(0.0, 0.0, 0.0),
                radius: 0.1,
            },
            target: Vec2::new(-1.0, 1.0),
            navigator,
            sensor,
            sonar: SonarModel::default(),
            sim: SimConfig {
                mode: SimMode::Sampled,
                t_max: 60.0,
                ..SimConfig::default()
            },
        }
    }

    /// A post of radius 0.15 m at (-0.5, 0.5), on the line from the start to the target.
    fn post() -> World {
        World::new(vec![Obstacle::fixed(
            Shape::circle(Vec2::new(-0.5, 0.5), 0.15).unwrap(),
        )])
        .unwrap()
    }

    fn ideal() -> Setup {
        setup(post(), SensorKind::Ideal { count: 12 })
    }

    fn record(s: &Setup, opts: RecordOptions) -> (RunResult, Vec<u8>) {
        let mut rec = Recorder::new(Cursor::new(Vec::new()), s, opts).unwrap();
        let result = run(s, &mut rec).unwrap();
        let bytes = rec.finish().unwrap().into_inner();
        (result, bytes)
    }

    /// The ideal-sensor post run recorded at the default options, its log and its decoded
    /// messages: recorded once and shared by the tests that only read it.
    fn ideal_log() -> &'static (RunResult, Vec<u8>, Vec<Msg>) {
        static LOG: std::sync::OnceLock<(RunResult, Vec<u8>, Vec<Msg>)> =
            std::sync::OnceLock::new();
        LOG.get_or_init(|| {
            let (result, bytes) = record(&ideal(), RecordOptions::default());
            let msgs = messages(&bytes);
            (result, bytes, msgs)
        })
    }

    struct Msg {
        topic: String,
        schema: String,
        schema_encoding: String,
        encoding: String,
        log_time: u64,
        json: Value,
    }

    /// Every message, read back with the mcap crate's own reader and decoded as JSON.
    fn messages(bytes: &[u8]) -> Vec<Msg> {
        mcap::MessageStream::new(bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                let schema = m.channel.schema.as_ref().unwrap();
                Msg {
                    topic: m.channel.topic.clone(),
                    schema: schema.name.clone(),
                    schema_encoding: schema.encoding.clone(),
                    encoding: m.channel.message_encoding.clone(),
                    log_time: m.log_time,
                    json: serde_json::from_slice(&m.data).unwrap(),
                }
            })
            .collect()
    }

    fn on<'a>(msgs: &'a [Msg], topic: &'a str) -> impl Iterator<Item = &'a Msg> + 'a {
        msgs.iter().filter(move |m| m.topic == topic)
    }

    fn f(v: &Value) -> f64 {
        v.as_f64().unwrap()
    }

    fn ns_of(v: &Value) -> u64 {
        v["sec"].as_u64().unwrap() * 1_000_000_000 + v["nsec"].as_u64().unwrap()
    }

    fn yaw_of(q: &Value) -> f64 {
        assert_eq!((f(&q["x"]), f(&q["y"])), (0.0, 0.0));
        2.0 * atan2(f(&q["z"]), f(&q["w"]))
    }

    fn decode_base64(text: &str) -> Vec<u8> {
        let value = |c: u8| BASE64.iter().position(|&b| b == c).unwrap() as u32;
        let bytes = text.as_bytes();
        assert_eq!(bytes.len() % 4, 0);
        let mut out = Vec::new();
        for q in bytes.chunks(4) {
            let pad = q.iter().filter(|&&c| c == b'=').count();
            let mut n = 0u32;
            for &c in q {
                n = (n << 6) | if c == b'=' { 0 } else { value(c) };
            }
            let three = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            out.extend_from_slice(&three[..3 - pad]);
        }
        out
    }

    #[test]
    fn every_topic_is_present_with_its_schema_and_encodings() {
        let (_, _, msgs) = ideal_log();
        for (topic, schema) in TOPICS {
            let mine: Vec<_> = on(msgs, topic).collect();
            assert!(!mine.is_empty(), "{topic} has no messages");
            for m in mine {
                assert_eq!(m.schema, schema, "{topic}");
                assert_eq!(m.schema_encoding, "jsonschema", "{topic}");
                assert_eq!(m.encoding, "json", "{topic}");
            }
        }
    }

    #[test]
    fn schemas_are_json_schema_documents_titled_with_their_names() {
        let (_, bytes, _) = ideal_log();
        let summary = mcap::Summary::read(bytes).unwrap().unwrap();
        assert_eq!(summary.schemas.len(), 7);
        for s in summary.schemas.values() {
            let doc: Value = serde_json::from_slice(&s.data).unwrap();
            assert_eq!(doc["title"], s.name.as_str());
            assert_eq!(doc["type"], "object");
            let required = doc["required"].as_array().unwrap();
            for r in required {
                assert!(
                    doc["properties"].get(r.as_str().unwrap()).is_some(),
                    "{}",
                    s.name
                );
            }
        }
        let grid = summary
            .schemas
            .values()
            .find(|s| s.name == "foxglove.Grid")
            .unwrap();
        let doc: Value = serde_json::from_slice(&grid.data).unwrap();
        assert_eq!(doc["properties"]["data"]["contentEncoding"], "base64");
        assert_eq!(
            doc["properties"]["timestamp"]["properties"]["nsec"]["maximum"],
            999_999_999
        );
    }

    #[test]
    fn every_pose_message_equals_the_trajectory_sample_at_its_time() {
        let (result, _, msgs) = ideal_log();
        let poses: Vec<_> = on(msgs, TOPIC_POSE).collect();
        assert_eq!(poses.len(), result.samples.len());
        for (m, s) in poses.iter().zip(&result.samples) {
            assert_eq!(m.log_time, nanos(s.t));
            assert_eq!(ns_of(&m.json["timestamp"]), nanos(s.t));
            assert_eq!(m.json["frame_id"], "world");
            let p = &m.json["pose"];
            assert!((f(&p["position"]["x"]) - s.x).abs() < 1e-12, "{s:?}");
            assert!((f(&p["position"]["y"]) - s.y).abs() < 1e-12, "{s:?}");
            assert_eq!(f(&p["position"]["z"]), 0.0);
            let dtheta = angle_diff(s.theta, yaw_of(&p["orientation"]));
            assert!(dtheta.abs() < 1e-9, "{s:?}");
        }
    }

    #[test]
    fn robot_transforms_follow_their_period_and_equal_the_samples() {
        let (result, _, msgs) = ideal_log();
        let period = RecordOptions::default().tf_period;
        let tf: Vec<_> = on(msgs, TOPIC_TF)
            .filter(|m| m.json["child_frame_id"] == "robot")
            .collect();
        for m in &tf {
            let s = result
                .samples
                .iter()
                .find(|s| nanos(s.t) == m.log_time)
                .expect("a transform at a sample's time");
            assert_eq!(m.json["parent_frame_id"], "world");
            assert!((f(&m.json["translation"]["x"]) - s.x).abs() < 1e-12);
            assert!((f(&m.json["translation"]["y"]) - s.y).abs() < 1e-12);
        }
        let times: Vec<f64> = tf.iter().map(|m| m.log_time as f64 * 1e-9).collect();
        // Apart by the period, but for the last sample's transform written at the end.
        for w in times[..times.len() - 1].windows(2) {
            assert!(w[1] - w[0] >= period - 1e-6, "{w:?}");
        }
        let span = result.samples.last().unwrap().t;
        assert!(
            times.len() as f64 >= span / period,
            "{} over {span} s",
            times.len()
        );
        // The last sample always gets its transform.
        assert_eq!(tf.last().unwrap().log_time, nanos(span));
    }

    #[test]
    fn the_last_grid_message_holds_the_final_grid() {
        let (result, bytes) = record(
            &setup(post(), SensorKind::Rotating),
            RecordOptions::default(),
        );
        let msgs = messages(&bytes);
        let grids: Vec<_> = on(&msgs, TOPIC_GRID).collect();
        let last = grids.iter().max_by_key(|m| m.log_time).unwrap();
        let g = &last.json;
        let data = decode_base64(g["data"].as_str().unwrap());
        assert_eq!(data, result.grid.cells());
        // The post is in the final map (the rotating sonar keeps seeing it).
        assert!(result.grid.occupied_count() > 0);
        assert_eq!(g["column_count"], 80);
        assert_eq!(g["row_stride"], 80);
        assert_eq!(g["cell_stride"], 1);
        assert_eq!(f(&g["cell_size"]["x"]), result.grid.cell_size());
        assert_eq!(f(&g["pose"]["position"]["x"]), -4.0);
        assert_eq!(f(&g["pose"]["position"]["y"]), -4.0);
        assert_eq!(g["fields"][0]["name"], "cv");
        assert_eq!(g["fields"][0]["type"], 1);
    }

    #[test]
    fn the_grid_follows_its_period_and_min_period() {
        let opts = RecordOptions::default();
        let (result, _, msgs) = ideal_log();
        let mut times: Vec<f64> = on(msgs, TOPIC_GRID)
            .map(|m| m.log_time as f64 * 1e-9)
            .collect();
        times.sort_by(f64::total_cmp);
        assert_eq!(times[0], 0.0);
        let dt = result.samples[1].t - result.samples[0].t;
        for w in times.windows(2) {
            let gap = w[1] - w[0];
            assert!(gap >= opts.grid_min_period - 1e-6, "{gap}");
            assert!(gap <= opts.grid_period + dt + 1e-6, "{gap}");
        }
        // The grid changes nearly every cycle, so it is written about every min period.
        let span = result.samples.last().unwrap().t;
        assert!(
            times.len() as f64 > 0.5 * span / opts.grid_min_period,
            "{}",
            times.len()
        );
    }

    #[test]
    fn events_hold_start_and_arrival() {
        let (result, _, msgs) = ideal_log();
        assert_eq!(result.outcome.name(), "reached");
        let events: Vec<_> = on(msgs, TOPIC_EVENTS).collect();
        let text = |m: &Msg| m.json["message"].as_str().unwrap().to_owned();
        assert_eq!(events.len(), 2);
        assert!(text(events[0]).starts_with("start"), "{}", text(events[0]));
        assert_eq!(events[0].json["level"], 2);
        assert_eq!(events[0].log_time, 0);
        assert!(
            text(events[1]).starts_with("arrival"),
            "{}",
            text(events[1])
        );
        assert_eq!(events[1].json["level"], 2);
        assert_eq!(events[1].log_time, nanos(result.outcome.time()));
    }

    #[test]
    fn a_vfh_run_logs_its_histogram_and_a_vff_run_does_not() {
        let mut s = ideal();
        s.navigator.method = vff_core::navigator::Method::VfhPlus;
        let (result, bytes) = record(&s, RecordOptions::default());
        let msgs = messages(&bytes);
        let scans: Vec<_> = on(&msgs, TOPIC_VFH).collect();
        // One every 0.25 s, the same frames as the run result keeps.
        assert_eq!(scans.len(), result.histograms.len());
        assert!(scans.len() >= 10, "{}", scans.len());
        for (m, h) in scans.iter().zip(&result.histograms) {
            assert_eq!(m.schema, "foxglove.LaserScan");
            assert_eq!(m.log_time, nanos(h.t));
            let ranges = m.json["ranges"].as_array().unwrap();
            let intensities = m.json["intensities"].as_array().unwrap();
            assert_eq!(ranges.len(), 72);
            assert_eq!(intensities.len(), 72);
            assert!((f(&m.json["end_angle"]) - 71.0 * 5f64.to_radians()).abs() < 1e-6);
            for (k, r) in ranges.iter().enumerate() {
                let r = f(r);
                let want = if r == VFH_RANGES[2] {
                    continue;
                } else if h.masked[k] {
                    VFH_RANGES[0]
                } else {
                    VFH_RANGES[1]
                };
                assert_eq!(r, want, "sector {k}");
                assert!((f(&intensities[k]) - f64::from(h.primary[k])).abs() < 1e-3);
            }
            // The chosen direction is the one long ray.
            let chosen = ranges.iter().filter(|r| f(r) == VFH_RANGES[2]).count();
            assert_eq!(chosen, usize::from(h.direction.is_some()));
        }
        // VFF: no such channel at all.
        let (_, bytes) = record(&ideal(), RecordOptions::default());
        assert_eq!(on(&messages(&bytes), TOPIC_VFH).count(), 0);
    }

    #[test]
    fn a_collision_is_an_error_event() {
        let wall = World::new(vec![Obstacle::fixed(
            Shape::segment(Vec2::new(-0.6, -2.0), Vec2::new(-0.6, 2.0)).unwrap(),
        )])
        .unwrap();
        let mut s = setup(wall, SensorKind::Ideal { count: 12 });
        s.navigator.vff.fcr = 0.0;
        // Blind on purpose: no repulsion and no governor.
        s.navigator.safety.enabled = false;
        s.target = Vec2::new(-2.0, 0.0);
        s.robot.start = Pose2::new(0.0, 0.0, core::f64::consts::PI);
        let (result, bytes) = record(&s, RecordOptions::default());
        assert_eq!(result.outcome.name(), "collided");
        let msgs = messages(&bytes);
        let last = on(&msgs, TOPIC_EVENTS).last().unwrap();
        assert!(
            last.json["message"]
                .as_str()
                .unwrap()
                .starts_with("collision")
        );
        assert_eq!(last.json["level"], 4);
        // The wall is a line strip in /world.
        let world = on(&msgs, TOPIC_WORLD).next().unwrap();
        let line = &world.json["entities"][0]["lines"][0];
        assert_eq!(line["type"], 0);
        assert_eq!(f(&line["points"][1]["y"]), 2.0);
    }

    #[test]
    fn metadata_holds_the_scenario_text_and_versions() {
        let text = "name = \"post\"\n[target]\nposition = [-1.0, 1.0]\n";
        let opts = RecordOptions {
            scenario_toml: Some(text.to_owned()),
            ..RecordOptions::default()
        };
        let (_, bytes) = record(&ideal(), opts);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.metadata_indexes.len(), 1);
        let m = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
        assert_eq!(m.name, "vff");
        assert_eq!(m.metadata["scenario"], text);
        assert_eq!(m.metadata["vff_core_version"], env!("CARGO_PKG_VERSION"));
        assert_eq!(m.metadata["log_format"], LOG_FORMAT);
        assert_eq!(m.metadata["sensor.kind"], "ideal");
        assert_eq!(m.metadata["sim.mode"], "sampled");
        assert_eq!(m.metadata["sensor.max_range"], "6");
        // And summarize sees it.
        assert_eq!(summarize(&bytes).unwrap().scenario(), Some(text));
    }

    #[test]
    fn recording_never_changes_the_run() {
        let s = setup(post(), SensorKind::Rotating);
        let plain = run(&s, &mut NoObserver).unwrap();
        let (recorded, _) = record(&s, RecordOptions::default());
        assert_eq!(plain.samples, recorded.samples);
        assert_eq!(plain.readings, recorded.readings);
        assert_eq!(plain.outcome, recorded.outcome);
        assert_eq!(plain.grid.cells(), recorded.grid.cells());
    }

    #[test]
    fn summarize_reads_a_complete_log() {
        let (result, bytes, msgs) = ideal_log();
        let s = summarize(bytes).unwrap();
        assert!(s.complete);
        assert_eq!(s.message_count as usize, msgs.len());
        assert_eq!(s.topics.len(), 8);
        for t in &s.topics {
            assert_eq!(
                t.message_count as usize,
                on(msgs, &t.topic).count(),
                "{}",
                t.topic
            );
            let expected = TOPICS.iter().find(|(n, _)| *n == t.topic).unwrap().1;
            assert_eq!(t.schema_name, expected);
            assert_eq!(
                (t.schema_encoding.as_str(), t.message_encoding.as_str()),
                ("jsonschema", "json")
            );
        }
        let end = result.samples.last().unwrap().t;
        assert!(
            (s.duration() - end).abs() < 1e-9,
            "{} vs {end}",
            s.duration()
        );
        let shown = s.to_string();
        assert!(
            shown.contains("/grid") && shown.contains("foxglove.Grid"),
            "{shown}"
        );
    }

    #[test]
    fn truncated_logs_are_read_up_to_their_last_complete_chunk() {
        let opts = RecordOptions {
            chunk_size: 1024,
            ..RecordOptions::default()
        };
        // A short run (it times out) keeps the 200 scans fast.
        let mut s = ideal();
        s.sim.t_max = 4.0;
        let (result, bytes) = record(&s, opts);
        assert_eq!(result.outcome.name(), "timeout");
        let chunks = mcap::Summary::read(&bytes)
            .unwrap()
            .unwrap()
            .chunk_indexes
            .len();
        assert!(chunks >= 20, "{chunks} chunks");
        let full = summarize(&bytes).unwrap();
        assert!(full.complete);
        let n = bytes.len();
        let mut last_count = 0;
        let mut nonempty = 0;
        for k in 0..=200 {
            let cut = n * k / 200;
            if cut < mcap::MAGIC.len() {
                // Not even the magic: no log at all.
                assert!(matches!(
                    summarize(&bytes[..cut]),
                    Err(RecordError::NotMcap)
                ));
                continue;
            }
            let s = summarize(&bytes[..cut]).unwrap();
            assert!(s.message_count >= last_count, "cut {cut}: count fell");
            last_count = s.message_count;
            assert!(s.message_count <= full.message_count);
            for t in &s.topics {
                let whole = full.topic(&t.topic).unwrap();
                assert!(t.message_count <= whole.message_count, "{}", t.topic);
                assert_eq!(t.schema_name, whole.schema_name);
            }
            if cut < n {
                assert!(!s.complete, "cut {cut}");
            }
            if s.message_count > 0 {
                nonempty += 1;
                assert_eq!(s.topics.len(), 8);
                assert!(s.metadata(METADATA_NAME).is_some());
            }
        }
        // Completed chunks survive: most prefixes hold messages.
        assert!(nonempty > 150, "{nonempty}");
        // Cut just before the end: the summary is gone but every message is still there.
        let s = summarize(&bytes[..n - 1]).unwrap();
        assert!(!s.complete);
        assert_eq!(s.message_count, full.message_count);
        assert_eq!(s.topics, full.topics);
        assert_eq!(s.metadata, full.metadata);
    }

    #[test]
    fn garbage_is_not_an_mcap_file() {
        assert!(matches!(
            summarize(b"hello, world"),
            Err(RecordError::NotMcap)
        ));
        assert!(matches!(summarize(b"x"), Err(RecordError::NotMcap)));
        // An empty file or a cut magic holds no log at all.
        assert!(matches!(summarize(b""), Err(RecordError::NotMcap)));
        assert!(matches!(
            summarize(&mcap::MAGIC[..3]),
            Err(RecordError::NotMcap)
        ));
        // Magic followed by noise: an empty, incomplete summary, no panic.
        let mut noise = mcap::MAGIC.to_vec();
        noise.extend((0..5000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8));
        let s = summarize(&noise).unwrap();
        assert!(!s.complete);
    }

    #[test]
    fn create_in_a_missing_directory_is_an_error_naming_the_path() {
        let path = std::env::temp_dir()
            .join("vff-no-such-dir-8c1f")
            .join("run.mcap");
        let e = Recorder::create(&path, &ideal(), RecordOptions::default()).unwrap_err();
        assert!(matches!(e, RecordError::Create { .. }), "{e:?}");
        let text = e.to_string();
        assert!(text.contains(&path.display().to_string()), "{text}");
    }

    #[test]
    fn create_writes_a_readable_file() {
        let dir = std::env::temp_dir().join(format!("vff-record-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let s = ideal();
        let rec = Recorder::create(&path, &s, RecordOptions::default()).unwrap();
        // Before the run, the start has reached the file already.
        let early = summarize(&std::fs::read(&path).unwrap()).unwrap();
        assert_eq!(early.topic(TOPIC_EVENTS).unwrap().message_count, 1);
        let mut rec = rec;
        let _ = run(&s, &mut rec).unwrap();
        let _ = rec.finish().unwrap();
        let done = summarize(&std::fs::read(&path).unwrap()).unwrap();
        assert!(done.complete && done.message_count > 100);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A writer that fails once more than `limit` bytes were written.
    struct Failing {
        inner: Cursor<Vec<u8>>,
        limit: u64,
    }

    impl Write for Failing {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.inner.position() + buf.len() as u64 > self.limit {
                return Err(io::Error::new(io::ErrorKind::StorageFull, "disk full"));
            }
            self.inner.write(buf)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Seek for Failing {
        fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    #[test]
    fn a_full_disk_is_an_error_at_start_or_from_finish() {
        let s = ideal();
        let tiny = Failing {
            inner: Cursor::new(Vec::new()),
            limit: 100,
        };
        let e = Recorder::new(tiny, &s, RecordOptions::default()).unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        let plain = run(&s, &mut NoObserver).unwrap();
        for background in [false, true] {
            let some = Failing {
                inner: Cursor::new(Vec::new()),
                limit: 40_000,
            };
            let opts = RecordOptions {
                background,
                ..RecordOptions::default()
            };
            let mut rec = Recorder::new(some, &s, opts).unwrap();
            let r = run(&s, &mut rec).unwrap();
            // The run goes on unchanged; the recorder says what went wrong.
            assert_eq!(r.samples, plain.samples);
            if !background {
                assert!(rec.error().is_some());
            }
            // The writer thread's error is known here at the latest.
            let e = rec.flush().unwrap_err();
            assert!(e.to_string().contains("disk full"), "{e}");
            assert!(rec.error().is_some(), "background {background}");
            assert!(rec.flush().is_err(), "the error sticks");
            match rec.finish() {
                Err(e) => {
                    assert!(matches!(e, RecordError::Write(_)), "{e:?}");
                    assert!(e.to_string().contains("disk full"), "{e}");
                }
                Ok(_) => panic!("finish must report the failed writes"),
            }
        }
    }

    /// The scenes of the mode tests: the ideal sensor, the rotating sonar, a moving obstacle.
    fn mode_scenes() -> Vec<Setup> {
        let mut rotating = ideal();
        rotating.sensor = SensorKind::Rotating;
        let mut moving = ideal();
        let walker = Obstacle::moving(
            Shape::circle(Vec2::new(-0.5, 1.5), 0.1).unwrap(),
            Motion::ConstantVelocity {
                velocity: Vec2::new(0.0, -0.2),
            },
        )
        .unwrap();
        moving.world = World::new(vec![walker]).unwrap();
        vec![ideal(), rotating, moving]
    }

    #[test]
    fn the_writer_thread_writes_the_same_bytes_as_inline_recording() {
        for s in mode_scenes() {
            let inline = record(
                &s,
                RecordOptions {
                    background: false,
                    ..RecordOptions::default()
                },
            );
            let background = record(&s, RecordOptions::default());
            assert_eq!(inline.0.samples, background.0.samples);
            assert!(inline.1.len() > 1000);
            assert!(
                inline.1 == background.1,
                "{:?}: the logs differ ({} and {} bytes)",
                s.sensor,
                inline.1.len(),
                background.1.len()
            );
        }
    }

    #[test]
    fn flush_hands_everything_so_far_to_the_file() {
        let dir = std::env::temp_dir().join(format!("vff-record-flush-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flushed.mcap");
        let s = ideal();
        let mut rec = Recorder::create(&path, &s, RecordOptions::default()).unwrap();
        struct Until<'a> {
            rec: &'a mut Recorder<BufWriter<File>>,
            t_end: f64,
        }
        impl Observer for Until<'_> {
            fn on_sample(&mut self, s: &Sample, n: &Navigator) {
                self.rec.record_sample(s, n);
            }
            fn on_reading(&mut self, r: &ReadingRecord, n: &Navigator) {
                self.rec.record_reading(r, n);
            }
            fn keep_going(&mut self, t: f64) -> bool {
                t < self.t_end
            }
        }
        let _ = run(
            &s,
            &mut Until {
                rec: &mut rec,
                t_end: 3.0,
            },
        );
        rec.flush().unwrap();
        // Everything recorded so far is in the file now, while the recorder is still open.
        let bytes = std::fs::read(&path).unwrap();
        let cut = summarize(&bytes).unwrap();
        assert!(!cut.complete);
        assert_eq!(cut.message_count, u64::from(rec.message_count()));
        assert!(cut.topic(TOPIC_POSE).is_some_and(|t| t.message_count >= 50));
        // A flush asked for without waiting reaches the file too.
        let before = rec.message_count();
        rec.log(3.5, LogLevel::Warning, "a sensor fault");
        rec.request_flush();
        let mut seen = 0;
        for _ in 0..500 {
            let bytes = std::fs::read(&path).unwrap();
            seen = summarize(&bytes).unwrap().message_count;
            if seen > u64::from(before) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert_eq!(
            seen,
            u64::from(before) + 1,
            "the requested flush wrote the event"
        );
        drop(rec);
        // Dropped without finish: the writer thread still closed the log.
        let whole = summarize(&std::fs::read(&path).unwrap()).unwrap();
        assert!(whole.complete);
        assert!(whole.message_count > cut.message_count);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_options_are_named() {
        let s = ideal();
        let name = |o: RecordOptions| match Recorder::new(Cursor::new(Vec::new()), &s, o) {
            Err(RecordError::Param(e)) => e.name,
            other => panic!("{other:?}"),
        };
        let d = RecordOptions::default;
        assert_eq!(
            name(RecordOptions {
                grid_period: 0.0,
                ..d()
            }),
            "record.grid_period"
        );
        assert_eq!(
            name(RecordOptions {
                grid_min_period: 2.0,
                ..d()
            }),
            "record.grid_min_period"
        );
        assert_eq!(
            name(RecordOptions {
                path_period: f64::NAN,
                ..d()
            }),
            "record.path_period"
        );
        assert_eq!(
            name(RecordOptions {
                chunk_size: 10,
                ..d()
            }),
            "record.chunk_size"
        );
        assert_eq!(
            name(RecordOptions {
                sonar_fan_rays: 1,
                ..d()
            }),
            "record.sonar_fan_rays"
        );
        assert_eq!(
            name(RecordOptions {
                force_scale: Some(-1.0),
                ..d()
            }),
            "record.force_scale"
        );
    }

    #[test]
    fn a_targeted_reading_skipped_at_the_cable_limit_is_noted_in_the_events() {
        // The target nearly straight behind the start: the first targeted window straddles
        // the turret's cable limit.
        let mut s = setup(World::empty(), SensorKind::Rotating);
        s.target = Vec2::new(-1.0, 0.05);
        s.sim.t_max = 10.0;
        let (result, bytes) = record(&s, RecordOptions::default());
        let msgs = messages(&bytes);
        let notes: Vec<_> = on(&msgs, TOPIC_EVENTS)
            .filter(|m| m.json["message"].as_str().unwrap().contains("cable limit"))
            .collect();
        assert!(!notes.is_empty());
        assert_eq!(notes[0].json["level"], 1);
        // The first note comes with the last reading of the full scan, which planned the
        // targeted cycle.
        let tenth = result.readings[9].t;
        assert_eq!(notes[0].log_time, nanos(tenth));
    }

    #[test]
    fn rotating_sonar_logs_turret_transforms_and_extrapolated_readings() {
        let s = setup(post(), SensorKind::Rotating);
        let (result, bytes) = record(&s, RecordOptions::default());
        let msgs = messages(&bytes);
        let turret: Vec<_> = on(&msgs, TOPIC_TF)
            .filter(|m| m.json["child_frame_id"] == "sonar")
            .collect();
        // One at the first sample, then one per reading, at the reading's turret angle.
        assert_eq!(turret.len(), result.readings.len() + 1);
        for (m, r) in turret[1..].iter().zip(&result.readings) {
            assert_eq!(m.json["parent_frame_id"], "robot");
            assert!(angle_diff(r.angle, yaw_of(&m.json["rotation"])).abs() < 1e-9);
        }
        let scans: Vec<_> = on(&msgs, TOPIC_SONAR).collect();
        let fresh: Vec<_> = scans
            .iter()
            .filter(|m| f(&m.json["intensities"][0]) == 1.0)
            .collect();
        let extrapolated = scans
            .iter()
            .filter(|m| f(&m.json["intensities"][0]) == 0.5)
            .count();
        let echoes = result.readings.iter().filter(|r| r.range.is_some()).count();
        assert_eq!(fresh.len(), echoes);
        assert!(extrapolated > 0);
        // A fresh scan: a fan across the beam at the reading's bearing and range.
        let (m, r) = fresh
            .iter()
            .zip(result.readings.iter().filter(|r| r.range.is_some()))
            .next()
            .unwrap();
        let j = &m.json;
        assert_eq!(j["ranges"].as_array().unwrap().len(), 9);
        assert_eq!(f(&j["ranges"][4]), r.range.unwrap());
        assert!((f(&j["end_angle"]) - 0.5 * s.sonar.beam_width).abs() < 1e-6);
        assert!((f(&j["start_angle"]) + 0.5 * s.sonar.beam_width).abs() < 1e-6);
        assert!(angle_diff(r.bearing, yaw_of(&j["pose"]["orientation"])).abs() < 1e-5);
        assert!((f(&j["pose"]["position"]["x"]) - r.pose.x).abs() < 1e-6);
    }

    #[test]
    fn a_reading_without_echo_lies_past_the_maximum_range_with_zero_intensity() {
        let mut s = setup(World::empty(), SensorKind::Ideal { count: 12 });
        s.robot.start.theta = 0.75 * core::f64::consts::PI;
        let (result, bytes) = record(&s, RecordOptions::default());
        assert!(result.readings.iter().all(|r| r.range.is_none()));
        let msgs = messages(&bytes);
        let scans: Vec<_> = on(&msgs, TOPIC_SONAR).collect();
        assert_eq!(scans.len(), result.readings.len() / 12);
        for m in scans {
            let j = &m.json;
            for k in 0..12 {
                assert_eq!(f(&j["ranges"][k]), no_echo_range(6.0));
                assert_eq!(f(&j["intensities"][k]), 0.0);
            }
        }
    }

    #[test]
    fn an_ideal_firing_is_one_scan_over_the_ring() {
        let (result, _, msgs) = ideal_log();
        let scans: Vec<_> = on(msgs, TOPIC_SONAR).collect();
        // One firing of the 12 rays per control update.
        assert_eq!(scans.len() * 12, result.readings.len());
        for (m, firing) in scans.iter().zip(result.readings.chunks(12)) {
            let j = &m.json;
            let r0 = &firing[0];
            assert_eq!(m.log_time, nanos(r0.t));
            assert_eq!(j["frame_id"], "world");
            assert!((f(&j["pose"]["position"]["x"]) - r0.pose.x).abs() < 1e-6);
            let yaw = yaw_of(&j["pose"]["orientation"]);
            assert!(angle_diff(r0.pose.theta, yaw).abs() < 1e-5);
            assert_eq!(f(&j["start_angle"]), 0.0);
            let step = core::f64::consts::TAU / 12.0;
            assert!((f(&j["end_angle"]) - 11.0 * step).abs() < 1e-6);
            let ranges = j["ranges"].as_array().unwrap();
            assert_eq!(ranges.len(), 12);
            // Ray k is the reading at robot angle k * 30 degrees.
            for r in firing {
                let mut a = wrap_angle(r.angle);
                if a < 0.0 {
                    a += core::f64::consts::TAU;
                }
                let k = (a / step).round() as usize % 12;
                match r.range {
                    Some(d) => {
                        assert!((f(&ranges[k]) - d).abs() < 1e-6, "{k}: {d}");
                        assert_eq!(f(&j["intensities"][k]), 1.0);
                    }
                    None => assert_eq!(f(&ranges[k]), no_echo_range(6.0)),
                }
            }
        }
    }

    #[test]
    fn a_ring_firing_is_one_scan_and_a_cut_firing_keeps_its_readings() {
        let s = setup(post(), SensorKind::Ring { count: 12 });
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &s, RecordOptions::default()).unwrap();
        let nav = vff_core::sim::check(&s).unwrap();
        let reading = |k: usize, t: f64| ReadingRecord {
            t,
            angle: wrap_angle(k as f64 * core::f64::consts::TAU / 12.0),
            bearing: 0.0,
            range: Some(1.0 + 0.1 * k as f64),
            pose: Pose2::new(0.5, 0.25, 0.3),
        };
        // A whole firing (in the schedule's sorted order), then five readings of a firing
        // the run ends inside.
        for k in [7, 8, 9, 10, 11, 0, 1, 2, 3, 4, 5, 6] {
            rec.record_reading(&reading(k, 0.065), &nav);
        }
        for k in 0..5 {
            rec.record_reading(&reading(k, 0.13), &nav);
        }
        let bytes = rec.finish().unwrap().into_inner();
        let msgs = messages(&bytes);
        let scans: Vec<_> = on(&msgs, TOPIC_SONAR).collect();
        assert_eq!(scans.len(), 1 + 5);
        let ranges = scans[0].json["ranges"].as_array().unwrap();
        for (k, r) in ranges.iter().enumerate() {
            assert!((f(r) - (1.0 + 0.1 * k as f64)).abs() < 1e-9, "{k}");
        }
        // The cut firing: each reading as its own beam fan at its bearing.
        for m in &scans[1..] {
            assert_eq!(m.log_time, nanos(0.13));
            assert_eq!(m.json["ranges"].as_array().unwrap().len(), 9);
        }
    }

    #[test]
    fn moving_obstacles_are_shown_where_they_are() {
        let crossing = Obstacle::moving(
            Shape::circle(Vec2::new(1.5, -1.2), 0.15).unwrap(),
            Motion::ConstantVelocity {
                velocity: Vec2::new(0.0, 0.1),
            },
        )
        .unwrap();
        let mut s = setup(
            World::new(vec![crossing]).unwrap(),
            SensorKind::Ideal { count: 12 },
        );
        s.target = Vec2::new(3.0, 0.0);
        let (result, bytes) = record(&s, RecordOptions::default());
        let msgs = messages(&bytes);
        let world: Vec<_> = on(&msgs, TOPIC_WORLD).collect();
        let span = result.samples.last().unwrap().t;
        assert!(world.len() as f64 >= span - 1.0, "{} updates", world.len());
        for m in &world {
            let t = m.log_time as f64 * 1e-9;
            let e = &m.json["entities"];
            let cyl = &e[0]["cylinders"][0];
            assert!((f(&cyl["pose"]["position"]["y"]) - (-1.2 + 0.1 * t)).abs() < 1e-6);
            assert!((f(&cyl["size"]["x"]) - 0.3).abs() < 1e-6);
            assert_eq!(e[1]["id"], "target");
            assert_eq!(f(&e[1]["spheres"][0]["pose"]["position"]["x"]), 3.0);
            assert_eq!(e[2]["frame_locked"], true);
        }
    }

    #[test]
    fn force_arrows_point_along_the_forces() {
        let (result, _, msgs) = ideal_log();
        let forces: Vec<_> = on(msgs, TOPIC_FORCES).collect();
        let span = result.samples.last().unwrap().t;
        let period = RecordOptions::default().forces_period;
        assert!(forces.len() as f64 >= span / period, "{}", forces.len());
        assert!(forces.len() < result.samples.len());
        assert!(
            forces
                .iter()
                .all(|m| result.samples.iter().any(|s| nanos(s.t) == m.log_time))
        );
        // Late in the run the attractive force (Fct = 1) is a 0.5 m green arrow toward the
        // target (unless the robot sits on it).
        let m = forces[forces.len() / 2];
        let e = &m.json["entities"][0];
        let meta: BTreeMap<String, f64> = e["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .map(|kv| {
                let v: f64 = kv["value"].as_str().unwrap().parse().unwrap();
                (kv["key"].as_str().unwrap().to_owned(), v)
            })
            .collect();
        let (ax, ay) = (meta["attractive_x"], meta["attractive_y"]);
        assert!((ax.hypot(ay) - 1.0).abs() < 1e-9);
        let green = e["arrows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| f(&a["color"]["g"]) > 0.7)
            .unwrap();
        let length = f(&green["shaft_length"]) + f(&green["head_length"]);
        assert!((length - 0.5).abs() < 1e-5, "{length}");
        let yaw = yaw_of(&green["pose"]["orientation"]);
        assert!(angle_diff(atan2(ay, ax), yaw).abs() < 1e-5);
    }

    #[test]
    fn the_path_ends_at_the_final_pose_and_grows() {
        let (result, _, msgs) = ideal_log();
        let paths: Vec<_> = on(msgs, TOPIC_PATH).collect();
        let lens: Vec<usize> = paths
            .iter()
            .map(|m| m.json["poses"].as_array().unwrap().len())
            .collect();
        assert!(lens.windows(2).all(|w| w[1] >= w[0]), "{lens:?}");
        let last = paths.last().unwrap().json["poses"]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .clone();
        let end = result.samples.last().unwrap();
        assert!((f(&last["position"]["x"]) - end.x).abs() < 1e-6);
        assert!((f(&last["position"]["y"]) - end.y).abs() < 1e-6);
        let span = end.t;
        assert!(
            paths.len() as f64 >= span,
            "{} paths over {span} s",
            paths.len()
        );
    }

    #[test]
    fn a_cancelled_run_is_logged_as_such() {
        struct Stop<'a>(&'a mut Recorder<Cursor<Vec<u8>>>);
        impl Observer for Stop<'_> {
            fn on_sample(&mut self, s: &Sample, n: &Navigator) {
                self.0.on_sample(s, n);
            }
            fn on_reading(&mut self, r: &ReadingRecord, n: &Navigator) {
                self.0.on_reading(r, n);
            }
            fn keep_going(&mut self, t: f64) -> bool {
                t < 1.0
            }
        }
        let s = ideal();
        let mut rec = Recorder::new(Cursor::new(Vec::new()), &s, RecordOptions::default()).unwrap();
        assert!(run(&s, &mut Stop(&mut rec)).is_err());
        let bytes = rec.finish().unwrap().into_inner();
        let msgs = messages(&bytes);
        let last = on(&msgs, TOPIC_EVENTS).last().unwrap();
        assert_eq!(last.json["level"], 3);
        assert!(last.json["message"].as_str().unwrap().starts_with("end"));
    }

    #[test]
    fn base64_matches_the_rfc_4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = Vec::new();
            base64(&mut s, raw.as_bytes());
            assert_eq!(s, enc.as_bytes());
        }
        let all: Vec<u8> = (0..=255).collect();
        let mut s = Vec::new();
        base64(&mut s, &all);
        assert_eq!(decode_base64(core::str::from_utf8(&s).unwrap()), all);
    }

    #[test]
    fn json_text_helpers_escape_and_keep_numbers_valid() {
        let mut s = Vec::new();
        string(
            &mut s,
            "a \"quote\", a \\ and a\nnew line\u{1}, \u{e9}\u{1F600}",
        );
        let back: Value = serde_json::from_slice(&s).unwrap();
        assert_eq!(
            back,
            "a \"quote\", a \\ and a\nnew line\u{1}, \u{e9}\u{1F600}"
        );
        for v in [
            0.0,
            -0.0,
            1.0,
            -2.5,
            1e-300,
            3e20,
            0.1,
            f64::MIN_POSITIVE,
            1e-5,
        ] {
            let mut s = Vec::new();
            num(&mut s, v);
            let back: f64 = serde_json::from_slice(&s).unwrap();
            assert!((back - v).abs() <= 1e-15 * v.abs(), "{v} -> {s:?}");
            assert!(s.len() < 30, "{s:?}");
        }
        let mut s = Vec::new();
        num(&mut s, f64::INFINITY);
        assert_eq!(s, b"null");
        let mut s = Vec::new();
        time(&mut s, nanos(12.5));
        assert_eq!(s, b"{\"sec\":12,\"nsec\":500000000}");
        assert_eq!(nanos(-1.0), 0);
        assert_eq!(nanos(f64::NAN), 0);
    }

    #[test]
    fn fixed_numbers_round_to_a_micrometre_and_drop_trailing_zeros() {
        let text = |v: f64| {
            let mut s = Vec::new();
            fix(&mut s, v);
            String::from_utf8(s).unwrap()
        };
        assert_eq!(text(0.0), "0");
        assert_eq!(text(-0.0), "0");
        assert_eq!(text(1.0), "1");
        assert_eq!(text(-2.5), "-2.5");
        assert_eq!(text(0.1), "0.1");
        assert_eq!(text(0.0000004), "0");
        assert_eq!(text(-0.0000006), "-0.000001");
        assert_eq!(text(1.234_567_89), "1.234568");
        assert_eq!(text(0.05), "0.05");
        assert_eq!(text(-123.000_450), "-123.00045");
        assert_eq!(text(6.01), "6.01");
        assert_eq!(text(1e9), "1000000000");
        // Beyond 2^53 micrometres: exact form, still valid JSON.
        let big: f64 = serde_json::from_str(&text(1e20)).unwrap();
        assert_eq!(big, 1e20);
        assert_eq!(text(f64::NAN), "null");
        let mut s = Vec::new();
        int(&mut s, 0);
        s.push(b' ');
        int(&mut s, u64::MAX);
        assert_eq!(s, b"0 18446744073709551615");
    }
}
