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
use std::format;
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
use crate::srf08::{self, Srf08, Unit};
use crate::stepper::{self, CoilOutputs, Direction, StepDir, Stepper, Uln2003};
use crate::turret::Turret;

// ---------------------------------------------------------------------------------------
// The hardware traits
// ---------------------------------------------------------------------------------------

/// What a non-blocking poll of a ranging found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangePoll {
    /// Still ranging.
    Busy,
    /// Finished: the first echo in metres, or `None` for no echo.
    Done(Option<f64>),
}

/// A range sensor that ranges on request and is polled for the result, so the loop keeps
/// driving while it pings.
pub trait RangeSensor {
    /// The sensor's error.
    type Error: fmt::Debug;

    /// Start one ranging; returns at once.
    fn start(&mut self) -> Result<(), Self::Error>;

    /// Whether the ranging has finished and, if so, its result. Never blocks.
    fn poll(&mut self) -> Result<RangePoll, Self::Error>;

    /// How long a ranging takes at the current settings, s.
    fn nominal_ranging_time(&self) -> f64;

    /// The farthest echo the sensor reports at the current settings, m.
    fn range_limit(&self) -> f64;
}

/// A sonar turret: points the sensor at a robot-frame angle, one step at a time.
pub trait TurretAxis {
    /// The turret's error.
    type Error: fmt::Debug;

    /// Aim at direction `angle` (rad, robot frame) without moving.
    fn aim(&mut self, angle: f64);

    /// Take one step toward the aim; returns whether the turret is there afterwards.
    fn advance(&mut self) -> Result<bool, Self::Error>;

    /// Whether the turret points where it was aimed.
    fn is_at_target(&self) -> bool;

    /// The direction the sensor points now, rad, robot frame, in `(-pi, pi]`.
    fn bearing(&self) -> f64;

    /// Steps per second of a turret move.
    fn step_rate(&self) -> f64;

    /// Time to wait after a move before ranging, s.
    fn settle_time(&self) -> f64;

    /// Time a move from the present angle to direction `angle` takes, settling included,
    /// s (0 if no step is needed).
    fn move_time(&self, angle: f64) -> f64;

    /// De-energise the turret motor.
    fn release(&mut self) -> Result<(), Self::Error>;
}

/// A drive that takes `(v, omega)` commands and counts its own motion (odometry).
pub trait Drive {
    /// The drive's error.
    type Error: fmt::Debug;

    /// Command forward speed `v` (m/s) and turn rate `omega` (rad/s).
    fn set_velocity(&mut self, v: f64, omega: f64) -> Result<(), Self::Error>;

    /// Advance by `dt` seconds at the commanded rates (take the steps due).
    fn tick(&mut self, dt: f64) -> Result<(), Self::Error>;

    /// The pose estimate, m and rad (world frame).
    fn pose(&self) -> Pose2;

    /// Stop at once and de-energise the motors.
    fn stop(&mut self) -> Result<(), Self::Error>;
}

/// A monotonic clock the loop reads and sleeps on.
pub trait Clock {
    /// The time now, s, on a monotonic time line (any origin).
    fn now(&self) -> f64;

    /// Sleep until time `deadline` (s, same time line); returns at once if it has passed.
    fn sleep_until(&mut self, deadline: f64);
}

/// A systemd-style watchdog: `ready` once the loop runs, `keep_alive` regularly while it is
/// healthy, `stopping` when it halts. All but `keep_alive` default to nothing.
pub trait Watchdog {
    /// The loop has started.
    fn ready(&mut self) {}

    /// The loop is alive and healthy (sent every `loop.watchdog_interval`).
    fn keep_alive(&mut self);

    /// The loop is halting.
    fn stopping(&mut self) {}
}

/// The real time of the machine: [`Instant`] from construction, slept on with
/// [`std::thread::sleep`] against absolute deadlines (no drift).
#[derive(Debug, Clone, Copy)]
pub struct StdClock {
    origin: Instant,
}

impl StdClock {
    /// A clock whose time 0 is now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for StdClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for StdClock {
    fn now(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }

    fn sleep_until(&mut self, deadline: f64) {
        let Ok(offset) = Duration::try_from_secs_f64(deadline) else {
            return;
        };
        let Some(wake) = self.origin.checked_add(offset) else {
            return;
        };
        let now = Instant::now();
        if wake > now {
            std::thread::sleep(wake - now);
        }
    }
}

