//! Hardware-in-the-loop: the whole robot stack (SRF-08 driver, ULN2003 turret, A4988 wheel
//! drivers, turret, differential drive, robot loop, navigator) through the emulated bus and
//! pins, compared with the pure simulator.
// The robot, its configuration and the emulation need the `std` feature (default).
#![cfg(feature = "std")]

mod support;

use support::{Hil, TARGET, deviations, post_world, reference_run, test_config};
use vff_core::Vec2;
use vff_core::scenario::Scenario;
use vff_hw::config::Config;
use vff_hw::robot::{Status, StopReason};
use vff_hw::sim::{Faults, MotorId, RigConfig};

fn distance_to_target(p: vff_core::Pose2) -> f64 {
    (Vec2::new(TARGET[0], TARGET[1]) - p.position()).norm()
}

/// Run `c` in the post world for up to `t_end` s; it must arrive without collision, keep at
/// least `min_clearance` m (the margin is the behaviour: without a collision the clearance is
/// positive anyway), stop at the target and leave the motors off.
fn arrives_past_the_post(c: &Config, t_end: f64, min_clearance: f64) -> Hil {
    let mut hil = Hil::new(c, post_world(), Faults::default());
    let status = hil.run(t_end);
    assert_eq!(
        status,
        Status::Stopped(StopReason::Arrived),
        "{:#?}",
        hil.lines()
    );
    assert!(hil.rig.collision().is_none());
    assert!(
        hil.rig.min_clearance() > min_clearance,
        "{}",
        hil.rig.min_clearance()
    );
    let truth = hil.rig.true_pose();
    assert!(distance_to_target(truth) <= c.navigator.controller.goal_tolerance + 1e-3);
    assert!(!hil.energised(), "motors left energised");
    hil
}

#[test]
fn robot_reaches_the_target_past_the_post_without_collision() {
    // The single sonar sees the post late, so the margin is small: 9.5 mm with the acoustic
    // sensor model (the post answers only while the point facing the sensor is in the
    // cone); 3.3 cm with the nearest-surface model, which heard the post's flank through the
    // cone's edge.
    let hil = arrives_past_the_post(&test_config(), 60.0, 0.005);
    // It went round the post: the path passes the post's side, not through it.
    assert!(
        hil.commands()
            .iter()
            .any(|(_, _, p)| (p.position() - Vec2::new(-0.5, 0.5)).norm() < 0.35)
    );
    assert!(
        hil.lines()
            .last()
            .is_some_and(|l| l.contains("stop: arrived at the target"))
    );
}

#[test]
fn with_the_governor_the_robot_reaches_the_target_past_the_post() {
    // The default navigator: the safety governor on, the targeted readings where the robot
    // drives. The robot drives no faster than its readings back, so it passes the post with
    // more room than the paper's VFF leaves (above: 2 cm).
    let mut c = test_config();
    let d = Config::default().navigator;
    c.navigator.safety = d.safety;
    c.navigator.schedule.targeted_center = d.schedule.targeted_center;
    assert!(c.navigator_config().safety.enabled);
    assert_eq!(c.navigator_config().safety.robot_radius, 0.1);
    let _ = arrives_past_the_post(&c, 90.0, 0.05);
}

#[test]
fn odometry_equals_the_truth_without_missed_steps() {
    let mut hil = Hil::new(&test_config(), post_world(), Faults::default());
    let _ = hil.run(60.0);
    let worst = hil
        .commands()
        .iter()
        .map(|(_, odo, truth)| (odo.position() - truth.position()).norm())
        .fold(0.0, f64::max);
    // The emulation integrates one wheel step at a time, the odometry both wheels' steps of
    // a tick together: they differ by second-order terms only.
    assert!(worst < 1e-3, "{worst}");
    for m in [MotorId::Left, MotorId::Right] {
        let s = hil.rig.motor(m);
        assert_eq!(s.missed, 0);
        assert_eq!(s.position, s.commanded);
        assert!(s.steps > 1000);
    }
}

