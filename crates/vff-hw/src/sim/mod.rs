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

mod build;
mod motor;
mod rig;
mod srf08;

pub use build::*;
pub use motor::PinRole;
use motor::*;
pub use rig::*;
use srf08::*;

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
