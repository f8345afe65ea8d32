//! The robot loop over scripted fakes of the sensor, turret, drive and clock: timing,
//! watchdog, overruns, fault counting, halting.
// The robot, its configuration and the emulation need the `std` feature (default).
#![cfg(feature = "std")]

use core::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::rc::Rc;

use vff_core::Vec2;
use vff_core::grid::GridConfig;
use vff_core::math::Pose2;
use vff_core::navigator::{Navigator, NavigatorConfig};
use vff_hw::robot::{
    Clock, Drive, Event, EventKind, LoopConfig, RangePoll, RangeSensor, Robot, RobotError, Status,
    StopReason, TurretAxis, Watchdog,
};

type Time = Rc<Cell<f64>>;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Fault;

impl core::fmt::Display for Fault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Fault")
    }
}

impl vff_hw::fault::HardwareError for Fault {
    fn fault_kind(&self) -> vff_hw::fault::FaultKind {
        vff_hw::fault::FaultKind::I2c(embedded_hal::i2c::ErrorKind::Bus)
    }
}

/// A sensor whose rangings take `actual` s, answering from a script (default: no echo).
struct FakeSensor {
    time: Time,
    nominal: f64,
    actual: f64,
    busy_until: Option<f64>,
    script: VecDeque<Result<Option<f64>, Fault>>,
    starts: Rc<Cell<u32>>,
    /// Polls that fail (as a busy SRF-08's address NACK does on a Pi) while it ranges.
    busy_errors: bool,
}

impl RangeSensor for FakeSensor {
    type Error = Fault;
    fn start(&mut self) -> Result<(), Fault> {
        self.starts.set(self.starts.get() + 1);
        if let Some(Err(_)) = self.script.front() {
            let _ = self.script.pop_front();
            return Err(Fault);
        }
        self.busy_until = Some(self.time.get() + self.actual);
        Ok(())
    }
    fn poll(&mut self) -> Result<RangePoll, Fault> {
        match self.busy_until {
            Some(t) if self.time.get() + 1e-12 >= t => {
                self.busy_until = None;
                Ok(RangePoll::Done(
                    self.script.pop_front().unwrap_or(Ok(None)).unwrap_or(None),
                ))
            }
            Some(_) if self.busy_errors => Err(Fault),
            Some(_) => Ok(RangePoll::Busy),
            None => Err(Fault),
        }
    }
    fn nominal_ranging_time(&self) -> f64 {
        self.nominal
    }
    fn range_limit(&self) -> f64 {
        6.0
    }
}

/// A turret stepping 4096 steps a turn.
#[derive(Default)]
struct FakeTurret {
    steps: i64,
    target: i64,
    releases: Rc<Cell<u32>>,
}

const STEP: f64 = core::f64::consts::TAU / 4096.0;

impl TurretAxis for FakeTurret {
    type Error = Fault;
    fn aim(&mut self, angle: f64) {
        self.target = (angle / STEP).round() as i64;
    }
    fn advance(&mut self) -> Result<bool, Fault> {
        self.steps += (self.target - self.steps).signum();
        Ok(self.steps == self.target)
    }
    fn is_at_target(&self) -> bool {
        self.steps == self.target
    }
    fn bearing(&self) -> f64 {
        self.steps as f64 * STEP
    }
    fn step_rate(&self) -> f64 {
        800.0
    }
    fn settle_time(&self) -> f64 {
        0.02
    }
    fn move_time(&self, angle: f64) -> f64 {
        let n = ((angle / STEP).round() as i64 - self.steps).abs();
        if n == 0 { 0.0 } else { n as f64 / 800.0 + 0.02 }
    }
    fn release(&mut self) -> Result<(), Fault> {
        self.releases.set(self.releases.get() + 1);
        Ok(())
    }
}

