//! Stepper motor drivers over [`embedded_hal::digital::OutputPin`], the [`Stepper`] trait the
//! turret and the drive are generic over, and motion helpers.
//!
//! - [`Uln2003`]: a 4-phase unipolar motor (28BYJ-48) through a ULN2003 darlington array,
//!   driven coil by coil in [`Sequence::Wave`], [`Sequence::Full`] or [`Sequence::Half`]
//!   stepping.
//! - [`StepDir`]: a STEP/DIR driver of the A4988 / DRV8825 kind with optional active-low
//!   ENABLE and optional microstep (MS1..MS3 / MODE0..MODE2) pins, timed per
//!   [`DriverTiming`] through [`embedded_hal::delay::DelayNs`].
//! - [`Ramp`]: a trapezoidal acceleration profile, as the intervals between the steps of a
//!   move; [`RateLimiter`]: acceleration limiting of a continuous rate target;
//!   [`StepAccumulator`]: turns a rate into whole steps per period, carrying the fraction.
//!
//! Positions count steps of the driver's own step size (half steps for half stepping,
//! microsteps for a microstepping driver). Rates are steps/s, accelerations steps/s^2,
//! times seconds.

use core::fmt;
use core::time::Duration;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;
use vff_core::ParamError;
use vff_core::error::positive;

use crate::util::delay_for;

/// The sense of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Positive direction: the position counts up.
    Forward,
    /// Negative direction: the position counts down.
    Reverse,
}

impl Direction {
    /// `+1` for [`Direction::Forward`], `-1` for [`Direction::Reverse`].
    pub const fn sign(self) -> i64 {
        match self {
            Direction::Forward => 1,
            Direction::Reverse => -1,
        }
    }

    /// The direction of a signed quantity; `None` for zero.
    pub const fn of(value: i64) -> Option<Self> {
        if value > 0 {
            Some(Direction::Forward)
        } else if value < 0 {
            Some(Direction::Reverse)
        } else {
            None
        }
    }

    /// The opposite direction.
    pub const fn reversed(self) -> Self {
        match self {
            Direction::Forward => Direction::Reverse,
            Direction::Reverse => Direction::Forward,
        }
    }
}

/// A motor that moves in single steps and counts them.
///
/// The turret and the differential drive are generic over this trait, so the same code
/// runs on a ULN2003, a step/dir driver or an emulated motor.
pub trait Stepper {
    /// The error of the underlying hardware.
    type Error: fmt::Debug;

    /// Move one step in `direction` and update [`Stepper::position`]. A released motor is
    /// energised again by the step.
    fn step(&mut self, direction: Direction) -> Result<(), Self::Error>;

    /// The position in steps, counted from zero or the last [`Stepper::set_position`].
    fn position(&self) -> i64;

    /// Declare the current position to be `position` steps (no motion).
    fn set_position(&mut self, position: i64);

    /// De-energise the motor (all coils off / driver disabled). Call it when stopped; a
    /// held 28BYJ-48 only heats up.
    fn release(&mut self) -> Result<(), Self::Error>;
}

impl<T: Stepper + ?Sized> Stepper for &mut T {
    type Error = T::Error;

    fn step(&mut self, direction: Direction) -> Result<(), Self::Error> {
        (**self).step(direction)
    }

    fn position(&self) -> i64 {
        (**self).position()
    }

    fn set_position(&mut self, position: i64) {
        (**self).set_position(position);
    }

    fn release(&mut self) -> Result<(), Self::Error> {
        (**self).release()
    }
}

/// Errors of the stepper drivers. `E` is the pin's error type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Error<E> {
    /// Setting an output pin failed. The step in progress is not counted.
    Pin(E),
    /// The driver chip cannot do this microstep resolution (the A4988 stops at 1/16).
    UnsupportedMicrostep(Microstep),
    /// A microstep resolution was requested but no mode pins were given.
    NoModePins,
}

