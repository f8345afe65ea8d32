//! Run logs as MCAP files that Foxglove opens.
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
//! Every message is one of Foxglove's well-known schemas, built with the `foxglove` crate's
//! types ([`foxglove::messages`]) and encoded as protobuf (message encoding `protobuf`), with
//! the schema's own descriptor set (schema encoding `protobuf`, schema name
//! `foxglove.Grid` ...), so Foxglove shows it and any protobuf reader decodes it. Logs of
//! vff before this (log format `vff-run-log/1`) held the same messages as JSON; `vff inspect`
//! and Python's `vff.read_log` read both. The log time of a message is its simulated time
//! (`t` seconds map to `round(t * 1e9)` ns). Frames: `world`
//! (the simulator's fixed frame, z up), `robot` (x ahead, y to the left) and `sonar` (the
//! sensor, x along the beam axis).
//!
//! | topic | schema | content, rate |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | `world -> robot` every [`RecordOptions::tf_period`] (default 0.1 s) and at the last sample; `robot -> sonar` (rotation = the turret angle) at every reading of the rotating sonar, identity once at the start for the ring and ideal sensors |
//! | `/robot/pose` | `foxglove.PoseInFrame` | the pose in `world` every [`RecordOptions::pose_period`] (default 0: every sample, i.e. every control update) and at the last sample |
//! | `/robot/path` | `foxglove.PosesInFrame` | the path driven so far (poses at least [`RecordOptions::path_resolution`] apart, plus the latest), every [`RecordOptions::path_period`] and at the end |
//! | `/grid` | `foxglove.Grid` | the certainty grid as one `UINT8` field `cv` (and an `INT8` field `occupancy` when the grid keeps evidence, see below), every [`RecordOptions::grid_period`], and whenever it changed but at most every [`RecordOptions::grid_min_period`], and the final grid at the end |
//! | `/sonar` | `foxglove.LaserScan` | the rotating sonar: one scan per reading; the ring and ideal sensors: one scan per firing, over the whole ring (see below) |
//! | `/sonar/cone` | `foxglove.SceneUpdate` | the beam's cone as a triangle fan in the `sonar` frame, out to the echo (or the no-echo range; dimmer without an echo): one per reading of the rotating sonar, one entity with every sonar's cone per firing of a ring or the ideal sensor |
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
//!   When the grid keeps log-odds evidence (`grid.update = "bayes"` or `grid.source =
//!   "truth"`: [`CertaintyGrid::logodds`](vff_core::grid::CertaintyGrid::logodds) is `Some`),
//!   each cell is two bytes, `[cv, occupancy]`: `cell_stride` = 2, `row_stride` = 2 * width,
//!   `fields = [{name: "cv", offset: 0, type: 1 (UINT8)}, {name: "occupancy", offset: 1,
//!   type: 2 (INT8)}]`, with `occupancy` in ROS's `nav_msgs/OccupancyGrid` convention: -1 for
//!   an unknown cell (its log-odds exactly the prior's), else the probability `1 / (1 +
//!   exp(-L))` that it is occupied, in percent, rounded (0..=100). Without evidence (the
//!   axis and cone updates) the message is the one-field message above, byte for byte, so
//!   readers of older logs read it unchanged. A reader takes each field by its name and
//!   offset and steps by `cell_stride`.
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
//! - **Numbers** are full `f64` everywhere (protobuf doubles): a pose read back equals the
//!   trajectory sample. The force components in `/forces` metadata are decimal strings.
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
use alloc::collections::BTreeMap;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt;
use std::io;
use std::path::PathBuf;

use mcap::McapError;

use vff_core::error::{ParamError, non_negative, positive};
use vff_core::math::{Pose2, Vec2};
use vff_core::sim::{SensorKind, Setup, Severity, SimMode};
use vff_core::world::Obstacle;

// For the links of the module docs.
#[cfg(doc)]
use vff_core::sim::Observer;

