//! How long one full sonar sweep takes with the default turret and a given SRF-08 range
//! setting, and what a trapezoidal ramp does to a drive move: numbers for choosing the
//! scan schedule, computed from the same code the robot runs (no hardware needed).
//!
//! Run: `cargo run -p vff-hw --example scan_timing -- [max_range_m] [bearings]`

use core::convert::Infallible;
use core::f64::consts::TAU;

use vff_hw::srf08::{max_range_for_register, range_register_for, ranging_time_for_register};
use vff_hw::stepper::{Direction, Ramp, Stepper};
use vff_hw::turret::{Turret, TurretConfig};

/// A stepper that only counts (stands in for the motor).
#[derive(Default)]
struct Counting(i64);

impl Stepper for Counting {
    type Error = Infallible;
    fn step(&mut self, d: Direction) -> Result<(), Infallible> {
        self.0 += d.sign();
        Ok(())
    }
    fn position(&self) -> i64 {
        self.0
    }
    fn set_position(&mut self, p: i64) {
        self.0 = p;
    }
    fn release(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn core::error::Error>> {
    let mut args = std::env::args().skip(1);
    let max_range: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(6.0);
    let bearings: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(24);
    if bearings == 0 {
        return Err("bearings must be >= 1".into());
    }

    let n = range_register_for(max_range)?;
    let ranging = ranging_time_for_register(n).as_secs_f64();
    println!(
        "SRF-08 range register {n}: max range {:.3} m, ranging {:.1} ms",
        max_range_for_register(n),
        ranging * 1e3
    );

    let mut turret = Turret::new(Counting::default(), TurretConfig::default())?;
    let step = TAU / f64::from(bearings);
    let bearing = |i: u32| -core::f64::consts::PI + (f64::from(i) + 0.5) * step;
    // Start at the first bearing, by the clockwise limit, and sweep counter-clockwise.
    let _ = turret.set_target(bearing(0));
    while !turret.step_towards()? {}
    let mut total = ranging;
    for i in 1..bearings {
        total += turret.move_duration(turret.angle(), bearing(i)) + ranging;
        let _ = turret.set_target(bearing(i));
        while !turret.step_towards()? {}
    }
    println!(
        "full sweep of {bearings} bearings ({:.1} deg apart): {:.3} s ({:.1} ms per reading)",
        step.to_degrees(),
        total,
        total / f64::from(bearings) * 1e3
    );
    let back = turret.move_duration(turret.angle(), bearing(0));
    println!("unwinding back to the first bearing: {back:.3} s");

    let ramp = Ramp::new(800.0, 2000.0)?;
    for steps in [50u64, 320, 2048] {
        let p = ramp.profile(steps);
        println!(
            "drive move of {steps:4} steps at <= 800 steps/s, 2000 steps/s^2: {:.3} s, peak {:.0} steps/s{}",
            p.total_time(),
            p.peak_rate(),
            if p.is_triangular() {
                " (triangular)"
            } else {
                ""
            }
        );
    }
    Ok(())
}
