//! Event functions ([`Event`], [`EventFn`]), the crossing [`Direction`] and the located
//! crossing ([`EventHit`]).

/// Most interior points at which one event is evaluated in one step
/// ([`Event::max_interval`]); a longer step is checked at this many evenly spaced points.
pub const MAX_EVENT_CHECKS: usize = 1 << 16;

/// Which sign changes of an event function count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Direction {
    /// Both directions (scipy's `direction = 0`).
    #[default]
    Any,
    /// From negative to non-negative (scipy's `direction > 0`).
    Rising,
    /// From positive to non-positive (scipy's `direction < 0`).
    Falling,
}

impl Direction {
    /// Whether a crossing in direction `crossing` (`Rising` or `Falling`) counts.
    pub fn accepts(self, crossing: Direction) -> bool {
        self == Direction::Any || self == crossing
    }
}

/// An event: a scalar function of time and state whose zero crossings the integrator
/// locates (scipy's `events`, MATLAB's `Events` option).
pub trait Event<const N: usize> {
    /// The event function `g(t, y)`; an event is a sign change of it. `t` in seconds.
    fn value(&mut self, t: f64, y: &[f64; N]) -> f64;
    /// Which crossings count; default [`Direction::Any`].
    fn direction(&self) -> Direction {
        Direction::Any
    }
    /// Whether a crossing ends the integration; default `false`.
    fn terminal(&self) -> bool {
        false
    }
    /// The longest time (s) the integrator may leave between two evaluations of this event
    /// inside one step; default infinity: only the step ends, as in scipy and MATLAB. A step
    /// longer than a finite, positive value also has the event evaluated at evenly spaced
    /// interior points of its interpolant (at most [`MAX_EVENT_CHECKS`] per step), so a
    /// crossing and a crossing back further apart than this are both seen, however long the
    /// step. The interior checks cost event evaluations only, no right-hand side.
    fn max_interval(&self) -> f64 {
        f64::INFINITY
    }
}

/// An [`Event`] made from a closure `FnMut(f64, &[f64; N]) -> f64`.
///
/// ```
/// use vff_core::ode::{Direction, Event, EventFn};
/// // Stop when the height y[0] comes down through zero.
/// let mut ground = EventFn::new(|_t: f64, y: &[f64; 2]| y[0])
///     .with_direction(Direction::Falling)
///     .with_terminal(true);
/// assert!(ground.terminal());
/// assert_eq!(ground.value(0.0, &[3.0, 0.0]), 3.0);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct EventFn<F> {
    f: F,
    direction: Direction,
    terminal: bool,
    max_interval: f64,
}

impl<F> EventFn<F> {
    /// A non-terminal event in either direction.
    pub fn new(f: F) -> Self {
        Self {
            f,
            direction: Direction::Any,
            terminal: false,
            max_interval: f64::INFINITY,
        }
    }

    /// The same event counting only crossings in `direction`.
    pub fn with_direction(mut self, direction: Direction) -> Self {
        self.direction = direction;
        self
    }

    /// The same event, terminal or not.
    pub fn with_terminal(mut self, terminal: bool) -> Self {
        self.terminal = terminal;
        self
    }

    /// The same event, also checked inside steps longer than `seconds`
    /// ([`Event::max_interval`]).
    pub fn with_max_interval(mut self, seconds: f64) -> Self {
        self.max_interval = seconds;
        self
    }
}

impl<F, const N: usize> Event<N> for EventFn<F>
where
    F: FnMut(f64, &[f64; N]) -> f64,
{
    fn value(&mut self, t: f64, y: &[f64; N]) -> f64 {
        (self.f)(t, y)
    }
    fn direction(&self) -> Direction {
        self.direction
    }
    fn terminal(&self) -> bool {
        self.terminal
    }
    fn max_interval(&self) -> f64 {
        self.max_interval
    }
}

