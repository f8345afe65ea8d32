//! Test helpers shared by the integration tests: I2C transaction shorthands for the SRF-08,
//! and recording fakes (pins, delay, stepper) that log into one shared timeline so tests
//! can check the order of pin changes and delays across pins.
#![allow(dead_code, missing_docs)]

use core::cell::RefCell;
use std::rc::Rc;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{self, ErrorType, OutputPin};
use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::i2c::Transaction;
use vff_hw::stepper::{Direction, Stepper};

/// The SRF-08's default 7-bit address.
pub const ADDR: u8 = 0x70;

/// A write of `value` to `register` at `addr`.
pub fn write(addr: u8, register: u8, value: u8) -> Transaction {
    Transaction::write(addr, vec![register, value])
}

/// A read of `data.len()` bytes from `register` at `addr`, answering `data`.
pub fn read(addr: u8, register: u8, data: &[u8]) -> Transaction {
    Transaction::write_read(addr, vec![register], data.to_vec())
}

/// A read of register 0 (software revision / busy flag) answering `value`.
pub fn poll(addr: u8, value: u8) -> Transaction {
    read(addr, 0, &[value])
}

/// A read of register 0 that the sensor does not acknowledge (it is ranging).
pub fn poll_nack(addr: u8) -> Transaction {
    read(addr, 0, &[0]).with_error(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address))
}

/// One event on the shared timeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Pin `name` was set high (`true`) or low.
    Pin(&'static str, bool),
    /// A delay of this many nanoseconds.
    Delay(u64),
}

/// The shared timeline.
pub type Log = Rc<RefCell<Vec<Event>>>;

pub fn log() -> Log {
    Rc::new(RefCell::new(Vec::new()))
}

/// The error of a [`RecPin`] that was told to fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PinFault;

impl digital::Error for PinFault {
    fn kind(&self) -> digital::ErrorKind {
        digital::ErrorKind::Other
    }
}

/// An output pin that records every write; it can be told to fail from the n-th write on.
#[derive(Debug, Clone)]
pub struct RecPin {
    pub name: &'static str,
    pub log: Log,
    pub fail_after: Option<usize>,
    writes: usize,
}

impl RecPin {
    pub fn new(name: &'static str, log: &Log) -> Self {
        Self {
            name,
            log: log.clone(),
            fail_after: None,
            writes: 0,
        }
    }

    /// A pin whose writes fail after `n` successful ones.
    pub fn failing_after(name: &'static str, log: &Log, n: usize) -> Self {
        Self {
            fail_after: Some(n),
            ..Self::new(name, log)
        }
    }

    fn set(&mut self, high: bool) -> Result<(), PinFault> {
        if self.fail_after.is_some_and(|n| self.writes >= n) {
            return Err(PinFault);
        }
        self.writes += 1;
        self.log.borrow_mut().push(Event::Pin(self.name, high));
        Ok(())
    }
}

impl ErrorType for RecPin {
    type Error = PinFault;
}

impl OutputPin for RecPin {
    fn set_low(&mut self) -> Result<(), PinFault> {
        self.set(false)
    }

    fn set_high(&mut self) -> Result<(), PinFault> {
        self.set(true)
    }
}

/// A delay that records how long it was asked to wait (and does not wait).
#[derive(Debug, Clone)]
pub struct RecDelay {
    pub log: Log,
}

impl RecDelay {
    pub fn new(log: &Log) -> Self {
        Self { log: log.clone() }
    }
}

impl DelayNs for RecDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.log.borrow_mut().push(Event::Delay(u64::from(ns)));
    }

    fn delay_us(&mut self, us: u32) {
        self.log
            .borrow_mut()
            .push(Event::Delay(u64::from(us) * 1_000));
    }

    fn delay_ms(&mut self, ms: u32) {
        self.log
            .borrow_mut()
            .push(Event::Delay(u64::from(ms) * 1_000_000));
    }
}

/// Total nanoseconds of delay in `events`.
pub fn total_delay(events: &[Event]) -> u64 {
    events
        .iter()
        .map(|e| match e {
            Event::Delay(ns) => *ns,
            Event::Pin(..) => 0,
        })
        .sum()
}

/// The levels written, as (pin, level), without the delays.
pub fn pin_writes(events: &[Event]) -> Vec<(&'static str, bool)> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Pin(n, h) => Some((*n, *h)),
            Event::Delay(_) => None,
        })
        .collect()
}

/// The error of a [`FakeStepper`] told to fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepFault;

/// A stepper that counts steps, remembers every direction and can fail after n steps.
#[derive(Debug, Clone, Default)]
pub struct FakeStepper {
    pub position: i64,
    pub steps: Vec<Direction>,
    pub releases: usize,
    pub fail_after: Option<usize>,
}

impl Stepper for FakeStepper {
    type Error = StepFault;

    fn step(&mut self, direction: Direction) -> Result<(), StepFault> {
        if self.fail_after.is_some_and(|n| self.steps.len() >= n) {
            return Err(StepFault);
        }
        self.steps.push(direction);
        self.position += direction.sign();
        Ok(())
    }

    fn position(&self) -> i64 {
        self.position
    }

    fn set_position(&mut self, position: i64) {
        self.position = position;
    }

    fn release(&mut self) -> Result<(), StepFault> {
        self.releases += 1;
        Ok(())
    }
}
