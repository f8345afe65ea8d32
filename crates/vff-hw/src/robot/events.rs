//! The loop's configuration, its status and stop reasons, its errors, its events and
//! their delivery to an observer, and its counters.

use super::*;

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

impl<TE: fmt::Display, DE: fmt::Display> fmt::Display for RobotError<TE, DE> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RobotError::Turret(e) => write!(f, "turret error: {e}"),
            RobotError::Drive(e) => write!(f, "drive error: {e}"),
            RobotError::Navigator(e) => write!(f, "navigator: {e}"),
        }
    }
}

impl<TE: fmt::Debug + fmt::Display, DE: fmt::Debug + fmt::Display> core::error::Error
    for RobotError<TE, DE>
{
}

impl<TE: HardwareError, DE: HardwareError> RobotError<TE, DE> {
    /// What kind of fault it is; `None` for the navigator's (a software error).
    pub fn fault_kind(&self) -> Option<FaultKind> {
        match self {
            RobotError::Turret(e) => Some(e.fault_kind()),
            RobotError::Drive(e) => Some(e.fault_kind()),
            RobotError::Navigator(_) => None,
        }
    }
}

/// A hardware error as a value, as the robot's events carry it: its kind for code that
/// reacts to it and its driver's message for people. (The typed error itself goes back to
/// the loop's caller in the [`RobotError`]; an event outlives it.)
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fault {
    /// What kind of fault.
    pub kind: FaultKind,
    /// The driver's description (its `Display` text).
    pub message: String,
}

impl Fault {
    /// The fault of error `e`.
    pub fn of<E: HardwareError + ?Sized>(e: &E) -> Self {
        Self {
            kind: e.fault_kind(),
            message: e.to_string(),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

/// Why a ranging failed.
#[derive(Debug, Clone, PartialEq)]
pub enum SensorFault {
    /// The sensor refused to start a ranging.
    Start(Fault),
    /// The ranging did not finish within `after` seconds (its nominal time plus
    /// `loop.ranging_margin`).
    Timeout {
        /// How long the loop waited, s.
        after: f64,
        /// The error of the last poll, if the sensor answered it with one rather than
        /// "still ranging".
        last_poll: Option<Fault>,
    },
}

impl SensorFault {
    /// What kind of fault it is.
    pub fn kind(&self) -> FaultKind {
        match self {
            SensorFault::Start(f) => f.kind,
            SensorFault::Timeout { .. } => FaultKind::Timeout,
        }
    }
}

impl fmt::Display for SensorFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SensorFault::Start(e) => write!(f, "start: {e}"),
            SensorFault::Timeout { after, last_poll } => {
                write!(f, "ranging did not finish within {after:.3} s")?;
                match last_poll {
                    Some(e) => write!(f, " (last poll: {e})"),
                    None => Ok(()),
                }
            }
        }
    }
}

/// The error an [`EventKind::Error`] reports: the loop halts on it.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopError {
    /// The turret failed.
    Turret(Fault),
    /// The drive failed.
    Drive(Fault),
    /// The navigator rejected a reading.
    Navigator(ParamError),
}

impl fmt::Display for LoopError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LoopError::Turret(e) => write!(f, "turret: {e}"),
            LoopError::Drive(e) => write!(f, "drive: {e}"),
            LoopError::Navigator(e) => write!(f, "{e}"),
        }
    }
}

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
        error: SensorFault,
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
        error: Fault,
    },
    /// A hardware or navigator error.
    Error {
        /// What failed.
        error: LoopError,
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