/// One located event crossing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventHit<const N: usize> {
    /// Index of the event in the slice given to the integrator.
    pub index: usize,
    /// Time of the crossing, s.
    pub t: f64,
    /// State at the crossing (from the dense interpolant).
    pub y: [f64; N],
    /// The observed crossing direction ([`Direction::Rising`] or [`Direction::Falling`]).
    pub direction: Direction,
    /// Whether the event is terminal (then it ended the integration).
    pub terminal: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::test_support::*;
    use crate::ode::{OdeError, OdeOptions, Status, solve};
    use alloc::vec::Vec;
    use core::f64::consts::PI;

    #[test]
    fn terminal_ground_hit_matches_the_analytic_time() {
        let (h0, v0) = (10.0, 5.0);
        let exact = (v0 + libm::sqrt(v0 * v0 + 2.0 * G * h0)) / G;
        let mut sys = ballistic;
        let mut ground = EventFn::new(|_t: f64, y: &[f64; 2]| y[0])
            .with_direction(Direction::Falling)
            .with_terminal(true);
        let sol = solve(
            &mut sys,
            (0.0, 100.0),
            [h0, v0],
            OdeOptions::default(),
            &mut [&mut ground],
            None,
        )
        .unwrap();
        assert_eq!(sol.status, Status::TerminalEvent);
        assert_eq!(sol.message, "A termination event occurred.");
        assert_eq!(sol.t_events[0].len(), 1);
        assert!(
            (sol.t_events[0][0] - exact).abs() < 1e-9,
            "{}",
            sol.t_events[0][0]
        );
        // The run ends at the crossing.
        assert_eq!(*sol.t.last().unwrap(), sol.t_events[0][0]);
        assert!(sol.y.last().unwrap()[0].abs() < 1e-9);
        assert!((sol.y_events[0][0][1] - (v0 - G * exact)).abs() < 1e-9);
        assert_eq!(sol.dense.t_end(), sol.t_events[0][0]);
        assert_eq!(sol.sample(exact + 0.1), None);
        let hit = sol.events[0];
        assert_eq!(
            (hit.index, hit.direction, hit.terminal),
            (0, Direction::Falling, true)
        );
    }

    /// Crossings of height 11 m (apex is 10 + 25 / (2 g) = 11.27 m) filtered by direction.
    fn level_crossings(direction: Direction) -> Vec<f64> {
        let mut sys = ballistic;
        let mut level = EventFn::new(|_t: f64, y: &[f64; 2]| y[0] - 11.0).with_direction(direction);
        let sol = solve(
            &mut sys,
            (0.0, 2.0),
            [10.0, 5.0],
            // Crossings are seen as sign changes over a step: with steps longer than the
            // time spent above 11 m both would be missed, so bound the step.
            OdeOptions {
                max_step: 0.1,
                ..OdeOptions::default()
            },
            &mut [&mut level],
            None,
        )
        .unwrap();
        assert_eq!(sol.status, Status::Finished);
        sol.t_events[0].clone()
    }

    #[test]
    fn event_direction_filters_crossings() {
        // 10 + 5 t - g t^2 / 2 = 11.
        let disc = libm::sqrt(25.0 - 2.0 * G);
        let (up, down) = ((5.0 - disc) / G, (5.0 + disc) / G);
        let any = level_crossings(Direction::Any);
        let rising = level_crossings(Direction::Rising);
        let falling = level_crossings(Direction::Falling);
        assert_eq!(any.len(), 2, "{any:?}");
        assert!(
            (any[0] - up).abs() < 1e-9 && (any[1] - down).abs() < 1e-9,
            "{any:?}"
        );
        assert_eq!(rising.len(), 1);
        assert!((rising[0] - up).abs() < 1e-9);
        assert_eq!(falling.len(), 1);
        assert!((falling[0] - down).abs() < 1e-9);
    }

    #[test]
    fn non_terminal_event_records_every_zero_of_sine() {
        // x = sin t starts at zero: that zero does not count.
        let mut sys = oscillator;
        let mut zero = EventFn::new(|_t: f64, y: &[f64; 2]| y[0]);
        let sol = solve(
            &mut sys,
            (0.0, 10.0),
            [0.0, 1.0],
            opts(1e-8),
            &mut [&mut zero],
            None,
        )
        .unwrap();
        assert_eq!(sol.status, Status::Finished);
        let ts = &sol.t_events[0];
        assert_eq!(ts.len(), 3, "{ts:?}");
        for (k, t) in ts.iter().enumerate() {
            assert!((t - (k + 1) as f64 * PI).abs() < 1e-6, "{ts:?}");
        }
        let dirs: Vec<Direction> = sol.events.iter().map(|h| h.direction).collect();
        assert_eq!(
            dirs,
            [Direction::Falling, Direction::Rising, Direction::Falling]
        );
        assert_eq!(sol.t.last(), Some(&10.0));
    }

    #[test]
    fn several_events_are_reported_in_time_order_up_to_the_terminal_one() {
        let mut sys = ballistic;
        // Height 10.5 m on the way up and down, then the ground (terminal), then never -1 m.
        let mut level = EventFn::new(|_t: f64, y: &[f64; 2]| y[0] - 10.5);
        let mut ground = EventFn::new(|_t: f64, y: &[f64; 2]| y[0]).with_terminal(true);
        let mut below = EventFn::new(|_t: f64, y: &[f64; 2]| y[0] + 1.0);
        let sol = solve(
            &mut sys,
            (0.0, 100.0),
            [10.0, 5.0],
            OdeOptions {
                max_step: 10.0,
                ..OdeOptions::default()
            },
            &mut [&mut below, &mut level, &mut ground],
            None,
        )
        .unwrap();
        let order: Vec<usize> = sol.events.iter().map(|h| h.index).collect();
        assert_eq!(order, [1, 1, 2]);
        assert!(sol.t_events[0].is_empty());
        assert!(sol.events.windows(2).all(|w| w[0].t < w[1].t));
    }

    #[test]
    fn nan_event_value_is_an_error() {
        let mut sys = decay;
        let mut bad = EventFn::new(|t: f64, _y: &[f64; 1]| if t > 0.3 { f64::NAN } else { 1.0 });
        let err = solve(
            &mut sys,
            (0.0, 1.0),
            [1.0],
            opts(1e-3),
            &mut [&mut bad],
            None,
        )
        .unwrap_err();
        assert!(
            matches!(err, OdeError::NonFiniteEvent { index: 0, t } if t > 0.3),
            "{err:?}"
        );
    }

    #[test]
    fn interior_checks_see_a_crossing_and_back_inside_one_long_step() {
        // The oscillator at loose tolerances takes steps of about a second. A level between
        // the highest x at a step end and the highest x between the step ends is crossed
        // twice inside one step: checked at the step ends only, the excursion is missed;
        // with a 0.02 s interval both crossings are seen, and the integration itself is
        // unchanged.
        let run = |level: f64, interval: f64| {
            let mut sys = oscillator;
            let mut high =
                EventFn::new(move |_t: f64, y: &[f64; 2]| y[0] - level).with_max_interval(interval);
            solve(
                &mut sys,
                (0.5, 8.0),
                [libm::cos(0.5), -libm::sin(0.5)],
                opts(1e-2),
                &mut [&mut high],
                None,
            )
            .unwrap()
        };
        let probe = run(2.0, f64::INFINITY);
        assert!(
            probe.t.windows(2).all(|w| w[1] - w[0] > 0.05),
            "{:?}",
            probe.t
        );
        let fine = |k: usize| 0.5 + 1e-4 * k as f64;
        let x_at = |t: f64| probe.sample(t.min(8.0)).unwrap()[0];
        let top = (0..=75_000).map(|k| x_at(fine(k))).fold(f64::MIN, f64::max);
        let top_at_ends = probe.y.iter().map(|y| y[0]).fold(f64::MIN, f64::max);
        assert!(top - top_at_ends > 1e-3, "{top} {top_at_ends}");
        let level = 0.5 * (top + top_at_ends);
        let plain = run(level, f64::INFINITY);
        let checked = run(level, 0.02);
        assert!(plain.t_events[0].is_empty(), "{:?}", plain.t_events);
        assert_eq!(checked.stats, plain.stats);
        assert_eq!(checked.t, plain.t);
        // The crossings of the computed solution, found by sampling its dense output finely.
        let mut expected = Vec::new();
        let mut prev = x_at(fine(0)) - level;
        for k in 1..=75_000 {
            let g = x_at(fine(k)) - level;
            if (prev < 0.0) != (g < 0.0) {
                expected.push(fine(k));
            }
            prev = g;
        }
        assert_eq!(expected.len(), 2, "{expected:?}");
        let ts = &checked.t_events[0];
        assert_eq!(ts.len(), 2, "{ts:?}");
        for (t, e) in ts.iter().zip(&expected) {
            assert!((t - e).abs() < 2e-4, "{ts:?} vs {expected:?}");
        }
        let dirs: Vec<Direction> = checked.events.iter().map(|h| h.direction).collect();
        assert_eq!(dirs, [Direction::Rising, Direction::Falling]);
    }
}
