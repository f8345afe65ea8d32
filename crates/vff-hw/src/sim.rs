//! Emulated hardware for hardware-in-the-loop runs: the real driver stack
//! ([`Srf08`](crate::srf08::Srf08), [`Uln2003`](crate::stepper::Uln2003) /
//! [`StepDir`](crate::stepper::StepDir), [`Turret`](crate::turret::Turret),
//! [`DiffDrive`](crate::drive::DiffDrive)) and the real [`Robot`](crate::robot::Robot) loop run
//! against emulated parts that speak the same bus and pin protocols as the real ones, in a
//! simulated world, on a simulated clock that jumps instead of sleeping.
//!
//! A [`SimRig`] is the emulated robot. It hands out
//! - [`SimI2c`]: an I2C bus with an emulated **SRF-08** on it (register level, see below);
//! - [`SimPin`]s: output pins wired to emulated **stepper motors** (a 4-phase unipolar
//!   motor decodes its coil patterns, a STEP/DIR driver its step pulses, direction,
//!   enable and microstep pins) for the turret and the two wheels;
//! - [`SimClock`] (the [`Clock`] of the loop) and [`SimDelay`] (the pulse timing delays of
//!   a STEP/DIR driver), which advance the shared simulated time.
//!
//! The robot's **true pose** integrates from the wheel motors' decoded steps (each step an
//! exact arc of one wheel), so the odometry equals the truth unless steps are missed. The
//! true turret angle is the turret motor's position. Collisions with the world's obstacles
//! are checked whenever the clock advances; a robot that touches an obstacle stops there
//! (its wheels slip) and the collision is recorded.
//!
//! # The emulated SRF-08
//!
//! Same register map as the part (and the [`crate::srf08`] driver): writes to register 0
//! are commands (0x50 / 0x51 / 0x52 ranging in inches / cm / us, 0x53..0x55 ANN mode, the
//! address change sequence 0xA0, 0xAA, 0xA5, new 8-bit address), register 1 is the max gain
//! (0..=31), register 2 the range register; reads of register 0 give the software revision,
//! 1 the light sensor (a constant), 2..=35 the echoes as big-endian words (0 = no echo) or,
//! in ANN mode, the first echo and 32 bins. Multi-byte writes and reads auto-increment the
//! register pointer; a read without a register write continues from the pointer. Writes to
//! the general call address 0 are commands too.
//!
//! A ranging takes `1 ms + 2 R / c` of simulated time, `R` the range register's maximum
//! range `(N + 1) x 43 mm` and `c` = 343 m/s (65.2 ms at the power-up setting), whatever it
//! hears. Meanwhile reads return 0xFF (or, with [`BusyBehaviour::Nack`], nothing is
//! acknowledged) and writes are not acknowledged. The echoes are computed at the ping, from
//! the true pose and the true turret bearing, with [`SonarModel::measure_echoes`]: the pure
//! simulator's sensor model (by default the acoustic one: specular surfaces, edges, corners,
//! the beam pattern), its echo list, noise and losses. Echoes beyond the range register's range are not
//! heard, and neither are echoes beyond the gain's reach, modelled (an emulation choice,
//! not a datasheet figure) as `11.008 m x sqrt(g / 1025)` with `g` the analogue gain of the
//! gain register (94 at 0 up to 1025 at 31, the table of the Linux `srf08` driver).
//!
//! # Faults
//!
//! [`Faults`] can be changed at any time ([`SimRig::set_faults`]): NACKs and bus errors at
//! random, dropped echoes, echo registers stuck at their values, a ranging that never ends,
//! a dead sensor, missed motor steps (the true pose diverges from the odometry) and a
//! failing pin write.

use core::cell::RefCell;
use core::f64::consts::TAU;
use core::fmt;
use core::time::Duration;
use std::rc::Rc;
use std::time::Instant;
use std::vec::Vec;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::i2c::{self, ErrorKind, I2c, NoAcknowledgeSource, Operation};
use vff_core::ParamError;
use vff_core::error::{in_range, positive};
use vff_core::math::{Pose2, Vec2, sin_cos, wrap_angle};
use vff_core::sonar::{SimRng, SonarModel};
use vff_core::world::World;

use crate::config::{BuildError, Config, ConfiguredRobot, MotorWiring};
use crate::robot::{AnyStepper, Clock};
use crate::stepper::{DriverTiming, ModeTable, Sequence};

// ---------------------------------------------------------------------------------------
// Configuration
// ---------------------------------------------------------------------------------------

/// One of the three emulated motors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MotorId {
    /// The sonar turret.
    Turret,
    /// The left wheel.
    Left,
    /// The right wheel.
    Right,
}

impl MotorId {
    /// All three, turret first.
    pub const ALL: [MotorId; 3] = [MotorId::Turret, MotorId::Left, MotorId::Right];

    const fn index(self) -> usize {
        match self {
            MotorId::Turret => 0,
            MotorId::Left => 1,
            MotorId::Right => 2,
        }
    }
}

/// How an emulated motor is driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorDriver {
    /// A 4-phase unipolar motor through a ULN2003: coil inputs IN1..IN4 (A..D). The rotor
    /// starts aligned with the first pattern of `sequence`, where the
    /// [`Uln2003`](crate::stepper::Uln2003) driver
    /// starts too.
    Unipolar {
        /// The sequence the driver will use (sets the rotor's start phase only; any
        /// sequence is decoded).
        sequence: Sequence,
    },
    /// A STEP/DIR driver chip: STEP rising edges move the motor in the DIR direction
    /// (high = forward) by the microstep the mode pins select.
    StepDir {
        /// The chip's microstep pin table.
        table: ModeTable,
        /// Whether an active-low ENABLE pin is wired (else the driver is always on). The
        /// pin starts high (disabled), as with a pull-up.
        enable: bool,
        /// Whether an active-low SLEEP pin is wired (else SLEEP is tied high and the chip
        /// is always awake). The pin starts low (asleep); after it goes high the chip
        /// ignores STEP pulses for its wake time (the charge pump's start-up: 1 ms for the
        /// A4988 table, 1.7 ms for the DRV8825's), counted in [`MotorState::ignored_pulses`].
        sleep: bool,
        /// Whether the three microstep pins are wired (else full steps).
        mode_pins: bool,
    },
}

/// An emulated motor and what it turns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorSpec {
    /// How it is driven.
    pub driver: MotorDriver,
    /// Motor full steps per turn of the output (wheel or turret), gearbox included
    /// (2048 for a 28BYJ-48, 200 for a 1.8 degree motor on a direct drive).
    pub full_steps_per_turn: f64,
    /// The output turns backwards for a forward step (a mirrored wheel motor).
    pub reversed: bool,
}

/// How the emulated SRF-08 answers while it is ranging.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BusyBehaviour {
    /// Nothing is acknowledged: the part ignores the bus while it ranges, so a hardware
    /// I2C master sees no acknowledge at the address phase (reported as
    /// [`BusEmulation::nack`] says). The real part's behaviour, and the default.
    #[default]
    Nack,
    /// Reads return 0xFF, as a bit-banged master that ignores the missing acknowledge sees
    /// them (nothing drives the bus; the pull-ups read high). Writes are not acknowledged.
    AllOnes,
}

