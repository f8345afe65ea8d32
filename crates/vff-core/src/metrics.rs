//! Outcome and metrics of a simulated run.
//!
//! Everything is computed from the recorded trajectory samples and readings, in SI units.

use alloc::vec::Vec;

use crate::math::{Vec2, norm};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// The robot came within the goal tolerance of the target (at `time`, s) and stopped.
    Reached {
        /// Time of the first arrival, s.
        time: f64,
    },
    /// The robot's disc touched an obstacle.
    Collided {
        /// When, s.
        time: f64,
        /// Where the robot's centre was, m.
        position: Vec2,
    },
    /// `sim.t_max` passed without arrival.
    Timeout {
        /// The time limit, s.
        time: f64,
    },
    /// No progress toward the target for `sim.stuck_time`: a local-minimum trap (or a robot
    /// that stands still) is detected rather than waited out.
    Stuck {
        /// When the lack of progress was declared, s.
        time: f64,
        /// Where the robot's centre was, m.
        position: Vec2,
    },
}

impl Outcome {
    /// The outcome's name as scripts see it: `reached`, `collided`, `timeout` or `stuck`.
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Reached { .. } => "reached",
            Outcome::Collided { .. } => "collided",
            Outcome::Timeout { .. } => "timeout",
            Outcome::Stuck { .. } => "stuck",
        }
    }

    /// When the run's outcome was decided, s.
    pub fn time(&self) -> f64 {
        match *self {
            Outcome::Reached { time }
            | Outcome::Collided { time, .. }
            | Outcome::Timeout { time }
            | Outcome::Stuck { time, .. } => time,
        }
    }
}

/// One recorded trajectory sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Heading, rad in `(-pi, pi]`.
    pub theta: f64,
    /// Commanded forward speed from this sample on, m/s.
    pub v: f64,
    /// Commanded turn rate from this sample on, rad/s.
    pub omega: f64,
    /// Clearance of the robot's disc to the nearest obstacle, m (infinite in an empty world).
    pub clearance: f64,
}

/// Summary metrics of a run. Times in s, lengths in m, angles in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    /// Time of the first arrival, s (`NaN` if the target was not reached).
    pub time_to_goal: f64,
    /// Duration of the simulated run, s.
    pub duration: f64,
    /// Length of the path driven, m.
    pub path_length: f64,
    /// Straight-line distance from the start to the target, m.
    pub straight_line: f64,
    /// Path length up to the first arrival over the shortest possible one, the straight
    /// line to the tolerance circle (`straight_line - goal_tolerance`), so >= 1; without an
    /// arrival, the whole path over `straight_line`.
    pub path_ratio: f64,
    /// Smallest clearance along the path, m.
    pub min_clearance: f64,
    /// Time-weighted mean clearance, m (finite clearances only; `NaN` if none).
    pub mean_clearance: f64,
    /// Total turning: the integral of |omega| dt, rad.
    pub total_turning: f64,
    /// Sign reversals of the commanded turn rate (each counted when |omega| exceeds the
    /// threshold with the opposite sign of the last significant turn).
    pub turn_reversals: f64,
    /// Zigzag index: `turn_reversals` per metre driven (0 for a smooth path).
    pub zigzag_index: f64,
    /// The farthest the robot was from the target after its first arrival, m (`NaN` if it
    /// never arrived). With the arrival latch this stays within the goal tolerance.
    pub max_distance_after_arrival: f64,
    /// Distance from the final position to the target, m.
    pub final_distance: f64,
    /// Number of range readings taken.
    pub readings: f64,
    /// Readings per second of run time.
    pub readings_per_second: f64,
    /// Fraction of the run time the sensor spent ranging (the turret moves between readings
    /// are not counted), in `[0, 1]`.
    pub sensing_fraction: f64,
    /// Mean commanded speed over the run, m/s.
    pub mean_speed: f64,
}

