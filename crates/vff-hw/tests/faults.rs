//! Fault injection through the emulation: under each fault the robot either carries on
//! correctly (reaches the target without collision) or halts with every motor de-energised
//! and a clear log line. Never a panic, never a motor left running.
// The robot, its configuration and the emulation need the `std` feature (default).
#![cfg(feature = "std")]

mod support;

use support::{Hil, fault_config, post_world, rig_config};
use vff_core::Vec2;
use vff_hw::robot::{RobotError, Status, StopReason};
use vff_hw::sim::{Faults, MotorId, PinFailure};

/// Assert the robot is halted safely: no motor energised, no step after the halt.
fn assert_safe(hil: &mut Hil) {
    assert!(
        !hil.energised(),
        "motors left energised: {:?}",
        MotorId::ALL.map(|m| hil.rig.motor(m))
    );
    let steps = MotorId::ALL.map(|m| hil.rig.motor(m).steps);
    for _ in 0..100 {
        let _ = hil.robot.step();
    }
    assert_eq!(
        steps,
        MotorId::ALL.map(|m| hil.rig.motor(m).steps),
        "motors moved after the halt"
    );
    assert!(hil.rig.collision().is_none(), "{:?}", hil.rig.collision());
}

fn carries_on(faults: Faults) -> Hil {
    let mut hil = Hil::new(&fault_config(), post_world(), faults);
    let status = hil.run(90.0);
    assert_eq!(
        status,
        Status::Stopped(StopReason::Arrived),
        "{:#?}",
        hil.lines()
    );
    assert_safe(&mut hil);
    hil
}

#[test]
fn random_nacks_are_retried_and_the_robot_arrives() {
    let hil = carries_on(Faults {
        nack_probability: 0.2,
        ..Faults::default()
    });
    assert!(hil.robot.stats().sensor_faults > 5);
    assert!(
        hil.lines().iter().any(|l| l.contains("sensor fault 1/5")),
        "{:#?}",
        hil.lines()
    );
}

#[test]
fn random_bus_errors_are_retried_and_the_robot_arrives() {
    let hil = carries_on(Faults {
        bus_error_probability: 0.1,
        ..Faults::default()
    });
    assert!(hil.robot.stats().sensor_faults > 5);
    assert!(
        hil.lines().iter().any(|l| l.contains("Bus")),
        "{:#?}",
        hil.lines()
    );
}

#[test]
fn dropped_echoes_do_not_stop_the_robot() {
    let hil = carries_on(Faults {
        dropped_echo_probability: 0.3,
        ..Faults::default()
    });
    // Lost echoes are not faults: the sensor answered, it heard nothing.
    assert_eq!(hil.robot.stats().sensor_faults, 0);
}

fn halts(hil: &mut Hil, t_end: f64) -> (StopReason, Vec<String>) {
    let status = hil.robot.run_until(t_end);
    let Ok(Status::Stopped(reason)) = status else {
        panic!("expected a halt, got {status:?}: {:#?}", hil.lines());
    };
    assert_safe(hil);
    let lines = hil.lines();
    let last = lines.last().cloned().unwrap_or_default();
    assert!(
        last.contains("stop:") && last.contains("motors stopped and de-energised"),
        "{last}"
    );
    (reason, lines)
}

#[test]
fn a_dead_sensor_halts_after_five_faults() {
    let mut hil = Hil::new(&fault_config(), post_world(), Faults::default());
    let _ = hil.run(9.0);
    assert!(
        hil.robot.last_command().v > 0.0,
        "driving when the sensor dies"
    );
    hil.rig
        .set_faults(Faults {
            dead_sensor: true,
            ..Faults::default()
        })
        .unwrap();
    let died = hil.rig.time();
    let (reason, lines) = halts(&mut hil, 30.0);
    assert_eq!(reason, StopReason::SensorFaults { count: 5 });
    assert!(
        lines.iter().any(|l| l.contains("sensor fault 5/5")),
        "{lines:#?}"
    );
    assert!(
        lines
            .last()
            .unwrap()
            .contains("5 consecutive sensor faults")
    );
    // Five tries, 20 ms apart (a NACKed start fails at once): well inside a second.
    assert!(hil.rig.time() - died < 1.5, "{}", hil.rig.time() - died);
}

#[test]
fn a_dead_sensor_fails_the_build_before_anything_moves() {
    let c = fault_config();
    let rc = vff_hw::sim::RigConfig::for_config(
        &c,
        post_world(),
        c.robot.start,
        c.robot.radius,
        vff_core::sonar::SonarModel::default(),
    );
    let rig = vff_hw::sim::SimRig::new(rc).unwrap();
    rig.set_faults(Faults {
        dead_sensor: true,
        ..Faults::default()
    })
    .unwrap();
    let err = vff_hw::sim::build_robot(&rig, &c, Vec2::new(-1.0, 1.0)).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("setting up the SRF-08: SRF-08 I2C bus error"),
        "{err}"
    );
    assert!(!rig.any_motor_energised());
}

