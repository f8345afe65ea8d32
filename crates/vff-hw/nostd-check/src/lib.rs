//! Compile-time proof that `vff-hw`'s drivers are `no_std`; see `Cargo.toml`.
#![no_std]

use core::alloc::{GlobalAlloc, Layout};
use core::convert::Infallible;
use core::panic::PanicInfo;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::i2c::{self, I2c, Operation, SevenBitAddress};
use vff_core::math::Pose2;
use vff_hw::{
    DEFAULT_ADDRESS, DiffDrive, DriveConfig, DriverTiming, Ramp, Sequence, Srf08, StepDir, Turret,
    TurretConfig, Uln2003,
};

/// vff-core links `alloc`, so a global allocator must exist; the drivers never allocate, and
/// this one always fails.
struct NoAlloc;

unsafe impl GlobalAlloc for NoAlloc {
    unsafe fn alloc(&self, _layout: Layout) -> *mut u8 {
        core::ptr::null_mut()
    }

    unsafe fn dealloc(&self, _ptr: *mut u8, _layout: Layout) {}
}

#[global_allocator]
static ALLOCATOR: NoAlloc = NoAlloc;

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

/// An I2C bus whose every read returns `0x01` bytes (an SRF-08 that is always ready).
struct Bus;

impl i2c::ErrorType for Bus {
    type Error = Infallible;
}

impl I2c<SevenBitAddress> for Bus {
    fn transaction(
        &mut self,
        _address: SevenBitAddress,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        for op in operations {
            if let Operation::Read(buf) = op {
                buf.fill(0x01);
            }
        }
        Ok(())
    }
}

/// An output pin that goes nowhere.
struct Pin;

impl digital::ErrorType for Pin {
    type Error = Infallible;
}

impl OutputPin for Pin {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }

    fn set_high(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// A delay that returns at once.
struct NoDelay;

impl DelayNs for NoDelay {
    fn delay_ns(&mut self, _ns: u32) {}
}

/// Exercise every driver so that its code is really compiled and linked into this library:
/// an SRF-08 measurement, a turret move on a ULN2003, a ramp, and a differential drive on
/// two STEP/DIR drivers ticked once.
#[unsafe(no_mangle)]
pub extern "C" fn vff_hw_nostd_check() -> f64 {
    let mut delay = NoDelay;
    let mut sonar = Srf08::new(Bus, DEFAULT_ADDRESS);
    let range = match sonar.measure_cm(&mut delay) {
        Ok(Some(d)) => d.metres().unwrap_or(0.0),
        _ => f64::NAN,
    };

    let motor = Uln2003::new([Pin, Pin, Pin, Pin], Sequence::Half);
    let Ok(mut turret) = Turret::new(motor, TurretConfig::default()) else {
        return f64::NAN;
    };
    let moved = turret.move_to(1.0, &mut delay).unwrap_or(0);

    let ramp_time = Ramp::new(800.0, 2000.0).map_or(0.0, |r| r.profile(400).sum::<f64>());

    let left = StepDir::new(Pin, Pin, NoDelay, DriverTiming::A4988);
    let right = StepDir::new(Pin, Pin, NoDelay, DriverTiming::A4988);
    let Ok(mut drive) = DiffDrive::new(DriveConfig::default(), left, right, Pose2::default())
    else {
        return f64::NAN;
    };
    let _ = drive.set_velocity(0.1, 0.5);
    let _ = drive.tick(0.01);

    range + moved as f64 + ramp_time + drive.pose().x + turret.angle()
}