impl Metrics {
    /// The metrics as `(name, value)` pairs, in a fixed order (the CLI and the Python module
    /// use these names).
    pub fn fields(&self) -> [(&'static str, f64); 16] {
        [
            ("time_to_goal", self.time_to_goal),
            ("duration", self.duration),
            ("path_length", self.path_length),
            ("straight_line", self.straight_line),
            ("path_ratio", self.path_ratio),
            ("min_clearance", self.min_clearance),
            ("mean_clearance", self.mean_clearance),
            ("total_turning", self.total_turning),
            ("turn_reversals", self.turn_reversals),
            ("zigzag_index", self.zigzag_index),
            (
                "max_distance_after_arrival",
                self.max_distance_after_arrival,
            ),
            ("final_distance", self.final_distance),
            ("readings", self.readings),
            ("readings_per_second", self.readings_per_second),
            ("sensing_fraction", self.sensing_fraction),
            ("mean_speed", self.mean_speed),
        ]
    }
}

/// What [`compute`] needs besides the samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricsInput {
    /// The target, m.
    pub target: Vec2,
    /// The start position, m.
    pub start: Vec2,
    /// Time of the first arrival, if any, s.
    pub arrival: Option<f64>,
    /// Number of readings taken.
    pub readings: usize,
    /// Total time spent ranging, s.
    pub ranging_time: f64,
    /// |omega| (rad/s) above which a turn counts for the zigzag index.
    pub zigzag_threshold: f64,
    /// The goal tolerance, m (arrival is within it).
    pub goal_tolerance: f64,
}

/// Compute the metrics of a run from its samples (in time order).
pub fn compute(samples: &[Sample], input: &MetricsInput) -> Metrics {
    let mut m = Metrics {
        straight_line: norm(input.target - input.start),
        readings: input.readings as f64,
        time_to_goal: input.arrival.unwrap_or(f64::NAN),
        max_distance_after_arrival: f64::NAN,
        min_clearance: f64::INFINITY,
        mean_clearance: f64::NAN,
        ..Metrics::default()
    };
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        m.final_distance = m.straight_line;
        return m;
    };
    m.duration = last.t - first.t;
    m.final_distance = norm(input.target - Vec2::new(last.x, last.y));
    let mut path_to_arrival = 0.0;
    let mut clearance_integral = 0.0;
    let mut clearance_time = 0.0;
    let mut last_sign = 0i8;
    let mut speed_integral = 0.0;
    for s in samples {
        m.min_clearance = m.min_clearance.min(s.clearance);
        if let Some(ta) = input.arrival
            && s.t >= ta
        {
            let d = norm(input.target - Vec2::new(s.x, s.y));
            m.max_distance_after_arrival = if m.max_distance_after_arrival.is_nan() {
                d
            } else {
                m.max_distance_after_arrival.max(d)
            };
        }
        if s.omega.abs() > input.zigzag_threshold {
            let sign = if s.omega > 0.0 { 1 } else { -1 };
            if last_sign != 0 && sign != last_sign {
                m.turn_reversals += 1.0;
            }
            last_sign = sign;
        }
    }
    for w in samples.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let dt = b.t - a.t;
        let ds = libm::hypot(b.x - a.x, b.y - a.y);
        m.path_length += ds;
        if input.arrival.is_none_or(|ta| b.t <= ta) {
            path_to_arrival += ds;
        }
        m.total_turning += a.omega.abs() * dt;
        speed_integral += a.v.abs() * dt;
        if a.clearance.is_finite() {
            clearance_integral += a.clearance * dt;
            clearance_time += dt;
        }
    }
    if clearance_time > 0.0 {
        m.mean_clearance = clearance_integral / clearance_time;
    } else if first.clearance.is_finite() {
        m.mean_clearance = first.clearance;
    }
    let shortest = match input.arrival {
        Some(_) => m.straight_line - input.goal_tolerance,
        None => m.straight_line,
    };
    m.path_ratio = if shortest > 0.0 {
        path_to_arrival / shortest
    } else {
        f64::NAN
    };
    m.zigzag_index = if m.path_length > 0.0 {
        m.turn_reversals / m.path_length
    } else {
        0.0
    };
    if m.duration > 0.0 {
        m.readings_per_second = m.readings / m.duration;
        m.sensing_fraction = (input.ranging_time / m.duration).min(1.0);
        m.mean_speed = speed_integral / m.duration;
    }
    m
}

