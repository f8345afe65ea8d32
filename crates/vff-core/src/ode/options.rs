//! Integrator options ([`OdeOptions`], [`Atol`]), their validated form, and [`OdeError`].

use core::fmt;

use crate::error::{ParamError, non_negative, positive};

#[cfg(doc)]
use super::{Rk23, solve};

/// Smallest relative tolerance; smaller values are raised to it (as scipy does).
pub const MIN_RTOL: f64 = 100.0 * f64::EPSILON;

// ---------------------------------------------------------------------------------------
// Options.
// ---------------------------------------------------------------------------------------

/// Absolute tolerance: one value for all components, or one per component (state units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Atol<const N: usize> {
    /// The same absolute tolerance for every component.
    Scalar(f64),
    /// One absolute tolerance per component.
    PerComponent([f64; N]),
}

/// Integrator options, with scipy's RK23 defaults.
///
/// Validated by [`OdeOptions::validate`], [`Rk23::new`] and [`solve`]; a bad value gives a
/// [`ParamError`] naming the option (`"sim.rtol"`, `"sim.atol"`, `"sim.max_step"`,
/// `"ode.first_step"`, `"ode.max_steps"`, `"ode.event_tol"`).
///
/// ```
/// use vff_core::ode::{Atol, OdeOptions};
/// let opts: OdeOptions<3> = OdeOptions {
///     rtol: 1e-6,
///     atol: Atol::PerComponent([1e-9, 1e-9, 1e-8]),
///     max_step: 0.05,
///     ..OdeOptions::default()
/// };
/// assert!(opts.validate().is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdeOptions<const N: usize> {
    /// Relative tolerance (dimensionless), `>= 0`; default `1e-3`. Values below
    /// [`MIN_RTOL`] (`100 eps`) are raised to it, as scipy does.
    pub rtol: f64,
    /// Absolute tolerance (state units), `>= 0`; default `1e-6` for every component. With a
    /// zero `atol`, a component that is exactly zero must be computed exactly.
    pub atol: Atol<N>,
    /// Size of the first step in seconds (`> 0`), or `None` (default) for the automatic
    /// selection. A first step longer than the span is clipped to it.
    pub first_step: Option<f64>,
    /// Largest step size in seconds, `> 0`; default infinity.
    pub max_step: f64,
    /// Bound on the step attempts (accepted + rejected) of one [`solve`], one
    /// [`Rk23::advance_to`], or the [`Rk23::step`] calls since [`Rk23::reset`]; `>= 1`,
    /// default `1_000_000`.
    pub max_steps: usize,
    /// Absolute tolerance in seconds of event times, `>= 0`, added to `4 eps |t|`;
    /// default `4 eps`.
    pub event_tol: f64,
}

impl<const N: usize> Default for OdeOptions<N> {
    fn default() -> Self {
        Self {
            rtol: 1e-3,
            atol: Atol::Scalar(1e-6),
            first_step: None,
            max_step: f64::INFINITY,
            max_steps: 1_000_000,
            event_tol: 4.0 * f64::EPSILON,
        }
    }
}

impl<const N: usize> OdeOptions<N> {
    /// The defaults with relative tolerance `rtol` and scalar absolute tolerance `atol`.
    pub fn with_tolerances(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol: Atol::Scalar(atol),
            ..Self::default()
        }
    }

    /// Check every option; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.settings().map(|_| ())
    }

    /// The validated, normalised settings.
    pub(super) fn settings(&self) -> Result<Settings<N>, ParamError> {
        if !(self.rtol.is_finite() && self.rtol >= 0.0) {
            return Err(ParamError::new(
                "sim.rtol",
                self.rtol,
                "a finite number >= 0 (values below 100 eps are raised to 100 eps)",
            ));
        }
        let rtol = self.rtol.max(MIN_RTOL);
        let atol = match self.atol {
            Atol::Scalar(a) => [non_negative("sim.atol", a)?; N],
            Atol::PerComponent(v) => {
                for a in v {
                    let _checked = non_negative("sim.atol", a)?;
                }
                v
            }
        };
        let first_step = match self.first_step {
            Some(h) => Some(positive("ode.first_step", h)?),
            None => None,
        };
        if self.max_step.is_nan() || self.max_step <= 0.0 {
            return Err(ParamError::new(
                "sim.max_step",
                self.max_step,
                "a number > 0 (infinity allowed)",
            ));
        }
        if self.max_steps == 0 {
            return Err(ParamError::new("ode.max_steps", 0.0, "an integer >= 1"));
        }
        let event_tol = non_negative("ode.event_tol", self.event_tol)?;
        Ok(Settings {
            rtol,
            atol,
            first_step,
            max_step: self.max_step,
            max_steps: self.max_steps,
            event_tol,
        })
    }
}

/// Validated options with the tolerances expanded per component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Settings<const N: usize> {
    pub(super) rtol: f64,
    pub(super) atol: [f64; N],
    pub(super) first_step: Option<f64>,
    pub(super) max_step: f64,
    pub(super) max_steps: usize,
    pub(super) event_tol: f64,
}

// ---------------------------------------------------------------------------------------
// Errors.
// ---------------------------------------------------------------------------------------

