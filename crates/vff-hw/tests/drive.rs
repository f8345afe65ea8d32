//! The differential drive over fake steppers: wheel rates, step generation, odometry.

mod common;

use core::f64::consts::{PI, TAU};

use common::{FakeStepper, StepFault};
use vff_core::math::Pose2;
use vff_hw::drive::{DiffDrive, DriveConfig, Error, Wheel};
use vff_hw::stepper::Direction;

fn cfg() -> DriveConfig {
    DriveConfig {
        wheel_radius: 0.05,
        track_width: 0.2,
        steps_per_turn: 200,
        max_step_rate: 1000.0,
        max_step_accel: None,
        invert_left: false,
        invert_right: false,
    }
}

fn drive(c: DriveConfig) -> DiffDrive<FakeStepper> {
    DiffDrive::new(
        c,
        FakeStepper::default(),
        FakeStepper::default(),
        Pose2::default(),
    )
    .unwrap()
}

fn run(d: &mut DiffDrive<FakeStepper>, dt: f64, n: usize) {
    for _ in 0..n {
        let _ = d.tick(dt).unwrap();
    }
}

#[test]
fn straight_line_moves_along_the_heading() {
    let mut d = drive(cfg());
    // 0.1 m/s for 2 s = 0.2 m; 0.2 m / (0.1 pi m per turn) * 200 = 127.3 steps per wheel.
    let _ = d.set_velocity(0.1, 0.0).unwrap();
    run(&mut d, 0.001, 2000);
    let steps = d.total_steps();
    assert_eq!(steps.left, steps.right);
    assert!((steps.left - 127).abs() <= 1, "{steps:?}");
    let p = d.pose();
    let expected = steps.left as f64 * cfg().metres_per_step();
    assert!(
        (p.x - expected).abs() < 1e-12 && p.y.abs() < 1e-12 && p.theta == 0.0,
        "{p:?}"
    );
}

#[test]
fn spin_in_place_turns_without_moving() {
    let mut d = drive(cfg());
    let w = d.set_velocity(0.0, PI / 2.0).unwrap();
    assert_eq!(w.left, -w.right);
    run(&mut d, 0.001, 1000);
    let p = d.pose();
    assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12, "{p:?}");
    // One quarter turn up to a step's worth of rotation: 2 * mps / b.
    let per_step = 2.0 * cfg().metres_per_step() / 0.2;
    assert!((p.theta - PI / 2.0).abs() <= per_step, "{p:?}");
    assert!(d.left().steps.iter().all(|&s| s == Direction::Reverse));
    assert!(d.right().steps.iter().all(|&s| s == Direction::Forward));
}

#[test]
fn saturation_is_reported_and_keeps_the_turning_radius() {
    let mut d = drive(cfg());
    let w = d.set_velocity(2.0, 4.0).unwrap(); // radius 0.5 m
    assert!(w.saturated && w.scale < 1.0);
    assert!((w.right - 1000.0).abs() < 1e-9);
    let _ = d.tick(0.0).unwrap();
    let (v, omega) = d.velocity();
    assert!((v / omega - 0.5).abs() < 1e-12);
    let w = d.set_velocity(0.1, 0.1).unwrap();
    assert!(!w.saturated && w.scale == 1.0);
}

#[test]
fn full_circle_of_ticks_returns_to_the_start() {
    // Radius 0.3 m at 0.05 m/s: a circle takes 2 pi 0.3 / 0.05 = 37.7 s.
    let start = Pose2::new(1.0, 1.0, 0.5);
    let mut d =
        DiffDrive::new(cfg(), FakeStepper::default(), FakeStepper::default(), start).unwrap();
    let (v, omega) = (0.05, 0.05 / 0.3);
    let _ = d.set_velocity(v, omega).unwrap();
    let period = TAU / omega;
    let dt = 0.001;
    run(&mut d, dt, (period / dt).round() as usize);
    let p = d.pose();
    // Integer steps: the end is within a couple of steps' travel of the start.
    let tol = 3.0 * cfg().metres_per_step();
    assert!(
        (p.x - start.x).abs() < tol && (p.y - start.y).abs() < tol,
        "{p:?}"
    );
    assert!((p.theta - start.theta).abs() < 0.02, "{p:?}");
    assert!((d.odometry().distance() - TAU * 0.3).abs() < tol);
}