/// How the emulated bus reports a transfer that no device acknowledged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NackReport {
    /// As a Raspberry Pi does through linux-embedded-hal 0.5: `i2c-bcm2835` fails the
    /// transfer with `EREMOTEIO`, which the HAL maps to [`ErrorKind::Other`] (it maps only
    /// `ENXIO` and `ENODEV` to a NACK). The default: the driver must not rely on the kind.
    #[default]
    Other,
    /// As [`ErrorKind::NoAcknowledge`] of the address (a HAL that decodes the NACK, such as
    /// this crate's [`crate::linux::I2cBus`] on a Pi).
    NoAcknowledge,
}

impl NackReport {
    fn error(self) -> SimI2cError {
        SimI2cError(match self {
            NackReport::Other => ErrorKind::Other,
            NackReport::NoAcknowledge => ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address),
        })
    }
}

/// The emulated I2C bus: its clock and how it reports a NACK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusEmulation {
    /// SCL frequency, Hz (default 100 kHz, the Raspberry Pi's default): every transaction
    /// advances the simulated clock by its bits at this rate (see [`i2c_bits`]). 0 = no bus
    /// time.
    pub clock_hz: f64,
    /// How a NACK is reported (default [`NackReport::Other`]).
    pub nack: NackReport,
}

impl Default for BusEmulation {
    fn default() -> Self {
        Self {
            clock_hz: 100_000.0,
            nack: NackReport::default(),
        }
    }
}

/// The bit times of one I2C transaction of `ops` on the bus: a start condition, per
/// operation its address byte and its data bytes of 9 bits each (8 data, 1 acknowledge), a
/// repeated start between operations, and the stop. `acked = false` is a transaction whose
/// address was not acknowledged: start, address, stop.
pub fn i2c_bits(ops: &[usize], acked: bool) -> u64 {
    if !acked {
        return 1 + 9 + 1;
    }
    let data: u64 = ops.iter().map(|&n| 9 * (1 + n as u64)).sum();
    let restarts = ops.len().saturating_sub(1) as u64;
    1 + data + restarts + 1
}

/// The emulated SRF-08's identity and acoustics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Srf08Emulation {
    /// 7-bit address at power-up, 0x70..=0x7F (default 0x70).
    pub address: u8,
    /// Software revision (register 0), not 0xFF (default 11).
    pub revision: u8,
    /// Light sensor reading (register 1; default 128).
    pub light: u8,
    /// Answer while ranging.
    pub busy: BusyBehaviour,
    /// Beam width, sub-rays, minimum range, noise and echo losses; its `max_range` and
    /// `quantum` are replaced by the range and gain registers and the result unit.
    pub sonar: SonarModel,
    /// Seed of the sonar noise.
    pub seed: u64,
}

impl Default for Srf08Emulation {
    fn default() -> Self {
        Self {
            address: 0x70,
            revision: 11,
            light: 128,
            busy: BusyBehaviour::Nack,
            sonar: SonarModel::default(),
            seed: 0,
        }
    }
}

/// A failing pin write to inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PinFailure {
    /// The motor whose next pin write fails (once; the pin keeps its level).
    pub motor: MotorId,
}

/// Injected faults. All off by default; change them during a run with
/// [`SimRig::set_faults`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Probability that an I2C transaction is not acknowledged (address NACK).
    pub nack_probability: f64,
    /// Probability that an I2C transaction fails with a bus error.
    pub bus_error_probability: f64,
    /// Probability that a ranging hears nothing (all echoes 0).
    pub dropped_echo_probability: f64,
    /// Rangings no longer update the echo registers: they keep what they hold now.
    pub stuck_echo: bool,
    /// A ranging started from now on never finishes (register 0 stays 0xFF).
    pub stuck_busy: bool,
    /// The sensor is dead: no transaction is acknowledged.
    pub dead_sensor: bool,
    /// Every n-th step of each motor (turret, left, right) is missed by the rotor; 0 = none.
    pub missed_step_every: [u32; 3],
    /// A pin write to fail.
    pub pin_failure: Option<PinFailure>,
}

impl Faults {
    /// Check the probabilities; errors name `faults.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, p) in [
            ("faults.nack_probability", self.nack_probability),
            ("faults.bus_error_probability", self.bus_error_probability),
            (
                "faults.dropped_echo_probability",
                self.dropped_echo_probability,
            ),
        ] {
            let _ = in_range(name, p, 0.0, 1.0, "a probability in [0, 1]")?;
        }
        Ok(())
    }
}

/// Everything a [`SimRig`] is built from.
#[derive(Debug, Clone)]
pub struct RigConfig {
    /// The world of obstacles.
    pub world: World,
    /// The robot's true start pose, m and rad.
    pub start: Pose2,
    /// Radius of the robot's disc footprint, m (for collisions).
    pub robot_radius: f64,
    /// True wheel radius, m.
    pub wheel_radius: f64,
    /// True track width (distance between the wheels' contact points), m.
    pub track_width: f64,
    /// The turret motor.
    pub turret: MotorSpec,
    /// The left wheel motor.
    pub left: MotorSpec,
    /// The right wheel motor.
    pub right: MotorSpec,
    /// The SRF-08.
    pub srf08: Srf08Emulation,
    /// The I2C bus.
    pub bus: BusEmulation,
    /// Faults from the start.
    pub faults: Faults,
}

impl RigConfig {
    /// Check every field; errors name `sim.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("sim.start.x", self.start.x),
            ("sim.start.y", self.start.y),
            ("sim.start.theta", self.start.theta),
        ] {
            if !v.is_finite() {
                return Err(ParamError::new(name, v, "a finite number"));
            }
        }
        let _ = positive("sim.robot_radius", self.robot_radius)?;
        let _ = positive("sim.wheel_radius", self.wheel_radius)?;
        let _ = positive("sim.track_width", self.track_width)?;
        for (name, m) in [
            ("sim.turret.full_steps_per_turn", &self.turret),
            ("sim.left.full_steps_per_turn", &self.left),
            ("sim.right.full_steps_per_turn", &self.right),
        ] {
            let _ = positive(name, m.full_steps_per_turn)?;
        }
        if !(0x70..=0x7F).contains(&self.srf08.address) {
            return Err(ParamError::new(
                "sim.srf08.address",
                f64::from(self.srf08.address),
                "a 7-bit address in 0x70..=0x7F",
            ));
        }
        if self.srf08.revision == 0xFF {
            return Err(ParamError::new(
                "sim.srf08.revision",
                255.0,
                "a revision other than 0xFF (which means busy)",
            ));
        }
        self.srf08.sonar.validate()?;
        if !(self.bus.clock_hz.is_finite() && self.bus.clock_hz >= 0.0) {
            return Err(ParamError::new(
                "sim.bus.clock_hz",
                self.bus.clock_hz,
                "a clock frequency in Hz >= 0 (0: no bus time)",
            ));
        }
        self.faults.validate()
    }
}

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// The error of the emulated I2C bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimI2cError(pub ErrorKind);

