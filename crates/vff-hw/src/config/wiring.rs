//! The hardware sections: the motors' wiring, `[robot]`, `[srf08]`, `[turret]` and
//! `[drive]`, and the names of their choices in the file.

use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use vff_core::math::{Pose2, Vec2};

use super::KeyError;
use super::raw::{choice, line};
use crate::drive::DriveConfig;
use crate::srf08::{
    self, Address, max_range_for_register, range_register_for, ranging_time_for_register,
};
use crate::stepper::{DriverTiming, Microstep, ModeTable, Sequence};
use crate::turret::TurretConfig;

// ---------------------------------------------------------------------------------------
// The hardware sections
// ---------------------------------------------------------------------------------------

/// A STEP/DIR driver chip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Chip {
    /// Allegro A4988 (up to 1/16 steps).
    A4988,
    /// TI DRV8825 (up to 1/32 steps).
    Drv8825,
}

impl Chip {
    /// The chip's minimum timings.
    pub fn timing(self) -> DriverTiming {
        match self {
            Chip::A4988 => DriverTiming::A4988,
            Chip::Drv8825 => DriverTiming::DRV8825,
        }
    }

    /// The chip's microstep pin table.
    pub fn mode_table(self) -> ModeTable {
        match self {
            Chip::A4988 => ModeTable::A4988,
            Chip::Drv8825 => ModeTable::Drv8825,
        }
    }
}

/// How one motor is wired. Pin numbers are GPIO line offsets on `gpio.chip`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorWiring {
    /// A 4-phase unipolar motor on a ULN2003.
    Uln2003 {
        /// IN1..IN4.
        pins: [u32; 4],
        /// The stepping sequence.
        sequence: Sequence,
    },
    /// A STEP/DIR driver.
    StepDir {
        /// The chip.
        chip: Chip,
        /// STEP line.
        step: u32,
        /// DIR line.
        dir: u32,
        /// Active-low ENABLE line, if wired.
        enable: Option<u32>,
        /// Active-low SLEEP line, if wired (`sleep`). Without it SLEEP is tied to RESET and
        /// pulled up, the chip never sleeps, and enabling it needs no wake-up wait.
        sleep: Option<u32>,
        /// MS1..MS3 / MODE0..MODE2 lines, if wired.
        mode_pins: Option<[u32; 3]>,
        /// The microstep resolution to select (full steps without mode pins).
        microstep: Microstep,
    },
}

impl MotorWiring {
    /// Every GPIO line the motor uses, with its key path under `section`.
    pub fn lines(&self, section: &str) -> Vec<(String, u32)> {
        match *self {
            MotorWiring::Uln2003 { pins, .. } => pins
                .iter()
                .enumerate()
                .map(|(i, &p)| (format!("{section}.pins[{i}]"), p))
                .collect(),
            MotorWiring::StepDir {
                step,
                dir,
                enable,
                sleep,
                mode_pins,
                ..
            } => {
                let mut v = Vec::from([
                    (format!("{section}.step"), step),
                    (format!("{section}.dir"), dir),
                ]);
                if let Some(e) = enable {
                    v.push((format!("{section}.enable"), e));
                }
                if let Some(e) = sleep {
                    v.push((format!("{section}.sleep"), e));
                }
                if let Some(m) = mode_pins {
                    for (i, &p) in m.iter().enumerate() {
                        v.push((format!("{section}.mode_pins[{i}]"), p));
                    }
                }
                v
            }
        }
    }

    /// Full motor steps per step of the driver (1/2 for half stepping, 1/m for microsteps).
    pub fn full_steps_per_step(&self) -> f64 {
        match *self {
            MotorWiring::Uln2003 {
                sequence: Sequence::Half,
                ..
            } => 0.5,
            MotorWiring::Uln2003 { .. } => 1.0,
            MotorWiring::StepDir {
                microstep,
                mode_pins: Some(_),
                ..
            } => 1.0 / f64::from(microstep.divisor()),
            MotorWiring::StepDir { .. } => 1.0,
        }
    }
}

/// `[robot]`: where the odometry starts, the target, the footprint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSection {
    /// Start pose (default the origin, heading 0).
    pub start: Pose2,
    /// Target, m, if given.
    pub target: Option<Vec2>,
    /// Footprint radius, m (default 0.1).
    pub radius: f64,
}

