//! The Linux backends (feature `linux`) without hardware: errors that name the device, the
//! IIO sensor wired into the robot build, the pulse delay.
#![cfg(feature = "linux")]

use core::time::Duration;
use std::time::Instant;

use embedded_hal::delay::DelayNs;
use vff_core::Vec2;
use vff_hw::config::{Config, SensorBackend};
use vff_hw::linux::{GpioChip, I2cBus, LinuxBuildError, LinuxError, SpinDelay, build_robot};

#[test]
fn a_missing_i2c_bus_is_named() {
    let e = I2cBus::open("/nonexistent/i2c-9").unwrap_err();
    assert!(matches!(e, LinuxError::OpenI2c { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/i2c-9"), "{e}");
}

#[test]
fn a_gpio_chip_that_is_not_one_is_named() {
    let e = GpioChip::open("/nonexistent/gpiochip9").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/gpiochip9"), "{e}");
    // A regular file opens but is no chip: the chip-info ioctl fails.
    let f = tempfile::NamedTempFile::new().unwrap();
    let e = GpioChip::open(f.path()).unwrap_err();
    assert!(matches!(e, LinuxError::OpenChip { .. }), "{e}");
    assert!(
        e.to_string().contains(&f.path().display().to_string()),
        "{e}"
    );
}

#[test]
fn building_on_a_missing_bus_names_it() {
    let mut c = Config::default();
    c.srf08.bus = "/nonexistent/i2c-3".to_owned();
    let e = build_robot(&c, Vec2::new(1.0, 0.0)).unwrap_err();
    assert!(matches!(e, LinuxBuildError::Device(_)), "{e}");
    assert!(e.to_string().contains("/nonexistent/i2c-3"), "{e}");
}

#[test]
fn the_iio_backend_is_set_up_before_the_gpio_chip_is_opened() {
    let dir = tempfile::tempdir().unwrap();
    for (file, text) in [
        ("name", "srf08\n"),
        ("in_distance_raw", "0\n"),
        ("in_distance_scale", "0.010000\n"),
        ("sensor_max_range", "11.008\n"),
        ("sensor_sensitivity", "94\n"),
    ] {
        std::fs::write(dir.path().join(file), text).unwrap();
    }
    let mut c = Config::default();
    c.srf08.backend = SensorBackend::Iio;
    c.srf08.iio_device = dir.path().display().to_string();
    c.srf08.bus = "/nonexistent/i2c-3".to_owned(); // unused by the IIO backend
    c.gpio_chip = "/nonexistent/gpiochip4".to_owned();
    let e = build_robot(&c, Vec2::new(1.0, 0.0)).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/gpiochip4"), "{e}");
    // The configured 6 m and gain register 31 reached the driver's files.
    let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
    assert_eq!(read("sensor_max_range"), "6.020\n");
    assert_eq!(read("sensor_sensitivity"), "1025\n");
}

#[test]
fn the_pulse_delay_is_short_and_not_shorter() {
    let mut d = SpinDelay;
    let mut each: Vec<Duration> = (0..101)
        .map(|_| {
            let t = Instant::now();
            d.delay_ns(2_000);
            t.elapsed()
        })
        .collect();
    each.sort();
    assert!(each[0] >= Duration::from_micros(2), "{:?}", each[0]);
    // Spinning, not sleeping: a 2 us sleep takes 50 us or more (the timer slack). The
    // median is immune to the odd preemption on a busy machine.
    assert!(each[50] < Duration::from_micros(30), "{:?}", each[50]);
}
