//! The SRF-08 through the Linux kernel's IIO driver (`srf08`): the same [`RangeSensor`] as
//! the I2C driver, over the driver's sysfs files. The driver also serves the SRF02 and the
//! SRF10; this backend refuses them (see [`DRIVER_NAMES`]).
//!
//! The files, in the IIO device's directory (e.g. `/sys/bus/iio/devices/iio:device0`):
//!
//! | file | content |
//! |---|---|
//! | `in_distance_raw` | read: one ranging in centimetres (the read blocks while the sensor ranges); `0` = no echo |
//! | `in_distance_scale` | metres per raw unit, `0.010000` |
//! | `sensor_max_range` | the maximum range in metres, a multiple of 0.043 m (`6.020`); write to set it |
//! | `sensor_sensitivity` | the maximum gain as the driver's gain *value* (94 ... 1025), not the register index 0..=31; write to set it |
//! | `name` | `srf08` (the driver also binds `srf02` and `srf10`, which this backend refuses) |
//!
//! A read of `in_distance_raw` writes the ranging command, sleeps `1 + range_mm / 172` ms and
//! polls the sensor's register 0 a few times before it reads the echo, so it blocks for the
//! whole ranging (36 ms at 6 m, 65 ms at the power-up range). [`IioSrf08`] therefore reads
//! it on a worker thread: [`RangeSensor::start`] sends the thread a request and returns,
//! [`RangeSensor::poll`] looks for the answer without waiting. A failed ranging (the driver
//! reports `EIO` when the sensor does not answer) is an error of that poll.
//!
//! While the kernel driver is bound to the sensor, user space cannot talk to its address
//! through `/dev/i2c-N` (the `I2C_SLAVE` request fails with `EBUSY`): use one backend or the
//! other (`echo 0x70 > /sys/bus/i2c/devices/i2c-1/delete_device` unbinds it).
//!
//! This backend is plain `std` file I/O: it needs no cargo feature, and its tests run
//! against a fake sysfs tree in a temporary directory.

use core::fmt;
use std::format;
use std::fs::{self, OpenOptions};
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};

use crate::fault::{FaultKind, HardwareError};
use crate::robot::{RangePoll, RangeSensor};
use crate::srf08::range_register_for;

/// The `srf08` driver's gain values (`sensor_sensitivity`) for the SRF-08's max-gain
/// register values 0..=31 (the index).
pub const SENSITIVITY_VALUES: [u16; 32] = [
    94, 97, 100, 103, 107, 110, 114, 118, 123, 128, 133, 139, 145, 152, 159, 168, 177, 187, 199,
    212, 227, 245, 265, 288, 317, 352, 395, 450, 524, 626, 777, 1025,
];

/// The file of one ranging in raw units.
pub const FILE_RAW: &str = "in_distance_raw";
/// The file of the raw unit in metres.
pub const FILE_SCALE: &str = "in_distance_scale";
/// The file of the maximum range in metres.
pub const FILE_MAX_RANGE: &str = "sensor_max_range";
/// The file of the maximum gain value.
pub const FILE_SENSITIVITY: &str = "sensor_sensitivity";
/// The file of the device's name.
pub const FILE_NAME: &str = "name";
/// The device name this backend accepts. The kernel's `srf08` driver also registers
/// `srf02` (which has no `sensor_max_range`) and `srf10` (whose `sensor_sensitivity` takes
/// another gain table): the range and the gain written here would be wrong for them.
pub const DRIVER_NAMES: [&str; 1] = ["srf08"];

/// An error of the IIO backend; every variant names the file it concerns.
///
/// `Debug` prints the same text as `Display`, so the robot's log lines read well.
pub enum IioError {
    /// A file could not be opened, read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// `"read"` or `"write"`.
        op: &'static str,
        /// What the operating system said.
        source: io::Error,
    },
    /// A file's content is not what the driver writes.
    Parse {
        /// The file.
        path: PathBuf,
        /// The content (trimmed).
        text: String,
        /// What was expected.
        expected: &'static str,
    },
    /// The directory is an IIO device of another driver.
    WrongDevice {
        /// The `name` file.
        path: PathBuf,
        /// Its content.
        name: String,
    },
    /// A setting the driver cannot take.
    Value {
        /// The file it was meant for.
        path: PathBuf,
        /// The value asked for.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// [`RangeSensor::poll`] without a ranging started.
    NotRanging {
        /// The raw file.
        path: PathBuf,
    },
    /// The worker thread that reads the raw file is gone.
    WorkerGone {
        /// The raw file.
        path: PathBuf,
    },
}

impl IioError {
    /// The file the error concerns.
    pub fn path(&self) -> &Path {
        match self {
            IioError::Io { path, .. }
            | IioError::Parse { path, .. }
            | IioError::WrongDevice { path, .. }
            | IioError::Value { path, .. }
            | IioError::NotRanging { path }
            | IioError::WorkerGone { path } => path,
        }
    }
}

