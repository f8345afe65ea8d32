//! Dense output: the cubic interpolant of one step ([`DenseStep`]) and of a whole run
//! ([`DenseSolution`]).

use alloc::vec::Vec;

use super::P;
#[cfg(doc)]
use super::{Rk23, solve};

/// The cubic interpolant of one accepted step, from `t_start` to `t_end` (seconds).
///
/// `y(t_start + x h) = y_start + h (q1 x + q2 x^2 + q3 x^3)`, `x` in `[0, 1]`, `h` the signed
/// step: scipy's `RK23DenseOutput`, a cubic Hermite interpolant through both ends' values
/// and slopes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseStep<const N: usize> {
    pub(super) t_old: f64,
    pub(super) t_new: f64,
    pub(super) h: f64,
    y_old: [f64; N],
    q: [[f64; N]; 3],
}

impl<const N: usize> DenseStep<N> {
    /// Build the interpolant of the step from `t_old` (state `y_old`) to `t_new` with stage
    /// slopes `k` (`k[3]` the slope at the end).
    #[allow(clippy::needless_range_loop)]
    pub(super) fn new(t_old: f64, t_new: f64, y_old: [f64; N], k: &[[f64; N]; 4]) -> Self {
        let mut q = [[0.0; N]; 3];
        for (j, qj) in q.iter_mut().enumerate() {
            for i in 0..N {
                qj[i] =
                    k[0][i] * P[0][j] + k[1][i] * P[1][j] + k[2][i] * P[2][j] + k[3][i] * P[3][j];
            }
        }
        Self {
            t_old,
            t_new,
            h: t_new - t_old,
            y_old,
            q,
        }
    }

    /// Start time of the step, s.
    pub fn t_start(&self) -> f64 {
        self.t_old
    }

    /// End time of the step, s.
    pub fn t_end(&self) -> f64 {
        self.t_new
    }

    /// Signed step size `t_end - t_start`, s.
    pub fn h(&self) -> f64 {
        self.h
    }

    /// The state at the start of the step.
    pub fn y_start(&self) -> &[f64; N] {
        &self.y_old
    }

    /// Whether `t` lies in the step (ends included).
    pub fn contains(&self, t: f64) -> bool {
        let (lo, hi) = if self.h >= 0.0 {
            (self.t_old, self.t_new)
        } else {
            (self.t_new, self.t_old)
        };
        t >= lo && t <= hi
    }

    /// The interpolated state at `t` (seconds). Outside the step this extrapolates the
    /// cubic; check [`DenseStep::contains`] first.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    pub fn eval(&self, t: f64) -> [f64; N] {
        let x = (t - self.t_old) / self.h;
        let mut out = self.y_old;
        for i in 0..N {
            out[i] += self.h * x * (self.q[0][i] + x * (self.q[1][i] + x * self.q[2][i]));
        }
        out
    }

    /// Restrict the step to `[t_start, t_cut]`, re-scaling the polynomial exactly so it keeps
    /// describing the same curve. `t_cut` must differ from `t_start`.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn truncate(&mut self, t_cut: f64) {
        let h_new = t_cut - self.t_old;
        if h_new == 0.0 || self.h == 0.0 {
            return;
        }
        let r = h_new / self.h;
        for i in 0..N {
            self.q[1][i] *= r;
            self.q[2][i] *= r * r;
        }
        self.h = h_new;
        self.t_new = t_cut;
    }
}

/// The piecewise-cubic dense output of a whole [`solve`] run.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseSolution<const N: usize> {
    pub(super) t0: f64,
    pub(super) y0: [f64; N],
    pub(super) forward: bool,
    pub(super) steps: Vec<DenseStep<N>>,
}

impl<const N: usize> DenseSolution<N> {
    /// An empty dense output of a run starting at `t0` in state `y0`, integrating forward
    /// (`forward = true`) or backward; extend it with [`DenseSolution::push`], e.g. from the
    /// `on_step` callback of [`Rk23::advance_to_observed`].
    pub fn new(t0: f64, y0: [f64; N], forward: bool) -> Self {
        Self {
            t0,
            y0,
            forward,
            steps: Vec::new(),
        }
    }

    /// Append the interpolant of the next step. Steps that do not start where the covered
    /// span ends (or go the wrong way, or are empty) are ignored, so the output stays a
    /// contiguous piecewise cubic.
    pub fn push(&mut self, step: DenseStep<N>) {
        let end = self.t_end();
        let goes_on = if self.forward {
            step.t_new > step.t_old
        } else {
            step.t_new < step.t_old
        };
        if goes_on && step.t_old == end {
            self.steps.push(step);
        }
    }

    /// Start of the covered span, s.
    pub fn t_start(&self) -> f64 {
        self.t0
    }

    /// End of the covered span, s (the final time, or the terminal event's time).
    pub fn t_end(&self) -> f64 {
        self.steps.last().map_or(self.t0, |s| s.t_new)
    }

    /// The per-step interpolants in integration order.
    pub fn steps(&self) -> &[DenseStep<N>] {
        &self.steps
    }

