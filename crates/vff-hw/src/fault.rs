//! What kind of fault a hardware error is: [`FaultKind`] and the [`HardwareError`] trait that
//! every sensor, turret and drive error implements.
//!
//! The robot loop reports hardware errors as values (`vff_hw::robot::Fault` in its events): code that
//! reacts to a fault matches on the kind (an I2C NACK, a pin that cannot be driven, a bus that
//! hangs) with embedded-hal's own error kinds where the error comes from a bus or a pin, and
//! the message is the driver's `Display` text for people.
//!
//! ```
//! use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
//! use vff_hw::fault::{FaultKind, HardwareError};
//! use vff_hw::srf08;
//! let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
//! let e: srf08::Error<ErrorKind> = srf08::Error::I2c(nack);
//! assert_eq!(e.fault_kind(), FaultKind::I2c(nack));
//! assert!(e.to_string().starts_with("SRF-08 I2C bus error"));
//! ```

use core::convert::Infallible;
use core::fmt;

use embedded_hal::{digital, i2c};

use crate::{drive, srf08, stepper};

/// The kind of a hardware fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FaultKind {
    /// The I2C bus reported an error; embedded-hal's kind of it (a NACK, a lost arbitration,
    /// a bus error, an overrun, or another).
    I2c(i2c::ErrorKind),
    /// An output pin could not be set; embedded-hal's kind of it.
    Pin(digital::ErrorKind),
    /// The device did not finish in time (a ranging, a bus transfer that hangs).
    Timeout,
    /// An argument was out of range or not finite; nothing was sent to the hardware.
    InvalidInput,
    /// The hardware cannot do what was asked (a microstep resolution the chip lacks, a
    /// result the sensor's mode does not give, a result of a ranging never started).
    Unsupported,
    /// The operating system refused a device file (the kernel driver's files).
    Io,
    /// A device answered with content its driver does not write (a wrong device).
    BadData,
    /// The part of the program that talks to the device is gone (a worker thread ended).
    Disconnected,
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultKind::I2c(k) => write!(f, "I2C: {k}"),
            FaultKind::Pin(k) => write!(f, "pin: {k:?}"),
            FaultKind::Timeout => f.write_str("timeout"),
            FaultKind::InvalidInput => f.write_str("invalid input"),
            FaultKind::Unsupported => f.write_str("unsupported"),
            FaultKind::Io => f.write_str("I/O"),
            FaultKind::BadData => f.write_str("bad data"),
            FaultKind::Disconnected => f.write_str("disconnected"),
        }
    }
}

/// An error of a sensor, a turret or a drive: a message for people (`Display`) and a
/// [`FaultKind`] for code.
pub trait HardwareError: fmt::Debug + fmt::Display {
    /// What kind of fault this is.
    fn fault_kind(&self) -> FaultKind;
}

impl HardwareError for Infallible {
    fn fault_kind(&self) -> FaultKind {
        match *self {}
    }
}

impl<E: i2c::Error> HardwareError for srf08::Error<E> {
    fn fault_kind(&self) -> FaultKind {
        match self {
            srf08::Error::I2c(e) => FaultKind::I2c(e.kind()),
            srf08::Error::InvalidInput(_) => FaultKind::InvalidInput,
            srf08::Error::Timeout | srf08::Error::Busy => FaultKind::Timeout,
            srf08::Error::NotStarted | srf08::Error::WrongMode => FaultKind::Unsupported,
        }
    }
}

impl<E: digital::Error> HardwareError for stepper::Error<E> {
    fn fault_kind(&self) -> FaultKind {
        match self {
            stepper::Error::Pin(e) => FaultKind::Pin(e.kind()),
            stepper::Error::UnsupportedMicrostep(_) | stepper::Error::NoModePins => {
                FaultKind::Unsupported
            }
        }
    }
}

impl<E: HardwareError> HardwareError for drive::Error<E> {
    fn fault_kind(&self) -> FaultKind {
        match self {
            drive::Error::Motor { error, .. } => error.fault_kind(),
            drive::Error::InvalidInput(_) => FaultKind::InvalidInput,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vff_core::ParamError;

    #[derive(Debug)]
    struct Pin;
    impl digital::Error for Pin {
        fn kind(&self) -> digital::ErrorKind {
            digital::ErrorKind::Other
        }
    }

    #[test]
    fn driver_errors_keep_embedded_hals_kind() {
        let e: stepper::Error<Pin> = stepper::Error::Pin(Pin);
        assert_eq!(e.fault_kind(), FaultKind::Pin(digital::ErrorKind::Other));
        let d = drive::Error::Motor {
            wheel: drive::Wheel::Left,
            error: e,
        };
        assert_eq!(d.fault_kind(), FaultKind::Pin(digital::ErrorKind::Other));
        let p: drive::Error<stepper::Error<Pin>> =
            drive::Error::InvalidInput(ParamError::new("drive.v", f64::NAN, "finite"));
        assert_eq!(p.fault_kind(), FaultKind::InvalidInput);
        let s: srf08::Error<i2c::ErrorKind> = srf08::Error::Timeout;
        assert_eq!(s.fault_kind(), FaultKind::Timeout);
        let s: srf08::Error<i2c::ErrorKind> = srf08::Error::I2c(i2c::ErrorKind::Bus);
        assert_eq!(s.fault_kind(), FaultKind::I2c(i2c::ErrorKind::Bus));
    }
}