// ---------------------------------------------------------------------------------------
// The traits over this crate's drivers
// ---------------------------------------------------------------------------------------

impl<I2C> RangeSensor for Srf08<I2C>
where
    I2C: I2c,
{
    type Error = srf08::Error<I2C::Error>;

    /// A centimetre ranging (command 0x51).
    fn start(&mut self) -> Result<(), Self::Error> {
        self.start_ranging(Unit::Centimetres)
    }

    /// Register 0 (0xFF or a NACK: busy), then the first echo; a first echo that still
    /// reads 0xFFFF counts as busy.
    fn poll(&mut self) -> Result<RangePoll, Self::Error> {
        if !self.is_ready()? {
            return Ok(RangePoll::Busy);
        }
        match self.read_range() {
            Ok(d) => Ok(RangePoll::Done(
                d.map(|d| d.metres_at(srf08::SPEED_OF_SOUND)),
            )),
            Err(srf08::Error::Busy) => Ok(RangePoll::Busy),
            Err(e) => Err(e),
        }
    }

    fn nominal_ranging_time(&self) -> f64 {
        self.ranging_time().as_secs_f64()
    }

    fn range_limit(&self) -> f64 {
        Srf08::max_range(self)
    }
}

impl<S: Stepper> TurretAxis for Turret<S> {
    type Error = S::Error;

    fn aim(&mut self, angle: f64) {
        let _ = self.set_target(angle);
    }

    fn advance(&mut self) -> Result<bool, Self::Error> {
        self.step_towards()
    }

    fn is_at_target(&self) -> bool {
        Turret::is_at_target(self)
    }

    fn bearing(&self) -> f64 {
        Turret::bearing(self)
    }

    fn step_rate(&self) -> f64 {
        self.config().step_rate
    }

    fn settle_time(&self) -> f64 {
        self.config().settle_time
    }

    fn move_time(&self, angle: f64) -> f64 {
        self.move_duration(self.angle(), angle)
    }

    fn release(&mut self) -> Result<(), Self::Error> {
        Turret::release(self)
    }
}

impl<S: Stepper> Drive for DiffDrive<S> {
    type Error = drive::Error<S::Error>;

    fn set_velocity(&mut self, v: f64, omega: f64) -> Result<(), Self::Error> {
        DiffDrive::set_velocity(self, v, omega)
            .map(|_| ())
            .map_err(drive::Error::InvalidInput)
    }

    fn tick(&mut self, dt: f64) -> Result<(), Self::Error> {
        DiffDrive::tick(self, dt).map(|_| ())
    }

    fn pose(&self) -> Pose2 {
        DiffDrive::pose(self)
    }

    fn stop(&mut self) -> Result<(), Self::Error> {
        DiffDrive::stop(self)
    }
}

/// Either of this crate's stepper drivers, chosen at run time (from a config file), so a
/// turret or drive type does not depend on the wiring. `P` is the pin type, `D` the STEP/DIR
/// driver's delay, `G` the ULN2003's four inputs (by default four pins `P`).
#[derive(Debug)]
pub enum AnyStepper<P, D, G = [P; 4]> {
    /// A 4-phase unipolar motor on a ULN2003.
    Uln2003(Uln2003<G>),
    /// A STEP/DIR driver (A4988, DRV8825).
    StepDir(StepDir<P, D>),
}

impl<P, D, G> Stepper for AnyStepper<P, D, G>
where
    P: OutputPin,
    D: DelayNs,
    G: CoilOutputs<Error = P::Error>,
{
    type Error = stepper::Error<P::Error>;

    fn step(&mut self, direction: Direction) -> Result<(), Self::Error> {
        match self {
            AnyStepper::Uln2003(s) => Stepper::step(s, direction),
            AnyStepper::StepDir(s) => Stepper::step(s, direction),
        }
    }

    fn position(&self) -> i64 {
        match self {
            AnyStepper::Uln2003(s) => s.position(),
            AnyStepper::StepDir(s) => s.position(),
        }
    }

    fn set_position(&mut self, position: i64) {
        match self {
            AnyStepper::Uln2003(s) => s.set_position(position),
            AnyStepper::StepDir(s) => s.set_position(position),
        }
    }

    fn release(&mut self) -> Result<(), Self::Error> {
        match self {
            AnyStepper::Uln2003(s) => Stepper::release(s),
            AnyStepper::StepDir(s) => Stepper::release(s),
        }
    }
}

