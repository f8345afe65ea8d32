//! # vff-hw
//!
//! Hardware drivers for the vff robot, over [`embedded_hal`] 1.0 traits so they run on a
//! Linux single-board computer, a microcontroller or an emulation alike:
//!
//! - [`srf08`]: the Devantech SRF-08 ultrasonic range finder on I2C ([`Srf08`]), with a
//!   non-blocking start / poll / read API so ranging overlaps driving.
//! - [`stepper`]: a 4-phase unipolar driver ([`Uln2003`], 28BYJ-48) and a STEP/DIR driver
//!   ([`StepDir`], A4988 / DRV8825), both behind the [`Stepper`] trait, plus a trapezoidal
//!   [`Ramp`] planner, a [`RateLimiter`] and a [`StepAccumulator`].
//! - [`turret`]: the sonar turret ([`Turret`]) on any [`Stepper`]: angle <-> steps, the
//!   allowed shortest move within the cable limits, settle time, move durations.
//! - [`drive`]: the differential drive ([`DiffDrive`]) on two [`Stepper`]s: `(v, omega)` to
//!   wheel step rates with radius-preserving saturation, step generation, and odometry
//!   producing a [`vff_core::math::Pose2`].
//! - [`robot`]: the robot loop ([`Robot`]) driving a [`vff_core::navigator::Navigator`] over
//!   traits for the range sensor, turret, drive and clock, with the safety stops.
//! - [`config`]: the robot configuration file ([`Config`], TOML) and building the robot
//!   from it on any hardware ([`Config::assemble`]).
//! - [`iio`]: the SRF-08 through the Linux kernel's IIO `srf08` driver ([`iio::IioSrf08`],
//!   sysfs files read on a worker thread), the same [`robot::RangeSensor`].
//! - [`linux`] (feature `linux`): `/dev/i2c-N` and GPIO character-device backends and
//!   [`linux::build_robot`], which builds the configured robot on real hardware.
//! - [`restart`]: the run-state file that keeps a restart from driving off with a wrong
//!   pose.
//! - [`record`]: the robot's run as an MCAP log ([`record::RunRecorder`], vff-io's
//!   recorder as the loop's observer: the same `vff_core::sim::Observer` the simulator
//!   takes, handed to `Robot::run_until_observed`).
//! - [`jitter`]: the distribution of the loop's tick lateness ([`jitter::TickJitter`]),
//!   for `vff-robot --report-jitter`.
//! - [`worker`]: any [`robot::RangeSensor`] on a worker thread with a deadline
//!   ([`worker::Threaded`]), so the loop never waits on the I2C bus.
//! - [`rt`]: locked memory and `SCHED_FIFO` for the loop thread only.
//! - [`sim`]: emulated hardware ([`sim::SimRig`]: an SRF-08 on an emulated I2C bus, stepper
//!   motors behind emulated pins, a simulated clock) for hardware-in-the-loop runs.
//!
//! **The crate is `#![no_std]`.** The four drivers above (`srf08`, `stepper`, `turret`,
//! `drive`) need only `core`, embedded-hal, vff-core without std and `libm` for their float
//! functions; everything from [`robot`] on, and the `vff-robot` binary, is behind the default
//! `std` feature. Build with `default-features = false` for a microcontroller;
//! `nostd-check/` proves that this builds without std. Unsafe code is denied crate-wide;
//! only [`rt`] (libc calls) allows it.
//!
//! **Units are SI** at every interface: metres, seconds, radians (counter-clockwise,
//! robot forward axis = 0 for the turret), m/s and rad/s. Motor quantities are in steps,
//! steps/s and steps/s^2; chip timings in nanoseconds, as the datasheets give them; sensor
//! readings keep the sensor's unit in a typed [`srf08::Distance`] with conversions to
//! metres.
//!
//! The traits: the drivers consume [`embedded_hal::i2c::I2c`],
//! [`embedded_hal::digital::OutputPin`] and [`embedded_hal::delay::DelayNs`]; the turret and
//! drive consume this crate's [`Stepper`]. Each module has its own typed `Error` enum
//! wrapping the bus or pin error; parameter errors are [`vff_core::ParamError`]s naming
//! the configuration key (`turret.step_rate`, `drive.wheel_radius`, `srf08.max_gain`, ...).
//! Nothing allocates.
#![no_std]
#![deny(unsafe_code)]
#![warn(missing_docs)]

#[cfg(any(feature = "std", test))]
extern crate std;

#[cfg(feature = "std")]
pub mod config;
pub mod drive;
pub mod fault;
#[cfg(feature = "std")]
pub mod iio;
#[cfg(feature = "std")]
pub mod jitter;
#[cfg(feature = "linux")]
pub mod linux;
#[cfg(feature = "std")]
pub mod record;
#[cfg(feature = "std")]
pub mod restart;
#[cfg(feature = "std")]
pub mod robot;
#[cfg(feature = "std")]
#[allow(unsafe_code)] // mlockall and SCHED_FIFO through libc: the only unsafe in the crate.
pub mod rt;
#[cfg(feature = "std")]
pub mod sim;
pub mod srf08;
pub mod stepper;
pub mod turret;
mod util;
#[cfg(feature = "std")]
pub mod worker;

#[cfg(feature = "std")]
pub use config::Config;
#[cfg(feature = "std")]
pub use robot::{Robot, StopReason};

pub use drive::{DiffDrive, DriveConfig, Odometry, WheelRates, WheelSteps};
pub use srf08::{Address, DEFAULT_ADDRESS, Distance, Srf08, Unit};
pub use stepper::{
    Direction, DriverTiming, Microstep, ModeTable, Ramp, RateLimiter, Sequence, StepAccumulator,
    StepDir, Stepper, Uln2003,
};
pub use turret::{Turret, TurretConfig};
