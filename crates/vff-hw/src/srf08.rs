//! Driver for the Devantech SRF-08 ultrasonic range finder, generic over
//! [`embedded_hal::i2c::I2c`].
//!
//! The driver owns its bus ([`Srf08::new`], [`Srf08::destroy`]) and speaks the SRF-08's
//! register protocol:
//!
//! | register | write                     | read                                  |
//! |----------|---------------------------|---------------------------------------|
//! | 0        | command                   | software revision (0xFF while ranging)|
//! | 1        | max gain (0..=31)         | light sensor                          |
//! | 2        | range (N x 43 mm + 43 mm) | first echo, high byte                 |
//! | 3..=35   | -                         | echoes 1..17 as big-endian words, or ANN bins 4..=35 |
//!
//! A ranging takes up to 65 ms with the power-up range setting, and the sensor does not
//! answer (NACK), or answers 0xFF, while it ranges. Two ways to use it:
//!
//! - **non-blocking**, for a loop that keeps driving while the sonar pings:
//!   [`Srf08::start_ranging`], then later [`Srf08::is_ready`] and [`Srf08::read_range`];
//! - **blocking**: [`Srf08::measure_cm`] (or [`Srf08::wait_ready`] after a start).
//!
//! ```
//! # use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
//! # use embedded_hal_mock::eh1::delay::NoopDelay;
//! use vff_hw::srf08::{Srf08, DEFAULT_ADDRESS};
//! # let mut bus = Mock::new(&[
//! #     Transaction::write(0x70, vec![0, 0x51]),
//! #     Transaction::write_read(0x70, vec![0], vec![6]),
//! #     Transaction::write_read(0x70, vec![2], vec![0x01, 0x2C]),
//! # ]);
//! # let i2c = bus.clone();
//! let mut sonar = Srf08::new(i2c, DEFAULT_ADDRESS);
//! let reading = sonar.measure_cm(&mut NoopDelay::new())?;
//! assert_eq!(reading.and_then(|d| d.metres()), Some(3.0));
//! # bus.done();
//! # Ok::<(), vff_hw::srf08::Error<embedded_hal::i2c::ErrorKind>>(())
//! ```

use core::fmt;
use core::time::Duration;

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::{ErrorKind, I2c};
use vff_core::ParamError;

use crate::util::delay_for;

/// Register numbers (the same numbers address different registers for reads and writes).
mod reg {
    /// Write: command register.
    pub const COMMAND: u8 = 0;
    /// Read: software revision; reads 0xFF while a ranging is in progress.
    pub const SOFTWARE_REVISION: u8 = 0;
    /// Write: maximum analogue gain (0..=31).
    pub const MAX_GAIN: u8 = 1;
    /// Read: light sensor.
    pub const LIGHT: u8 = 1;
    /// Write: range register (max range = N x 43 mm + 43 mm).
    pub const RANGE: u8 = 2;
    /// Read: high byte of the first echo; echoes follow as big-endian words up to 35.
    pub const FIRST_ECHO: u8 = 2;
    /// Read (ANN mode): first of the 32 ANN bins, 4..=35.
    pub const FIRST_ANN_BIN: u8 = 4;
}

/// Command bytes written to [`reg::COMMAND`].
mod cmd {
    /// Ranging, result in inches.
    pub const RANGE_INCHES: u8 = 0x50;
    /// Ranging, result in centimetres.
    pub const RANGE_CM: u8 = 0x51;
    /// Ranging, result in microseconds.
    pub const RANGE_US: u8 = 0x52;
    /// ANN mode ranging, first echo in inches.
    pub const ANN_INCHES: u8 = 0x53;
    /// ANN mode ranging, first echo in centimetres.
    pub const ANN_CM: u8 = 0x54;
    /// ANN mode ranging, first echo in microseconds.
    pub const ANN_US: u8 = 0x55;
    /// The unlock sequence of the address change; the new 8-bit address follows it.
    pub const CHANGE_ADDRESS: [u8; 3] = [0xA0, 0xAA, 0xA5];
}