/// Building the messages and writing them with the mcap writer (`encode.rs`).
mod encode;
/// The live view: a Foxglove WebSocket server streaming the run (`live.rs`).
#[cfg(feature = "live")]
pub mod live;
/// The messages' parts as Foxglove's protobuf types, and the topics' schemas (`proto.rs`).
mod proto;
/// The [`Recorder`] and its public API (`recorder.rs`).
mod recorder;
/// Reading a log back (`summary.rs`).
mod summary;
/// The recorder's writer thread (`writer.rs`).
mod writer;

pub use recorder::Recorder;
pub use summary::{LogSummary, TopicSummary, summarize};
pub use writer::Dropped;

/// Topic of the frame transforms (`foxglove.FrameTransform`).
pub const TOPIC_TF: &str = "/tf";
/// Topic of the robot's pose at every sample (`foxglove.PoseInFrame`).
pub const TOPIC_POSE: &str = "/robot/pose";
/// Topic of the path driven so far (`foxglove.PosesInFrame`).
pub const TOPIC_PATH: &str = "/robot/path";
/// Topic of the certainty grid (`foxglove.Grid`).
pub const TOPIC_GRID: &str = "/grid";
/// The field of [`TOPIC_GRID`] holding each cell's certainty value (`UINT8`, offset 0).
pub const GRID_FIELD_CV: &str = "cv";
/// The field of [`TOPIC_GRID`] holding each cell's occupancy (`INT8`, offset 1), only when
/// the grid keeps log-odds evidence: -1 unknown, else the probability that the cell is
/// occupied in percent, rounded (0..=100), as ROS's `nav_msgs/OccupancyGrid` has it.
pub const GRID_FIELD_OCCUPANCY: &str = "occupancy";
/// Topic of VFH+'s polar histogram (`foxglove.LaserScan`), in VFH+ runs only.
pub const TOPIC_VFH: &str = "/vfh";
/// Range (m) of a blocked, an open and the chosen sector on [`TOPIC_VFH`].
pub const VFH_RANGES: [f64; 3] = [1.0, 2.0, 3.0];

/// Topic of the sonar readings (`foxglove.LaserScan`).
pub const TOPIC_SONAR: &str = "/sonar";
/// Topic of the sonar's beam cones (`foxglove.SceneUpdate`): at each reading of the rotating
/// sonar its cone, and at each firing of a ring or the ideal sensor every sonar's cone, in
/// the `sonar` frame, out to the echo (or the no-echo range).
pub const TOPIC_SONAR_CONE: &str = "/sonar/cone";
/// Topic of the force arrows (`foxglove.SceneUpdate`).
pub const TOPIC_FORCES: &str = "/forces";
/// Topic of the obstacles, the target and the robot's footprint (`foxglove.SceneUpdate`).
pub const TOPIC_WORLD: &str = "/world";
/// Topic of the run's events (`foxglove.Log`).
pub const TOPIC_EVENTS: &str = "/events";

/// Every topic of a log with its schema name, in channel order.
pub const TOPICS: [(&str, &str); 9] = [
    (TOPIC_TF, "foxglove.FrameTransform"),
    (TOPIC_POSE, "foxglove.PoseInFrame"),
    (TOPIC_PATH, "foxglove.PosesInFrame"),
    (TOPIC_GRID, "foxglove.Grid"),
    (TOPIC_SONAR, "foxglove.LaserScan"),
    (TOPIC_SONAR_CONE, "foxglove.SceneUpdate"),
    (TOPIC_FORCES, "foxglove.SceneUpdate"),
    (TOPIC_WORLD, "foxglove.SceneUpdate"),
    (TOPIC_EVENTS, "foxglove.Log"),
];

