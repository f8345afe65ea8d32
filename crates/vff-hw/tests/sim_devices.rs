//! The emulated hardware on its own, through the real drivers and raw bus transactions:
//! the SRF-08's registers and timing, the steppers' decoding, the true pose, the clock.
// The robot, its configuration and the emulation need the `std` feature (default).
#![cfg(feature = "std")]

use core::f64::consts::{PI, TAU};

use embedded_hal::digital::OutputPin;
use embedded_hal::i2c::{Error as _, ErrorKind, I2c};
use vff_core::math::Pose2;
use vff_core::sonar::SonarModel;
use vff_core::world::{Obstacle, Shape, World};
use vff_core::{ParamError, Vec2};
use vff_hw::robot::Clock;
use vff_hw::sim::{
    BusEmulation, BusyBehaviour, Faults, MotorDriver, MotorId, MotorSpec, NackReport, PinRole,
    RigConfig, SimRig, Srf08Emulation,
};
use vff_hw::srf08::{Address, Distance, Srf08, Unit};
use vff_hw::stepper::{Direction, Microstep, ModeTable, Sequence, StepDir, Stepper, Uln2003};

/// Power-up ranging time of the emulation: 1 ms + 2 x 11.008 m / 343 m/s.
const FULL_RANGING: f64 = 1e-3 + 2.0 * 11.008 / 343.0;

fn wall(x: f64) -> Obstacle {
    Obstacle::fixed(Shape::segment(Vec2::new(x, -20.0), Vec2::new(x, 20.0)).unwrap())
}

fn unipolar(sequence: Sequence) -> MotorSpec {
    MotorSpec {
        driver: MotorDriver::Unipolar { sequence },
        full_steps_per_turn: 2048.0,
        reversed: false,
    }
}

fn step_dir() -> MotorSpec {
    MotorSpec {
        driver: MotorDriver::StepDir {
            table: ModeTable::A4988,
            enable: true,
            sleep: false,
            mode_pins: true,
        },
        full_steps_per_turn: 200.0,
        reversed: false,
    }
}

fn rig_with(obstacles: Vec<Obstacle>, sonar: SonarModel) -> SimRig {
    SimRig::new(RigConfig {
        world: World::new(obstacles).unwrap(),
        start: Pose2::new(0.0, 0.0, 0.0),
        robot_radius: 0.1,
        wheel_radius: 0.04,
        track_width: 0.16,
        turret: unipolar(Sequence::Half),
        left: step_dir(),
        right: step_dir(),
        srf08: Srf08Emulation {
            sonar,
            // These tests read the registers while the part ranges; see
            // `a_busy_sensor_nacks_its_address_as_linux_reports_it` for the default.
            busy: BusyBehaviour::AllOnes,
            ..Srf08Emulation::default()
        },
        // Register-level tests: no bus time, so the ranging times read exactly, and NACKs
        // decoded as such.
        bus: BusEmulation {
            clock_hz: 0.0,
            nack: NackReport::NoAcknowledge,
        },
        faults: Faults::default(),
    })
    .unwrap()
}

fn rig(obstacles: Vec<Obstacle>) -> SimRig {
    // A single ray on the acoustic axis: ranges easy to check by hand.
    rig_with(
        obstacles,
        SonarModel {
            rays: 1,
            ..SonarModel::default()
        },
    )
}

fn sonar(rig: &SimRig) -> Srf08<vff_hw::sim::SimI2c> {
    Srf08::new(rig.i2c(), Address::new(0x70).unwrap())
}

fn wait(rig: &SimRig, dt: f64) {
    let mut c = rig.clock();
    let t = c.now() + dt;
    c.sleep_until(t);
}

#[test]
fn a_ranging_takes_its_time_and_reads_busy_meanwhile() {
    let rig = rig(vec![wall(1.234)]);
    let mut s = sonar(&rig);
    s.start_ranging(Unit::Centimetres).unwrap();
    assert!(!s.is_ready().unwrap());
    assert!(matches!(s.read_range(), Err(vff_hw::srf08::Error::Busy)));
    wait(&rig, FULL_RANGING - 1e-4);
    assert!(!s.is_ready().unwrap());
    wait(&rig, 2e-4);
    assert!(s.is_ready().unwrap());
    assert_eq!(s.read_range().unwrap(), Some(Distance::Centimetres(123)));
    assert_eq!(rig.sensor().rangings, 1);
}