/// What register 0 reads while the sensor is ranging.
const BUSY_BYTE: u8 = 0xFF;
/// A word that cannot be a reading: the longest echo time (about 65 ms) stays below it.
const BUSY_WORD: u16 = 0xFFFF;
/// Lowest legal 7-bit address.
const FIRST_ADDRESS: u8 = 0x70;
/// Highest legal 7-bit address.
const LAST_ADDRESS: u8 = 0x7F;
/// Range register step and offset, millimetres.
const RANGE_STEP_MM: f64 = 43.0;
/// Metres per inch (exact by definition).
const METRES_PER_INCH: f64 = 0.0254;

/// Highest value of the max gain register.
pub const MAX_GAIN: u8 = 31;
/// Number of echoes the sensor stores (registers 2..=35).
pub const ECHO_COUNT: usize = 17;
/// Number of ANN bins in ANN mode (registers 4..=35).
pub const ANN_BIN_COUNT: usize = 32;
/// Echo time covered by one ANN bin (2048 us, about 352 mm of range).
pub const ANN_BIN_TIME: Duration = Duration::from_micros(2048);
/// The range register's value after power-up (255: 11.008 m, 65 ms rangings).
pub const POWER_ON_RANGE_REGISTER: u8 = 255;
/// Speed of sound in air at 20 degrees C, m/s, for converting echo times to distances.
pub const SPEED_OF_SOUND: f64 = 343.0;
/// The interval at which [`Srf08::wait_ready`] polls register 0 unless changed.
pub const DEFAULT_POLL_INTERVAL: Duration = Duration::from_millis(1);

/// The factory address, 0x70 in 7-bit form (0xE0 in the 8-bit form Devantech writes).
pub const DEFAULT_ADDRESS: Address = Address(FIRST_ADDRESS);

/// Errors of the SRF-08 driver. `E` is the bus's error type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error<E> {
    /// The I2C bus reported an error (other than the NACK that [`Srf08::is_ready`] treats as
    /// "still ranging").
    I2c(E),
    /// An argument was out of range; nothing was sent on the bus. The [`ParamError`] names
    /// the parameter (`"srf08.address"`, `"srf08.max_gain"`, `"srf08.max_range"`,
    /// `"srf08.poll_interval"`) and the rejected value.
    InvalidInput(ParamError),
    /// [`Srf08::wait_ready`] polled for the whole timeout and the sensor was still ranging.
    Timeout,
    /// The sensor answered with its "ranging in progress" value (0xFF / 0xFFFF) instead of
    /// data: the ranging has not finished yet.
    Busy,
    /// A result was requested but this driver has not started a ranging, so the unit of the
    /// result is unknown.
    NotStarted,
    /// The requested result does not exist in the current mode: echoes 2..17 are replaced
    /// by ANN bins in ANN mode, and ANN bins exist only in ANN mode.
    WrongMode,
}

impl<E> From<ParamError> for Error<E> {
    fn from(e: ParamError) -> Self {
        Error::InvalidInput(e)
    }
}