/// A drive that stands still and records what it was told.
#[derive(Default)]
struct DriveLog {
    commands: Vec<(f64, f64)>,
    ticks: u32,
    stops: u32,
    /// The time handed to each tick, s.
    dts: Vec<f64>,
}

struct FakeDrive {
    time: Time,
    log: Rc<RefCell<DriveLog>>,
    fail_tick_at: Option<u32>,
    fail_stops: u32,
    stall_at_tick: Option<(u32, f64)>,
}

impl Drive for FakeDrive {
    type Error = Fault;
    fn set_velocity(&mut self, v: f64, omega: f64) -> Result<(), Fault> {
        self.log.borrow_mut().commands.push((v, omega));
        Ok(())
    }
    fn tick(&mut self, dt: f64) -> Result<(), Fault> {
        let n = {
            let mut l = self.log.borrow_mut();
            l.ticks += 1;
            l.dts.push(dt);
            l.ticks
        };
        if let Some((k, stall)) = self.stall_at_tick
            && k == n
        {
            self.time.set(self.time.get() + stall);
        }
        if self.fail_tick_at == Some(n) {
            Err(Fault)
        } else {
            Ok(())
        }
    }
    fn pose(&self) -> Pose2 {
        Pose2::new(0.0, 0.0, 0.0)
    }
    fn stop(&mut self) -> Result<(), Fault> {
        self.log.borrow_mut().stops += 1;
        if self.fail_stops > 0 {
            self.fail_stops -= 1;
            return Err(Fault);
        }
        Ok(())
    }
}

struct FakeClock(Time);

impl Clock for FakeClock {
    fn now(&self) -> f64 {
        self.0.get()
    }
    fn sleep_until(&mut self, deadline: f64) {
        if deadline > self.0.get() {
            self.0.set(deadline);
        }
    }
}

#[derive(Default)]
struct WatchdogLog {
    ready: u32,
    alive: Vec<f64>,
    stopping: u32,
}

struct FakeWatchdog(Rc<RefCell<WatchdogLog>>, Time);

impl Watchdog for FakeWatchdog {
    fn ready(&mut self) {
        self.0.borrow_mut().ready += 1;
    }
    fn keep_alive(&mut self) {
        self.0.borrow_mut().alive.push(self.1.get());
    }
    fn stopping(&mut self) {
        self.0.borrow_mut().stopping += 1;
    }
}

struct Rig {
    time: Time,
    drive: Rc<RefCell<DriveLog>>,
    starts: Rc<Cell<u32>>,
    turret_releases: Rc<Cell<u32>>,
    events: Rc<RefCell<Vec<Event>>>,
}

type TestRobot = Robot<FakeSensor, FakeTurret, FakeDrive, FakeClock>;

fn navigator(target: Vec2) -> Navigator {
    let config = NavigatorConfig {
        grid: GridConfig {
            width: 60,
            height: 60,
            origin: Vec2::new(-3.0, -3.0),
            ..GridConfig::default()
        },
        ..NavigatorConfig::default()
    };
    Navigator::new(config, Pose2::default(), target).unwrap()
}

fn robot_with(
    target: Vec2,
    script: Vec<Result<Option<f64>, Fault>>,
    config: LoopConfig,
    tweak: impl FnOnce(&mut FakeDrive),
) -> (TestRobot, Rig) {
    robot_with_sensor(target, script, config, tweak, |_| {})
}