// ---------------------------------------------------------------------------------------
// Configuration, status, events
// ---------------------------------------------------------------------------------------

/// The loop's timing and safety parameters (config section `[loop]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    /// Period of the loop's ticks, s (default 0.001). Drive steps, turret steps and sensor
    /// polls happen on ticks.
    pub tick_period: f64,
    /// Period of the drive commands, s (default 0.05, the simulator's default).
    pub control_period: f64,
    /// Interval between polls of a ranging after its nominal time, s (default 0.001).
    pub poll_interval: f64,
    /// Time beyond a ranging's nominal duration after which it counts as failed, s
    /// (default 0.05).
    pub ranging_margin: f64,
    /// Wait before a ranging is retried after a sensor fault, s (default 0.02).
    pub retry_delay: f64,
    /// Dead-man timeout: how long past the expected end of the reading in progress the
    /// loop waits for it before halting, s (default 1.0).
    pub dead_man_timeout: f64,
    /// Consecutive sensor faults that halt the robot, >= 1 (default 5).
    pub max_sensor_faults: u32,
    /// Identical echoes in a row, at different bearings, that mark the sensor as stuck
    /// (0 = no check; default 8).
    pub stuck_limit: u32,
    /// Interval of watchdog keep-alives, s (default 1.0; used only with a watchdog).
    pub watchdog_interval: f64,
    /// The latest a tick may start, s past its period after the previous one, before the
    /// robot halts with [`StopReason::LoopStalled`] (default 0.02): the drive's steps and
    /// the odometry cannot be trusted across a longer hold-up of the loop's thread.
    pub max_tick_lateness: f64,
    /// The oldest drive command that is still driven, s (default 0.5, as ros2_control's
    /// `cmd_vel_timeout`): an older one is zeroed, never replayed.
    pub command_timeout: f64,
    /// The least time from the start of one ranging to the start of the next, s (default
    /// 0: the ranging time only). The configuration sets it from `srf08.ping_interval`:
    /// an SRF-08 at full gain hears the previous ping's echoes for 65 ms.
    pub ping_interval: f64,
    /// Keep the turret motor energised between moves (default true). The configuration
    /// sets it from `turret.hold` (false for the 28BYJ-48, whose gearbox holds the sonar
    /// without current): then the coils are released while the sensor ranges and the motor
    /// does not heat; the next step energises it again.
    pub hold_turret: bool,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            tick_period: 0.001,
            control_period: 0.05,
            poll_interval: 0.001,
            ranging_margin: 0.05,
            retry_delay: 0.02,
            dead_man_timeout: 1.0,
            max_sensor_faults: 5,
            stuck_limit: 8,
            watchdog_interval: 1.0,
            max_tick_lateness: 0.02,
            command_timeout: 0.5,
            ping_interval: 0.0,
            hold_turret: true,
        }
    }
}

/// Shortest tick period, s: a Linux board keeps no loop faster than 10 kHz on time, and a
/// shorter period would only multiply the loop's work (issue 10's `tick_period = 1e-9`).
pub const MIN_TICK_PERIOD: f64 = 1e-4;
/// Longest tick period, s: the drive takes at most one step per tick.
pub const MAX_TICK_PERIOD: f64 = 0.02;
/// The most time, in ticks, handed to the drive in one tick, however late the tick.
pub const MAX_DRIVE_TICKS: f64 = 2.0;

impl LoopConfig {
    /// Check every field; errors name the `loop.*` key.
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(MIN_TICK_PERIOD..=MAX_TICK_PERIOD).contains(&self.tick_period) {
            return Err(ParamError::new(
                "loop.tick_period",
                self.tick_period,
                "a period in 0.0001..=0.02 s (at most 10 kHz; at least one tick per 20 ms)",
            ));
        }
        let _ = positive("loop.control_period", self.control_period)?;
        if self.control_period < self.tick_period {
            return Err(ParamError::new(
                "loop.control_period",
                self.control_period,
                "a period >= loop.tick_period",
            ));
        }
        let _ = positive("loop.poll_interval", self.poll_interval)?;
        let _ = non_negative("loop.ranging_margin", self.ranging_margin)?;
        let _ = non_negative("loop.retry_delay", self.retry_delay)?;
        let _ = positive("loop.dead_man_timeout", self.dead_man_timeout)?;
        if self.max_sensor_faults == 0 {
            return Err(ParamError::new(
                "loop.max_sensor_faults",
                0.0,
                "an integer >= 1",
            ));
        }
        let _ = positive("loop.watchdog_interval", self.watchdog_interval)?;
        if !(self.max_tick_lateness.is_finite() && self.max_tick_lateness >= self.tick_period) {
            return Err(ParamError::new(
                "loop.max_tick_lateness",
                self.max_tick_lateness,
                "a finite time in s >= loop.tick_period",
            ));
        }
        let _ = positive("loop.command_timeout", self.command_timeout)?;
        let _ = non_negative("srf08.ping_interval", self.ping_interval)?;
        Ok(())
    }
}