impl<E: fmt::Debug> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::I2c(e) => write!(f, "SRF-08 I2C bus error: {e:?}"),
            Error::InvalidInput(p) => write!(f, "SRF-08: {p}"),
            Error::Timeout => f.write_str("SRF-08 ranging did not finish within the timeout"),
            Error::Busy => f.write_str("SRF-08 is still ranging"),
            Error::NotStarted => f.write_str("SRF-08: no ranging was started by this driver"),
            Error::WrongMode => f.write_str("SRF-08: result not available in the current mode"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for Error<E> {}

/// A validated SRF-08 I2C address: one of the 16 addresses 0x70..=0x7F in 7-bit form
/// (0xE0..=0xFE, even, in Devantech's 8-bit form).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Address(u8);

impl Address {
    /// The address with 7-bit value `seven_bit`, which must lie in 0x70..=0x7F.
    ///
    /// ```
    /// use vff_hw::srf08::Address;
    /// assert_eq!(Address::new(0x71).map(|a| a.eight_bit()), Ok(0xE2));
    /// assert!(Address::new(0xE0).is_err()); // that is the 8-bit form
    /// ```
    pub const fn new(seven_bit: u8) -> Result<Self, ParamError> {
        if seven_bit >= FIRST_ADDRESS && seven_bit <= LAST_ADDRESS {
            Ok(Address(seven_bit))
        } else {
            Err(ParamError::new(
                "srf08.address",
                seven_bit as f64,
                "a 7-bit address in 0x70..=0x7F (112..=127)",
            ))
        }
    }

    /// The address given in Devantech's 8-bit form: even, 0xE0..=0xFE.
    pub const fn from_eight_bit(eight_bit: u8) -> Result<Self, ParamError> {
        if eight_bit & 1 == 0 && eight_bit >= FIRST_ADDRESS << 1 {
            Ok(Address(eight_bit >> 1))
        } else {
            Err(ParamError::new(
                "srf08.address",
                eight_bit as f64,
                "an even 8-bit address in 0xE0..=0xFE (224..=254)",
            ))
        }
    }

    /// The 7-bit address used on the bus (0x70..=0x7F).
    pub const fn seven_bit(self) -> u8 {
        self.0
    }

    /// The 8-bit form (0xE0..=0xFE), the byte the address-change sequence writes.
    pub const fn eight_bit(self) -> u8 {
        self.0 << 1
    }

    /// All 16 legal addresses, lowest first.
    pub fn all() -> impl Iterator<Item = Address> {
        (FIRST_ADDRESS..=LAST_ADDRESS).map(Address)
    }
}

impl Default for Address {
    fn default() -> Self {
        DEFAULT_ADDRESS
    }
}

impl TryFrom<u8> for Address {
    type Error = ParamError;

    /// Same as [`Address::new`] (7-bit form).
    fn try_from(seven_bit: u8) -> Result<Self, ParamError> {
        Address::new(seven_bit)
    }
}

/// The unit the sensor reports a ranging in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Unit {
    /// Inches (command 0x50, ANN 0x53).
    Inches,
    /// Centimetres (command 0x51, ANN 0x54).
    Centimetres,
    /// Round-trip echo time in microseconds (command 0x52, ANN 0x55).
    Microseconds,
}

impl Unit {
    const fn ranging_command(self) -> u8 {
        match self {
            Unit::Inches => cmd::RANGE_INCHES,
            Unit::Centimetres => cmd::RANGE_CM,
            Unit::Microseconds => cmd::RANGE_US,
        }
    }

    const fn ann_command(self) -> u8 {
        match self {
            Unit::Inches => cmd::ANN_INCHES,
            Unit::Centimetres => cmd::ANN_CM,
            Unit::Microseconds => cmd::ANN_US,
        }
    }
}

/// One echo as the sensor reports it, typed by its unit. A raw value of 0 ("no echo") is
/// never stored here; the driver returns `None` instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Distance {
    /// Distance in whole centimetres.
    Centimetres(u16),
    /// Distance in whole inches.
    Inches(u16),
    /// Round-trip echo time in microseconds.
    Microseconds(u16),
}

impl Distance {
    /// The reading `raw` in `unit`.
    pub const fn new(unit: Unit, raw: u16) -> Self {
        match unit {
            Unit::Inches => Distance::Inches(raw),
            Unit::Centimetres => Distance::Centimetres(raw),
            Unit::Microseconds => Distance::Microseconds(raw),
        }
    }

    /// The raw register value, in [`Distance::unit`].
    pub const fn raw(self) -> u16 {
        match self {
            Distance::Centimetres(v) | Distance::Inches(v) | Distance::Microseconds(v) => v,
        }
    }

    /// The unit of the reading.
    pub const fn unit(self) -> Unit {
        match self {
            Distance::Centimetres(_) => Unit::Centimetres,
            Distance::Inches(_) => Unit::Inches,
            Distance::Microseconds(_) => Unit::Microseconds,
        }
    }