#[test]
fn every_unit_is_reported() {
    let rig = rig(vec![wall(1.234)]);
    let mut s = sonar(&rig);
    for (unit, expected) in [
        (Unit::Inches, Distance::Inches(48)), // 1.234 / 0.0254 = 48.58
        (Unit::Microseconds, Distance::Microseconds(7195)), // 2 x 1.234 / 343 s
        (Unit::Centimetres, Distance::Centimetres(123)),
    ] {
        s.start_ranging(unit).unwrap();
        wait(&rig, FULL_RANGING);
        assert_eq!(s.read_range().unwrap(), Some(expected));
    }
}

#[test]
fn the_range_register_limits_range_and_ranging_time() {
    let rig = rig(vec![wall(1.234)]);
    let mut s = sonar(&rig);
    let max = s.set_max_range(1.0).unwrap(); // register 23: 1.032 m
    assert!((max - 1.032).abs() < 1e-12);
    assert_eq!(rig.sensor().range, 23);
    s.start_ranging(Unit::Centimetres).unwrap();
    let t = 1e-3 + 2.0 * 1.032 / 343.0;
    wait(&rig, t - 1e-4);
    assert!(!s.is_ready().unwrap());
    wait(&rig, 2e-4);
    assert!(s.is_ready().unwrap());
    assert_eq!(
        s.read_range().unwrap(),
        None,
        "the wall is beyond the range"
    );
}

#[test]
fn a_low_gain_does_not_hear_far_echoes() {
    // Gain register 0 (analogue gain 94) reaches 11.008 m x sqrt(94 / 1025) = 3.33 m.
    let rig = rig(vec![wall(4.0)]);
    let mut s = sonar(&rig);
    s.set_max_gain(0).unwrap();
    assert_eq!(rig.sensor().gain, 0);
    s.start_ranging(Unit::Centimetres).unwrap();
    wait(&rig, FULL_RANGING);
    assert_eq!(s.read_range().unwrap(), None);
    s.set_max_gain(31).unwrap();
    s.start_ranging(Unit::Centimetres).unwrap();
    wait(&rig, FULL_RANGING);
    assert_eq!(s.read_range().unwrap(), Some(Distance::Centimetres(400)));
}

#[test]
fn the_address_change_sequence_moves_the_sensor() {
    let rig = rig(vec![wall(2.0)]);
    let mut s = sonar(&rig);
    s.change_address(Address::new(0x72).unwrap()).unwrap();
    assert_eq!(rig.sensor().address, 0x72);
    let mut bus = rig.i2c();
    let mut b = [0u8; 1];
    let old = bus.write_read(0x70, &[0], &mut b).unwrap_err();
    assert!(matches!(old.0, ErrorKind::NoAcknowledge(_)));
    assert_eq!(s.software_revision().unwrap(), 11);
    // A broken sequence changes nothing: 0xA0, 0xAA, then a ranging command.
    bus.write(0x72, &[0, 0xA0]).unwrap();
    bus.write(0x72, &[0, 0xAA]).unwrap();
    bus.write(0x72, &[0, 0x51]).unwrap();
    wait(&rig, FULL_RANGING);
    bus.write(0x72, &[0, 0xE6]).unwrap();
    assert_eq!(rig.sensor().address, 0x72);
}

#[test]
fn light_and_revision_read_back() {
    let rig = rig(vec![]);
    let mut s = sonar(&rig);
    assert_eq!(s.software_revision().unwrap(), 11);
    assert_eq!(s.read_light().unwrap(), 128);
}