/// Why the robot halted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// The navigator reports arrival at the target.
    Arrived,
    /// The shutdown flag was set (SIGINT / SIGTERM).
    Shutdown,
    /// No reading for `age` s, past the `limit` s allowed for the reading in progress.
    SensorStale {
        /// Time since the last reading (or the start), s.
        age: f64,
        /// The allowance that was exceeded, s.
        limit: f64,
    },
    /// `count` consecutive sensor faults.
    SensorFaults {
        /// The number of consecutive faults.
        count: u32,
    },
    /// The sensor repeated the same echo `count` times at different bearings.
    SensorStuck {
        /// The repeated range, m.
        range: f64,
        /// How many times in a row.
        count: u32,
    },
    /// A turret motor error (see the log and the returned [`RobotError`]).
    TurretFault,
    /// A drive motor error (see the log and the returned [`RobotError`]).
    DriveFault,
    /// The navigator rejected a reading (non-finite pose, time, angle or range).
    NavigatorFault,
    /// A tick started `late` s after its period (more than `limit`): the loop's thread was
    /// held up, and the drive would have had to fire the missed steps back to back.
    LoopStalled {
        /// How late the tick was, s.
        late: f64,
        /// `loop.max_tick_lateness`, s.
        limit: f64,
    },
    /// The caller's time budget ran out ([`Robot::halt`]).
    TimeLimit,
    /// The caller asked for a stop ([`Robot::halt`]).
    Requested,
}

impl StopReason {
    /// Whether the stop is the goal reached, not a failure or an interruption.
    pub fn is_success(&self) -> bool {
        matches!(self, StopReason::Arrived)
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopReason::Arrived => f.write_str("arrived at the target"),
            StopReason::Shutdown => f.write_str("shutdown requested (SIGINT/SIGTERM)"),
            StopReason::SensorStale { age, limit } => write!(
                f,
                "sensor data stale: no reading for {age:.3} s (allowed {limit:.3} s)"
            ),
            StopReason::SensorFaults { count } => write!(f, "{count} consecutive sensor faults"),
            StopReason::SensorStuck { range, count } => write!(
                f,
                "sensor stuck: {count} identical echoes of {range:.3} m at different bearings"
            ),
            StopReason::TurretFault => f.write_str("turret motor error"),
            StopReason::DriveFault => f.write_str("drive motor error"),
            StopReason::NavigatorFault => f.write_str("navigator rejected a reading"),
            StopReason::LoopStalled { late, limit } => write!(
                f,
                "loop stalled: a tick {:.1} ms late (allowed {:.1} ms)",
                late * 1e3,
                limit * 1e3
            ),
            StopReason::TimeLimit => f.write_str("time limit reached"),
            StopReason::Requested => f.write_str("stop requested"),
        }
    }
}

/// Whether the loop is running.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// Running.
    Running,
    /// Halted for this reason; motors stopped and released.
    Stopped(StopReason),
}

/// A hardware or navigator error that halted the robot. The motors were stopped and
/// released (as far as the hardware allowed) before it was returned.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotError<TE, DE> {
    /// The turret failed.
    Turret(TE),
    /// The drive failed (a motor pin, or a non-finite command).
    Drive(DE),
    /// The navigator rejected a reading.
    Navigator(ParamError),
}

impl<TE: fmt::Debug, DE: fmt::Debug> fmt::Display for RobotError<TE, DE> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RobotError::Turret(e) => write!(f, "turret error: {e:?}"),
            RobotError::Drive(e) => write!(f, "drive error: {e:?}"),
            RobotError::Navigator(e) => write!(f, "navigator: {e}"),
        }
    }
}

