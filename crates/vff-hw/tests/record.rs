//! Recording a hardware-in-the-loop run to MCAP and reading it back.

mod support;

use core::cell::RefCell;
use std::io::Cursor;
use std::rc::Rc;

use support::{TARGET, post_world, rig_config, test_config};
use vff_core::Vec2;
use vff_core::navigator::Navigator;
use vff_core::sonar::SonarModel;
use vff_hw::record::{RunRecorder, robot_scene};
use vff_hw::robot::{Event, Status, StopReason};
use vff_hw::sim::{Faults, SimRig, build_robot};
use vff_io::record::{
    Compression, RecordOptions, TOPIC_EVENTS, TOPIC_GRID, TOPIC_POSE, TOPIC_SONAR, TOPIC_WORLD,
    TOPICS, summarize,
};

type Shared = Rc<RefCell<Option<RunRecorder<Cursor<Vec<u8>>>>>>;

/// A HIL run of the post world recorded into memory (chunks uncompressed, so the JSON
/// text can be searched); the run's status and stats and the log bytes.
fn recorded_run(faults: Faults, t_end: f64) -> (Status, vff_hw::robot::Stats, Vec<u8>) {
    let c = test_config();
    let target = Vec2::new(TARGET[0], TARGET[1]);
    let scene = robot_scene(
        &c,
        target,
        post_world().obstacles().to_vec(),
        SonarModel::default().beam_width,
    );
    let rec: Shared = Rc::new(RefCell::new(Some(
        RunRecorder::new(
            Cursor::new(Vec::new()),
            scene,
            RecordOptions {
                compression: Compression::None,
                ..RecordOptions::default()
            },
        )
        .unwrap(),
    )));
    let sink = rec.clone();
    let rig = SimRig::new(rig_config(&c, post_world())).unwrap();
    let mut robot =
        build_robot(&rig, &c, target)
            .unwrap()
            .with_observer(move |e: &Event, nav: &Navigator| {
                if let Some(r) = sink.borrow_mut().as_mut() {
                    r.on_event(e, nav);
                }
            });
    rig.set_faults(faults).unwrap();
    let mut status = robot.run_until(t_end).unwrap();
    if status == Status::Running {
        robot.halt(StopReason::TimeLimit).unwrap();
        status = robot.status();
    }
    let stats = robot.stats();
    let r = rec.borrow_mut().take().unwrap();
    assert_eq!(r.commands(), stats.commands);
    let bytes = r.finish().unwrap().into_inner();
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