#[test]
fn a_sensor_dead_before_the_first_reading_never_lets_the_robot_move() {
    let mut hil = Hil::new(
        &fault_config(),
        post_world(),
        Faults {
            dead_sensor: true,
            ..Faults::default()
        },
    );
    let (reason, _) = halts(&mut hil, 10.0);
    assert_eq!(reason, StopReason::SensorFaults { count: 5 });
    assert_eq!(hil.rig.true_pose(), vff_core::Pose2::new(0.0, 0.0, 0.0));
    assert_eq!(hil.rig.motor(MotorId::Left).steps, 0);
}

#[test]
fn a_ranging_that_never_ends_is_a_fault() {
    let mut hil = Hil::new(&fault_config(), post_world(), Faults::default());
    let _ = hil.run(9.0);
    hil.rig
        .set_faults(Faults {
            stuck_busy: true,
            ..Faults::default()
        })
        .unwrap();
    let (reason, lines) = halts(&mut hil, 30.0);
    assert_eq!(reason, StopReason::SensorFaults { count: 5 });
    assert!(
        lines.iter().any(|l| l.contains("ranging did not finish")),
        "{lines:#?}"
    );
}

#[test]
fn stale_sensor_data_trips_the_dead_man() {
    let mut c = fault_config();
    c.looping.max_sensor_faults = 1000;
    let mut hil = Hil::new(&c, post_world(), Faults::default());
    let _ = hil.run(9.0);
    hil.rig
        .set_faults(Faults {
            stuck_busy: true,
            ..Faults::default()
        })
        .unwrap();
    let (reason, lines) = halts(&mut hil, 30.0);
    let StopReason::SensorStale { age, limit } = reason else {
        panic!("{reason:?}");
    };
    // The allowance: the reading's turret move, settling and ranging, plus the 1 s timeout.
    assert!(
        limit >= 1.0 && age > limit && age < limit + 0.01,
        "{age} {limit}"
    );
    assert!(
        lines.last().unwrap().contains("sensor data stale"),
        "{lines:#?}"
    );
}

#[test]
fn a_stuck_echo_halts_the_robot() {
    let mut hil = Hil::new(&fault_config(), post_world(), Faults::default());
    hil.run_to_first_echo(20.0);
    hil.rig
        .set_faults(Faults {
            stuck_echo: true,
            ..Faults::default()
        })
        .unwrap();
    let (reason, lines) = halts(&mut hil, 40.0);
    let StopReason::SensorStuck { count, .. } = reason else {
        panic!("{reason:?}: {lines:#?}");
    };
    assert_eq!(count, 8);
    assert!(lines.last().unwrap().contains("sensor stuck"), "{lines:#?}");
}

#[test]
fn missed_wheel_steps_make_the_odometry_drift_but_the_robot_carries_on() {
    let mut hil = Hil::new(
        &fault_config(),
        post_world(),
        Faults {
            missed_step_every: [0, 500, 0],
            ..Faults::default()
        },
    );
    assert_eq!(hil.run(90.0), Status::Stopped(StopReason::Arrived));
    let left = hil.rig.motor(MotorId::Left);
    assert!(
        left.missed > 10 && left.position != left.commanded,
        "{left:?}"
    );
    let odo = hil.robot.drive().pose();
    let truth = hil.rig.true_pose();
    let drift = (odo.position() - truth.position()).norm();
    // 0.2 % of the left wheel's steps lost over the ~2.5 m path: the odometry turns too far
    // left of the truth; the robot believes it arrived, the truth is off by the drift.
    println!(
        "drift after 0.2% missed left steps: {drift:.4} m, heading {:.4} rad",
        odo.theta - truth.theta
    );
    assert!(drift > 0.005, "{drift}");
    assert!((Vec2::new(-1.0, 1.0) - odo.position()).norm() <= 0.1 + 1e-9);
    assert_safe(&mut hil);
}