impl<TE: fmt::Debug, DE: fmt::Debug> core::error::Error for RobotError<TE, DE> {}

/// The [`RobotError`] of a robot with turret `T` and drive `D`.
pub type RobotFault<T, D> = RobotError<<T as TurretAxis>::Error, <D as Drive>::Error>;

/// Which motor could not be released.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorGroup {
    /// The wheel motors.
    Drive,
    /// The turret motor.
    Turret,
}

/// What happened, for the structured log.
#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// The loop started at the odometry `pose`, heading for `target`.
    Started {
        /// Start pose.
        pose: Pose2,
        /// Target, m.
        target: Vec2,
    },
    /// A reading was handed to the navigator.
    Reading {
        /// Odometry pose when it was read.
        pose: Pose2,
        /// Turret angle, rad, robot frame.
        angle: f64,
        /// First echo, m, or `None`.
        range: Option<f64>,
    },
    /// A drive command was given.
    Command {
        /// Odometry pose it was computed at.
        pose: Pose2,
        /// The command.
        command: Command,
    },
    /// A sensor fault (bus error, NACK, ranging timeout).
    SensorFault {
        /// Consecutive faults so far, this one included.
        consecutive: u32,
        /// The limit that halts the robot.
        limit: u32,
        /// What went wrong.
        error: String,
    },
    /// The loop missed tick deadlines.
    Overrun {
        /// How late the tick was, s.
        late: f64,
        /// Overruns so far.
        total: u64,
    },
    /// The last drive command was older than `loop.command_timeout` and was zeroed.
    CommandExpired {
        /// Its age, s.
        age: f64,
    },
    /// A motor could not be de-energised.
    ReleaseFailed {
        /// Which motor.
        motor: MotorGroup,
        /// The error.
        error: String,
    },
    /// A hardware or navigator error.
    Error {
        /// What failed.
        error: String,
    },
    /// The robot halted.
    Stopped {
        /// Why.
        reason: StopReason,
        /// Odometry pose at the halt.
        pose: Pose2,
        /// Whether all motors were de-energised.
        released: bool,
    },
}

/// One entry of the structured log: what happened and when (s, loop clock).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Clock time, s.
    pub time: f64,
    /// What happened.
    pub kind: EventKind,
}

impl Event {
    /// Whether the event is one a person wants to see by default (not a reading or a
    /// command, which come many times a second).
    pub fn is_notable(&self) -> bool {
        !matches!(
            self.kind,
            EventKind::Reading { .. } | EventKind::Command { .. }
        )
    }
}

impl Event {
    /// Hand the event to `observer`, with the navigator's state `nav` after it, the way the
    /// simulator hands it its samples and readings: a drive command is a sample at the
    /// odometry pose (its clearance unknown: infinite), a reading a reading; faults,
    /// overruns, errors and the stop are messages (without the time prefix of the log
    /// line); a stop on arrival or at the time limit is also the run's outcome. The start
    /// is nothing: the observer knows it from its own setup.
    pub fn deliver(&self, nav: &Navigator, observer: &mut dyn Observer) {
        let t = self.time;
        let severity = match &self.kind {
            EventKind::Started { .. } => return,
            EventKind::Command { pose, command } => {
                let sample = Sample {
                    t,
                    x: pose.x,
                    y: pose.y,
                    theta: pose.theta,
                    v: command.v,
                    omega: command.omega,
                    clearance: f64::INFINITY,
                };
                observer.on_sample(&sample, nav);
                return;
            }
            EventKind::Reading { pose, angle, range } => {
                let reading = ReadingRecord {
                    t,
                    angle: *angle,
                    bearing: wrap_angle(pose.theta + angle),
                    range: *range,
                    pose: *pose,
                };
                observer.on_reading(&reading, nav);
                return;
            }
            EventKind::SensorFault { .. }
            | EventKind::Overrun { .. }
            | EventKind::CommandExpired { .. } => Severity::Warning,
            EventKind::Error { .. } => Severity::Error,
            EventKind::ReleaseFailed { .. } => Severity::Fatal,
            EventKind::Stopped { reason, .. } => match reason {
                StopReason::Arrived => Severity::Info,
                StopReason::Shutdown | StopReason::TimeLimit | StopReason::Requested => {
                    Severity::Warning
                }
                _ => Severity::Error,
            },
        };
        let line = self.to_string();
        let text = line
            .split_once("] ")
            .map_or(line.as_str(), |(_, rest)| rest);
        observer.on_message(t, severity, text);
        if let EventKind::Stopped { reason, .. } = &self.kind {
            match reason {
                StopReason::Arrived => observer.on_outcome(&Outcome::Reached { time: t }),
                StopReason::TimeLimit => observer.on_outcome(&Outcome::Timeout { time: t }),
                _ => {}
            }
        }
    }
}

