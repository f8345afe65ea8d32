//! The numbers of a benchmark: the BARN score of a run, Wilson intervals for rates, and the
//! summary of a set of runs.

/// The two-sided 95 % normal quantile.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The BARN Challenge's score of one run: `success * t_opt / clip(t, 2 t_opt, 8 t_opt)`,
/// with `t` the time to the goal (s) and `t_opt` the optimal time (s). A failed run scores 0;
/// so does a run with a non-finite or non-positive `t_opt`. The best possible score is 0.5.
///
/// ```
/// use vff_io::bench::stats::score;
/// assert_eq!(score(true, 10.0, 2.0), 2.0 / 10.0);   // t between 2 and 8 t_opt
/// assert_eq!(score(true, 1.0, 2.0), 0.5);           // faster than 2 t_opt: clipped
/// assert_eq!(score(true, 100.0, 2.0), 0.125);       // slower than 8 t_opt: clipped
/// assert_eq!(score(false, 10.0, 2.0), 0.0);
/// ```
pub fn score(success: bool, t: f64, t_opt: f64) -> f64 {
    if !(success && t_opt.is_finite() && t_opt > 0.0) || t.is_nan() {
        return 0.0;
    }
    t_opt / t.clamp(2.0 * t_opt, 8.0 * t_opt)
}

/// A rate with its 95 % Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rate {
    /// Events counted.
    pub count: usize,
    /// Runs.
    pub runs: usize,
    /// `count / runs` (NaN for no runs).
    pub rate: f64,
    /// Lower end of the 95 % interval.
    pub low: f64,
    /// Upper end of the 95 % interval.
    pub high: f64,
}

/// `count` events in `runs` trials, with the 95 % Wilson score interval (which, unlike the
/// normal approximation, stays inside [0, 1] and is honest at 0 and at `runs`).
///
/// ```
/// use vff_io::bench::stats::wilson;
/// let r = wilson(0, 30);
/// assert_eq!(r.low, 0.0);
/// assert!((r.high - 0.1135).abs() < 1e-4);
/// ```
pub fn wilson(count: usize, runs: usize) -> Rate {
    if runs == 0 {
        return Rate {
            count,
            runs,
            rate: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
        };
    }
    let n = runs as f64;
    let p = count as f64 / n;
    let z2 = Z95 * Z95;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = Z95 / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At 0 and at `runs` the interval ends exactly at 0 and 1 (rounding would leave 1e-18).
    Rate {
        count,
        runs,
        rate: p,
        low: if count == 0 {
            0.0
        } else {
            (centre - half).max(0.0)
        },
        high: if count >= runs {
            1.0
        } else {
            (centre + half).min(1.0)
        },
    }
}

/// The median of `values` (NaN when empty).
pub fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// The mean of `values` (NaN when empty).
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_the_textbook_values() {
        // 15 of 30: 0.5 with [0.3315, 0.6685].
        let r = wilson(15, 30);
        assert_eq!(r.rate, 0.5);
        assert!(
            (r.low - 0.3315).abs() < 1e-4 && (r.high - 0.6685).abs() < 1e-4,
            "{r:?}"
        );
        // 150 of 150: [0.9750, 1].
        let r = wilson(150, 150);
        assert_eq!(r.high, 1.0);
        assert!((r.low - 0.9750).abs() < 1e-4, "{r:?}");
        assert!(wilson(0, 0).rate.is_nan());
    }

    #[test]
    fn score_clips_between_two_and_eight_optimal_times() {
        let t_opt = 6.7159; // BARN world 0
        assert_eq!(score(true, 5.0, t_opt), 0.5);
        assert!((score(true, 20.0, t_opt) - t_opt / 20.0).abs() < 1e-15);
        assert_eq!(score(true, 99.0, t_opt), 0.125);
        assert_eq!(score(false, 20.0, t_opt), 0.0);
        assert_eq!(score(true, 20.0, f64::NAN), 0.0);
    }

    #[test]
    fn median_of_even_and_odd_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }
}
