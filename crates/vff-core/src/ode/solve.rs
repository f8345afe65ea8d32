//! The whole-run driver [`solve`] and its result ([`Solution`], [`Status`]).

use alloc::vec::Vec;

use super::dense::DenseSolution;
use super::events::{Event, EventHit};
use super::options::{OdeError, OdeOptions};
use super::stepper::Rk23;
use super::{OdeSystem, Stats};
use crate::error::ParamError;

/// How a successful [`solve`] ended (scipy's `status` 0 and 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The end of the span was reached.
    Finished,
    /// A terminal event ended the integration.
    TerminalEvent,
}

impl Status {
    /// The human message scipy gives for this status.
    pub fn message(self) -> &'static str {
        match self {
            Status::Finished => {
                "The solver successfully reached the end of the integration interval."
            }
            Status::TerminalEvent => "A termination event occurred.",
        }
    }
}

/// The result of [`solve`], like scipy's `OdeResult`.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<const N: usize> {
    /// Output times, s: the start and every accepted step end (the last one clipped to a
    /// terminal event), or the `t_eval` points reached.
    pub t: Vec<f64>,
    /// States at the output times.
    pub y: Vec<[f64; N]>,
    /// Dense output covering the whole run.
    pub dense: DenseSolution<N>,
    /// Work counters.
    pub stats: Stats,
    /// How the run ended.
    pub status: Status,
    /// Human-readable description of `status`.
    pub message: &'static str,
    /// Every event crossing in time order.
    pub events: Vec<EventHit<N>>,
    /// Crossing times per event (scipy's `t_events`), s.
    pub t_events: Vec<Vec<f64>>,
    /// States at the crossings per event (scipy's `y_events`).
    pub y_events: Vec<Vec<[f64; N]>>,
}

impl<const N: usize> Solution<N> {
    /// The state at time `t` (seconds) from the dense output, or `None` outside the span.
    pub fn sample(&self, t: f64) -> Option<[f64; N]> {
        self.dense.sample(t)
    }
}

// ---------------------------------------------------------------------------------------
// The whole-run driver.
// ---------------------------------------------------------------------------------------

/// Solve `y' = f(t, y)`, `y(t_span.0) = y0` over `t_span` (seconds, either direction), like
/// scipy's `solve_ivp(method="RK23")`.
///
/// `events` are located on every step (see the module docs); a terminal one ends the run
/// with [`Status::TerminalEvent`]. With `t_eval` (strictly monotonic in the direction of
/// integration, inside the span) the output holds the state at those times only (those up
/// to a terminal event); otherwise at the start and every accepted step. The dense output
/// always covers the whole run.
///
/// ```
/// use vff_core::ode::{solve, Direction, EventFn, OdeOptions, Status};
/// # fn main() -> Result<(), vff_core::ode::OdeError> {
/// // A ball thrown up at 5 m/s from 10 m: y = [height, vertical speed].
/// let mut ball = |_t: f64, y: &[f64; 2], d: &mut [f64; 2]| *d = [y[1], -9.81];
/// let mut ground = EventFn::new(|_t: f64, y: &[f64; 2]| y[0])
///     .with_direction(Direction::Falling)
///     .with_terminal(true);
/// let sol = solve(&mut ball, (0.0, 10.0), [10.0, 5.0], OdeOptions::default(),
///                 &mut [&mut ground], None)?;
/// assert_eq!(sol.status, Status::TerminalEvent);
/// let exact = (5.0 + vff_core::math::sqrt(25.0 + 2.0 * 9.81 * 10.0)) / 9.81;
/// assert!((sol.t_events[0][0] - exact).abs() < 1e-9);
/// # Ok(())
/// # }
/// ```
pub fn solve<S: OdeSystem<N> + ?Sized, const N: usize>(
    sys: &mut S,
    t_span: (f64, f64),
    y0: [f64; N],
    options: OdeOptions<N>,
    events: &mut [&mut dyn Event<N>],
    t_eval: Option<&[f64]>,
) -> Result<Solution<N>, OdeError> {
    let (t0, t1) = t_span;
    if !t0.is_finite() || !t1.is_finite() {
        return Err(OdeError::InvalidSpan { t0, t1 });
    }
    let forward = t1 >= t0;
    if let Some(te) = t_eval {
        check_t_eval(te, t0, t1, forward)?;
    }
    let mut rk = Rk23::new(options)?;
    rk.reset(sys, t0, y0, t1)?;
    rk.init_events(events)?;

    let mut out_t = Vec::new();
    let mut out_y = Vec::new();
    let mut next_eval = 0usize;
    match t_eval {
        None => {
            out_t.push(t0);
            out_y.push(y0);
        }
        Some(te) => {
            while let Some(&tv) = te.get(next_eval) {
                if tv != t0 {
                    break;
                }
                out_t.push(tv);
                out_y.push(y0);
                next_eval += 1;
            }
        }
    }
    let mut steps = Vec::new();
    let mut hits = Vec::new();
    let mut status = Status::Finished;
    while rk.direction * (rk.t - t1) < 0.0 {
        let _step = rk.step(sys)?;
        let mut terminal = None;
        if !events.is_empty() {
            terminal = rk.detect_events(events, &mut |h: &EventHit<N>| hits.push(*h))?;
            if let Some(hit) = &terminal {
                rk.stop_at(hit);
            }
        }
        if let Some(d) = rk.dense {
            steps.push(d);
            match t_eval {
                None => {
                    out_t.push(rk.t);
                    out_y.push(rk.y);
                }
                Some(te) => {
                    while let Some(&tv) = te.get(next_eval) {
                        if rk.direction * (tv - rk.t) > 0.0 {
                            break;
                        }
                        out_t.push(tv);
                        out_y.push(if tv == rk.t { rk.y } else { d.eval(tv) });
                        next_eval += 1;
                    }
                }
            }
        }
        if terminal.is_some() {
            status = Status::TerminalEvent;
            break;
        }
    }

    let mut t_events = Vec::with_capacity(events.len());
    let mut y_events = Vec::with_capacity(events.len());
    for index in 0..events.len() {
        let (ts, ys): (Vec<f64>, Vec<[f64; N]>) = hits
            .iter()
            .filter(|h| h.index == index)
            .map(|h| (h.t, h.y))
            .unzip();
        t_events.push(ts);
        y_events.push(ys);
    }
    Ok(Solution {
        t: out_t,
        y: out_y,
        dense: DenseSolution {
            t0,
            y0,
            forward,
            steps,
        },
        stats: rk.stats,
        status,
        message: status.message(),
        events: hits,
        t_events,
        y_events,
    })
}

