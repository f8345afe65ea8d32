//! The sonar's beam pattern, shared by the sensor model ([`crate::sonar`]) and the
//! beam-aware grid update ([`crate::grid`]).
//!
//! The main lobe of a circular piston transducer is close to a Gaussian in the off-axis
//! angle. We model the **two-way** (transmit and receive) echo amplitude as
//!
//! ```text
//! gain(theta) = 2^(-(theta / half_angle)^2)
//! ```
//!
//! so `gain(0) = 1` on the acoustic axis and `gain(half_angle) = 1/2` at the edge of the beam:
//! the -6 dB width the SRF-08's datasheet gives as "about 55 degrees" is `2 * half_angle`.
//! Outside `half_angle` the model hears nothing (side lobes are not modelled).
//!
//! Echo amplitude falls with range as well; with the detection threshold set so that a
//! reflector on the axis is just heard at the sensor's maximum range, a reflector of relative
//! strength `s` (1 for a surface facing the sensor) at off-axis angle `theta` is heard out to
//! [`detection_range`]` = max_range * s * gain(theta)`: within the cone an echo off the axis
//! needs a nearer or a larger reflector. (A 1/r amplitude law: the spreading of a specular
//! return from a large surface. Kuc & Siegel 1987, "Physically based simulation model for
//! acoustic sensor robot navigation", IEEE PAMI 9(6), model the SRF-08's ancestor, the
//! Polaroid transducer, the same way to first order.)
//!
//! Angles in radians, ranges in metres.

/// Two-way echo amplitude at `off_axis` radians from the acoustic axis, for a beam whose -6 dB
/// half-width is `half_angle` (> 0): `2^(-(off_axis/half_angle)^2)` inside the beam, 0 outside
/// it (or for a non-finite angle or a half-angle that is not > 0).
///
/// ```
/// use vff_core::beam::gain;
/// let half = 27.5_f64.to_radians();
/// assert_eq!(gain(0.0, half), 1.0);
/// assert!((gain(half, half) - 0.5).abs() < 1e-15);
/// assert_eq!(gain(1.2 * half, half), 0.0);
/// ```
pub fn gain(off_axis: f64, half_angle: f64) -> f64 {
    if !(half_angle > 0.0 && off_axis.is_finite()) {
        return 0.0;
    }
    let a = off_axis.abs();
    // One ulp of slack so that the sampled cone's own edge rays count as inside.
    if a > half_angle * (1.0 + 1e-12) {
        return 0.0;
    }
    let q = a / half_angle;
    libm::exp2(-(q * q))
}

/// The farthest range (m) at which a reflector of relative strength `strength` (1 = a surface
/// facing the sensor) at `off_axis` radians from the axis still answers, for a sensor whose
/// on-axis reach is `max_range`: `max_range * strength * gain(off_axis, half_angle)`.
///
/// ```
/// use vff_core::beam::detection_range;
/// let half = 27.5_f64.to_radians();
/// assert_eq!(detection_range(0.0, half, 6.0, 1.0), 6.0);
/// assert!((detection_range(half, half, 6.0, 1.0) - 3.0).abs() < 1e-12);
/// assert!((detection_range(0.0, half, 6.0, 0.25) - 1.5).abs() < 1e-12);
/// ```
pub fn detection_range(off_axis: f64, half_angle: f64, max_range: f64, strength: f64) -> f64 {
    max_range * strength.max(0.0) * gain(off_axis, half_angle)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_is_symmetric_monotone_and_zero_outside() {
        let half = 0.48;
        let mut last = 2.0;
        for i in 0..=48 {
            let a = f64::from(i) * 0.01;
            let g = gain(a, half);
            assert!(g < last, "gain must fall off the axis ({a}: {g})");
            assert_eq!(g, gain(-a, half));
            last = g;
        }
        assert_eq!(gain(0.5, half), 0.0);
        assert_eq!(gain(f64::NAN, half), 0.0);
        assert_eq!(gain(0.0, 0.0), 0.0);
        assert_eq!(gain(0.0, -1.0), 0.0);
    }

    #[test]
    fn detection_range_scales_with_strength_and_never_goes_negative() {
        assert_eq!(detection_range(0.1, 0.48, 6.0, -1.0), 0.0);
        let a = detection_range(0.2, 0.48, 6.0, 1.0);
        let b = detection_range(0.2, 0.48, 6.0, 0.5);
        assert!((a - 2.0 * b).abs() < 1e-12);
    }
}