impl<E: fmt::Debug> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Pin(e) => write!(f, "stepper pin error: {e:?}"),
            Error::UnsupportedMicrostep(m) => {
                write!(f, "microstep 1/{} not supported by the driver", m.divisor())
            }
            Error::NoModePins => f.write_str("no microstep mode pins configured"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for Error<E> {}

// ---------------------------------------------------------------------------------------
// 4-phase unipolar (ULN2003 + 28BYJ-48)
// ---------------------------------------------------------------------------------------

/// A coil pattern: which of the coils A, B, C, D (driver inputs IN1..IN4) are energised.
pub type Coils = [bool; 4];

const OFF: Coils = [false, false, false, false];
const A: Coils = [true, false, false, false];
const AB: Coils = [true, true, false, false];
const B: Coils = [false, true, false, false];
const BC: Coils = [false, true, true, false];
const C: Coils = [false, false, true, false];
const CD: Coils = [false, false, true, true];
const D: Coils = [false, false, false, true];
const DA: Coils = [true, false, false, true];

const WAVE: [Coils; 4] = [A, B, C, D];
const FULL: [Coils; 4] = [AB, BC, CD, DA];
const HALF: [Coils; 8] = [A, AB, B, BC, C, CD, D, DA];

/// The coil sequence of a 4-phase unipolar motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sequence {
    /// One coil at a time: A, B, C, D. Least current, least torque; full steps.
    Wave,
    /// Two coils at a time: AB, BC, CD, DA. Most torque; full steps.
    Full,
    /// Alternating one and two coils: A, AB, B, BC, C, CD, D, DA. Half steps (4096 per
    /// output turn of a 28BYJ-48).
    Half,
}

impl Sequence {
    /// The patterns of one cycle, in forward order.
    pub const fn patterns(self) -> &'static [Coils] {
        match self {
            Sequence::Wave => &WAVE,
            Sequence::Full => &FULL,
            Sequence::Half => &HALF,
        }
    }

    /// Number of steps in one cycle (4 or 8).
    pub const fn steps_per_cycle(self) -> usize {
        self.patterns().len()
    }

    /// The pattern at phase `phase` (taken modulo the cycle length).
    pub fn pattern(self, phase: usize) -> Coils {
        let p = self.patterns();
        p.get(phase % p.len()).copied().unwrap_or(OFF)
    }
}

/// The four inputs IN1..IN4 of a ULN2003 (coils A..D), written as one coil pattern.
///
/// Four separate [`OutputPin`]s (`[P; 4]`) are one; the Linux backend's four GPIO lines in
/// one request (`linux::GpioCoils`, feature `linux`) are another, and change in one call.
pub trait CoilOutputs {
    /// The error of a write.
    type Error: fmt::Debug;

    /// Apply `coils`: `coils[0]` is coil A (IN1) ... `coils[3]` coil D (IN4), `true` on.
    fn set_coils(&mut self, coils: Coils) -> Result<(), Self::Error>;
}

/// Four separate pins, IN1..IN4: written one by one, break before make: first the coils
/// that go off, then the coils that go on, each group in A..D order.
impl<P: OutputPin> CoilOutputs for [P; 4] {
    type Error = P::Error;

    fn set_coils(&mut self, coils: Coils) -> Result<(), P::Error> {
        for (pin, &on) in self.iter_mut().zip(coils.iter()) {
            if !on {
                pin.set_low()?;
            }
        }
        for (pin, &on) in self.iter_mut().zip(coils.iter()) {
            if on {
                pin.set_high()?;
            }
        }
        Ok(())
    }
}

/// A 4-phase unipolar stepper (28BYJ-48) on a ULN2003 board, over its four inputs IN1..IN4
/// (coils A..D): four output pins (`[P; 4]`; use the HAL's type-erased pin type if they
/// differ in type), or any other [`CoilOutputs`].
///
/// Each step writes the whole coil pattern once ([`CoilOutputs::set_coils`]). The driver
/// starts at phase 0 with the coils assumed off; it sends nothing until the first step (or
/// [`Uln2003::energise`]).
#[derive(Debug)]
pub struct Uln2003<G> {
    pins: G,
    sequence: Sequence,
    phase: usize,
    position: i64,
    energised: bool,
}

impl<G: CoilOutputs> Uln2003<G> {
    /// A driver on `pins` = [IN1, IN2, IN3, IN4] (or a [`CoilOutputs`] group) stepping with
    /// `sequence`.
    pub fn new(pins: G, sequence: Sequence) -> Self {
        Self {
            pins,
            sequence,
            phase: 0,
            position: 0,
            energised: false,
        }
    }

    /// Give the pins back.
    pub fn destroy(self) -> G {
        self.pins
    }

    /// The stepping sequence.
    pub fn sequence(&self) -> Sequence {
        self.sequence
    }

    /// The current phase in the sequence, `0..sequence.steps_per_cycle()`.
    pub fn phase(&self) -> usize {
        self.phase
    }

    /// Whether the coils of the current phase are powered.
    pub fn is_energised(&self) -> bool {
        self.energised
    }

    /// The coil pattern currently applied (all off when released).
    pub fn coils(&self) -> Coils {
        if self.energised {
            self.sequence.pattern(self.phase)
        } else {
            OFF
        }
    }