/// Collect `samples` positions as `(x, y)` pairs (handy for plotting and tests).
pub fn positions(samples: &[Sample]) -> Vec<Vec2> {
    samples.iter().map(|s| Vec2::new(s.x, s.y)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    fn s(t: f64, x: f64, y: f64, omega: f64) -> Sample {
        Sample {
            t,
            x,
            y,
            theta: 0.0,
            v: 1.0,
            omega,
            clearance: 1.0 + x,
        }
    }

    fn input(arrival: Option<f64>) -> MetricsInput {
        MetricsInput {
            target: Vec2::new(3.0, 0.0),
            start: Vec2::zeros(),
            arrival,
            readings: 30,
            ranging_time: 0.5,
            zigzag_threshold: 0.1,
            goal_tolerance: 0.0,
        }
    }

    #[test]
    fn straight_path_metrics() {
        let samples = vec![
            s(0.0, 0.0, 0.0, 0.0),
            s(1.0, 1.0, 0.0, 0.0),
            s(3.0, 3.0, 0.0, 0.0),
        ];
        let m = compute(&samples, &input(Some(3.0)));
        assert_eq!(m.path_length, 3.0);
        assert_eq!(m.path_ratio, 1.0);
        assert_eq!(m.turn_reversals, 0.0);
        assert_eq!(m.zigzag_index, 0.0);
        assert_eq!(m.min_clearance, 1.0);
        // Time-weighted: 1.0 for 1 s, 2.0 for 2 s.
        assert!((m.mean_clearance - 5.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.final_distance, 0.0);
        assert_eq!(m.max_distance_after_arrival, 0.0);
        assert_eq!(m.readings_per_second, 10.0);
        assert!((m.sensing_fraction - 0.5 / 3.0).abs() < 1e-12);
        assert_eq!(m.time_to_goal, 3.0);
    }

    #[test]
    fn path_ratio_measures_against_the_tolerance_circle() {
        // The target at 3 m with a 0.5 m tolerance: arriving at 2.5 m along the line is a
        // perfect path.
        let samples = vec![s(0.0, 0.0, 0.0, 0.0), s(2.5, 2.5, 0.0, 0.0)];
        let m = compute(
            &samples,
            &MetricsInput {
                goal_tolerance: 0.5,
                ..input(Some(2.5))
            },
        );
        assert_eq!(m.path_ratio, 1.0);
    }

    #[test]
    fn zigzag_counts_significant_reversals_per_metre() {
        // +, -, (small: ignored), +, - : three reversals over 2 m.
        let om = [0.5, -0.5, 0.05, 0.5, -0.5];
        let samples: Vec<Sample> = om
            .iter()
            .enumerate()
            .map(|(i, &w)| s(i as f64, 0.5 * i as f64, 0.0, w))
            .collect();
        let m = compute(&samples, &input(None));
        assert_eq!(m.turn_reversals, 3.0);
        assert!((m.zigzag_index - 1.5).abs() < 1e-12);
        assert!(m.time_to_goal.is_nan() && m.max_distance_after_arrival.is_nan());
        assert!((m.total_turning - (0.5 + 0.5 + 0.05 + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn empty_run_is_well_defined() {
        let m = compute(&[], &input(None));
        assert_eq!(m.final_distance, 3.0);
        assert_eq!(m.path_length, 0.0);
    }

    #[test]
    fn outcome_names_are_the_contract() {
        let p = Vec2::zeros();
        assert_eq!(Outcome::Reached { time: 1.0 }.name(), "reached");
        assert_eq!(
            Outcome::Collided {
                time: 1.0,
                position: p
            }
            .name(),
            "collided"
        );
        assert_eq!(Outcome::Timeout { time: 1.0 }.name(), "timeout");
        assert_eq!(
            Outcome::Stuck {
                time: 1.0,
                position: p
            }
            .name(),
            "stuck"
        );
    }
}
