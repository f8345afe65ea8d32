//! Test systems and helpers shared by the `ode` tests.

use super::{OdeOptions, OdeSystem};
use crate::math::sin_cos;

pub(super) fn decay(_t: f64, y: &[f64; 1], d: &mut [f64; 1]) {
    d[0] = -y[0];
}

pub(super) fn oscillator(_t: f64, y: &[f64; 2], d: &mut [f64; 2]) {
    *d = [y[1], -y[0]];
}

/// The unicycle under a constant command, as a struct implementing the trait.
pub(super) struct Unicycle {
    pub(super) v: f64,
    pub(super) w: f64,
}

impl OdeSystem<3> for Unicycle {
    fn rhs(&mut self, _t: f64, y: &[f64; 3], d: &mut [f64; 3]) {
        let (s, c) = sin_cos(y[2]);
        *d = [self.v * c, self.v * s, self.w];
    }
}

/// The exact arc from `p0` after `t` seconds at `(v, w)`, `w != 0`.
pub(super) fn arc(p0: [f64; 3], v: f64, w: f64, t: f64) -> [f64; 3] {
    let (s0, c0) = sin_cos(p0[2]);
    let (s1, c1) = sin_cos(p0[2] + w * t);
    [
        p0[0] + v / w * (s1 - s0),
        p0[1] - v / w * (c1 - c0),
        p0[2] + w * t,
    ]
}

pub(super) fn max_abs_diff<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

pub(super) fn opts<const N: usize>(tol: f64) -> OdeOptions<N> {
    OdeOptions::with_tolerances(tol, tol)
}

pub(super) fn oscillator_exact(t: f64) -> [f64; 2] {
    let (s, c) = sin_cos(t);
    [c, -s]
}

pub(super) const G: f64 = 9.81;

pub(super) fn ballistic(_t: f64, y: &[f64; 2], d: &mut [f64; 2]) {
    *d = [y[1], -G];
}