    /// Power the coils of the current phase (holding torque) without moving.
    pub fn energise(&mut self) -> Result<(), Error<G::Error>> {
        self.write(self.sequence.pattern(self.phase))?;
        self.energised = true;
        Ok(())
    }

    /// Advance one step in `direction` and write its coil pattern.
    pub fn step(&mut self, direction: Direction) -> Result<(), Error<G::Error>> {
        let len = self.sequence.steps_per_cycle();
        let next = match direction {
            Direction::Forward => (self.phase + 1) % len,
            Direction::Reverse => (self.phase + len - 1) % len,
        };
        self.write(self.sequence.pattern(next))?;
        self.phase = next;
        self.position += direction.sign();
        self.energised = true;
        Ok(())
    }

    /// Turn all coils off. The phase is kept, so the next step continues the sequence.
    pub fn release(&mut self) -> Result<(), Error<G::Error>> {
        self.write(OFF)?;
        self.energised = false;
        Ok(())
    }

    fn write(&mut self, coils: Coils) -> Result<(), Error<G::Error>> {
        self.pins.set_coils(coils).map_err(Error::Pin)
    }
}

impl<G: CoilOutputs> Stepper for Uln2003<G> {
    type Error = Error<G::Error>;

    fn step(&mut self, direction: Direction) -> Result<(), Self::Error> {
        Uln2003::step(self, direction)
    }

    fn position(&self) -> i64 {
        self.position
    }

    fn set_position(&mut self, position: i64) {
        self.position = position;
    }

    fn release(&mut self) -> Result<(), Self::Error> {
        Uln2003::release(self)
    }
}

// ---------------------------------------------------------------------------------------
// STEP/DIR drivers (A4988, DRV8825)
// ---------------------------------------------------------------------------------------

/// Minimum timings of a STEP/DIR driver chip, nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DriverTiming {
    /// Minimum STEP high time and minimum STEP low time, ns.
    pub min_pulse_ns: u32,
    /// Minimum DIR (and microstep pin) setup time before the STEP rising edge, ns.
    pub dir_setup_ns: u32,
    /// Wait after waking the driver (SLEEP high) before the first STEP, ns. Enabling it
    /// (ENABLE low) needs no wait.
    pub wake_ns: u32,
}

impl DriverTiming {
    /// Allegro A4988: 1 us STEP high and low, 200 ns setup, 1 ms after SLEEP goes high
    /// (the charge pump's start-up).
    pub const A4988: DriverTiming = DriverTiming {
        min_pulse_ns: 1_000,
        dir_setup_ns: 200,
        wake_ns: 1_000_000,
    };

    /// TI DRV8825: 1.9 us STEP high and low, 650 ns setup, 1.7 ms wake-up (the
    /// datasheet's maximum from nSLEEP high to STEP accepted).
    pub const DRV8825: DriverTiming = DriverTiming {
        min_pulse_ns: 1_900,
        dir_setup_ns: 650,
        wake_ns: 1_700_000,
    };
}

/// A microstep resolution: the fraction of a full step each STEP pulse moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Microstep {
    /// Full steps.
    Full,
    /// 1/2 steps.
    Half,
    /// 1/4 steps.
    Quarter,
    /// 1/8 steps.
    Eighth,
    /// 1/16 steps.
    Sixteenth,
    /// 1/32 steps (DRV8825 only).
    ThirtySecond,
}

/// The finest resolution any supported chip has: positions are tracked in 1/32 steps.
const FINE_PER_FULL_STEP: i64 = 32;

impl Microstep {
    /// Microsteps per full step: 1, 2, 4, 8, 16 or 32.
    pub const fn divisor(self) -> u32 {
        match self {
            Microstep::Full => 1,
            Microstep::Half => 2,
            Microstep::Quarter => 4,
            Microstep::Eighth => 8,
            Microstep::Sixteenth => 16,
            Microstep::ThirtySecond => 32,
        }
    }

    /// 1/32 steps per microstep of this resolution.
    const fn fine(self) -> i64 {
        FINE_PER_FULL_STEP / self.divisor() as i64
    }
}

/// Which microstep pin table a chip uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModeTable {
    /// A4988, pins (MS1, MS2, MS3): 000 full, 100 1/2, 010 1/4, 110 1/8, 111 1/16.
    A4988,
    /// DRV8825, pins (MODE0, MODE1, MODE2): 000 full, 100 1/2, 010 1/4, 110 1/8,
    /// 001 1/16, 101 1/32.
    Drv8825,
}