#[test]
fn trajectory_matches_the_pure_simulator_without_acceleration_ramps() {
    // The pure simulator changes speed instantly; so does this drive. What is left is the
    // hardware: wheel steps of 0.16 mm, turret steps of 0.088 deg, 1 ms ticks, and the
    // emulated ranging's 36.1 ms against the driver's nominal 36.0 ms, which costs one extra
    // poll (1 ms) per reading. The targeted readings are aimed from each reading's pose and
    // the turn rate (issue 10), so these small differences move the aim a little and the
    // paths part by up to about 2 cm (7 mm while the readings were planned once per cycle).
    let mut c = test_config();
    c.drive.config.max_step_accel = None;
    let mut hil = Hil::new(&c, post_world(), Faults::default());
    assert_eq!(hil.run(60.0), Status::Stopped(StopReason::Arrived));
    let reference = reference_run(&c);
    assert_eq!(reference.outcome.name(), "reached");
    let (timed, path) = deviations(&hil, &reference);
    let t_hil = hil.rig.time();
    let t_ref = reference.outcome.time();
    println!(
        "no ramps: max deviation {timed:.4} m at equal times, {path:.4} m from the path; arrival {t_hil:.3} s vs {t_ref:.3} s"
    );
    assert!(timed < 0.03, "{timed}");
    assert!(path < 0.03, "{path}");
    assert!((t_hil - t_ref).abs() < 0.5, "{t_hil} vs {t_ref}");
}

#[test]
fn trajectory_with_acceleration_ramps_stays_near_the_pure_simulator() {
    // The configured drive ramps the wheel rates at 20000 steps/s^2 (3.1 m/s^2): a turn-rate
    // step to 2 rad/s takes about 0.1 s to build up, so the robot turns later than the pure
    // simulator's instant unicycle, sees the post from slightly different poses and takes a
    // slightly different line round it.
    let c = test_config();
    let mut hil = Hil::new(&c, post_world(), Faults::default());
    assert_eq!(hil.run(60.0), Status::Stopped(StopReason::Arrived));
    let reference = reference_run(&c);
    let (timed, path) = deviations(&hil, &reference);
    let t_hil = hil.rig.time();
    let t_ref = reference.outcome.time();
    println!(
        "ramps: max deviation {timed:.4} m at equal times, {path:.4} m from the path; arrival {t_hil:.3} s vs {t_ref:.3} s"
    );
    assert!(timed < 0.2, "{timed}");
    assert!(path < 0.15, "{path}");
    assert!((t_hil - t_ref).abs() < 2.0, "{t_hil} vs {t_ref}");
}

#[test]
fn the_first_full_scan_matches_the_pure_simulator() {
    let c = test_config();
    let mut hil = Hil::new(&c, post_world(), Faults::default());
    let _ = hil.run(7.5);
    let reference = reference_run(&c);
    let ours = hil.readings();
    let turret_step = core::f64::consts::TAU / 4096.0;
    for (k, ((t, angle, range), r)) in ours.iter().zip(&reference.readings).take(10).enumerate() {
        assert!(
            (angle - r.angle).abs() <= turret_step,
            "{k}: {angle} vs {}",
            r.angle
        );
        assert_eq!(*range, r.range, "{k}");
        // About 1 ms later per reading (see above), never earlier than the ranging allows.
        let lag = t - r.t;
        assert!((0.0..0.002 * (k as f64 + 1.0)).contains(&lag), "{k}: {lag}");
    }
}

#[test]
fn no_control_deadline_is_missed_while_the_sensor_ranges() {
    let mut hil = Hil::new(&test_config(), post_world(), Faults::default());
    let _ = hil.run(60.0);
    let cmds = hil.commands();
    // A drive command on every control deadline, readings or not: no gap, no blocking.
    for w in cmds.windows(2) {
        let gap = w[1].0 - w[0].0;
        assert!((gap - 0.05).abs() < 1e-6, "gap {gap} at {}", w[0].0);
    }
}

#[test]
fn wheels_step_while_the_sensor_ranges() {
    let mut hil = Hil::new(&test_config(), post_world(), Faults::default());
    let mut overlapping = 0;
    while hil.rig.time() < 15.0 {
        let busy = hil.rig.sensor().busy;
        let before = hil.rig.motor(MotorId::Right).steps;
        let _ = hil.robot.step().unwrap();
        if busy && hil.rig.motor(MotorId::Right).steps > before {
            overlapping += 1;
        }
    }
    // 36 ms rangings, ~1.7 per second, from 7.2 s on: about 500 ticks of ranging, most of
    // them while moving; at 1/4 steps (about 480 steps/s at 0.15 m/s) a wheel steps on a
    // third to a half of them (155 with the acoustic sensor model's path past the post, over
    // 200 with the nearest-surface model's).
    assert!(overlapping > 120, "{overlapping}");
}

