//! Small helpers shared by the drivers.

use core::time::Duration;

use embedded_hal::delay::DelayNs;

/// Wait for `d` on `delay`: one `delay_ns` call when it fits in a `u32` of nanoseconds
/// (up to about 4.29 s), otherwise whole microseconds in `u32`-sized chunks.
pub(crate) fn delay_for(delay: &mut impl DelayNs, d: Duration) {
    if let Ok(ns) = u32::try_from(d.as_nanos()) {
        if ns > 0 {
            delay.delay_ns(ns);
        }
        return;
    }
    let mut us = d.as_micros();
    while us > 0 {
        let chunk = u32::try_from(us).unwrap_or(u32::MAX);
        delay.delay_us(chunk);
        us -= u128::from(chunk);
    }
}

/// The duration of `seconds` (finite, >= 0 assumed; anything else gives zero).
pub(crate) fn secs(seconds: f64) -> Duration {
    Duration::try_from_secs_f64(seconds).unwrap_or(Duration::ZERO)
}
