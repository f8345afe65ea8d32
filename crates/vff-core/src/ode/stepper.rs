//! The reusable adaptive stepper [`Rk23`] and what its calls return.

use alloc::vec::Vec;

use super::dense::DenseStep;
use super::events::{Direction, Event, EventHit, MAX_EVENT_CHECKS};
use super::numerics::{brent, error_norm, eval, first_nonfinite, inv_cbrt, ratio, rhs, rms};
use super::options::{OdeError, OdeOptions, Settings};
use super::{A21, A32, B1, B2, B3, C2, C3, MAX_FACTOR, MIN_FACTOR, OdeSystem, SAFETY, Stats};
use crate::error::ParamError;
use crate::math::powf;

/// What one [`Rk23::step`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    /// A step was accepted; the bound is not reached yet.
    Running,
    /// The bound is reached (by this step, or already before: then no step was taken).
    Finished,
}

/// What one [`Rk23::step_events`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stepped<const N: usize> {
    /// A step was accepted and no terminal event crossed in it; the bound is not reached.
    Running,
    /// The bound is reached (by this step, or already before: then no step was taken).
    Finished,
    /// A terminal event crossed in the step; the stepper now sits at the crossing, and the
    /// last step's interpolant ends there.
    Event(EventHit<N>),
}

/// How an [`Rk23::advance_to`] call ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Advance<const N: usize> {
    /// The target time was reached exactly.
    Reached,
    /// A terminal event stopped the integration; the stepper now sits at the crossing.
    Event(EventHit<N>),
}

// ---------------------------------------------------------------------------------------
// The stepper.
// ---------------------------------------------------------------------------------------

/// A located root, before it becomes an [`EventHit`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Root {
    t: f64,
    index: usize,
    direction: Direction,
}

/// The reusable adaptive RK23 stepper for an `N`-component state.
///
/// Create it once with [`Rk23::new`], start an integration with [`Rk23::reset`], then drive
/// it with [`Rk23::step`], [`Rk23::advance_to`] or [`Rk23::step_fixed`]. No call allocates,
/// except that event bookkeeping grows once to the largest number of events passed.
///
/// ```
/// use vff_core::ode::{Advance, OdeOptions, Rk23};
/// # fn main() -> Result<(), vff_core::ode::OdeError> {
/// let mut decay = |_t: f64, y: &[f64; 1], dydt: &mut [f64; 1]| dydt[0] = -y[0];
/// let mut rk = Rk23::new(OdeOptions::with_tolerances(1e-6, 1e-9))?;
/// rk.reset(&mut decay, 0.0, [1.0], f64::INFINITY)?;
/// for k in 1..=20 {
///     let t_end = 0.05 * k as f64;
///     assert_eq!(rk.advance_to(&mut decay, t_end, &mut [])?, Advance::Reached);
///     assert_eq!(rk.t(), t_end);
/// }
/// assert!((rk.y()[0] - vff_core::math::exp(-1.0)).abs() < 1e-6);
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone)]
pub struct Rk23<const N: usize> {
    options: OdeOptions<N>,
    cfg: Settings<N>,
    initialized: bool,
    pub(super) t: f64,
    pub(super) y: [f64; N],
    /// Slope at `(t, y)` (first same as last).
    f: [f64; N],
    t_bound: f64,
    /// `+1.0` forward, `-1.0` backward.
    pub(super) direction: f64,
    /// Proposed size of the next step (absolute), once known.
    h_abs: Option<f64>,
    pub(super) dense: Option<DenseStep<N>>,
    pub(super) stats: Stats,
    /// Step attempts counted against `max_steps`.
    attempts: usize,
    k: [[f64; N]; 4],
    y_new: [f64; N],
    tmp: [f64; N],
    g_old: Vec<f64>,
    g_new: Vec<f64>,
    /// Whether `g_old` holds the events' values at the current point (for `step_events`).
    events_armed: bool,
    roots: Vec<Root>,
}

impl<const N: usize> Rk23<N> {
    /// A stepper with validated `options`; it has no state until [`Rk23::reset`].
    pub fn new(options: OdeOptions<N>) -> Result<Self, ParamError> {
        let cfg = options.settings()?;
        Ok(Self {
            options,
            cfg,
            initialized: false,
            t: 0.0,
            y: [0.0; N],
            f: [0.0; N],
            t_bound: 0.0,
            direction: 1.0,
            h_abs: None,
            dense: None,
            stats: Stats::default(),
            attempts: 0,
            k: [[0.0; N]; 4],
            y_new: [0.0; N],
            tmp: [0.0; N],
            g_old: Vec::new(),
            g_new: Vec::new(),
            events_armed: false,
            roots: Vec::new(),
        })
    }