impl i2c::Error for SimI2cError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

impl fmt::Display for SimI2cError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "emulated I2C: {:?}", self.0)
    }
}

impl core::error::Error for SimI2cError {}

/// The error of an emulated pin whose write was made to fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimPinError {
    /// The motor the pin belongs to.
    pub motor: MotorId,
}

impl digital::Error for SimPinError {
    fn kind(&self) -> digital::ErrorKind {
        digital::ErrorKind::Other
    }
}

impl fmt::Display for SimPinError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "emulated {:?} motor pin write failed", self.motor)
    }
}

impl core::error::Error for SimPinError {}

// ---------------------------------------------------------------------------------------
// The motors
// ---------------------------------------------------------------------------------------

/// Half steps per full step of a unipolar motor (positions count half steps).
const UNIPOLAR_UNITS: f64 = 2.0;
/// 1/32 steps per full step of a STEP/DIR motor (positions count 1/32 steps).
const STEP_DIR_UNITS: f64 = 32.0;

/// Which pin of a motor a [`SimPin`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PinRole {
    /// Coil input IN1..IN4 (0..=3) of a unipolar motor.
    Coil(u8),
    /// STEP.
    Step,
    /// DIR.
    Dir,
    /// Active-low ENABLE.
    Enable,
    /// Active-low SLEEP.
    Sleep,
    /// Microstep pin MS1..MS3 / MODE0..MODE2 (0..=2).
    Mode(u8),
    /// Wired to nothing: writes succeed and do nothing.
    Unwired,
}

impl PinRole {
    fn slot(self) -> usize {
        match self {
            PinRole::Coil(i) => usize::from(i.min(3)),
            PinRole::Step => 0,
            PinRole::Dir => 1,
            PinRole::Enable => 2,
            PinRole::Mode(i) => 3 + usize::from(i.min(2)),
            PinRole::Sleep => 6,
            // Never stored (see `Motor::set`).
            PinRole::Unwired => 0,
        }
    }
}

/// The half-step phase (0 = A, 1 = AB, ..., 7 = DA) of an energised coil pattern; `None`
/// for all off or a pattern that is no phase (three coils, opposite coils).
fn phase_of(coils: [bool; 4]) -> Option<Option<i64>> {
    let phase = match coils {
        [false, false, false, false] => return Some(None),
        [true, false, false, false] => 0,
        [true, true, false, false] => 1,
        [false, true, false, false] => 2,
        [false, true, true, false] => 3,
        [false, false, true, false] => 4,
        [false, false, true, true] => 5,
        [false, false, false, true] => 6,
        [true, false, false, true] => 7,
        _ => return None,
    };
    Some(Some(phase))
}

/// The microstep divisor selected by mode pin levels, from the chips' datasheets.
fn microstep_divisor(table: ModeTable, levels: [bool; 3]) -> u32 {
    match (table, levels) {
        (_, [false, false, false]) => 1,
        (_, [true, false, false]) => 2,
        (_, [false, true, false]) => 4,
        (_, [true, true, false]) => 8,
        (ModeTable::A4988, [true, true, true]) => 16,
        // A4988 combinations the datasheet leaves undefined: the part steps in full steps.
        (ModeTable::A4988, _) => 1,
        (ModeTable::Drv8825, [false, false, true]) => 16,
        (ModeTable::Drv8825, _) => 32,
    }
}

/// The wake time of a STEP/DIR chip after SLEEP goes high, s, by its pin table.
fn wake_time(table: ModeTable) -> f64 {
    let timing = match table {
        ModeTable::A4988 => DriverTiming::A4988,
        ModeTable::Drv8825 => DriverTiming::DRV8825,
    };
    f64::from(timing.wake_ns) * 1e-9
}

#[derive(Debug, Clone)]
struct Motor {
    spec: MotorSpec,
    levels: [bool; 7],
    /// STEP/DIR with a SLEEP pin: when SLEEP last went high, s (`None` while asleep).
    woke_at: Option<f64>,
    /// Unipolar: the field's half-step phase.
    phase: i64,
    /// Position the driver commanded, units.
    commanded: i64,
    /// Position the rotor reached, units (differs after missed steps).
    position: i64,
    steps: u64,
    missed: u64,
    invalid_patterns: u64,
    ignored_pulses: u64,
    last_step_time: Option<f64>,
}

impl Motor {
    fn new(spec: MotorSpec) -> Self {
        let mut levels = [false; 7];
        let phase = match spec.driver {
            MotorDriver::Unipolar { sequence } => {
                // The rotor rests where the driver's phase 0 pattern holds it.
                let first = sequence.pattern(0);
                phase_of(first).flatten().unwrap_or(0)
            }
            MotorDriver::StepDir { enable, .. } => {
                if enable {
                    levels[PinRole::Enable.slot()] = true;
                }
                0
            }
        };
        Self {
            spec,
            levels,
            woke_at: None,
            phase,
            commanded: 0,
            position: 0,
            steps: 0,
            missed: 0,
            invalid_patterns: 0,
            ignored_pulses: 0,
            last_step_time: None,
        }
    }

    fn units_per_turn(&self) -> f64 {
        let per_full = match self.spec.driver {
            MotorDriver::Unipolar { .. } => UNIPOLAR_UNITS,
            MotorDriver::StepDir { .. } => STEP_DIR_UNITS,
        };
        per_full * self.spec.full_steps_per_turn
    }

    /// The output angle, rad (unwrapped; sign per `reversed`).
    fn angle(&self) -> f64 {
        let a = self.position as f64 / self.units_per_turn() * TAU;
        if self.spec.reversed { -a } else { a }
    }

    fn energised(&self) -> bool {
        match self.spec.driver {
            MotorDriver::Unipolar { .. } => self.levels[..4].iter().any(|&l| l),
            MotorDriver::StepDir { enable, sleep, .. } => {
                (!enable || !self.levels[PinRole::Enable.slot()])
                    && (!sleep || self.levels[PinRole::Sleep.slot()])
            }
        }
    }