#[test]
fn fractional_steps_carry_without_drift() {
    let mut d = drive(cfg());
    let w = d.set_velocity(0.01, 0.0).unwrap();
    // ~12.7 steps/s: far below one step per 1 ms tick.
    let n = 100_000;
    run(&mut d, 0.001, n);
    let expected = w.left * 0.001 * n as f64;
    let got = d.total_steps().left as f64;
    assert!((got - expected).abs() <= 1.0, "{got} vs {expected}");
    // Never more than one step per wheel per tick at this rate.
    let _ = d.set_velocity(0.3, 0.0).unwrap();
    for _ in 0..1000 {
        let s = d.tick(0.001).unwrap();
        assert!(s.left.abs() <= 1 && s.right.abs() <= 1);
    }
}

#[test]
fn inverted_motor_turns_backwards_but_counts_forward() {
    let mut d = drive(DriveConfig {
        invert_left: true,
        ..cfg()
    });
    let _ = d.set_velocity(0.1, 0.0).unwrap();
    run(&mut d, 0.01, 100);
    assert!(d.left().steps.iter().all(|&s| s == Direction::Reverse));
    assert!(d.right().steps.iter().all(|&s| s == Direction::Forward));
    assert!(d.total_steps().left > 0);
    assert!(d.left().position < 0);
    assert!(d.pose().y.abs() < 1e-12 && d.pose().x > 0.0);
}

#[test]
fn acceleration_limit_ramps_both_wheels_together() {
    let mut d = drive(DriveConfig {
        max_step_accel: Some(1000.0),
        ..cfg()
    });
    let w = d.set_velocity(0.2, 1.0).unwrap();
    let _ = d.tick(0.1).unwrap();
    let (l, r) = d.rates();
    // The larger change (right) is limited to 100 steps/s; left moves by the same fraction.
    assert!((r - 100.0).abs() < 1e-9, "{r}");
    assert!((l / r - w.left / w.right).abs() < 1e-12);
    for _ in 0..100 {
        let _ = d.tick(0.1).unwrap();
    }
    assert_eq!(d.rates(), (w.left, w.right));
}

#[test]
fn stop_zeroes_rates_and_releases_both_motors() {
    let mut d = drive(cfg());
    let _ = d.set_velocity(0.2, 0.0).unwrap();
    run(&mut d, 0.001, 10);
    d.stop().unwrap();
    assert_eq!(d.rates(), (0.0, 0.0));
    let before = d.total_steps();
    run(&mut d, 0.001, 100);
    assert_eq!(d.total_steps(), before);
    let (l, r) = d.destroy();
    assert_eq!((l.releases, r.releases), (1, 1));
}

#[test]
fn motor_error_names_the_wheel_and_keeps_the_steps_taken() {
    let right = FakeStepper {
        fail_after: Some(2),
        ..FakeStepper::default()
    };
    let mut d = DiffDrive::new(cfg(), FakeStepper::default(), right, Pose2::default()).unwrap();
    let _ = d.set_velocity(0.5, 0.0).unwrap(); // ~318 steps/s
    let r = d.tick(0.02); // ~6 steps due per wheel
    assert_eq!(
        r,
        Err(Error::Motor {
            wheel: Wheel::Right,
            error: StepFault
        })
    );
    let s = d.total_steps();
    assert_eq!((s.left, s.right), (3, 2));
    assert!(d.pose().x > 0.0);
}

#[test]
fn bad_inputs_are_rejected() {
    let mut d = drive(cfg());
    assert_eq!(d.set_velocity(f64::NAN, 0.0).unwrap_err().name, "drive.v");
    assert_eq!(
        d.set_velocity(0.0, f64::INFINITY).unwrap_err().name,
        "drive.omega"
    );
    assert!(matches!(d.tick(-0.1), Err(Error::InvalidInput(p)) if p.name == "drive.dt"));
    let bad = DriveConfig {
        wheel_radius: -0.1,
        ..cfg()
    };
    let e = DiffDrive::new(
        bad,
        FakeStepper::default(),
        FakeStepper::default(),
        Pose2::default(),
    )
    .unwrap_err();
    assert_eq!(e.name, "drive.wheel_radius");
}
