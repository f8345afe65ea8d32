//! Helpers shared by the scenario tests.

use super::{Scenario, ScenarioError};
use crate::sim::Setup;

pub(super) fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, "t.toml")
}

pub(super) fn setup_of(text: &str) -> Result<Setup, ScenarioError> {
    parse(text)?.to_setup()
}

pub(super) const MIN: &str = "[target]\nposition = [2.0, 0.0]\n";
