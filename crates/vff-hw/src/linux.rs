//! The Linux backends (feature `linux`): the SRF-08 on `/dev/i2c-N` through
//! linux-embedded-hal ([`I2cdev`]), the motor lines on the GPIO character device through
//! its v2 API (the `gpiocdev` crate), and [`build_robot`], which builds the configured
//! robot on them.
//!
//! - **I2C** ([`I2cBus`]): `/dev/i2c-N` through the kernel's i2c-dev interface. Load it with
//!   `modprobe i2c-dev` (Raspberry Pi OS: `dtparam=i2c_arm=on` in `config.txt`). While the
//!   kernel's IIO `srf08` driver is bound to the sensor, user space gets `EBUSY` for its
//!   address: unbind it, or use `srf08.backend = "iio"` ([`crate::iio`]).
//! - **GPIO** ([`GpioChip`]): the four inputs of a ULN2003 are one request of four lines
//!   ([`GpioCoils`]), so each step changes them in one `GPIO_V2_LINE_SET_VALUES` call; every
//!   STEP/DIR driver line is a request of its own ([`GpioLine`]). Every line is requested
//!   from `gpio.chip` as an output, consumer `vff-robot`, at its **rest level**
//!   ([`crate::config::rests_high`]): low, except an A4988/DRV8825 ENABLE line (active
//!   low), which starts high so the driver is disabled until the first step. The line's
//!   internal bias is set the same way (pull-down, pull-up on ENABLE; a chip without bias
//!   ignores it). A line held by another consumer gives `EBUSY`, and the error names it.
//! - **Release in a known state**: when a request is dropped (the program ends, or a panic
//!   unwinds), its lines are set to their rest level first (coils off, STEP low, ENABLE
//!   high, SLEEP low) and then released. After release the kernel no longer drives them
//!   and may leave them as they are or make them inputs; the bias set at the request pulls
//!   them the safe way in either case, and pull-down resistors on STEP, DIR, MS, SLEEP and
//!   the ULN2003 inputs, and a pull-up on ENABLE, keep the motors off before the program
//!   runs and on a chip without bias (see `docs/robot.md`).
//! - **The loop never waits on the bus**: the SRF-08's driver runs on a worker thread
//!   ([`crate::worker::Threaded`], deadline [`I2C_DEADLINE`]).
//! - **Timing** ([`SpinDelay`]): the STEP/DIR drivers' microsecond pulses are timed by
//!   spinning on the monotonic clock; a sleep would take 50 us or more per pulse.
//!
//! Errors name the device path and, for GPIO, the line and its configuration key.

use core::fmt;
use core::time::Duration;
use std::format;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::time::Instant;
use std::vec::Vec;

use crate::fault::{FaultKind, HardwareError};
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::i2c::{self, I2c, Operation, SevenBitAddress};
use gpiocdev::Request;
use gpiocdev::chip::Chip;
use gpiocdev::line::{Bias, Value, Values};
use linux_embedded_hal::i2cdev::linux::LinuxI2CError;
use linux_embedded_hal::{I2CError, I2cdev};
use vff_core::{ParamError, Vec2};

use crate::config::{
    BuildError, Config, LineError, MotorLines, SensorBackend, SensorRobot, rests_high,
};
use crate::iio::{IioError, IioSrf08};
use crate::robot::{RangePoll, RangeSensor, StdClock};
use crate::srf08::{self, Srf08};
use crate::stepper::{self, CoilOutputs, Coils};
use crate::worker::{Threaded, ThreadedError};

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

/// `EREMOTEIO`: what the Raspberry Pi's `i2c-bcm2835` (and other bus drivers) return for a
/// transfer whose address no device acknowledged.
const EREMOTEIO: i32 = 121;

impl I2cBusError {
    /// The errno of the failed transfer, if the kernel gave one.
    pub fn errno(&self) -> Option<i32> {
        match self.error.inner() {
            LinuxI2CError::Errno(e) => Some(*e),
            LinuxI2CError::Io(e) => e.raw_os_error(),
        }
    }
}

