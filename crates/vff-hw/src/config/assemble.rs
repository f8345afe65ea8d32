//! Building the robot from its configuration on any hardware: the motor lines, the build
//! errors and [`Config::assemble`] and its variants.

use core::fmt;
use std::format;
use std::string::String;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;
use embedded_hal::i2c::I2c;
use vff_core::ParamError;
use vff_core::math::Vec2;
use vff_core::navigator::Navigator;

use super::{Assembly, Config, LinePinError, LinesAssembly, MotorWiring, SensorAssembly};
use crate::drive::DiffDrive;
use crate::robot::{AnyStepper, Clock, LoopConfig, RangeSensor, Robot};
use crate::srf08::{self, Srf08};
use crate::stepper::{self, CoilOutputs, StepDir, Uln2003};
use crate::turret::Turret;

// ---------------------------------------------------------------------------------------
// Building the robot
// ---------------------------------------------------------------------------------------

/// Whether the motor line configured at `key` rests high: an ENABLE line (`*.enable`,
/// active low), so the driver is off. Every other motor line rests low: STEP, DIR, the
/// microstep pins, SLEEP (active low: asleep) and a ULN2003's inputs (coils off).
pub fn rests_high(key: &str) -> bool {
    key.ends_with(".enable")
}

/// The motor lines of a machine, for [`Config::assemble_on`]: single output lines for the
/// STEP/DIR drivers, and a group of four for each ULN2003.
pub trait MotorLines {
    /// One output line.
    type Pin: OutputPin;
    /// A ULN2003's four inputs.
    type Coils: CoilOutputs<Error = <Self::Pin as embedded_hal::digital::ErrorType>::Error>;
    /// Why a line could not be opened.
    type Error;

    /// Open GPIO line `line`, configured at `key` (e.g. `drive.left.step`), as an output at
    /// its rest level ([`rests_high`]).
    fn output(&mut self, key: &str, line: u32) -> Result<Self::Pin, Self::Error>;

    /// Open the four lines IN1..IN4 (`lines`) of the ULN2003 configured at
    /// `{section}.pins`, all low (coils off). The error names the line at fault.
    fn coils(
        &mut self,
        section: &str,
        lines: [u32; 4],
    ) -> Result<Self::Coils, LineError<Self::Error>>;
}

/// A motor line that could not be opened.
#[derive(Debug, Clone, PartialEq)]
pub struct LineError<E> {
    /// The config key of the line, e.g. `turret.pins[2]`.
    pub key: String,
    /// The line number.
    pub line: u32,
    /// The error.
    pub error: E,
}

/// Motor lines opened one by one by a function `(key, line) -> pin`; a ULN2003's four
/// inputs are four such pins.
struct PinFn<F>(F);

impl<P, E, F> MotorLines for PinFn<F>
where
    P: OutputPin,
    F: FnMut(&str, u32) -> Result<P, E>,
{
    type Pin = P;
    type Coils = [P; 4];
    type Error = E;

    fn output(&mut self, key: &str, line: u32) -> Result<P, E> {
        (self.0)(key, line)
    }

    fn coils(&mut self, section: &str, lines: [u32; 4]) -> Result<[P; 4], LineError<E>> {
        let mut open = |i: usize| {
            let key = format!("{section}.pins[{i}]");
            (self.0)(&key, lines[i]).map_err(|error| LineError {
                key,
                line: lines[i],
                error,
            })
        };
        Ok([open(0)?, open(1)?, open(2)?, open(3)?])
    }
}

/// Why [`Config::assemble`] could not build the robot. `IE` is the bus's error, `PE` the
/// pins' error, `OE` the error of opening a pin.
#[derive(Debug, Clone, PartialEq)]
pub enum BuildError<IE, PE, OE> {
    /// A parameter the drivers or the navigator reject (e.g. a start or target outside the
    /// grid's numbers).
    Param(ParamError),
    /// Setting up the SRF-08 (range and gain registers) failed.
    Sensor(srf08::Error<IE>),
    /// A GPIO line could not be opened.
    OpenPin {
        /// The config key of the pin.
        key: String,
        /// The line number.
        line: u32,
        /// The error.
        error: OE,
    },
    /// Setting up a stepper driver (microstep pins) failed.
    Stepper {
        /// The config section of the motor.
        section: &'static str,
        /// The error.
        error: stepper::Error<PE>,
    },
}

