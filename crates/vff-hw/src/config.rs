//! The robot configuration file (TOML): the wiring, the geometry, the VFF and schedule
//! parameters and the loop's safety settings, validated with errors that name the file,
//! line, key and value.
//!
//! Every key is optional; an omitted key takes the default shown (the `Default` of the
//! structure it fills). Units are SI (metres, seconds, radians); angle keys may instead be
//! given in degrees with a `_deg` suffix (`min_angle_deg = -180`), never both.
//!
//! ```toml
//! [robot]
//! start = [0.0, 0.0, 0.0]     # x, y (m), heading (rad) where the odometry starts
//! target = [-1.0, 1.0]        # optional; `vff-robot --target x,y` overrides it
//! radius = 0.1                # footprint radius, m
//!
//! [srf08]
//! backend = "i2c"             # "i2c": this crate's driver on `bus`; "iio": the kernel's
//!                             # srf08 driver at `iio_device` (then bus and address are unused)
//! bus = "/dev/i2c-1"
//! address = 0x70              # 7-bit (0x70..=0x7F) or Devantech's 8-bit form (0xE0..=0xFE)
//! iio_device = "/sys/bus/iio/devices/iio:device0"
//! max_range = 6.0             # m; sets the range register (and the ranging time)
//! max_gain = 31               # 0..=31 (the register index; the IIO backend writes its gain value)
//! ping_interval = 0.065       # s between ping starts; below 0.065 only with max_gain < 31
//!
//! [turret]
//! driver = "uln2003"          # or "step_dir" (then chip, step, dir, enable, sleep, mode_pins,
//!                             # microstep)
//! pins = [17, 18, 27, 22]     # GPIO lines of IN1..IN4
//! sequence = "full"           # "wave", "full" or "half"
//! steps_per_turn = 32         # motor steps per rotor turn (28BYJ-48: 32 full steps)
//! gear_ratio = 0.01570254342431762  # turret turns per rotor turn (1 / 63.68395)
//! min_angle_deg = -180        # cable limits; they must span a full turn
//! max_angle_deg = 180
//! settle_time = 0.02          # s
//! step_rate = 500             # steps/s, below the pull-in rate; <= 1 / loop.tick_period
//! hold = false                # keep the coils on between moves (the gearbox holds it)
//!
//! [drive]
//! wheel_radius = 0.04
//! track_width = 0.16
//! steps_per_turn = 800        # driver steps (microsteps when set) per wheel turn
//! max_step_rate = 1000        # steps/s; at most 1 / loop.tick_period
//! max_step_accel = 10000      # steps/s^2, or false for instant changes
//! invert_left = false
//! invert_right = false
//!
//! [drive.left]
//! driver = "step_dir"
//! chip = "a4988"              # or "drv8825"
//! step = 5
//! dir = 6
//! enable = 13                 # optional, active low
//! # sleep = 19                # optional, active low; unset: SLEEP tied to RESET (pulled
//!                             # up), never asleep, no wake-up wait after ENABLE
//! mode_pins = [16, 20, 21]    # optional MS1..MS3 / MODE0..MODE2
//! microstep = 4               # 1, 2, 4, 8, 16 (or 32 on a DRV8825); needs mode_pins unless 1
//!
//! [drive.right]
//! driver = "step_dir"
//! step = 23
//! dir = 24
//! enable = 25
//! mode_pins = [12, 7, 8]
//! microstep = 4
//!
//! [gpio]
//! chip = "/dev/gpiochip0"
//!
//! [grid]        # cell_size, width, height, origin, cv_max, increment, decrement,
//!               # conical (bool or rad) / conical_deg, update ("axis", "cone"),
//!               # decay_amount, decay_interval
//! [vff]         # fcr, fct, window, min_distance, force_source ("grid", "readings", "both"),
//!               # goal_repulsion_distance
//! [controller]  # k1, k2, v_max, omega_max, goal_tolerance, steer_filter_tau, turn_slowdown,
//!               # slowdown_repulsion, min_speed_fraction
//! [schedule]    # full_every, full_step(_deg), targeted_count, targeted_span(_deg),
//!               # directions, extrapolated_weight, max_age, targeted_center ("target",
//!               # "travel")
//! [safety]      # enabled, deceleration, margin, reaction_time, max_age, obstacle_speed,
//!               # no_echo_range, echo_margin, free_range, occupied_cv
//! [navigator]   # method ("vff", "vfh+")
//! [vfh]         # sector_width(_deg), window, safety_distance, threshold_low, threshold_high,
//!               # wide_sectors, mu1, mu2, mu3, speed_density
//! [escape]      # mode ("off", "wall-follow"), window, progress, follow_distance,
//!               # sense_range, line_tolerance, leave_gain, max_follow_time, follow_speed,
//!               # occupied_cv
//! [loop]        # tick_period (0.0001..=0.02), control_period, poll_interval, ranging_margin,
//!               # retry_delay, dead_man_timeout, max_sensor_faults, stuck_limit,
//!               # watchdog_interval, max_tick_lateness, command_timeout
//! ```
//!
//! The schedule's sensor timing is not configured separately: the ranging time follows from
//! `srf08.max_range`, the turret's steps, step rate and settle time from `[turret]`, so the
//! navigator's plan and the hardware agree.
//!
//! The navigator's sections (`[grid]` ... `[vfh]`) are the scenario format's, schema and
//! conversion alike ([`vff_core::scenario::shared`]): a key means the same, defaults the
//! same (a scenario's with the rotating sonar) and fails with the same message in both files.
//! Only `controller.goal_tolerance` is the robot's own (a scenario's `target.tolerance`), and
//! the keys of [`shared::only_in_scenarios`] are rejected with what the robot uses instead.

use core::f64::consts::{PI, TAU};
use core::fmt;
use std::borrow::ToOwned;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use serde::Deserialize;
use toml::Spanned;
use toml::de::{DeTable, DeValue};
use vff_core::ParamError;
use vff_core::grid::{ConeUpdate, GridUpdate};
use vff_core::math::{Pose2, Vec2};
use vff_core::navigator::{NavigatorConfig, SensorLayoutConfig};
use vff_core::scenario::shared::{self, SectionError};
use vff_core::scenario::{
    ControllerSection, EscapeSection, GridSection, NavigatorSection, SafetySection, ScenarioError,
    ScenarioErrorKind, ScheduleSection, SensorKindName, VffSection, VfhSection,
};
use vff_core::schedule::SensorLayout;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;
use embedded_hal::i2c::I2c;
use vff_core::navigator::Navigator;

use crate::drive::{DiffDrive, DriveConfig};
use crate::robot::{AnyStepper, Clock, LoopConfig, RangeSensor, Robot};
use crate::srf08::{
    self, Address, DEFAULT_ADDRESS, Srf08, max_range_for_register, range_register_for,
    ranging_time_for_register,
};
use crate::stepper::{
    self, CoilOutputs, DriverTiming, Microstep, ModeTable, Sequence, StepDir, Uln2003,
};
use crate::turret::{Turret, TurretConfig};