#[test]
fn far_echoes_follow_the_first() {
    // A post straight ahead and a wall behind it, both inside the 55 degree beam.
    let post = Obstacle::fixed(Shape::circle(Vec2::new(0.8, 0.0), 0.05).unwrap());
    let rig = rig_with(vec![post, wall(2.0)], SonarModel::default());
    let mut s = sonar(&rig);
    s.start_ranging(Unit::Centimetres).unwrap();
    wait(&rig, FULL_RANGING);
    let echoes = s.read_echoes().unwrap();
    // The post (3.6 degrees wide each side of the axis at 0.8 m) shadows the wall's nearest
    // point; the nearest sub-ray that passes it (3.93 degrees off the axis, one of 15 over
    // 55 degrees) meets the wall at 2 / cos 3.93 = 2.005 m.
    assert_eq!(echoes.raw(), &[75, 200], "{echoes:?}");
}

#[test]
fn ann_mode_fills_the_bin_of_the_echo() {
    let rig = rig(vec![wall(1.234)]);
    let mut s = sonar(&rig);
    s.start_ann(Unit::Centimetres).unwrap();
    wait(&rig, FULL_RANGING);
    assert_eq!(s.read_range().unwrap(), Some(Distance::Centimetres(123)));
    let bins = s.read_ann().unwrap();
    // 7195 us / 2048 us per bin: bin 3.
    for (i, &b) in bins.bins().iter().enumerate() {
        assert_eq!(b > 0, i == 3, "bin {i} = {b}");
    }
}

#[test]
fn a_sensor_that_nacks_while_busy_is_busy_to_the_driver() {
    let rig = SimRig::new(RigConfig {
        srf08: Srf08Emulation {
            busy: BusyBehaviour::Nack,
            ..Srf08Emulation::default()
        },
        bus: BusEmulation {
            clock_hz: 0.0,
            nack: NackReport::NoAcknowledge,
        },
        ..rig_config_of(&rig(vec![wall(1.0)]))
    })
    .unwrap();
    let mut s = sonar(&rig);
    s.start_ranging(Unit::Centimetres).unwrap();
    assert!(!s.is_ready().unwrap(), "a NACK means busy");
    wait(&rig, FULL_RANGING);
    assert!(s.is_ready().unwrap());
}

fn rig_config_of(_: &SimRig) -> RigConfig {
    RigConfig {
        world: World::new(vec![wall(1.0)]).unwrap(),
        start: Pose2::default(),
        robot_radius: 0.1,
        wheel_radius: 0.04,
        track_width: 0.16,
        turret: unipolar(Sequence::Half),
        left: step_dir(),
        right: step_dir(),
        srf08: Srf08Emulation::default(),
        bus: BusEmulation::default(),
        faults: Faults::default(),
    }
}

#[test]
fn raw_register_writes_auto_increment_and_general_call_ranges() {
    let rig = rig(vec![wall(1.0)]);
    let mut bus = rig.i2c();
    bus.write(0x70, &[1, 10, 50]).unwrap();
    assert_eq!((rig.sensor().gain, rig.sensor().range), (10, 50));
    bus.write(0x00, &[0, 0x51]).unwrap();
    assert!(rig.sensor().busy);
    let mut b = [0u8; 2];
    bus.write_read(0x70, &[0], &mut b).unwrap();
    assert_eq!(b, [0xFF, 0xFF], "reads 0xFF while ranging");
    wait(&rig, FULL_RANGING);
    // A read without a register write continues from the pointer (here: register 0).
    bus.write(0x70, &[2]).unwrap();
    bus.read(0x70, &mut b).unwrap();
    assert_eq!(u16::from_be_bytes(b), 100);
}

#[test]
fn the_echo_follows_the_true_turret_bearing() {
    // A wall 0.7 m to the left (+y) only.
    let left_wall =
        Obstacle::fixed(Shape::segment(Vec2::new(-5.0, 0.7), Vec2::new(5.0, 0.7)).unwrap());
    let rig = rig(vec![left_wall]);
    let mut s = sonar(&rig);
    s.start_ranging(Unit::Centimetres).unwrap();
    wait(&rig, FULL_RANGING);
    assert_eq!(s.read_range().unwrap(), None);
    let mut turret = Uln2003::new(rig.coil_pins(MotorId::Turret), Sequence::Half);
    for _ in 0..1024 {
        turret.step(Direction::Forward).unwrap();
    }
    assert!((rig.turret_angle() - PI / 2.0).abs() < 1e-12);
    s.start_ranging(Unit::Centimetres).unwrap();
    wait(&rig, FULL_RANGING);
    assert_eq!(s.read_range().unwrap(), Some(Distance::Centimetres(70)));
}