    /// End the covered span at `t` (s), inside it: the steps after `t` are dropped and the
    /// one holding it is cut there, so it describes the same curve up to `t`. At the start
    /// of the span every step goes; a `t` outside the span (or not finite) changes nothing.
    /// For a caller that integrated past the last time it keeps.
    pub fn truncate(&mut self, t: f64) {
        if t == self.t0 {
            self.steps.clear();
            return;
        }
        let idx = if self.forward {
            self.steps.partition_point(|s| s.t_new < t)
        } else {
            self.steps.partition_point(|s| s.t_new > t)
        };
        if !self.steps.get(idx).is_some_and(|s| s.contains(t)) {
            return;
        }
        self.steps.truncate(idx + 1);
        if let Some(last) = self.steps.last_mut()
            && t != last.t_new
        {
            last.truncate(t);
        }
    }

    /// The state at time `t` (seconds), or `None` outside the covered span.
    pub fn sample(&self, t: f64) -> Option<[f64; N]> {
        if !t.is_finite() {
            return None;
        }
        if t == self.t0 {
            return Some(self.y0);
        }
        let idx = if self.forward {
            self.steps.partition_point(|s| s.t_new < t)
        } else {
            self.steps.partition_point(|s| s.t_new > t)
        };
        let step = self.steps.get(idx)?;
        step.contains(t).then(|| step.eval(t))
    }
}

#[cfg(test)]
mod tests {
    use crate::math::sin_cos;
    use crate::ode::test_support::*;
    use crate::ode::{Rk23, solve};

    #[test]
    fn dense_output_is_accurate_between_steps() {
        let mut sys = oscillator;
        let tol = 1e-6;
        let sol = solve(&mut sys, (0.0, 10.0), [1.0, 0.0], opts(tol), &mut [], None).unwrap();
        let at_nodes = sol
            .t
            .iter()
            .zip(&sol.y)
            .map(|(&t, y)| max_abs_diff(y, &oscillator_exact(t)))
            .fold(0.0, f64::max);
        let mut worst: f64 = 0.0;
        for k in 0..=1000 {
            let t = 10.0 * k as f64 / 1000.0;
            let y = sol.sample(t).unwrap();
            worst = worst.max(max_abs_diff(&y, &oscillator_exact(t)));
        }
        // Between the steps the error is no worse than at the steps (global error, which
        // has accumulated to ~30 tol over 10 s), and within a modest factor of the tolerance.
        assert!(
            worst <= 1.1 * at_nodes + tol,
            "dense {worst}, nodes {at_nodes}"
        );
        assert!(worst < 100.0 * tol, "dense error {worst}");
        // Locally, each step's cubic follows the exact solution through its start point to
        // within the tolerance.
        let mut local: f64 = 0.0;
        for d in sol.dense.steps() {
            for x in [0.25, 0.5, 0.75] {
                let dt = x * d.h();
                let (s, c) = sin_cos(dt);
                let y0 = d.y_start();
                let exact = [c * y0[0] + s * y0[1], -s * y0[0] + c * y0[1]];
                local = local.max(max_abs_diff(&d.eval(d.t_start() + dt), &exact));
            }
        }
        assert!(local < tol, "local interpolation error {local}");
        assert_eq!(sol.sample(-0.1), None);
        assert_eq!(sol.sample(10.1), None);
        assert_eq!(sol.sample(f64::NAN), None);
        assert_eq!(sol.sample(0.0), Some([1.0, 0.0]));
    }

    #[test]
    fn dense_step_matches_both_ends_and_slopes() {
        let mut sys = oscillator;
        let mut rk = Rk23::new(opts::<2>(1e-3)).unwrap();
        rk.reset(&mut sys, 0.0, [1.0, 0.0], 10.0).unwrap();
        let _ = rk.step(&mut sys).unwrap();
        let d = *rk.dense().unwrap();
        assert_eq!(d.t_start(), 0.0);
        assert_eq!(d.t_end(), rk.t());
        assert_eq!(d.eval(0.0), [1.0, 0.0]);
        assert!(max_abs_diff(&d.eval(rk.t()), rk.y()) < 1e-15);
        // Slope at the end by a central difference on the cubic.
        let e = 1e-6 * d.h();
        let a = d.eval(rk.t() - e);
        let b = d.eval(rk.t() + e);
        let slope = [(b[0] - a[0]) / (2.0 * e), (b[1] - a[1]) / (2.0 * e)];
        assert!(max_abs_diff(&slope, rk.dydt()) < 1e-6, "{slope:?}");
        assert_eq!(rk.interpolate(rk.t() + 1.0), None);
    }

    #[test]
    fn dense_solution_truncates_inside_a_step() {
        let mut sys = oscillator;
        let sol = solve(&mut sys, (0.0, 10.0), [1.0, 0.0], opts(1e-6), &mut [], None).unwrap();
        let mut d = sol.dense.clone();
        let before = d.sample(4.321).unwrap();
        d.truncate(4.321);
        assert_eq!(d.t_end(), 4.321);
        assert!(max_abs_diff(&d.sample(4.321).unwrap(), &before) < 1e-14);
        assert_eq!(d.sample(4.33), None);
        assert_eq!(d.sample(2.0), sol.dense.sample(2.0));
        // Outside the span nothing changes; at the start everything goes.
        let mut e = d.clone();
        e.truncate(11.0);
        e.truncate(-1.0);
        e.truncate(f64::NAN);
        assert_eq!(e, d);
        e.truncate(0.0);
        assert!(e.steps().is_empty());
        assert_eq!(e.t_end(), 0.0);
    }
}
