//! Recording a hardware-in-the-loop run to MCAP and reading it back.
// The robot, its configuration and the emulation need the `std` feature (default).
#![cfg(feature = "std")]

mod support;

use std::io::Cursor;

use support::{TARGET, post_world, rig_config, test_config};
use vff_core::Vec2;
use vff_core::sonar::SonarModel;
use vff_hw::record::{RunRecorder, robot_scene};
use vff_hw::robot::{Status, StopReason};
use vff_hw::sim::{Faults, SimRig, build_robot};
use vff_io::record::{
    Compression, RecordOptions, TOPIC_EVENTS, TOPIC_GRID, TOPIC_POSE, TOPIC_SONAR, TOPIC_WORLD,
    TOPICS, summarize,
};

/// The test configuration heading for the target of the post world, and its scene.
fn post_scene() -> (vff_hw::config::Config, Vec2, vff_io::record::RecordScene) {
    let c = test_config();
    let target = Vec2::new(TARGET[0], TARGET[1]);
    let scene = robot_scene(
        &c,
        target,
        post_world().obstacles().to_vec(),
        SonarModel::default().beam_width,
    );
    (c, target, scene)
}

/// A HIL run of the post world recorded into memory (chunks uncompressed, so the JSON
/// text can be searched); the run's status and stats and the log bytes.
fn recorded_run(faults: Faults, t_end: f64) -> (Status, vff_hw::robot::Stats, Vec<u8>) {
    let (c, target, scene) = post_scene();
    let mut rec = RunRecorder::new(
        Cursor::new(Vec::new()),
        scene,
        RecordOptions {
            compression: Compression::None,
            ..RecordOptions::default()
        },
    )
    .unwrap();
    let rig = SimRig::new(rig_config(&c, post_world())).unwrap();
    let mut robot = build_robot(&rig, &c, target).unwrap();
    rig.set_faults(faults).unwrap();
    let mut status = robot.run_until_observed(t_end, &mut rec).unwrap();
    if status == Status::Running {
        robot
            .halt_observed(StopReason::TimeLimit, &mut rec)
            .unwrap();
        status = robot.status();
    }
    let stats = robot.stats();
    assert_eq!(rec.commands(), stats.commands);
    assert_eq!(rec.readings(), stats.readings);
    let bytes = rec.finish().unwrap().into_inner();
    (status, stats, bytes)
}

#[test]
fn a_recorded_run_has_one_pose_per_drive_command() {
    let (status, stats, bytes) = recorded_run(Faults::default(), 60.0);
    assert_eq!(status, Status::Stopped(StopReason::Arrived));
    let log = summarize(&bytes).unwrap();
    assert!(log.complete);
    for (topic, schema) in TOPICS {
        let t = log
            .topic(topic)
            .unwrap_or_else(|| panic!("{topic} missing"));
        assert_eq!(t.schema_name, schema);
    }
    assert!(stats.commands > 100, "{}", stats.commands);
    assert_eq!(log.topic(TOPIC_POSE).unwrap().message_count, stats.commands);
    // Every reading, plus the extrapolated echoes re-published at the end of a cycle.
    assert!(log.topic(TOPIC_SONAR).unwrap().message_count >= stats.readings);
    assert!(log.topic(TOPIC_GRID).unwrap().message_count >= 2);
    assert_eq!(log.topic(TOPIC_WORLD).unwrap().message_count, 1);
    let meta = log.metadata("vff").unwrap();
    assert_eq!(meta.get("srf08.backend").map(String::as_str), Some("i2c"));
    assert_eq!(
        meta.get("sensor.max_range").map(String::as_str),
        Some("6.02")
    );
}

#[test]
fn the_stop_reason_is_an_event() {
    // A dead sensor: the robot halts for sensor faults, and the log says so.
    let faults = Faults {
        dead_sensor: true,
        ..Faults::default()
    };
    let (status, _, bytes) = recorded_run(faults, 20.0);
    assert!(
        matches!(status, Status::Stopped(StopReason::SensorFaults { .. })),
        "{status:?}"
    );
    let log = summarize(&bytes).unwrap();
    // start, 5 sensor faults, the stop, the end without an outcome.
    let events = log.topic(TOPIC_EVENTS).unwrap().message_count;
    assert_eq!(events, 8);
    let text = String::from_utf8_lossy(&bytes);
    assert!(
        text.contains("stop: 5 consecutive sensor faults"),
        "the stop reason is not in the log"
    );
    assert!(text.contains("sensor fault 5/5"));
}

/// An observer that counts what it is shown and cancels the run after `cancel_after` s.
#[derive(Default)]
struct Counter {
    samples: u64,
    readings: u64,
    messages: Vec<(vff_core::sim::Severity, String)>,
    outcomes: Vec<&'static str>,
    cancel_after: Option<f64>,
}