#[test]
fn unipolar_sequences_decode_to_the_same_turn() {
    for (sequence, steps) in [
        (Sequence::Half, 4096),
        (Sequence::Full, 2048),
        (Sequence::Wave, 2048),
    ] {
        let rig = SimRig::new(RigConfig {
            turret: unipolar(sequence),
            ..rig_config_of(&rig(vec![]))
        })
        .unwrap();
        let mut m = Uln2003::new(rig.coil_pins(MotorId::Turret), sequence);
        for _ in 0..steps {
            m.step(Direction::Forward).unwrap();
        }
        let s = rig.motor(MotorId::Turret);
        assert!((s.angle - TAU).abs() < 1e-12, "{sequence:?}: {s:?}");
        assert_eq!(s.invalid_patterns, 0, "{sequence:?}");
        for _ in 0..steps / 4 {
            m.step(Direction::Reverse).unwrap();
        }
        assert!((rig.motor(MotorId::Turret).angle - 0.75 * TAU).abs() < 1e-12);
        assert!(rig.motor(MotorId::Turret).energised);
        m.release().unwrap();
        assert!(!rig.motor(MotorId::Turret).energised);
        // After a release the sequence goes on where it stopped.
        m.step(Direction::Forward).unwrap();
        let expected = 0.75 * TAU + TAU / steps as f64;
        assert!(
            (rig.motor(MotorId::Turret).angle - expected).abs() < 1e-12,
            "{sequence:?}"
        );
    }
}

#[test]
fn step_dir_decodes_microsteps_and_ignores_a_disabled_driver() {
    let rig = rig(vec![]);
    let (step, dir, enable, mode) = rig.step_dir_pins(MotorId::Left);
    let mut d = StepDir::new(step, dir, rig.delay(), vff_hw::stepper::DriverTiming::A4988)
        .with_enable(enable)
        .with_mode_pins(mode, ModeTable::A4988);
    d.set_microstep(Microstep::Eighth).unwrap();
    assert!(!rig.motor(MotorId::Left).energised, "ENABLE starts high");
    let t0 = rig.time();
    for _ in 0..1600 {
        d.step(Direction::Forward).unwrap();
    }
    let m = rig.motor(MotorId::Left);
    assert!((m.angle - TAU).abs() < 1e-12, "{m:?}");
    assert!(m.energised);
    // The pulses took simulated time: 2 us a step, 200 ns setup; no wake-up wait, since
    // no SLEEP pin is wired (the chip is awake, ENABLE takes effect at once).
    let dt = rig.time() - t0;
    assert!((dt - (1600.0 * 2e-6 + 200e-9)).abs() < 1e-9, "{dt}");
    // The wheel rolled one turn: 2 pi r = 0.2513 m; the robot pivots about the right wheel.
    d.disable().unwrap();
    assert!(!rig.motor(MotorId::Left).energised);
    let (mut step, _, _, _) = rig.step_dir_pins(MotorId::Left);
    step.set_high().unwrap();
    step.set_low().unwrap();
    assert_eq!(rig.motor(MotorId::Left).ignored_pulses, 1);
    assert!((rig.motor(MotorId::Left).angle - TAU).abs() < 1e-12);
}

