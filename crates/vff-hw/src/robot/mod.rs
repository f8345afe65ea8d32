//! The robot loop: the [`Navigator`] driven over traits for the range sensor, the turret,
//! the drive and the clock, with the safety rules of a robot that moves.
//!
//! # The loop
//!
//! [`Robot::step`] is one tick of a fixed-period loop (`loop.tick_period`, 1 ms by
//! default) on absolute deadlines `t0 + k * tick_period`. Each tick, in this order:
//!
//! 1. the shutdown flag is checked (SIGINT / SIGTERM in the binary);
//! 2. the drive advances by the time since the previous tick, at most two tick periods
//!    ([`Drive::tick`]): it takes the wheel steps due at the commanded rates and updates
//!    the odometry. A late tick never hands it the whole hold-up, so it never fires the
//!    missed steps back to back; a tick more than `loop.max_tick_lateness` late halts the
//!    robot instead ([`StopReason::LoopStalled`]), and a command older than
//!    `loop.command_timeout` is zeroed first ([`EventKind::CommandExpired`]);
//! 3. the sensor state machine moves on: the turret steps toward
//!    [`Navigator::next_angle`] at its step rate, waits its settle time, a ranging is
//!    started (no sooner than `ping_interval` after the previous one), and from its nominal end on the sensor is polled (never blocking) until the
//!    result is in; the reading goes to [`Navigator::on_reading`] with the odometry pose
//!    and the time of the tick at which it was read, the turret's actual angle, and the
//!    next angle is aimed at;
//! 4. on every control deadline (`t0 + j * loop.control_period`) the drive is commanded
//!    with [`Navigator::command`] at the odometry pose: ranging (65 ms) overlaps driving;
//! 5. the dead-man timer and the watchdog are served;
//! 6. the loop sleeps until the next tick's deadline ([`Clock::sleep_until`]); a tick that
//!    starts after its deadline has passed is an *overrun*, counted in [`Stats::overruns`]
//!    and logged (at most once a second); the missed deadlines are skipped, not caught up.
//!
//! The navigator does the thinking (schedule, reading table, grid, VFF, controller); the loop
//! re-implements none of it. The navigator commands [`Command::STOP`] until its first full
//! scan is complete and latches a stop on arrival, where the loop halts.
//!
//! # Safety
//!
//! The robot *halts* (drive stopped, both wheel motors and the turret motor de-energised,
//! the [`StopReason`] logged) on:
//! - any drive or turret error, or a reading the navigator rejects ([`RobotError`]);
//! - the shutdown flag ([`StopReason::Shutdown`]);
//! - stale sensor data: no reading within `loop.dead_man_timeout` beyond the expected
//!   duration of the reading in progress (turret move, settling and nominal ranging)
//!   ([`StopReason::SensorStale`]);
//! - `loop.max_sensor_faults` consecutive sensor faults: bus errors and NACKs of the
//!   command that starts a ranging, rangings that do not finish within
//!   `loop.ranging_margin` of their nominal time ([`StopReason::SensorFaults`]). A poll
//!   that fails on the bus before that deadline is not a fault: a ranging SRF-08 does not
//!   acknowledge its address, and a Raspberry Pi reports that as a plain bus error, so
//!   (like the kernel's own `srf08` driver) the loop takes it as "still ranging" and
//!   counts it in [`Stats::busy_errors`]; the fault at the deadline names the last one;
//! - a stuck sensor: `loop.stuck_limit` identical echoes in a row at different bearings
//!   ([`StopReason::SensorStuck`]);
//! - a tick more than `loop.max_tick_lateness` (20 ms) late ([`StopReason::LoopStalled`]);
//! - arrival ([`StopReason::Arrived`]) or a caller's [`Robot::halt`].
//!
//! A sensor fault below the limit is logged and the ranging retried after
//! `loop.retry_delay`; the robot keeps driving on what it knows. A halted robot stays
//! halted: later [`Robot::step`] calls return the same [`Status::Stopped`] and touch no
//! hardware. Dropping a robot that was not halted stops and releases the motors too.
//!
//! Times are seconds on the [`Clock`]'s monotonic time line; angles radians, robot frame,
//! counter-clockwise, 0 = forward; distances metres.