    /// The distance in metres for centimetre and inch readings; `None` for an echo time,
    /// which needs a speed of sound ([`Distance::metres_at`]).
    ///
    /// ```
    /// use vff_hw::srf08::Distance;
    /// assert_eq!(Distance::Centimetres(250).metres(), Some(2.5));
    /// assert_eq!(Distance::Microseconds(5831).metres(), None);
    /// ```
    pub fn metres(self) -> Option<f64> {
        match self {
            Distance::Centimetres(v) => Some(f64::from(v) / 100.0),
            Distance::Inches(v) => Some(f64::from(v) * METRES_PER_INCH),
            Distance::Microseconds(_) => None,
        }
    }

    /// The distance in metres, converting an echo time with `speed_of_sound` (m/s) as
    /// `c t / 2` (the time is a round trip); centimetres and inches ignore the speed.
    pub fn metres_at(self, speed_of_sound: f64) -> f64 {
        match self {
            Distance::Microseconds(t) => f64::from(t) * 1e-6 * speed_of_sound / 2.0,
            other => other.metres().unwrap_or(0.0),
        }
    }
}

/// All echoes of one ranging, nearest first, up to the first empty slot (at most
/// [`ECHO_COUNT`]). Fixed size, no allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Echoes {
    unit: Unit,
    raw: [u16; ECHO_COUNT],
    len: usize,
}

impl Echoes {
    /// Number of echoes (0..=17).
    pub const fn len(&self) -> usize {
        self.len
    }

    /// Whether the ranging heard nothing.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The unit of the echoes.
    pub const fn unit(&self) -> Unit {
        self.unit
    }

    /// The `i`-th echo (0 = nearest), if there is one.
    pub fn get(&self, i: usize) -> Option<Distance> {
        self.raw().get(i).map(|&v| Distance::new(self.unit, v))
    }

    /// The nearest echo, if any.
    pub fn first(&self) -> Option<Distance> {
        self.get(0)
    }

    /// The raw values of the echoes present.
    pub fn raw(&self) -> &[u16] {
        self.raw.get(..self.len).unwrap_or(&[])
    }

    /// The echoes, nearest first.
    pub fn iter(&self) -> impl Iterator<Item = Distance> + '_ {
        self.raw().iter().map(|&v| Distance::new(self.unit, v))
    }
}

/// The 32 ANN bins of an ANN-mode ranging: bin `i` holds the echo strength heard between
/// echo times `i x 2048 us` and `(i + 1) x 2048 us`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AnnBins {
    bins: [u8; ANN_BIN_COUNT],
}

impl AnnBins {
    /// All bins, nearest first.
    pub const fn bins(&self) -> &[u8; ANN_BIN_COUNT] {
        &self.bins
    }

    /// Bin `i`, if `i < 32`.
    pub fn get(&self, i: usize) -> Option<u8> {
        self.bins.get(i).copied()
    }

    /// The distances in metres `(near, far)` that bin `i` covers at `speed_of_sound` (m/s);
    /// `None` if `i >= 32`.
    pub fn bin_range_m(i: usize, speed_of_sound: f64) -> Option<(f64, f64)> {
        if i >= ANN_BIN_COUNT {
            return None;
        }
        let per_bin = ANN_BIN_TIME.as_secs_f64() * speed_of_sound / 2.0;
        Some((i as f64 * per_bin, (i as f64 + 1.0) * per_bin))
    }
}

/// The range register value `N` for a maximum range of `max_range_m` metres: the smallest
/// `N` whose range `N x 43 mm + 43 mm` reaches it, `N = ceil((max_range_m - 0.043) / 0.043)`.
///
/// Allowed: `0 < max_range_m <= 11.008` (N = 0..=255); ranges below 43 mm give N = 0.
///
/// ```
/// use vff_hw::srf08::{max_range_for_register, range_register_for};
/// assert_eq!(range_register_for(1.075), Ok(24));
/// assert_eq!(range_register_for(6.0), Ok(139));
/// assert!((max_range_for_register(139) - 6.02).abs() < 1e-12);
/// ```
pub fn range_register_for(max_range_m: f64) -> Result<u8, ParamError> {
    let err = ParamError::new(
        "srf08.max_range",
        max_range_m,
        "a range in metres, 0 < max_range <= 11.008",
    );
    if !(max_range_m.is_finite() && max_range_m > 0.0) {
        return Err(err);
    }
    // Work in millimetres; the small tolerance keeps exact multiples (1.075 m) from
    // rounding up to the next register value.
    let n = libm::ceil((max_range_m * 1000.0 - RANGE_STEP_MM) / RANGE_STEP_MM - 1e-9);
    let n = n.max(0.0);
    if n > f64::from(u8::MAX) {
        return Err(err);
    }
    // In 0..=255 after the checks above.
    Ok(n as u8)
}