impl<IE, PE, OE> From<ParamError> for BuildError<IE, PE, OE> {
    fn from(e: ParamError) -> Self {
        BuildError::Param(e)
    }
}

impl<IE: fmt::Debug, PE: fmt::Debug, OE: fmt::Debug> fmt::Display for BuildError<IE, PE, OE> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BuildError::Param(e) => write!(f, "{e}"),
            BuildError::Sensor(e) => write!(f, "setting up the SRF-08: {e}"),
            BuildError::OpenPin { key, line, error } => {
                write!(f, "cannot open GPIO line {line} (`{key}`): {error:?}")
            }
            BuildError::Stepper { section, error } => {
                write!(f, "setting up the `{section}` motor: {error}")
            }
        }
    }
}

impl<IE: fmt::Debug, PE: fmt::Debug, OE: fmt::Debug> core::error::Error for BuildError<IE, PE, OE> {}

impl Config {
    /// Build the robot this configuration describes, heading for `target` (m), on any
    /// hardware: `i2c` is the bus with the SRF-08, `open_pin(key, line)` opens GPIO line
    /// `line` (configured at `key`) as an output, `delay()` makes a delay for a STEP/DIR
    /// driver's pulse timing, `clock` is the loop's clock.
    ///
    /// Writes the SRF-08's range and gain registers and the microstep pins; moves nothing.
    /// The odometry starts at `robot.start`.
    pub fn assemble<I2C, P, D, C, OE>(
        &self,
        target: Vec2,
        i2c: I2C,
        open_pin: impl FnMut(&str, u32) -> Result<P, OE>,
        delay: impl FnMut() -> D,
        clock: C,
    ) -> Assembly<I2C, P, D, C, OE>
    where
        I2C: I2c,
        P: OutputPin,
        D: DelayNs,
        C: Clock,
    {
        let mut sensor = Srf08::new(i2c, self.srf08.address);
        sensor
            .set_range_register(self.srf08.range_register())
            .map_err(BuildError::Sensor)?;
        sensor
            .set_max_gain(self.srf08.max_gain)
            .map_err(BuildError::Sensor)?;
        self.assemble_with_sensor(target, sensor, open_pin, delay, clock)
    }

    /// Like [`Config::assemble`], around a range sensor that is already set up (e.g. the
    /// kernel IIO driver's [`crate::iio::IioSrf08`]): opens the motor pins, builds the
    /// turret, the drive, the navigator and the loop. `IE` is free: this never returns
    /// [`BuildError::Sensor`].
    pub fn assemble_with_sensor<S, P, D, C, OE, IE>(
        &self,
        target: Vec2,
        sensor: S,
        open_pin: impl FnMut(&str, u32) -> Result<P, OE>,
        delay: impl FnMut() -> D,
        clock: C,
    ) -> SensorAssembly<S, P, D, C, IE, OE>
    where
        S: RangeSensor,
        P: OutputPin,
        D: DelayNs,
        C: Clock,
    {
        self.assemble_on(target, sensor, PinFn(open_pin), delay, clock)
    }

