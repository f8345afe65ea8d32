//! The hardware traits the loop drives (range sensor, turret, drive, clock, watchdog) and
//! their implementations over this crate's drivers.

use super::*;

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
    type Error: HardwareError;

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
    type Error: HardwareError;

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
    type Error: HardwareError;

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

impl<S: Stepper> TurretAxis for Turret<S>
where
    S::Error: HardwareError,
{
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

impl<S: Stepper> Drive for DiffDrive<S>
where
    S::Error: HardwareError,
{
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