fn robot_with_sensor(
    target: Vec2,
    script: Vec<Result<Option<f64>, Fault>>,
    config: LoopConfig,
    tweak: impl FnOnce(&mut FakeDrive),
    tweak_sensor: impl FnOnce(&mut FakeSensor),
) -> (TestRobot, Rig) {
    let time: Time = Rc::new(Cell::new(100.0));
    let drive_log = Rc::new(RefCell::new(DriveLog::default()));
    let starts = Rc::new(Cell::new(0));
    let releases = Rc::new(Cell::new(0));
    let events = Rc::new(RefCell::new(Vec::new()));
    let sensor = FakeSensor {
        time: time.clone(),
        nominal: 0.036,
        actual: 0.0365,
        busy_until: None,
        script: script.into(),
        starts: starts.clone(),
        busy_errors: false,
    };
    let mut sensor = sensor;
    tweak_sensor(&mut sensor);
    let turret = FakeTurret {
        releases: releases.clone(),
        ..FakeTurret::default()
    };
    let mut drive = FakeDrive {
        time: time.clone(),
        log: drive_log.clone(),
        fail_tick_at: None,
        fail_stops: 0,
        stall_at_tick: None,
    };
    tweak(&mut drive);
    let sink = events.clone();
    let robot = Robot::new(
        navigator(target),
        sensor,
        turret,
        drive,
        FakeClock(time.clone()),
        config,
    )
    .unwrap()
    .with_log(move |e: &Event| sink.borrow_mut().push(e.clone()));
    (
        robot,
        Rig {
            time,
            drive: drive_log,
            starts,
            turret_releases: releases,
            events,
        },
    )
}

fn robot(script: Vec<Result<Option<f64>, Fault>>) -> (TestRobot, Rig) {
    robot_with(Vec2::new(2.0, 0.0), script, LoopConfig::default(), |_| {})
}

fn readings(rig: &Rig) -> Vec<(f64, f64)> {
    rig.events
        .borrow()
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Reading { angle, .. } => Some((e.time, angle)),
            _ => None,
        })
        .collect()
}

#[test]
fn the_drive_waits_for_the_first_full_scan() {
    let (mut r, rig) = robot(vec![]);
    let _ = r.run_until(100.0 + 20.0).unwrap();
    let n = readings(&rig);
    let first_scan_done = n[9].0;
    let cmds = &rig.drive.borrow().commands;
    // Commands every 50 ms from t0; STOP until the 10th reading is in, then forward.
    let k = ((first_scan_done - 100.0) / 0.05).ceil() as usize;
    assert!(cmds[..k].iter().all(|&(v, w)| v == 0.0 && w == 0.0));
    assert!(cmds[k].0 > 0.0, "{:?}", &cmds[k - 1..k + 2]);
    assert_eq!(r.stats().readings as usize, n.len());
}

#[test]
fn readings_are_taken_when_the_ranging_is_read() {
    let (mut r, rig) = robot(vec![]);
    let first = r.navigator().next_angle();
    let _ = r.run_until(100.0 + 3.0).unwrap();
    let n = readings(&rig);
    // The first reading: the turret starts at 0 and turns to the scan's first angle (-144
    // deg: 1638 steps) at 800 steps/s on 1 ms ticks, settles 20 ms, then a 36.5 ms ranging
    // is polled from its 36 ms nominal end every 1 ms: read on the first tick after 36.5 ms.
    let steps = (first.abs() / STEP).round();
    let expected = steps / 800.0 + 0.02 + 0.037;
    assert!(
        (n[0].0 - 100.0 - expected).abs() < 0.003,
        "{} vs {expected}",
        n[0].0 - 100.0
    );
    assert!((n[0].1 - first).abs() <= STEP, "{} vs {first}", n[0].1);
    // Later readings are 36 deg apart: 410 steps, 20 ms, 37 ms.
    let gap = n[1].0 - n[0].0;
    assert!(
        (gap - (410.0 / 800.0 + 0.02 + 0.037)).abs() < 0.003,
        "{gap}"
    );
}

#[test]
fn the_watchdog_is_fed_while_healthy_and_told_of_the_stop() {
    let log = Rc::new(RefCell::new(WatchdogLog::default()));
    let (r, rig) = robot(vec![]);
    let mut r = r.with_watchdog(FakeWatchdog(log.clone(), rig.time.clone()));
    let _ = r.run_until(100.0 + 3.5).unwrap();
    r.halt(StopReason::Requested).unwrap();
    let l = log.borrow();
    assert_eq!((l.ready, l.stopping), (1, 1));
    assert_eq!(l.alive.len(), 4, "{:?}", l.alive); // 0, 1, 2, 3 s
    assert_eq!(r.stats().watchdog_pings, 4);
}

