//! Adaptive Bogacki–Shampine RK23 integrator with scipy `solve_ivp(method="RK23")` semantics,
//! the same Bogacki–Shampine 3(2) pair as MATLAB's `ode23`: error control, FSAL, dense output,
//! events, stats.
//!
//! The step control is scipy's, not MATLAB's: an RMS error norm, safety factor 0.9, step
//! factors 0.2..10 and scipy's initial-step rule (MATLAB's `ode23` measures the error in a
//! max-norm and uses other factors, so its step sequence differs). The tests pin the step
//! sequence and `nfev` to figures from scipy.
//!
//! The state is a fixed-size array `[f64; N]`, so nothing allocates per step. Three ways in:
//!
//! - [`solve`], the whole-run driver in the manner of `solve_ivp`: it returns a [`Solution`]
//!   with the accepted step points (or the `t_eval` points), a [`DenseSolution`] covering
//!   the whole run, [`Stats`], a [`Status`] and the located events;
//! - [`Rk23::step_events`], for a caller that runs one integration over a whole span step by
//!   step and takes its output samples from each step's dense interpolant, as
//!   `solve_ivp(t_eval=...)` does (the simulator's continuous mode);
//! - [`Rk23`], the reusable stepper: [`Rk23::reset`], [`Rk23::step`],
//!   [`Rk23::advance_to`] (integrate to an exact time, optionally stopping at a terminal
//!   event). The simulator's sampled mode calls `advance_to` between control updates, where
//!   the held command changes; it never allocates after the first call and keeps its
//!   [`Stats`] and step-size proposal across calls.
//!
//! # The method
//! Bogacki–Shampine 3(2) tableau (`c = [0, 1/2, 3/4]`, `b = [2/9, 1/3, 4/9]`), first same as
//! last: the slope at the end of an accepted step is the first stage of the next, so a step
//! attempt costs **three** right-hand-side evaluations. The solution is advanced with the
//! third-order formula (local extrapolation); the error estimate is the difference to the
//! embedded second-order formula, `err = h * sum_i e_i k_i` with
//! `e = [5/72, -1/12, -1/9, 1/8]`, measured as scipy does:
//!
//! `norm = sqrt(mean_i (err_i / (atol_i + rtol * max(|y_i|, |y_new_i|)))^2)`.
//!
//! A step is accepted when `norm < 1`. The next step size is `h * factor` with
//! `factor = min(10, 0.9 * norm^(-1/3))` after an accepted step (`10` when `norm == 0`,
//! and at most `1` if the same step had been rejected before) and
//! `factor = max(0.2, 0.9 * norm^(-1/3))` after a rejection. One rule is in neither scipy nor
//! MATLAB: when [`Rk23::advance_to`] cuts a step short to land on its target time (and the step
//! was not rejected before), the next proposal is `max(h * factor, start)`, `start` being the
//! size the step was planned with, because the cut says nothing against that size. scipy has
//! no such case (a step cut at the end of the span is its last), and without the rule a chain
//! of `advance_to` calls would restart from the cut size after every target time. [`solve`]
//! and [`Rk23::step_events`] never cut a step before the end of the span, so they follow
//! scipy's sequence exactly. The step size never exceeds
//! `max_step`; when it falls below `10 * |nextafter(t) - t|` the integration fails with
//! [`OdeError::StepSizeTooSmall`] ("required step size is less than spacing between
//! numbers"). Without `first_step` the first step is chosen by scipy's
//! `select_initial_step` algorithm (Hairer, Nørsett & Wanner, II.4), which costs one extra
//! evaluation.
//!
//! A trial step that produces a non-finite stage derivative or state is rejected and the step
//! size cut by the minimum factor `0.2`; if the step size underflows right after such a trial,
//! the error reported is the non-finite value ([`OdeError::NonFiniteDerivative`] or
//! [`OdeError::NonFiniteState`], with `t` and the component), not the underflow.
//!
//! # Dense output
//! Each accepted step carries the cubic Hermite interpolant built from its stages (scipy's
//! `RK23DenseOutput`): `y(t_old + x h) = y_old + h (q1 x + q2 x^2 + q3 x^3)` with
//! `Q = K^T P`. It matches `y` and `y'` at both ends of the step and is third-order
//! accurate inside it ([`DenseStep`]).
//!
//! # Events
//! An [`Event`] is a function `g(t, y)`. After each accepted step the integrator compares the
//! signs of `g` at the step's start and end; a crossing is a change from `< 0` to `>= 0`
//! ([`Direction::Rising`]) or from `> 0` to `<= 0` ([`Direction::Falling`]). A value that
//! is exactly zero at the start of a step (in particular at the very start of the
//! integration) does not trigger, so a zero landing exactly on a step end is reported once.
//! (scipy 1.17 does report a zero at `t0` as an event; this integrator deliberately does
//! not, so an event function may start on its boundary.) Because crossings are found from
//! the signs at the step ends, two crossings inside one step cancel and go unseen: bound
//! `max_step` below the shortest excursion that matters, or give the event a
//! [`Event::max_interval`].
//! The crossing time is located on the step's dense interpolant with Brent's method until the
//! bracket is narrower than `4 eps |t| + event_tol`; the reported time is the bracket end on
//! the far side of the crossing, so restarting from a terminal event does not trigger it
//! again. A terminal event ends the integration at the crossing, with `y` from the
//! interpolant. Several crossings in one step are reported in time order; those after the
//! first terminal one are dropped.
//!
//! An event may ask to be looked at inside long steps too ([`Event::max_interval`], our
//! addition, in neither scipy nor MATLAB): a step longer than that interval has the event
//! evaluated at evenly spaced interior points of its interpolant as well, and each piece
//! between two checks is searched like a step (a terminal event stops at the first). The
//! simulator uses it so that a robot that integrates in long steps across free space cannot
//! pass through a thin wall, or through its target's tolerance circle, between two step
//! ends. The interior checks evaluate the event function only, never the right-hand side,
//! so they leave `nfev` alone; a crossing and a crossing back inside one step are both
//! seen when they are further apart than the interval.
//!
//! # Directions
//! Backward integration (`t_end < t0`) is supported as in scipy: the direction is fixed by
//! the span given to [`solve`] or [`Rk23::reset`] (an empty span counts as forward), and
//! [`Rk23::advance_to`] rejects a target behind the current time.
//!
//! # Counts
//! `nfev` counts every right-hand-side evaluation: 1 for the initial slope, 1 for the
//! automatic initial step (none with `first_step`), 3 per step attempt (accepted or
//! rejected), and 1 for each [`Rk23::refresh`], [`Rk23::set_state`] or terminal-event stop
//! of [`Rk23::advance_to`] or [`Rk23::step_events`] (which must know the slope at the new
//! point). So a [`solve`]
//! without `first_step` has `nfev == 2 + 3 * (naccept + nreject)` exactly. The method is
//! explicit: there is no Jacobian and no LU count.
//!
//! # Bounds
//! Every loop is bounded: `max_steps` caps the step attempts (accepted + rejected) of one
//! [`solve`], of one [`Rk23::advance_to`] call, or of the [`Rk23::step`] calls since the last
//! [`Rk23::reset`]; the event root finder stops after a fixed number of iterations.
//!
//! # Example: exponential decay
//! ```
//! use vff_core::ode::{solve, OdeOptions, Status};
//! # fn main() -> Result<(), vff_core::ode::OdeError> {
//! // y' = -0.5 y, y(0) = 2, so y(t) = 2 exp(-t / 2).
//! let mut decay = |_t: f64, y: &[f64; 1], dydt: &mut [f64; 1]| dydt[0] = -0.5 * y[0];
//! let opts = OdeOptions { rtol: 1e-6, ..OdeOptions::default() };
//! let sol = solve(&mut decay, (0.0, 4.0), [2.0], opts, &mut [], None)?;
//! assert_eq!(sol.status, Status::Finished);
//! assert_eq!(sol.t.last(), Some(&4.0));
//! let exact = |t: f64| 2.0 * vff_core::math::exp(-0.5 * t);
//! let y_end = sol.y.last().map_or(f64::NAN, |y| y[0]);
//! assert!((y_end - exact(4.0)).abs() < 1e-5);
//! // The dense output covers the whole run.
//! let y_mid = sol.sample(1.3).map_or(f64::NAN, |y| y[0]);
//! assert!((y_mid - exact(1.3)).abs() < 1e-5);
//! assert_eq!(sol.sample(5.0), None);
//! assert_eq!(sol.stats.nfev, 2 + 3 * (sol.stats.naccept + sol.stats.nreject));
//! # Ok(())
//! # }
//! ```

