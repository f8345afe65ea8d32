//! The Linux backends (feature `linux`): the SRF-08 on `/dev/i2c-N` and the motor pins on
//! the GPIO character device, through linux-embedded-hal ([`I2cdev`], [`CdevPin`]), and
//! [`build_robot`], which builds the configured robot on them.
//!
//! - **I2C** ([`I2cBus`]): `/dev/i2c-N` through the kernel's i2c-dev interface. Load it with
//!   `modprobe i2c-dev` (Raspberry Pi OS: `dtparam=i2c_arm=on` in `config.txt`). While the
//!   kernel's IIO `srf08` driver is bound to the sensor, user space gets `EBUSY` for its
//!   address: unbind it, or use `srf08.backend = "iio"` ([`crate::iio`]).
//! - **GPIO** ([`GpioLine`]): each configured line is requested from `gpio.chip` as an
//!   output, consumer `vff-robot`, **initially low**, except an A4988/DRV8825 ENABLE line
//!   (active low), which starts high so the driver is disabled until the first step. A line
//!   held by another consumer gives `EBUSY`. When the process ends the lines are released
//!   and their level is undefined: pull-down resistors on STEP, DIR, MS and the ULN2003
//!   inputs, and a pull-up on ENABLE, keep the motors off then (see `docs/robot.md`).
//! - **Timing** ([`SpinDelay`]): the STEP/DIR drivers' microsecond pulses are timed by
//!   spinning on the monotonic clock; a sleep would take 50 us or more per pulse.
//!
//! Errors name the device path and, for GPIO, the line and its configuration key.

use core::fmt;
use core::time::Duration;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::time::Instant;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::i2c::{self, I2c, Operation, SevenBitAddress};
use linux_embedded_hal::gpio_cdev::{Chip, LineRequestFlags};
use linux_embedded_hal::{CdevPin, I2CError, I2cdev};
use vff_core::{ParamError, Vec2};

use crate::config::{BuildError, Config, SensorBackend, SensorRobot};
use crate::iio::{IioError, IioSrf08};
use crate::robot::{RangePoll, RangeSensor, StdClock};
use crate::srf08::{self, Srf08};
use crate::stepper;

/// The consumer label of the GPIO lines this program requests (`gpioinfo` shows it).
pub const CONSUMER: &str = "vff-robot";

/// Delays shorter than this are spun, longer ones slept.
const SPIN_LIMIT: Duration = Duration::from_micros(200);

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Why a Linux device could not be opened or used. Every variant names the device.
#[derive(Debug)]
pub enum LinuxError {
    /// The I2C bus device could not be opened.
    OpenI2c {
        /// The device path (`srf08.bus`).
        path: PathBuf,
        /// What the kernel said.
        error: String,
    },
    /// The GPIO chip could not be opened.
    OpenChip {
        /// The chip's path (`gpio.chip`).
        path: PathBuf,
        /// What the kernel said.
        error: String,
    },
    /// A GPIO line could not be requested as an output.
    RequestLine {
        /// The chip's path.
        path: PathBuf,
        /// The line offset.
        line: u32,
        /// The configuration key of the pin.
        key: String,
        /// What the kernel said.
        error: String,
    },
    /// The IIO device could not be opened or set up.
    Iio(IioError),
}

impl fmt::Display for LinuxError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinuxError::OpenI2c { path, error } => write!(
                f,
                "cannot open the I2C bus {}: {error} (is the i2c-dev module loaded and the \
                 bus enabled?)",
                path.display()
            ),
            LinuxError::OpenChip { path, error } => {
                write!(f, "cannot open the GPIO chip {}: {error}", path.display())
            }
            LinuxError::RequestLine {
                path,
                line,
                key,
                error,
            } => write!(
                f,
                "cannot request GPIO line {line} (`{key}`) of {} as an output: {error}",
                path.display()
            ),
            LinuxError::Iio(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for LinuxError {}

/// An I2C transfer error on a named bus. `Debug` prints the same text as `Display`.
pub struct I2cBusError {
    path: PathBuf,
    error: I2CError,
}

impl I2cBusError {
    /// The bus device.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl fmt::Display for I2cBusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.error)
    }
}