impl ModeTable {
    /// The levels of the three mode pins, in the order (MS1, MS2, MS3) or
    /// (MODE0, MODE1, MODE2), for `microstep`; `None` if the chip cannot do it.
    pub const fn levels(self, microstep: Microstep) -> Option<[bool; 3]> {
        const L: bool = false;
        const H: bool = true;
        match (self, microstep) {
            (_, Microstep::Full) => Some([L, L, L]),
            (_, Microstep::Half) => Some([H, L, L]),
            (_, Microstep::Quarter) => Some([L, H, L]),
            (_, Microstep::Eighth) => Some([H, H, L]),
            (ModeTable::A4988, Microstep::Sixteenth) => Some([H, H, H]),
            (ModeTable::A4988, Microstep::ThirtySecond) => None,
            (ModeTable::Drv8825, Microstep::Sixteenth) => Some([L, L, H]),
            (ModeTable::Drv8825, Microstep::ThirtySecond) => Some([H, L, H]),
        }
    }
}

/// A STEP/DIR stepper driver (A4988, DRV8825 and the like).
///
/// DIR high is [`Direction::Forward`]. Each step: set DIR if it changes (or on the first
/// step) and wait the setup time; STEP high, wait `min_pulse_ns`; STEP low, wait
/// `min_pulse_ns`. The caller spaces steps (see [`Ramp`]).
///
/// The optional ENABLE and SLEEP pins are active low. A step on a released driver wakes
/// and enables it first: SLEEP high, then the wake time [`DriverTiming::wake_ns`] (the
/// datasheets' wait for the charge pump, after SLEEP, not after ENABLE), then ENABLE low,
/// which needs no wait. [`Stepper::release`] sets ENABLE high and SLEEP low. Without a SLEEP
/// pin (SLEEP tied to RESET and pulled up, as on Pololu's carriers) the chip never sleeps
/// and nothing waits the wake time; without either pin [`Stepper::release`] cannot
/// de-energise the motor and does nothing.
///
/// The position is tracked in 1/32 full steps internally, so changing the microstep
/// resolution keeps it; [`Stepper::position`] reports it in microsteps of the current
/// resolution (rounded down).
#[derive(Debug)]
pub struct StepDir<P, D> {
    step: P,
    dir: P,
    enable: Option<P>,
    sleep: Option<P>,
    mode: Option<([P; 3], ModeTable)>,
    delay: D,
    timing: DriverTiming,
    microstep: Microstep,
    fine_position: i64,
    dir_state: Option<Direction>,
    enabled: bool,
    awake: bool,
    setup_pending: bool,
}

impl<P: OutputPin, D: DelayNs> StepDir<P, D> {
    /// A driver on the `step` and `dir` pins, timed by `timing` on `delay`, in full steps
    /// (the mode pins of an unconfigured board are pulled to full stepping). Sends nothing.
    pub fn new(step: P, dir: P, delay: D, timing: DriverTiming) -> Self {
        Self {
            step,
            dir,
            enable: None,
            sleep: None,
            mode: None,
            delay,
            timing,
            microstep: Microstep::Full,
            fine_position: 0,
            dir_state: None,
            enabled: true,
            awake: true,
            setup_pending: false,
        }
    }

    /// Add the active-low ENABLE pin. The driver is then considered disabled until
    /// [`StepDir::enable`] or the first step.
    pub fn with_enable(mut self, enable: P) -> Self {
        self.enable = Some(enable);
        self.enabled = false;
        self
    }

    /// Add the active-low SLEEP pin. The driver is then considered asleep (and released)
    /// until [`StepDir::enable`] or the first step, which wake it and wait the wake time.
    pub fn with_sleep(mut self, sleep: P) -> Self {
        self.sleep = Some(sleep);
        self.awake = false;
        self.enabled = false;
        self
    }

    /// Add the three microstep pins (MS1..MS3 or MODE0..MODE2, in that order) and the
    /// chip's pin table. Nothing is written until [`StepDir::set_microstep`].
    pub fn with_mode_pins(mut self, pins: [P; 3], table: ModeTable) -> Self {
        self.mode = Some((pins, table));
        self
    }

    /// Give the pins and the delay back: `(step, dir, enable, sleep, mode pins, delay)`.
    #[allow(clippy::type_complexity)]
    pub fn destroy(self) -> (P, P, Option<P>, Option<P>, Option<[P; 3]>, D) {
        (
            self.step,
            self.dir,
            self.enable,
            self.sleep,
            self.mode.map(|(p, _)| p),
            self.delay,
        )
    }

    /// The timing in use.
    pub fn timing(&self) -> DriverTiming {
        self.timing
    }

    /// The current microstep resolution.
    pub fn microstep(&self) -> Microstep {
        self.microstep
    }

    /// Whether the driver is enabled (awake, outputs on).
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    /// Whether the chip is awake (SLEEP high, or no SLEEP pin).
    pub fn is_awake(&self) -> bool {
        self.awake
    }

