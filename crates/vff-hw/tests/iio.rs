//! The kernel IIO backend against a fake sysfs tree in a temporary directory.
// The robot, its configuration and the emulation need the `std` feature (default).
#![cfg(feature = "std")]

use core::time::Duration;
use std::path::Path;
use std::time::Instant;

use vff_hw::iio::{IioError, IioSrf08, SENSITIVITY_VALUES};
use vff_hw::robot::{RangePoll, RangeSensor};

/// A device directory with the driver's files: `raw` in `in_distance_raw`, scale 0.01.
fn device(raw: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::write(p.join("name"), "srf08\n").unwrap();
    std::fs::write(p.join("in_distance_raw"), raw).unwrap();
    std::fs::write(p.join("in_distance_scale"), "0.010000\n").unwrap();
    std::fs::write(p.join("sensor_max_range"), "6.020\n").unwrap();
    std::fs::write(p.join("sensor_sensitivity"), "1025\n").unwrap();
    dir
}

/// Start one ranging and poll until it is done (at most 2 s).
fn range(sensor: &mut IioSrf08) -> Result<Option<f64>, IioError> {
    sensor.start()?;
    let t0 = Instant::now();
    loop {
        match sensor.poll()? {
            RangePoll::Done(r) => return Ok(r),
            RangePoll::Busy => {
                assert!(t0.elapsed() < Duration::from_secs(2), "no answer");
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}

fn contents(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap()
}

#[test]
fn a_ranging_reads_centimetres_as_metres() {
    let dir = device("123\n");
    let mut s = IioSrf08::open(dir.path()).unwrap();
    assert_eq!(s.scale(), 0.01);
    let r = range(&mut s).unwrap().unwrap();
    assert!((r - 1.23).abs() < 1e-12, "{r}");
    assert_eq!(s.range_limit(), 6.02);
}

#[test]
fn the_scale_file_sets_the_unit() {
    let dir = device("1234\n");
    std::fs::write(dir.path().join("in_distance_scale"), "0.001\n").unwrap();
    let mut s = IioSrf08::open(dir.path()).unwrap();
    let r = range(&mut s).unwrap().unwrap();
    assert!((r - 1.234).abs() < 1e-12, "{r}");
}

#[test]
fn zero_is_no_echo() {
    let dir = device("0\n");
    let mut s = IioSrf08::open(dir.path()).unwrap();
    assert_eq!(range(&mut s).unwrap(), None);
    assert_eq!(s.range_blocking().unwrap(), None);
}

#[test]
fn the_max_range_is_written_in_metres_on_the_43_mm_grid() {
    let dir = device("50\n");
    let mut s = IioSrf08::open(dir.path()).unwrap();
    // 3 m -> register 69 -> 70 * 43 mm = 3.010 m.
    let set = s.set_max_range(3.0).unwrap();
    assert_eq!(contents(dir.path(), "sensor_max_range"), "3.010\n");
    assert!((set - 3.01).abs() < 1e-12);
    assert_eq!(s.range_limit(), 3.01);
    // The driver's wait: 1 ms + 3010 / 172 ms.
    assert!((s.nominal_ranging_time() - (1.0 + 3010.0 / 172.0) * 1e-3).abs() < 1e-12);
    let e = s.set_max_range(20.0).unwrap_err();
    assert!(matches!(e, IioError::Value { .. }), "{e}");
    assert_eq!(contents(dir.path(), "sensor_max_range"), "3.010\n");
}

#[test]
fn the_sensitivity_is_the_gain_value_not_the_register() {
    let dir = device("50\n");
    let mut s = IioSrf08::open(dir.path()).unwrap();
    s.set_max_gain_register(0).unwrap();
    assert_eq!(contents(dir.path(), "sensor_sensitivity"), "94\n");
    s.set_max_gain_register(31).unwrap();
    assert_eq!(contents(dir.path(), "sensor_sensitivity"), "1025\n");
    assert_eq!(s.sensitivity().unwrap(), 1025);
    s.set_sensitivity(SENSITIVITY_VALUES[10]).unwrap();
    assert_eq!(contents(dir.path(), "sensor_sensitivity"), "133\n");
    let e = s.set_sensitivity(101).unwrap_err();
    assert!(e.to_string().contains("sensor_sensitivity"), "{e}");
    assert!(s.set_max_gain_register(32).is_err());
    assert_eq!(contents(dir.path(), "sensor_sensitivity"), "133\n");
}

#[test]
fn a_missing_file_names_its_path() {
    let dir = device("50\n");
    std::fs::remove_file(dir.path().join("in_distance_raw")).unwrap();
    let e = IioSrf08::open(dir.path()).unwrap_err();
    let raw = dir.path().join("in_distance_raw");
    assert_eq!(e.path(), raw);
    assert!(e.to_string().contains(&raw.display().to_string()), "{e}");

    let dir = device("50\n");
    let mut s = IioSrf08::open(dir.path()).unwrap();
    std::fs::remove_file(dir.path().join("sensor_sensitivity")).unwrap();
    let e = s.set_sensitivity(94).unwrap_err();
    assert_eq!(e.path(), dir.path().join("sensor_sensitivity"));
    assert!(
        !dir.path().join("sensor_sensitivity").exists(),
        "a missing attribute is not created"
    );
}

#[test]
fn another_drivers_device_is_refused() {
    let dir = device("50\n");
    std::fs::write(dir.path().join("name"), "ads1015\n").unwrap();
    let e = IioSrf08::open(dir.path()).unwrap_err();
    assert!(e.to_string().contains("ads1015"), "{e}");
}

#[test]
fn garbage_in_the_raw_file_is_a_poll_error_naming_it() {
    let dir = device("ranging\n");
    let mut s = IioSrf08::open(dir.path()).unwrap();
    let e = range(&mut s).unwrap_err();
    assert_eq!(e.path(), dir.path().join("in_distance_raw"));
    assert!(e.to_string().contains("\"ranging\""), "{e}");
    // The sensor recovers once the file reads well again.
    std::fs::write(dir.path().join("in_distance_raw"), "77\n").unwrap();
    assert_eq!(range(&mut s).unwrap(), Some(0.77));
}

#[test]
fn polling_without_a_ranging_is_an_error() {
    let dir = device("50\n");
    let mut s = IioSrf08::open(dir.path()).unwrap();
    assert!(matches!(s.poll(), Err(IioError::NotRanging { .. })));
}

#[cfg(unix)]
#[test]
fn a_blocking_read_does_not_block_the_poll() {
    // A FIFO as in_distance_raw: the worker's read blocks until the test writes to it, as
    // the kernel's read blocks for the ranging.
    let dir = device("");
    let raw = dir.path().join("in_distance_raw");
    std::fs::remove_file(&raw).unwrap();
    let made = std::process::Command::new("mkfifo")
        .arg(&raw)
        .status()
        .unwrap();
    assert!(made.success());
    let mut s = IioSrf08::open(dir.path()).unwrap();
    s.start().unwrap();
    for _ in 0..20 {
        let t = Instant::now();
        assert_eq!(s.poll().unwrap(), RangePoll::Busy);
        assert!(t.elapsed() < Duration::from_millis(5), "poll blocked");
        std::thread::sleep(Duration::from_millis(1));
    }
    std::fs::write(&raw, "42\n").unwrap();
    let t0 = Instant::now();
    let r = loop {
        if let RangePoll::Done(r) = s.poll().unwrap() {
            break r;
        }
        assert!(t0.elapsed() < Duration::from_secs(2));
        std::thread::sleep(Duration::from_millis(1));
    };
    assert_eq!(r, Some(0.42));
}

#[test]
fn the_srf02_and_srf10_of_the_same_kernel_driver_are_refused() {
    // The kernel's srf08 driver also binds the SRF02 (no sensor_max_range) and the SRF10
    // (another gain table): the range and gain this backend writes would be wrong.
    for name in ["srf02", "srf10"] {
        let dir = device("50\n");
        std::fs::write(dir.path().join("name"), format!("{name}\n")).unwrap();
        let e = IioSrf08::open(dir.path()).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains(name) && text.contains("only the SRF-08"),
            "{text}"
        );
    }
}