#[test]
fn the_true_pose_integrates_the_wheel_steps() {
    let rig = rig(vec![]);
    let wheel = |id| {
        let (s, d, e, m) = rig.step_dir_pins(id);
        let mut w = StepDir::new(s, d, rig.delay(), vff_hw::stepper::DriverTiming::A4988)
            .with_enable(e)
            .with_mode_pins(m, ModeTable::A4988);
        w.set_microstep(Microstep::Eighth).unwrap();
        w
    };
    let (mut l, mut r) = (wheel(MotorId::Left), wheel(MotorId::Right));
    for _ in 0..1600 {
        l.step(Direction::Forward).unwrap();
        r.step(Direction::Forward).unwrap();
    }
    let p = rig.true_pose();
    let turn = TAU * 0.04;
    // Alternate single-wheel steps: each pair advances one step at half a step's heading
    // change, so the robot creeps sideways by ds^2 / 2b a pair (0.12 mm over the turn).
    let ds = turn / 1600.0;
    let creep = 1600.0 * ds * ds / (2.0 * 0.16);
    assert!((p.x - turn).abs() < 1e-7, "{p:?}");
    assert!(
        (p.y + creep).abs() < 1e-10 && p.theta.abs() < 1e-12,
        "{p:?}"
    );
    // Spin: half a turn, 0.04 pi m, each way: the heading turns 2 x 0.04 pi / 0.16 = pi / 2.
    for _ in 0..800 {
        l.step(Direction::Reverse).unwrap();
        r.step(Direction::Forward).unwrap();
    }
    let q = rig.true_pose();
    assert!((q.theta - PI / 2.0).abs() < 1e-3, "{q:?}");
    assert!((q.position() - p.position()).norm() < 1e-3, "{q:?}");
}

#[test]
fn missed_steps_leave_the_rotor_behind_the_driver() {
    let rig = rig(vec![]);
    rig.set_faults(Faults {
        missed_step_every: [10, 0, 0],
        ..Faults::default()
    })
    .unwrap();
    let mut m = Uln2003::new(rig.coil_pins(MotorId::Turret), Sequence::Half);
    for _ in 0..100 {
        m.step(Direction::Forward).unwrap();
    }
    let s = rig.motor(MotorId::Turret);
    // A half step changes one coil: 100 decoded steps, every 10th missed by the rotor.
    assert_eq!((s.commanded, s.missed, s.position), (100, 10, 90));
    assert_eq!(m.position(), 100, "the driver does not know");
}

#[test]
fn the_clock_jumps_forward_only_and_delays_advance_it() {
    let rig = rig(vec![]);
    let mut c = rig.clock();
    c.sleep_until(1.5);
    assert_eq!(c.now(), 1.5);
    c.sleep_until(1.0);
    assert_eq!(c.now(), 1.5);
    let mut d = rig.delay();
    embedded_hal::delay::DelayNs::delay_us(&mut d, 250);
    assert!((rig.time() - 1.50025).abs() < 1e-12);
}

#[test]
fn driving_into_an_obstacle_is_a_collision_and_stops_the_robot_there() {
    let rig = rig(vec![wall(0.3)]);
    rig.set_trace(Some(0.0));
    let (s, d, e, m) = rig.step_dir_pins(MotorId::Left);
    let (s2, d2, e2, m2) = rig.step_dir_pins(MotorId::Right);
    let mut l = StepDir::new(s, d, rig.delay(), vff_hw::stepper::DriverTiming::A4988)
        .with_enable(e)
        .with_mode_pins(m, ModeTable::A4988);
    let mut r = StepDir::new(s2, d2, rig.delay(), vff_hw::stepper::DriverTiming::A4988)
        .with_enable(e2)
        .with_mode_pins(m2, ModeTable::A4988);
    let mut clock = rig.clock();
    for k in 0..200 {
        l.step(Direction::Forward).unwrap();
        r.step(Direction::Forward).unwrap();
        clock.sleep_until(0.01 * f64::from(k + 1));
    }
    let c = rig.collision().expect("hit the wall");
    // Full steps of 1.26 mm: the disc (radius 0.1) touches the wall at x = 0.2.
    assert!((c.position.x - 0.2).abs() < 2e-3, "{c:?}");
    assert!(
        (rig.true_pose().x - c.position.x).abs() < 2e-3,
        "the robot stays at the wall"
    );
    assert!(rig.min_clearance() <= 0.0);
    assert!(!rig.trace().is_empty());
}