    /// The position in 1/32 full steps.
    pub fn fine_position(&self) -> i64 {
        self.fine_position
    }

    /// Select the microstep resolution by writing the mode pins; the next step waits the
    /// setup time. The tracked position is kept.
    pub fn set_microstep(&mut self, microstep: Microstep) -> Result<(), Error<P::Error>> {
        let (pins, table) = self.mode.as_mut().ok_or(Error::NoModePins)?;
        let levels = table
            .levels(microstep)
            .ok_or(Error::UnsupportedMicrostep(microstep))?;
        for (pin, high) in pins.iter_mut().zip(levels) {
            if high {
                pin.set_high().map_err(Error::Pin)?;
            } else {
                pin.set_low().map_err(Error::Pin)?;
            }
        }
        self.microstep = microstep;
        self.setup_pending = true;
        Ok(())
    }

    /// Wake the chip if it sleeps (SLEEP high, then the wake time), then enable the outputs
    /// (ENABLE low, no wait). Without SLEEP and ENABLE pins this does nothing.
    pub fn enable(&mut self) -> Result<(), Error<P::Error>> {
        if !self.awake
            && let Some(pin) = self.sleep.as_mut()
        {
            pin.set_high().map_err(Error::Pin)?;
            self.awake = true;
            delay_for(
                &mut self.delay,
                Duration::from_nanos(u64::from(self.timing.wake_ns)),
            );
        }
        if let Some(pin) = self.enable.as_mut() {
            pin.set_low().map_err(Error::Pin)?;
        }
        self.enabled = true;
        Ok(())
    }

    /// Disable the outputs (ENABLE high) and put the chip to sleep (SLEEP low): the motor
    /// is no longer held. Without either pin this does nothing and the driver stays
    /// enabled.
    pub fn disable(&mut self) -> Result<(), Error<P::Error>> {
        if let Some(pin) = self.enable.as_mut() {
            pin.set_high().map_err(Error::Pin)?;
            self.enabled = false;
        }
        if let Some(pin) = self.sleep.as_mut() {
            pin.set_low().map_err(Error::Pin)?;
            self.awake = false;
            self.enabled = false;
        }
        Ok(())
    }

    /// One STEP pulse in `direction`.
    pub fn step(&mut self, direction: Direction) -> Result<(), Error<P::Error>> {
        if !self.enabled {
            self.enable()?;
        }
        if self.dir_state != Some(direction) {
            let r = match direction {
                Direction::Forward => self.dir.set_high(),
                Direction::Reverse => self.dir.set_low(),
            };
            r.map_err(Error::Pin)?;
            self.dir_state = Some(direction);
            self.setup_pending = true;
        }
        if self.setup_pending {
            self.delay.delay_ns(self.timing.dir_setup_ns);
            self.setup_pending = false;
        }
        self.step.set_high().map_err(Error::Pin)?;
        self.delay.delay_ns(self.timing.min_pulse_ns);
        self.step.set_low().map_err(Error::Pin)?;
        self.delay.delay_ns(self.timing.min_pulse_ns);
        self.fine_position += direction.sign() * self.microstep.fine();
        Ok(())
    }
}

impl<P: OutputPin, D: DelayNs> Stepper for StepDir<P, D> {
    type Error = Error<P::Error>;

    fn step(&mut self, direction: Direction) -> Result<(), Self::Error> {
        StepDir::step(self, direction)
    }

    fn position(&self) -> i64 {
        self.fine_position.div_euclid(self.microstep.fine())
    }

    fn set_position(&mut self, position: i64) {
        self.fine_position = position.saturating_mul(self.microstep.fine());
    }

    fn release(&mut self) -> Result<(), Self::Error> {
        self.disable()
    }
}

// ---------------------------------------------------------------------------------------
// Motion helpers
// ---------------------------------------------------------------------------------------

/// A trapezoidal motion profile: accelerate at `accel` up to `max_rate`, cruise, and
/// decelerate symmetrically to a stop, starting and ending at rest.
///
/// Step `k` of a move is taken when the ideal position `s(t)` reaches `k` steps, so the
/// intervals are exact for the profile: during the acceleration `t_k = sqrt(2 k / a)`.
/// Moves too short to reach `max_rate` are triangular, peaking at `sqrt(a n)`.
///
/// ```
/// use vff_hw::stepper::Ramp;
/// let ramp = Ramp::new(1000.0, 4000.0)?;
/// let intervals: Vec<f64> = ramp.profile(400).collect();
/// assert_eq!(intervals.len(), 400);
/// // The cruise runs at exactly 1 ms per step.
/// assert!((intervals[200] - 1e-3).abs() < 1e-12);
/// # Ok::<(), vff_core::ParamError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    max_rate: f64,
    accel: f64,
}

