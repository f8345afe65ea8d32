//! The sonar turret: a stepper that points the single SRF-08 at a bearing.
//!
//! Angles are radians, counter-clockwise from the robot's forward axis. The turret's angle
//! is *unwrapped*: it lies between the cable limits `min_angle..=max_angle` (by default
//! `-pi..=pi`), which span at most one turn, so the sonar cable never winds up. A target is
//! a *direction* (any angle, taken modulo one turn); [`Turret::plan_move`] picks the way
//! there: the short way round unless that would cross a cable limit, then the long way. A
//! direction outside the limits (when they span less than a turn) is approximated by the
//! nearer limit.
//!
//! The turret's zero (angle 0, forward) is the stepper's position 0; call
//! [`Turret::set_zero`] when the sonar points forward.

use core::f64::consts::{PI, TAU};
use embedded_hal::delay::DelayNs;
use vff_core::ParamError;
use vff_core::error::{non_negative, positive};
use vff_core::math::{angle_diff, wrap_angle};

use crate::stepper::{Direction, Stepper};
use crate::util::{delay_for, secs};

/// Slack for comparing angles that should be equal (radians).
const ANGLE_EPS: f64 = 1e-9;

/// The turret's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurretConfig {
    /// Motor steps per motor output-shaft turn (default 4096: a 28BYJ-48 half stepping).
    pub steps_per_turn: u32,
    /// Turret turns per motor turn (default 1.0: the sonar sits on the shaft).
    pub gear_ratio: f64,
    /// Clockwise cable limit, radians, `<= 0` (default `-pi`).
    pub min_angle: f64,
    /// Counter-clockwise cable limit, radians, `>= 0`, at most one turn above
    /// `min_angle` (default `pi`).
    pub max_angle: f64,
    /// Time for the turret to stop swinging after a move, before a ranging, seconds
    /// (default 0.02).
    pub settle_time: f64,
    /// Step rate of turret moves, steps/s (default 500: well inside a 28BYJ-48's ~1000
    /// half steps/s at 5 V).
    pub step_rate: f64,
}

impl Default for TurretConfig {
    fn default() -> Self {
        Self {
            steps_per_turn: 4096,
            gear_ratio: 1.0,
            min_angle: -PI,
            max_angle: PI,
            settle_time: 0.02,
            step_rate: 500.0,
        }
    }
}

impl TurretConfig {
    /// Check every field; the error names the field as `turret.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.steps_per_turn == 0 {
            return Err(ParamError::new(
                "turret.steps_per_turn",
                0.0,
                "an integer >= 1",
            ));
        }
        let _ = positive("turret.gear_ratio", self.gear_ratio)?;
        if !(self.min_angle.is_finite() && self.min_angle <= 0.0) {
            return Err(ParamError::new(
                "turret.min_angle",
                self.min_angle,
                "a finite angle <= 0 rad",
            ));
        }
        if !(self.max_angle.is_finite() && self.max_angle >= 0.0) {
            return Err(ParamError::new(
                "turret.max_angle",
                self.max_angle,
                "a finite angle >= 0 rad",
            ));
        }
        if self.max_angle <= self.min_angle {
            return Err(ParamError::new(
                "turret.max_angle",
                self.max_angle,
                "an angle greater than turret.min_angle",
            ));
        }
        if self.max_angle - self.min_angle > TAU + ANGLE_EPS {
            return Err(ParamError::new(
                "turret.max_angle",
                self.max_angle,
                "at most turret.min_angle + 2 pi (one turn of cable)",
            ));
        }
        let _ = non_negative("turret.settle_time", self.settle_time)?;
        let _ = positive("turret.step_rate", self.step_rate)?;
        Ok(())
    }

    /// Motor steps per radian of turret rotation.
    pub fn steps_per_radian(&self) -> f64 {
        f64::from(self.steps_per_turn) / (self.gear_ratio * TAU)
    }
}

/// A sonar turret on a [`Stepper`].
///
/// Blocking use: [`Turret::move_to`]. Non-blocking use (the robot loop): [`Turret::set_target`],
/// then one [`Turret::step_towards`] every [`Turret::step_interval`] until it returns
/// `true`, then wait [`TurretConfig::settle_time`].
#[derive(Debug)]
pub struct Turret<S> {
    stepper: S,
    config: TurretConfig,
    steps_per_rad: f64,
    min_steps: i64,
    max_steps: i64,
    target: i64,
}

