//! The distribution of how late the loop's ticks start: [`TickJitter`].
//!
//! `vff-robot --report-jitter` records every tick's lateness (the time from its deadline
//! to its start, [`crate::robot::Robot::tick_lateness`]) and prints the median, the 99th
//! percentile and the maximum: on the robot, of the real loop; with `--sim`, of the loop
//! on this machine's clock against the emulated hardware. cyclictest reports the same
//! quantity (wake-up latency) for a bare timer loop.

use std::format;
use std::string::String;
use std::vec;
use std::vec::Vec;

/// Width of one bin of the histogram, s (1 us).
pub const BIN: f64 = 1e-6;
/// Number of bins: lateness up to 50 ms is binned, later ticks only counted (and the
/// latest kept exactly).
pub const BINS: usize = 50_000;

/// A histogram of tick lateness in 1 us bins up to 50 ms, with the exact maximum. Its
/// storage is allocated once by [`TickJitter::new`]; [`TickJitter::record`] allocates
/// nothing, so it can sit in the loop.
#[derive(Debug, Clone, PartialEq)]
pub struct TickJitter {
    bins: Vec<u32>,
    beyond: u64,
    count: u64,
    max: f64,
}

impl Default for TickJitter {
    fn default() -> Self {
        Self::new()
    }
}

impl TickJitter {
    /// An empty histogram.
    pub fn new() -> Self {
        Self {
            bins: vec![0; BINS],
            beyond: 0,
            count: 0,
            max: 0.0,
        }
    }

    /// Count one tick that started `late` s after its deadline (negative or non-finite
    /// values count as on time).
    pub fn record(&mut self, late: f64) {
        let late = if late.is_finite() && late > 0.0 {
            late
        } else {
            0.0
        };
        self.count += 1;
        self.max = self.max.max(late);
        let bin = (late / BIN).floor();
        match self.bins.get_mut(bin as usize) {
            Some(n) if bin < BINS as f64 => *n = n.saturating_add(1),
            _ => self.beyond += 1,
        }
    }

    /// Ticks recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The latest tick's lateness, s (0 with no ticks).
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Ticks later than the histogram's 50 ms.
    pub fn beyond(&self) -> u64 {
        self.beyond
    }

    /// The lateness that a fraction `q` (0..=1) of the ticks did not exceed, s: the upper
    /// edge of the 1 us bin where the count reaches `q` of all ticks (so at most 1 us above
    /// the exact quantile), or the maximum if that lies beyond 50 ms. 0 with no ticks.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let q = if q.is_finite() {
            q.clamp(0.0, 1.0)
        } else {
            1.0
        };
        let need = ((q * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= need {
                return ((i + 1) as f64 * BIN).min(self.max);
            }
        }
        self.max
    }

    /// The median lateness, s.
    pub fn median(&self) -> f64 {
        self.quantile(0.5)
    }

    /// The 99th percentile of the lateness, s.
    pub fn p99(&self) -> f64 {
        self.quantile(0.99)
    }

    /// One line: the median, the 99th percentile and the maximum in ms, and the count.
    pub fn summary(&self) -> String {
        format!(
            "median {:.3} ms, 99th percentile {:.3} ms, max {:.3} ms ({} ticks{})",
            self.median() * 1e3,
            self.p99() * 1e3,
            self.max() * 1e3,
            self.count,
            if self.beyond > 0 {
                format!(", {} later than 50 ms", self.beyond)
            } else {
                String::new()
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut j = TickJitter::new();
        // 1000 ticks: 900 at 10.5 us, 90 at 200.5 us, 9 at 3.0005 ms, one at 80 ms.
        for _ in 0..900 {
            j.record(10.5e-6);
        }
        for _ in 0..90 {
            j.record(200.5e-6);
        }
        for _ in 0..9 {
            j.record(3.0005e-3);
        }
        j.record(0.08);
        assert_eq!(j.count(), 1000);
        assert!((j.median() - 11e-6).abs() < 1e-12, "{}", j.median());
        // The 990th tick is the last at 200.5 us.
        assert!((j.p99() - 201e-6).abs() < 1e-12, "{}", j.p99());
        assert!((j.quantile(0.995) - 3.001e-3).abs() < 1e-12);
        assert_eq!(j.max(), 0.08);
        assert_eq!(j.quantile(1.0), 0.08);
        assert_eq!(j.beyond(), 1);
        assert!(
            j.summary().contains("1 later than 50 ms"),
            "{}",
            j.summary()
        );
    }

    #[test]
    fn on_time_and_nonsense_count_as_zero() {
        let mut j = TickJitter::new();
        assert_eq!((j.median(), j.max()), (0.0, 0.0));
        for late in [-1.0, f64::NAN, 0.0, f64::INFINITY] {
            j.record(late);
        }
        assert_eq!(j.count(), 4);
        assert_eq!(j.max(), 0.0);
        assert_eq!(j.p99(), 0.0);
    }
}