impl Ramp {
    /// A profile with peak rate `max_rate` (steps/s) and acceleration `accel`
    /// (steps/s^2), both finite and positive (`ramp.max_rate`, `ramp.accel`).
    pub fn new(max_rate: f64, accel: f64) -> Result<Self, ParamError> {
        Ok(Self {
            max_rate: positive("ramp.max_rate", max_rate)?,
            accel: positive("ramp.accel", accel)?,
        })
    }

    /// The maximum rate, steps/s.
    pub fn max_rate(&self) -> f64 {
        self.max_rate
    }

    /// The acceleration, steps/s^2.
    pub fn accel(&self) -> f64 {
        self.accel
    }

    /// The intervals of a move of `steps` steps: item `i` is the time in seconds from step
    /// `i - 1` (or the start) to step `i`. Exactly `steps` items; symmetric.
    pub fn profile(&self, steps: u64) -> RampProfile {
        let n = steps as f64;
        let full_accel_steps = self.max_rate * self.max_rate / (2.0 * self.accel);
        let triangular = n < 2.0 * full_accel_steps;
        let (peak, accel_steps) = if triangular {
            (libm::sqrt(self.accel * n), n / 2.0)
        } else {
            (self.max_rate, full_accel_steps)
        };
        let accel_time = peak / self.accel;
        let total = if steps == 0 {
            0.0
        } else {
            2.0 * accel_time + (n - 2.0 * accel_steps) / peak
        };
        RampProfile {
            steps,
            next: 0,
            accel: self.accel,
            peak,
            accel_steps,
            accel_time,
            total,
            triangular,
        }
    }

    /// The duration of a move of `steps` steps, seconds (0 for no steps).
    pub fn duration(&self, steps: u64) -> f64 {
        self.profile(steps).total_time()
    }
}

/// The step intervals of one move planned by [`Ramp::profile`]; an iterator of seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct RampProfile {
    steps: u64,
    next: u64,
    accel: f64,
    peak: f64,
    accel_steps: f64,
    accel_time: f64,
    total: f64,
    triangular: bool,
}

impl RampProfile {
    /// The rate reached at the middle of the move, steps/s (`max_rate` unless the move is
    /// triangular).
    pub fn peak_rate(&self) -> f64 {
        self.peak
    }

    /// Whether the move is too short to reach the maximum rate (no cruise).
    pub fn is_triangular(&self) -> bool {
        self.triangular
    }

    /// The ideal time of the whole move, seconds.
    pub fn total_time(&self) -> f64 {
        self.total
    }

    /// The number of steps of the move.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Time at which the ideal position reaches `k` steps, for `k <= steps / 2`.
    fn time_at(&self, k: u64) -> f64 {
        let kf = k as f64;
        if kf <= self.accel_steps {
            libm::sqrt(2.0 * kf / self.accel)
        } else {
            self.accel_time + (kf - self.accel_steps) / self.peak
        }
    }

    /// Interval before step `j + 1` for `j` in the first half (mirrored for the second).
    fn interval(&self, j: u64) -> f64 {
        let k = j + 1;
        if 2 * k > self.steps {
            // The middle step of an odd move: symmetric about the midpoint.
            return self.total - 2.0 * self.time_at(j);
        }
        let (kf, jf) = (k as f64, j as f64);
        if kf <= self.accel_steps {
            // sqrt(2k/a) - sqrt(2j/a), written without cancellation.
            libm::sqrt(2.0 / self.accel) / (libm::sqrt(kf) + libm::sqrt(jf))
        } else if jf >= self.accel_steps {
            1.0 / self.peak
        } else {
            self.time_at(k) - self.time_at(j)
        }
    }
}

impl Iterator for RampProfile {
    type Item = f64;

    fn next(&mut self) -> Option<f64> {
        if self.next >= self.steps {
            return None;
        }
        let i = self.next;
        self.next += 1;
        let j = i.min(self.steps - 1 - i);
        Some(self.interval(j))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = usize::try_from(self.steps - self.next).unwrap_or(usize::MAX);
        (left, Some(left))
    }
}

impl ExactSizeIterator for RampProfile {}

/// Limits a continuously changing rate target (steps/s) to `|rate| <= max_rate` and
/// `|d rate / dt| <= accel`, for velocity control where the target changes every cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimiter {
    max_rate: f64,
    accel: f64,
    rate: f64,
}