/// Why an integration failed. Times are seconds; components are indices into the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OdeError {
    /// An option is invalid.
    InvalidOption(ParamError),
    /// The span is invalid: an end is not finite, or the target lies behind the current time
    /// in the integration direction.
    InvalidSpan {
        /// Start (or current) time, s.
        t0: f64,
        /// Requested end time, s.
        t1: f64,
    },
    /// A component of the initial state is not finite.
    NonFiniteInitialState {
        /// Initial time, s.
        t: f64,
        /// Index of the offending component.
        component: usize,
        /// Its value.
        value: f64,
    },
    /// The right-hand side returned a non-finite derivative.
    NonFiniteDerivative {
        /// Time of the evaluation, s.
        t: f64,
        /// Index of the offending component.
        component: usize,
    },
    /// The state became non-finite during a step.
    NonFiniteState {
        /// Time of the state, s.
        t: f64,
        /// Index of the offending component.
        component: usize,
    },
    /// The step size needed for the tolerances fell below `10 * |nextafter(t) - t|`.
    StepSizeTooSmall {
        /// Time reached, s.
        t: f64,
        /// The step size that was too small, s.
        h: f64,
    },
    /// `max_steps` step attempts were made without reaching the end.
    MaxStepsExceeded {
        /// Time reached, s.
        t: f64,
        /// The bound that was hit.
        max_steps: usize,
    },
    /// An event function returned a non-finite value.
    NonFiniteEvent {
        /// Index of the event in the slice given.
        index: usize,
        /// Time of the evaluation, s.
        t: f64,
    },
    /// The stepper was used before [`Rk23::reset`] succeeded.
    NotInitialized,
}

impl fmt::Display for OdeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::InvalidOption(e) => write!(f, "{e}"),
            Self::InvalidSpan { t0, t1 } => write!(
                f,
                "invalid integration span from t = {t0} s to t = {t1} s: both ends must be \
                 finite and the end must not lie behind the start in the integration direction"
            ),
            Self::NonFiniteInitialState {
                t,
                component,
                value,
            } => write!(
                f,
                "initial state component {component} is {value} at t = {t} s; it must be finite"
            ),
            Self::NonFiniteDerivative { t, component } => write!(
                f,
                "the right-hand side returned a non-finite derivative in component {component} \
                 at t = {t} s"
            ),
            Self::NonFiniteState { t, component } => {
                write!(
                    f,
                    "state component {component} became non-finite at t = {t} s"
                )
            }
            Self::StepSizeTooSmall { t, h } => write!(
                f,
                "required step size is less than spacing between numbers at t = {t} s \
                 (h = {h} s)"
            ),
            Self::MaxStepsExceeded { t, max_steps } => write!(
                f,
                "the step limit ode.max_steps = {max_steps} was reached at t = {t} s before \
                 the end of the span"
            ),
            Self::NonFiniteEvent { index, t } => write!(
                f,
                "event function {index} returned a non-finite value at t = {t} s"
            ),
            Self::NotInitialized => {
                write!(f, "the integrator has no state yet: call Rk23::reset first")
            }
        }
    }
}

#[cfg(feature = "std")]
impl core::error::Error for OdeError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::InvalidOption(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ParamError> for OdeError {
    fn from(e: ParamError) -> Self {
        Self::InvalidOption(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::test_support::*;
    use crate::ode::{Rk23, solve};
    use alloc::format;

    #[test]
    fn bad_options_name_the_option() {
        let cases: [(OdeOptions<2>, &str); 10] = [
            (
                OdeOptions {
                    rtol: -1.0,
                    ..Default::default()
                },
                "sim.rtol",
            ),
            (
                OdeOptions {
                    rtol: f64::NAN,
                    ..Default::default()
                },
                "sim.rtol",
            ),
            (
                OdeOptions {
                    atol: Atol::Scalar(-1e-6),
                    ..Default::default()
                },
                "sim.atol",
            ),
            (
                OdeOptions {
                    atol: Atol::PerComponent([1e-6, f64::NAN]),
                    ..Default::default()
                },
                "sim.atol",
            ),
            (
                OdeOptions {
                    max_step: 0.0,
                    ..Default::default()
                },
                "sim.max_step",
            ),
            (
                OdeOptions {
                    max_step: f64::NAN,
                    ..Default::default()
                },
                "sim.max_step",
            ),
            (
                OdeOptions {
                    first_step: Some(0.0),
                    ..Default::default()
                },
                "ode.first_step",
            ),
            (
                OdeOptions {
                    first_step: Some(f64::INFINITY),
                    ..Default::default()
                },
                "ode.first_step",
            ),
            (
                OdeOptions {
                    max_steps: 0,
                    ..Default::default()
                },
                "ode.max_steps",
            ),
            (
                OdeOptions {
                    event_tol: -1.0,
                    ..Default::default()
                },
                "ode.event_tol",
            ),
        ];
        for (o, name) in cases {
            let e = Rk23::new(o).unwrap_err();
            assert_eq!(e.name, name, "{e}");
            let mut sys = oscillator;
            let err = solve(&mut sys, (0.0, 1.0), [1.0, 0.0], o, &mut [], None).unwrap_err();
            assert!(
                matches!(err, OdeError::InvalidOption(p) if p.name == name),
                "{err:?}"
            );
            assert!(format!("{err}").contains(name));
        }
    }

    #[test]
    fn tiny_rtol_is_raised_to_100_eps() {
        let o = OdeOptions::<1> {
            rtol: 0.0,
            ..Default::default()
        };
        assert_eq!(o.settings().unwrap().rtol, MIN_RTOL);
        assert!(o.validate().is_ok());
    }

    #[test]
    fn infinite_max_step_is_allowed_and_finite_max_step_is_obeyed() {
        let mut sys = decay;
        let o = OdeOptions {
            max_step: 0.01,
            ..opts::<1>(1e-3)
        };
        let sol = solve(&mut sys, (0.0, 1.0), [1.0], o, &mut [], None).unwrap();
        assert!(sol.t.windows(2).all(|w| w[1] - w[0] <= 0.01 + 1e-15));
        assert!(sol.stats.naccept >= 100);
    }
}
