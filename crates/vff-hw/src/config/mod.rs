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
//!               # conical (bool or rad) / conical_deg, update ("axis", "cone", "bayes"),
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

use core::f64::consts::TAU;
use std::borrow::ToOwned;
use std::format;
use std::string::{String, ToString};

use vff_core::grid::{BayesUpdate, GridUpdate};
use vff_core::math::Pose2;
use vff_core::navigator::{NavigatorConfig, SensorLayoutConfig};
use vff_core::scenario::shared;
use vff_core::schedule::SensorLayout;

use crate::drive::{DiffDrive, DriveConfig};
use crate::robot::{AnyStepper, LoopConfig, Robot};
use crate::srf08::{self, DEFAULT_ADDRESS, Srf08, range_register_for};
use crate::stepper::{Microstep, Sequence};
use crate::turret::{Turret, TurretConfig};

mod assemble;
mod locate;
mod raw;
mod wiring;

pub use assemble::{BuildError, LineError, MotorLines, rests_high};
pub use locate::{ConfigError, KeyError};
pub use wiring::{
    Chip, DriveSection, FULL_GAIN_PING_INTERVAL, GEAR_28BYJ48, MotorWiring, RobotSection,
    SensorBackend, SensorSettings, TurretSection,
};

use locate::{Doc, format_number};
use raw::RawConfig;
use wiring::check_motor;

// ---------------------------------------------------------------------------------------
// The configuration
// ---------------------------------------------------------------------------------------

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
/// needs (as the simulator gives its rotating sonar): the Bayesian update of the grid, and
/// the safety governor trusting a reading only as far as the diffuse echo reaches.
fn robot_navigator_default() -> NavigatorConfig {
    let mut n = NavigatorConfig::default();
    n.grid.update = GridUpdate::Bayes(BayesUpdate::default());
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
        // The cone's and the Bayesian update's half-angle is the sensor's.
        match &mut n.grid.update {
            GridUpdate::Cone(cone) => cone.half_angle = n.layout.beam_half_angle,
            GridUpdate::Bayes(bayes) => bayes.half_angle = n.layout.beam_half_angle,
            GridUpdate::Axis => {}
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

// ---------------------------------------------------------------------------------------
// The types of building the robot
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

/// What [`Config::assemble_with_sensor`] returns.
pub type SensorAssembly<S, P, D, C, IE, OE> = Result<
    SensorRobot<S, P, D, C>,
    BuildError<IE, <P as embedded_hal::digital::ErrorType>::Error, OE>,
>;

#[cfg(test)]
mod tests {
    use super::*;
    use vff_core::grid::ConeUpdate;

    pub(super) fn err(text: &str) -> ConfigError {
        Config::from_toml_str(text, "robot.toml").unwrap_err()
    }

    #[test]
    fn empty_file_is_the_default_robot() {
        let c = Config::from_toml_str("", "robot.toml").unwrap();
        assert_eq!(c, Config::default());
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
    fn shared_gpio_lines_are_rejected() {
        let e = err("[turret]\npins = [5, 18, 27, 22]\n");
        assert_eq!(e.key, "drive.left.step");
        assert_eq!(e.value.as_deref(), Some("5"));
        assert!(e.message.contains("turret.pins[0]"), "{e}");
    }

    #[test]
    fn turret_limits_must_span_a_full_turn() {
        let e = err("[turret]\nmin_angle_deg = -90\nmax_angle_deg = 90\n");
        assert_eq!(e.key, "turret.max_angle");
        assert_eq!(e.value.as_deref(), Some("90"));
    }

    #[test]
    fn grid_update_is_parsed_and_the_cone_takes_the_sensor_half_angle() {
        // The rotating SRF-08's default is the Bayesian update, as in the simulator, with the
        // sensor's half-angle.
        let c = Config::from_toml_str("", "robot.toml").unwrap();
        assert!(matches!(c.navigator.grid.update, GridUpdate::Bayes(_)));
        let n = c.navigator_config();
        assert!(
            matches!(n.grid.update, GridUpdate::Bayes(b) if b.half_angle == n.layout.beam_half_angle)
        );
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
        assert!(e.message.contains("\"axis\", \"cone\", \"bayes\""), "{e}");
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
        let text = include_str!("../../robot.example.toml");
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
}