    /// Apply a pin level at `time` (s); the units the rotor moved (signed) if it was a
    /// step.
    fn set(&mut self, role: PinRole, high: bool, time: f64) -> Option<i64> {
        if role == PinRole::Unwired {
            return None;
        }
        let slot = role.slot();
        let old = self.levels[slot];
        self.levels[slot] = high;
        match self.spec.driver {
            MotorDriver::Unipolar { .. } => {
                if !matches!(role, PinRole::Coil(_)) || old == high {
                    return None;
                }
                let coils = [
                    self.levels[0],
                    self.levels[1],
                    self.levels[2],
                    self.levels[3],
                ];
                match phase_of(coils) {
                    Some(Some(p)) => {
                        let d = (p - self.phase).rem_euclid(8);
                        self.phase = p;
                        match d {
                            0 => None,
                            4 => {
                                // Opposite phase: the rotor cannot tell which way to go.
                                self.invalid_patterns += 1;
                                None
                            }
                            d if d > 4 => Some(d - 8),
                            d => Some(d),
                        }
                    }
                    Some(None) => None,
                    None => {
                        self.invalid_patterns += 1;
                        None
                    }
                }
            }
            MotorDriver::StepDir {
                table,
                sleep,
                mode_pins,
                ..
            } => {
                if role == PinRole::Sleep && sleep && old != high {
                    self.woke_at = high.then_some(time);
                }
                if role != PinRole::Step || old || !high {
                    return None;
                }
                let waking = sleep && self.woke_at.is_none_or(|t| time < t + wake_time(table));
                if !self.energised() || waking {
                    self.ignored_pulses += 1;
                    return None;
                }
                let divisor = if mode_pins {
                    microstep_divisor(table, [self.levels[3], self.levels[4], self.levels[5]])
                } else {
                    1
                };
                let units = (STEP_DIR_UNITS as i64) / i64::from(divisor);
                let forward = self.levels[PinRole::Dir.slot()];
                Some(if forward { units } else { -units })
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// The SRF-08
// ---------------------------------------------------------------------------------------

/// Number of readable registers, 0..=35.
const SRF_REGISTERS: usize = 36;
/// First echo register.
const SRF_FIRST_ECHO: usize = 2;
/// First ANN bin register.
const SRF_FIRST_BIN: usize = 4;
/// Echo slots.
const SRF_ECHOES: usize = vff_core::sonar::MAX_ECHOES;
/// Speed of sound of the emulation, m/s.
const SOUND: f64 = 343.0;
/// Range register step, m.
const RANGE_STEP: f64 = 0.043;
/// Range of the power-up range register (255), m.
const FULL_RANGE: f64 = 256.0 * RANGE_STEP;
/// The analogue gain of each max gain register value (the Linux `srf08` driver's table).
const ANALOGUE_GAIN: [f64; 32] = [
    94.0, 97.0, 100.0, 103.0, 107.0, 110.0, 114.0, 118.0, 123.0, 128.0, 133.0, 139.0, 145.0, 152.0,
    159.0, 168.0, 177.0, 187.0, 199.0, 212.0, 227.0, 245.0, 265.0, 288.0, 317.0, 352.0, 395.0,
    450.0, 524.0, 626.0, 777.0, 1025.0,
];

/// The unit of a ranging command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SrfUnit {
    Inches,
    Centimetres,
    Microseconds,
}

impl SrfUnit {
    fn encode(self, range: f64) -> u16 {
        let v = match self {
            SrfUnit::Inches => (range / 0.0254 + 1e-9).floor(),
            SrfUnit::Centimetres => (range * 100.0 + 1e-9).floor(),
            SrfUnit::Microseconds => (2.0 * range / SOUND * 1e6).round(),
        };
        // 0 would mean "no echo" and 0xFFFF "busy".
        v.clamp(1.0, 65534.0) as u16
    }
}

#[derive(Debug, Clone)]
struct Sonar {
    config: Srf08Emulation,
    address: u8,
    gain: u8,
    range: u8,
    registers: [u8; SRF_REGISTERS],
    busy_until: Option<f64>,
    pending: Option<[u8; SRF_REGISTERS]>,
    pointer: usize,
    unlock: u8,
    rng: SimRng,
    rangings: u64,
    transactions: u64,
    refused: u64,
}

impl Sonar {
    fn new(config: Srf08Emulation) -> Self {
        let mut registers = [0u8; SRF_REGISTERS];
        registers[0] = config.revision;
        registers[1] = config.light;
        Self {
            config,
            address: config.address,
            gain: 31,
            range: 255,
            registers,
            busy_until: None,
            pending: None,
            pointer: 0,
            unlock: 0,
            rng: SimRng::new(config.seed),
            rangings: 0,
            transactions: 0,
            refused: 0,
        }
    }

    fn max_range(&self) -> f64 {
        (f64::from(self.range) + 1.0) * RANGE_STEP
    }

    fn gain_reach(&self) -> f64 {
        let g = ANALOGUE_GAIN
            .get(usize::from(self.gain))
            .copied()
            .unwrap_or(1025.0);
        FULL_RANGE * (g / 1025.0).sqrt()
    }

    /// Finish a ranging whose time has come.
    fn update(&mut self, now: f64) {
        if let Some(until) = self.busy_until
            && now >= until
        {
            self.busy_until = None;
            if let Some(regs) = self.pending.take() {
                self.registers = regs;
            }
        }
    }

    fn is_busy(&self) -> bool {
        self.busy_until.is_some()
    }
}

// ---------------------------------------------------------------------------------------
// The rig
// ---------------------------------------------------------------------------------------

/// A collision of the robot's disc with an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// Simulated time, s.
    pub time: f64,
    /// The robot's true position, m.
    pub position: Vec2,
}

/// A snapshot of one emulated motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorState {
    /// The rotor's position in its units: half steps (unipolar) or 1/32 steps (STEP/DIR).
    pub position: i64,
    /// The position the driver commanded (differs from `position` after missed steps).
    pub commanded: i64,
    /// The output's angle, rad (unwrapped).
    pub angle: f64,
    /// Whether any coil is powered / the driver is enabled.
    pub energised: bool,
    /// Steps decoded.
    pub steps: u64,
    /// Steps the rotor missed (fault injection).
    pub missed: u64,
    /// Coil patterns that are no step (three coils, opposite phases).
    pub invalid_patterns: u64,
    /// STEP pulses ignored because the driver was disabled, asleep, or still waking up.
    pub ignored_pulses: u64,
    /// Simulated time of the last step, s.
    pub last_step_time: Option<f64>,
    /// The pin levels: coils A..D (unipolar) or STEP, DIR, ENABLE, MS1..MS3, SLEEP.
    pub levels: [bool; 7],
}

/// A snapshot of the emulated SRF-08.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorState {
    /// Its current 7-bit address.
    pub address: u8,
    /// Max gain register.
    pub gain: u8,
    /// Range register.
    pub range: u8,
    /// Whether it is ranging.
    pub busy: bool,
    /// Rangings started.
    pub rangings: u64,
    /// Transactions addressed to it or the general call address.
    pub transactions: u64,
    /// Transactions refused (NACK or bus error, injected or busy).
    pub refused: u64,
}

#[derive(Debug)]
struct State {
    time: f64,
    world: World,
    robot_radius: f64,
    wheel_radius: f64,
    track_width: f64,
    pose: Pose2,
    motors: [Motor; 3],
    sonar: Sonar,
    bus: BusEmulation,
    /// Simulated time spent on the bus so far, s.
    bus_time: f64,
    faults: Faults,
    fault_rng: SimRng,
    collision: Option<Collision>,
    min_clearance: f64,
    checked_pose: Option<Pose2>,
    static_world: bool,
    trace_interval: Option<f64>,
    trace: Vec<(f64, Pose2)>,
    /// Set by [`SimRig::follow_wall_clock`]: the machine's clock at simulated time `.1`.
    wall: Option<(Instant, f64)>,
}