    /// Start a new integration at time `t0` (s) from `y0` towards `t_bound` (s, may be
    /// infinite), which fixes the direction (`t_bound == t0` counts as forward). Evaluates
    /// the slope at the start (one evaluation) and clears the stats. On error the stepper is
    /// left without state.
    pub fn reset<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        t0: f64,
        y0: [f64; N],
        t_bound: f64,
    ) -> Result<(), OdeError> {
        self.initialized = false;
        if !t0.is_finite() || t_bound.is_nan() {
            return Err(OdeError::InvalidSpan { t0, t1: t_bound });
        }
        if let Some(component) = first_nonfinite(&y0) {
            return Err(OdeError::NonFiniteInitialState {
                t: t0,
                component,
                value: y0.get(component).copied().unwrap_or(f64::NAN),
            });
        }
        self.stats = Stats::default();
        self.attempts = 0;
        self.dense = None;
        self.events_armed = false;
        self.h_abs = self.cfg.first_step;
        self.t = t0;
        self.y = y0;
        self.t_bound = t_bound;
        self.direction = if t_bound >= t0 { 1.0 } else { -1.0 };
        self.f = eval(sys, &mut self.stats, t0, &y0)?;
        self.initialized = true;
        Ok(())
    }

    /// Replace the current state by `(t, y)` (e.g. after a discontinuity), keeping the
    /// direction, bound, step-size proposal and stats. Evaluates the slope there (one
    /// evaluation) and forgets the last step's interpolant.
    pub fn set_state<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        y: [f64; N],
    ) -> Result<(), OdeError> {
        if !self.initialized {
            return Err(OdeError::NotInitialized);
        }
        if !t.is_finite() {
            return Err(OdeError::InvalidSpan {
                t0: t,
                t1: self.t_bound,
            });
        }
        if let Some(component) = first_nonfinite(&y) {
            return Err(OdeError::NonFiniteInitialState {
                t,
                component,
                value: y.get(component).copied().unwrap_or(f64::NAN),
            });
        }
        let f = eval(sys, &mut self.stats, t, &y)?;
        self.t = t;
        self.y = y;
        self.f = f;
        self.dense = None;
        self.events_armed = false;
        Ok(())
    }

    /// Re-evaluate the slope at the current point (one evaluation). Call it whenever the
    /// system's right-hand side changed (a new drive command): the stored first-same-as-last
    /// slope belongs to the old one.
    pub fn refresh<S: OdeSystem<N> + ?Sized>(&mut self, sys: &mut S) -> Result<(), OdeError> {
        if !self.initialized {
            return Err(OdeError::NotInitialized);
        }
        self.f = eval(sys, &mut self.stats, self.t, &self.y)?;
        Ok(())
    }

    /// The options the stepper was built with.
    pub fn options(&self) -> &OdeOptions<N> {
        &self.options
    }

    /// Whether [`Rk23::reset`] has succeeded.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// Current time, s.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Current state.
    pub fn y(&self) -> &[f64; N] {
        &self.y
    }

    /// Slope `f(t, y)` at the current point, state units per second.
    pub fn dydt(&self) -> &[f64; N] {
        &self.f
    }

    /// The bound steps are clipped to, s.
    pub fn t_bound(&self) -> f64 {
        self.t_bound
    }

    /// `+1.0` when integrating forward in time, `-1.0` backward.
    pub fn direction(&self) -> f64 {
        self.direction
    }

    /// Signed size of the last accepted step (s), if any since the last reset or set_state
    /// (shortened to the crossing after a terminal-event stop).
    pub fn h_last(&self) -> Option<f64> {
        self.dense.as_ref().map(|d| d.h)
    }

    /// Proposed absolute size of the next step (s), once known.
    pub fn h_next(&self) -> Option<f64> {
        self.h_abs
    }

    /// The interpolant of the last accepted step.
    pub fn dense(&self) -> Option<&DenseStep<N>> {
        self.dense.as_ref()
    }

    /// The state at `t` (s) from the last step's interpolant, or `None` outside that step.
    pub fn interpolate(&self, t: f64) -> Option<[f64; N]> {
        let d = self.dense.as_ref()?;
        d.contains(t).then(|| d.eval(t))
    }

    /// Work counters accumulated since the last [`Rk23::reset`] (or [`Rk23::reset_stats`]).
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Zero the work counters.
    pub fn reset_stats(&mut self) {
        self.stats = Stats::default();
    }

    /// Take one adaptive step towards the bound (rejected attempts are retried inside, all
    /// counted against `max_steps`). Returns [`StepStatus::Finished`] when the bound is
    /// reached, without stepping if it already was.
    pub fn step<S: OdeSystem<N> + ?Sized>(&mut self, sys: &mut S) -> Result<StepStatus, OdeError> {
        if !self.initialized {
            return Err(OdeError::NotInitialized);
        }
        if self.direction * (self.t - self.t_bound) >= 0.0 {
            return Ok(StepStatus::Finished);
        }
        let proposal = match self.h_abs {
            Some(h) => h,
            None => {
                let h = self.initial_step(sys);
                self.h_abs = Some(h);
                h
            }
        };
        let t = self.t;
        let min_step = 10.0 * (libm::nextafter(t, self.direction * f64::INFINITY) - t).abs();
        let start = if proposal > self.cfg.max_step {
            self.cfg.max_step
        } else if proposal < min_step {
            min_step
        } else {
            proposal
        };
        let mut h_abs = start;
        let mut rejected = false;
        let mut non_finite: Option<OdeError> = None;
        loop {
            if h_abs.is_nan() || h_abs < min_step {
                return Err(non_finite.unwrap_or(OdeError::StepSizeTooSmall { t, h: h_abs }));
            }
            if self.attempts >= self.cfg.max_steps {
                return Err(OdeError::MaxStepsExceeded {
                    t,
                    max_steps: self.cfg.max_steps,
                });
            }
            self.attempts += 1;
            let mut t_new = t + self.direction * h_abs;
            if !t_new.is_finite() {
                // Only with an unbounded span and an ever-growing step: stay representable.
                t_new = self.direction * f64::MAX;
            }
            let clipped = self.direction * (t_new - self.t_bound) > 0.0;
            if clipped {
                t_new = self.t_bound;
            }
            let h = t_new - t;
            if h == 0.0 {
                // t is the largest finite number: there is nowhere left to go.
                return Err(OdeError::StepSizeTooSmall { t, h });
            }
            let h_try = h.abs();
            let bad = self.trial(sys, h, t_new);
            if bad.is_some() {
                self.stats.nreject += 1;
                non_finite = bad;
                h_abs = h_try * MIN_FACTOR;
                rejected = true;
                continue;
            }
            non_finite = None;
            let norm = error_norm(&self.k, h, &self.y, &self.y_new, &self.cfg);
            if norm < 1.0 {
                let mut factor = if norm == 0.0 {
                    MAX_FACTOR
                } else {
                    MAX_FACTOR.min(SAFETY * inv_cbrt(norm))
                };
                if rejected {
                    factor = factor.min(1.0);
                }
                let mut next = h_try * factor;
                if clipped && !rejected {
                    // A step shortened to hit the bound says nothing against the size that
                    // was planned; keep it for the next interval.
                    next = next.max(start);
                }
                self.accept(t_new, next);
                return Ok(if self.direction * (self.t - self.t_bound) >= 0.0 {
                    StepStatus::Finished
                } else {
                    StepStatus::Running
                });
            }
            self.stats.nreject += 1;
            h_abs = h_try * MIN_FACTOR.max(SAFETY * inv_cbrt(norm));
            rejected = true;
        }
    }

    /// Take one step of exactly `h` seconds (signed) without error control or bound, e.g.
    /// to measure the order of the method. Returns the error estimate's norm (the quantity
    /// the adaptive step compares with 1). The step-size proposal is not changed. A `h`
    /// that is not finite or too small to change `t` gives [`OdeError::InvalidOption`]
    /// naming `"ode.fixed_step"`; a non-finite stage or state is an error at once (there is
    /// no smaller step to retry with).
    pub fn step_fixed<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        h: f64,
    ) -> Result<f64, OdeError> {
        if !self.initialized {
            return Err(OdeError::NotInitialized);
        }
        let t_new = self.t + h;
        if !h.is_finite() || !t_new.is_finite() || t_new == self.t {
            return Err(OdeError::InvalidOption(ParamError::new(
                "ode.fixed_step",
                h,
                "a finite step that changes t",
            )));
        }
        let h = t_new - self.t;
        if let Some(e) = self.trial(sys, h, t_new) {
            return Err(e);
        }
        let norm = error_norm(&self.k, h, &self.y, &self.y_new, &self.cfg);
        let keep = self.h_abs;
        self.accept(t_new, 0.0);
        self.h_abs = keep;
        Ok(norm)
    }

    /// Integrate until exactly `t_end` (s; the last step is clipped to it), or until a
    /// terminal event among `events` crosses. Non-terminal events are located but not
    /// reported; use [`Rk23::advance_to_with`] to see them. At most `max_steps` attempts.
    pub fn advance_to<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        t_end: f64,
        events: &mut [&mut dyn Event<N>],
    ) -> Result<Advance<N>, OdeError> {
        self.advance_to_with(sys, t_end, events, |_| {})
    }

    /// [`Rk23::advance_to`], calling `on_event` for every crossing located (terminal or not)
    /// in time order. After a terminal event the stepper sits at the crossing (state from
    /// the interpolant, slope re-evaluated: one evaluation), so a later call continues from
    /// there. Event functions are evaluated afresh at the start of each call; a zero there
    /// does not trigger.
    pub fn advance_to_with<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        t_end: f64,
        events: &mut [&mut dyn Event<N>],
        on_event: impl FnMut(&EventHit<N>),
    ) -> Result<Advance<N>, OdeError> {
        self.advance_to_observed(sys, t_end, events, on_event, |_| {})
    }

    /// [`Rk23::advance_to_with`], also calling `on_step` with the dense interpolant of every
    /// accepted step (the last one cut at a terminal event's crossing), so that a caller can
    /// keep the dense output of a long run made of many `advance_to` calls.
    pub fn advance_to_observed<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        t_end: f64,
        events: &mut [&mut dyn Event<N>],
        mut on_event: impl FnMut(&EventHit<N>),
        mut on_step: impl FnMut(&DenseStep<N>),
    ) -> Result<Advance<N>, OdeError> {
        if !self.initialized {
            return Err(OdeError::NotInitialized);
        }
        if !t_end.is_finite() || self.direction * (t_end - self.t) < 0.0 {
            return Err(OdeError::InvalidSpan {
                t0: self.t,
                t1: t_end,
            });
        }
        self.t_bound = t_end;
        self.attempts = 0;
        self.init_events(events)?;
        self.events_armed = true;
        while self.direction * (self.t - t_end) < 0.0 {
            let _status = self.step(sys)?;
            if !events.is_empty()
                && let Some(hit) = self.detect_events(events, &mut on_event)?
            {
                self.stop_at(&hit);
                if let Some(d) = self.dense.as_ref() {
                    on_step(d);
                }
                self.f = eval(sys, &mut self.stats, self.t, &self.y)?;
                return Ok(Advance::Event(hit));
            }
            if let Some(d) = self.dense.as_ref() {
                on_step(d);
            }
        }
        Ok(Advance::Reached)
    }

    /// One adaptive step toward the bound given to [`Rk23::reset`] ([`Rk23::step`]), with
    /// `events` located in it: `on_event` sees every crossing (terminal or not) in time
    /// order, and a terminal one stops the stepper at the crossing (state from the
    /// interpolant, slope re-evaluated: one evaluation), as [`Rk23::advance_to`] does.
    ///
    /// This is the way to run one integration over a whole span and sample it, as
    /// `solve_ivp(t_eval=...)` does: call it until it returns [`Stepped::Finished`] or an
    /// event, and read the output times that fall in each step from [`Rk23::dense`]. No step
    /// is cut short except at the bound, so the step sequence is scipy's.
    ///
    /// Pass the same events on every call. They are evaluated afresh at the current point
    /// on the first call after [`Rk23::reset`], [`Rk23::set_state`], a terminal stop, or
    /// when their number changes; a zero there does not trigger. Step attempts count
    /// against `max_steps` since the last reset.
    ///
    /// ```
    /// use vff_core::ode::{Direction, EventFn, OdeOptions, Rk23, Stepped};
    /// # fn main() -> Result<(), vff_core::ode::OdeError> {
    /// // A ball dropped from 5 m: y = [height, vertical speed]; sample it every 0.25 s.
    /// let mut ball = |_t: f64, y: &[f64; 2], d: &mut [f64; 2]| *d = [y[1], -9.81];
    /// let mut ground = EventFn::new(|_t: f64, y: &[f64; 2]| y[0])
    ///     .with_direction(Direction::Falling)
    ///     .with_terminal(true);
    /// let mut rk = Rk23::new(OdeOptions::default())?;
    /// rk.reset(&mut ball, 0.0, [5.0, 0.0], 10.0)?;
    /// let (mut samples, mut next) = (Vec::new(), 0.25);
    /// let hit = loop {
    ///     let stepped = rk.step_events(&mut ball, &mut [&mut ground], |_| {})?;
    ///     let step = *rk.dense().expect("a step was taken");
    ///     while next <= step.t_end() {
    ///         samples.push(step.eval(next)[0]);
    ///         next += 0.25;
    ///     }
    ///     match stepped {
    ///         Stepped::Event(hit) => break hit,
    ///         Stepped::Finished => panic!("no ground"),
    ///         Stepped::Running => {}
    ///     }
    /// };
    /// assert!((hit.t - (2.0f64 * 5.0 / 9.81).sqrt()).abs() < 1e-9);
    /// assert_eq!(samples.len(), 4);
    /// assert!((samples[1] - (5.0 - 0.5 * 9.81 * 0.25)).abs() < 1e-9);
    /// # Ok(())
    /// # }
    /// ```
    pub fn step_events<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        events: &mut [&mut dyn Event<N>],
        mut on_event: impl FnMut(&EventHit<N>),
    ) -> Result<Stepped<N>, OdeError> {
        if !self.initialized {
            return Err(OdeError::NotInitialized);
        }
        if self.direction * (self.t - self.t_bound) >= 0.0 {
            return Ok(Stepped::Finished);
        }
        if !self.events_armed || self.g_old.len() != events.len() {
            self.init_events(events)?;
            self.events_armed = true;
        }
        let status = self.step(sys)?;
        if !events.is_empty()
            && let Some(hit) = self.detect_events(events, &mut on_event)?
        {
            self.stop_at(&hit);
            self.f = eval(sys, &mut self.stats, self.t, &self.y)?;
            return Ok(Stepped::Event(hit));
        }
        Ok(match status {
            StepStatus::Running => Stepped::Running,
            StepStatus::Finished => Stepped::Finished,
        })
    }

    // ---- internals ------------------------------------------------------------------

    /// One Bogacki–Shampine trial of signed size `h` ending at `t_new`: fills `k` and
    /// `y_new`. Returns the first non-finite value met, if any.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    fn trial<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &mut S,
        h: f64,
        t_new: f64,
    ) -> Option<OdeError> {
        let t = self.t;
        self.k[0] = self.f;
        for i in 0..N {
            self.tmp[i] = self.y[i] + h * A21 * self.k[0][i];
        }
        self.k[1] = rhs(sys, &mut self.stats, t + C2 * h, &self.tmp);
        for i in 0..N {
            self.tmp[i] = self.y[i] + h * A32 * self.k[1][i];
        }
        self.k[2] = rhs(sys, &mut self.stats, t + C3 * h, &self.tmp);
        for i in 0..N {
            self.y_new[i] =
                self.y[i] + h * (B1 * self.k[0][i] + B2 * self.k[1][i] + B3 * self.k[2][i]);
        }
        self.k[3] = rhs(sys, &mut self.stats, t_new, &self.y_new);
        if let Some(component) = first_nonfinite(&self.k[1]) {
            return Some(OdeError::NonFiniteDerivative {
                t: t + C2 * h,
                component,
            });
        }
        if let Some(component) = first_nonfinite(&self.k[2]) {
            return Some(OdeError::NonFiniteDerivative {
                t: t + C3 * h,
                component,
            });
        }
        if let Some(component) = first_nonfinite(&self.y_new) {
            return Some(OdeError::NonFiniteState {
                t: t_new,
                component,
            });
        }
        if let Some(component) = first_nonfinite(&self.k[3]) {
            return Some(OdeError::NonFiniteDerivative {
                t: t_new,
                component,
            });
        }
        None
    }

    /// Accept the trial in `k` / `y_new` ending at `t_new`; propose `h_next` next.
    fn accept(&mut self, t_new: f64, h_next: f64) {
        self.dense = Some(DenseStep::new(self.t, t_new, self.y, &self.k));
        self.t = t_new;
        self.y = self.y_new;
        self.f = self.k[3];
        self.h_abs = Some(h_next);
        self.stats.naccept += 1;
    }

    /// scipy's `select_initial_step` for an order-2 error estimator (one evaluation).
    #[allow(clippy::needless_range_loop)]
    fn initial_step<S: OdeSystem<N> + ?Sized>(&mut self, sys: &mut S) -> f64 {
        let interval = (self.t_bound - self.t).abs();
        let mut scale = [0.0; N];
        for i in 0..N {
            scale[i] = self.cfg.atol[i] + self.y[i].abs() * self.cfg.rtol;
        }
        let d0 = rms::<N>(|i| ratio(self.y[i], scale[i]));
        let d1 = rms::<N>(|i| ratio(self.f[i], scale[i]));
        let h0 = if d0.is_nan() || d1.is_nan() || d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(interval);
        let mut y1 = [0.0; N];
        for i in 0..N {
            y1[i] = self.y[i] + h0 * self.direction * self.f[i];
        }
        let f1 = rhs(sys, &mut self.stats, self.t + h0 * self.direction, &y1);
        let d2 = rms::<N>(|i| ratio(f1[i] - self.f[i], scale[i])) / h0;
        let h1 = if !d2.is_finite() {
            h0
        } else if d1 <= 1e-15 && d2 <= 1e-15 {
            1e-6f64.max(h0 * 1e-3)
        } else {
            powf(0.01 / d1.max(d2), 1.0 / 3.0)
        };
        (100.0 * h0).min(h1).min(interval).min(self.cfg.max_step)
    }

    /// Evaluate every event at the current point into `g_old`.
    pub(super) fn init_events(&mut self, events: &mut [&mut dyn Event<N>]) -> Result<(), OdeError> {
        self.g_old.clear();
        for (index, ev) in events.iter_mut().enumerate() {
            let g = ev.value(self.t, &self.y);
            if !g.is_finite() {
                return Err(OdeError::NonFiniteEvent { index, t: self.t });
            }
            self.g_old.push(g);
        }
        Ok(())
    }

    /// After an accepted step: find the crossings of `events` in it, report them in time
    /// order to `on_hit`, and return the first terminal one.
    pub(super) fn detect_events(
        &mut self,
        events: &mut [&mut dyn Event<N>],
        on_hit: &mut dyn FnMut(&EventHit<N>),
    ) -> Result<Option<EventHit<N>>, OdeError> {
        let Some(dense) = self.dense else {
            return Ok(None);
        };
        self.g_new.clear();
        self.roots.clear();
        let tol_abs = self.cfg.event_tol;
        for (index, ev) in events.iter_mut().enumerate() {
            let g_new = ev.value(self.t, &self.y);
            if !g_new.is_finite() {
                return Err(OdeError::NonFiniteEvent { index, t: self.t });
            }
            self.g_new.push(g_new);
            let g_old = self.g_old.get(index).copied().unwrap_or(g_new);
            // Evenly spaced interior checks when the event asks for them; the last piece
            // ends at the step end.
            let interval = ev.max_interval();
            let terminal = ev.terminal();
            let pieces = if interval > 0.0 && dense.h.abs() > interval {
                let n = libm::ceil(dense.h.abs() / interval);
                if n < MAX_EVENT_CHECKS as f64 {
                    n as usize
                } else {
                    MAX_EVENT_CHECKS
                }
            } else {
                1
            };
            let (mut ta, mut ga) = (dense.t_old, g_old);
            for j in 1..=pieces {
                let (tb, gb) = if j == pieces {
                    (dense.t_new, g_new)
                } else {
                    let tb = dense.t_old + dense.h * (j as f64 / pieces as f64);
                    let gb = ev.value(tb, &dense.eval(tb));
                    if !gb.is_finite() {
                        return Err(OdeError::NonFiniteEvent { index, t: tb });
                    }
                    (tb, gb)
                };
                let crossing = if ga < 0.0 && gb >= 0.0 {
                    Some(Direction::Rising)
                } else if ga > 0.0 && gb <= 0.0 {
                    Some(Direction::Falling)
                } else {
                    None
                };
                if let Some(crossing) = crossing
                    && ev.direction().accepts(crossing)
                {
                    let t_root = brent(|s| ev.value(s, &dense.eval(s)), ta, tb, ga, gb, tol_abs)
                        .map_err(|t| OdeError::NonFiniteEvent { index, t })?;
                    self.roots.push(Root {
                        t: t_root,
                        index,
                        direction: crossing,
                    });
                    if terminal {
                        break;
                    }
                }
                (ta, ga) = (tb, gb);
            }
        }
        core::mem::swap(&mut self.g_old, &mut self.g_new);
        let dir = self.direction;
        self.roots.sort_unstable_by(|a, b| {
            (dir * a.t)
                .total_cmp(&(dir * b.t))
                .then(a.index.cmp(&b.index))
        });
        for root in &self.roots {
            let terminal = events.get(root.index).is_some_and(|e| e.terminal());
            let y = if root.t == dense.t_new {
                self.y
            } else {
                dense.eval(root.t)
            };
            let hit = EventHit {
                index: root.index,
                t: root.t,
                y,
                direction: root.direction,
                terminal,
            };
            on_hit(&hit);
            if terminal {
                return Ok(Some(hit));
            }
        }
        Ok(None)
    }

    /// Move the current point back to a terminal event's crossing (slope not updated); the
    /// events' values at the old step end no longer belong to the current point.
    pub(super) fn stop_at(&mut self, hit: &EventHit<N>) {
        if let Some(d) = self.dense.as_mut() {
            d.truncate(hit.t);
        }
        self.t = hit.t;
        self.y = hit.y;
        self.events_armed = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::exp;
    use crate::ode::test_support::*;
    use crate::ode::{EventFn, solve};
    use alloc::format;
    use core::f64::consts::PI;

    /// Global error at the end of `n` fixed steps over `[0, t_end]`.
    fn fixed_step_error<const N: usize>(
        f: fn(f64, &[f64; N], &mut [f64; N]),
        y0: [f64; N],
        t_end: f64,
        exact: [f64; N],
        n: usize,
    ) -> f64 {
        let mut sys = f;
        let mut rk = Rk23::new(OdeOptions::default()).unwrap();
        rk.reset(&mut sys, 0.0, y0, t_end).unwrap();
        let h = t_end / n as f64;
        for _ in 0..n {
            let _ = rk.step_fixed(&mut sys, h).unwrap();
        }
        max_abs_diff(rk.y(), &exact)
    }

    fn observed_orders(errors: &[f64]) -> Vec<f64> {
        errors.windows(2).map(|w| libm::log2(w[0] / w[1])).collect()
    }

    #[test]
    fn fixed_steps_converge_with_order_three_on_decay() {
        let errors: Vec<f64> = [10, 20, 40, 80]
            .iter()
            .map(|&n| fixed_step_error(decay, [1.0], 1.0, [exp(-1.0)], n))
            .collect();
        for p in observed_orders(&errors) {
            assert!((2.7..=3.3).contains(&p), "order {p}, errors {errors:?}");
        }
    }

    #[test]
    fn fixed_steps_converge_with_order_three_on_oscillator() {
        let t_end = 2.0 * PI;
        let errors: Vec<f64> = [20, 40, 80, 160]
            .iter()
            .map(|&n| fixed_step_error(oscillator, [1.0, 0.0], t_end, [1.0, 0.0], n))
            .collect();
        for p in observed_orders(&errors) {
            assert!((2.7..=3.3).contains(&p), "order {p}, errors {errors:?}");
        }
    }

    #[test]
    fn fixed_step_error_estimate_shrinks_like_h_cubed() {
        // The embedded estimate is the local error of the order-2 formula: O(h^3).
        let mut sys = decay;
        let mut rk = Rk23::new(opts::<1>(1e-6)).unwrap();
        rk.reset(&mut sys, 0.0, [1.0], 1.0).unwrap();
        let e1 = rk.step_fixed(&mut sys, 0.1).unwrap();
        rk.reset(&mut sys, 0.0, [1.0], 1.0).unwrap();
        let e2 = rk.step_fixed(&mut sys, 0.05).unwrap();
        let p = libm::log2(e1 / e2);
        assert!((2.7..=3.3).contains(&p), "{e1} {e2} {p}");
    }

    /// Figures from scipy 1.17.1, `solve_ivp(..., method="RK23")`: number of output points,
    /// `nfev` and the final state.
    #[test]
    fn step_sequence_matches_scipy_rk23() {
        let mut sys = oscillator;
        for (tol, points, nfev, x_end) in [
            (1e-3, 27, 80, -0.8108761421609038),
            (1e-6, 247, 740, -0.8390464976064388),
            (1e-9, 2448, 7343, -0.8390715046998236),
        ] {
            let sol = solve(&mut sys, (0.0, 10.0), [1.0, 0.0], opts(tol), &mut [], None).unwrap();
            assert_eq!((sol.t.len(), sol.stats.nfev), (points, nfev), "tol {tol}");
            let x = sol.y.last().unwrap()[0];
            assert!((x - x_end).abs() < 1e-12, "tol {tol}: {x} vs {x_end}");
        }
        let mut sys = Unicycle { v: 1.0, w: 0.5 };
        let sol = solve(
            &mut sys,
            (0.0, 20.0),
            [0.0, 0.0, 0.3],
            OdeOptions::default(),
            &mut [],
            None,
        )
        .unwrap();
        assert_eq!((sol.t.len(), sol.stats.nfev), (39, 146));
        let end = sol.y.last().unwrap();
        assert!(
            max_abs_diff(end, &[-2.12658467, 3.19172198, 10.3]) < 1e-8,
            "{end:?}"
        );
        // Backward, and the blow-up of y' = y^2 (scipy: "Required step size is less than
        // spacing between numbers." at t = 1.0014235331124193 after 1091 evaluations).
        let mut sys = decay;
        let sol = solve(&mut sys, (0.0, -2.0), [1.0], opts(1e-8), &mut [], None).unwrap();
        assert_eq!((sol.t.len(), sol.stats.nfev), (256, 767));
        let mut sys = |_t: f64, y: &[f64; 1], d: &mut [f64; 1]| d[0] = y[0] * y[0];
        let mut rk = Rk23::new(OdeOptions::default()).unwrap();
        rk.reset(&mut sys, 0.0, [1.0], 2.0).unwrap();
        let err = loop {
            match rk.step(&mut sys) {
                Ok(StepStatus::Running) => {}
                Ok(StepStatus::Finished) => panic!("passed the singularity"),
                Err(e) => break e,
            }
        };
        assert!(
            matches!(err, OdeError::StepSizeTooSmall { t, .. } if t == 1.0014235331124193),
            "{err:?}"
        );
        assert_eq!(rk.stats().nfev, 1091);
    }

    #[test]
    fn stats_follow_the_fsal_count() {
        let mut sys = oscillator;
        let sol = solve(&mut sys, (0.0, 10.0), [1.0, 0.0], opts(1e-6), &mut [], None).unwrap();
        let s = sol.stats;
        assert_eq!(s.nfev, 2 + 3 * (s.naccept + s.nreject));
        assert_eq!(s.naccept as usize, sol.t.len() - 1);
        assert_eq!(sol.dense.steps().len(), sol.t.len() - 1);

        // With a given first step there is no probe evaluation.
        let o = OdeOptions {
            first_step: Some(0.01),
            ..opts(1e-6)
        };
        let sol = solve(&mut sys, (0.0, 10.0), [1.0, 0.0], o, &mut [], None).unwrap();
        let s = sol.stats;
        assert_eq!(s.nfev, 1 + 3 * (s.naccept + s.nreject));
    }

    #[test]
    fn stiff_start_causes_rejections() {
        fn run(lambda: f64) -> Stats {
            let mut sys = move |t: f64, y: &[f64; 1], d: &mut [f64; 1]| {
                d[0] = -lambda * (y[0] - libm::cos(t))
            };
            solve(&mut sys, (0.0, 2.0), [0.0], opts(1e-4), &mut [], None)
                .unwrap()
                .stats
        }
        let smooth = run(1.0);
        let stiff = run(2000.0);
        assert!(stiff.nreject > smooth.nreject, "{smooth:?} {stiff:?}");
        assert!(stiff.nreject >= 5, "{stiff:?}");
        assert_eq!(stiff.nfev, 2 + 3 * (stiff.naccept + stiff.nreject));
    }

    #[test]
    fn too_large_first_step_is_rejected_and_retried() {
        // (On y' = -y a step of exactly 1 has a zero error estimate: the estimate is
        // h^3 y (1 - h) / 48 there. The oscillator has no such coincidence.)
        let mut sys = oscillator;
        let o = OdeOptions {
            first_step: Some(1.0),
            ..opts::<2>(1e-8)
        };
        let sol = solve(&mut sys, (0.0, 2.0), [1.0, 0.0], o, &mut [], None).unwrap();
        assert!(sol.stats.nreject >= 1, "{:?}", sol.stats);
        let first = sol.t[1] - sol.t[0];
        assert!(first < 0.1, "first accepted step {first}");
        assert!(max_abs_diff(sol.y.last().unwrap(), &oscillator_exact(2.0)) < 1e-6);
    }

    #[test]
    fn advance_to_rejects_targets_behind_the_stepper() {
        let mut sys = decay;
        let mut rk = Rk23::new(opts::<1>(1e-3)).unwrap();
        rk.reset(&mut sys, 1.0, [1.0], 1.0).unwrap();
        let err = rk.advance_to(&mut sys, 0.5, &mut []).unwrap_err();
        assert_eq!(err, OdeError::InvalidSpan { t0: 1.0, t1: 0.5 });
        assert_eq!(rk.advance_to(&mut sys, 1.0, &mut []), Ok(Advance::Reached));
    }

    #[test]
    fn nan_derivative_is_an_error_not_a_hang() {
        // NaN from the start: reported at t0.
        let mut nan_sys = |_t: f64, _y: &[f64; 1], d: &mut [f64; 1]| d[0] = f64::NAN;
        let err = solve(&mut nan_sys, (0.0, 1.0), [1.0], opts(1e-3), &mut [], None).unwrap_err();
        assert_eq!(
            err,
            OdeError::NonFiniteDerivative {
                t: 0.0,
                component: 0
            }
        );

        // NaN in component 1 once t > 0.5: reported there, after a bounded number of tries.
        let mut later = |t: f64, y: &[f64; 2], d: &mut [f64; 2]| {
            *d = [-y[0], if t > 0.5 { f64::NAN } else { 1.0 }];
        };
        let err = solve(
            &mut later,
            (0.0, 1.0),
            [1.0, 0.0],
            opts(1e-6),
            &mut [],
            None,
        )
        .unwrap_err();
        match err {
            OdeError::NonFiniteDerivative { t, component } => {
                assert_eq!(component, 1);
                assert!((t - 0.5).abs() < 1e-6, "{t}");
            }
            other => panic!("unexpected {other:?}"),
        }
        let msg = format!("{err}");
        assert!(msg.contains("component 1"), "{msg}");
    }

    #[test]
    fn non_finite_initial_state_names_time_and_component() {
        let mut sys = oscillator;
        let err = solve(
            &mut sys,
            (2.0, 3.0),
            [1.0, f64::INFINITY],
            opts(1e-3),
            &mut [],
            None,
        )
        .unwrap_err();
        assert_eq!(
            err,
            OdeError::NonFiniteInitialState {
                t: 2.0,
                component: 1,
                value: f64::INFINITY
            }
        );
        let msg = format!("{err}");
        assert!(
            msg.contains("component 1") && msg.contains("t = 2"),
            "{msg}"
        );
    }

    #[test]
    fn blow_up_ends_in_step_size_underflow() {
        // y' = y^2, y(0) = 1: y = 1 / (1 - t) blows up at t = 1.
        let mut sys = |_t: f64, y: &[f64; 1], d: &mut [f64; 1]| d[0] = y[0] * y[0];
        let err = solve(
            &mut sys,
            (0.0, 2.0),
            [1.0],
            OdeOptions::default(),
            &mut [],
            None,
        )
        .unwrap_err();
        match err {
            OdeError::StepSizeTooSmall { t, h } => {
                // The numerical blow-up time is off by the global error (rtol 1e-3).
                assert!((t - 1.0).abs() < 1e-2, "{t}");
                assert!(h < 1e-12, "{h}");
            }
            OdeError::NonFiniteState { t, .. } | OdeError::NonFiniteDerivative { t, .. } => {
                assert!((t - 1.0).abs() < 1e-2, "{t}")
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(format!("{err}").contains("less than spacing between numbers"));
    }

    #[test]
    fn unbounded_span_with_growing_steps_stays_finite() {
        // y' = 0 has a zero error estimate: the step grows tenfold per step until t would
        // overflow. t must stay finite and the run end in an error, not NaN or a hang.
        let mut sys = |_t: f64, _y: &[f64; 1], d: &mut [f64; 1]| d[0] = 0.0;
        let mut rk = Rk23::new(OdeOptions::default()).unwrap();
        rk.reset(&mut sys, 0.0, [1.0], f64::INFINITY).unwrap();
        let mut outcome = None;
        for _ in 0..1000 {
            match rk.step(&mut sys) {
                Ok(_) => assert!(rk.t().is_finite()),
                Err(e) => {
                    outcome = Some(e);
                    break;
                }
            }
        }
        assert!(
            matches!(outcome, Some(OdeError::StepSizeTooSmall { t, .. }) if t == f64::MAX),
            "{outcome:?}"
        );
        assert_eq!(rk.y(), &[1.0]);
    }

    #[test]
    fn max_steps_bounds_the_work() {
        let mut sys = oscillator;
        let o = OdeOptions {
            max_steps: 10,
            ..opts(1e-8)
        };
        let err = solve(&mut sys, (0.0, 100.0), [1.0, 0.0], o, &mut [], None).unwrap_err();
        assert!(
            matches!(err, OdeError::MaxStepsExceeded { max_steps: 10, t } if t > 0.0),
            "{err:?}"
        );
    }

    #[test]
    fn stepper_needs_reset_before_use() {
        let mut sys = decay;
        let mut rk = Rk23::new(opts::<1>(1e-3)).unwrap();
        assert_eq!(rk.step(&mut sys), Err(OdeError::NotInitialized));
        assert_eq!(
            rk.advance_to(&mut sys, 1.0, &mut []),
            Err(OdeError::NotInitialized)
        );
        assert_eq!(rk.refresh(&mut sys), Err(OdeError::NotInitialized));
        assert!(!rk.is_initialized());
    }

    #[test]
    fn step_reports_finished_at_the_bound() {
        let mut sys = decay;
        let mut rk = Rk23::new(opts::<1>(1e-3)).unwrap();
        rk.reset(&mut sys, 0.0, [1.0], 1.0).unwrap();
        let mut n = 0;
        while rk.step(&mut sys).unwrap() == StepStatus::Running {
            n += 1;
            assert!(n < 1000);
        }
        assert_eq!(rk.t(), 1.0);
        let before = rk.stats();
        assert_eq!(rk.step(&mut sys), Ok(StepStatus::Finished));
        assert_eq!(rk.stats(), before);
    }

    #[test]
    fn many_short_advances_match_one_long_solve() {
        let tol = 1e-6;
        let mut sys = oscillator;
        let mut rk = Rk23::new(opts::<2>(tol)).unwrap();
        rk.reset(&mut sys, 0.0, [1.0, 0.0], 0.0).unwrap();
        let mut last_accepted = 0;
        for k in 1..=200 {
            let t_end = 0.05 * k as f64;
            assert_eq!(
                rk.advance_to(&mut sys, t_end, &mut []),
                Ok(Advance::Reached)
            );
            assert_eq!(rk.t(), t_end, "call {k}");
            assert!(rk.stats().naccept > last_accepted, "stats accumulate");
            last_accepted = rk.stats().naccept;
        }
        let sol = solve(&mut sys, (0.0, 10.0), [1.0, 0.0], opts(tol), &mut [], None).unwrap();
        let long = sol.y.last().unwrap();
        assert!(
            max_abs_diff(rk.y(), long) < 20.0 * tol,
            "{:?} {long:?}",
            rk.y()
        );
        assert!(max_abs_diff(rk.y(), &oscillator_exact(10.0)) < 100.0 * tol);
        let s = rk.stats();
        assert_eq!(s.nfev, 2 + 3 * (s.naccept + s.nreject));
    }

    #[test]
    fn advance_to_stops_at_a_terminal_event_and_continues_past_it() {
        let (h0, v0) = (10.0, 5.0);
        let exact = (v0 + libm::sqrt(v0 * v0 + 2.0 * G * h0)) / G;
        let mut sys = ballistic;
        let mut ground = EventFn::new(|_t: f64, y: &[f64; 2]| y[0])
            .with_direction(Direction::Falling)
            .with_terminal(true);
        let mut rk = Rk23::new(OdeOptions::<2>::default()).unwrap();
        rk.reset(&mut sys, 0.0, [h0, v0], 0.0).unwrap();
        let mut t_end = 0.0;
        let hit = loop {
            t_end += 0.1;
            match rk.advance_to(&mut sys, t_end, &mut [&mut ground]).unwrap() {
                Advance::Reached => assert_eq!(rk.t(), t_end),
                Advance::Event(hit) => break hit,
            }
            assert!(t_end < 10.0, "no ground hit");
        };
        assert!((hit.t - exact).abs() < 1e-9, "{}", hit.t);
        assert_eq!(rk.t(), hit.t);
        assert_eq!(*rk.y(), hit.y);
        assert_eq!(rk.dydt()[1], -G);
        assert_eq!(rk.dense().unwrap().t_end(), hit.t);
        // Continuing does not re-trigger the same crossing.
        let mut seen = 0;
        let r = rk
            .advance_to_with(&mut sys, t_end + 1.0, &mut [&mut ground], |_| seen += 1)
            .unwrap();
        assert_eq!(r, Advance::Reached);
        assert_eq!(seen, 0);
        assert_eq!(rk.t(), t_end + 1.0);
    }

    #[test]
    fn refresh_after_a_command_change_follows_the_piecewise_arc() {
        let tol = 1e-8;
        let p0 = [0.0, 0.0, 0.0];
        let mut sys = Unicycle { v: 1.0, w: 0.5 };
        let mut rk = Rk23::new(opts::<3>(tol)).unwrap();
        rk.reset(&mut sys, 0.0, p0, 0.0).unwrap();
        let _ = rk.advance_to(&mut sys, 1.0, &mut []).unwrap();
        let p1 = arc(p0, 1.0, 0.5, 1.0);
        assert!(max_abs_diff(rk.y(), &p1) < 10.0 * tol);
        sys = Unicycle { v: 0.5, w: -1.0 };
        rk.refresh(&mut sys).unwrap();
        let _ = rk.advance_to(&mut sys, 2.0, &mut []).unwrap();
        let p2 = arc(p1, 0.5, -1.0, 1.0);
        assert!(
            max_abs_diff(rk.y(), &p2) < 10.0 * tol,
            "{:?} {p2:?}",
            rk.y()
        );
    }

    #[test]
    fn set_state_restarts_from_a_new_point_keeping_stats() {
        let mut sys = decay;
        let mut rk = Rk23::new(opts::<1>(1e-8)).unwrap();
        rk.reset(&mut sys, 0.0, [1.0], 0.0).unwrap();
        let _ = rk.advance_to(&mut sys, 1.0, &mut []).unwrap();
        let before = rk.stats();
        rk.set_state(&mut sys, 1.0, [2.0]).unwrap();
        assert_eq!(rk.stats().nfev, before.nfev + 1);
        assert!(rk.dense().is_none());
        let _ = rk.advance_to(&mut sys, 2.0, &mut []).unwrap();
        assert!((rk.y()[0] - 2.0 * exp(-1.0)).abs() < 1e-7);
        let err = rk.set_state(&mut sys, 2.0, [f64::NAN]).unwrap_err();
        assert!(
            matches!(err, OdeError::NonFiniteInitialState { t: 2.0, component: 0, value } if value.is_nan()),
            "{err:?}"
        );
    }

    #[test]
    fn step_events_follows_the_solve_step_sequence_and_stops_at_the_event() {
        // Without events: the same accepted steps and nfev as solve (scipy's sequence).
        let mut sys = oscillator;
        let sol = solve(&mut sys, (0.0, 10.0), [1.0, 0.0], opts(1e-6), &mut [], None).unwrap();
        let mut rk = Rk23::new(opts::<2>(1e-6)).unwrap();
        rk.reset(&mut sys, 0.0, [1.0, 0.0], 10.0).unwrap();
        let mut ends = Vec::new();
        loop {
            let s = rk.step_events(&mut sys, &mut [], |_| {}).unwrap();
            ends.push(rk.t());
            if s == Stepped::Finished {
                break;
            }
        }
        assert_eq!(ends, sol.t[1..]);
        assert_eq!(rk.stats(), sol.stats);
        assert_eq!(
            rk.step_events(&mut sys, &mut [], |_| {}),
            Ok(Stepped::Finished)
        );
        assert_eq!(rk.stats(), sol.stats, "no work once finished");
        // With a terminal event: the same crossing as solve, one evaluation more (the slope
        // at the crossing, which solve does not need).
        let mut ground = EventFn::new(|_t: f64, y: &[f64; 2]| y[0])
            .with_direction(Direction::Falling)
            .with_terminal(true);
        let mut sys = ballistic;
        let sol = solve(
            &mut sys,
            (0.0, 100.0),
            [10.0, 5.0],
            OdeOptions::default(),
            &mut [&mut ground],
            None,
        )
        .unwrap();
        let mut rk = Rk23::new(OdeOptions::<2>::default()).unwrap();
        rk.reset(&mut sys, 0.0, [10.0, 5.0], 100.0).unwrap();
        let mut seen = Vec::new();
        let hit = loop {
            match rk
                .step_events(&mut sys, &mut [&mut ground], |h| seen.push(h.t))
                .unwrap()
            {
                Stepped::Event(hit) => break hit,
                Stepped::Running => {}
                Stepped::Finished => panic!("no ground hit"),
            }
        };
        assert_eq!(hit.t, sol.t_events[0][0]);
        assert_eq!(seen, [hit.t]);
        assert_eq!((rk.t(), *rk.y()), (hit.t, hit.y));
        assert_eq!(rk.dense().unwrap().t_end(), hit.t);
        assert_eq!(rk.stats().nfev, sol.stats.nfev + 1);
        // Going on from the crossing does not report it again.
        let mut again = 0;
        let next = rk
            .step_events(&mut sys, &mut [&mut ground], |_| again += 1)
            .unwrap();
        assert_eq!((next, again), (Stepped::Running, 0));
    }

    #[test]
    fn a_step_cut_at_a_target_time_keeps_its_planned_size() {
        // The one rule that is in neither scipy nor MATLAB (see the module docs).
        let mut sys = decay;
        let mut rk = Rk23::new(opts::<1>(1e-3)).unwrap();
        rk.reset(&mut sys, 0.0, [1.0], f64::INFINITY).unwrap();
        let _ = rk.advance_to(&mut sys, 1.0, &mut []).unwrap();
        let planned = rk.h_next().unwrap();
        assert!(planned > 0.2, "{planned}");
        // A target 0.01 s away cuts the next step to 0.01 s, with a tiny error estimate.
        let _ = rk.advance_to(&mut sys, 1.01, &mut []).unwrap();
        assert_eq!(rk.h_last(), Some(1.01 - 1.0));
        assert_eq!(rk.h_next(), Some(planned));
    }
}