impl RateLimiter {
    /// A limiter at rest; `max_rate` (steps/s) and `accel` (steps/s^2) finite and positive
    /// (`rate_limiter.max_rate`, `rate_limiter.accel`).
    pub fn new(max_rate: f64, accel: f64) -> Result<Self, ParamError> {
        Ok(Self {
            max_rate: positive("rate_limiter.max_rate", max_rate)?,
            accel: positive("rate_limiter.accel", accel)?,
            rate: 0.0,
        })
    }

    /// The current rate, steps/s.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Stop at once (rate 0), e.g. after the motor was released.
    pub fn reset(&mut self) {
        self.rate = 0.0;
    }

    /// Move the rate toward `target` (clamped to `+-max_rate`) by at most `accel * dt` and
    /// return it. A non-finite target counts as 0 (stop); a non-finite or negative `dt`
    /// as 0.
    pub fn update(&mut self, target: f64, dt: f64) -> f64 {
        let target = if target.is_finite() {
            target.clamp(-self.max_rate, self.max_rate)
        } else {
            0.0
        };
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let dv_max = self.accel * dt;
        self.rate += (target - self.rate).clamp(-dv_max, dv_max);
        self.rate
    }
}

/// Fraction of a step below a whole number that already counts as the whole step.
const STEP_ROUNDING_SLACK: f64 = 1e-9;

/// Turns a rate (steps/s) into whole steps per period, carrying the fraction to the next
/// period so no steps are lost or gained over time. Rounds toward zero, so forward and
/// reverse behave alike.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepAccumulator {
    carry: f64,
}

impl StepAccumulator {
    /// An accumulator with no fraction carried.
    pub const fn new() -> Self {
        Self { carry: 0.0 }
    }

    /// The fraction of a step carried, in `(-1, 1)` (up to rounding slack).
    pub fn carry(&self) -> f64 {
        self.carry
    }

    /// Drop the carried fraction.
    pub fn reset(&mut self) {
        self.carry = 0.0;
    }