impl fmt::Display for Event {
    /// One log line: `[  12.345 s] stop: ...`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{:9.3} s] ", self.time)?;
        match &self.kind {
            EventKind::Started { pose, target } => write!(
                f,
                "start: pose ({:.3}, {:.3}, {:.3} rad), target ({:.3}, {:.3})",
                pose.x, pose.y, pose.theta, target.x, target.y
            ),
            EventKind::Reading { pose, angle, range } => {
                write!(
                    f,
                    "reading: angle {:+.1} deg at ({:.3}, {:.3}): ",
                    angle.to_degrees(),
                    pose.x,
                    pose.y
                )?;
                match range {
                    Some(r) => write!(f, "{r:.2} m"),
                    None => f.write_str("no echo"),
                }
            }
            EventKind::Command { pose, command } => write!(
                f,
                "command: v {:.3} m/s, omega {:+.3} rad/s at ({:.3}, {:.3}, {:.3} rad)",
                command.v, command.omega, pose.x, pose.y, pose.theta
            ),
            EventKind::SensorFault {
                consecutive,
                limit,
                error,
            } => write!(f, "sensor fault {consecutive}/{limit}: {error}"),
            EventKind::Overrun { late, total } => write!(
                f,
                "loop overrun: tick {:.3} ms late ({total} overruns so far)",
                late * 1e3
            ),
            EventKind::CommandExpired { age } => write!(
                f,
                "drive command expired: {:.3} s old, the drive is stopped until the next one",
                age
            ),
            EventKind::ReleaseFailed { motor, error } => {
                write!(f, "could not de-energise the {motor:?} motors: {error}")
            }
            EventKind::Error { error } => write!(f, "error: {error}"),
            EventKind::Stopped {
                reason,
                pose,
                released,
            } => write!(
                f,
                "stop: {reason}; at ({:.3}, {:.3}, {:.3} rad); {}",
                pose.x,
                pose.y,
                pose.theta,
                if *released {
                    "motors stopped and de-energised"
                } else {
                    "WARNING: motors may still be energised"
                }
            ),
        }
    }
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that started after their deadline.
    pub overruns: u64,
    /// The latest a tick started after its deadline, s.
    pub max_lateness: f64,
    /// Readings handed to the navigator.
    pub readings: u64,
    /// Sensor faults in total.
    pub sensor_faults: u64,
    /// Polls of a ranging that failed on the bus before its deadline, taken as "still
    /// ranging" (a busy SRF-08 does not acknowledge its address).
    pub busy_errors: u64,
    /// Drive commands given.
    pub commands: u64,
    /// Watchdog keep-alives sent.
    pub watchdog_pings: u64,
}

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
    last_poll_error: Option<String>,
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
                Err(e) => return Ok(self.sensor_fault(now, format!("start: {e:?}"))),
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
                    self.last_poll_error = Some(format!("{e:?}"));
                    false
                }
            };
            if now + TIME_EPS >= deadline {
                let mut msg = format!(
                    "ranging did not finish within {:.3} s",
                    self.sensor.nominal_ranging_time() + self.cfg.ranging_margin
                );
                if let Some(e) = self.last_poll_error.take().filter(|_| !busy) {
                    msg.push_str(&format!(" (last poll: {e})"));
                }
                return Ok(self.sensor_fault(now, msg));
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
                    error: e.to_string(),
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
    fn sensor_fault(&mut self, now: f64, error: String) -> Option<StopReason> {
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
                    error: format!("{e:?}"),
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
                    error: format!("{e:?}"),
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
                error: format!("drive: {e:?}"),
            },
        );
        let _ = self.stop_with(now, StopReason::DriveFault);
        Err(RobotError::Drive(e))
    }

    fn fail_turret(&mut self, now: f64, e: T::Error) -> Result<Status, RobotFault<T, D>> {
        self.emit(
            now,
            EventKind::Error {
                error: format!("turret: {e:?}"),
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
