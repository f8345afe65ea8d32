//! Errors located at the key they concern, engine errors mapped back to the keys they name.

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::{String, ToString};

use super::{Scenario, ScenarioError, ScenarioErrorKind};
use crate::error::ParamError;
use crate::sim::SimError;

impl Scenario {
    /// An error about `key` (a scenario key path), located where the key was written (or its
    /// nearest written parent).
    pub(super) fn error_at(
        &self,
        key: &str,
        value: Option<String>,
        kind: ScenarioErrorKind,
        message: String,
    ) -> ScenarioError {
        let (loc, exact) = self.origin.lookup(key);
        ScenarioError {
            file: loc.map_or_else(|| self.origin.file.clone(), |l| l.file.clone()),
            line: loc.map(|l| l.line),
            column: loc.map(|l| l.column),
            key: key.to_owned(),
            value: match loc {
                Some(l) if exact && !l.raw.is_empty() => Some(l.raw.clone()),
                _ => value,
            },
            message,
            kind,
        }
    }

    /// The `_deg` twin of `key` if that is what was written.
    fn written_key(&self, key: &str) -> String {
        let deg = format!("{key}_deg");
        if self.origin.exact(key).is_none() && self.origin.exact(&deg).is_some() {
            deg
        } else {
            key.to_owned()
        }
    }

    /// Map an engine [`ParamError`] to the scenario key it names.
    pub(super) fn param_error(&self, e: &ParamError) -> ScenarioError {
        let key = match e.name {
            "controller.goal_tolerance" => "target.tolerance".to_owned(),
            "grid.conical.half_angle" => {
                if self.grid.conical_deg.is_some() {
                    "grid.conical_deg".to_owned()
                } else {
                    "grid.conical".to_owned()
                }
            }
            "grid.update.half_angle" => self.written_key("sensor.beam_width"),
            "grid.decay.amount" => "grid.decay_amount".to_owned(),
            "grid.decay.interval" => "grid.decay_interval".to_owned(),
            "grid.origin.x" | "grid.origin.y" => "grid.origin".to_owned(),
            other => self.written_key(other),
        };
        let note = if key.ends_with("_deg") {
            " (after conversion from degrees)"
        } else {
            ""
        };
        self.error_at(
            &key,
            Some(format!("{}", e.value)),
            ScenarioErrorKind::Invalid,
            format!("expected {}{note}", e.allowed),
        )
    }

    /// Map a [`SimError`] of a run of this scenario's setup to the key it concerns.
    pub fn locate_sim_error(&self, e: &SimError) -> ScenarioError {
        match e {
            SimError::Param(p) => self.param_error(p),
            SimError::StartInsideObstacle { clearance, .. } => self.error_at(
                "robot.start",
                None,
                ScenarioErrorKind::Invalid,
                format!(
                    "the robot's disc (robot.radius) overlaps an obstacle by {:.3} m at the start",
                    -clearance
                ),
            ),
            SimError::TargetInsideObstacle { .. } => self.error_at(
                "target.position",
                None,
                ScenarioErrorKind::Invalid,
                "the target is inside an obstacle".to_owned(),
            ),
            SimError::OutsideGrid { what, .. } => self.error_at(
                what,
                None,
                ScenarioErrorKind::Invalid,
                "outside the certainty grid; enlarge [grid] (origin, width, height) or omit them to size it automatically".to_owned(),
            ),
            SimError::ContinuousNeedsIdealSensor { sensor } => self.error_at(
                "sim.mode",
                None,
                ScenarioErrorKind::Conflict,
                format!("continuous mode needs sensor.kind = \"ideal\" (got \"{sensor}\")"),
            ),
            SimError::NotInContinuousMode { key, why } => self.error_at(
                key,
                None,
                ScenarioErrorKind::Conflict,
                format!("does not apply in sim.mode = \"continuous\": {why}"),
            ),
            other => self.error_at("", None, ScenarioErrorKind::Invalid, other.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::setup_of;

    #[test]
    fn values_that_would_make_unbounded_work_or_infinite_ranges_are_located() {
        for (text, key, line) in [
            (
                "[target]\nposition = [1, 0]\ntolerance = 1e308\n",
                "target.tolerance",
                3,
            ),
            (
                "[target]\nposition = [1, 0]\n[sim]\nt_max = 10\ncontrol_period = 1e5\n",
                "sim.control_period",
                5,
            ),
            (
                "[target]\nposition = [1, 0]\n[sensor]\nkind = \"ring\"\n\
                 [schedule]\nranging_time = 1e-6\n",
                "schedule.ranging_time",
                6,
            ),
            (
                "[target]\nposition = [1, 0]\n[sensor]\nkind = \"ring\"\nrays = 100000\n",
                "sensor.rays",
                5,
            ),
        ] {
            let e = setup_of(text).expect_err(key);
            assert_eq!((e.key.as_str(), e.line), (key, Some(line)), "{e}");
        }
    }
}