impl State {
    /// The simulated time the machine's clock says, when the rig follows it.
    fn wall_now(&self) -> Option<f64> {
        self.wall
            .map(|(origin, at)| at + origin.elapsed().as_secs_f64())
    }

    /// On the machine's clock: spin until it reaches simulated time `t` (a pulse delay or a
    /// bus transfer takes its time, as on the hardware).
    fn wait_wall(&self, t: f64) {
        while self.wall_now().is_some_and(|w| w < t) {
            core::hint::spin_loop();
        }
    }

    fn motor(&self, id: MotorId) -> &Motor {
        &self.motors[id.index()]
    }

    fn turret_bearing(&self) -> f64 {
        self.motor(MotorId::Turret).angle()
    }

    /// Roll wheel `id` by `units` (rotor units) and integrate the true pose over the arc.
    fn roll(&mut self, id: MotorId, units: i64) {
        if self.collision.is_some() {
            return;
        }
        let m = self.motor(id);
        let mut dphi = units as f64 / m.units_per_turn() * TAU;
        if m.spec.reversed {
            dphi = -dphi;
        }
        let ds = dphi * self.wheel_radius;
        let (dl, dr) = match id {
            MotorId::Left => (ds, 0.0),
            MotorId::Right => (0.0, ds),
            MotorId::Turret => return,
        };
        self.pose = arc(self.pose, dl, dr, self.track_width);
    }

    /// A pin write of `motor`.
    fn pin(&mut self, id: MotorId, role: PinRole, high: bool) -> Result<(), SimPinError> {
        if self.faults.pin_failure.is_some_and(|f| f.motor == id) {
            self.faults.pin_failure = None;
            return Err(SimPinError { motor: id });
        }
        let time = self.time;
        let every = self.faults.missed_step_every[id.index()];
        let motor = &mut self.motors[id.index()];
        let Some(units) = motor.set(role, high, time) else {
            return Ok(());
        };
        motor.steps += 1;
        motor.commanded += units;
        motor.last_step_time = Some(time);
        if every > 0 && motor.steps.is_multiple_of(u64::from(every)) {
            motor.missed += 1;
            return Ok(());
        }
        motor.position += units;
        self.roll(id, units);
        Ok(())
    }

    /// Advance the clock to `t` and check for a collision at the new time.
    fn advance_to(&mut self, t: f64) {
        if t > self.time {
            self.time = t;
        }
        self.sonar.update(self.time);
        self.check_collision();
        if let Some(dt) = self.trace_interval {
            let due = self.trace.last().is_none_or(|(t0, _)| self.time - t0 >= dt);
            if due {
                self.trace.push((self.time, self.pose));
            }
        }
    }

    fn check_collision(&mut self) {
        if self.collision.is_some() || (self.static_world && self.checked_pose == Some(self.pose)) {
            return;
        }
        self.checked_pose = Some(self.pose);
        let c = self
            .world
            .clearance(self.pose.position(), self.robot_radius, self.time);
        if c < self.min_clearance {
            self.min_clearance = c;
        }
        if c.is_nan() || c <= 0.0 {
            self.collision = Some(Collision {
                time: self.time,
                position: self.pose.position(),
            });
        }
    }

    // ---- the SRF-08 ----

    /// One transaction: its effect at the current time, then the clock advances by its
    /// bits on the bus (the caller waits for the transfer, as on the loop's thread).
    fn i2c(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), SimI2cError> {
        let result = self.i2c_effect(address, ops);
        if self.bus.clock_hz > 0.0 {
            let lengths: Vec<usize> = ops
                .iter()
                .map(|o| match o {
                    Operation::Write(b) => b.len(),
                    Operation::Read(b) => b.len(),
                })
                .collect();
            let bits = i2c_bits(&lengths, result.is_ok());
            let dt = bits as f64 / self.bus.clock_hz;
            self.bus_time += dt;
            let t = self.time + dt;
            self.wait_wall(t);
            self.advance_to(t);
        }
        result
    }

