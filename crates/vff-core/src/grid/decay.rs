//! Time decay of the grid ([`super::Decay`]).

use super::CertaintyGrid;
use super::bayes::cv_of;
use crate::math::floor;

impl CertaintyGrid {
    /// Let old evidence fade: subtract [`Decay::amount`](super::Decay::amount) from every nonzero cell (saturating
    /// at 0) once per whole [`Decay::interval`](super::Decay::interval) elapsed since the last decay, `now` in
    /// seconds. The first call only starts the decay clock; a `now` earlier than the last
    /// decay time restarts the clock there; a non-finite `now` is ignored. Elapsed time that
    /// is not a whole interval carries over to the next call. No-op without
    /// [`GridConfig::decay`](super::GridConfig::decay). With log-odds evidence ([`GridUpdate::Bayes`](super::GridUpdate::Bayes)) the evidence fades
    /// toward unknown by the log-odds of that many CVs, and the CVs follow it.
    pub fn apply_decay(&mut self, now: f64) {
        let Some(decay) = self.cfg.decay else {
            return;
        };
        if !now.is_finite() {
            return;
        }
        let last = match self.last_decay {
            Some(last) if now >= last => last,
            _ => {
                self.last_decay = Some(now);
                return;
            }
        };
        let steps = floor((now - last) / decay.interval);
        if steps < 1.0 {
            return;
        }
        let total = (steps * f64::from(decay.amount)).min(255.0) as u8;
        self.revision += 1;
        let occupied_cv = self.cfg.occupied_cv;
        if let Some(ev) = self.evidence.as_mut() {
            // Evidence fades toward unknown by the log-odds of `total` CVs, whichever sign it
            // has, and the CVs follow it.
            let step = f32::from(total) * ev.max / f32::from(occupied_cv);
            let prior = ev.prior;
            for (l, c) in ev.logodds.iter_mut().zip(self.cells.iter_mut()) {
                *l = if *l > prior {
                    (*l - step).max(prior)
                } else {
                    (*l + step).min(prior)
                };
                *c = cv_of(*l, ev.max, occupied_cv);
            }
        } else {
            for c in &mut self.cells {
                *c = c.saturating_sub(total);
            }
        }
        self.last_decay = Some(last + steps * decay.interval);
    }

    /// Time of the last decay step (seconds), or `None` before the first
    /// [`apply_decay`](Self::apply_decay) call.
    pub fn last_decay_time(&self) -> Option<f64> {
        self.last_decay
    }
}