use core::fmt;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::boxed::Box;
use std::string::{String, ToString};
use std::sync::Arc;
use std::time::Instant;
use std::vec::Vec;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;
use embedded_hal::i2c::I2c;
use vff_core::ParamError;
use vff_core::control::Command;
use vff_core::error::{non_negative, positive};
use vff_core::math::wrap_angle;
use vff_core::math::{Pose2, Vec2, angle_diff};
use vff_core::metrics::{Outcome, Sample};
use vff_core::navigator::{Navigator, Reading};
use vff_core::sim::{Observer, ReadingRecord, Severity};

use crate::drive::{self, DiffDrive};
use crate::fault::{FaultKind, HardwareError};
use crate::srf08::{self, Srf08, Unit};
use crate::stepper::{self, CoilOutputs, Direction, StepDir, Stepper, Uln2003};
use crate::turret::Turret;

mod events;
mod hardware;

pub use events::*;
pub use hardware::*;

// ---------------------------------------------------------------------------------------
// The loop
// ---------------------------------------------------------------------------------------

/// Where the sensor's cycle is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not started yet.
    Idle,
    /// The turret turns toward the aim; `moved` once it has taken a step.
    Aiming { moved: bool },
    /// Waiting until `until` before (re)starting a ranging.
    Settling { until: f64 },
    /// A ranging runs: poll at `next_poll`; a fault if still busy at `deadline`.
    Ranging { next_poll: f64, deadline: f64 },
}

/// Detects a sensor that repeats the same echo whatever it looks at.
#[derive(Debug, Clone, Copy, Default)]
struct StuckDetector {
    range: Option<f64>,
    count: u32,
    first_angle: f64,
    turned: bool,
}

impl StuckDetector {
    /// Feed a reading; the number of identical echoes in a row at different bearings.
    fn feed(&mut self, angle: f64, range: Option<f64>) -> u32 {
        match (range, self.range) {
            (Some(r), Some(prev)) if r == prev => {
                self.count += 1;
                if angle_diff(self.first_angle, angle).abs() > 1e-3 {
                    self.turned = true;
                }
            }
            _ => {
                self.range = range;
                self.count = u32::from(range.is_some());
                self.first_angle = angle;
                self.turned = false;
            }
        }
        if self.turned { self.count } else { 0 }
    }
}

/// Slack for comparing loop times with deadlines, s.
const TIME_EPS: f64 = 1e-9;
/// Largest number of turret steps carried into a tick (limits bursts after an overrun).
const MAX_TURRET_BURST: f64 = 2.0;
/// Least interval between two overrun log entries, s.
const OVERRUN_LOG_INTERVAL: f64 = 1.0;

/// The type of the structured log sink.
pub type LogSink = Box<dyn FnMut(&Event)>;

/// The robot: a [`Navigator`] driving a sensor, a turret and a drive on a clock. See the
/// [module docs](self).
pub struct Robot<S, T, D, C>
where
    S: RangeSensor,
    T: TurretAxis,
    D: Drive,
    C: Clock,
{
    nav: Navigator,
    sensor: S,
    turret: T,
    drive: D,
    clock: C,
    cfg: LoopConfig,
    shutdown: Option<Arc<AtomicBool>>,
    watchdog: Option<Box<dyn Watchdog>>,
    log: Option<LogSink>,
    /// Whether [`Robot::emit`] keeps events for an observer (inside the `*_observed` calls).
    collecting: bool,
    /// The events of the current observed call, handed over at its end.
    pending: Vec<Event>,
    phase: Phase,
    t0: f64,
    tick_index: u64,
    last_tick: f64,
    control_index: u64,
    next_control: f64,
    turret_credit: f64,
    consecutive_faults: u32,
    last_poll_error: Option<Fault>,
    last_reading: f64,
    stale_deadline: f64,
    stuck: StuckDetector,
    last_watchdog: f64,
    last_overrun_log: f64,
    stats: Stats,
    stopped: Option<StopReason>,
    command: Command,
    last_command_at: f64,
    last_ping: f64,
    /// The deadline of the next tick, s.
    next_deadline: f64,
    /// How late the latest tick started, s.
    lateness: f64,
}

impl<S, T, D, C> fmt::Debug for Robot<S, T, D, C>
where
    S: RangeSensor,
    T: TurretAxis,
    D: Drive,
    C: Clock,
{
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Robot")
            .field("phase", &self.phase)
            .field("stats", &self.stats)
            .field("stopped", &self.stopped)
            .field("command", &self.command)
            .finish_non_exhaustive()
    }
}