    fn i2c_effect(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), SimI2cError> {
        let now = self.time;
        self.sonar.update(now);
        let general_call = address == 0;
        let nack = Err(self.bus.nack.error());
        if address != self.sonar.address && !general_call {
            return nack;
        }
        self.sonar.transactions += 1;
        if self.faults.dead_sensor {
            self.sonar.refused += 1;
            return nack;
        }
        if self.faults.nack_probability > 0.0
            && self.fault_rng.next_f64() < self.faults.nack_probability
        {
            self.sonar.refused += 1;
            return nack;
        }
        if self.faults.bus_error_probability > 0.0
            && self.fault_rng.next_f64() < self.faults.bus_error_probability
        {
            self.sonar.refused += 1;
            return Err(SimI2cError(ErrorKind::Bus));
        }
        let has_read = ops.iter().any(|o| matches!(o, Operation::Read(_)));
        if general_call && has_read {
            return nack;
        }
        if self.sonar.is_busy() {
            // A write of data (a command, a register value) is not acknowledged; a write of
            // the register pointer alone goes by, and the read after it sees the idle bus.
            let data_write = ops
                .iter()
                .any(|o| matches!(o, Operation::Write(b) if b.len() > 1));
            let refuse = data_write || self.sonar.config.busy == BusyBehaviour::Nack;
            if refuse {
                self.sonar.refused += 1;
                return nack;
            }
            for op in ops.iter_mut() {
                if let Operation::Read(buf) = op {
                    buf.fill(0xFF);
                }
            }
            return Ok(());
        }
        // Adjacent operations of one kind form one transfer (embedded-hal's contract): the
        // first byte of a write transfer sets the register pointer.
        let mut prev_write = false;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(bytes) => {
                    let mut bytes = bytes.iter().copied();
                    if !prev_write && let Some(first) = bytes.next() {
                        self.sonar.pointer = usize::from(first);
                    }
                    for b in bytes {
                        let reg = self.sonar.pointer;
                        self.write_register(reg, b);
                        self.sonar.pointer = reg.saturating_add(1);
                    }
                    prev_write = true;
                }
                Operation::Read(buf) => {
                    for b in buf.iter_mut() {
                        *b = self
                            .sonar
                            .registers
                            .get(self.sonar.pointer)
                            .copied()
                            .unwrap_or(0);
                        self.sonar.pointer = self.sonar.pointer.saturating_add(1);
                    }
                    prev_write = false;
                }
            }
        }
        Ok(())
    }

    fn write_register(&mut self, reg: usize, value: u8) {
        match reg {
            0 => self.command(value),
            1 => self.sonar.gain = value.min(31),
            2 => self.sonar.range = value,
            _ => {}
        }
    }

    fn command(&mut self, value: u8) {
        const UNLOCK: [u8; 3] = [0xA0, 0xAA, 0xA5];
        let step = usize::from(self.sonar.unlock);
        if step == UNLOCK.len() {
            self.sonar.unlock = 0;
            if value & 1 == 0 && value >= 0xE0 {
                self.sonar.address = value >> 1;
                return;
            }
        } else if UNLOCK.get(step) == Some(&value) {
            self.sonar.unlock += 1;
            return;
        } else {
            self.sonar.unlock = u8::from(value == UNLOCK[0]);
            if value == UNLOCK[0] {
                return;
            }
        }
        let (unit, ann) = match value {
            0x50 => (SrfUnit::Inches, false),
            0x51 => (SrfUnit::Centimetres, false),
            0x52 => (SrfUnit::Microseconds, false),
            0x53 => (SrfUnit::Inches, true),
            0x54 => (SrfUnit::Centimetres, true),
            0x55 => (SrfUnit::Microseconds, true),
            _ => return,
        };
        self.start_ranging(unit, ann);
    }

    fn start_ranging(&mut self, unit: SrfUnit, ann: bool) {
        let now = self.time;
        let ranging = 1e-3 + 2.0 * self.sonar.max_range() / SOUND;
        self.sonar.rangings += 1;
        self.sonar.busy_until = Some(if self.faults.stuck_busy {
            f64::INFINITY
        } else {
            now + ranging
        });
        if self.faults.stuck_echo {
            self.sonar.pending = None;
            return;
        }
        let limit = self.sonar.max_range().min(self.sonar.gain_reach());
        let bearing = self.pose.theta + self.turret_bearing();
        let origin = self.pose.position();
        let model = SonarModel {
            max_range: limit,
            quantum: 0.0,
            min_range: self.sonar.config.sonar.min_range.min(limit * 0.5),
            ..self.sonar.config.sonar
        };
        // The same acoustic model as the simulator's sonar, echo list included.
        let all = model.measure_echoes(&self.world, origin, bearing, now, &mut self.sonar.rng);
        let dropped = self.faults.dropped_echo_probability > 0.0
            && self.fault_rng.next_f64() < self.faults.dropped_echo_probability;
        let mut echoes = [0.0f64; SRF_ECHOES];
        let mut n = 0;
        if !dropped {
            for (slot, &d) in echoes.iter_mut().zip(all.as_slice()) {
                *slot = d;
                n += 1;
            }
        }
        let mut regs = self.sonar.registers;
        regs[0] = self.sonar.config.revision;
        regs[1] = self.sonar.config.light;
        for b in regs[SRF_FIRST_ECHO..].iter_mut() {
            *b = 0;
        }
        let word = |regs: &mut [u8; SRF_REGISTERS], slot: usize, v: u16| {
            let at = SRF_FIRST_ECHO + 2 * slot;
            let [hi, lo] = v.to_be_bytes();
            if let Some(r) = regs.get_mut(at) {
                *r = hi;
            }
            if let Some(r) = regs.get_mut(at + 1) {
                *r = lo;
            }
        };
        if ann {
            if n > 0 {
                word(&mut regs, 0, unit.encode(echoes[0]));
            }
            for &d in &echoes[..n] {
                let t_us = 2.0 * d / SOUND * 1e6;
                let bin = (t_us / 2048.0).floor() as usize;
                let strength = (255.0 / (1.0 + d)).round() as u8;
                if let Some(b) = regs.get_mut(SRF_FIRST_BIN + bin) {
                    *b = (*b).max(strength.max(1));
                }
            }
        } else {
            for (slot, &d) in echoes[..n].iter().enumerate() {
                word(&mut regs, slot, unit.encode(d));
            }
        }
        self.sonar.pending = Some(regs);
    }
}

/// The pose after the left and right wheels roll `dl`, `dr` metres: one circular arc.
fn arc(pose: Pose2, dl: f64, dr: f64, track: f64) -> Pose2 {
    let ds = 0.5 * (dl + dr);
    let dtheta = (dr - dl) / track;
    let h = 0.5 * dtheta;
    let chord = if h.abs() < 1e-6 {
        ds * (1.0 - h * h / 6.0)
    } else {
        ds * sin_cos(h).0 / h
    };
    let (s, c) = sin_cos(pose.theta + h);
    Pose2::new(
        pose.x + chord * c,
        pose.y + chord * s,
        wrap_angle(pose.theta + dtheta),
    )
}

/// The emulated robot: world, true pose, motors, SRF-08 and clock, shared by the
/// emulated devices it hands out. Cloning shares the same rig.
#[derive(Debug, Clone)]
pub struct SimRig {
    state: Rc<RefCell<State>>,
}

impl SimRig {
    /// A rig from `config` (validated), at time 0.
    pub fn new(config: RigConfig) -> Result<Self, ParamError> {
        config.validate()?;
        let state = State {
            time: 0.0,
            robot_radius: config.robot_radius,
            wheel_radius: config.wheel_radius,
            track_width: config.track_width,
            pose: config.start,
            motors: [
                Motor::new(config.turret),
                Motor::new(config.left),
                Motor::new(config.right),
            ],
            sonar: Sonar::new(config.srf08),
            bus: config.bus,
            bus_time: 0.0,
            faults: config.faults,
            fault_rng: SimRng::new(config.srf08.seed ^ 0x5eed_fa17),
            collision: None,
            min_clearance: f64::INFINITY,
            checked_pose: None,
            static_world: config
                .world
                .obstacles()
                .iter()
                .all(|o| o.motion().is_static()),
            trace_interval: None,
            trace: Vec::new(),
            wall: None,
            world: config.world,
        };
        let rig = Self {
            state: Rc::new(RefCell::new(state)),
        };
        rig.state.borrow_mut().check_collision();
        Ok(rig)
    }

    /// The I2C bus with the SRF-08 on it.
    pub fn i2c(&self) -> SimI2c {
        SimI2c {
            state: self.state.clone(),
        }
    }

    /// The pin of `motor` in `role`. Pins of roles the motor's driver does not have are
    /// accepted and do nothing.
    pub fn pin(&self, motor: MotorId, role: PinRole) -> SimPin {
        SimPin {
            state: self.state.clone(),
            motor,
            role,
        }
    }

    /// The four coil pins IN1..IN4 of a unipolar `motor`.
    pub fn coil_pins(&self, motor: MotorId) -> [SimPin; 4] {
        [0u8, 1, 2, 3].map(|i| self.pin(motor, PinRole::Coil(i)))
    }

    /// The STEP/DIR pins of `motor`: `(step, dir, enable, [ms1, ms2, ms3])`.
    pub fn step_dir_pins(&self, motor: MotorId) -> (SimPin, SimPin, SimPin, [SimPin; 3]) {
        (
            self.pin(motor, PinRole::Step),
            self.pin(motor, PinRole::Dir),
            self.pin(motor, PinRole::Enable),
            [0u8, 1, 2].map(|i| self.pin(motor, PinRole::Mode(i))),
        )
    }

    /// The loop's clock.
    pub fn clock(&self) -> SimClock {
        SimClock {
            state: self.state.clone(),
        }
    }

    /// A delay that advances the simulated time (for STEP/DIR pulse timing).
    pub fn delay(&self) -> SimDelay {
        SimDelay {
            state: self.state.clone(),
        }
    }

    /// The simulated time, s.
    pub fn time(&self) -> f64 {
        self.state.borrow().time
    }