impl fmt::Debug for I2cBusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl core::error::Error for I2cBusError {}

impl i2c::Error for I2cBusError {
    fn kind(&self) -> i2c::ErrorKind {
        i2c::Error::kind(&self.error)
    }
}

/// A GPIO write error on a named line. `Debug` prints the same text as `Display`.
pub struct GpioError {
    chip: PathBuf,
    line: u32,
    error: String,
}

impl GpioError {
    /// The chip's path.
    pub fn chip(&self) -> &Path {
        &self.chip
    }

    /// The line offset.
    pub fn line(&self) -> u32 {
        self.line
    }
}

impl fmt::Display for GpioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "GPIO line {} of {}: {}",
            self.line,
            self.chip.display(),
            self.error
        )
    }
}

impl fmt::Debug for GpioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl core::error::Error for GpioError {}

impl digital::Error for GpioError {
    fn kind(&self) -> digital::ErrorKind {
        digital::ErrorKind::Other
    }
}

// ---------------------------------------------------------------------------------------
// I2C
// ---------------------------------------------------------------------------------------

/// `/dev/i2c-N` as an [`embedded_hal::i2c::I2c`] whose errors name the bus.
pub struct I2cBus {
    dev: I2cdev,
    path: PathBuf,
}

impl fmt::Debug for I2cBus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("I2cBus").field("path", &self.path).finish()
    }
}

impl I2cBus {
    /// Open the bus device at `path` (e.g. `/dev/i2c-1`).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LinuxError> {
        let path = path.as_ref().to_path_buf();
        match I2cdev::new(&path) {
            Ok(dev) => Ok(Self { dev, path }),
            Err(e) => Err(LinuxError::OpenI2c {
                path,
                error: e.to_string(),
            }),
        }
    }

    /// The bus device.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl i2c::ErrorType for I2cBus {
    type Error = I2cBusError;
}

impl I2c<SevenBitAddress> for I2cBus {
    fn transaction(
        &mut self,
        address: u8,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        I2c::<SevenBitAddress>::transaction(&mut self.dev, address, operations).map_err(|error| {
            I2cBusError {
                path: self.path.clone(),
                error,
            }
        })
    }
}

// ---------------------------------------------------------------------------------------
// GPIO
// ---------------------------------------------------------------------------------------

/// A GPIO chip (`/dev/gpiochipN`) to request output lines from.
pub struct GpioChip {
    chip: Chip,
    path: PathBuf,
}

impl fmt::Debug for GpioChip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GpioChip")
            .field("path", &self.path)
            .finish()
    }
}

impl GpioChip {
    /// Open the chip at `path` (e.g. `/dev/gpiochip0`).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LinuxError> {
        let path = path.as_ref().to_path_buf();
        match Chip::new(&path) {
            Ok(chip) => Ok(Self { chip, path }),
            Err(e) => Err(LinuxError::OpenChip {
                path,
                error: e.to_string(),
            }),
        }
    }

    /// The chip's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Request line `line` (configured at `key`, named in errors) as an output at level
    /// `high`, consumer [`CONSUMER`].
    pub fn output(&mut self, key: &str, line: u32, high: bool) -> Result<GpioLine, LinuxError> {
        let err = |e: &dyn fmt::Display| LinuxError::RequestLine {
            path: self.path.clone(),
            line,
            key: key.to_string(),
            error: e.to_string(),
        };
        let handle = self
            .chip
            .get_line(line)
            .map_err(|e| err(&e))?
            .request(LineRequestFlags::OUTPUT, u8::from(high), CONSUMER)
            .map_err(|e| err(&e))?;
        let pin = CdevPin::new(handle).map_err(|e| err(&e))?;
        Ok(GpioLine {
            pin,
            chip: self.path.clone(),
            line,
        })
    }
}