impl i2c::Error for I2cBusError {
    /// linux-embedded-hal's mapping, plus `EREMOTEIO` as a NACK: linux-embedded-hal 0.5 maps
    /// only `ENXIO` / `ENODEV` to [`i2c::ErrorKind::NoAcknowledge`], but `i2c-bcm2835`
    /// reports an address NACK (a ranging SRF-08) as `EREMOTEIO`. The kernel does not say
    /// which byte went unacknowledged.
    fn kind(&self) -> i2c::ErrorKind {
        if self.errno() == Some(EREMOTEIO) {
            return i2c::ErrorKind::NoAcknowledge(i2c::NoAcknowledgeSource::Unknown);
        }
        i2c::Error::kind(&self.error)
    }
}

/// A GPIO write error on a named line (or group of lines). `Debug` prints the same text
/// as `Display`.
pub struct GpioError {
    chip: PathBuf,
    lines: Vec<u32>,
    error: String,
}

impl GpioError {
    /// The chip's path.
    pub fn chip(&self) -> &Path {
        &self.chip
    }

    /// The line offset (the first of a group).
    pub fn line(&self) -> u32 {
        self.lines.first().copied().unwrap_or(0)
    }

    /// The line offsets of the write that failed (four for a ULN2003's inputs).
    pub fn lines(&self) -> &[u32] {
        &self.lines
    }
}

impl fmt::Display for GpioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.lines.as_slice() {
            [one] => write!(f, "GPIO line {one} of {}", self.chip.display())?,
            many => {
                f.write_str("GPIO lines ")?;
                for (i, l) in many.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{l}")?;
                }
                write!(f, " of {}", self.chip.display())?;
            }
        }
        write!(f, ": {}", self.error)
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

/// A GPIO chip (`/dev/gpiochipN`) to request the motor lines from, through the character
/// device's v2 API.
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

/// The physical level `high` as a line value (every line is requested active-high).
fn level(high: bool) -> Value {
    if high { Value::Active } else { Value::Inactive }
}

/// The internal bias that holds a line at its rest level `high` once it is released.
fn rest_bias(high: bool) -> Bias {
    if high { Bias::PullUp } else { Bias::PullDown }
}

impl GpioChip {
    /// Open the chip at `path` (e.g. `/dev/gpiochip0`); an error if it is no GPIO chip.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LinuxError> {
        let path = path.as_ref().to_path_buf();
        match Chip::from_path(&path) {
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

    /// Why line `line` (configured at `key`) could not be requested: the kernel's `error`,
    /// and who holds the line if another consumer does.
    fn request_error(&self, key: &str, line: u32, error: &dyn fmt::Display) -> LinuxError {
        let held = match self.chip.line_info(line) {
            Ok(info) if info.used && !info.consumer.is_empty() => {
                format!(" (the line is in use by `{}`)", info.consumer)
            }
            Ok(info) if info.used => String::from(" (the line is in use)"),
            _ => String::new(),
        };
        LinuxError::RequestLine {
            path: self.path.clone(),
            line,
            key: key.to_string(),
            error: format!("{error}{held}"),
        }
    }

    /// Request line `line` (configured at `key`, named in errors) as an output at its rest
    /// level `high`, with the internal bias the same way, consumer [`CONSUMER`]. Dropping
    /// the [`GpioLine`] sets it to that level again before it is released.
    pub fn output(&mut self, key: &str, line: u32, high: bool) -> Result<GpioLine, LinuxError> {
        let request = Request::builder()
            .on_chip(&self.path)
            .with_consumer(CONSUMER)
            .with_line(line)
            .as_output(level(high))
            .with_bias(rest_bias(high))
            .request()
            .map_err(|e| self.request_error(key, line, &e))?;
        Ok(GpioLine {
            request,
            chip: self.path.clone(),
            line,
            rest: level(high),
        })
    }

    /// Request the four inputs IN1..IN4 (`lines`) of the ULN2003 configured at
    /// `{section}.pins` as one request of four outputs, all low (coils off) with
    /// pull-downs, consumer [`CONSUMER`]. The error names the line at fault (one that is
    /// out of range or held by another consumer), else the first.
    pub fn coils(&mut self, section: &str, lines: [u32; 4]) -> Result<GpioCoils, LinuxError> {
        let request = Request::builder()
            .on_chip(&self.path)
            .with_consumer(CONSUMER)
            .with_lines(&lines)
            .as_output(Value::Inactive)
            .with_bias(Bias::PullDown)
            .request()
            .map_err(|e| {
                let at_fault = (0..4)
                    .find(|&i| self.chip.line_info(lines[i]).map_or(true, |info| info.used))
                    .unwrap_or(0);
                let key = format!("{section}.pins[{at_fault}]");
                self.request_error(&key, lines[at_fault], &e)
            })?;
        let mut values = Values::default();
        for l in lines {
            let _ = values.set(l, Value::Inactive);
        }
        Ok(GpioCoils {
            request,
            chip: self.path.clone(),
            lines,
            values,
        })
    }
}

impl MotorLines for GpioChip {
    type Pin = GpioLine;
    type Coils = GpioCoils;
    type Error = LinuxError;