    /// From now on, let the simulated time follow this machine's monotonic clock, to run
    /// the loop in real time against the emulated hardware (`vff-robot --sim
    /// --report-jitter`): [`SimClock::sleep_until`] really sleeps, and reads of the clock
    /// catch up with the time that has passed; pulse delays and bus transfers spin for
    /// their time. The simulated time then runs at the wall's pace from where it is. Not
    /// for tests: their timing would depend on the machine's load.
    pub fn follow_wall_clock(&self) {
        let mut s = self.state.borrow_mut();
        s.wall = Some((Instant::now(), s.time));
    }

    /// The simulated time spent on the I2C bus so far (at [`BusEmulation::clock_hz`]), s.
    pub fn bus_time(&self) -> f64 {
        self.state.borrow().bus_time
    }

    /// Let `seconds` of simulated time pass at once, as when the loop's thread is held up
    /// (preempted, blocked on a page fault or a slow write): the clock jumps, nothing
    /// moves meanwhile. Non-finite or negative values do nothing.
    pub fn stall(&self, seconds: f64) {
        if seconds.is_finite() && seconds > 0.0 {
            let mut s = self.state.borrow_mut();
            let t = s.time + seconds;
            s.advance_to(t);
        }
    }

    /// The robot's true pose.
    pub fn true_pose(&self) -> Pose2 {
        self.state.borrow().pose
    }

    /// The turret's true angle, rad, robot frame, wrapped into `(-pi, pi]`.
    pub fn turret_angle(&self) -> f64 {
        wrap_angle(self.state.borrow().turret_bearing())
    }

    /// A snapshot of `motor`.
    pub fn motor(&self, motor: MotorId) -> MotorState {
        let s = self.state.borrow();
        let m = s.motor(motor);
        MotorState {
            position: m.position,
            commanded: m.commanded,
            angle: m.angle(),
            energised: m.energised(),
            steps: m.steps,
            missed: m.missed,
            invalid_patterns: m.invalid_patterns,
            ignored_pulses: m.ignored_pulses,
            last_step_time: m.last_step_time,
            levels: m.levels,
        }
    }

    /// Whether any of the three motors is energised.
    pub fn any_motor_energised(&self) -> bool {
        MotorId::ALL.iter().any(|&m| self.motor(m).energised)
    }

    /// A snapshot of the SRF-08.
    pub fn sensor(&self) -> SensorState {
        let s = self.state.borrow();
        SensorState {
            address: s.sonar.address,
            gain: s.sonar.gain,
            range: s.sonar.range,
            busy: s.sonar.is_busy(),
            rangings: s.sonar.rangings,
            transactions: s.sonar.transactions,
            refused: s.sonar.refused,
        }
    }

    /// The first collision, if the robot touched an obstacle.
    pub fn collision(&self) -> Option<Collision> {
        self.state.borrow().collision
    }

    /// The smallest clearance between the robot's disc and the obstacles so far, m.
    pub fn min_clearance(&self) -> f64 {
        self.state.borrow().min_clearance
    }

    /// The injected faults.
    pub fn faults(&self) -> Faults {
        self.state.borrow().faults
    }

    /// Replace the injected faults (validated).
    pub fn set_faults(&self, faults: Faults) -> Result<(), ParamError> {
        faults.validate()?;
        self.state.borrow_mut().faults = faults;
        Ok(())
    }

    /// Record the true pose at most every `interval` s of simulated time (`None` stops).
    pub fn set_trace(&self, interval: Option<f64>) {
        self.state.borrow_mut().trace_interval = interval.filter(|d| d.is_finite() && *d >= 0.0);
    }

    /// The recorded `(time, true pose)` samples.
    pub fn trace(&self) -> Vec<(f64, Pose2)> {
        self.state.borrow().trace.clone()
    }

    /// The world.
    pub fn with_world<R>(&self, f: impl FnOnce(&World) -> R) -> R {
        f(&self.state.borrow().world)
    }
}

/// The emulated I2C bus of a [`SimRig`].
#[derive(Debug, Clone)]
pub struct SimI2c {
    state: Rc<RefCell<State>>,
}

impl i2c::ErrorType for SimI2c {
    type Error = SimI2cError;
}

impl I2c for SimI2c {
    fn transaction(
        &mut self,
        address: u8,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        self.state.borrow_mut().i2c(address, operations)
    }
}

/// An output pin wired to an emulated motor.
#[derive(Debug, Clone)]
pub struct SimPin {
    state: Rc<RefCell<State>>,
    motor: MotorId,
    role: PinRole,
}

impl SimPin {
    /// The motor and role.
    pub fn wiring(&self) -> (MotorId, PinRole) {
        (self.motor, self.role)
    }
}

impl digital::ErrorType for SimPin {
    type Error = SimPinError;
}

impl OutputPin for SimPin {
    fn set_low(&mut self) -> Result<(), SimPinError> {
        self.state.borrow_mut().pin(self.motor, self.role, false)
    }

    fn set_high(&mut self) -> Result<(), SimPinError> {
        self.state.borrow_mut().pin(self.motor, self.role, true)
    }
}

/// The simulated clock: [`Clock::sleep_until`] jumps to the deadline, so a run goes as fast
/// as the code runs (after [`SimRig::follow_wall_clock`], it waits for the deadline on the
/// machine's clock instead).
#[derive(Debug, Clone)]
pub struct SimClock {
    state: Rc<RefCell<State>>,
}

impl Clock for SimClock {
    fn now(&self) -> f64 {
        let mut s = self.state.borrow_mut();
        if let Some(t) = s.wall_now() {
            s.advance_to(t);
        }
        s.time
    }

    fn sleep_until(&mut self, deadline: f64) {
        let mut s = self.state.borrow_mut();
        let Some((origin, at)) = s.wall else {
            s.advance_to(deadline);
            return;
        };
        // Against the absolute deadline on the machine's clock, as StdClock sleeps.
        if let Some(wake) = Duration::try_from_secs_f64(deadline - at)
            .ok()
            .and_then(|d| origin.checked_add(d))
        {
            let now = Instant::now();
            if wake > now {
                std::thread::sleep(wake - now);
            }
        }
        if let Some(t) = s.wall_now() {
            s.advance_to(t);
        }
    }
}

/// A delay that advances the simulated time by what it is asked to wait.
#[derive(Debug, Clone)]
pub struct SimDelay {
    state: Rc<RefCell<State>>,
}

impl DelayNs for SimDelay {
    fn delay_ns(&mut self, ns: u32) {
        let mut s = self.state.borrow_mut();
        // Following the wall clock, a delay starts from now, as a real one does: the
        // simulated time may lag behind the wall after a sleep that woke late.
        if let Some(w) = s.wall_now() {
            s.advance_to(w);
        }
        let t = s.time + f64::from(ns) * 1e-9;
        s.wait_wall(t);
        s.time = t;
    }
}

// ---------------------------------------------------------------------------------------
// The whole emulated robot from a configuration
// ---------------------------------------------------------------------------------------

/// The stepper type of an emulated robot.
pub type SimStepper = AnyStepper<SimPin, SimDelay>;