#[test]
fn commands_fall_on_absolute_deadlines() {
    let mut hil = Hil::new(&test_config(), post_world(), Faults::default());
    let _ = hil.run(10.0);
    // The loop's t0 is its first tick, after the SRF-08's set-up writes took their bus time.
    let t0 = hil.commands()[0].0;
    assert!((0.0..0.001).contains(&t0), "{t0}");
    for (k, (t, _, _)) in hil.commands().iter().enumerate() {
        assert!((t - t0 - 0.05 * k as f64).abs() < 1e-5, "{k}: {t}");
    }
    let ticks = hil.robot.stats().ticks;
    assert!((9_990..=10_001).contains(&ticks), "{ticks}");
}

fn scenario_rig(name: &str, config: &mut Config) -> (RigConfig, Vec2) {
    let s = Scenario::builtin(name).expect("built-in").expect("parses");
    let setup = s.to_setup().expect("valid scenario");
    config.robot.start = setup.robot.start;
    let rc = RigConfig::for_config(
        config,
        setup.world,
        setup.robot.start,
        config.robot.radius,
        setup.sonar,
    );
    (rc, setup.target)
}

/// The robot with the default VFF parameters on an 8 m grid.
fn scenario_config() -> Config {
    let mut c = Config::default();
    c.navigator.grid = test_config().navigator.grid;
    c
}

#[test]
fn robot_reaches_the_target_of_paper_fig2b() {
    // At 0.15 m/s. At the default 0.3 m/s (and at 0.25) the single sonar maps the cluster
    // too late to be sure of missing it, whichever way its targeted readings are aimed.
    let mut c = scenario_config();
    c.navigator.controller.v_max = 0.15;
    let (rc, target) = scenario_rig("paper-fig2b", &mut c);
    let mut hil = Hil::with_rig(&c, rc, target);
    assert_eq!(
        hil.run(60.0),
        Status::Stopped(StopReason::Arrived),
        "{:#?}",
        hil.lines()
    );
    assert!(hil.rig.collision().is_none());
    assert!(
        hil.rig.min_clearance() > 0.05,
        "{}",
        hil.rig.min_clearance()
    );
    assert!(!hil.energised());
}

#[test]
fn robot_reaches_the_target_in_every_quadrant_alike() {
    let mut times = Vec::new();
    for name in ["quadrant-ne", "quadrant-nw", "quadrant-sw", "quadrant-se"] {
        let mut c = scenario_config();
        let (rc, target) = scenario_rig(name, &mut c);
        let mut hil = Hil::with_rig(&c, rc, target);
        assert_eq!(
            hil.run(120.0),
            Status::Stopped(StopReason::Arrived),
            "{name}"
        );
        assert!(hil.rig.collision().is_none(), "{name}");
        assert!(
            hil.rig.min_clearance() > 0.1,
            "{name}: {}",
            hil.rig.min_clearance()
        );
        assert!(
            (target - hil.rig.true_pose().position()).norm() < 0.11,
            "{name}"
        );
        assert!(!hil.energised(), "{name}");
        times.push(hil.rig.time());
    }
    // The four runs are rotations of each other: a sign error anywhere in the turret, the
    // wheels or the odometry would break the symmetry.
    for t in &times {
        assert!((t - times[0]).abs() < 0.01, "{times:?}");
    }
}

/// Run `hil` to `t_stall`, hold the loop's thread up for 50 ms, and take the next tick:
/// the wheel steps of that tick (left, right).
fn stall_mid_run(hil: &mut Hil, t_stall: f64) -> (u64, u64) {
    while hil.rig.time() < t_stall {
        assert_eq!(hil.robot.step().unwrap(), Status::Running);
    }
    assert!(hil.robot.last_command().v > 0.0, "driving when it stalls");
    hil.rig.stall(0.05);
    let before = [MotorId::Left, MotorId::Right].map(|m| hil.rig.motor(m).steps);
    let _ = hil.robot.step().unwrap();
    let after = [MotorId::Left, MotorId::Right].map(|m| hil.rig.motor(m).steps);
    (after[0] - before[0], after[1] - before[1])
}