impl<S, T, D, C> Robot<S, T, D, C>
where
    S: RangeSensor,
    T: TurretAxis,
    D: Drive,
    C: Clock,
{
    /// A robot around `navigator` (built for the drive's start pose and the target) with
    /// the given hardware and loop parameters (validated). Nothing moves until the first
    /// [`Robot::step`].
    pub fn new(
        navigator: Navigator,
        sensor: S,
        turret: T,
        drive: D,
        clock: C,
        config: LoopConfig,
    ) -> Result<Self, ParamError> {
        config.validate()?;
        Ok(Self {
            nav: navigator,
            sensor,
            turret,
            drive,
            clock,
            cfg: config,
            shutdown: None,
            watchdog: None,
            log: None,
            collecting: false,
            pending: Vec::new(),
            phase: Phase::Idle,
            t0: 0.0,
            tick_index: 0,
            last_tick: 0.0,
            control_index: 0,
            next_control: 0.0,
            turret_credit: 0.0,
            consecutive_faults: 0,
            last_poll_error: None,
            last_reading: 0.0,
            stale_deadline: f64::INFINITY,
            stuck: StuckDetector::default(),
            last_watchdog: f64::NEG_INFINITY,
            last_overrun_log: f64::NEG_INFINITY,
            stats: Stats::default(),
            stopped: None,
            command: Command::STOP,
            last_command_at: 0.0,
            last_ping: f64::NEG_INFINITY,
            next_deadline: 0.0,
            lateness: 0.0,
        })
    }

    /// Halt with [`StopReason::Shutdown`] once `flag` is set (e.g. by a signal handler).
    pub fn with_shutdown_flag(mut self, flag: Arc<AtomicBool>) -> Self {
        self.shutdown = Some(flag);
        self
    }

    /// Send watchdog notifications to `watchdog`.
    pub fn with_watchdog(mut self, watchdog: impl Watchdog + 'static) -> Self {
        self.watchdog = Some(Box::new(watchdog));
        self
    }

    /// Send every [`Event`] to `sink`.
    pub fn with_log(mut self, sink: impl FnMut(&Event) + 'static) -> Self {
        self.log = Some(Box::new(sink));
        self
    }

    /// The navigator.
    pub fn navigator(&self) -> &Navigator {
        &self.nav
    }

    /// The range sensor.
    pub fn sensor(&self) -> &S {
        &self.sensor
    }

    /// The turret.
    pub fn turret(&self) -> &T {
        &self.turret
    }

    /// The turret, mutably (e.g. to restore its position after a restart). Nothing checks
    /// what is done to it.
    pub fn turret_mut(&mut self) -> &mut T {
        &mut self.turret
    }

    /// The drive.
    pub fn drive(&self) -> &D {
        &self.drive
    }

    /// The clock.
    pub fn clock(&self) -> &C {
        &self.clock
    }

    /// The loop parameters.
    pub fn config(&self) -> &LoopConfig {
        &self.cfg
    }

    /// The counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The last drive command given.
    pub fn last_command(&self) -> Command {
        self.command
    }

    /// How late the latest tick started after its deadline, s (0 for the first tick and
    /// for one on time): the wake-up latency of the loop's sleep plus whatever held the
    /// thread up, what cyclictest measures for a bare timer loop. `vff-robot
    /// --report-jitter` collects it tick by tick ([`crate::jitter::TickJitter`]).
    pub fn tick_lateness(&self) -> f64 {
        self.lateness
    }

    /// Running, or why it stopped.
    pub fn status(&self) -> Status {
        match self.stopped {
            Some(r) => Status::Stopped(r),
            None => Status::Running,
        }
    }

    /// Run ticks until the robot halts or the clock reaches `t_end` (s); returns the status
    /// then. At `t_end` the robot is still running: call [`Robot::halt`] to stop it.
    pub fn run_until(&mut self, t_end: f64) -> Result<Status, RobotFault<T, D>> {
        loop {
            if let Some(r) = self.stopped {
                return Ok(Status::Stopped(r));
            }
            if self.tick_index > 0 && self.clock.now() >= t_end {
                return Ok(Status::Running);
            }
            let _ = self.step()?;
        }
    }

    /// One tick of the loop (see the [module docs](self)), then sleep until the next
    /// deadline. Returns the status after the tick; an error has halted the robot.
    pub fn step(&mut self) -> Result<Status, RobotFault<T, D>> {
        if let Some(r) = self.stopped {
            return Ok(Status::Stopped(r));
        }
        let now = self.clock.now();
        if self.tick_index == 0 {
            self.begin(now);
            self.lateness = 0.0;
        } else {
            self.lateness = (now - self.next_deadline).max(0.0);
        }
        if self
            .shutdown
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
        {
            return self.stop_with(now, StopReason::Shutdown);
        }
        let gap = (now - self.last_tick).max(0.0);
        let late = gap - self.cfg.tick_period;
        if late > self.cfg.max_tick_lateness {
            let limit = self.cfg.max_tick_lateness;
            return self.stop_with(now, StopReason::LoopStalled { late, limit });
        }
        self.last_tick = now;
        // However late the tick, the drive gets at most two ticks' time: the steps missed
        // meanwhile are dropped, not fired back to back (the motor could not make them, and
        // the odometry would count them).
        let dt = gap.min(MAX_DRIVE_TICKS * self.cfg.tick_period);
        if self.command != Command::STOP && now - self.last_command_at > self.cfg.command_timeout {
            let age = now - self.last_command_at;
            self.command = Command::STOP;
            if let Err(e) = self.drive.set_velocity(0.0, 0.0) {
                return self.fail_drive(now, e);
            }
            self.emit(now, EventKind::CommandExpired { age });
        }
        if let Err(e) = self.drive.tick(dt) {
            return self.fail_drive(now, e);
        }
        if let Some(reason) = self.sense(now, dt)? {
            return self.stop_with(now, reason);
        }
        if now + TIME_EPS >= self.next_control
            && let Some(reason) = self.control(now)?
        {
            return self.stop_with(now, reason);
        }
        if now > self.stale_deadline {
            let age = now - self.last_reading;
            let limit = self.stale_deadline - self.last_reading;
            return self.stop_with(now, StopReason::SensorStale { age, limit });
        }
        if let Some(w) = self.watchdog.as_mut()
            && now - self.last_watchdog >= self.cfg.watchdog_interval
        {
            w.keep_alive();
            self.last_watchdog = now;
            self.stats.watchdog_pings += 1;
        }
        self.stats.ticks += 1;
        self.sleep_to_next_tick();
        Ok(Status::Running)
    }

    /// Halt now for `reason`: stop the drive and de-energise all motors (both are tried
    /// even if one fails). Does nothing if already halted.
    pub fn halt(&mut self, reason: StopReason) -> Result<(), RobotFault<T, D>> {
        if self.stopped.is_some() {
            return Ok(());
        }
        let now = self.clock.now();
        self.stop_with(now, reason).map(|_| ())
    }

    fn emit(&mut self, time: f64, kind: EventKind) {
        if self.log.is_none() && !self.collecting {
            return;
        }
        let event = Event { time, kind };
        if let Some(log) = self.log.as_mut() {
            log(&event);
        }
        if self.collecting {
            self.pending.push(event);
        }
    }

    /// Run `f` on the robot collecting its events, then hand them to `observer` with the
    /// navigator's state after `f` (see [`Event::deliver`]).
    fn observed<R>(&mut self, observer: &mut dyn Observer, f: impl FnOnce(&mut Self) -> R) -> R {
        self.collecting = true;
        let result = f(self);
        self.collecting = false;
        let mut events = core::mem::take(&mut self.pending);
        for e in &events {
            e.deliver(&self.nav, observer);
        }
        events.clear();
        self.pending = events;
        result
    }

    /// [`Robot::step`] with `observer` hooked in, as the simulator's [`vff_core::sim::run`]
    /// takes one: it sees the tick's drive command as a sample, its reading, its faults and
    /// the stop ([`Event::deliver`]). When the observer's `keep_going` says no, the robot
    /// halts with [`StopReason::Requested`] instead of ticking.
    pub fn step_observed(
        &mut self,
        observer: &mut dyn Observer,
    ) -> Result<Status, RobotFault<T, D>> {
        if self.stopped.is_none() && !observer.keep_going(self.clock.now()) {
            return self
                .halt_observed(StopReason::Requested, observer)
                .map(|()| self.status());
        }
        self.observed(observer, Self::step)
    }

    /// [`Robot::run_until`] with `observer` hooked in (see [`Robot::step_observed`]).
    pub fn run_until_observed(
        &mut self,
        t_end: f64,
        observer: &mut dyn Observer,
    ) -> Result<Status, RobotFault<T, D>> {
        loop {
            if let Some(r) = self.stopped {
                return Ok(Status::Stopped(r));
            }
            if self.tick_index > 0 && self.clock.now() >= t_end {
                return Ok(Status::Running);
            }
            let _ = self.step_observed(observer)?;
        }
    }

    /// [`Robot::halt`] with `observer` hooked in: it sees the stop.
    pub fn halt_observed(
        &mut self,
        reason: StopReason,
        observer: &mut dyn Observer,
    ) -> Result<(), RobotFault<T, D>> {
        self.observed(observer, |r| r.halt(reason))
    }

    fn begin(&mut self, now: f64) {
        self.t0 = now;
        self.last_tick = now;
        self.last_command_at = now;
        self.next_control = now;
        self.last_reading = now;
        let pose = self.drive.pose();
        let target = self.nav.target();
        self.emit(now, EventKind::Started { pose, target });
        if let Some(w) = self.watchdog.as_mut() {
            w.ready();
        }
        self.aim(now);
    }

    /// Point the turret at the navigator's next angle and arm the dead-man timer for the
    /// reading to come.
    fn aim(&mut self, now: f64) {
        let angle = self.nav.next_angle();
        let expected = self.turret.move_time(angle) + self.sensor.nominal_ranging_time();
        self.stale_deadline = now + expected + self.cfg.dead_man_timeout;
        self.turret.aim(angle);
        self.turret_credit = 0.0;
        self.phase = Phase::Aiming { moved: false };
    }

    /// Advance the sensor's state machine; `Some(reason)` to halt.
    fn sense(&mut self, now: f64, dt: f64) -> Result<Option<StopReason>, RobotFault<T, D>> {
        if let Phase::Aiming { moved } = self.phase {
            let mut moved = moved;
            if !self.turret.is_at_target() {
                self.turret_credit =
                    (self.turret_credit + self.turret.step_rate() * dt).min(MAX_TURRET_BURST);
                while self.turret_credit >= 1.0 && !self.turret.is_at_target() {
                    if let Err(e) = self.turret.advance() {
                        return self.fail_turret(now, e).map(|_| None);
                    }
                    moved = true;
                    self.turret_credit -= 1.0;
                }
            }
            if self.turret.is_at_target() {
                let settle = if moved {
                    self.turret.settle_time()
                } else {
                    0.0
                };
                self.phase = Phase::Settling {
                    until: now + settle,
                };
            } else {
                self.phase = Phase::Aiming { moved };
            }
        }
        if let Phase::Settling { until } = self.phase
            && now + TIME_EPS >= until
            && now + TIME_EPS >= self.last_ping + self.cfg.ping_interval
        {
            self.last_ping = now;
            if !self.cfg.hold_turret
                && let Err(e) = self.turret.release()
            {
                return self.fail_turret(now, e).map(|_| None);
            }
            match self.sensor.start() {
                Ok(()) => {
                    self.last_poll_error = None;
                    let nominal = self.sensor.nominal_ranging_time();
                    self.phase = Phase::Ranging {
                        next_poll: now + nominal,
                        deadline: now + nominal + self.cfg.ranging_margin,
                    };
                }
                Err(e) => return Ok(self.sensor_fault(now, SensorFault::Start(Fault::of(&e)))),
            }
            return Ok(None);
        }
        if let Phase::Ranging {
            next_poll,
            deadline,
        } = self.phase
            && now + TIME_EPS >= next_poll
        {
            // Like the kernel's srf08 driver: any error while polling is "not ready" until
            // the deadline (a ranging SRF-08 does not acknowledge its address, and a Pi
            // reports that as a plain bus error); only then is it a fault.
            let busy = match self.sensor.poll() {
                Ok(RangePoll::Done(range)) => {
                    self.last_poll_error = None;
                    return self.reading(now, range);
                }
                Ok(RangePoll::Busy) => true,
                Err(e) => {
                    self.stats.busy_errors += 1;
                    self.last_poll_error = Some(Fault::of(&e));
                    false
                }
            };
            if now + TIME_EPS >= deadline {
                let fault = SensorFault::Timeout {
                    after: self.sensor.nominal_ranging_time() + self.cfg.ranging_margin,
                    last_poll: self.last_poll_error.take().filter(|_| !busy),
                };
                return Ok(self.sensor_fault(now, fault));
            }
            self.phase = Phase::Ranging {
                next_poll: now + self.cfg.poll_interval,
                deadline,
            };
        }
        Ok(None)
    }

    /// A finished ranging: to the navigator, then aim at the next angle.
    fn reading(
        &mut self,
        now: f64,
        range: Option<f64>,
    ) -> Result<Option<StopReason>, RobotFault<T, D>> {
        let pose = self.drive.pose();
        let angle = self.turret.bearing();
        // A range beyond the sensor's limit is no echo as far as the navigator knows.
        let range = range.filter(|r| r.is_finite() && *r <= self.sensor.range_limit());
        if let Err(e) = self.nav.on_reading(Reading {
            pose,
            time: now,
            angle,
            range,
        }) {
            self.emit(
                now,
                EventKind::Error {
                    error: LoopError::Navigator(e),
                },
            );
            let _ = self.stop_with(now, StopReason::NavigatorFault);
            return Err(RobotError::Navigator(e));
        }
        self.stats.readings += 1;
        self.consecutive_faults = 0;
        self.last_reading = now;
        self.emit(now, EventKind::Reading { pose, angle, range });
        let same = self.stuck.feed(angle, range);
        if self.cfg.stuck_limit > 0
            && same >= self.cfg.stuck_limit
            && let Some(range) = range
        {
            return Ok(Some(StopReason::SensorStuck { range, count: same }));
        }
        self.aim(now);
        Ok(None)
    }

    /// Count a sensor fault; `Some(reason)` once the limit is reached, else retry later.
    fn sensor_fault(&mut self, now: f64, error: SensorFault) -> Option<StopReason> {
        self.consecutive_faults += 1;
        self.stats.sensor_faults += 1;
        let (consecutive, limit) = (self.consecutive_faults, self.cfg.max_sensor_faults);
        self.emit(
            now,
            EventKind::SensorFault {
                consecutive,
                limit,
                error,
            },
        );
        if consecutive >= limit {
            return Some(StopReason::SensorFaults { count: consecutive });
        }
        self.phase = Phase::Settling {
            until: now + self.cfg.retry_delay,
        };
        None
    }

    /// A control update; `Some(reason)` to halt.
    fn control(&mut self, now: f64) -> Result<Option<StopReason>, RobotFault<T, D>> {
        let pose = self.drive.pose();
        let command = self.nav.command(pose, now);
        self.control_index += 1;
        self.next_control = self.t0 + self.control_index as f64 * self.cfg.control_period;
        if self.next_control <= now + TIME_EPS {
            // Deadlines missed in an overrun are skipped, not caught up.
            self.control_index = ((now - self.t0) / self.cfg.control_period).floor() as u64 + 1;
            self.next_control = self.t0 + self.control_index as f64 * self.cfg.control_period;
        }
        if self.nav.arrived() {
            return Ok(Some(StopReason::Arrived));
        }
        if let Err(e) = self.drive.set_velocity(command.v, command.omega) {
            return self.fail_drive(now, e).map(|_| None);
        }
        self.command = command;
        self.last_command_at = now;
        self.stats.commands += 1;
        self.emit(now, EventKind::Command { pose, command });
        Ok(None)
    }

    fn sleep_to_next_tick(&mut self) {
        self.tick_index += 1;
        let mut deadline = self.t0 + self.tick_index as f64 * self.cfg.tick_period;
        let after = self.clock.now();
        if after > deadline + TIME_EPS {
            let late = after - deadline;
            self.stats.overruns += 1;
            self.stats.max_lateness = self.stats.max_lateness.max(late);
            if after - self.last_overrun_log >= OVERRUN_LOG_INTERVAL {
                self.last_overrun_log = after;
                let total = self.stats.overruns;
                self.emit(after, EventKind::Overrun { late, total });
            }
            self.tick_index = ((after - self.t0) / self.cfg.tick_period).floor() as u64 + 1;
            deadline = self.t0 + self.tick_index as f64 * self.cfg.tick_period;
        }
        self.next_deadline = deadline;
        self.clock.sleep_until(deadline);
    }

    /// Stop and release everything, log why; the error of a failed release if any.
    fn release_all(&mut self, now: f64) -> (bool, Option<RobotFault<T, D>>) {
        let mut first = None;
        let mut released = true;
        // One retry each: a transient pin error must not leave a motor energised.
        let drive = self.drive.stop().or_else(|_| self.drive.stop());
        if let Err(e) = drive {
            released = false;
            self.emit(
                now,
                EventKind::ReleaseFailed {
                    motor: MotorGroup::Drive,
                    error: Fault::of(&e),
                },
            );
            first = Some(RobotError::Drive(e));
        }
        let turret = self.turret.release().or_else(|_| self.turret.release());
        if let Err(e) = turret {
            released = false;
            self.emit(
                now,
                EventKind::ReleaseFailed {
                    motor: MotorGroup::Turret,
                    error: Fault::of(&e),
                },
            );
            if first.is_none() {
                first = Some(RobotError::Turret(e));
            }
        }
        (released, first)
    }

    fn stop_with(&mut self, now: f64, reason: StopReason) -> Result<Status, RobotFault<T, D>> {
        if let Some(r) = self.stopped {
            return Ok(Status::Stopped(r));
        }
        self.stopped = Some(reason);
        self.command = Command::STOP;
        let (released, err) = self.release_all(now);
        if let Some(w) = self.watchdog.as_mut() {
            w.stopping();
        }
        let pose = self.drive.pose();
        self.emit(
            now,
            EventKind::Stopped {
                reason,
                pose,
                released,
            },
        );
        match err {
            Some(e) => Err(e),
            None => Ok(Status::Stopped(reason)),
        }
    }

    fn fail_drive(&mut self, now: f64, e: D::Error) -> Result<Status, RobotFault<T, D>> {
        self.emit(
            now,
            EventKind::Error {
                error: LoopError::Drive(Fault::of(&e)),
            },
        );
        let _ = self.stop_with(now, StopReason::DriveFault);
        Err(RobotError::Drive(e))
    }

    fn fail_turret(&mut self, now: f64, e: T::Error) -> Result<Status, RobotFault<T, D>> {
        self.emit(
            now,
            EventKind::Error {
                error: LoopError::Turret(Fault::of(&e)),
            },
        );
        let _ = self.stop_with(now, StopReason::TurretFault);
        Err(RobotError::Turret(e))
    }
}