impl fmt::Display for IioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IioError::Io { path, op, source } => {
                write!(f, "cannot {op} {}: {source}", path.display())?;
                match source.raw_os_error() {
                    Some(5) if *op == "read" => {
                        f.write_str(" (the driver got no answer from the sensor)")
                    }
                    Some(22) if *op == "write" => f.write_str(" (the driver rejected the value)"),
                    _ => Ok(()),
                }
            }
            IioError::Parse {
                path,
                text,
                expected,
            } => write!(f, "{}: read {text:?}, expected {expected}", path.display()),
            IioError::WrongDevice { path, name } => write!(
                f,
                "{}: the IIO device is `{name}`: this backend drives only the SRF-08 (`srf08`; \
                 the kernel's srf02 has no sensor_max_range, its srf10 another gain table)",
                path.display()
            ),
            IioError::Value {
                path,
                value,
                expected,
            } => write!(
                f,
                "{}: cannot set {value}: expected {expected}",
                path.display()
            ),
            IioError::NotRanging { path } => {
                write!(f, "{}: polled without a ranging started", path.display())
            }
            IioError::WorkerGone { path } => {
                write!(f, "{}: the ranging thread has stopped", path.display())
            }
        }
    }
}

impl fmt::Debug for IioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl HardwareError for IioError {
    fn fault_kind(&self) -> FaultKind {
        match self {
            IioError::Io { .. } => FaultKind::Io,
            IioError::Parse { .. } | IioError::WrongDevice { .. } => FaultKind::BadData,
            IioError::Value { .. } => FaultKind::InvalidInput,
            IioError::NotRanging { .. } => FaultKind::Unsupported,
            IioError::WorkerGone { .. } => FaultKind::Disconnected,
        }
    }
}

impl core::error::Error for IioError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            IioError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn read_text(path: &Path) -> Result<String, IioError> {
    fs::read_to_string(path)
        .map(|s| s.trim().to_string())
        .map_err(|source| IioError::Io {
            path: path.to_path_buf(),
            op: "read",
            source,
        })
}

fn write_text(path: &Path, text: &str) -> Result<(), IioError> {
    let err = |source| IioError::Io {
        path: path.to_path_buf(),
        op: "write",
        source,
    };
    // No `create`: a missing attribute is an error, not a new file.
    let mut f = OpenOptions::new()
        .write(true)
        .truncate(true)
        .open(path)
        .map_err(err)?;
    f.write_all(text.as_bytes()).map_err(err)
}

fn read_number(path: &Path, expected: &'static str) -> Result<f64, IioError> {
    let text = read_text(path)?;
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(IioError::Parse {
            path: path.to_path_buf(),
            text,
            expected,
        }),
    }
}

/// One ranging: read the raw file once (blocking for the ranging), in raw units.
fn read_raw(path: &Path) -> Result<u32, IioError> {
    let text = read_text(path)?;
    text.parse::<u32>().map_err(|_| IioError::Parse {
        path: path.to_path_buf(),
        text,
        expected: "a distance in raw units, an integer >= 0",
    })
}

/// A request to the worker: its id.
type Request = u64;
/// An answer of the worker: the request's id and the raw reading.
type Answer = (u64, Result<u32, IioError>);

/// An SRF-08 behind the kernel's IIO `srf08` driver. See the [module docs](self).
pub struct IioSrf08 {
    dir: PathBuf,
    raw_path: PathBuf,
    scale: f64,
    max_range: f64,
    requests: Sender<Request>,
    answers: Receiver<Answer>,
    pending: Option<u64>,
    next_id: u64,
}

impl fmt::Debug for IioSrf08 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("IioSrf08")
            .field("dir", &self.dir)
            .field("scale", &self.scale)
            .field("max_range", &self.max_range)
            .field("pending", &self.pending)
            .finish_non_exhaustive()
    }
}

impl IioSrf08 {
    /// Open the IIO device directory `dir` (e.g. `/sys/bus/iio/devices/iio:device0`):
    /// check that it is the `srf08` driver's (its `name`, if present) and that
    /// `in_distance_raw` is there, read the scale and the maximum range, and start the
    /// worker thread. Changes no setting.
    pub fn open(dir: impl Into<PathBuf>) -> Result<Self, IioError> {
        let dir = dir.into();
        let name_path = dir.join(FILE_NAME);
        if name_path.exists() {
            let name = read_text(&name_path)?;
            if !DRIVER_NAMES.contains(&name.as_str()) {
                return Err(IioError::WrongDevice {
                    path: name_path,
                    name,
                });
            }
        }
        let raw_path = dir.join(FILE_RAW);
        if let Err(source) = fs::metadata(&raw_path) {
            return Err(IioError::Io {
                path: raw_path,
                op: "read",
                source,
            });
        }
        let scale = read_number(&dir.join(FILE_SCALE), "metres per raw unit, a number > 0")?;
        let max_range = read_number(
            &dir.join(FILE_MAX_RANGE),
            "a maximum range in metres, a number > 0",
        )?;
        let (requests, inbox) = mpsc::channel::<Request>();
        let (outbox, answers) = mpsc::channel::<Answer>();
        let worker_path = raw_path.clone();
        let spawned = std::thread::Builder::new()
            .name("srf08-iio".to_string())
            .spawn(move || {
                // Ends when the sensor is dropped (the request channel closes) or nobody
                // listens any more.
                while let Ok(id) = inbox.recv() {
                    if outbox.send((id, read_raw(&worker_path))).is_err() {
                        break;
                    }
                }
            });
        if let Err(source) = spawned {
            return Err(IioError::Io {
                path: raw_path,
                op: "read",
                source,
            });
        }
        Ok(Self {
            dir,
            raw_path,
            scale,
            max_range,
            requests,
            answers,
            pending: None,
            next_id: 0,
        })
    }

