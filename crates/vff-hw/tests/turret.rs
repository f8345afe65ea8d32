//! The turret on real drivers (ULN2003 over recording pins) and on a fake stepper.

mod common;

use core::f64::consts::PI;

use common::{Event, FakeStepper, RecDelay, RecPin, StepFault, log, total_delay};
use vff_hw::stepper::{Direction, Sequence, Stepper, Uln2003};
use vff_hw::turret::{Turret, TurretConfig};

#[test]
fn move_to_steps_at_the_configured_rate_then_settles() {
    let log = log();
    let pins = ["A", "B", "C", "D"].map(|n| RecPin::new(n, &log));
    let motor = Uln2003::new(pins, Sequence::Half);
    let mut t = Turret::new(motor, TurretConfig::default()).unwrap();
    let mut delay = RecDelay::new(&log);
    let moved = t.move_to(PI / 4.0, &mut delay).unwrap();
    assert_eq!(moved, 512);
    assert_eq!(t.stepper().position(), 512);
    assert!((t.angle() - PI / 4.0).abs() < 1e-12);
    // 512 intervals of 2 ms (500 steps/s) and 20 ms of settling.
    let waited = total_delay(&log.borrow());
    assert_eq!(waited, 512 * 2_000_000 + 20_000_000);
    assert!((t.move_duration(0.0, PI / 4.0) - waited as f64 * 1e-9).abs() < 1e-9);
    // Each step writes four pins; the delay follows the step's writes.
    let events = log.borrow();
    assert!(matches!(events[4], Event::Delay(2_000_000)));
}

#[test]
fn move_to_the_current_direction_does_nothing() {
    let log = log();
    let mut t = Turret::new(FakeStepper::default(), TurretConfig::default()).unwrap();
    let mut delay = RecDelay::new(&log);
    assert_eq!(t.move_to(0.0, &mut delay).unwrap(), 0);
    assert!(log.borrow().is_empty());
}

#[test]
fn non_blocking_steps_one_at_a_time() {
    let mut t = Turret::new(FakeStepper::default(), TurretConfig::default()).unwrap();
    assert_eq!(t.set_target(-PI / 2.0), -1024);
    for i in 1..=1024 {
        let done = t.step_towards().unwrap();
        assert_eq!(done, i == 1024);
        assert_eq!(t.stepper().steps.len(), i);
    }
    assert!(t.stepper().steps.iter().all(|&d| d == Direction::Reverse));
    // At the target further calls do not move.
    assert!(t.step_towards().unwrap());
    assert_eq!(t.stepper().steps.len(), 1024);
    assert!((t.bearing() + PI / 2.0).abs() < 1e-12);
}

#[test]
fn long_way_round_at_the_cable_limit() {
    // Sweep to +179 degrees, then ask for -179: the short way (2 degrees) crosses the
    // limit, so the turret turns 358 degrees clockwise.
    let mut t = Turret::new(FakeStepper::default(), TurretConfig::default()).unwrap();
    let _ = t.set_target(179f64.to_radians());
    while !t.step_towards().unwrap() {}
    let planned = t.plan_move((-179f64).to_radians());
    let steps_358 = (358.0 / 360.0 * 4096.0f64).round() as i64;
    assert!((planned + steps_358).abs() <= 1, "{planned}");
}

#[test]
fn stepper_errors_reach_the_caller() {
    let motor = FakeStepper {
        fail_after: Some(3),
        ..FakeStepper::default()
    };
    let mut t = Turret::new(motor, TurretConfig::default()).unwrap();
    let mut delay = RecDelay::new(&log());
    assert_eq!(t.move_to(1.0, &mut delay), Err(StepFault));
    assert_eq!(t.stepper().position(), 3);
}

#[test]
fn release_reaches_the_motor() {
    let mut t = Turret::new(FakeStepper::default(), TurretConfig::default()).unwrap();
    t.release().unwrap();
    assert_eq!(t.destroy().releases, 1);
}

#[test]
fn turret_over_a_borrowed_stepper() {
    let mut motor = FakeStepper::default();
    {
        let mut t = Turret::new(&mut motor, TurretConfig::default()).unwrap();
        let _ = t.set_target(0.1);
        while !t.step_towards().unwrap() {}
    }
    assert_eq!(motor.position(), (0.1 * 4096.0 / (2.0 * PI)).round() as i64);
}