#[test]
fn an_overrun_is_counted_logged_and_skipped() {
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], LoopConfig::default(), |d| {
        d.stall_at_tick = Some((500, 0.0035));
    });
    let _ = r.run_until(101.0).unwrap();
    let s = r.stats();
    assert_eq!(s.overruns, 1);
    assert!((s.max_lateness - 0.0025).abs() < 1e-9, "{}", s.max_lateness);
    let lines: Vec<String> = rig
        .events
        .borrow()
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Overrun { .. }))
        .map(ToString::to_string)
        .collect();
    assert_eq!(lines.len(), 1);
    assert!(
        lines[0].contains("tick 2.500 ms late (1 overruns so far)"),
        "{lines:?}"
    );
    // The three missed ticks are skipped: 1000 deadlines in the second, 997 ticks run.
    assert_eq!(s.ticks, 997);
}

#[test]
fn faults_below_the_limit_are_retried_and_a_good_reading_resets_the_count() {
    let mut script = vec![Err(Fault); 4];
    script.push(Ok(None));
    script.extend(vec![Err(Fault); 4]);
    let (mut r, rig) = robot(script);
    let status = r.run_until(100.0 + 5.0).unwrap();
    assert_eq!(status, Status::Running);
    assert_eq!(r.stats().sensor_faults, 8);
    assert!(rig.starts.get() >= 9);
    let faults: Vec<u32> = rig
        .events
        .borrow()
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::SensorFault { consecutive, .. } => Some(consecutive),
            _ => None,
        })
        .collect();
    assert_eq!(faults, [1, 2, 3, 4, 1, 2, 3, 4]);
}

#[test]
fn the_fault_limit_halts() {
    let (mut r, rig) = robot(vec![Err(Fault); 10]);
    let status = r.run_until(100.0 + 5.0).unwrap();
    assert_eq!(
        status,
        Status::Stopped(StopReason::SensorFaults { count: 5 })
    );
    assert_eq!(rig.drive.borrow().stops, 1);
    assert_eq!(rig.turret_releases.get(), 1);
}

#[test]
fn a_drive_error_halts_and_releases() {
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], LoopConfig::default(), |d| {
        d.fail_tick_at = Some(42);
    });
    let err = r.run_until(101.0).unwrap_err();
    assert_eq!(err, RobotError::Drive(Fault));
    assert_eq!(r.status(), Status::Stopped(StopReason::DriveFault));
    assert_eq!(rig.drive.borrow().stops, 1);
    assert_eq!(rig.turret_releases.get(), 1);
    let last = rig.events.borrow().last().unwrap().to_string();
    assert!(
        last.contains("stop: drive motor error") && last.contains("de-energised"),
        "{last}"
    );
}

#[test]
fn a_failed_release_is_retried_then_reported() {
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], LoopConfig::default(), |d| {
        d.fail_stops = 1;
    });
    let _ = r.run_until(100.5).unwrap();
    // One failure: the retry succeeds.
    r.halt(StopReason::Requested).unwrap();
    assert_eq!(rig.drive.borrow().stops, 2);
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], LoopConfig::default(), |d| {
        d.fail_stops = 2;
    });
    let _ = r.run_until(100.5).unwrap();
    assert_eq!(r.halt(StopReason::Requested), Err(RobotError::Drive(Fault)));
    assert_eq!(
        rig.turret_releases.get(),
        1,
        "the turret is released all the same"
    );
    let events = rig.events.borrow();
    assert!(
        events
            .iter()
            .any(|e| matches!(e.kind, EventKind::ReleaseFailed { .. }))
    );
    let last = events.last().unwrap().to_string();
    assert!(
        last.contains("WARNING: motors may still be energised"),
        "{last}"
    );
}