    /// The whole steps due after running at `rate` steps/s for `dt` seconds (signed).
    /// Non-finite input yields 0 and clears the carry.
    pub fn advance(&mut self, rate: f64, dt: f64) -> i64 {
        let total = self.carry + rate * dt;
        if !total.is_finite() {
            self.carry = 0.0;
            return 0;
        }
        // A step due within rounding noise of a whole number is taken now: 100 steps/s
        // for 1000 ticks of 1 ms gives exactly 100 steps, not 99 and a carry of 0.99999.
        let whole = libm::trunc(total + STEP_ROUNDING_SLACK.copysign(total));
        self.carry = total - whole;
        whole as i64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn collect(ramp: &Ramp, n: u64) -> Vec<f64> {
        ramp.profile(n).collect()
    }

    #[test]
    fn ramp_yields_exactly_the_requested_steps() {
        let ramp = Ramp::new(500.0, 2000.0).unwrap();
        for n in [0u64, 1, 2, 3, 10, 62, 63, 64, 65, 1000] {
            let p = ramp.profile(n);
            assert_eq!(p.len(), n as usize);
            assert_eq!(p.count(), n as usize);
        }
    }

    #[test]
    fn ramp_is_symmetric() {
        let ramp = Ramp::new(800.0, 3000.0).unwrap();
        for n in [1u64, 2, 7, 100, 501] {
            let v = collect(&ramp, n);
            let mut r = v.clone();
            r.reverse();
            assert_eq!(v, r, "n = {n}");
        }
    }

    #[test]
    fn ramp_never_exceeds_max_rate() {
        let ramp = Ramp::new(1000.0, 5000.0).unwrap();
        for n in [1u64, 5, 50, 199, 200, 201, 2000] {
            for dt in collect(&ramp, n) {
                assert!(
                    1.0 / dt <= 1000.0 * (1.0 + 1e-12),
                    "n={n} rate={}",
                    1.0 / dt
                );
            }
        }
    }

    #[test]
    fn ramp_cruises_at_max_rate_for_long_moves() {
        // 100 steps to accelerate (v^2 / 2a = 1000^2 / 10000).
        let ramp = Ramp::new(1000.0, 5000.0).unwrap();
        let v = collect(&ramp, 1000);
        for dt in &v[101..899] {
            assert!((dt - 1e-3).abs() < 1e-12, "{dt}");
        }
        // Acceleration: step k at sqrt(2k/a).
        assert!((v[0] - (2.0f64 / 5000.0).sqrt()).abs() < 1e-15);
        let t3: f64 = v[..3].iter().sum();
        assert!((t3 - (6.0f64 / 5000.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn ramp_total_time_matches_trapezoid() {
        // t = 2 v/a + (n - v^2/a) / v = 0.4 + (1000 - 200)/1000 = 1.2 s
        let ramp = Ramp::new(1000.0, 5000.0).unwrap();
        let sum: f64 = collect(&ramp, 1000).iter().sum();
        assert!((sum - 1.2).abs() < 1e-9, "{sum}");
        assert!((ramp.duration(1000) - 1.2).abs() < 1e-12);
    }

    #[test]
    fn short_moves_are_triangular() {
        // 40 steps < 2 * 100: peak sqrt(a n) = sqrt(200000) ~ 447 steps/s.
        let ramp = Ramp::new(1000.0, 5000.0).unwrap();
        let p = ramp.profile(40);
        assert!(p.is_triangular());
        assert!(!ramp.profile(200).is_triangular());
        assert!((p.peak_rate() - (5000.0f64 * 40.0).sqrt()).abs() < 1e-9);
        let v: Vec<f64> = p.collect();
        for w in v[..20].windows(2) {
            assert!(w[1] < w[0], "not accelerating: {w:?}");
        }
        for w in v[20..].windows(2) {
            assert!(w[1] > w[0], "not decelerating: {w:?}");
        }
        // Time to the middle: sqrt(2 * 20 / a).
        let half: f64 = v[..20].iter().sum();
        assert!((half - (40.0f64 / 5000.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn single_step_move_takes_two_sqrt_one_over_a() {
        let ramp = Ramp::new(1000.0, 400.0).unwrap();
        let v = collect(&ramp, 1);
        assert_eq!(v.len(), 1);
        assert!((v[0] - 2.0 / 20.0).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn ramp_rejects_bad_parameters() {
        assert_eq!(Ramp::new(0.0, 1.0).unwrap_err().name, "ramp.max_rate");
        assert_eq!(Ramp::new(1.0, f64::NAN).unwrap_err().name, "ramp.accel");
    }

    #[test]
    fn rate_limiter_limits_rate_and_acceleration() {
        let mut l = RateLimiter::new(100.0, 50.0).unwrap();
        assert_eq!(l.update(1000.0, 0.5), 25.0);
        assert_eq!(l.update(1000.0, 1.0), 75.0);
        assert_eq!(l.update(1000.0, 1.0), 100.0);
        assert_eq!(l.update(-100.0, 1.0), 50.0);
        assert_eq!(l.update(f64::NAN, 10.0), 0.0);
        assert_eq!(l.update(10.0, -1.0), 0.0);
    }

    #[test]
    fn accumulator_carries_fractions_without_drift() {
        let mut acc = StepAccumulator::new();
        let total: i64 = (0..10_000).map(|_| acc.advance(333.3, 0.001)).sum();
        assert!((total - 3333).abs() <= 1, "{total}");
        assert!(acc.carry().abs() < 1.0);
    }

    #[test]
    fn accumulator_is_exact_for_whole_totals() {
        let mut acc = StepAccumulator::new();
        let total: i64 = (0..1000).map(|_| acc.advance(100.0, 0.001)).sum();
        assert_eq!(total, 100);
        let mut acc = StepAccumulator::new();
        let total: i64 = (0..1000).map(|_| acc.advance(-100.0, 0.001)).sum();
        assert_eq!(total, -100);
    }

    #[test]
    fn accumulator_is_symmetric_in_direction() {
        let mut f = StepAccumulator::new();
        let mut r = StepAccumulator::new();
        for _ in 0..1000 {
            assert_eq!(f.advance(0.7, 1.0), -r.advance(-0.7, 1.0));
        }
    }

    #[test]
    fn microstep_tables_match_the_datasheets() {
        use Microstep::*;
        let a: Vec<_> = [Full, Half, Quarter, Eighth, Sixteenth, ThirtySecond]
            .map(|m| ModeTable::A4988.levels(m))
            .to_vec();
        assert_eq!(
            a,
            vec![
                Some([false, false, false]),
                Some([true, false, false]),
                Some([false, true, false]),
                Some([true, true, false]),
                Some([true, true, true]),
                None
            ]
        );
        assert_eq!(
            ModeTable::Drv8825.levels(Sixteenth),
            Some([false, false, true])
        );
        assert_eq!(
            ModeTable::Drv8825.levels(ThirtySecond),
            Some([true, false, true])
        );
    }

    #[test]
    fn sequences_have_the_documented_patterns() {
        assert_eq!(Sequence::Wave.patterns(), &[A, B, C, D]);
        assert_eq!(Sequence::Full.patterns(), &[AB, BC, CD, DA]);
        assert_eq!(Sequence::Half.steps_per_cycle(), 8);
        assert_eq!(Sequence::Half.pattern(9), AB);
    }
}