/// `t_eval` must be finite, inside the span and strictly monotonic in its direction.
fn check_t_eval(te: &[f64], t0: f64, t1: f64, forward: bool) -> Result<(), OdeError> {
    let (lo, hi) = if forward { (t0, t1) } else { (t1, t0) };
    let mut prev: Option<f64> = None;
    for &t in te {
        if !(t.is_finite() && t >= lo && t <= hi) {
            return Err(OdeError::InvalidOption(ParamError::new(
                "ode.t_eval",
                t,
                "times inside t_span",
            )));
        }
        if let Some(p) = prev {
            let ordered = if forward { t > p } else { t < p };
            if !ordered {
                return Err(OdeError::InvalidOption(ParamError::new(
                    "ode.t_eval",
                    t,
                    "times strictly monotonic in the direction of integration",
                )));
            }
        }
        prev = Some(t);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::exp;
    use crate::ode::EventFn;
    use crate::ode::test_support::*;

    /// Largest error over the output points of an adaptive solve.
    fn adaptive_error<const N: usize>(
        f: fn(f64, &[f64; N], &mut [f64; N]),
        y0: [f64; N],
        t_end: f64,
        exact: fn(f64) -> [f64; N],
        tol: f64,
    ) -> f64 {
        let mut sys = f;
        let sol = solve(&mut sys, (0.0, t_end), y0, opts(tol), &mut [], None).unwrap();
        sol.t
            .iter()
            .zip(&sol.y)
            .map(|(&t, y)| max_abs_diff(y, &exact(t)))
            .fold(0.0, f64::max)
    }

    fn decay_exact(t: f64) -> [f64; 1] {
        [exp(-t)]
    }

    #[test]
    fn adaptive_error_on_decay_tracks_tolerance() {
        let tols = [1e-3, 1e-6, 1e-9];
        let errs: Vec<f64> = tols
            .iter()
            .map(|&tol| adaptive_error(decay, [1.0], 5.0, decay_exact, tol))
            .collect();
        for (e, tol) in errs.iter().zip(tols) {
            assert!(*e <= 100.0 * tol, "error {e} at tol {tol}");
        }
        assert!(errs[0] > errs[1] && errs[1] > errs[2], "{errs:?}");
    }

    #[test]
    fn adaptive_error_on_oscillator_tracks_tolerance() {
        let tols = [1e-3, 1e-6, 1e-9];
        let errs: Vec<f64> = tols
            .iter()
            .map(|&tol| adaptive_error(oscillator, [1.0, 0.0], 10.0, oscillator_exact, tol))
            .collect();
        for (e, tol) in errs.iter().zip(tols) {
            assert!(*e <= 100.0 * tol, "error {e} at tol {tol}");
        }
        assert!(errs[0] > errs[1] && errs[1] > errs[2], "{errs:?}");
    }

    #[test]
    fn t_eval_outputs_exactly_those_times() {
        let mut sys = decay;
        let te: Vec<f64> = (0..=10).map(|k| 0.5 * k as f64).collect();
        let sol = solve(&mut sys, (0.0, 5.0), [1.0], opts(1e-8), &mut [], Some(&te)).unwrap();
        assert_eq!(sol.t, te);
        for (t, y) in sol.t.iter().zip(&sol.y) {
            assert!((y[0] - exp(-t)).abs() < 1e-7, "{t} {y:?}");
        }
    }

    #[test]
    fn t_eval_must_be_sorted_and_inside_the_span() {
        let mut sys = decay;
        for te in [&[0.0, 2.0, 1.0][..], &[0.0, 6.0], &[0.5, 0.5], &[f64::NAN]] {
            let err =
                solve(&mut sys, (0.0, 5.0), [1.0], opts(1e-3), &mut [], Some(te)).unwrap_err();
            assert!(
                matches!(err, OdeError::InvalidOption(p) if p.name == "ode.t_eval"),
                "{err:?}"
            );
        }
    }

    #[test]
    fn unicycle_follows_the_exact_arc() {
        let (v, w) = (1.0, 0.5);
        let p0 = [0.0, 0.0, 0.3];
        let tol = 1e-6;
        let mut sys = Unicycle { v, w };
        let sol = solve(&mut sys, (0.0, 20.0), p0, opts(tol), &mut [], None).unwrap();
        let worst = sol
            .t
            .iter()
            .zip(&sol.y)
            .map(|(&t, y)| max_abs_diff(y, &arc(p0, v, w, t)))
            .fold(0.0, f64::max);
        assert!(worst < 50.0 * tol, "arc error {worst}");
        // At the defaults the error stays at the default tolerances' level.
        let sol = solve(
            &mut sys,
            (0.0, 20.0),
            p0,
            OdeOptions::default(),
            &mut [],
            None,
        )
        .unwrap();
        let end = sol.y.last().unwrap();
        let err = max_abs_diff(end, &arc(p0, v, w, 20.0));
        assert!(err < 0.05, "default-tolerance arc error {err}");
    }

    #[test]
    fn backward_integration_runs_time_in_reverse() {
        let mut sys = decay;
        let sol = solve(&mut sys, (0.0, -2.0), [1.0], opts(1e-8), &mut [], None).unwrap();
        assert!(sol.t.windows(2).all(|w| w[1] < w[0]));
        assert_eq!(sol.t.last(), Some(&-2.0));
        assert!((sol.y.last().unwrap()[0] - exp(2.0)).abs() < 1e-6);
        let mid = sol.sample(-1.0).unwrap()[0];
        assert!((mid - exp(1.0)).abs() < 1e-6, "{mid}");
        assert_eq!(sol.sample(0.5), None);
        // An event on the way back: y = 4 at t = -ln 4.
        let mut four = EventFn::new(|_t: f64, y: &[f64; 1]| y[0] - 4.0).with_terminal(true);
        let sol = solve(
            &mut sys,
            (0.0, -5.0),
            [1.0],
            opts(1e-8),
            &mut [&mut four],
            None,
        )
        .unwrap();
        assert_eq!(sol.status, Status::TerminalEvent);
        assert!((sol.t_events[0][0] + libm::log(4.0)).abs() < 1e-6);
    }

    #[test]
    fn empty_span_returns_the_initial_point() {
        let mut sys = decay;
        let sol = solve(&mut sys, (1.0, 1.0), [3.0], opts(1e-3), &mut [], None).unwrap();
        assert_eq!(sol.t, [1.0]);
        assert_eq!(sol.y, [[3.0]]);
        assert_eq!(sol.status, Status::Finished);
        assert_eq!(sol.sample(1.0), Some([3.0]));
        assert_eq!(sol.stats.naccept, 0);
    }

    #[test]
    fn span_must_be_finite() {
        let mut sys = decay;
        let err = solve(
            &mut sys,
            (0.0, f64::INFINITY),
            [1.0],
            opts(1e-3),
            &mut [],
            None,
        )
        .unwrap_err();
        assert!(matches!(err, OdeError::InvalidSpan { .. }), "{err:?}");
    }
}