#[test]
fn a_halted_robot_stays_halted_and_touches_no_hardware() {
    let (mut r, rig) = robot(vec![]);
    let _ = r.run_until(100.5).unwrap();
    r.halt(StopReason::Requested).unwrap();
    r.halt(StopReason::TimeLimit).unwrap();
    let (ticks, stops) = (rig.drive.borrow().ticks, rig.drive.borrow().stops);
    for _ in 0..10 {
        assert_eq!(r.step().unwrap(), Status::Stopped(StopReason::Requested));
    }
    assert_eq!(
        r.run_until(200.0).unwrap(),
        Status::Stopped(StopReason::Requested)
    );
    assert_eq!(
        (rig.drive.borrow().ticks, rig.drive.borrow().stops),
        (ticks, stops)
    );
    drop(r);
    assert_eq!(rig.drive.borrow().stops, stops, "no second stop on drop");
}

#[test]
fn arrival_halts_the_robot() {
    // The target 5 cm away: arrived at the first command after the first scan.
    let (mut r, rig) = robot_with(Vec2::new(0.05, 0.0), vec![], LoopConfig::default(), |_| {});
    let status = r.run_until(100.0 + 20.0).unwrap();
    assert_eq!(status, Status::Stopped(StopReason::Arrived));
    assert!(r.navigator().arrived());
    assert_eq!(rig.drive.borrow().stops, 1);
    assert!(rig.drive.borrow().commands.iter().all(|&(v, _)| v == 0.0));
}

#[test]
fn an_unstarted_robot_touches_nothing_when_dropped() {
    let (r, rig) = robot(vec![]);
    drop(r);
    assert_eq!(rig.drive.borrow().stops, 0);
    assert_eq!(rig.turret_releases.get(), 0);
}

#[test]
fn loop_parameters_are_validated_by_key() {
    let bad = |c: LoopConfig| c.validate().unwrap_err().name;
    let d = LoopConfig::default();
    assert_eq!(
        bad(LoopConfig {
            tick_period: 0.0,
            ..d
        }),
        "loop.tick_period"
    );
    assert_eq!(
        bad(LoopConfig {
            control_period: 0.0005,
            ..d
        }),
        "loop.control_period"
    );
    assert_eq!(
        bad(LoopConfig {
            poll_interval: f64::NAN,
            ..d
        }),
        "loop.poll_interval"
    );
    assert_eq!(
        bad(LoopConfig {
            ranging_margin: -1.0,
            ..d
        }),
        "loop.ranging_margin"
    );
    assert_eq!(
        bad(LoopConfig {
            dead_man_timeout: 0.0,
            ..d
        }),
        "loop.dead_man_timeout"
    );
    assert_eq!(
        bad(LoopConfig {
            max_sensor_faults: 0,
            ..d
        }),
        "loop.max_sensor_faults"
    );
    assert!(d.validate().is_ok());
}

#[test]
fn bus_errors_while_ranging_are_busy_until_the_deadline() {
    // A busy SRF-08 does not acknowledge its address; on a Pi that is EREMOTEIO, which the
    // HAL reports as a plain bus error. Like the kernel's srf08 driver, the loop takes any
    // error before the ranging's deadline as "not ready": no fault, and the readings come.
    let (mut r, rig) = robot_with_sensor(
        Vec2::new(2.0, 0.0),
        vec![],
        LoopConfig::default(),
        |_| {},
        |s| s.busy_errors = true,
    );
    let _ = r.run_until(100.0 + 5.0).unwrap();
    assert_eq!(r.stats().sensor_faults, 0, "{:?}", r.stats());
    assert!(readings(&rig).len() >= 5, "{}", readings(&rig).len());
    assert!(r.stats().busy_errors > 0);
}

