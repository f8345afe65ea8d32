//! The whole emulated robot from a configuration.

use super::*;

// ---------------------------------------------------------------------------------------
// The whole emulated robot from a configuration
// ---------------------------------------------------------------------------------------

/// The stepper type of an emulated robot.
pub type SimStepper = AnyStepper<SimPin, SimDelay>;

/// The robot stack on emulated hardware: the real drivers and loop.
pub type SimRobot = ConfiguredRobot<SimI2c, SimPin, SimDelay, SimClock>;

/// Why [`build_robot`] failed (opening an emulated pin cannot fail).
pub type SimBuildError = BuildError<SimI2cError, SimPinError, core::convert::Infallible>;

impl MotorSpec {
    /// The emulated motor for `wiring` that turns its output once per `driver_steps` steps
    /// of its driver.
    pub fn for_wiring(wiring: &MotorWiring, driver_steps: f64, reversed: bool) -> Self {
        let driver = match *wiring {
            MotorWiring::Uln2003 { sequence, .. } => MotorDriver::Unipolar { sequence },
            MotorWiring::StepDir {
                chip,
                enable,
                sleep,
                mode_pins,
                ..
            } => MotorDriver::StepDir {
                table: chip.mode_table(),
                enable: enable.is_some(),
                sleep: sleep.is_some(),
                mode_pins: mode_pins.is_some(),
            },
        };
        Self {
            driver,
            full_steps_per_turn: driver_steps * wiring.full_steps_per_step(),
            reversed,
        }
    }
}

impl RigConfig {
    /// The emulation of the robot `config` describes (motors, wheels, sensor address) in
    /// `world`, starting at `start` with footprint `radius`, the sonar's acoustics from
    /// `sonar`. The true geometry equals the configured one; change the fields to emulate
    /// a miscalibrated robot.
    pub fn for_config(
        config: &Config,
        world: World,
        start: Pose2,
        radius: f64,
        sonar: SonarModel,
    ) -> Self {
        let t = &config.turret.config;
        let d = &config.drive.config;
        let wheel_steps = f64::from(d.steps_per_turn);
        Self {
            world,
            start,
            robot_radius: radius,
            wheel_radius: d.wheel_radius,
            track_width: d.track_width,
            turret: MotorSpec::for_wiring(
                &config.turret.motor,
                f64::from(t.steps_per_turn) / t.gear_ratio,
                false,
            ),
            left: MotorSpec::for_wiring(&config.drive.left, wheel_steps, d.invert_left),
            right: MotorSpec::for_wiring(&config.drive.right, wheel_steps, d.invert_right),
            srf08: Srf08Emulation {
                address: config.srf08.address.seven_bit(),
                sonar,
                ..Srf08Emulation::default()
            },
            bus: BusEmulation::default(),
            faults: Faults::default(),
        }
    }
}

/// Build the robot `config` describes on the emulated hardware of `rig`, heading for
/// `target`: every GPIO line of the config is wired to the matching emulated pin.
pub fn build_robot(rig: &SimRig, config: &Config, target: Vec2) -> Result<SimRobot, SimBuildError> {
    let mut wiring: Vec<(u32, MotorId, PinRole)> = Vec::new();
    for (id, m) in [
        (MotorId::Turret, &config.turret.motor),
        (MotorId::Left, &config.drive.left),
        (MotorId::Right, &config.drive.right),
    ] {
        match *m {
            MotorWiring::Uln2003 { pins, .. } => {
                for (i, p) in (0u8..).zip(pins) {
                    wiring.push((p, id, PinRole::Coil(i)));
                }
            }
            MotorWiring::StepDir {
                step,
                dir,
                enable,
                sleep,
                mode_pins,
                ..
            } => {
                wiring.push((step, id, PinRole::Step));
                wiring.push((dir, id, PinRole::Dir));
                if let Some(e) = enable {
                    wiring.push((e, id, PinRole::Enable));
                }
                if let Some(e) = sleep {
                    wiring.push((e, id, PinRole::Sleep));
                }
                if let Some(mp) = mode_pins {
                    for (i, p) in (0u8..).zip(mp) {
                        wiring.push((p, id, PinRole::Mode(i)));
                    }
                }
            }
        }
    }
    let open = |_key: &str, line: u32| {
        // Every configured line is in the table; anything else is wired to nothing.
        let (motor, role) = wiring
            .iter()
            .find(|(l, _, _)| *l == line)
            .map_or((MotorId::Turret, PinRole::Unwired), |&(_, m, r)| (m, r));
        Ok::<_, core::convert::Infallible>(rig.pin(motor, role))
    };
    config.assemble(target, rig.i2c(), open, || rig.delay(), rig.clock())
}