    /// Like [`Config::assemble_with_sensor`], with the motor lines from `lines`: each
    /// ULN2003's four inputs as one group ([`MotorLines::coils`]), every other line on its
    /// own ([`MotorLines::output`]).
    pub fn assemble_on<S, L, D, C, IE>(
        &self,
        target: Vec2,
        sensor: S,
        mut lines: L,
        mut delay: impl FnMut() -> D,
        clock: C,
    ) -> LinesAssembly<S, L, D, C, IE>
    where
        S: RangeSensor,
        L: MotorLines,
        D: DelayNs,
        C: Clock,
    {
        type Motor<L, D> = AnyStepper<<L as MotorLines>::Pin, D, <L as MotorLines>::Coils>;
        type Built<T, IE, L> = Result<T, BuildError<IE, LinePinError<L>, <L as MotorLines>::Error>>;
        let nav = Navigator::new(self.navigator_config(), self.robot.start, target)?;
        let mut motor =
            |section: &'static str, wiring: &MotorWiring| -> Built<Motor<L, D>, IE, L> {
                let open_error = |e: LineError<L::Error>| BuildError::OpenPin {
                    key: e.key,
                    line: e.line,
                    error: e.error,
                };
                let mut open = |key: String, line: u32| {
                    lines
                        .output(&key, line)
                        .map_err(|error| open_error(LineError { key, line, error }))
                };
                match *wiring {
                    MotorWiring::Uln2003 { pins, sequence } => {
                        let coils = lines.coils(section, pins).map_err(open_error)?;
                        Ok(AnyStepper::Uln2003(Uln2003::new(coils, sequence)))
                    }
                    MotorWiring::StepDir {
                        chip,
                        step,
                        dir,
                        enable,
                        sleep,
                        mode_pins,
                        microstep,
                    } => {
                        let step = open(format!("{section}.step"), step)?;
                        let dir = open(format!("{section}.dir"), dir)?;
                        let mut driver = StepDir::new(step, dir, delay(), chip.timing());
                        if let Some(line) = enable {
                            driver = driver.with_enable(open(format!("{section}.enable"), line)?);
                        }
                        if let Some(line) = sleep {
                            driver = driver.with_sleep(open(format!("{section}.sleep"), line)?);
                        }
                        if let Some([m0, m1, m2]) = mode_pins {
                            let pins = [
                                open(format!("{section}.mode_pins[0]"), m0)?,
                                open(format!("{section}.mode_pins[1]"), m1)?,
                                open(format!("{section}.mode_pins[2]"), m2)?,
                            ];
                            driver = driver.with_mode_pins(pins, chip.mode_table());
                            driver
                                .set_microstep(microstep)
                                .map_err(|error| BuildError::Stepper { section, error })?;
                        }
                        // De-energised (and asleep) until the first step.
                        driver
                            .disable()
                            .map_err(|error| BuildError::Stepper { section, error })?;
                        Ok(AnyStepper::StepDir(driver))
                    }
                }
            };
        let turret_motor = motor("turret", &self.turret.motor)?;
        let left = motor("drive.left", &self.drive.left)?;
        let right = motor("drive.right", &self.drive.right)?;
        let turret = Turret::new(turret_motor, self.turret.config)?;
        let drive = DiffDrive::new(self.drive.config, left, right, self.robot.start)?;
        let looping = LoopConfig {
            ping_interval: self.srf08.ping_interval,
            hold_turret: self.turret.hold,
            ..self.looping
        };
        Ok(Robot::new(nav, sensor, turret, drive, clock, looping)?)
    }
}

#[cfg(test)]
mod tests {
    use std::borrow::ToOwned;
    use std::vec::Vec;

    use super::*;
    use crate::config::Chip;
    use crate::stepper::Microstep;

    /// Motor lines that record what is opened and written.
    #[derive(Default)]
    struct RecLines {
        log: std::rc::Rc<core::cell::RefCell<Vec<String>>>,
    }

    struct RecLine(String, std::rc::Rc<core::cell::RefCell<Vec<String>>>);

    impl embedded_hal::digital::ErrorType for RecLine {
        type Error = core::convert::Infallible;
    }

    impl OutputPin for RecLine {
        fn set_low(&mut self) -> Result<(), Self::Error> {
            self.1.borrow_mut().push(format!("{}=0", self.0));
            Ok(())
        }
        fn set_high(&mut self) -> Result<(), Self::Error> {
            self.1.borrow_mut().push(format!("{}=1", self.0));
            Ok(())
        }
    }

