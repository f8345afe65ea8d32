//! The robot's run as an MCAP log that Foxglove opens: vff-io's [`Recorder`] as the robot
//! loop's [`Observer`], the way the simulator takes it.
//!
//! The topics are the simulator's ([`vff_io::record::TOPICS`]):
//! - `/robot/pose` and `/tf` (`world -> robot`) at every drive command, with the
//!   **odometry** pose: the pose the robot believes and builds its grid on (in
//!   hardware-in-the-loop runs the emulation's true pose differs from it by the missed
//!   steps; it is not in the log);
//! - `/sonar` and `/tf` (`robot -> sonar`, the turret angle) at every reading;
//! - `/grid`, `/forces`, `/robot/path` as the simulator writes them;
//! - `/world`: the scene at the start. On hardware there are no known obstacles, only the
//!   target and the robot; in `--sim` the scenario's world;
//! - `/events`: the start, every sensor fault, loop overrun, error, failed motor release
//!   and the stop with its reason.
//!
//! A robot may be killed; the log is flushed (its chunk closed) every
//! [`RunRecorder::flush_interval`] seconds of loop time, so a killed run loses at most that
//! (and what the writer thread had not yet written). The loop does not wait for the flush:
//! it only asks the recorder's writer thread for it
//! ([`Recorder::request_flush`](vff_io::record::Recorder::request_flush)).
//!
//! On hardware the loop should not wait for its log either: give the recorder
//! [`RecordOptions::drop_when_behind`](vff_io::record::RecordOptions::drop_when_behind)
//! (`vff-robot` does, except in `--sim`, where the loop runs on simulated time and waiting
//! costs nothing real), and when the writer thread falls behind (a slow SD card), the samples
//! and readings it has no room for are dropped and counted ([`RunRecorder::dropped`]), and a
//! warning in `/events` says how many.
//!
//! ```no_run
//! # fn demo(config: &vff_hw::Config, mut robot: vff_hw::sim::SimRobot) -> Result<(), Box<dyn std::error::Error>> {
//! use vff_io::record::RecordOptions;
//! use vff_hw::record::{RunRecorder, robot_scene};
//! let scene = robot_scene(config, vff_core::Vec2::new(-1.0, 1.0), Vec::new(), 0.96);
//! let mut rec = RunRecorder::create("run.mcap", scene, RecordOptions::default())?;
//! let _ = robot.run_until_observed(60.0, &mut rec)?;
//! rec.finish()?;
//! # Ok(()) }
//! ```

use std::borrow::ToOwned;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

use vff_core::Vec2;
use vff_core::metrics::{Outcome, Sample};
use vff_core::navigator::Navigator;
use vff_core::sim::{Observer, ReadingRecord, SensorKind, Severity};
use vff_core::world::Obstacle;
use vff_io::record::{Dropped, LogLevel, RecordError, RecordOptions, RecordScene, Recorder};

use crate::config::{Config, SensorBackend};

/// Default interval between flushes of the log, s of loop time.
pub const DEFAULT_FLUSH_INTERVAL: f64 = 5.0;

/// The scene of a robot run: the configured robot heading for `target` (m) among
/// `obstacles` (none on hardware; the simulated world in `--sim`), with a sonar beam
/// `beam_width` rad wide. The metadata names the sensor backend and the main settings.
pub fn robot_scene(
    config: &Config,
    target: Vec2,
    obstacles: Vec<Obstacle>,
    beam_width: f64,
) -> RecordScene {
    let mut info = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        let _ = info.insert(k.to_owned(), v);
    };
    put("sensor.kind", "rotating".to_owned());
    put(
        "srf08.backend",
        match config.srf08.backend {
            SensorBackend::I2c => "i2c",
            SensorBackend::Iio => "iio",
        }
        .to_owned(),
    );
    put("srf08.max_gain", config.srf08.max_gain.to_string());
    put(
        "loop.control_period",
        config.looping.control_period.to_string(),
    );
    put("loop.tick_period", config.looping.tick_period.to_string());
    put(
        "drive.wheel_radius",
        config.drive.config.wheel_radius.to_string(),
    );
    put(
        "drive.track_width",
        config.drive.config.track_width.to_string(),
    );
    put(
        "turret.steps_per_turn",
        config.turret.config.steps_per_turn.to_string(),
    );
    RecordScene {
        obstacles,
        start: config.robot.start,
        target,
        goal_tolerance: config.navigator.controller.goal_tolerance,
        robot_radius: config.robot.radius,
        sensor: SensorKind::Rotating,
        beam_width,
        max_range: config.srf08.effective_max_range(),
        fct: config.navigator.vff.fct,
        info,
    }
}