// ---------------------------------------------------------------------------------------
// The typed configuration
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
    /// This crate's driver ([`Srf08`]) on the I2C bus `srf08.bus` (default).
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

/// The whole robot configuration. [`Config::default`] is a valid example robot (the one
/// of `robot.example.toml`): a 28BYJ-48 turret on a ULN2003, NEMA-17 wheels of 4 cm radius
/// on A4988s at 1/4 steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// `[robot]`.
    pub robot: RobotSection,
    /// `[srf08]`.
    pub srf08: SensorSettings,
    /// `[turret]`.
    pub turret: TurretSection,
    /// `[drive]`.
    pub drive: DriveSection,
    /// `gpio.chip`: the GPIO character device.
    pub gpio_chip: String,
    /// `[grid]`, `[vff]`, `[controller]`, `[schedule]`; the schedule's sensor timing and the
    /// layout are filled in by [`Config::navigator_config`].
    pub navigator: NavigatorConfig,
    /// `[loop]`.
    pub looping: LoopConfig,
}

impl Default for Config {
    fn default() -> Self {
        let turret = TurretConfig {
            // The 28BYJ-48's rotor: 32 full steps a turn; its gearbox is
            // (32/9)(22/11)(26/9)(31/10) = 63.684 : 1, so the output turns once per
            // 2037.89 full steps (4075.77 half steps), not 2048 (0.5 % off, 1.8 degrees a
            // turn).
            steps_per_turn: 32,
            gear_ratio: GEAR_28BYJ48,
            // Below the motor's pull-in rate (its datasheet: in-traction frequency above
            // 600 Hz unloaded at 5 V): the turret starts and stops at this rate without a
            // ramp. Full steps (two coils on) for the most torque: 88 degrees/s.
            step_rate: 500.0,
            ..TurretConfig::default()
        };
        Self {
            robot: RobotSection {
                start: Pose2::default(),
                target: None,
                radius: 0.1,
            },
            srf08: SensorSettings {
                backend: SensorBackend::I2c,
                bus: "/dev/i2c-1".to_owned(),
                iio_device: "/sys/bus/iio/devices/iio:device0".to_owned(),
                address: DEFAULT_ADDRESS,
                max_range: 6.0,
                max_gain: srf08::MAX_GAIN,
                ping_interval: FULL_GAIN_PING_INTERVAL,
            },
            turret: TurretSection {
                motor: MotorWiring::Uln2003 {
                    pins: [17, 18, 27, 22],
                    sequence: Sequence::Full,
                },
                config: turret,
                hold: false,
            },
            drive: DriveSection {
                config: DriveConfig {
                    wheel_radius: 0.04,
                    track_width: 0.16,
                    // 200-step motors at 1/4 steps: 1000 steps/s is one step per 1 ms tick
                    // and 1.25 wheel turns/s, 0.31 m/s.
                    steps_per_turn: 800,
                    max_step_rate: 1000.0,
                    max_step_accel: Some(10_000.0),
                    invert_left: false,
                    invert_right: false,
                },
                left: MotorWiring::StepDir {
                    chip: Chip::A4988,
                    step: 5,
                    dir: 6,
                    enable: Some(13),
                    sleep: None,
                    mode_pins: Some([16, 20, 21]),
                    microstep: Microstep::Quarter,
                },
                right: MotorWiring::StepDir {
                    chip: Chip::A4988,
                    step: 23,
                    dir: 24,
                    enable: Some(25),
                    sleep: None,
                    mode_pins: Some([12, 7, 8]),
                    microstep: Microstep::Quarter,
                },
            },
            gpio_chip: "/dev/gpiochip0".to_owned(),
            navigator: robot_navigator_default(),
            looping: LoopConfig::default(),
        }
    }
}

/// The navigator's defaults on the robot: the library's, with what a real rotating SRF-08
/// needs (as the simulator gives its rotating sonar): the cone update of the grid, and the
/// safety governor trusting a reading only as far as the diffuse echo reaches.
fn robot_navigator_default() -> NavigatorConfig {
    let mut n = NavigatorConfig::default();
    n.grid.update = GridUpdate::Cone(ConeUpdate::default());
    n.safety.free_range = vff_core::sonar::SonarModel::default().diffuse_range();
    n
}

impl Config {
    /// The navigator's configuration: the configured grid, reading table, schedule, VFF and
    /// controller, with the schedule's sensor timing taken from `[srf08]` and `[turret]`
    /// and the layout a rotating sonar of the range register's maximum range.
    pub fn navigator_config(&self) -> NavigatorConfig {
        let mut n = self.navigator.clone();
        let t = &self.turret.config;
        n.schedule.ranging_time = self.srf08.ranging_time();
        n.schedule.turret_steps_per_turn = f64::from(t.steps_per_turn) / t.gear_ratio;
        n.schedule.turret_step_rate = t.step_rate;
        n.schedule.settle_time = t.settle_time;
        n.layout = SensorLayoutConfig {
            layout: SensorLayout::Rotating,
            max_range: self.srf08.effective_max_range(),
            // The SRF-08's cone: 55 degrees wide.
            beam_half_angle: 27.5f64.to_radians(),
        };
        // The cone update's half-angle is the sensor's.
        if let GridUpdate::Cone(cone) = &mut n.grid.update {
            cone.half_angle = n.layout.beam_half_angle;
        }
        n.set_robot_radius(self.robot.radius);
        n
    }

    /// Check everything, as [`Config::from_toml_str`] does after parsing; the error names
    /// the key and value (without a file position).
    pub fn validate(&self) -> Result<(), KeyError> {
        let r = &self.robot;
        for (key, v) in [
            ("robot.start", r.start.x),
            ("robot.start", r.start.y),
            ("robot.start", r.start.theta),
        ] {
            if !v.is_finite() {
                return Err(KeyError::new(key, v, "a finite pose [x, y, theta]"));
            }
        }
        if let Some(t) = r.target
            && !(t.x.is_finite() && t.y.is_finite())
        {
            return Err(KeyError::new(
                "robot.target",
                if t.x.is_finite() { t.y } else { t.x },
                "a finite point [x, y]",
            ));
        }
        if !(r.radius.is_finite() && r.radius > 0.0) {
            return Err(KeyError::new(
                "robot.radius",
                r.radius,
                "a finite radius in metres > 0",
            ));
        }
        if self.srf08.backend == SensorBackend::Iio && self.srf08.iio_device.is_empty() {
            return Err(KeyError::text(
                "srf08.iio_device",
                "\"\"",
                "an IIO device directory such as \"/sys/bus/iio/devices/iio:device0\"",
            ));
        }
        if self.srf08.bus.is_empty() {
            return Err(KeyError::text(
                "srf08.bus",
                "\"\"",
                "a device path such as \"/dev/i2c-1\"",
            ));
        }
        let _ = range_register_for(self.srf08.max_range).map_err(KeyError::from)?;
        if self.srf08.max_gain > srf08::MAX_GAIN {
            return Err(KeyError::new(
                "srf08.max_gain",
                f64::from(self.srf08.max_gain),
                "an integer in 0..=31",
            ));
        }
        self.check_ping_interval()?;
        self.turret.config.validate().map_err(KeyError::from)?;
        let span = self.turret.config.max_angle - self.turret.config.min_angle;
        if span < TAU - 1e-6 {
            return Err(KeyError::new(
                "turret.max_angle",
                self.turret.config.max_angle,
                "cable limits spanning a full turn (max_angle - min_angle = 2 pi): the scan \
                 schedule looks all round",
            ));
        }
        self.drive.config.validate().map_err(KeyError::from)?;
        for (section, m) in [
            ("turret", &self.turret.motor),
            ("drive.left", &self.drive.left),
            ("drive.right", &self.drive.right),
        ] {
            check_motor(section, m)?;
        }
        self.check_lines()?;
        if self.gpio_chip.is_empty() {
            return Err(KeyError::text(
                "gpio.chip",
                "\"\"",
                "a device path such as \"/dev/gpiochip0\"",
            ));
        }
        let n = self.navigator_config();
        n.grid.validate().map_err(KeyError::from)?;
        n.readings.validate().map_err(KeyError::from)?;
        n.schedule.validate().map_err(KeyError::from)?;
        n.vff.validate().map_err(KeyError::from)?;
        n.controller.validate().map_err(KeyError::from)?;
        n.safety.validate().map_err(KeyError::from)?;
        n.escape.validate().map_err(KeyError::from)?;
        n.vfh.validate().map_err(KeyError::from)?;
        self.looping.validate().map_err(KeyError::from)?;
        self.check_step_rates()?;
        Ok(())
    }