/// The maximum range in metres of range register value `n`: `n x 43 mm + 43 mm`.
pub fn max_range_for_register(n: u8) -> f64 {
    (f64::from(n) * RANGE_STEP_MM + RANGE_STEP_MM) / 1000.0
}

/// The time a ranging takes with range register `n`: the round trip of sound to the
/// maximum range plus 1 ms, `1 ms + range_mm / 172 ms` (65 ms at the power-up setting).
pub fn ranging_time_for_register(n: u8) -> Duration {
    let range_mm = f64::from(n) * RANGE_STEP_MM + RANGE_STEP_MM;
    Duration::from_secs_f64((1.0 + range_mm / 172.0) / 1000.0)
}

/// What the last ranging this driver started was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Started {
    unit: Unit,
    ann: bool,
}

/// A Devantech SRF-08 on an I2C bus.
///
/// The driver remembers the unit of the last ranging it started (to type the results),
/// the range register it wrote (to know how long a ranging takes) and its address.
#[derive(Debug)]
pub struct Srf08<I2C> {
    i2c: I2C,
    address: Address,
    range_register: u8,
    started: Option<Started>,
    poll_interval: Duration,
}

impl<I2C, E> Srf08<I2C>
where
    I2C: I2c<Error = E>,
    E: embedded_hal::i2c::Error,
{
    /// A driver for the sensor at `address` on `i2c`. Sends nothing.
    pub fn new(i2c: I2C, address: Address) -> Self {
        Self {
            i2c,
            address,
            range_register: POWER_ON_RANGE_REGISTER,
            started: None,
            poll_interval: DEFAULT_POLL_INTERVAL,
        }
    }

    /// Give the bus back.
    pub fn destroy(self) -> I2C {
        self.i2c
    }

    /// The sensor's current address.
    pub fn address(&self) -> Address {
        self.address
    }

    /// The range register value the driver last wrote (255 after power-up).
    pub fn range_register(&self) -> u8 {
        self.range_register
    }

    /// The current maximum range, metres, from the range register.
    pub fn max_range(&self) -> f64 {
        max_range_for_register(self.range_register)
    }

    /// How long a ranging takes with the current range setting.
    pub fn ranging_time(&self) -> Duration {
        ranging_time_for_register(self.range_register)
    }

    /// The interval at which [`Srf08::wait_ready`] polls.
    pub fn poll_interval(&self) -> Duration {
        self.poll_interval
    }

    /// Change the polling interval of [`Srf08::wait_ready`]; it must be positive.
    pub fn set_poll_interval(&mut self, interval: Duration) -> Result<(), Error<E>> {
        if interval.is_zero() {
            return Err(Error::InvalidInput(ParamError::new(
                "srf08.poll_interval",
                0.0,
                "a positive duration",
            )));
        }
        self.poll_interval = interval;
        Ok(())
    }

    /// Start a ranging with the result in `unit`; returns at once. The sensor is busy for
    /// about [`Srf08::ranging_time`]; then read it with [`Srf08::read_range`] or
    /// [`Srf08::read_echoes`].
    pub fn start_ranging(&mut self, unit: Unit) -> Result<(), Error<E>> {
        self.write_register(reg::COMMAND, unit.ranging_command())?;
        self.started = Some(Started { unit, ann: false });
        Ok(())
    }

    /// Start an ANN-mode ranging (first echo in `unit`, then 32 ANN bins); returns at once.
    /// Read the bins with [`Srf08::read_ann`].
    pub fn start_ann(&mut self, unit: Unit) -> Result<(), Error<E>> {
        self.write_register(reg::COMMAND, unit.ann_command())?;
        self.started = Some(Started { unit, ann: true });
        Ok(())
    }

    /// Whether the sensor has finished ranging: reads register 0, where 0xFF or a NACK
    /// ([`ErrorKind::NoAcknowledge`]) mean it is still busy. Other bus errors are returned:
    /// a caller that polls a ranging should take them as "not ready" until the ranging's
    /// deadline, as [`Srf08::wait_ready`] and the robot loop do, since a HAL may report the
    /// busy sensor's NACK as another kind.
    pub fn is_ready(&mut self) -> Result<bool, Error<E>> {
        let mut buf = [0u8; 1];
        match self.i2c.write_read(
            self.address.seven_bit(),
            &[reg::SOFTWARE_REVISION],
            &mut buf,
        ) {
            Ok(()) => Ok(buf[0] != BUSY_BYTE),
            Err(e) if matches!(e.kind(), ErrorKind::NoAcknowledge(_)) => Ok(false),
            Err(e) => Err(Error::I2c(e)),
        }
    }

    /// Poll [`Srf08::is_ready`] every [`Srf08::poll_interval`] until the sensor is ready:
    /// at most `timeout / poll_interval + 1` polls (the first at once).
    ///
    /// Like the Linux kernel's `srf08` driver, any bus error while polling counts as "not
    /// ready yet": a ranging SRF-08 does not acknowledge its address, and not every HAL
    /// reports that as [`ErrorKind::NoAcknowledge`] (a Raspberry Pi's `EREMOTEIO` arrives
    /// through linux-embedded-hal 0.5 as [`ErrorKind::Other`]). At the timeout the result is
    /// the last poll's bus error, or [`Error::Timeout`] if the sensor answered busy.
    pub fn wait_ready(
        &mut self,
        delay: &mut impl DelayNs,
        timeout: Duration,
    ) -> Result<(), Error<E>> {
        let polls = timeout.as_nanos() / self.poll_interval.as_nanos() + 1;
        let mut n = 0u128;
        loop {
            let last = match self.is_ready() {
                Ok(true) => return Ok(()),
                Ok(false) => Error::Timeout,
                Err(e) => e,
            };
            n += 1;
            if n >= polls {
                return Err(last);
            }
            delay_for(delay, self.poll_interval);
        }
    }

    /// The first (nearest) echo of the last ranging, `None` if nothing was heard.
    ///
    /// Errors: [`Error::NotStarted`] if this driver started no ranging, [`Error::Busy`] if
    /// the sensor answers 0xFFFF (still ranging).
    pub fn read_range(&mut self) -> Result<Option<Distance>, Error<E>> {
        let started = self.started.ok_or(Error::NotStarted)?;
        let mut buf = [0u8; 2];
        self.read_registers(reg::FIRST_ECHO, &mut buf)?;
        match u16::from_be_bytes(buf) {
            BUSY_WORD => Err(Error::Busy),
            0 => Ok(None),
            v => Ok(Some(Distance::new(started.unit, v))),
        }
    }

    /// All echoes of the last (normal mode) ranging, nearest first, up to the first empty
    /// slot. Reads registers 2..=35 in one transfer.
    ///
    /// Errors: [`Error::NotStarted`], [`Error::WrongMode`] after an ANN-mode start,
    /// [`Error::Busy`] if the first word reads 0xFFFF.
    pub fn read_echoes(&mut self) -> Result<Echoes, Error<E>> {
        let started = self.started.ok_or(Error::NotStarted)?;
        if started.ann {
            return Err(Error::WrongMode);
        }
        let mut buf = [0u8; 2 * ECHO_COUNT];
        self.read_registers(reg::FIRST_ECHO, &mut buf)?;
        let mut echoes = Echoes {
            unit: started.unit,
            raw: [0; ECHO_COUNT],
            len: 0,
        };
        for (slot, pair) in echoes.raw.iter_mut().zip(buf.chunks_exact(2)) {
            let v = u16::from_be_bytes([pair[0], pair[1]]);
            if v == 0 {
                break;
            }
            if v == BUSY_WORD && echoes.len == 0 {
                return Err(Error::Busy);
            }
            *slot = v;
            echoes.len += 1;
        }
        Ok(echoes)
    }

    /// The 32 ANN bins of the last ANN-mode ranging (registers 4..=35). The first echo is
    /// still available from [`Srf08::read_range`].
    ///
    /// Errors: [`Error::NotStarted`], [`Error::WrongMode`] after a normal-mode start.
    pub fn read_ann(&mut self) -> Result<AnnBins, Error<E>> {
        let started = self.started.ok_or(Error::NotStarted)?;
        if !started.ann {
            return Err(Error::WrongMode);
        }
        let mut bins = [0u8; ANN_BIN_COUNT];
        self.read_registers(reg::FIRST_ANN_BIN, &mut bins)?;
        Ok(AnnBins { bins })
    }

    /// The light sensor reading (register 1), updated at each ranging; 0..=255, brighter
    /// is higher.
    pub fn read_light(&mut self) -> Result<u8, Error<E>> {
        let mut buf = [0u8; 1];
        self.read_registers(reg::LIGHT, &mut buf)?;
        Ok(buf[0])
    }

    /// The firmware revision (register 0). [`Error::Busy`] while ranging (reads 0xFF).
    pub fn software_revision(&mut self) -> Result<u8, Error<E>> {
        let mut buf = [0u8; 1];
        self.read_registers(reg::SOFTWARE_REVISION, &mut buf)?;
        if buf[0] == BUSY_BYTE {
            Err(Error::Busy)
        } else {
            Ok(buf[0])
        }
    }

    /// Set the maximum analogue gain register (0..=31; the sensor's gain is non-linear in
    /// it). Lower the gain together with the range to fire faster without ghost echoes.
    /// Out-of-range values are rejected without bus traffic. The sensor resets it to 31 at
    /// power-up.
    pub fn set_max_gain(&mut self, gain: u8) -> Result<(), Error<E>> {
        if gain > MAX_GAIN {
            return Err(Error::InvalidInput(ParamError::new(
                "srf08.max_gain",
                f64::from(gain),
                "an integer in 0..=31",
            )));
        }
        self.write_register(reg::MAX_GAIN, gain)
    }

    /// Write the range register: the maximum range becomes `n x 43 mm + 43 mm` and a
    /// ranging takes [`ranging_time_for_register`]`(n)`.
    pub fn set_range_register(&mut self, n: u8) -> Result<(), Error<E>> {
        self.write_register(reg::RANGE, n)?;
        self.range_register = n;
        Ok(())
    }

    /// Set the maximum range to at least `max_range_m` metres (see [`range_register_for`])
    /// and return the range actually set, metres. Invalid ranges are rejected without bus
    /// traffic.
    pub fn set_max_range(&mut self, max_range_m: f64) -> Result<f64, Error<E>> {
        let n = range_register_for(max_range_m)?;
        self.set_range_register(n)?;
        Ok(max_range_for_register(n))
    }

    /// Give the sensor a new address: the four separate writes 0xA0, 0xAA, 0xA5, then the
    /// new address in 8-bit form, to register 0. Only one sensor may be on the bus at the
    /// old address. The driver talks to `new` afterwards; if a write fails it keeps the
    /// old address.
    pub fn change_address(&mut self, new: Address) -> Result<(), Error<E>> {
        for byte in cmd::CHANGE_ADDRESS {
            self.write_register(reg::COMMAND, byte)?;
        }
        self.write_register(reg::COMMAND, new.eight_bit())?;
        self.address = new;
        Ok(())
    }

    /// Blocking measurement in centimetres: start, wait the nominal ranging time, poll
    /// until ready (for up to one more ranging time), read the first echo.
    pub fn measure_cm(&mut self, delay: &mut impl DelayNs) -> Result<Option<Distance>, Error<E>> {
        self.start_ranging(Unit::Centimetres)?;
        let t = self.ranging_time();
        delay_for(delay, t);
        self.wait_ready(delay, t)?;
        self.read_range()
    }

    fn write_register(&mut self, register: u8, value: u8) -> Result<(), Error<E>> {
        self.i2c
            .write(self.address.seven_bit(), &[register, value])
            .map_err(Error::I2c)
    }

    fn read_registers(&mut self, first: u8, buf: &mut [u8]) -> Result<(), Error<E>> {
        self.i2c
            .write_read(self.address.seven_bit(), &[first], buf)
            .map_err(Error::I2c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    #[test]
    fn addresses_cover_exactly_the_sixteen_legal_ones() {
        let all: Vec<u8> = Address::all().map(Address::eight_bit).collect();
        assert_eq!(all.len(), 16);
        assert_eq!(all.first(), Some(&0xE0));
        assert_eq!(all.last(), Some(&0xFE));
        assert!(Address::new(0x6F).is_err());
        assert!(Address::new(0x80).is_err());
        assert!(Address::from_eight_bit(0xE1).is_err());
        assert!(Address::from_eight_bit(0xDE).is_err());
        assert_eq!(Address::from_eight_bit(0xFE), Address::new(0x7F));
    }

    #[test]
    fn address_error_names_the_key() {
        let e = Address::new(0x20).unwrap_err();
        assert_eq!(e.name, "srf08.address");
        assert_eq!(e.value, 32.0);
    }

    #[test]
    fn range_register_from_metres_matches_formula() {
        // N = ceil((m - 0.043) / 0.043)
        assert_eq!(range_register_for(0.043), Ok(0));
        assert_eq!(range_register_for(0.01), Ok(0));
        assert_eq!(range_register_for(0.086), Ok(1));
        assert_eq!(range_register_for(0.087), Ok(2));
        assert_eq!(range_register_for(1.0), Ok(23)); // 23 * 43 + 43 = 1032 mm
        assert_eq!(range_register_for(11.008), Ok(255));
        assert!(range_register_for(11.01).is_err());
        assert!(range_register_for(0.0).is_err());
        assert!(range_register_for(-1.0).is_err());
        assert!(range_register_for(f64::NAN).is_err());
    }

    #[test]
    fn register_range_reaches_the_request() {
        for mm in 1..=11_008u32 {
            let m = f64::from(mm) / 1000.0;
            let n = range_register_for(m).unwrap();
            assert!(max_range_for_register(n) >= m - 1e-12, "{m} -> {n}");
            if n > 0 {
                assert!(max_range_for_register(n - 1) < m, "{m} -> {n} not minimal");
            }
        }
    }

    #[test]
    fn power_on_ranging_time_is_65_ms() {
        let t = ranging_time_for_register(POWER_ON_RANGE_REGISTER);
        assert!((t.as_secs_f64() - 0.065).abs() < 0.0005, "{t:?}");
    }

    #[test]
    fn distance_conversions() {
        assert_eq!(Distance::Centimetres(123).metres(), Some(1.23));
        assert!((Distance::Inches(100).metres().unwrap() - 2.54).abs() < 1e-12);
        // 5831 us round trip at 343 m/s = 1.0000 m
        let d = Distance::Microseconds(5831).metres_at(SPEED_OF_SOUND);
        assert!((d - 1.0).abs() < 1e-3, "{d}");
        assert_eq!(Distance::new(Unit::Inches, 7), Distance::Inches(7));
        assert_eq!(Distance::Inches(7).unit(), Unit::Inches);
        assert_eq!(Distance::Inches(7).raw(), 7);
    }

    #[test]
    fn ann_bin_is_about_352_mm() {
        let (near, far) = AnnBins::bin_range_m(1, SPEED_OF_SOUND).unwrap();
        assert!((far - near - 0.3512).abs() < 1e-3, "{near} {far}");
        assert!(AnnBins::bin_range_m(32, SPEED_OF_SOUND).is_none());
    }
}