    /// The device directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Metres per raw unit (`in_distance_scale`, 0.01 for centimetres).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The maximum range, m (`sensor_max_range` as last read).
    pub fn max_range(&self) -> f64 {
        self.max_range
    }

    /// Set the maximum range to the smallest multiple of 43 mm that reaches `metres`
    /// (`0 < metres <= 11.008`), as the I2C driver's range register does; returns the range
    /// set, m, as the driver reads it back.
    pub fn set_max_range(&mut self, metres: f64) -> Result<f64, IioError> {
        let path = self.dir.join(FILE_MAX_RANGE);
        let register = range_register_for(metres).map_err(|_| IioError::Value {
            path: path.clone(),
            value: metres,
            expected: "a range in metres, 0 < max_range <= 11.008",
        })?;
        let mm = (u32::from(register) + 1) * 43;
        write_text(&path, &format!("{}.{:03}\n", mm / 1000, mm % 1000))?;
        self.max_range = read_number(&path, "a maximum range in metres, a number > 0")?;
        Ok(self.max_range)
    }

    /// The maximum gain value (`sensor_sensitivity`, 94 ... 1025).
    pub fn sensitivity(&self) -> Result<u16, IioError> {
        let path = self.dir.join(FILE_SENSITIVITY);
        let text = read_text(&path)?;
        text.parse::<u16>().map_err(|_| IioError::Parse {
            path,
            text,
            expected: "a gain value, one of 94 ... 1025",
        })
    }

    /// Set the maximum gain value; it must be one of [`SENSITIVITY_VALUES`] (the driver
    /// rejects anything else).
    pub fn set_sensitivity(&mut self, gain: u16) -> Result<(), IioError> {
        let path = self.dir.join(FILE_SENSITIVITY);
        if !SENSITIVITY_VALUES.contains(&gain) {
            return Err(IioError::Value {
                path,
                value: f64::from(gain),
                expected: "one of the driver's gain values 94, 97, 100, ... 777, 1025",
            });
        }
        write_text(&path, &format!("{gain}\n"))
    }

    /// Set the maximum gain by the SRF-08's register index 0..=31 (as `srf08.max_gain` in
    /// the configuration): writes the matching gain value.
    pub fn set_max_gain_register(&mut self, register: u8) -> Result<(), IioError> {
        match SENSITIVITY_VALUES.get(usize::from(register)) {
            Some(&gain) => self.set_sensitivity(gain),
            None => Err(IioError::Value {
                path: self.dir.join(FILE_SENSITIVITY),
                value: f64::from(register),
                expected: "a max-gain register index in 0..=31",
            }),
        }
    }

    /// One ranging on the calling thread (blocks for the ranging): the first echo in
    /// metres, `None` for no echo.
    pub fn range_blocking(&mut self) -> Result<Option<f64>, IioError> {
        read_raw(&self.raw_path).map(|raw| self.metres(raw))
    }

    fn metres(&self, raw: u32) -> Option<f64> {
        (raw > 0).then(|| f64::from(raw) * self.scale)
    }
}

impl RangeSensor for IioSrf08 {
    type Error = IioError;

    /// Ask the worker for one ranging; returns at once. A ranging still in flight is
    /// superseded: its answer is dropped when it comes.
    fn start(&mut self) -> Result<(), Self::Error> {
        let id = self.next_id;
        self.next_id += 1;
        self.requests.send(id).map_err(|_| IioError::WorkerGone {
            path: self.raw_path.clone(),
        })?;
        self.pending = Some(id);
        Ok(())
    }

    /// The worker's answer if it has come; never blocks.
    fn poll(&mut self) -> Result<RangePoll, Self::Error> {
        let Some(id) = self.pending else {
            return Err(IioError::NotRanging {
                path: self.raw_path.clone(),
            });
        };
        loop {
            match self.answers.try_recv() {
                Ok((answer, result)) if answer == id => {
                    self.pending = None;
                    return result.map(|raw| RangePoll::Done(self.metres(raw)));
                }
                // The answer to a superseded request.
                Ok(_) => {}
                Err(TryRecvError::Empty) => return Ok(RangePoll::Busy),
                Err(TryRecvError::Disconnected) => {
                    self.pending = None;
                    return Err(IioError::WorkerGone {
                        path: self.raw_path.clone(),
                    });
                }
            }
        }
    }

    /// The driver's wait, `1 ms + range_mm / 172 ms` (the round trip of sound to the
    /// maximum range), as for the I2C driver.
    fn nominal_ranging_time(&self) -> f64 {
        1e-3 + self.max_range / 172.0
    }

    fn range_limit(&self) -> f64 {
        self.max_range
    }
}