    /// The ping interval against the range and gain (`srf08.ping_interval`).
    fn check_ping_interval(&self) -> Result<(), KeyError> {
        let s = &self.srf08;
        let ranging = s.ranging_time();
        let v = s.ping_interval;
        if !(v.is_finite() && v + 1e-9 >= ranging && v <= 10.0) {
            return Err(KeyError {
                key: "srf08.ping_interval".to_owned(),
                value: format_number(v),
                message: format!(
                    "expected a time in s from the ranging time at srf08.max_range ({:.3} s) \
                     to 10 s",
                    ranging
                ),
            });
        }
        if v + 1e-9 < FULL_GAIN_PING_INTERVAL && s.max_gain >= srf08::MAX_GAIN {
            return Err(KeyError {
                key: "srf08.ping_interval".to_owned(),
                value: format_number(v),
                message: format!(
                    "expected at least 0.065 s at srf08.max_gain = {}: at full gain the \
                     previous ping's echoes come back from up to 11 m for 65 ms and read as \
                     near obstacles; lower srf08.max_gain to fire faster",
                    s.max_gain
                ),
            });
        }
        Ok(())
    }

    /// The drive takes at most one step per wheel per tick ([`DiffDrive::tick`]), and the
    /// turret one per tick at its steady rate: both step rates must fit the tick.
    fn check_step_rates(&self) -> Result<(), KeyError> {
        let tick = self.looping.tick_period;
        let most = 1.0 / tick;
        for (key, rate) in [
            ("drive.max_step_rate", self.drive.config.max_step_rate),
            ("turret.step_rate", self.turret.config.step_rate),
        ] {
            if rate * tick > 1.0 + 1e-9 {
                return Err(KeyError {
                    key: key.to_owned(),
                    value: format_number(rate),
                    message: format!(
                        "expected at most 1 / loop.tick_period = {} steps/s: the loop takes \
                         at most one step per motor per tick of {} s (lower the rate, or \
                         shorten loop.tick_period)",
                        format_number(most),
                        format_number(tick)
                    ),
                });
            }
        }
        Ok(())
    }

    /// No GPIO line may serve two pins.
    fn check_lines(&self) -> Result<(), KeyError> {
        let mut all = self.turret.motor.lines("turret");
        all.extend(self.drive.left.lines("drive.left"));
        all.extend(self.drive.right.lines("drive.right"));
        for (i, (key, line)) in all.iter().enumerate() {
            if let Some((other, _)) = all[..i].iter().find(|(_, l)| l == line) {
                return Err(KeyError {
                    key: key.clone(),
                    value: line.to_string(),
                    message: format!("GPIO line {line} is already used by `{other}`"),
                });
            }
        }
        Ok(())
    }

    /// Parse and validate a configuration; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ConfigError> {
        let doc = Doc { text, file };
        // The sections a scenario shares are checked by the scenario format's schema (its
        // did-you-mean, its type messages), the robot's own ones by serde below.
        shared::check_robot_sections(text, file).map_err(ConfigError::from)?;
        let raw: RawConfig = toml::from_str(text).map_err(|e| doc.serde_error(&e))?;
        let config = raw.into_config().map_err(|e| doc.key_error(e))?;
        config.validate().map_err(|e| doc.key_error(e))?;
        Ok(config)
    }

    /// Read, parse and validate the configuration file at `path`.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: file.clone(),
            line: None,
            column: None,
            key: String::new(),
            value: None,
            message: format!("cannot read the file: {e}"),
        })?;
        Self::from_toml_str(&text, &file)
    }
}

fn check_motor(section: &str, m: &MotorWiring) -> Result<(), KeyError> {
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
// Building the robot
// ---------------------------------------------------------------------------------------

/// The robot type [`Config::assemble`] builds: the SRF-08 driver, a turret and a
/// differential drive on either stepper driver, and a clock.
pub type ConfiguredRobot<I2C, P, D, C> =
    Robot<Srf08<I2C>, Turret<AnyStepper<P, D>>, DiffDrive<AnyStepper<P, D>>, C>;

/// The [`BuildError`] of [`Config::assemble`] on bus `I2C`, pins `P`, pin opening error `OE`.
pub type AssemblyError<I2C, P, OE> = BuildError<
    <I2C as embedded_hal::i2c::ErrorType>::Error,
    <P as embedded_hal::digital::ErrorType>::Error,
    OE,
>;

/// What [`Config::assemble`] returns.
pub type Assembly<I2C, P, D, C, OE> =
    Result<ConfiguredRobot<I2C, P, D, C>, AssemblyError<I2C, P, OE>>;

/// The robot type [`Config::assemble_with_sensor`] (and [`Config::assemble_on`], with the
/// ULN2003 inputs `G`) builds around range sensor `S`.
pub type SensorRobot<S, P, D, C, G = [P; 4]> =
    Robot<S, Turret<AnyStepper<P, D, G>>, DiffDrive<AnyStepper<P, D, G>>, C>;

/// The pin error of a [`MotorLines`].
pub type LinePinError<L> = <<L as MotorLines>::Pin as embedded_hal::digital::ErrorType>::Error;

/// What [`Config::assemble_on`] returns.
pub type LinesAssembly<S, L, D, C, IE> = Result<
    SensorRobot<S, <L as MotorLines>::Pin, D, C, <L as MotorLines>::Coils>,
    BuildError<IE, LinePinError<L>, <L as MotorLines>::Error>,
>;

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

/// What [`Config::assemble_with_sensor`] returns.
pub type SensorAssembly<S, P, D, C, IE, OE> = Result<
    SensorRobot<S, P, D, C>,
    BuildError<IE, <P as embedded_hal::digital::ErrorType>::Error, OE>,
>;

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

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// A value error tied to a key, before it is located in a file.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyError {
    /// The dotted key path, e.g. `drive.wheel_radius` or `turret.pins[2]`.
    pub key: String,
    /// The value, as text.
    pub value: String,
    /// What is wrong / what is allowed.
    pub message: String,
}