/// How the SRF-08 is reached (`srf08.backend`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SensorBackend {
    /// This crate's driver ([`Srf08`](crate::srf08::Srf08)) on the I2C bus `srf08.bus` (default).
    #[default]
    I2c,
    /// The Linux kernel's IIO `srf08` driver at `srf08.iio_device`
    /// ([`crate::iio::IioSrf08`]).
    Iio,
}

/// `[srf08]`: the sonar.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSettings {
    /// How the sensor is reached (default [`SensorBackend::I2c`]).
    pub backend: SensorBackend,
    /// The I2C bus device (default `/dev/i2c-1`).
    pub bus: String,
    /// The IIO device directory of the kernel driver (default
    /// `/sys/bus/iio/devices/iio:device0`), for [`SensorBackend::Iio`].
    pub iio_device: String,
    /// The sensor's address (default 0x70).
    pub address: Address,
    /// Requested maximum range, m (default 6.0).
    pub max_range: f64,
    /// Max gain register, 0..=31 (default 31).
    pub max_gain: u8,
    /// The least time between the starts of two rangings, s (default 0.065). At least the
    /// ranging time; below 65 ms only with `max_gain` below 31: at full gain the sensor
    /// hears the previous ping's echoes from up to 11 m for 65 ms, and the datasheet says
    /// that to fire faster "you will definitely need to reduce the gain".
    pub ping_interval: f64,
}

/// The SRF-08's full-range ping period: echoes of a ping come back from up to 11 m for
/// 65 ms (the datasheet's default ranging time).
pub const FULL_GAIN_PING_INTERVAL: f64 = 0.065;

impl SensorSettings {
    /// The range register value for `max_range`.
    pub fn range_register(&self) -> u8 {
        range_register_for(self.max_range).unwrap_or(srf08::POWER_ON_RANGE_REGISTER)
    }

    /// The maximum range the range register gives, m (at least `max_range`).
    pub fn effective_max_range(&self) -> f64 {
        max_range_for_register(self.range_register())
    }

    /// The nominal ranging time at that range register, s.
    pub fn ranging_time(&self) -> f64 {
        ranging_time_for_register(self.range_register()).as_secs_f64()
    }
}

/// `[turret]`: the turret's motor and geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurretSection {
    /// The motor's wiring (default a ULN2003, full steps).
    pub motor: MotorWiring,
    /// Steps, gearing, limits, timing.
    pub config: TurretConfig,
    /// `turret.hold`: keep the coils energised between moves (default false: the
    /// 28BYJ-48's gearbox holds the sonar, and a held motor only heats).
    pub hold: bool,
}

/// `[drive]`: the wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSection {
    /// Geometry and limits.
    pub config: DriveConfig,
    /// The left motor (`[drive.left]`).
    pub left: MotorWiring,
    /// The right motor (`[drive.right]`).
    pub right: MotorWiring,
}

/// The 28BYJ-48's gear ratio as turret turns per rotor turn: 1 / 63.68395
/// (= 8910 / 567424, the gear train (32/9)(22/11)(26/9)(31/10)).
pub const GEAR_28BYJ48: f64 = 8910.0 / 567_424.0;