/// The robot stack on emulated hardware: the real drivers and loop.
pub type SimRobot = ConfiguredRobot<SimI2c, SimPin, SimDelay, SimClock>;

/// Why [`build_robot`] failed (opening an emulated pin cannot fail).
pub type SimBuildError = BuildError<SimI2cError, SimPinError, core::convert::Infallible>;

impl MotorSpec {
    /// The emulated motor for `wiring` that turns its output once per `driver_steps` steps
    /// of its driver.
    pub fn for_wiring(wiring: &MotorWiring, driver_steps: f64, reversed: bool) -> Self {
        let driver = match *wiring {
            MotorWiring::Uln2003 { sequence, .. } => MotorDriver::Unipolar { sequence },
            MotorWiring::StepDir {
                chip,
                enable,
                sleep,
                mode_pins,
                ..
            } => MotorDriver::StepDir {
                table: chip.mode_table(),
                enable: enable.is_some(),
                sleep: sleep.is_some(),
                mode_pins: mode_pins.is_some(),
            },
        };
        Self {
            driver,
            full_steps_per_turn: driver_steps * wiring.full_steps_per_step(),
            reversed,
        }
    }
}

impl RigConfig {
    /// The emulation of the robot `config` describes (motors, wheels, sensor address) in
    /// `world`, starting at `start` with footprint `radius`, the sonar's acoustics from
    /// `sonar`. The true geometry equals the configured one; change the fields to emulate
    /// a miscalibrated robot.
    pub fn for_config(
        config: &Config,
        world: World,
        start: Pose2,
        radius: f64,
        sonar: SonarModel,
    ) -> Self {
        let t = &config.turret.config;
        let d = &config.drive.config;
        let wheel_steps = f64::from(d.steps_per_turn);
        Self {
            world,
            start,
            robot_radius: radius,
            wheel_radius: d.wheel_radius,
            track_width: d.track_width,
            turret: MotorSpec::for_wiring(
                &config.turret.motor,
                f64::from(t.steps_per_turn) / t.gear_ratio,
                false,
            ),
            left: MotorSpec::for_wiring(&config.drive.left, wheel_steps, d.invert_left),
            right: MotorSpec::for_wiring(&config.drive.right, wheel_steps, d.invert_right),
            srf08: Srf08Emulation {
                address: config.srf08.address.seven_bit(),
                sonar,
                ..Srf08Emulation::default()
            },
            bus: BusEmulation::default(),
            faults: Faults::default(),
        }
    }
}

/// Build the robot `config` describes on the emulated hardware of `rig`, heading for
/// `target`: every GPIO line of the config is wired to the matching emulated pin.
pub fn build_robot(rig: &SimRig, config: &Config, target: Vec2) -> Result<SimRobot, SimBuildError> {
    let mut wiring: Vec<(u32, MotorId, PinRole)> = Vec::new();
    for (id, m) in [
        (MotorId::Turret, &config.turret.motor),
        (MotorId::Left, &config.drive.left),
        (MotorId::Right, &config.drive.right),
    ] {
        match *m {
            MotorWiring::Uln2003 { pins, .. } => {
                for (i, p) in (0u8..).zip(pins) {
                    wiring.push((p, id, PinRole::Coil(i)));
                }
            }
            MotorWiring::StepDir {
                step,
                dir,
                enable,
                sleep,
                mode_pins,
                ..
            } => {
                wiring.push((step, id, PinRole::Step));
                wiring.push((dir, id, PinRole::Dir));
                if let Some(e) = enable {
                    wiring.push((e, id, PinRole::Enable));
                }
                if let Some(e) = sleep {
                    wiring.push((e, id, PinRole::Sleep));
                }
                if let Some(mp) = mode_pins {
                    for (i, p) in (0u8..).zip(mp) {
                        wiring.push((p, id, PinRole::Mode(i)));
                    }
                }
            }
        }
    }
    let open = |_key: &str, line: u32| {
        // Every configured line is in the table; anything else is wired to nothing.
        let (motor, role) = wiring
            .iter()
            .find(|(l, _, _)| *l == line)
            .map_or((MotorId::Turret, PinRole::Unwired), |&(_, m, r)| (m, r));
        Ok::<_, core::convert::Infallible>(rig.pin(motor, role))
    };
    config.assemble(target, rig.i2c(), open, || rig.delay(), rig.clock())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coil_patterns_map_to_half_step_phases() {
        let phases: Vec<Option<i64>> = Sequence::Half
            .patterns()
            .iter()
            .map(|&c| phase_of(c).flatten())
            .collect();
        assert_eq!(phases, (0..8).map(Some).collect::<Vec<_>>());
        assert_eq!(phase_of([false; 4]), Some(None), "all off is no phase");
        assert_eq!(phase_of([true, false, true, false]), None, "opposite coils");
        assert_eq!(phase_of([true, true, true, false]), None, "three coils");
    }

    #[test]
    fn microstep_pins_decode_per_datasheet() {
        use ModeTable::{A4988, Drv8825};
        let (l, h) = (false, true);
        assert_eq!(microstep_divisor(A4988, [h, h, h]), 16);
        assert_eq!(microstep_divisor(A4988, [h, h, l]), 8);
        assert_eq!(microstep_divisor(A4988, [l, h, l]), 4);
        assert_eq!(microstep_divisor(Drv8825, [l, l, h]), 16);
        assert_eq!(microstep_divisor(Drv8825, [h, l, h]), 32);
        assert_eq!(microstep_divisor(Drv8825, [h, h, h]), 32);
    }

    #[test]
    fn a_quarter_circle_arc_is_exact() {
        // Right wheel rolls 0.1 pi m, left 0: a quarter turn about the left wheel of a
        // 0.2 m track (radius 0.1 m for the centre).
        let p = arc(Pose2::default(), 0.0, 0.1 * core::f64::consts::PI, 0.2);
        assert!((p.theta - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(
            (p.x - 0.1).abs() < 1e-12 && (p.y - 0.1).abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn ranges_encode_like_the_part() {
        assert_eq!(SrfUnit::Centimetres.encode(1.234), 123);
        assert_eq!(SrfUnit::Centimetres.encode(0.29), 29);
        assert_eq!(SrfUnit::Inches.encode(0.0254 * 40.0), 40);
        assert_eq!(SrfUnit::Microseconds.encode(1.0), 5831);
        assert_eq!(SrfUnit::Centimetres.encode(0.001), 1, "never 0 (no echo)");
        assert_eq!(
            SrfUnit::Microseconds.encode(20.0),
            65534,
            "never 0xFFFF (busy)"
        );
    }

    #[test]
    fn the_gain_reach_grows_with_the_gain_register() {
        let mut s = Sonar::new(Srf08Emulation::default());
        assert!((s.gain_reach() - FULL_RANGE).abs() < 1e-12);
        s.gain = 0;
        assert!((s.gain_reach() - FULL_RANGE * (94.0f64 / 1025.0).sqrt()).abs() < 1e-12);
        assert!(ANALOGUE_GAIN.windows(2).all(|w| w[0] < w[1]));
    }
}