#[test]
fn bus_errors_past_the_deadline_are_a_fault_naming_the_last_error() {
    // Rangings that never end and polls that always fail: each ranging is one fault, at
    // its deadline (nominal time + ranging_margin), not one fault per failed poll.
    let (mut r, rig) = robot_with_sensor(
        Vec2::new(2.0, 0.0),
        vec![],
        LoopConfig::default(),
        |_| {},
        |s| {
            s.busy_errors = true;
            s.actual = 1e9;
        },
    );
    let status = r.run_until(100.0 + 10.0).unwrap();
    assert_eq!(
        status,
        Status::Stopped(StopReason::SensorFaults { count: 5 })
    );
    let events = rig.events.borrow();
    let faults: Vec<(f64, String)> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::SensorFault { error, .. } => Some((e.time, error.to_string())),
            _ => None,
        })
        .collect();
    assert_eq!(faults.len(), 5);
    assert!(
        faults[0].1.contains("did not finish") && faults[0].1.contains("Fault"),
        "{faults:?}"
    );
    // The event carries the fault as a value: a timeout whose last poll failed on the bus.
    let first = events
        .iter()
        .find_map(|e| match &e.kind {
            EventKind::SensorFault { error, .. } => Some(error.clone()),
            _ => None,
        })
        .unwrap();
    assert_eq!(first.kind(), vff_hw::fault::FaultKind::Timeout);
    let vff_hw::robot::SensorFault::Timeout {
        after,
        last_poll: Some(poll),
    } = first
    else {
        panic!("expected a timeout with the last poll's error: {first:?}");
    };
    assert!((after - (0.036 + 0.05)).abs() < 1e-9, "{after}");
    assert_eq!(
        poll.kind,
        vff_hw::fault::FaultKind::I2c(embedded_hal::i2c::ErrorKind::Bus)
    );
    // Start at the turret's arrival, fault 36 + 50 ms later; then retries 20 ms apart.
    let gap = faults[1].0 - faults[0].0;
    assert!((gap - (0.02 + 0.036 + 0.05)).abs() < 0.003, "{gap}");
}

#[test]
fn a_tick_later_than_the_bound_halts_with_the_reason() {
    // A 50 ms hold-up of the loop's thread (default bound 20 ms): halt before the drive
    // is handed the time, log how late the tick was.
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], LoopConfig::default(), |d| {
        d.stall_at_tick = Some((500, 0.05));
    });
    let status = r.run_until(101.0).unwrap();
    let Status::Stopped(StopReason::LoopStalled { late, limit }) = status else {
        panic!("{status:?}");
    };
    // The hold-up comes inside tick 500; the next tick starts on the next 1 ms boundary
    // after it: 49 ms past its period.
    assert!(
        (late - 0.049).abs() < 1e-6 && limit == 0.02,
        "{late} {limit}"
    );
    let l = rig.drive.borrow();
    assert_eq!(l.stops, 1);
    assert!(l.dts.iter().all(|&dt| dt <= 0.002 + 1e-12), "{:?}", l.dts);
    let last = rig.events.borrow().last().unwrap().to_string();
    assert!(
        last.contains("loop stalled: a tick 49.0 ms late (allowed 20.0 ms)"),
        "{last}"
    );
}

#[test]
fn a_late_tick_within_the_bound_hands_the_drive_at_most_two_ticks() {
    // 15 ms late, under the bound: the loop carries on, but the drive gets two ticks' time,
    // never the 16 ms that passed (no burst of missed steps).
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], LoopConfig::default(), |d| {
        d.stall_at_tick = Some((500, 0.015));
    });
    assert_eq!(r.run_until(101.0).unwrap(), Status::Running);
    let l = rig.drive.borrow();
    let max = l.dts.iter().copied().fold(0.0, f64::max);
    assert!((max - 0.002).abs() < 1e-9, "{max}");
}