pub(super) fn check_motor(section: &str, m: &MotorWiring) -> Result<(), KeyError> {
    if let MotorWiring::StepDir {
        chip,
        mode_pins,
        microstep,
        ..
    } = *m
    {
        if chip.mode_table().levels(microstep).is_none() {
            return Err(KeyError {
                key: format!("{section}.microstep"),
                value: microstep.divisor().to_string(),
                message: format!("the {chip:?} cannot do 1/{} steps", microstep.divisor()),
            });
        }
        if mode_pins.is_none() && microstep != Microstep::Full {
            return Err(KeyError {
                key: format!("{section}.microstep"),
                value: microstep.divisor().to_string(),
                message: format!(
                    "microsteps need `{section}.mode_pins`; without them the driver runs in \
                     full steps (set microstep = 1, and count the board's hard-wired \
                     microsteps in steps_per_turn)"
                ),
            });
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Their choices in the file
// ---------------------------------------------------------------------------------------

const SEQUENCES: &[(&str, Sequence)] = &[
    ("wave", Sequence::Wave),
    ("full", Sequence::Full),
    ("half", Sequence::Half),
];
pub(super) const BACKENDS: &[(&str, SensorBackend)] =
    &[("i2c", SensorBackend::I2c), ("iio", SensorBackend::Iio)];
const CHIPS: &[(&str, Chip)] = &[("a4988", Chip::A4988), ("drv8825", Chip::Drv8825)];
const DRIVERS: &[(&str, bool)] = &[("uln2003", false), ("step_dir", true)];
const MICROSTEPS: &[(i64, Microstep)] = &[
    (1, Microstep::Full),
    (2, Microstep::Half),
    (4, Microstep::Quarter),
    (8, Microstep::Eighth),
    (16, Microstep::Sixteenth),
    (32, Microstep::ThirtySecond),
];

/// The motor fields shared by `[turret]` and `[drive.left]` / `[drive.right]`.
pub(super) struct MotorFields<'a> {
    pub(super) driver: Option<&'a str>,
    pub(super) pins: Option<[i64; 4]>,
    pub(super) sequence: Option<&'a str>,
    pub(super) chip: Option<&'a str>,
    pub(super) step: Option<i64>,
    pub(super) dir: Option<i64>,
    pub(super) enable: Option<i64>,
    pub(super) sleep: Option<i64>,
    pub(super) mode_pins: Option<[i64; 3]>,
    pub(super) microstep: Option<i64>,
}

impl MotorFields<'_> {
    pub(super) fn wiring(
        &self,
        section: &str,
        default: MotorWiring,
    ) -> Result<MotorWiring, KeyError> {
        let step_dir = match self.driver {
            Some(d) => choice(&format!("{section}.driver"), d, DRIVERS)?,
            None => matches!(default, MotorWiring::StepDir { .. }),
        };
        let misplaced = |key: &str, driver: &str| KeyError {
            key: format!("{section}.{key}"),
            value: String::from("(given)"),
            message: format!("not a setting of a \"{driver}\" driver"),
        };
        if step_dir {
            if self.pins.is_some() {
                return Err(misplaced("pins", "step_dir"));
            }
            if self.sequence.is_some() {
                return Err(misplaced("sequence", "step_dir"));
            }
            let (d_chip, d_step, d_dir, d_enable, d_sleep, d_mode, d_micro) = match default {
                MotorWiring::StepDir {
                    chip,
                    step,
                    dir,
                    enable,
                    sleep,
                    mode_pins,
                    microstep,
                } => (
                    chip,
                    Some(step),
                    Some(dir),
                    enable,
                    sleep,
                    mode_pins,
                    microstep,
                ),
                MotorWiring::Uln2003 { .. } => {
                    (Chip::A4988, None, None, None, None, None, Microstep::Full)
                }
            };
            let chip = match self.chip {
                Some(c) => choice(&format!("{section}.chip"), c, CHIPS)?,
                None => d_chip,
            };
            let required = |key: &str, v: Option<i64>, d: Option<u32>| match v {
                Some(v) => line(&format!("{section}.{key}"), v),
                None => d.ok_or_else(|| KeyError {
                    key: format!("{section}.{key}"),
                    value: String::from("(missing)"),
                    message: String::from("a \"step_dir\" driver needs this GPIO line"),
                }),
            };
            let step = required("step", self.step, d_step)?;
            let dir = required("dir", self.dir, d_dir)?;
            let enable = match self.enable {
                Some(e) => Some(line(&format!("{section}.enable"), e)?),
                None if self.driver.is_some() => None,
                None => d_enable,
            };
            let sleep = match self.sleep {
                Some(e) => Some(line(&format!("{section}.sleep"), e)?),
                None if self.driver.is_some() => None,
                None => d_sleep,
            };
            let mode_pins = match self.mode_pins {
                Some(m) => {
                    let mut out = [0u32; 3];
                    for (i, (o, &v)) in out.iter_mut().zip(m.iter()).enumerate() {
                        *o = line(&format!("{section}.mode_pins[{i}]"), v)?;
                    }
                    Some(out)
                }
                None if self.driver.is_some() => None,
                None => d_mode,
            };
            let microstep = match self.microstep {
                Some(m) => MICROSTEPS
                    .iter()
                    .find(|(n, _)| *n == m)
                    .map(|(_, s)| *s)
                    .ok_or_else(|| KeyError {
                        key: format!("{section}.microstep"),
                        value: m.to_string(),
                        message: String::from("expected one of 1, 2, 4, 8, 16, 32"),
                    })?,
                None if self.driver.is_some() && mode_pins.is_none() => Microstep::Full,
                None => d_micro,
            };
            Ok(MotorWiring::StepDir {
                chip,
                step,
                dir,
                enable,
                sleep,
                mode_pins,
                microstep,
            })
        } else {
            for (key, given) in [
                ("chip", self.chip.is_some()),
                ("step", self.step.is_some()),
                ("dir", self.dir.is_some()),
                ("enable", self.enable.is_some()),
                ("sleep", self.sleep.is_some()),
                ("mode_pins", self.mode_pins.is_some()),
                ("microstep", self.microstep.is_some()),
            ] {
                if given {
                    return Err(misplaced(key, "uln2003"));
                }
            }
            let (d_pins, d_seq) = match default {
                MotorWiring::Uln2003 { pins, sequence } => (Some(pins), sequence),
                MotorWiring::StepDir { .. } => (None, Sequence::Half),
            };
            let pins = match self.pins {
                Some(p) => {
                    let mut out = [0u32; 4];
                    for (i, (o, &v)) in out.iter_mut().zip(p.iter()).enumerate() {
                        *o = line(&format!("{section}.pins[{i}]"), v)?;
                    }
                    out
                }
                None => d_pins.ok_or_else(|| KeyError {
                    key: format!("{section}.pins"),
                    value: String::from("(missing)"),
                    message: String::from("a \"uln2003\" driver needs the four lines IN1..IN4"),
                })?,
            };
            let sequence = match self.sequence {
                Some(s) => choice(&format!("{section}.sequence"), s, SEQUENCES)?,
                None => d_seq,
            };
            Ok(MotorWiring::Uln2003 { pins, sequence })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::tests::err;
    use crate::config::{Config, rests_high};

    #[test]
    fn microsteps_need_mode_pins_and_a_capable_chip() {
        let e = err("[drive.left]\ndriver = \"step_dir\"\nstep = 5\ndir = 6\nmicrostep = 8\n");
        assert_eq!(e.key, "drive.left.microstep");
        assert!(e.message.contains("mode_pins"), "{e}");
        let e = err("[drive.left]\nmicrostep = 32\n");
        assert_eq!(e.key, "drive.left.microstep");
        assert!(e.message.contains("A4988"), "{e}");
    }

    #[test]
    fn driver_settings_must_match_the_driver() {
        let e = err("[turret]\nstep = 3\n");
        assert_eq!(e.key, "turret.step");
        assert!(e.message.contains("uln2003"), "{e}");
        let e = err("[drive.right]\ndriver = \"stepper\"\n");
        assert_eq!(e.key, "drive.right.driver");
        assert_eq!(e.value.as_deref(), Some("\"stepper\""));
    }

    #[test]
    fn a_sleep_line_is_an_optional_step_dir_key() {
        let c = Config::from_toml_str("[drive.left]\nsleep = 19\n", "r").unwrap();
        let MotorWiring::StepDir { sleep, enable, .. } = c.drive.left else {
            panic!("{:?}", c.drive.left);
        };
        assert_eq!((sleep, enable), (Some(19), Some(13)));
        assert!(matches!(
            Config::default().drive.right,
            MotorWiring::StepDir { sleep: None, .. }
        ));
        assert!(
            c.drive
                .left
                .lines("drive.left")
                .contains(&("drive.left.sleep".into(), 19))
        );
        // One line, one pin: the sleep line is checked with the others.
        let e = err("[drive.left]\nsleep = 24\n");
        assert_eq!(e.key, "drive.right.dir");
        assert!(e.message.contains("drive.left.sleep"), "{e}");
        // Not a ULN2003's setting.
        let e = err("[turret]\nsleep = 4\n");
        assert_eq!(e.key, "turret.sleep");
        assert!(rests_high("drive.left.enable") && !rests_high("drive.left.sleep"));
    }
}