/// One requested output line, as an [`OutputPin`] whose errors name the chip and line.
pub struct GpioLine {
    pin: CdevPin,
    chip: PathBuf,
    line: u32,
}

impl fmt::Debug for GpioLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GpioLine")
            .field("chip", &self.chip)
            .field("line", &self.line)
            .finish()
    }
}

impl GpioLine {
    fn fail(&self, e: &dyn fmt::Display) -> GpioError {
        GpioError {
            chip: self.chip.clone(),
            line: self.line,
            error: e.to_string(),
        }
    }
}

impl digital::ErrorType for GpioLine {
    type Error = GpioError;
}

impl OutputPin for GpioLine {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        self.pin.set_low().map_err(|e| self.fail(&e))
    }

    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.pin.set_high().map_err(|e| self.fail(&e))
    }
}

// ---------------------------------------------------------------------------------------
// Timing
// ---------------------------------------------------------------------------------------

/// A delay for the STEP/DIR drivers' pulse timing: waits up to 200 us by spinning on the
/// monotonic clock (exact to about a microsecond, where `thread::sleep` overshoots by 50 us
/// or more), longer ones by sleeping.
#[derive(Debug, Clone, Copy, Default)]
pub struct SpinDelay;

impl DelayNs for SpinDelay {
    fn delay_ns(&mut self, ns: u32) {
        let d = Duration::from_nanos(u64::from(ns));
        if d > SPIN_LIMIT {
            std::thread::sleep(d);
            return;
        }
        let start = Instant::now();
        while start.elapsed() < d {
            core::hint::spin_loop();
        }
    }
}

// ---------------------------------------------------------------------------------------
// The sensor, either backend
// ---------------------------------------------------------------------------------------

/// The SRF-08 on either Linux backend.
#[derive(Debug)]
pub enum LinuxSensor {
    /// This crate's driver on `/dev/i2c-N`.
    I2c(Srf08<I2cBus>),
    /// The kernel's IIO driver.
    Iio(IioSrf08),
}

/// An error of [`LinuxSensor`]. `Debug` prints the same text as `Display`.
pub enum LinuxSensorError {
    /// From the I2C driver.
    I2c(srf08::Error<I2cBusError>),
    /// From the IIO backend.
    Iio(IioError),
}

impl fmt::Display for LinuxSensorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinuxSensorError::I2c(e) => write!(f, "{e}"),
            LinuxSensorError::Iio(e) => write!(f, "{e}"),
        }
    }
}

impl fmt::Debug for LinuxSensorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl core::error::Error for LinuxSensorError {}

impl RangeSensor for LinuxSensor {
    type Error = LinuxSensorError;

    fn start(&mut self) -> Result<(), Self::Error> {
        match self {
            LinuxSensor::I2c(s) => s.start().map_err(LinuxSensorError::I2c),
            LinuxSensor::Iio(s) => s.start().map_err(LinuxSensorError::Iio),
        }
    }

    fn poll(&mut self) -> Result<RangePoll, Self::Error> {
        match self {
            LinuxSensor::I2c(s) => s.poll().map_err(LinuxSensorError::I2c),
            LinuxSensor::Iio(s) => s.poll().map_err(LinuxSensorError::Iio),
        }
    }

    fn nominal_ranging_time(&self) -> f64 {
        match self {
            LinuxSensor::I2c(s) => s.nominal_ranging_time(),
            LinuxSensor::Iio(s) => s.nominal_ranging_time(),
        }
    }

    fn range_limit(&self) -> f64 {
        match self {
            LinuxSensor::I2c(s) => RangeSensor::range_limit(s),
            LinuxSensor::Iio(s) => s.range_limit(),
        }
    }
}

// ---------------------------------------------------------------------------------------
// The robot
// ---------------------------------------------------------------------------------------

/// The robot on Linux hardware.
pub type LinuxRobot = SensorRobot<LinuxSensor, GpioLine, SpinDelay, StdClock>;

