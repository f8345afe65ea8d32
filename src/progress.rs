//! A one-line progress display on stderr, for batches and long runs on a terminal.
//!
//! It is an [`Observer`] of the simulation: at most every 100 ms of wall time it rewrites
//! the line `[2/5] paper-fig2b  t = 12.3 / 120 s`. A single run shows the line only once it
//! has taken more than half a second; in a batch the line appears at once. When disabled
//! (stderr is not a terminal, or `--quiet`) it prints nothing at all.

use core::time::Duration;
use std::io::{IsTerminal, Write};
use std::time::Instant;

use vff_core::sim::Observer;

/// How often the line is redrawn.
const REDRAW: Duration = Duration::from_millis(100);
/// A single run shows progress only after this long.
const SINGLE_RUN_DELAY: Duration = Duration::from_millis(500);

/// Progress of a batch of runs, drawn on stderr.
#[derive(Debug)]
pub struct Progress {
    enabled: bool,
    total: usize,
    index: usize,
    name: String,
    t_max: f64,
    started: Instant,
    last_draw: Option<Instant>,
    drawn: bool,
}

impl Progress {
    /// Progress over `total` runs; shown only if `enabled` (see [`Progress::stderr_enabled`]).
    pub fn new(total: usize, enabled: bool) -> Self {
        Self {
            enabled,
            total,
            index: 0,
            name: String::new(),
            t_max: 0.0,
            started: Instant::now(),
            last_draw: None,
            drawn: false,
        }
    }

    /// Whether progress should be shown: stderr is a terminal and the user did not ask for
    /// quiet.
    pub fn stderr_enabled(quiet: bool) -> bool {
        !quiet && std::io::stderr().is_terminal()
    }

    /// Start run number `index` (0-based) of scenario `name`, simulating up to `t_max` s.
    pub fn start_run(&mut self, index: usize, name: &str, t_max: f64) {
        self.index = index;
        self.name.clear();
        self.name.push_str(name);
        self.t_max = t_max;
        self.started = Instant::now();
        self.last_draw = None;
        if self.enabled && self.total > 1 {
            self.draw(0.0);
        }
    }

    fn draw(&mut self, t: f64) {
        let line = format!(
            "[{}/{}] {}  t = {:.1} / {:.0} s",
            self.index + 1,
            self.total,
            self.name,
            t,
            self.t_max
        );
        let mut err = std::io::stderr().lock();
        // Carriage return, the line, and erase whatever the previous line left behind.
        let _ = write!(err, "\r{line}\x1b[K");
        let _ = err.flush();
        self.last_draw = Some(Instant::now());
        self.drawn = true;
    }

    /// Erase the line (before other output, and at the end).
    pub fn clear(&mut self) {
        if self.drawn {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r\x1b[K");
            let _ = err.flush();
            self.drawn = false;
        }
    }
}

impl Observer for Progress {
    fn keep_going(&mut self, t: f64) -> bool {
        if !self.enabled {
            return true;
        }
        let now = Instant::now();
        let due = match self.last_draw {
            Some(last) => now.duration_since(last) >= REDRAW,
            None => self.total > 1 || now.duration_since(self.started) >= SINGLE_RUN_DELAY,
        };
        if due {
            self.draw(t);
        }
        true
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disabled_progress_never_draws_and_never_cancels() {
        let mut p = Progress::new(3, false);
        p.start_run(0, "a", 10.0);
        for k in 0..1000 {
            assert!(p.keep_going(f64::from(k) * 0.01));
        }
        assert!(!p.drawn);
    }
}
