//! The file as written: the TOML's serde structures and their conversion into a
//! [`Config`].

use core::f64::consts::PI;
use std::borrow::ToOwned;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use serde::Deserialize;
use vff_core::grid::ConeUpdate;
use vff_core::math::{Pose2, Vec2};
use vff_core::navigator::NavigatorConfig;
use vff_core::scenario::shared;
use vff_core::scenario::{
    ControllerSection, EscapeSection, GridSection, NavigatorSection, SafetySection,
    ScheduleSection, SensorKindName, VffSection, VfhSection,
};

use super::wiring::{BACKENDS, MotorFields};
use super::{Config, DriveSection, KeyError, RobotSection, SensorSettings, TurretSection};
use crate::drive::DriveConfig;
use crate::robot::LoopConfig;
use crate::srf08::Address;
use crate::turret::TurretConfig;

// ---------------------------------------------------------------------------------------
// The file as written
// ---------------------------------------------------------------------------------------

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawConfig {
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
pub(super) fn line(key: &str, v: i64) -> Result<u32, KeyError> {
    int_in(key, v, 0, i64::from(u16::MAX)).map(|v| v as u32)
}

/// One of the `choices` (as written in the file).
pub(super) fn choice<T: Copy>(key: &str, v: &str, choices: &[(&str, T)]) -> Result<T, KeyError> {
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
    pub(super) fn into_config(self) -> Result<Config, KeyError> {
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
    use crate::config::SensorBackend;
    use crate::config::tests::err;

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
}