impl KeyError {
    fn new(key: &str, value: f64, allowed: &str) -> Self {
        Self {
            key: key.to_owned(),
            value: format_number(value),
            message: format!("expected {allowed}"),
        }
    }

    fn text(key: &str, value: &str, allowed: &str) -> Self {
        Self {
            key: key.to_owned(),
            value: value.to_owned(),
            message: format!("expected {allowed}"),
        }
    }
}

impl From<SectionError> for KeyError {
    fn from(e: SectionError) -> Self {
        Self {
            key: e.key,
            value: e.value.unwrap_or_default(),
            message: e.message,
        }
    }
}

impl From<ParamError> for KeyError {
    fn from(e: ParamError) -> Self {
        KeyError::new(config_key(e.name), e.value, e.allowed)
    }
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` = {}: {}", self.key, self.value, self.message)
    }
}

/// The config key of an engine parameter name where the two differ.
fn config_key(name: &str) -> &str {
    match name {
        "grid.conical.half_angle" => "grid.conical",
        "grid.update.half_angle" => "grid.update",
        "grid.decay.amount" => "grid.decay_amount",
        "grid.decay.interval" => "grid.decay_interval",
        "grid.origin.x" | "grid.origin.y" => "grid.origin",
        "controller.slowdown_repulsion" => "controller.slowdown_repulsion",
        "schedule.turret_steps_per_turn" => "turret.steps_per_turn",
        "schedule.turret_step_rate" => "turret.step_rate",
        "schedule.settle_time" => "turret.settle_time",
        "schedule.ranging_time" | "sensor.max_range" => "srf08.max_range",
        other => other,
    }
}

fn format_number(v: f64) -> String {
    if v.is_finite() && v == v.trunc() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// An error in a configuration file: where, which key, which value, what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file name.
    pub file: String,
    /// 1-based line, if known.
    pub line: Option<u32>,
    /// 1-based column (in characters), if known.
    pub column: Option<u32>,
    /// The key path (empty for syntax and I/O errors).
    pub key: String,
    /// The value as written, if there is one.
    pub value: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.file)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        f.write_str(": ")?;
        match (&self.key.is_empty(), &self.value) {
            (false, Some(v)) => write!(f, "`{}` = {v}: {}", self.key, self.message),
            (false, None) => write!(f, "`{}`: {}", self.key, self.message),
            (true, _) => f.write_str(&self.message),
        }
    }
}

impl core::error::Error for ConfigError {}

impl From<ScenarioError> for ConfigError {
    /// A shared section's error, found by the scenario format's check.
    fn from(e: ScenarioError) -> Self {
        let to_u32 = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        // The scenario's unknown-key message names the key; ours shows it already.
        let message = match e.kind {
            ScenarioErrorKind::UnknownKey { .. } => match e.message.split_once("; ") {
                Some((_, rest)) => format!("unknown key; {rest}"),
                None => String::from("unknown key"),
            },
            _ => e.message,
        };
        Self {
            file: e.file,
            line: e.line.map(to_u32),
            column: e.column.map(to_u32),
            key: if e.kind == ScenarioErrorKind::Syntax {
                String::new()
            } else {
                e.key
            },
            value: e.value,
            message,
        }
    }
}

/// The text of a file, for locating keys.
struct Doc<'a> {
    text: &'a str,
    file: &'a str,
}

impl Doc<'_> {
    fn line_col(&self, offset: usize) -> (u32, u32) {
        let before = self.text.get(..offset).unwrap_or(self.text);
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        let to_u32 = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        (to_u32(line), to_u32(col))
    }

    fn raw(&self, span: core::ops::Range<usize>) -> String {
        let s = self.text.get(span).unwrap_or("").trim();
        let first = s.lines().next().unwrap_or("");
        if first.chars().count() > 60 {
            let cut: String = first.chars().take(57).collect();
            format!("{cut}...")
        } else {
            first.to_owned()
        }
    }

    fn serde_error(&self, e: &toml::de::Error) -> ConfigError {
        let span = e.span();
        let (line, column) = match span.clone() {
            Some(s) => {
                let (l, c) = self.line_col(s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        let (key, value) = match (span, DeTable::parse(self.text)) {
            (Some(s), Ok(tree)) => match key_at(tree.get_ref(), "", s.start) {
                Some((k, vspan)) => (k, vspan.map(|v| self.raw(v))),
                None => (String::new(), None),
            },
            _ => (String::new(), None),
        };
        ConfigError {
            file: self.file.to_owned(),
            line,
            column,
            key,
            value,
            message: e.message().trim().to_owned(),
        }
    }

    fn key_error(&self, mut e: KeyError) -> ConfigError {
        let tree = DeTable::parse(self.text).ok();
        let mut located = tree.as_ref().and_then(|t| find_key(t.get_ref(), &e.key));
        let shared_section = e
            .key
            .split_once('.')
            .is_some_and(|(section, _)| shared::SHARED_SECTIONS.contains(&section));
        if located.is_none() {
            // A value checked in radians that the file wrote in degrees. In a shared section
            // the error names the key written, as a scenario's does.
            let deg = format!("{}_deg", e.key);
            if let Some(span) = tree.as_ref().and_then(|t| find_key(t.get_ref(), &deg)) {
                located = Some(span);
                if shared_section {
                    e.key = deg;
                    e.message.push_str(" (after conversion from degrees)");
                }
            }
        }
        let (line, column, value) = match located {
            Some(span) => {
                let (l, c) = self.line_col(span.start);
                (Some(l), Some(c), Some(self.raw(span)))
            }
            None => (None, None, Some(e.value.clone())),
        };
        // Report the value as written when the key is in the file, else the value used.
        ConfigError {
            file: self.file.to_owned(),
            line,
            column,
            key: e.key,
            value: value
                .filter(|v| !v.is_empty())
                .or(Some(e.value).filter(|v| !v.is_empty())),
            message: e.message,
        }
    }
}

/// The span of the value at dotted `path` (with `[i]` indexes), if written.
fn find_key(table: &DeTable<'_>, path: &str) -> Option<core::ops::Range<usize>> {
    let (head, rest) = match path.find('.') {
        Some(i) => (&path[..i], Some(&path[i + 1..])),
        None => (path, None),
    };
    let (name, index) = match head.find('[') {
        Some(i) => (
            &head[..i],
            head[i + 1..].trim_end_matches(']').parse::<usize>().ok(),
        ),
        None => (head, None),
    };
    let (_, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
    let v: &Spanned<DeValue<'_>> = match index {
        Some(i) => match v.get_ref() {
            DeValue::Array(a) => a.get(i)?,
            _ => return None,
        },
        None => v,
    };
    match (rest, v.get_ref()) {
        (None, _) => Some(v.span()),
        (Some(r), DeValue::Table(t)) => find_key(t, r),
        _ => None,
    }
}

/// The deepest key whose key or value span contains `offset`: its path and value span.
fn key_at(
    table: &DeTable<'_>,
    prefix: &str,
    offset: usize,
) -> Option<(String, Option<core::ops::Range<usize>>)> {
    for (k, v) in table.iter() {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        if let DeValue::Table(t) = v.get_ref()
            && let Some(found) = key_at(t, &path, offset)
        {
            return Some(found);
        }
        if k.span().contains(&offset) {
            return Some((path, None));
        }
        if v.span().contains(&offset) {
            if let DeValue::Array(a) = v.get_ref() {
                for (i, item) in a.iter().enumerate() {
                    if item.span().contains(&offset) {
                        return Some((format!("{path}[{i}]"), Some(item.span())));
                    }
                }
            }
            if !matches!(v.get_ref(), DeValue::Table(_)) {
                return Some((path, Some(v.span())));
            }
        }
    }
    None
}

// ---------------------------------------------------------------------------------------
// The file as written
// ---------------------------------------------------------------------------------------

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawConfig {
    robot: RawRobot,
    srf08: RawSrf08,
    turret: RawTurret,
    drive: RawDrive,
    gpio: RawGpio,
    // The sections a scenario shares: vff-core's schema, checked by
    // `check_robot_sections` before serde reads them.
    grid: GridSection,
    vff: VffSection,
    controller: ControllerSection,
    schedule: ScheduleSection,
    safety: SafetySection,
    escape: EscapeSection,
    navigator: NavigatorSection,
    vfh: VfhSection,
    #[serde(rename = "loop")]
    looping: RawLoop,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawRobot {
    start: Option<[f64; 3]>,
    target: Option<[f64; 2]>,
    radius: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawSrf08 {
    backend: Option<String>,
    bus: Option<String>,
    iio_device: Option<String>,
    address: Option<i64>,
    max_range: Option<f64>,
    max_gain: Option<i64>,
    ping_interval: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawMotor {
    driver: Option<String>,
    pins: Option<[i64; 4]>,
    sequence: Option<String>,
    chip: Option<String>,
    step: Option<i64>,
    dir: Option<i64>,
    enable: Option<i64>,
    sleep: Option<i64>,
    mode_pins: Option<[i64; 3]>,
    microstep: Option<i64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawTurret {
    driver: Option<String>,
    pins: Option<[i64; 4]>,
    sequence: Option<String>,
    chip: Option<String>,
    step: Option<i64>,
    dir: Option<i64>,
    enable: Option<i64>,
    sleep: Option<i64>,
    mode_pins: Option<[i64; 3]>,
    microstep: Option<i64>,
    steps_per_turn: Option<i64>,
    gear_ratio: Option<f64>,
    min_angle: Option<f64>,
    min_angle_deg: Option<f64>,
    max_angle: Option<f64>,
    max_angle_deg: Option<f64>,
    settle_time: Option<f64>,
    step_rate: Option<f64>,
    hold: Option<bool>,
}

/// `false` or a rate.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(untagged)]
enum AccelSetting {
    Off(bool),
    Rate(f64),
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawDrive {
    wheel_radius: Option<f64>,
    track_width: Option<f64>,
    steps_per_turn: Option<i64>,
    max_step_rate: Option<f64>,
    max_step_accel: Option<AccelSetting>,
    invert_left: Option<bool>,
    invert_right: Option<bool>,
    left: Option<RawMotor>,
    right: Option<RawMotor>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawGpio {
    chip: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawLoop {
    tick_period: Option<f64>,
    control_period: Option<f64>,
    poll_interval: Option<f64>,
    ranging_margin: Option<f64>,
    retry_delay: Option<f64>,
    dead_man_timeout: Option<f64>,
    max_sensor_faults: Option<i64>,
    stuck_limit: Option<i64>,
    watchdog_interval: Option<f64>,
    max_tick_lateness: Option<f64>,
    command_timeout: Option<f64>,
}

/// An integer key in `lo..=hi`.
fn int_in(key: &str, v: i64, lo: i64, hi: i64) -> Result<i64, KeyError> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(KeyError {
            key: key.to_owned(),
            value: v.to_string(),
            message: format!("expected an integer in {lo}..={hi}"),
        })
    }
}

/// A GPIO line number.
fn line(key: &str, v: i64) -> Result<u32, KeyError> {
    int_in(key, v, 0, i64::from(u16::MAX)).map(|v| v as u32)
}

/// One of the `choices` (as written in the file).
fn choice<T: Copy>(key: &str, v: &str, choices: &[(&str, T)]) -> Result<T, KeyError> {
    choices
        .iter()
        .find(|(name, _)| *name == v)
        .map(|(_, t)| *t)
        .ok_or_else(|| KeyError {
            key: key.to_owned(),
            value: format!("\"{v}\""),
            message: format!(
                "expected one of {}",
                choices
                    .iter()
                    .map(|(n, _)| format!("\"{n}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })
}

/// An angle given in radians (`key`) or degrees (`key_deg`): the scenario format's rule.
fn angle(key: &str, rad: Option<f64>, deg: Option<f64>, default: f64) -> Result<f64, KeyError> {
    shared::angle(key, rad, deg, default).map_err(KeyError::from)
}

const SEQUENCES: &[(&str, Sequence)] = &[
    ("wave", Sequence::Wave),
    ("full", Sequence::Full),
    ("half", Sequence::Half),
];
const BACKENDS: &[(&str, SensorBackend)] =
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
struct MotorFields<'a> {
    driver: Option<&'a str>,
    pins: Option<[i64; 4]>,
    sequence: Option<&'a str>,
    chip: Option<&'a str>,
    step: Option<i64>,
    dir: Option<i64>,
    enable: Option<i64>,
    sleep: Option<i64>,
    mode_pins: Option<[i64; 3]>,
    microstep: Option<i64>,
}

impl MotorFields<'_> {
    fn wiring(&self, section: &str, default: MotorWiring) -> Result<MotorWiring, KeyError> {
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

impl RawMotor {
    fn fields(&self) -> MotorFields<'_> {
        MotorFields {
            driver: self.driver.as_deref(),
            pins: self.pins,
            sequence: self.sequence.as_deref(),
            chip: self.chip.as_deref(),
            step: self.step,
            dir: self.dir,
            enable: self.enable,
            sleep: self.sleep,
            mode_pins: self.mode_pins,
            microstep: self.microstep,
        }
    }
}

impl RawConfig {
    fn into_config(self) -> Result<Config, KeyError> {
        let d = Config::default();

        let r = &self.robot;
        let robot = RobotSection {
            start: r
                .start
                .map_or(d.robot.start, |[x, y, t]| Pose2::new(x, y, t)),
            target: r.target.map(|[x, y]| Vec2::new(x, y)),
            radius: r.radius.unwrap_or(d.robot.radius),
        };

        let s = &self.srf08;
        let address = match s.address {
            None => d.srf08.address,
            Some(a) => {
                let byte = u8::try_from(a).map_err(|_| KeyError {
                    key: "srf08.address".to_owned(),
                    value: a.to_string(),
                    message: String::from(
                        "expected a 7-bit address in 0x70..=0x7F or an 8-bit one in 0xE0..=0xFE",
                    ),
                })?;
                let parsed = if byte >= 0xE0 {
                    Address::from_eight_bit(byte)
                } else {
                    Address::new(byte)
                };
                parsed.map_err(|_| KeyError {
                    key: "srf08.address".to_owned(),
                    value: format!("{a:#04x}"),
                    message: String::from(
                        "expected a 7-bit address in 0x70..=0x7F or an even 8-bit one in \
                         0xE0..=0xFE",
                    ),
                })?
            }
        };
        let srf08 = SensorSettings {
            backend: match s.backend.as_deref() {
                Some(b) => choice("srf08.backend", b, BACKENDS)?,
                None => d.srf08.backend,
            },
            bus: s.bus.clone().unwrap_or(d.srf08.bus),
            iio_device: s.iio_device.clone().unwrap_or(d.srf08.iio_device),
            address,
            max_range: s.max_range.unwrap_or(d.srf08.max_range),
            max_gain: match s.max_gain {
                Some(g) => int_in("srf08.max_gain", g, 0, 31)? as u8,
                None => d.srf08.max_gain,
            },
            ping_interval: s.ping_interval.unwrap_or(d.srf08.ping_interval),
        };

        let t = &self.turret;
        let dt = d.turret.config;
        let turret_motor = MotorFields {
            driver: t.driver.as_deref(),
            pins: t.pins,
            sequence: t.sequence.as_deref(),
            chip: t.chip.as_deref(),
            step: t.step,
            dir: t.dir,
            enable: t.enable,
            sleep: t.sleep,
            mode_pins: t.mode_pins,
            microstep: t.microstep,
        }
        .wiring("turret", d.turret.motor)?;
        let turret = TurretSection {
            motor: turret_motor,
            config: TurretConfig {
                steps_per_turn: match t.steps_per_turn {
                    Some(n) => int_in("turret.steps_per_turn", n, 1, i64::from(u32::MAX))? as u32,
                    None => dt.steps_per_turn,
                },
                gear_ratio: t.gear_ratio.unwrap_or(dt.gear_ratio),
                min_angle: angle("turret.min_angle", t.min_angle, t.min_angle_deg, -PI)?,
                max_angle: angle("turret.max_angle", t.max_angle, t.max_angle_deg, PI)?,
                settle_time: t.settle_time.unwrap_or(dt.settle_time),
                step_rate: t.step_rate.unwrap_or(dt.step_rate),
            },
            hold: t.hold.unwrap_or(d.turret.hold),
        };

        let dr = &self.drive;
        let dd = d.drive.config;
        let drive = DriveSection {
            config: DriveConfig {
                wheel_radius: dr.wheel_radius.unwrap_or(dd.wheel_radius),
                track_width: dr.track_width.unwrap_or(dd.track_width),
                steps_per_turn: match dr.steps_per_turn {
                    Some(n) => int_in("drive.steps_per_turn", n, 1, i64::from(u32::MAX))? as u32,
                    None => dd.steps_per_turn,
                },
                max_step_rate: dr.max_step_rate.unwrap_or(dd.max_step_rate),
                max_step_accel: match dr.max_step_accel {
                    None => dd.max_step_accel,
                    Some(AccelSetting::Off(false)) => None,
                    Some(AccelSetting::Off(true)) => {
                        return Err(KeyError::text(
                            "drive.max_step_accel",
                            "true",
                            "an acceleration in steps/s^2 > 0, or false for none",
                        ));
                    }
                    Some(AccelSetting::Rate(a)) => Some(a),
                },
                invert_left: dr.invert_left.unwrap_or(dd.invert_left),
                invert_right: dr.invert_right.unwrap_or(dd.invert_right),
            },
            left: match &dr.left {
                Some(m) => m.fields().wiring("drive.left", d.drive.left)?,
                None => d.drive.left,
            },
            right: match &dr.right {
                Some(m) => m.fields().wiring("drive.right", d.drive.right)?,
                None => d.drive.right,
            },
        };

        Ok(Config {
            robot,
            srf08,
            turret,
            drive,
            gpio_chip: self.gpio.chip.clone().unwrap_or(d.gpio_chip),
            navigator: self.navigator(&d.navigator)?,
            looping: self.looping(&d.looping)?,
        })
    }

    /// The shared sections, read the way a scenario reads them for a rotating SRF-08 (the
    /// robot's sensor): only the defaults that follow from the hardware differ.
    fn navigator(&self, d: &NavigatorConfig) -> Result<NavigatorConfig, KeyError> {
        // Replaced by `robot.radius` in `Config::navigator_config`.
        let radius = d.safety.robot_radius;
        let geometry = shared::GridGeometry {
            origin: d.grid.origin,
            width: d.grid.width,
            height: d.grid.height,
        };
        // The cone's half-angle is the sensor's, set again in `Config::navigator_config`.
        let half_angle = ConeUpdate::default().half_angle;
        let grid = shared::grid(&self.grid, SensorKindName::Rotating, half_angle, geometry)?;
        let governed = shared::governed(&self.safety, false);
        let (mut schedule, readings) =
            shared::schedule(&self.schedule, d.readings.directions, governed)?;
        // The sensor timing follows from `[srf08]` and `[turret]` (`navigator_config`).
        schedule.ranging_time = d.schedule.ranging_time;
        schedule.turret_steps_per_turn = d.schedule.turret_steps_per_turn;
        schedule.turret_step_rate = d.schedule.turret_step_rate;
        schedule.settle_time = d.schedule.settle_time;
        Ok(NavigatorConfig {
            grid,
            readings,
            schedule,
            layout: d.layout,
            vff: shared::vff(&self.vff)?,
            controller: shared::controller(&self.controller, self.controller.goal_tolerance),
            // A real SRF-08 hears flat surfaces only near normal incidence: beyond the
            // diffuse echo's reach (1.5 m at 6 m range) a reading proves nothing free.
            safety: shared::safety(&self.safety, radius, false, d.safety.free_range)?,
            escape: shared::escape(&self.escape, radius)?,
            method: shared::method(&self.navigator),
            vfh: shared::vfh(&self.vfh, d.vfh.robot_radius)?,
        })
    }

    fn looping(&self, d: &LoopConfig) -> Result<LoopConfig, KeyError> {
        let l = &self.looping;
        let u32_key = |key: &str, v: Option<i64>, lo: i64, default: u32| match v {
            Some(v) => int_in(key, v, lo, i64::from(u32::MAX)).map(|v| v as u32),
            None => Ok(default),
        };
        Ok(LoopConfig {
            tick_period: l.tick_period.unwrap_or(d.tick_period),
            control_period: l.control_period.unwrap_or(d.control_period),
            poll_interval: l.poll_interval.unwrap_or(d.poll_interval),
            ranging_margin: l.ranging_margin.unwrap_or(d.ranging_margin),
            retry_delay: l.retry_delay.unwrap_or(d.retry_delay),
            dead_man_timeout: l.dead_man_timeout.unwrap_or(d.dead_man_timeout),
            max_sensor_faults: u32_key(
                "loop.max_sensor_faults",
                l.max_sensor_faults,
                1,
                d.max_sensor_faults,
            )?,
            stuck_limit: u32_key("loop.stuck_limit", l.stuck_limit, 0, d.stuck_limit)?,
            watchdog_interval: l.watchdog_interval.unwrap_or(d.watchdog_interval),
            max_tick_lateness: l.max_tick_lateness.unwrap_or(d.max_tick_lateness),
            command_timeout: l.command_timeout.unwrap_or(d.command_timeout),
            ping_interval: d.ping_interval,
            hold_turret: d.hold_turret,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> ConfigError {
        Config::from_toml_str(text, "robot.toml").unwrap_err()
    }

    #[test]
    fn empty_file_is_the_default_robot() {
        let c = Config::from_toml_str("", "robot.toml").unwrap();
        assert_eq!(c, Config::default());
    }

    #[test]
    #[allow(
        clippy::result_large_err,
        reason = "ScenarioError is built once per test, on the error path"
    )]
    fn the_shared_sections_read_and_fail_as_a_scenarios_do() {
        use vff_core::scenario::Scenario;
        // The scenario schema's did-you-mean and type checks.
        let e = err("[srf08]\nmax_range = 4.0\n[controller]\nk3 = 1\n");
        assert_eq!(
            e.to_string(),
            "robot.toml:4:1: `controller.k3`: unknown key; did you mean `k2`?"
        );
        let e = err("[vff]\nforce_source = \"grids\"\n");
        assert_eq!((e.key.as_str(), e.line), ("vff.force_source", Some(2)));
        assert!(e.message.contains("did you mean \"grid\""), "{e}");
        // The same key and message as in a scenario, for the same mistake.
        for text in [
            "[grid]\ndecay_amount = 2\n",
            "[grid]\nupdate = \"cone\"\nconical = true\n",
            "[grid]\nconical = 0.3\nconical_deg = 20\n",
            "[schedule]\nfull_step = 1\nfull_step_deg = 30\n",
            "[safety]\noccupied_cv = 0\n",
            "[vff]\nwindow = 0\n",
            "[vfh]\nsector_width_deg = 7\n",
        ] {
            let robot = err(text);
            let scenario =
                Scenario::from_toml_str(&format!("[target]\nposition = [1, 0]\n{text}"), "s.toml")
                    .and_then(|s| s.to_setup())
                    .unwrap_err();
            assert_eq!(
                (robot.key.as_str(), robot.message.as_str()),
                (scenario.key.as_str(), scenario.message.as_str()),
                "{text}"
            );
        }
        // Keys only one of the two files takes say what the other uses.
        let e = err("[grid]\nmargin = 1.0\n");
        assert_eq!((e.key.as_str(), e.line), ("grid.margin", Some(2)));
        assert!(e.message.contains("grid.origin"), "{e}");
        let e = err("[schedule]\nranging_time = 0.05\n");
        assert!(e.message.contains("srf08.max_range"), "{e}");
        let c = Config::from_toml_str("[controller]\ngoal_tolerance = 0.25\n", "r.toml").unwrap();
        assert_eq!(c.navigator.controller.goal_tolerance, 0.25);
        let e = Scenario::from_toml_str(
            "[target]\nposition = [1, 0]\n[controller]\ngoal_tolerance = 0.25\n",
            "s.toml",
        )
        .and_then(|s| s.to_setup())
        .unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.line),
            ("controller.goal_tolerance", Some(4))
        );
        assert!(e.message.contains("target.tolerance"), "{e}");
    }

    #[test]
    fn an_empty_robot_file_navigates_as_a_scenario_with_the_rotating_sonar() {
        use vff_core::scenario::Scenario;
        let robot = Config::default().navigator_config();
        let setup = Scenario::from_toml_str("[target]\nposition = [1, 0]\n", "s.toml")
            .unwrap()
            .to_setup()
            .unwrap();
        let mut sim = setup.navigator;
        sim.set_robot_radius(Config::default().robot.radius);
        assert_eq!(robot.grid.update, sim.grid.update);
        assert_eq!(robot.grid.conical, sim.grid.conical);
        assert_eq!(robot.vff, sim.vff);
        assert_eq!(robot.controller, sim.controller);
        assert_eq!(robot.readings, sim.readings);
        assert_eq!(robot.safety, sim.safety);
        assert_eq!(robot.escape, sim.escape);
        assert_eq!(robot.vfh, sim.vfh);
        assert_eq!(robot.method, sim.method);
        assert_eq!(robot.schedule.targeted_center, sim.schedule.targeted_center);
        assert_eq!(robot.layout.beam_half_angle, sim.layout.beam_half_angle);
    }

    #[test]
    fn navigator_timing_follows_the_hardware() {
        let c = Config::default();
        let n = c.navigator_config();
        // 6 m -> register 139 -> 6.02 m, 1 + 6020 / 172 ms = 36 ms.
        assert!((n.layout.max_range - 6.02).abs() < 1e-12);
        assert!((n.schedule.ranging_time - 0.036).abs() < 1e-12);
        // 32 full steps per rotor turn through the 63.684:1 gearbox.
        assert!((n.schedule.turret_steps_per_turn - 2037.8864).abs() < 1e-4);
        assert_eq!(n.schedule.turret_step_rate, 500.0);
    }

    #[test]
    fn value_errors_name_file_line_key_and_value() {
        let e = err("[drive]\ntrack_width = 0.2\nwheel_radius = -0.03\n");
        assert_eq!(e.key, "drive.wheel_radius");
        assert_eq!(e.value.as_deref(), Some("-0.03"));
        assert_eq!((e.line, e.column), (Some(3), Some(16)));
        assert_eq!(
            e.to_string(),
            "robot.toml:3:16: `drive.wheel_radius` = -0.03: expected a finite number > 0"
        );
    }

    #[test]
    fn unknown_keys_are_located() {
        let e = err("[turret]\nstep_rate = 500\nstepp_rate = 3\n");
        assert_eq!(e.line, Some(3));
        assert_eq!(e.key, "turret.stepp_rate");
        assert!(e.message.contains("unknown field `stepp_rate`"), "{e}");
    }

    #[test]
    fn wrong_types_are_located() {
        let e = err("[srf08]\nmax_gain = \"high\"\n");
        assert_eq!(e.key, "srf08.max_gain");
        assert_eq!(e.value.as_deref(), Some("\"high\""));
        assert_eq!(e.line, Some(2));
    }

    #[test]
    fn shared_gpio_lines_are_rejected() {
        let e = err("[turret]\npins = [5, 18, 27, 22]\n");
        assert_eq!(e.key, "drive.left.step");
        assert_eq!(e.value.as_deref(), Some("5"));
        assert!(e.message.contains("turret.pins[0]"), "{e}");
    }

    #[test]
    fn pin_values_name_their_index() {
        let e = err("[turret]\npins = [17, -1, 27, 22]\n");
        assert_eq!(e.key, "turret.pins[1]");
        assert_eq!(e.value.as_deref(), Some("-1"));
        assert_eq!((e.line, e.column), (Some(2), Some(13)));
    }

    #[test]
    fn address_accepts_both_forms() {
        let a = Config::from_toml_str("[srf08]\naddress = 0xE2\n", "r").unwrap();
        assert_eq!(a.srf08.address.seven_bit(), 0x71);
        let b = Config::from_toml_str("[srf08]\naddress = 0x71\n", "r").unwrap();
        assert_eq!(b.srf08.address, a.srf08.address);
        let e = err("[srf08]\naddress = 0x20\n");
        assert_eq!(
            (e.key.as_str(), e.value.as_deref()),
            ("srf08.address", Some("0x20"))
        );
    }

    #[test]
    fn degrees_and_radians_conflict() {
        let e = err("[schedule]\nfull_step = 0.5\nfull_step_deg = 30\n");
        assert_eq!(e.key, "schedule.full_step_deg");
        assert_eq!(e.line, Some(3));
        let c = Config::from_toml_str("[schedule]\nfull_step_deg = 30\n", "r").unwrap();
        assert!((c.navigator.schedule.full_step - 30f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn turret_limits_must_span_a_full_turn() {
        let e = err("[turret]\nmin_angle_deg = -90\nmax_angle_deg = 90\n");
        assert_eq!(e.key, "turret.max_angle");
        assert_eq!(e.value.as_deref(), Some("90"));
    }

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
    fn engine_validation_errors_keep_their_key() {
        let e = err("[vff]\nwindow = 32\n");
        assert_eq!(
            (e.key.as_str(), e.value.as_deref()),
            ("vff.window", Some("32"))
        );
        let e = err("[loop]\nmax_sensor_faults = 0\n");
        assert_eq!(e.key, "loop.max_sensor_faults");
        let e = err("[controller]\nv_max = 0\n");
        assert_eq!(e.key, "controller.v_max");
        let e = err("[grid]\ndecay_amount = 2\n");
        assert_eq!(e.key, "grid.decay_interval");
    }

    #[test]
    fn grid_update_is_parsed_and_the_cone_takes_the_sensor_half_angle() {
        // The rotating SRF-08's default is the cone update, as in the simulator.
        let c = Config::from_toml_str("", "robot.toml").unwrap();
        assert!(matches!(c.navigator.grid.update, GridUpdate::Cone(_)));
        let c = Config::from_toml_str("[grid]\nupdate = \"axis\"\n", "robot.toml").unwrap();
        assert_eq!(c.navigator_config().grid.update, GridUpdate::Axis);
        let c = Config::from_toml_str("[grid]\nupdate = \"cone\"\n", "robot.toml").unwrap();
        let n = c.navigator_config();
        assert_eq!(
            n.grid.update,
            GridUpdate::Cone(ConeUpdate {
                half_angle: n.layout.beam_half_angle
            })
        );
        let e = err("[grid]\nupdate = \"arc\"\n");
        assert_eq!(
            (e.key.as_str(), e.value.as_deref(), e.line),
            ("grid.update", Some("\"arc\""), Some(2))
        );
        assert!(e.message.contains("\"axis\", \"cone\""), "{e}");
        for arc in ["conical = true", "conical_deg = 20"] {
            let e = err(&format!("[grid]\nupdate = \"cone\"\n{arc}\n"));
            let key = arc.split(' ').next().unwrap();
            assert_eq!(e.key, "grid.update", "{arc}");
            assert!(e.message.contains(&format!("grid.{key}")), "{e}");
        }
        // "axis" with the arc is the old conical update.
        let c = Config::from_toml_str("[grid]\nupdate = \"axis\"\nconical = true\n", "robot.toml")
            .unwrap();
        assert!(c.navigator.grid.conical.is_some());
    }

    #[test]
    fn the_sensor_backend_is_chosen_by_name() {
        let c = Config::from_toml_str(
            "[srf08]\nbackend = \"iio\"\niio_device = \"/sys/bus/iio/devices/iio:device3\"\n",
            "r",
        )
        .unwrap();
        assert_eq!(c.srf08.backend, SensorBackend::Iio);
        assert_eq!(c.srf08.iio_device, "/sys/bus/iio/devices/iio:device3");
        let e = err("[srf08]\nbackend = \"spi\"\n");
        assert_eq!(
            (e.key.as_str(), e.value.as_deref()),
            ("srf08.backend", Some("\"spi\""))
        );
        assert!(e.message.contains("\"i2c\", \"iio\""), "{e}");
        let e = err("[srf08]\nbackend = \"iio\"\niio_device = \"\"\n");
        assert_eq!(e.key, "srf08.iio_device");
    }

    #[test]
    fn step_rates_must_fit_the_tick() {
        // The drive takes at most one step per wheel per tick: 4000 steps/s needs a tick of
        // at most 0.25 ms.
        let e = err("[drive]\nmax_step_rate = 4000\n");
        assert_eq!(e.key, "drive.max_step_rate");
        assert_eq!(e.value.as_deref(), Some("4000"));
        assert!(e.message.contains("1000"), "{e}");
        let e = err("[turret]\nstep_rate = 1500\n");
        assert_eq!(e.key, "turret.step_rate");
        let c = Config::from_toml_str(
            "[drive]\nmax_step_rate = 4000\n[loop]\ntick_period = 0.00025\n",
            "r",
        )
        .unwrap();
        assert_eq!(c.drive.config.max_step_rate, 4000.0);
    }

    #[test]
    fn an_unbounded_tick_period_is_rejected_by_key() {
        let e = err("[loop]\ntick_period = 1e-9\n");
        assert_eq!((e.key.as_str(), e.line), ("loop.tick_period", Some(2)));
        assert!(e.message.contains("0.0001"), "{e}");
    }

    #[test]
    fn the_example_file_is_valid_and_is_the_default_robot() {
        let text = include_str!("../robot.example.toml");
        let c = Config::from_toml_str(text, "robot.example.toml").unwrap();
        assert_eq!(c.drive, Config::default().drive);
        assert_eq!(c.turret, Config::default().turret);
    }

    #[test]
    fn the_ping_interval_fits_the_range_and_the_gain() {
        // Full gain: echoes for 65 ms, whatever the range.
        let e = err("[srf08]\nmax_range = 1.0\nping_interval = 0.02\n");
        assert_eq!((e.key.as_str(), e.line), ("srf08.ping_interval", Some(3)));
        assert!(e.message.contains("max_gain"), "{e}");
        // A lower gain may fire faster, but never faster than the ranging itself.
        let c = Config::from_toml_str(
            "[srf08]\nmax_range = 1.0\nmax_gain = 10\nping_interval = 0.02\n",
            "r",
        )
        .unwrap();
        assert_eq!(c.srf08.ping_interval, 0.02);
        let e = err("[srf08]\nmax_gain = 10\nping_interval = 0.02\n");
        assert_eq!(e.key, "srf08.ping_interval");
        assert!(e.message.contains("0.036"), "{e}");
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

    #[test]
    fn syntax_errors_have_a_position() {
        let e = err("[drive\nwheel_radius = 1\n");
        assert_eq!(e.line, Some(1));
        assert!(e.key.is_empty());
    }
}