#[test]
fn heavy_step_loss_leaves_the_robot_lost_but_never_unsafe() {
    // 1 % lost steps: the map, kept in the odometry frame, smears and the odometry drifts
    // by decimetres. Whether the robot then believes it arrived or wanders until the caller's
    // time limit halts it is a matter of chance (it depends on where the smeared map lets it
    // through); either way it never collides, ends with every motor released, and says why
    // it stopped.
    let mut hil = Hil::new(
        &fault_config(),
        post_world(),
        Faults {
            missed_step_every: [0, 100, 0],
            ..Faults::default()
        },
    );
    let status = hil.run(60.0);
    if status == Status::Running {
        hil.robot.halt(StopReason::TimeLimit).unwrap();
        assert_eq!(hil.robot.status(), Status::Stopped(StopReason::TimeLimit));
    }
    // 1 % of the left wheel's steps, about 8000 quarter steps on the way.
    assert!(hil.rig.motor(MotorId::Left).missed > 50);
    assert_safe(&mut hil);
    // Lost or (by its odometry) arrived off the true target: either way a clean stop.
    let last = hil.lines().last().cloned().unwrap_or_default();
    assert!(
        last.contains("stop: time limit reached") || last.contains("stop: arrived"),
        "{:#?}",
        hil.lines()
    );
    if last.contains("arrived") {
        let truth = hil.rig.true_pose().position();
        assert!((Vec2::new(-1.0, 1.0) - truth).norm() > 0.02, "{truth:?}");
    }
}

#[test]
fn a_wheel_pin_failure_halts_with_a_drive_error() {
    let mut hil = Hil::new(&fault_config(), post_world(), Faults::default());
    let _ = hil.run(9.0);
    hil.rig
        .set_faults(Faults {
            pin_failure: Some(PinFailure {
                motor: MotorId::Left,
            }),
            ..Faults::default()
        })
        .unwrap();
    let err = loop {
        match hil.robot.step() {
            Ok(Status::Running) => {}
            Ok(s) => panic!("{s:?}"),
            Err(e) => break e,
        }
    };
    assert!(matches!(err, RobotError::Drive(_)), "{err:?}");
    assert_eq!(hil.robot.status(), Status::Stopped(StopReason::DriveFault));
    assert_safe(&mut hil);
    let lines = hil.lines();
    assert!(
        lines.iter().any(|l| l.contains("error: drive:")),
        "{lines:#?}"
    );
    assert!(
        lines.last().unwrap().contains("stop: drive motor error"),
        "{lines:#?}"
    );
}

#[test]
fn a_turret_pin_failure_halts_with_a_turret_error() {
    let mut hil = Hil::new(&fault_config(), post_world(), Faults::default());
    let _ = hil.run(0.5);
    hil.rig
        .set_faults(Faults {
            pin_failure: Some(PinFailure {
                motor: MotorId::Turret,
            }),
            ..Faults::default()
        })
        .unwrap();
    let err = hil.robot.run_until(10.0).unwrap_err();
    assert!(matches!(err, RobotError::Turret(_)), "{err:?}");
    assert_eq!(hil.robot.status(), Status::Stopped(StopReason::TurretFault));
    assert_safe(&mut hil);
}

#[test]
fn the_shutdown_flag_halts_the_robot() {
    let flag = std::sync::Arc::new(core::sync::atomic::AtomicBool::new(false));
    let c = fault_config();
    let f = flag.clone();
    let mut hil = Hil::decorated(
        &c,
        rig_config(&c, post_world()),
        Vec2::new(-1.0, 1.0),
        |r| r.with_shutdown_flag(f),
    );
    let _ = hil.run(10.0);
    assert!(hil.energised(), "driving");
    flag.store(true, core::sync::atomic::Ordering::SeqCst);
    let (reason, lines) = halts(&mut hil, 20.0);
    assert_eq!(reason, StopReason::Shutdown);
    assert!(lines.last().unwrap().contains("shutdown requested"));
}

#[test]
fn dropping_a_running_robot_releases_the_motors() {
    let mut hil = Hil::new(&fault_config(), post_world(), Faults::default());
    let _ = hil.run(10.0);
    assert!(hil.energised());
    let rig = hil.rig.clone();
    drop(hil);
    assert!(!rig.any_motor_energised());
}

#[test]
fn random_fault_mixes_never_panic_and_never_leave_motors_running() {
    for seed in 0..6u64 {
        let p = 0.05 * (seed % 3) as f64;
        let faults = Faults {
            nack_probability: p,
            bus_error_probability: p,
            dropped_echo_probability: 2.0 * p,
            missed_step_every: [0, (seed as u32 + 1) * 97, 0],
            ..Faults::default()
        };
        let mut c = fault_config();
        c.looping.max_sensor_faults = 3;
        let mut hil = Hil::new(&c, post_world(), faults);
        let outcome = hil.robot.run_until(90.0);
        match outcome {
            Ok(Status::Stopped(r)) => {
                assert!(!hil.energised(), "seed {seed}: {r:?}");
            }
            // Lost by its missed steps (as in `heavy_step_loss_...`): the caller's time limit
            // halts it, every motor released.
            Ok(Status::Running) => {
                hil.robot.halt(StopReason::TimeLimit).unwrap();
                assert!(!hil.energised(), "seed {seed}: time limit");
            }
            Err(e) => panic!("seed {seed}: {e}"),
        }
        assert!(hil.rig.collision().is_none(), "seed {seed}");
    }
}