impl<S, T, D, C> Drop for Robot<S, T, D, C>
where
    S: RangeSensor,
    T: TurretAxis,
    D: Drive,
    C: Clock,
{
    /// A robot dropped while running (an early return, a panic unwinding) still stops and
    /// de-energises its motors.
    fn drop(&mut self) {
        if self.stopped.is_none() && self.tick_index > 0 {
            let now = self.clock.now();
            let _ = self.stop_with(now, StopReason::Requested);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stuck_detector_counts_identical_echoes_at_different_bearings() {
        let mut d = StuckDetector::default();
        assert_eq!(d.feed(0.0, Some(1.0)), 0);
        assert_eq!(d.feed(0.0, Some(1.0)), 0, "same bearing: not evidence");
        assert_eq!(d.feed(0.5, Some(1.0)), 3);
        assert_eq!(d.feed(1.0, Some(1.0)), 4);
        assert_eq!(d.feed(1.5, Some(1.01)), 0, "a different echo resets");
        assert_eq!(d.feed(2.0, None), 0);
        assert_eq!(d.feed(2.5, None), 0, "no echo never counts");
    }

    #[test]
    fn stop_reasons_read_as_log_lines() {
        let e = Event {
            time: 12.3456,
            kind: EventKind::Stopped {
                reason: StopReason::SensorFaults { count: 5 },
                pose: Pose2::new(1.0, 2.0, 0.5),
                released: true,
            },
        };
        assert_eq!(
            e.to_string(),
            "[   12.346 s] stop: 5 consecutive sensor faults; at (1.000, 2.000, 0.500 rad); \
             motors stopped and de-energised"
        );
        assert!(e.is_notable());
        assert!(StopReason::Arrived.is_success());
        assert!(!StopReason::Shutdown.is_success());
    }

    #[test]
    fn the_std_clock_sleeps_to_an_absolute_deadline() {
        let mut c = StdClock::new();
        let t0 = c.now();
        c.sleep_until(t0 + 0.002);
        assert!(c.now() >= t0 + 0.002);
        let t1 = c.now();
        c.sleep_until(t1 - 1.0);
        c.sleep_until(f64::NAN);
        assert!(c.now() - t1 < 0.5, "past deadlines return at once");
    }
}