#[test]
fn injected_bus_faults_reach_the_driver() {
    let rig = rig(vec![wall(1.0)]);
    let mut s = sonar(&rig);
    rig.set_faults(Faults {
        bus_error_probability: 1.0,
        ..Faults::default()
    })
    .unwrap();
    let e = s.start_ranging(Unit::Centimetres).unwrap_err();
    assert_eq!(
        e,
        vff_hw::srf08::Error::I2c(vff_hw::sim::SimI2cError(ErrorKind::Bus))
    );
    rig.set_faults(Faults {
        stuck_busy: true,
        ..Faults::default()
    })
    .unwrap();
    s.start_ranging(Unit::Centimetres).unwrap();
    wait(&rig, 1.0);
    assert!(!s.is_ready().unwrap(), "never finishes");
}

#[test]
fn invalid_rig_and_fault_settings_are_named() {
    let bad = Faults {
        nack_probability: 1.5,
        ..Faults::default()
    };
    let e: ParamError = bad.validate().unwrap_err();
    assert_eq!((e.name, e.value), ("faults.nack_probability", 1.5));
    let e = SimRig::new(RigConfig {
        wheel_radius: 0.0,
        ..rig_config_of(&rig(vec![]))
    })
    .unwrap_err();
    assert_eq!(e.name, "sim.wheel_radius");
    let e = SimRig::new(RigConfig {
        srf08: Srf08Emulation {
            address: 0x20,
            ..Srf08Emulation::default()
        },
        ..rig_config_of(&rig(vec![]))
    })
    .unwrap_err();
    assert_eq!(e.name, "sim.srf08.address");
    let e = SimRig::new(RigConfig {
        turret: MotorSpec {
            full_steps_per_turn: f64::NAN,
            ..unipolar(Sequence::Half)
        },
        ..rig_config_of(&rig(vec![]))
    })
    .unwrap_err();
    assert_eq!(e.name, "sim.turret.full_steps_per_turn");
    let _ = PinRole::Step;
}

#[test]
fn a_busy_sensor_nacks_its_address_as_linux_reports_it() {
    // The default emulation is the real part on a Raspberry Pi: no acknowledge while it
    // ranges, reported as i2c-bcm2835's EREMOTEIO reaches embedded-hal (ErrorKind::Other).
    let mut rc = rig_config_of(&rig(vec![wall(1.0)]));
    rc.bus.clock_hz = 0.0;
    assert_eq!(rc.srf08.busy, BusyBehaviour::Nack);
    assert_eq!(rc.bus.nack, NackReport::Other);
    let rig = SimRig::new(rc).unwrap();
    let mut bus = rig.i2c();
    bus.write(0x70, &[0, 0x51]).unwrap();
    let mut b = [0u8; 1];
    assert_eq!(
        bus.write_read(0x70, &[0], &mut b).map_err(|e| e.kind()),
        Err(ErrorKind::Other)
    );
    wait(&rig, FULL_RANGING);
    bus.write_read(0x70, &[0], &mut b).unwrap();
    assert_eq!(b, [11], "the revision once it is done");
}

#[test]
fn bus_transactions_take_their_bits_at_the_bus_clock() {
    // 100 kHz: a register poll (address + register, repeated start, address + 1 byte) is
    // 1 + 18 + 1 + 18 + 1 = 39 bit times, 0.39 ms; the two-byte echo read 48, 0.48 ms:
    // 0.87 ms of the 1 ms tick when both run in one. A NACKed address is 11 bits.
    assert_eq!(vff_hw::sim::i2c_bits(&[1, 1], true), 39);
    assert_eq!(vff_hw::sim::i2c_bits(&[1, 2], true), 48);
    assert_eq!(vff_hw::sim::i2c_bits(&[1, 1], false), 11);
    let mut rc = rig_config_of(&rig(vec![wall(1.0)]));
    rc.srf08.busy = BusyBehaviour::Nack;
    let rig = SimRig::new(rc).unwrap();
    let mut s = sonar(&rig);
    let t0 = rig.time();
    s.start_ranging(Unit::Centimetres).unwrap(); // 1 + 27 + 1 bits
    assert!(
        (rig.time() - t0 - 29e-5).abs() < 1e-12,
        "{}",
        rig.time() - t0
    );
    let t1 = rig.time();
    assert!(s.is_ready().is_err(), "busy: NACK");
    assert!((rig.time() - t1 - 11e-5).abs() < 1e-12);
    wait(&rig, FULL_RANGING);
    let t2 = rig.time();
    assert!(s.is_ready().unwrap());
    let _ = s.read_range().unwrap();
    assert!(
        (rig.time() - t2 - 87e-5).abs() < 1e-12,
        "{}",
        rig.time() - t2
    );
    assert!((rig.bus_time() - (29e-5 + 11e-5 + 87e-5)).abs() < 1e-12);
}