    struct RecCoils(String, std::rc::Rc<core::cell::RefCell<Vec<String>>>);

    impl CoilOutputs for RecCoils {
        type Error = core::convert::Infallible;
        fn set_coils(&mut self, coils: stepper::Coils) -> Result<(), Self::Error> {
            let bits: String = coils.iter().map(|&c| if c { '1' } else { '0' }).collect();
            self.1.borrow_mut().push(format!("{}={bits}", self.0));
            Ok(())
        }
    }

    impl MotorLines for RecLines {
        type Pin = RecLine;
        type Coils = RecCoils;
        type Error = core::convert::Infallible;
        fn output(&mut self, key: &str, line: u32) -> Result<RecLine, Self::Error> {
            self.log.borrow_mut().push(format!("open {key} {line}"));
            Ok(RecLine(key.to_owned(), self.log.clone()))
        }
        fn coils(
            &mut self,
            section: &str,
            lines: [u32; 4],
        ) -> Result<RecCoils, LineError<Self::Error>> {
            self.log
                .borrow_mut()
                .push(format!("open {section}.pins {lines:?}"));
            Ok(RecCoils(format!("{section}.pins"), self.log.clone()))
        }
    }

    struct Idle;

    impl RangeSensor for Idle {
        type Error = core::convert::Infallible;
        fn start(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
        fn poll(&mut self) -> Result<crate::robot::RangePoll, Self::Error> {
            Ok(crate::robot::RangePoll::Busy)
        }
        fn nominal_ranging_time(&self) -> f64 {
            0.036
        }
        fn range_limit(&self) -> f64 {
            6.0
        }
    }

    struct Frozen;

    impl Clock for Frozen {
        fn now(&self) -> f64 {
            0.0
        }
        fn sleep_until(&mut self, _: f64) {}
    }

    #[test]
    fn the_uln2003_inputs_are_one_group_written_once_a_step() {
        use crate::stepper::{Direction, Stepper as _};
        let lines = RecLines::default();
        let log = lines.log.clone();
        let mut c = Config::default();
        c.drive.left = MotorWiring::StepDir {
            chip: Chip::A4988,
            step: 5,
            dir: 6,
            enable: Some(13),
            sleep: Some(19),
            mode_pins: None,
            microstep: Microstep::Full,
        };
        let mut robot = c
            .assemble_on::<_, _, _, _, ()>(
                Vec2::new(1.0, 0.0),
                Idle,
                lines,
                embedded_hal_mock::eh1::delay::NoopDelay::new,
                Frozen,
            )
            .unwrap();
        let opened: Vec<String> = log
            .borrow()
            .iter()
            .filter(|l| l.starts_with("open"))
            .cloned()
            .collect();
        assert_eq!(opened[0], "open turret.pins [17, 18, 27, 22]");
        assert!(
            !opened.iter().any(|l| l.contains("turret.pins[")),
            "{opened:?}"
        );
        for key in [
            "drive.left.step 5",
            "drive.left.enable 13",
            "drive.left.sleep 19",
        ] {
            assert!(opened.contains(&format!("open {key}")), "{key}: {opened:?}");
        }
        // Released at the start: disabled and asleep.
        let writes: Vec<String> = log
            .borrow()
            .iter()
            .filter(|l| !l.starts_with("open"))
            .cloned()
            .collect();
        assert!(
            writes.contains(&"drive.left.enable=1".to_owned()),
            "{writes:?}"
        );
        assert!(
            writes.contains(&"drive.left.sleep=0".to_owned()),
            "{writes:?}"
        );
        // Full steps, one write of all four coils per step.
        log.borrow_mut().clear();
        let turret = robot.turret_mut().stepper_mut();
        turret.step(Direction::Forward).unwrap();
        turret.step(Direction::Forward).unwrap();
        turret.release().unwrap();
        assert_eq!(
            *log.borrow(),
            ["turret.pins=0110", "turret.pins=0011", "turret.pins=0000"]
        );
    }
}