/// Why [`build_robot`] failed. Every variant names the device, key or value at fault.
#[derive(Debug)]
pub enum LinuxBuildError {
    /// A device could not be opened: the I2C bus, the GPIO chip, a GPIO line, the IIO
    /// device.
    Device(LinuxError),
    /// Setting up the sensor (range and gain) failed.
    Sensor(LinuxSensorError),
    /// A parameter the drivers or the navigator reject.
    Param(ParamError),
    /// Setting up a stepper driver (ENABLE, microstep pins) failed.
    Stepper {
        /// The config section of the motor.
        section: &'static str,
        /// The error.
        error: stepper::Error<GpioError>,
    },
}

impl fmt::Display for LinuxBuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinuxBuildError::Device(e) => write!(f, "{e}"),
            LinuxBuildError::Sensor(e) => write!(f, "setting up the SRF-08: {e}"),
            LinuxBuildError::Param(e) => write!(f, "{e}"),
            LinuxBuildError::Stepper { section, error } => {
                write!(f, "setting up the `{section}` motor: {error}")
            }
        }
    }
}

impl core::error::Error for LinuxBuildError {}

impl From<BuildError<I2cBusError, GpioError, LinuxError>> for LinuxBuildError {
    fn from(e: BuildError<I2cBusError, GpioError, LinuxError>) -> Self {
        match e {
            BuildError::Param(p) => LinuxBuildError::Param(p),
            BuildError::Sensor(s) => LinuxBuildError::Sensor(LinuxSensorError::I2c(s)),
            // The request error already names the chip, the line and the key.
            BuildError::OpenPin { error, .. } => LinuxBuildError::Device(error),
            BuildError::Stepper { section, error } => LinuxBuildError::Stepper { section, error },
        }
    }
}

/// Open the sensor `config.srf08` describes and set its range and gain: the SRF-08 on
/// `srf08.bus` at `srf08.address`, or the kernel driver at `srf08.iio_device`.
pub fn open_sensor(config: &Config) -> Result<LinuxSensor, LinuxBuildError> {
    let s = &config.srf08;
    match s.backend {
        SensorBackend::I2c => {
            let bus = I2cBus::open(&s.bus).map_err(LinuxBuildError::Device)?;
            let mut sensor = Srf08::new(bus, s.address);
            let setup = sensor
                .set_range_register(s.range_register())
                .and_then(|()| sensor.set_max_gain(s.max_gain));
            setup.map_err(|e| LinuxBuildError::Sensor(LinuxSensorError::I2c(e)))?;
            Ok(LinuxSensor::I2c(sensor))
        }
        SensorBackend::Iio => {
            let mut sensor = IioSrf08::open(&s.iio_device)
                .map_err(|e| LinuxBuildError::Device(LinuxError::Iio(e)))?;
            let iio = |e: IioError| LinuxBuildError::Sensor(LinuxSensorError::Iio(e));
            let _ = sensor.set_max_range(s.max_range).map_err(iio)?;
            sensor.set_max_gain_register(s.max_gain).map_err(iio)?;
            Ok(LinuxSensor::Iio(sensor))
        }
    }
}

/// Build the configured robot on this machine's hardware, heading for `target` (m): the
/// sensor ([`open_sensor`]), every motor line requested from `gpio.chip` (low; ENABLE lines
/// high, disabled), the real-time clock. Nothing moves until the loop runs.
pub fn build_robot(config: &Config, target: Vec2) -> Result<LinuxRobot, LinuxBuildError> {
    let sensor = open_sensor(config)?;
    let mut chip = GpioChip::open(&config.gpio_chip).map_err(LinuxBuildError::Device)?;
    let open = |key: &str, line: u32| {
        // ENABLE is active low: high keeps the driver off until it is enabled.
        let high = key.ends_with(".enable");
        chip.output(key, line, high)
    };
    let robot: Result<LinuxRobot, BuildError<I2cBusError, GpioError, LinuxError>> =
        config.assemble_with_sensor(target, sensor, open, || SpinDelay, StdClock::new());
    robot.map_err(LinuxBuildError::from)
}
