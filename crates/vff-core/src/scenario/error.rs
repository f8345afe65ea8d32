//! The error of a scenario, located in its file: [`ScenarioError`] and its kind.

use alloc::string::String;
use core::fmt;

/// What kind of problem a [`ScenarioError`] reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScenarioErrorKind {
    /// The text is not valid TOML.
    Syntax,
    /// A key or section not in the schema; `suggestion` is the nearest known key.
    UnknownKey {
        /// The nearest known key at that level, if one is close.
        suggestion: Option<String>,
    },
    /// A value of the wrong TOML type.
    WrongType,
    /// A required key is missing.
    Missing,
    /// Two keys that exclude each other, or a key that does not apply here.
    Conflict,
    /// A value out of its allowed range (the engine's validations included).
    Invalid,
}

/// An error in a scenario, located in its file.
///
/// Displays as `file:line:column: key = value: message`, e.g.
/// `paper.toml:12:6: controller.k1 = -3: expected a finite number >= 0`; the position is left
/// out when unknown (a key that was not written), the value when it was not written.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file name (`--set` for a command-line override).
    pub file: String,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// 1-based column (in characters), if known.
    pub column: Option<usize>,
    /// The key path, e.g. `controller.k1` or `world.obstacles[2].radius` (empty for syntax
    /// errors).
    pub key: String,
    /// The value as written, if it was written.
    pub value: Option<String>,
    /// What went wrong / what is allowed, e.g. `expected a finite number >= 0`.
    pub message: String,
    /// The kind of problem.
    pub kind: ScenarioErrorKind,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        write!(f, ": ")?;
        match (&self.kind, &self.value) {
            (ScenarioErrorKind::Syntax | ScenarioErrorKind::UnknownKey { .. }, _) => {
                write!(f, "{}", self.message)
            }
            _ if self.key.is_empty() => write!(f, "{}", self.message),
            (_, Some(v)) => write!(f, "{} = {}: {}", self.key, v, self.message),
            (_, None) => write!(f, "{}: {}", self.key, self.message),
        }
    }
}

impl core::error::Error for ScenarioError {}

#[cfg(test)]
mod tests {
    use alloc::string::ToString;

    use super::super::test_support::setup_of;

    #[test]
    fn display_matches_the_documented_format() {
        let e = setup_of("[target]\nposition = [1, 0]\n\n\n\n\n\n\n\n\n[controller]\nk1 = -3\n")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.toml:12:6: controller.k1 = -3: expected a finite number >= 0"
        );
    }
}