/// Records a robot run: the [`Observer`] of
/// [`Robot::run_until_observed`](crate::robot::Robot::run_until_observed) (and its
/// `step_observed` / `halt_observed`), then [`RunRecorder::finish`]. It is the simulator's
/// [`Recorder`], counting what it records and flushing the log every
/// [`RunRecorder::flush_interval`] s of loop time.
pub struct RunRecorder<W: Write + Seek> {
    recorder: Recorder<W>,
    flush_interval: f64,
    last_flush: f64,
    commands: u64,
    readings: u64,
}

impl<W: Write + Seek> core::fmt::Debug for RunRecorder<W> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RunRecorder")
            .field("recorder", &self.recorder)
            .field("commands", &self.commands)
            .field("readings", &self.readings)
            .finish_non_exhaustive()
    }
}

impl RunRecorder<BufWriter<File>> {
    /// Create (or truncate) the log at `path`; everything that can fail before the run does
    /// fail here, with the path in the error ([`RecordError::Create`]).
    pub fn create(
        path: impl AsRef<Path>,
        scene: RecordScene,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        Recorder::create(path, scene, options).map(Self::wrap)
    }
}

impl<W: Write + Seek + Send + 'static> RunRecorder<W> {
    /// Record into `writer`.
    pub fn new(writer: W, scene: RecordScene, options: RecordOptions) -> Result<Self, RecordError> {
        Recorder::new(writer, scene, options).map(Self::wrap)
    }

    fn wrap(recorder: Recorder<W>) -> Self {
        Self {
            recorder,
            flush_interval: DEFAULT_FLUSH_INTERVAL,
            last_flush: 0.0,
            commands: 0,
            readings: 0,
        }
    }

    /// Flush every `seconds` of loop time (> 0; default [`DEFAULT_FLUSH_INTERVAL`]).
    /// Anything else keeps the current interval.
    pub fn with_flush_interval(mut self, seconds: f64) -> Self {
        if seconds.is_finite() && seconds > 0.0 {
            self.flush_interval = seconds;
        }
        self
    }

    /// The interval between flushes, s of loop time.
    pub fn flush_interval(&self) -> f64 {
        self.flush_interval
    }

    /// Drive commands recorded (one `/robot/pose` message each).
    pub fn commands(&self) -> u64 {
        self.commands
    }

    /// Readings recorded (one `/sonar` message each, plus extrapolated re-publications).
    pub fn readings(&self) -> u64 {
        self.readings
    }

    /// What the log left out because its writer thread had fallen behind (the log's
    /// `/events` say it too).
    pub fn dropped(&self) -> Dropped {
        self.recorder.dropped()
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u32 {
        self.recorder.message_count()
    }

    /// The first write error met so far (recording stopped there; the robot goes on).
    pub fn error(&self) -> Option<&RecordError> {
        self.recorder.error()
    }

    /// Ask the writer thread for a flush when `flush_interval` has passed since the last.
    fn maybe_flush(&mut self, t: f64) {
        if t - self.last_flush >= self.flush_interval {
            self.last_flush = t;
            // A failed flush is kept as the recorder's error and reported by `finish`.
            self.recorder.request_flush();
        }
    }

    /// Record an outcome the loop cannot know of, e.g. a collision in a simulated world.
    pub fn record_outcome(&mut self, outcome: &Outcome) {
        self.recorder.record_outcome(outcome);
    }

    /// Add an `/events` message at loop time `t` (s).
    pub fn log_message(&mut self, t: f64, level: LogLevel, message: &str) {
        self.recorder.log(t, level, message);
    }

    /// Write the final grid and path, the summary and the index; the first write error of
    /// the run, if any.
    pub fn finish(self) -> Result<W, RecordError> {
        self.recorder.finish()
    }
}

impl<W: Write + Seek + Send + 'static> Observer for RunRecorder<W> {
    fn on_sample(&mut self, sample: &Sample, nav: &Navigator) {
        self.recorder.record_sample(sample, nav);
        self.commands += 1;
        self.maybe_flush(sample.t);
    }

    fn on_reading(&mut self, reading: &ReadingRecord, nav: &Navigator) {
        self.recorder.record_reading(reading, nav);
        self.readings += 1;
        self.maybe_flush(reading.t);
    }

    fn on_message(&mut self, t: f64, severity: Severity, text: &str) {
        self.recorder.log(t, LogLevel::from(severity), text);
        self.maybe_flush(t);
    }

    fn on_outcome(&mut self, outcome: &Outcome) {
        self.recorder.record_outcome(outcome);
    }
}