    fn output(&mut self, key: &str, line: u32) -> Result<GpioLine, LinuxError> {
        GpioChip::output(self, key, line, rests_high(key))
    }

    fn coils(
        &mut self,
        section: &str,
        lines: [u32; 4],
    ) -> Result<GpioCoils, LineError<LinuxError>> {
        GpioChip::coils(self, section, lines).map_err(|error| {
            let (key, line) = match &error {
                LinuxError::RequestLine { key, line, .. } => (key.clone(), *line),
                _ => (format!("{section}.pins"), lines[0]),
            };
            LineError { key, line, error }
        })
    }
}

/// One requested output line, as an [`OutputPin`] whose errors name the chip and line.
/// Dropped, it goes to its rest level before it is released.
pub struct GpioLine {
    request: Request,
    chip: PathBuf,
    line: u32,
    rest: Value,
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
    fn set(&mut self, high: bool) -> Result<(), GpioError> {
        self.request
            .set_value(self.line, level(high))
            .map_err(|e| GpioError {
                chip: self.chip.clone(),
                lines: Vec::from([self.line]),
                error: e.to_string(),
            })
    }
}

impl Drop for GpioLine {
    /// The rest level, then the request closes. Nothing can be done about an error here.
    fn drop(&mut self) {
        let _ = self.request.set_value(self.line, self.rest);
    }
}

impl digital::ErrorType for GpioLine {
    type Error = GpioError;
}

impl OutputPin for GpioLine {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        self.set(false)
    }

    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.set(true)
    }
}

/// A ULN2003's four inputs IN1..IN4 in one request: each coil pattern is one
/// `GPIO_V2_LINE_SET_VALUES` call, so the four lines change together (as far as the chip's
/// driver can write several lines at once; otherwise the kernel sets them one after the
/// other within that call). Dropped, all four go low (coils off) before they are released.
pub struct GpioCoils {
    request: Request,
    chip: PathBuf,
    /// IN1..IN4 (the request itself keeps them sorted).
    lines: [u32; 4],
    /// The values of the four lines, kept so a step allocates nothing.
    values: Values,
}

impl fmt::Debug for GpioCoils {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GpioCoils")
            .field("chip", &self.chip)
            .field("lines", &self.lines)
            .finish()
    }
}

impl CoilOutputs for GpioCoils {
    type Error = GpioError;

    fn set_coils(&mut self, coils: Coils) -> Result<(), GpioError> {
        for (&line, on) in self.lines.iter().zip(coils) {
            let _ = self.values.set(line, level(on));
        }
        self.request
            .set_values(&self.values)
            .map_err(|e| GpioError {
                chip: self.chip.clone(),
                lines: self.lines.to_vec(),
                error: e.to_string(),
            })
    }
}