impl<S: Stepper> Turret<S> {
    /// A turret on `stepper` with `config` (validated). The target is the current position.
    pub fn new(stepper: S, config: TurretConfig) -> Result<Self, ParamError> {
        config.validate()?;
        let spr = config.steps_per_radian();
        let target = stepper.position();
        Ok(Self {
            stepper,
            config,
            steps_per_rad: spr,
            // The nearest steps: with a fractional number of steps per turn (a 28BYJ-48's
            // 4075.77) a limit falls between two steps, and the step half a step beyond it
            // is the one that points at the limit's direction (e.g. 180 degrees).
            min_steps: libm::round(config.min_angle * spr) as i64,
            max_steps: libm::round(config.max_angle * spr) as i64,
            target,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TurretConfig {
        &self.config
    }

    /// The stepper.
    pub fn stepper(&self) -> &S {
        &self.stepper
    }

    /// The stepper, mutably (moving it directly bypasses the cable limits).
    pub fn stepper_mut(&mut self) -> &mut S {
        &mut self.stepper
    }

    /// Give the stepper back.
    pub fn destroy(self) -> S {
        self.stepper
    }

    /// Motor steps per radian of turret rotation.
    pub fn steps_per_radian(&self) -> f64 {
        self.steps_per_rad
    }

    /// The lowest and highest allowed motor positions, steps.
    pub fn step_limits(&self) -> (i64, i64) {
        (self.min_steps, self.max_steps)
    }

    /// A turret angle (radians, unwrapped) as motor steps (not rounded).
    pub fn angle_to_steps(&self, angle: f64) -> f64 {
        angle * self.steps_per_rad
    }

    /// A motor position as the turret angle, radians (unwrapped).
    pub fn steps_to_angle(&self, steps: i64) -> f64 {
        steps as f64 / self.steps_per_rad
    }

    /// The current turret angle, radians, unwrapped (between the limits).
    pub fn angle(&self) -> f64 {
        self.steps_to_angle(self.stepper.position())
    }

    /// The current direction the sonar points, wrapped into `(-pi, pi]`.
    pub fn bearing(&self) -> f64 {
        wrap_angle(self.angle())
    }

    /// The motor position the current target resolves to, steps.
    pub fn target_steps(&self) -> i64 {
        self.target
    }

    /// The angle of the current target, radians, unwrapped.
    pub fn target_angle(&self) -> f64 {
        self.steps_to_angle(self.target)
    }

    /// Steps left to the target, signed.
    pub fn remaining_steps(&self) -> i64 {
        self.target - self.stepper.position()
    }

    /// Whether the turret is at its target.
    pub fn is_at_target(&self) -> bool {
        self.remaining_steps() == 0
    }

    /// The time between steps of a turret move, seconds (`1 / step_rate`).
    pub fn step_interval(&self) -> f64 {
        1.0 / self.config.step_rate
    }

    /// Whether direction `target` (radians, any value) lies within the cable limits (up to
    /// half a step).
    pub fn is_reachable(&self, target: f64) -> bool {
        self.candidates(self.stepper.position(), target)
            .into_iter()
            .any(|c| c.is_some())
    }

    /// The signed number of steps from the current position to direction `target`
    /// (radians, taken modulo one turn): the short way unless it crosses a cable limit,
    /// then the long way; the nearer limit if the direction is out of reach.
    pub fn plan_move(&self, target: f64) -> i64 {
        let from = self.stepper.position();
        self.resolve(from, target) - from
    }

    /// Aim at direction `target` (see [`Turret::plan_move`]) without moving; returns the
    /// signed steps to go. A non-finite target keeps the current target.
    pub fn set_target(&mut self, target: f64) -> i64 {
        if target.is_finite() {
            self.target = self.resolve(self.stepper.position(), target);
        }
        self.remaining_steps()
    }

    /// Take one step toward the target, if not there yet. Returns whether the turret is at
    /// the target afterwards.
    pub fn step_towards(&mut self) -> Result<bool, S::Error> {
        if let Some(direction) = Direction::of(self.remaining_steps()) {
            self.stepper.step(direction)?;
        }
        Ok(self.is_at_target())
    }

    /// Blocking move to direction `target` at the configured step rate, then wait the
    /// settle time if it moved. Returns the signed steps moved.
    pub fn move_to(&mut self, target: f64, delay: &mut impl DelayNs) -> Result<i64, S::Error> {
        let _ = self.set_target(target);
        self.run_to_target(delay)
    }

    /// Declare the current position to be angle 0 (the sonar points forward).
    pub fn set_zero(&mut self) {
        self.stepper.set_position(0);
        self.target = 0;
    }

    /// Blocking move back to angle 0 the way that unwinds the cable (not necessarily the
    /// short way), then settle. Returns the signed steps moved.
    pub fn home(&mut self, delay: &mut impl DelayNs) -> Result<i64, S::Error> {
        self.target = 0;
        self.run_to_target(delay)
    }

    /// De-energise the motor (the 28BYJ-48's gearbox holds the turret).
    pub fn release(&mut self) -> Result<(), S::Error> {
        self.stepper.release()
    }

    /// The time to turn from unwrapped turret angle `from` (as [`Turret::angle`] gives it)
    /// to direction `to` along the planned path: `steps / step_rate + settle_time`, or 0
    /// when no step is needed. Seconds.
    pub fn move_duration(&self, from: f64, to: f64) -> f64 {
        if !(from.is_finite() && to.is_finite()) {
            return 0.0;
        }
        let from_steps =
            (libm::round(self.angle_to_steps(from)) as i64).clamp(self.min_steps, self.max_steps);
        let steps = (self.resolve(from_steps, to) - from_steps).unsigned_abs();
        if steps == 0 {
            0.0
        } else {
            steps as f64 / self.config.step_rate + self.config.settle_time
        }
    }

    fn run_to_target(&mut self, delay: &mut impl DelayNs) -> Result<i64, S::Error> {
        let start = self.stepper.position();
        let interval = secs(self.step_interval());
        while !self.step_towards()? {
            delay_for(delay, interval);
        }
        let moved = self.stepper.position() - start;
        if moved != 0 {
            delay_for(delay, interval);
            delay_for(delay, secs(self.config.settle_time));
        }
        Ok(moved)
    }

    /// The motor position within the limits for the short way and the long way to
    /// direction `target` from position `from`, `None` where out of the limits.
    fn candidates(&self, from: i64, target: f64) -> [Option<i64>; 2] {
        if !target.is_finite() {
            return [None, None];
        }
        let from_angle = self.steps_to_angle(from);
        let d = angle_diff(from_angle, target);
        let short = from_angle + d;
        let long = if d >= 0.0 { short - TAU } else { short + TAU };
        [self.fit(short), self.fit(long)]
    }

    fn fit(&self, angle: f64) -> Option<i64> {
        let s = libm::round(self.angle_to_steps(angle));
        if s >= self.min_steps as f64 && s <= self.max_steps as f64 {
            Some(s as i64)
        } else {
            None
        }
    }

    fn resolve(&self, from: i64, target: f64) -> i64 {
        match self.candidates(from, target) {
            [Some(s), _] | [None, Some(s)] => s,
            [None, None] if !target.is_finite() => from,
            [None, None] => {
                let to_min = angle_diff(target, self.config.min_angle).abs();
                let to_max = angle_diff(target, self.config.max_angle).abs();
                if to_min <= to_max {
                    self.min_steps
                } else {
                    self.max_steps
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A stepper that only counts.
    #[derive(Debug, Default)]
    struct Counter {
        pos: i64,
        steps: u64,
    }

    impl Stepper for Counter {
        type Error = core::convert::Infallible;
        fn step(&mut self, d: Direction) -> Result<(), Self::Error> {
            self.pos += d.sign();
            self.steps += 1;
            Ok(())
        }
        fn position(&self) -> i64 {
            self.pos
        }
        fn set_position(&mut self, p: i64) {
            self.pos = p;
        }
        fn release(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
    }

    fn turret(config: TurretConfig) -> Turret<Counter> {
        Turret::new(Counter::default(), config).unwrap()
    }

    fn go(t: &mut Turret<Counter>, target: f64) {
        let _ = t.set_target(target);
        while !t.step_towards().unwrap() {}
    }

    #[test]
    fn default_converts_quarter_turn_to_1024_steps() {
        let t = turret(TurretConfig::default());
        assert!((t.angle_to_steps(PI / 2.0) - 1024.0).abs() < 1e-9);
        assert!((t.steps_to_angle(-2048) + PI).abs() < 1e-12);
        assert_eq!(t.step_limits(), (-2048, 2048));
    }

    #[test]
    fn a_limit_between_two_steps_is_still_reachable() {
        // 4075.77 half steps a turn: +-180 degrees is +-2037.9 steps, the limits +-2038.
        let mut t = turret(TurretConfig {
            steps_per_turn: 64,
            gear_ratio: 8910.0 / 567_424.0,
            ..TurretConfig::default()
        });
        assert_eq!(t.step_limits(), (-2038, 2038));
        go(&mut t, 144f64.to_radians());
        // From +144 degrees the direction 180 is the near limit, not the long way round.
        assert_eq!(t.plan_move(PI), 2038 - t.stepper().position());
        assert!(t.plan_move(PI).abs() < 450, "{}", t.plan_move(PI));
        assert!(t.is_reachable(-PI));
    }

    #[test]
    fn gear_ratio_scales_steps() {
        // Turret turns half as fast as the motor: twice the steps per turret radian.
        let t = turret(TurretConfig {
            gear_ratio: 0.5,
            ..TurretConfig::default()
        });
        assert!((t.angle_to_steps(PI / 2.0) - 2048.0).abs() < 1e-9);
    }

    #[test]
    fn plan_takes_short_way() {
        let t = turret(TurretConfig::default());
        assert_eq!(t.plan_move(PI / 2.0), 1024);
        assert_eq!(t.plan_move(-PI / 4.0), -512);
        // 350 degrees is -10 degrees.
        assert_eq!(
            t.plan_move(350f64.to_radians()),
            (-10.0 * 4096.0 / 360.0f64).round() as i64
        );
    }

    #[test]
    fn crossing_pi_goes_the_long_way_round() {
        // At +170 deg, the short way to -170 deg crosses the +180 cable limit.
        let mut t = turret(TurretConfig::default());
        go(&mut t, 170f64.to_radians());
        let steps = t.plan_move((-170f64).to_radians());
        let expected = (-340.0 * 4096.0 / 360.0f64).round() as i64;
        assert!((steps - expected).abs() <= 1, "{steps} vs {expected}");
    }

    #[test]
    fn wider_limits_allow_the_short_way_across_pi() {
        let cfg = TurretConfig {
            min_angle: -PI / 2.0,
            max_angle: 3.0 * PI / 2.0,
            ..TurretConfig::default()
        };
        let mut t = turret(cfg);
        go(&mut t, 170f64.to_radians());
        let steps = t.plan_move((-170f64).to_radians());
        let expected = (20.0 * 4096.0 / 360.0f64).round() as i64;
        assert!((steps - expected).abs() <= 1, "{steps}");
    }

    #[test]
    fn unreachable_direction_goes_to_nearer_limit() {
        let cfg = TurretConfig {
            min_angle: -PI / 2.0,
            max_angle: PI / 2.0,
            ..TurretConfig::default()
        };
        let t = turret(cfg);
        assert!(!t.is_reachable(2.5));
        assert_eq!(t.plan_move(2.5), 1024);
        assert_eq!(t.plan_move(-2.5), -1024);
        assert!(t.is_reachable(1.0));
    }

    #[test]
    fn move_duration_counts_steps_and_settling() {
        let t = turret(TurretConfig::default());
        // 1024 steps at 500 steps/s + 0.02 s.
        let d = t.move_duration(0.0, PI / 2.0);
        assert!((d - (1024.0 / 500.0 + 0.02)).abs() < 1e-12, "{d}");
        assert_eq!(t.move_duration(0.3, 0.3), 0.0);
        // The long way from +170 to -170 degrees.
        let d = t.move_duration(170f64.to_radians(), (-170f64).to_radians());
        assert!(d > 3800.0 / 500.0, "{d}");
    }

    #[test]
    fn set_zero_and_home() {
        let mut t = turret(TurretConfig::default());
        go(&mut t, 1.0);
        t.set_zero();
        assert_eq!(t.angle(), 0.0);
        go(&mut t, -1.0);
        let mut delay = NoDelay;
        let moved = t.home(&mut delay).unwrap();
        assert_eq!(moved, (1.0 * t.steps_per_radian()).round() as i64);
        assert_eq!(t.angle(), 0.0);
    }

    struct NoDelay;
    impl DelayNs for NoDelay {
        fn delay_ns(&mut self, _: u32) {}
    }

    #[test]
    fn config_errors_name_the_key() {
        let bad = |c: TurretConfig| c.validate().unwrap_err().name;
        let d = TurretConfig::default();
        assert_eq!(
            bad(TurretConfig {
                steps_per_turn: 0,
                ..d
            }),
            "turret.steps_per_turn"
        );
        assert_eq!(
            bad(TurretConfig {
                gear_ratio: -1.0,
                ..d
            }),
            "turret.gear_ratio"
        );
        assert_eq!(
            bad(TurretConfig {
                min_angle: 0.5,
                ..d
            }),
            "turret.min_angle"
        );
        assert_eq!(
            bad(TurretConfig {
                max_angle: f64::NAN,
                ..d
            }),
            "turret.max_angle"
        );
        assert_eq!(
            bad(TurretConfig {
                min_angle: -4.0,
                max_angle: 3.0,
                ..d
            }),
            "turret.max_angle"
        );
        assert_eq!(
            bad(TurretConfig {
                min_angle: 0.0,
                max_angle: 0.0,
                ..d
            }),
            "turret.max_angle"
        );
        assert_eq!(
            bad(TurretConfig {
                settle_time: -0.1,
                ..d
            }),
            "turret.settle_time"
        );
        assert_eq!(
            bad(TurretConfig {
                step_rate: 0.0,
                ..d
            }),
            "turret.step_rate"
        );
    }

    proptest! {
        #[test]
        fn never_leaves_the_cable_limits(
            targets in proptest::collection::vec(-10.0f64..10.0, 1..20),
            lo in -PI..0.0,
            span in 0.5f64..TAU,
        ) {
            let hi = (lo + span).max(0.0);
            let cfg = TurretConfig {
                steps_per_turn: 512,
                min_angle: lo,
                max_angle: hi,
                ..TurretConfig::default()
            };
            prop_assume!(cfg.validate().is_ok());
            let mut t = turret(cfg);
            let (min, max) = t.step_limits();
            for target in targets {
                let planned = t.set_target(target);
                prop_assert!(planned.unsigned_abs() <= (max - min).unsigned_abs());
                while !t.step_towards().unwrap() {
                    let p = t.stepper().position();
                    prop_assert!(p >= min && p <= max, "{} outside {}..={}", p, min, max);
                }
                // The turret points at the target when it is reachable.
                if t.is_reachable(target) {
                    let err = angle_diff(t.angle(), target).abs();
                    prop_assert!(err <= 0.5 / t.steps_per_radian() + 1e-9, "err {}", err);
                }
            }
        }

        #[test]
        fn short_way_is_taken_unless_it_crosses_a_limit(a in -3.1f64..3.1, b in -3.1f64..3.1) {
            let mut t = turret(TurretConfig::default());
            go(&mut t, a);
            let cur = t.angle();
            let short = angle_diff(cur, b);
            prop_assume!(((cur + short).abs() - PI).abs() > 1e-3);
            let moved = t.steps_to_angle(t.plan_move(b));
            let step = 1.0 / t.steps_per_radian();
            if (cur + short).abs() < PI {
                prop_assert!((moved - short).abs() <= step, "{} vs short {}", moved, short);
            } else {
                let long = if short > 0.0 { short - TAU } else { short + TAU };
                prop_assert!((moved - long).abs() <= step, "{} vs long {}", moved, long);
            }
        }
    }
}
