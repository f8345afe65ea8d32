//! Small numerical helpers: counted right-hand-side evaluation, scipy's error norm, and
//! Brent's root finder for the events.

use super::options::{OdeError, Settings};
use super::{E1, E2, E3, E4, OdeSystem, Stats};
use crate::math::sqrt;

/// Iteration cap of the event root finder (Brent's method converges long before).
const MAX_ROOT_ITERATIONS: usize = 200;

/// Evaluate the right-hand side into a zeroed buffer, counting it.
#[inline]
pub(super) fn rhs<S: OdeSystem<N> + ?Sized, const N: usize>(
    sys: &mut S,
    stats: &mut Stats,
    t: f64,
    y: &[f64; N],
) -> [f64; N] {
    let mut d = [0.0; N];
    sys.rhs(t, y, &mut d);
    stats.nfev += 1;
    d
}

/// [`rhs`], failing on a non-finite derivative.
pub(super) fn eval<S: OdeSystem<N> + ?Sized, const N: usize>(
    sys: &mut S,
    stats: &mut Stats,
    t: f64,
    y: &[f64; N],
) -> Result<[f64; N], OdeError> {
    let d = rhs(sys, stats, t, y);
    match first_nonfinite(&d) {
        Some(component) => Err(OdeError::NonFiniteDerivative { t, component }),
        None => Ok(d),
    }
}

/// Index of the first non-finite component.
#[inline]
pub(super) fn first_nonfinite<const N: usize>(v: &[f64; N]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

/// `v / s` with a zero scale handled: `0` for `v == 0`, infinity otherwise.
#[inline]
pub(super) fn ratio(v: f64, s: f64) -> f64 {
    if s > 0.0 {
        v / s
    } else if v == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

/// `norm^(-1/3)`, the step-size exponent `-1 / (error estimator order + 1)` of an order-2
/// estimator (as `1 / cbrt`, cheaper than `pow` and equal to it within rounding).
#[inline]
pub(super) fn inv_cbrt(norm: f64) -> f64 {
    1.0 / libm::cbrt(norm)
}

/// Root mean square of `term(i)` over the `N` components (0 for `N == 0`).
#[inline]
pub(super) fn rms<const N: usize>(term: impl Fn(usize) -> f64) -> f64 {
    if N == 0 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..N {
        let r = term(i);
        sum += r * r;
    }
    sqrt(sum / N as f64)
}

/// scipy's error norm of the step in `k` of signed size `h` from `y` to `y_new`.
#[inline]
pub(super) fn error_norm<const N: usize>(
    k: &[[f64; N]; 4],
    h: f64,
    y: &[f64; N],
    y_new: &[f64; N],
    cfg: &Settings<N>,
) -> f64 {
    rms::<N>(|i| {
        let err = h * (E1 * k[0][i] + E2 * k[1][i] + E3 * k[2][i] + E4 * k[3][i]);
        let scale = cfg.atol[i] + cfg.rtol * y[i].abs().max(y_new[i].abs());
        ratio(err, scale)
    })
}

/// Brent's method for a root of `g` between `a` and `b`, where `g(a) = ga` and `g(b) = gb`
/// have opposite signs (or `gb == 0`). Stops when the bracket is narrower than
/// `4 eps |t| + tol_abs` and returns its end on `b`'s side of the root (where `g` has the
/// sign of `gb`, or is zero). A non-finite `g` gives `Err(t)`.
pub(super) fn brent(
    mut g: impl FnMut(f64) -> f64,
    a: f64,
    b: f64,
    ga: f64,
    gb: f64,
    tol_abs: f64,
) -> Result<f64, f64> {
    let positive_side = gb > 0.0;
    let on_b_side = |v: f64| v == 0.0 || (v > 0.0) == positive_side;
    let (mut a, mut fa, mut b, mut fb) = (a, ga, b, gb);
    let (mut c, mut fc) = (b, fb);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..MAX_ROOT_ITERATIONS {
        if (fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 0.5 * tol_abs;
        let m = 0.5 * (c - b);
        if m.abs() <= tol || fb == 0.0 {
            break;
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            // Inverse quadratic interpolation, or the secant when only two points differ.
            let s = fb / fa;
            let (mut p, mut q) = if a == c {
                (2.0 * m * s, 1.0 - s)
            } else {
                let qa = fa / fc;
                let r = fb / fc;
                (
                    s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0)),
                    (qa - 1.0) * (r - 1.0) * (s - 1.0),
                )
            };
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * m * q - (tol * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        a = b;
        fa = fb;
        let b_next = if d.abs() > tol {
            b + d
        } else {
            b + if m > 0.0 { tol } else { -tol }
        };
        if b_next == b {
            // No representable progress is left: the bracket is as narrow as it gets.
            break;
        }
        b = b_next;
        fb = g(b);
        if !fb.is_finite() {
            return Err(b);
        }
    }
    // The root lies between b and c (fb and fc differ in sign, or fb is zero).
    Ok(if on_b_side(fb) { b } else { c })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_a_cubic_root_on_the_far_side() {
        let g = |t: f64| t * t * t - 2.0;
        let r = brent(g, 0.0, 2.0, -2.0, 6.0, 0.0).unwrap();
        let exact = libm::cbrt(2.0);
        assert!((r - exact).abs() < 1e-15, "{r}");
        assert!(g(r) >= 0.0);
        // Reversed bracket (backward integration).
        let r = brent(|t: f64| 2.0 - t * t * t, 2.0, 0.0, -6.0, 2.0, 0.0).unwrap();
        assert!((r - exact).abs() < 1e-15 && 2.0 - r * r * r >= 0.0, "{r}");
    }
}