#[test]
fn a_stale_drive_command_is_never_replayed() {
    // With a lax stall bound, a 0.7 s hold-up: the command given before it is older than
    // loop.command_timeout (0.5 s) and is zeroed before the drive moves again.
    let config = LoopConfig {
        max_tick_lateness: 5.0,
        ..LoopConfig::default()
    };
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], config, |d| {
        d.stall_at_tick = Some((12_000, 0.7));
    });
    let _ = r.run_until(100.0 + 13.5).unwrap();
    let l = rig.drive.borrow();
    let moving = l.commands.iter().rposition(|c| c.0 > 0.0).unwrap();
    assert!(moving > 100, "driving before the stall");
    let zeroed = l
        .commands
        .iter()
        .enumerate()
        .skip(200)
        .find(|(_, c)| **c == (0.0, 0.0));
    assert!(zeroed.is_some(), "the stale command was not zeroed");
    let expired = rig
        .events
        .borrow()
        .iter()
        .filter(|e| matches!(e.kind, EventKind::CommandExpired { .. }))
        .count();
    assert_eq!(expired, 1);
}

#[test]
fn the_tick_period_and_stall_bound_are_bounded() {
    let bad = |c: LoopConfig| c.validate().unwrap_err();
    let d = LoopConfig::default();
    // Issue 10: a 1 ns tick is a loop of a billion ticks a second.
    let e = bad(LoopConfig {
        tick_period: 1e-9,
        ..d
    });
    assert_eq!(e.name, "loop.tick_period");
    assert!(e.allowed.contains("0.0001"), "{e}");
    assert_eq!(
        bad(LoopConfig {
            max_tick_lateness: 0.0,
            ..d
        })
        .name,
        "loop.max_tick_lateness"
    );
    assert_eq!(
        bad(LoopConfig {
            command_timeout: f64::NAN,
            ..d
        })
        .name,
        "loop.command_timeout"
    );
}

#[test]
fn pings_are_spaced_by_the_ping_interval() {
    // Every start fails: retries come retry_delay (20 ms) apart, but never sooner than the
    // ping interval after the previous ping.
    let config = LoopConfig {
        ping_interval: 0.065,
        max_sensor_faults: 50,
        ..LoopConfig::default()
    };
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![Err(Fault); 20], config, |_| {});
    let _ = r.run_until(100.0 + 4.0).unwrap();
    let times: Vec<f64> = rig
        .events
        .borrow()
        .iter()
        .filter(|e| matches!(e.kind, EventKind::SensorFault { .. }))
        .map(|e| e.time)
        .collect();
    assert!(times.len() >= 10, "{times:?}");
    for w in times.windows(2) {
        assert!((w[1] - w[0] - 0.065).abs() < 1.5e-3, "{times:?}");
    }
}

#[test]
fn tick_lateness_is_the_wake_up_after_the_deadline_slept_for() {
    let (mut r, rig) = robot_with(Vec2::new(2.0, 0.0), vec![], LoopConfig::default(), |_| {});
    assert_eq!(r.step().unwrap(), Status::Running);
    assert_eq!(r.tick_lateness(), 0.0, "the first tick");
    // The clock woke the loop exactly on its deadline.
    assert_eq!(r.step().unwrap(), Status::Running);
    assert_eq!(r.tick_lateness(), 0.0);
    // A wake-up 0.3 ms after the deadline (as a busy kernel gives): that tick is 0.3 ms
    // late, and the next deadline stays on the 1 ms grid.
    let deadline = rig.time.get();
    rig.time.set(deadline + 3e-4);
    assert_eq!(r.step().unwrap(), Status::Running);
    assert!(
        (r.tick_lateness() - 3e-4).abs() < 1e-12,
        "{}",
        r.tick_lateness()
    );
    assert!((rig.time.get() - (deadline + 1e-3)).abs() < 1e-12);
    assert_eq!(r.step().unwrap(), Status::Running);
    assert_eq!(r.tick_lateness(), 0.0);
}