/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "protobuf";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "protobuf";
/// Name of the metadata record describing the run.
pub const METADATA_NAME: &str = "vff";
/// Metadata key of the scenario text.
pub const METADATA_SCENARIO: &str = "scenario";
/// Value of the metadata key `log_format`: bumped when the layout of a log changes.
pub const LOG_FORMAT: &str = "vff-run-log/2";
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
/// The sonar's cone with an echo, and without one.
const COLOR_CONE: [f64; 4] = [1.0, 0.85, 0.2, 0.35];
const COLOR_CONE_NO_ECHO: [f64; 4] = [0.6, 0.6, 0.6, 0.15];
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
    /// A message could not be encoded (protobuf); what the encoder said.
    Encode(String),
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
            RecordError::Encode(e) => write!(f, "a run log message could not be encoded: {e}"),
        }
    }
}

impl core::error::Error for RecordError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            RecordError::Create { source, .. } => Some(source),
            RecordError::Write(e) => Some(e),
            RecordError::Param(e) => Some(e),
            RecordError::NotMcap | RecordError::Encode(_) => None,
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
    /// is due) and goes on, while the writer thread builds the protobuf messages, compresses the
    /// chunks and does the file I/O. `false` does all of it on the caller's thread, inside
    /// the observer calls. Both write the same bytes.
    pub background: bool,
    /// When the writer thread falls behind (its queue of batches is full), drop the batch's
    /// samples, readings and histograms and count them, instead of making the observer call
    /// wait (default `false`: the log is complete, and a simulation waits). Events and the
    /// outcome are never dropped; the next batch written starts with a warning in `/events`
    /// that says how many of each were dropped and over which interval, and
    /// [`Recorder::dropped`] has the totals. The robot's recorder turns this on, so the
    /// control loop never blocks on its log. Only with [`RecordOptions::background`].
    pub drop_when_behind: bool,
    /// Stream every message to a live view as well, and pace the run as it says (see
    /// [`live`]). Default none.
    #[cfg(feature = "live")]
    pub live: Option<live::Live>,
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
            drop_when_behind: false,
            #[cfg(feature = "live")]
            live: None,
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
        #[cfg(feature = "live")]
        if let Some(live::Live {
            pace: live::Pace::Speed(x),
            ..
        }) = &self.live
        {
            let _ = positive("record.live.speed", *x)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;
    use serde_json::Value;
    use std::io::Cursor;
    use vff_core::math::atan2;
    use vff_core::sim::{NoObserver, RunResult, run};
    use vff_core::world::{Shape, World};

    // The fixtures are shared with the tests of the other files of the recorder.

    /// The simulator tests' fixture (vff-core's `sim` tests): start (0, 0, 0), target
    /// (-1, 1), robot radius 0.1 m, an 8 m x 8 m grid, Fcr 0.003, v_max 0.15 m/s.
    pub(super) fn setup(world: World, sensor: SensorKind) -> Setup {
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
    pub(super) fn post() -> World {
        World::new(vec![Obstacle::fixed(
            Shape::circle(Vec2::new(-0.5, 0.5), 0.15).unwrap(),
        )])
        .unwrap()
    }

    pub(super) fn ideal() -> Setup {
        setup(post(), SensorKind::Ideal { count: 12 })
    }

    pub(super) fn record(s: &Setup, opts: RecordOptions) -> (RunResult, Vec<u8>) {
        let mut rec = Recorder::new(Cursor::new(Vec::new()), s, opts).unwrap();
        let result = run(s, &mut rec).unwrap();
        let bytes = rec.finish().unwrap().into_inner();
        (result, bytes)
    }

    /// The ideal-sensor post run recorded at the default options, its log and its decoded
    /// messages: recorded once and shared by the tests that only read it.
    pub(super) fn ideal_log() -> &'static (RunResult, Vec<u8>, Vec<Msg>) {
        static LOG: std::sync::OnceLock<(RunResult, Vec<u8>, Vec<Msg>)> =
            std::sync::OnceLock::new();
        LOG.get_or_init(|| {
            let (result, bytes) = record(&ideal(), RecordOptions::default());
            let msgs = messages(&bytes);
            (result, bytes, msgs)
        })
    }

    pub(super) struct Msg {
        pub(super) topic: String,
        pub(super) schema: String,
        pub(super) schema_encoding: String,
        pub(super) encoding: String,
        pub(super) log_time: u64,
        pub(super) json: Value,
    }

    /// A protobuf message of Foxglove's schema `schema` as the JSON its fields make
    /// (foxglove's serde: snake_case fields, times `{sec, nsec}`, bytes base64), with the
    /// enums as their integers, as Foxglove's JSON schemas write them.
    pub(super) fn decode(schema: &str, data: &[u8]) -> Value {
        use foxglove::messages::{
            FrameTransform, Grid, LaserScan, Log, PoseInFrame, PosesInFrame, SceneUpdate,
        };
        fn json<M: prost::Message + Default + serde::Serialize>(data: &[u8]) -> Value {
            serde_json::to_value(M::decode(data).unwrap()).unwrap()
        }
        fn numbers(v: &mut Value) {
            use foxglove::messages::{line_primitive, log, packed_element_field};
            match v {
                Value::Object(map) => {
                    for (k, x) in map.iter_mut() {
                        if let Value::String(name) = x {
                            let n = match k.as_str() {
                                "level" => log::Level::from_str_name(name).map(|l| l as i32),
                                "type" => line_primitive::Type::from_str_name(name)
                                    .map(|t| t as i32)
                                    .or_else(|| {
                                        packed_element_field::NumericType::from_str_name(name)
                                            .map(|t| t as i32)
                                    }),
                                _ => None,
                            };
                            if let Some(n) = n {
                                *x = Value::from(n);
                            }
                        } else {
                            numbers(x);
                        }
                    }
                }
                Value::Array(a) => a.iter_mut().for_each(numbers),
                _ => {}
            }
        }
        let mut v = match schema {
            "foxglove.FrameTransform" => json::<FrameTransform>(data),
            "foxglove.PoseInFrame" => json::<PoseInFrame>(data),
            "foxglove.PosesInFrame" => json::<PosesInFrame>(data),
            "foxglove.Grid" => json::<Grid>(data),
            "foxglove.LaserScan" => json::<LaserScan>(data),
            "foxglove.SceneUpdate" => json::<SceneUpdate>(data),
            "foxglove.Log" => json::<Log>(data),
            other => panic!("no decoder for {other}"),
        };
        numbers(&mut v);
        v
    }

    /// Every message, read back with the mcap crate's own reader and decoded from protobuf.
    pub(super) fn messages(bytes: &[u8]) -> Vec<Msg> {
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
                    json: decode(&schema.name, &m.data),
                }
            })
            .collect()
    }

    pub(super) fn on<'a>(msgs: &'a [Msg], topic: &'a str) -> impl Iterator<Item = &'a Msg> + 'a {
        msgs.iter().filter(move |m| m.topic == topic)
    }

    pub(super) fn f(v: &Value) -> f64 {
        v.as_f64().unwrap()
    }

    pub(super) fn ns_of(v: &Value) -> u64 {
        v["sec"].as_u64().unwrap() * 1_000_000_000 + v["nsec"].as_u64().unwrap()
    }

    pub(super) fn yaw_of(q: &Value) -> f64 {
        assert_eq!((f(&q["x"]), f(&q["y"])), (0.0, 0.0));
        2.0 * atan2(f(&q["z"]), f(&q["w"]))
    }

    pub(super) fn decode_base64(text: &str) -> Vec<u8> {
        const BASE64: &[u8; 64] =
            b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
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
                assert_eq!(m.schema_encoding, "protobuf", "{topic}");
                assert_eq!(m.encoding, "protobuf", "{topic}");
            }
        }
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
        assert_eq!(s.topics.len(), TOPICS.len());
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
                ("protobuf", "protobuf")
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
                assert_eq!(s.topics.len(), TOPICS.len());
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
}
