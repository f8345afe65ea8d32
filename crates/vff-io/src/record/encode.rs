//! The back of a `Recorder`: the `Encoder` turns the `Item`s it is handed into the
//! messages of each topic, when they are due, and writes them with the mcap writer; and the
//! channels and the metadata record it starts a log with.

use alloc::borrow::ToOwned;
use alloc::boxed::Box;
use alloc::collections::BTreeMap;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use std::io::{Seek, Write};
use std::sync::OnceLock;

use mcap::records::Metadata;
use mcap::{McapError, WriteOptions, Writer};

use vff_core::math::{Pose2, Vec2, wrap_angle};
use vff_core::metrics::{Outcome, Sample};
use vff_core::readings::Entry;
use vff_core::sim::{ReadingRecord, SensorKind};
use vff_core::vff::Forces;

use foxglove::messages::{LaserScan, Log};

use super::proto::{pose, time};
use super::writer::{copy_error, writer_gone};
use super::{
    Compression, FRAME_ROBOT, FRAME_SONAR, FRAME_WORLD, LOG_FORMAT, LogLevel, MESSAGE_ENCODING,
    METADATA_NAME, METADATA_SCENARIO, RecordError, RecordOptions, RecordScene, SCHEMA_ENCODING,
    TIME_SLACK, TOPIC_VFH, TOPICS, VERSION, VFH_RANGES, no_echo_range, proto,
};

// For the links of the docs.
#[cfg(doc)]
use super::Recorder;

/// The writers of the topics' messages (`encode/messages.rs`).
mod messages;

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
    cone: u16,
    forces: u16,
    world: u16,
    events: u16,
}