mod dense;
mod events;
mod numerics;
mod options;
mod solve;
mod stepper;
#[cfg(test)]
mod test_support;

pub use dense::{DenseSolution, DenseStep};
pub use events::{Direction, Event, EventFn, EventHit, MAX_EVENT_CHECKS};
pub use options::{Atol, MIN_RTOL, OdeError, OdeOptions};
pub use solve::{Solution, Status, solve};
pub use stepper::{Advance, Rk23, StepStatus, Stepped};

// ---------------------------------------------------------------------------------------
// The Bogacki–Shampine 3(2) tableau and scipy's step-size constants.
// ---------------------------------------------------------------------------------------

/// Stage nodes.
const C2: f64 = 1.0 / 2.0;
const C3: f64 = 3.0 / 4.0;
/// Stage coefficients (the tableau is diagonal below the main diagonal).
const A21: f64 = 1.0 / 2.0;
const A32: f64 = 3.0 / 4.0;
/// Third-order weights.
const B1: f64 = 2.0 / 9.0;
const B2: f64 = 1.0 / 3.0;
const B3: f64 = 4.0 / 9.0;
/// Error weights: third-order minus second-order solution, per unit step (scipy's sign).
const E1: f64 = 5.0 / 72.0;
const E2: f64 = -1.0 / 12.0;
const E3: f64 = -1.0 / 9.0;
const E4: f64 = 1.0 / 8.0;
/// Dense-output matrix: `Q = K^T P`, `y = y_old + h Q [x, x^2, x^3]`.
const P: [[f64; 3]; 4] = [
    [1.0, -4.0 / 3.0, 5.0 / 9.0],
    [0.0, 1.0, -2.0 / 3.0],
    [0.0, 4.0 / 3.0, -8.0 / 9.0],
    [0.0, -1.0, 1.0],
];
/// Safety factor on the optimal step size.
const SAFETY: f64 = 0.9;
/// Smallest step-size change factor.
const MIN_FACTOR: f64 = 0.2;
/// Largest step-size change factor.
const MAX_FACTOR: f64 = 10.0;

// ---------------------------------------------------------------------------------------
// The system and the work counters.
// ---------------------------------------------------------------------------------------

/// An ODE `y' = f(t, y)` with an `N`-component state.
///
/// Implemented for every closure `FnMut(f64, &[f64; N], &mut [f64; N])`; implement it on a
/// struct to carry parameters (e.g. the current drive command).
pub trait OdeSystem<const N: usize> {
    /// Write `f(t, y)` into `dydt` (every component; the buffer arrives zeroed). `t` in
    /// seconds; `dydt` in state units per second.
    fn rhs(&mut self, t: f64, y: &[f64; N], dydt: &mut [f64; N]);
}

impl<F, const N: usize> OdeSystem<N> for F
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    #[inline]
    fn rhs(&mut self, t: f64, y: &[f64; N], dydt: &mut [f64; N]) {
        self(t, y, dydt)
    }
}

/// Work counters (scipy's `nfev`; MATLAB's successful / failed steps). The method is
/// explicit: there are no Jacobian or LU counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Right-hand-side evaluations.
    pub nfev: u64,
    /// Accepted steps.
    pub naccept: u64,
    /// Rejected step attempts.
    pub nreject: u64,
}