impl Drop for GpioCoils {
    /// Coils off, then the request closes. Nothing can be done about an error here.
    fn drop(&mut self) {
        let _ = self.set_coils([false; 4]);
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

/// How long a transfer on `/dev/i2c-N` may take before the worker counts as hung, s.
/// The longest transfer the loop makes is 5 bytes, under 0.5 ms at 100 kHz; the margin
/// covers clock stretching and the kernel's scheduling of the worker.
pub const I2C_DEADLINE: Duration = Duration::from_millis(20);

/// The SRF-08 on either Linux backend.
#[derive(Debug)]
pub enum LinuxSensor {
    /// This crate's driver on `/dev/i2c-N`, on a worker thread ([`Threaded`]): the loop
    /// never waits on the bus, and a hung bus is a fault after [`I2C_DEADLINE`].
    I2c(Threaded<Srf08<I2cBus>>),
    /// The kernel's IIO driver.
    Iio(IioSrf08),
}

/// An error of [`LinuxSensor`]. `Debug` prints the same text as `Display`.
pub enum LinuxSensorError {
    /// From the I2C driver or its worker thread.
    I2c(ThreadedError<srf08::Error<I2cBusError>>),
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

impl HardwareError for LinuxSensorError {
    fn fault_kind(&self) -> FaultKind {
        match self {
            LinuxSensorError::I2c(e) => e.fault_kind(),
            LinuxSensorError::Iio(e) => e.fault_kind(),
        }
    }
}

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
pub type LinuxRobot = SensorRobot<LinuxSensor, GpioLine, SpinDelay, StdClock, GpioCoils>;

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
            BuildError::Sensor(s) => {
                LinuxBuildError::Sensor(LinuxSensorError::I2c(ThreadedError::Sensor(s)))
            }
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
            setup.map_err(|e| {
                LinuxBuildError::Sensor(LinuxSensorError::I2c(ThreadedError::Sensor(e)))
            })?;
            let threaded = Threaded::spawn(sensor, "srf08-i2c", I2C_DEADLINE).map_err(|e| {
                LinuxBuildError::Device(LinuxError::OpenI2c {
                    path: PathBuf::from(&s.bus),
                    error: format!("cannot start its worker thread: {e}"),
                })
            })?;
            Ok(LinuxSensor::I2c(threaded))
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
/// sensor ([`open_sensor`]), every motor line requested from `gpio.chip` at its rest level
/// (each ULN2003's four inputs in one request), the real-time clock. Nothing moves until
/// the loop runs.
pub fn build_robot(config: &Config, target: Vec2) -> Result<LinuxRobot, LinuxBuildError> {
    let sensor = open_sensor(config)?;
    let chip = GpioChip::open(&config.gpio_chip).map_err(LinuxBuildError::Device)?;
    let robot: Result<LinuxRobot, BuildError<I2cBusError, GpioError, LinuxError>> =
        config.assemble_on(target, sensor, chip, || SpinDelay, StdClock::new());
    robot.map_err(LinuxBuildError::from)
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal::i2c::{Error as _, ErrorKind, NoAcknowledgeSource};

    fn bus_error(errno: i32) -> I2cBusError {
        I2cBusError {
            path: PathBuf::from("/dev/i2c-1"),
            error: I2CError::from(LinuxI2CError::Errno(errno)),
        }
    }

    #[test]
    fn eremoteio_is_a_nack_and_the_hal_mapping_is_kept_otherwise() {
        assert_eq!(
            bus_error(EREMOTEIO).kind(),
            ErrorKind::NoAcknowledge(NoAcknowledgeSource::Unknown)
        );
        let io = I2cBusError {
            path: PathBuf::from("/dev/i2c-1"),
            error: I2CError::from(LinuxI2CError::Io(std::io::Error::from_raw_os_error(
                EREMOTEIO,
            ))),
        };
        assert_eq!(
            io.kind(),
            ErrorKind::NoAcknowledge(NoAcknowledgeSource::Unknown)
        );
        // ENXIO (6): linux-embedded-hal's own address NACK; EIO (5): a bus error.
        assert_eq!(
            bus_error(6).kind(),
            ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address)
        );
        assert_eq!(bus_error(5).kind(), ErrorKind::Bus);
        assert_eq!(bus_error(EREMOTEIO).errno(), Some(121));
    }
}