impl ChannelIds {
    /// The index in [`TOPICS`] of the topic written on mcap channel `id` ([`TOPICS`]'s
    /// length for [`TOPIC_VFH`]), for the live view's channel of the same topic.
    #[cfg(feature = "live")]
    fn topic_index(&self, id: u16) -> Option<usize> {
        let ids = [
            self.tf,
            self.pose,
            self.path,
            self.grid,
            self.sonar,
            self.cone,
            self.forces,
            self.world,
            self.events,
        ];
        match ids.iter().position(|&c| c == id) {
            Some(i) => Some(i),
            None if self.vfh == Some(id) => Some(ids.len()),
            None => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) struct GridMeta {
    pub(super) width: usize,
    pub(super) cell_size: f64,
    pub(super) origin: Vec2,
}

/// A grid to write: the cells at a time, with the geometry they were taken with.
#[derive(Debug, Clone)]
pub(super) struct GridFrame {
    /// Time of the message, s.
    pub(super) t: f64,
    pub(super) meta: GridMeta,
    pub(super) cells: Vec<u8>,
    /// The log-odds evidence behind the cells, when the grid keeps it (`grid.update =
    /// "bayes"`, `grid.source = "truth"`): written as the second field, `occupancy`.
    pub(super) evidence: Option<GridEvidence>,
}

/// A grid's log-odds evidence, copied with its cells.
#[derive(Debug, Clone)]
pub(super) struct GridEvidence {
    /// The log-odds that each cell is occupied, in the order of [`GridFrame::cells`].
    pub(super) logodds: Vec<f32>,
    /// The prior's log-odds: a cell holding exactly this is unknown.
    pub(super) prior: f32,
}

impl GridEvidence {
    /// The occupancy of a cell with log-odds `l` in ROS's `nav_msgs/OccupancyGrid`
    /// convention: -1 when unknown (`l` is exactly the prior's), else the probability that it
    /// is occupied, `1 / (1 + exp(-l))`, in percent, rounded (0..=100).
    pub(super) fn occupancy(&self, l: f32) -> i8 {
        if l == self.prior {
            return OCCUPANCY_UNKNOWN;
        }
        let p = 1.0 / (1.0 + vff_core::math::exp(-f64::from(l)));
        // NaN (no evidence can be read from it) saturates to 0 in the cast.
        (100.0 * p).round().clamp(0.0, 100.0) as i8
    }
}

/// The `occupancy` of an unknown cell (ROS's convention).
pub(super) const OCCUPANCY_UNKNOWN: i8 = -1;

/// What the front of a [`Recorder`] hands its writer: a copy of everything the log needs
/// from one observer call, so the writer never looks at the navigator.
#[derive(Debug, Clone)]
pub(super) enum Item {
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
pub(super) struct Encoder<W: Write + Seek> {
    writer: Writer<W>,
    ch: ChannelIds,
    pub(super) sequence: u32,
    opts: RecordOptions,
    scene: RecordScene,
    any_moving: bool,
    force_scale: f64,
    /// Reused buffer of an encoded message.
    buf: Vec<u8>,
    path: Vec<Pose2>,
    /// `path` as the `poses` field of `/robot/path`'s protobuf message, kept encoded so that
    /// each path message only encodes its header and the newest pose.
    path_poses: Vec<u8>,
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
    pub(super) error: Option<RecordError>,
    /// The next message is the live view's latched state under this key.
    #[cfg(feature = "live")]
    latch: Option<&'static str>,
}

impl<W: Write + Seek> Encoder<W> {
    /// Start the log in `writer` (see [`Recorder::new`]).
    pub(super) fn new(
        writer: W,
        scene: RecordScene,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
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
            path_poses: Vec::new(),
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
            #[cfg(feature = "live")]
            latch: None,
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
            enc.latch(messages::LATCH_SONAR_TF);
            enc.write_tf(0.0, FRAME_ROBOT, FRAME_SONAR, Pose2::default());
        }
        if let Some(e) = enc.error.take() {
            return Err(e);
        }
        enc.writer.flush()?;
        Ok(enc)
    }

    /// Encode and write one item.
    pub(super) fn apply(&mut self, item: Item) {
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
        let msg = LaserScan {
            timestamp: Some(time(ns)),
            frame_id: FRAME_WORLD.into(),
            pose: Some(pose(h.pose.x, h.pose.y, 0.0, 0.0)),
            start_angle: 0.0,
            end_angle: (n - 1) as f64 * h.sector_width,
            ranges: h
                .masked
                .iter()
                .enumerate()
                .map(|(k, &blocked)| {
                    if chosen == Some(k) {
                        VFH_RANGES[2]
                    } else if blocked {
                        VFH_RANGES[0]
                    } else {
                        VFH_RANGES[1]
                    }
                })
                .collect(),
            intensities: h.primary.iter().map(|&v| f64::from(v)).collect(),
        };
        self.emit_msg(channel, ns, &msg);
    }

    /// See [`Recorder::flush`].
    pub(super) fn flush(&mut self) -> Result<(), RecordError> {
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
        let msg = Log {
            timestamp: Some(time(ns)),
            level: level as i32,
            message: message.to_owned(),
            name: "vff".to_owned(),
            file: String::new(),
            line: 0,
        };
        self.emit_msg(self.ch.events, ns, &msg);
    }

    /// See [`Recorder::finish`]; `grid` is the last grid if it changed after it was written.
    pub(super) fn finish(mut self, grid: Option<&GridFrame>) -> Result<W, RecordError> {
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
        #[cfg(feature = "live")]
        if let Some(live) = &self.opts.live {
            live.time(nanos(t));
        }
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
                self.write_cones(t, &[(0.0, reading.range)]);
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
}

fn register_channels<W: Write + Seek>(w: &mut Writer<W>) -> Result<ChannelIds, McapError> {
    let none = BTreeMap::new();
    let mut ids = [0u16; TOPICS.len()];
    let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
    for (slot, (topic, schema)) in ids.iter_mut().zip(TOPICS) {
        let sid = match schema_ids.get(schema) {
            Some(&id) => id,
            None => {
                let data = proto::schema(schema).map(|s| s.data).unwrap_or_default();
                let id = w.add_schema(schema, SCHEMA_ENCODING, &data)?;
                let _ = schema_ids.insert(schema, id);
                id
            }
        };
        *slot = w.add_channel(sid, topic, MESSAGE_ENCODING, &none)?;
    }
    let [tf, pose, path, grid, sonar, cone, forces, world, events] = ids;
    Ok(ChannelIds {
        laser_schema: schema_ids.get("foxglove.LaserScan").copied().unwrap_or(0),
        vfh: None,
        tf,
        pose,
        path,
        grid,
        sonar,
        cone,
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

/// Whether a topic last written at `last` (s) is due again at `t` (s) for `period` (s).
fn due(last: Option<f64>, t: f64, period: f64) -> bool {
    last.is_none_or(|tw| t - tw >= period - TIME_SLACK)
}

/// Intensity of a fresh reading: 1 with an echo, 0 without.
fn fresh_intensity(r: &ReadingRecord) -> f64 {
    if r.range.is_some() { 1.0 } else { 0.0 }
}

/// `t` seconds as nanoseconds (0 for negative or NaN, saturating above).
pub(super) fn nanos(t: f64) -> u64 {
    if t > 0.0 { (t * 1e9).round() as u64 } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::tests::{
        Msg, f, ideal, ideal_log, messages, on, post, record, setup, yaw_of,
    };
    use crate::record::{TOPIC_EVENTS, TOPIC_SONAR, TOPIC_TF, TOPIC_WORLD, summarize};
    use alloc::vec;
    use vff_core::math::angle_diff;
    use vff_core::world::{Obstacle, Shape, World};

    #[test]
    fn schemas_are_foxglove_s_protobuf_descriptors_named_after_them() {
        let (_, bytes, _) = ideal_log();
        let summary = mcap::Summary::read(bytes).unwrap().unwrap();
        assert_eq!(summary.schemas.len(), 7);
        for s in summary.schemas.values() {
            let theirs = proto::schema(&s.name).unwrap();
            assert_eq!(s.encoding, "protobuf", "{}", s.name);
            assert_eq!(&s.data[..], &theirs.data[..], "{}", s.name);
            // A FileDescriptorSet: field 1 (`file`), length-delimited.
            assert_eq!(s.data.first(), Some(&0x0a), "{}", s.name);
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
}