impl vff_core::sim::Observer for Counter {
    fn on_sample(&mut self, _: &vff_core::metrics::Sample, _: &vff_core::navigator::Navigator) {
        self.samples += 1;
    }
    fn on_reading(&mut self, _: &vff_core::sim::ReadingRecord, _: &vff_core::navigator::Navigator) {
        self.readings += 1;
    }
    fn on_message(&mut self, _t: f64, severity: vff_core::sim::Severity, text: &str) {
        self.messages.push((severity, text.to_owned()));
    }
    fn on_outcome(&mut self, outcome: &vff_core::metrics::Outcome) {
        self.outcomes.push(outcome.name());
    }
    fn keep_going(&mut self, t: f64) -> bool {
        self.cancel_after.is_none_or(|limit| t < limit)
    }
}

#[test]
fn one_observer_watches_the_robot_loop_and_the_simulator_alike() {
    let c = test_config();
    let target = Vec2::new(TARGET[0], TARGET[1]);
    // The robot loop against the emulation.
    let rig = SimRig::new(rig_config(&c, post_world())).unwrap();
    let mut robot = build_robot(&rig, &c, target).unwrap();
    let mut seen = Counter::default();
    let status = robot.run_until_observed(60.0, &mut seen).unwrap();
    assert_eq!(status, Status::Stopped(StopReason::Arrived));
    let stats = robot.stats();
    assert_eq!(
        (seen.samples, seen.readings),
        (stats.commands, stats.readings)
    );
    assert_eq!(seen.outcomes, ["reached"]);
    let (severity, text) = seen.messages.last().unwrap();
    assert_eq!(*severity, vff_core::sim::Severity::Info);
    assert!(text.starts_with("stop: arrived"), "{text}");
    // The same observer type on the simulator.
    let mut setup = vff_core::scenario::Scenario::builtin("paper-fig2b")
        .unwrap()
        .unwrap()
        .to_setup()
        .unwrap();
    setup.sim.t_max = 60.0;
    let mut sim_seen = Counter::default();
    let result = vff_core::sim::run(&setup, &mut sim_seen).unwrap();
    assert_eq!(sim_seen.readings as usize, result.readings.len());
    assert_eq!(sim_seen.outcomes, [result.outcome.name()]);
    // An observer that says stop halts the robot as a request, and sees the stop.
    let rig = SimRig::new(rig_config(&c, post_world())).unwrap();
    let mut robot = build_robot(&rig, &c, target).unwrap();
    let mut impatient = Counter {
        cancel_after: Some(1.0),
        ..Counter::default()
    };
    let status = robot.run_until_observed(60.0, &mut impatient).unwrap();
    assert_eq!(status, Status::Stopped(StopReason::Requested));
    assert!(rig.time() < 1.1, "{}", rig.time());
    assert!(
        impatient
            .messages
            .last()
            .is_some_and(|(s, t)| *s == vff_core::sim::Severity::Warning && t.starts_with("stop")),
        "{:?}",
        impatient.messages
    );
    assert!(impatient.outcomes.is_empty());
}

/// A log in memory whose writes wait while its gate is shut, like a stuck SD card.
#[derive(Clone, Default)]
struct Gated {
    log: std::sync::Arc<std::sync::Mutex<Cursor<Vec<u8>>>>,
    shut: std::sync::Arc<(std::sync::Mutex<bool>, std::sync::Condvar)>,
}

impl Gated {
    fn shut(&self, shut: bool) {
        *self.shut.0.lock().unwrap() = shut;
        self.shut.1.notify_all();
    }
}

impl std::io::Write for Gated {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let (lock, cvar) = &*self.shut;
        let mut shut = lock.lock().unwrap();
        while *shut {
            shut = cvar.wait(shut).unwrap();
        }
        self.log.lock().unwrap().write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for Gated {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.log.lock().unwrap().seek(pos)
    }
}

#[test]
fn the_robot_loop_goes_on_while_its_log_is_stuck_and_the_log_counts_the_drops() {
    let (c, target, scene) = post_scene();
    let log = Gated::default();
    let mut rec = RunRecorder::new(
        log.clone(),
        scene,
        RecordOptions {
            drop_when_behind: true,
            chunk_size: 1024,
            compression: Compression::None,
            ..RecordOptions::default()
        },
    )
    .unwrap()
    .with_flush_interval(1.0);
    // Every write waits from here: a loop that waited for its log would stop at the first
    // chunk (with the flush requests every second of loop time on top).
    log.shut(true);
    let rig = SimRig::new(rig_config(&c, post_world())).unwrap();
    let mut robot = build_robot(&rig, &c, target).unwrap();
    let status = robot.run_until_observed(60.0, &mut rec).unwrap();
    assert_eq!(status, Status::Stopped(StopReason::Arrived));
    let stats = robot.stats();
    let dropped = rec.dropped();
    assert!(dropped.samples > 0 && dropped.readings > 0, "{dropped:?}");
    log.shut(false);
    let _ = rec.finish().unwrap();
    let bytes = log.log.lock().unwrap().get_ref().clone();
    let summary = summarize(&bytes).unwrap();
    assert!(summary.complete);
    assert_eq!(
        summary.topic(TOPIC_POSE).unwrap().message_count + dropped.samples,
        stats.commands
    );
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("the log writer fell behind"));
    assert!(
        text.contains("arrived at the target"),
        "the stop is never dropped"
    );
}