fn odometry_error(hil: &Hil) -> f64 {
    (hil.robot.drive().pose().position() - hil.rig.true_pose().position()).norm()
}

#[test]
fn a_50_ms_stall_mid_run_halts_without_a_step_burst() {
    // paper-fig2b and the four quadrants, with the real busy NACK and bus time: a tick
    // 50 ms late (the default bound is 20 ms) halts the robot before the drive is handed
    // the time; the odometry still is the truth.
    for name in [
        "paper-fig2b",
        "quadrant-ne",
        "quadrant-nw",
        "quadrant-sw",
        "quadrant-se",
    ] {
        let mut c = scenario_config();
        let (rc, target) = scenario_rig(name, &mut c);
        let mut hil = Hil::with_rig(&c, rc, target);
        let (left, right) = stall_mid_run(&mut hil, 12.0);
        assert_eq!((left, right), (0, 0), "{name}: steps after the stall");
        let Status::Stopped(StopReason::LoopStalled { late, .. }) = hil.robot.status() else {
            panic!("{name}: {:?}", hil.robot.status());
        };
        assert!((late - 0.05).abs() < 1e-3, "{name}: {late}");
        assert!(
            odometry_error(&hil) < 0.01,
            "{name}: {}",
            odometry_error(&hil)
        );
        assert!(!hil.energised(), "{name}");
        assert!(
            hil.lines().last().unwrap().contains("loop stalled"),
            "{name}: {:#?}",
            hil.lines()
        );
    }
}

#[test]
fn with_a_lax_stall_bound_the_robot_carries_on_without_a_step_burst() {
    // loop.max_tick_lateness = 0.1 s: the 50 ms stall is tolerated; the drive gets two
    // ticks' time (at most two steps a wheel), the missed steps are dropped, and the run
    // reaches its target with the odometry on the truth.
    for name in [
        "paper-fig2b",
        "quadrant-ne",
        "quadrant-nw",
        "quadrant-sw",
        "quadrant-se",
    ] {
        let mut c = scenario_config();
        c.looping.max_tick_lateness = 0.1;
        let (rc, target) = scenario_rig(name, &mut c);
        let mut hil = Hil::with_rig(&c, rc, target);
        let (left, right) = stall_mid_run(&mut hil, 12.0);
        assert!(
            left <= 2 && right <= 2,
            "{name}: burst of {left}, {right} steps"
        );
        assert_eq!(
            hil.run(120.0),
            Status::Stopped(StopReason::Arrived),
            "{name}: {:#?}",
            hil.lines()
        );
        assert!(hil.rig.collision().is_none(), "{name}");
        assert!(
            odometry_error(&hil) < 0.01,
            "{name}: {}",
            odometry_error(&hil)
        );
        assert!(
            (target - hil.rig.true_pose().position()).norm() < 0.11,
            "{name}"
        );
    }
}

#[test]
fn the_turret_coils_are_off_while_the_sensor_ranges() {
    // turret.hold = false (the example): released when a ranging starts, energised by the
    // next move.
    let mut c = scenario_config();
    let (rc, target) = scenario_rig("paper-fig2b", &mut c);
    let mut hil = Hil::with_rig(&c, rc, target);
    let (mut ranging, mut held, mut moving) = (0, 0, 0);
    while hil.rig.time() < 8.0 {
        let _ = hil.robot.step().unwrap();
        let turret = hil.rig.motor(MotorId::Turret);
        if hil.rig.sensor().busy {
            ranging += 1;
            held += usize::from(turret.energised);
        } else if turret.energised {
            moving += 1;
        }
    }
    assert!(ranging > 100 && moving > 1000, "{ranging} {moving}");
    assert_eq!(held, 0, "coils on while ranging");
    // With turret.hold the coils stay on.
    let mut c = scenario_config();
    c.turret.hold = true;
    let (rc, target) = scenario_rig("paper-fig2b", &mut c);
    let mut hil = Hil::with_rig(&c, rc, target);
    let _ = hil.run(3.0);
    while !hil.rig.sensor().busy {
        let _ = hil.robot.step().unwrap();
    }
    assert!(hil.rig.motor(MotorId::Turret).energised);
}