#[test]
fn a_step_dir_chip_with_a_sleep_pin_ignores_steps_until_it_has_woken() {
    let mut rc = rig_config_of(&rig(vec![]));
    rc.left = MotorSpec {
        driver: MotorDriver::StepDir {
            table: ModeTable::A4988,
            enable: true,
            sleep: true,
            mode_pins: false,
        },
        full_steps_per_turn: 200.0,
        reversed: false,
    };
    let rig = SimRig::new(rc).unwrap();
    let pin = |role| rig.pin(MotorId::Left, role);
    // Enabled but asleep: no step.
    let (mut step, mut sleep, mut enable) = (
        pin(PinRole::Step),
        pin(PinRole::Sleep),
        pin(PinRole::Enable),
    );
    enable.set_low().unwrap();
    assert!(!rig.motor(MotorId::Left).energised, "SLEEP starts low");
    // Woken, but stepped before the A4988's 1 ms: the pulse is lost.
    sleep.set_high().unwrap();
    wait(&rig, 0.9e-3);
    step.set_high().unwrap();
    step.set_low().unwrap();
    assert_eq!(rig.motor(MotorId::Left).ignored_pulses, 1);
    assert_eq!(rig.motor(MotorId::Left).steps, 0);
    // After the wake time it steps.
    wait(&rig, 0.2e-3);
    step.set_high().unwrap();
    step.set_low().unwrap();
    assert_eq!(rig.motor(MotorId::Left).steps, 1);
    // The driver waits the wake time after SLEEP by itself: every step counts, again after
    // a release (asleep) and the next step's wake-up.
    let mut d = StepDir::new(
        pin(PinRole::Step),
        pin(PinRole::Dir),
        rig.delay(),
        vff_hw::stepper::DriverTiming::A4988,
    )
    .with_enable(pin(PinRole::Enable))
    .with_sleep(pin(PinRole::Sleep));
    d.disable().unwrap();
    for round in 0..3 {
        let t0 = rig.time();
        for _ in 0..10 {
            d.step(Direction::Forward).unwrap();
        }
        assert!(
            rig.time() - t0 >= 1e-3,
            "round {round}: woke without waiting"
        );
        d.disable().unwrap();
        assert!(!rig.motor(MotorId::Left).energised);
    }
    let m = rig.motor(MotorId::Left);
    assert_eq!((m.steps, m.ignored_pulses), (31, 1), "{m:?}");
}

#[test]
fn following_the_wall_clock_the_emulation_waits_in_real_time() {
    use core::time::Duration;
    use embedded_hal::delay::DelayNs as _;
    use std::time::Instant;
    let rig = rig(vec![]);
    wait(&rig, 1.0);
    rig.follow_wall_clock();
    let mut c = rig.clock();
    let t0 = c.now();
    assert!(t0 >= 1.0, "it goes on from where it was: {t0}");
    // A sleep is a real one (lower bounds only: a busy machine only makes it longer).
    let w0 = Instant::now();
    c.sleep_until(t0 + 0.005);
    assert!(w0.elapsed() >= Duration::from_millis(5));
    assert!(c.now() >= t0 + 0.005);
    // So are a pulse delay and a bus transfer (0.29 ms for a ranging command at 100 kHz
    // on the default bus; this rig has no bus time).
    let w1 = Instant::now();
    rig.delay().delay_us(300);
    assert!(w1.elapsed() >= Duration::from_micros(300));
    // Time read later has caught up with the wall.
    let t2 = c.now();
    std::thread::sleep(Duration::from_millis(2));
    assert!(c.now() - t2 >= 0.002);
}
