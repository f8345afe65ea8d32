//! The errors, and finding a key and its value in the file's text for them: a value error
//! tied to a key ([`KeyError`]) becomes one that names the file and line
//! ([`ConfigError`]).

use core::fmt;
use std::borrow::ToOwned;
use std::format;
use std::string::{String, ToString};

use toml::Spanned;
use toml::de::{DeTable, DeValue};
use vff_core::ParamError;
use vff_core::scenario::shared::{self, SectionError};
use vff_core::scenario::{ScenarioError, ScenarioErrorKind};

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// A value error tied to a key, before it is located in a file.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyError {
    /// The dotted key path, e.g. `drive.wheel_radius` or `turret.pins[2]`.
    pub key: String,
    /// The value, as text.
    pub value: String,
    /// What is wrong / what is allowed.
    pub message: String,
}

impl KeyError {
    pub(super) fn new(key: &str, value: f64, allowed: &str) -> Self {
        Self {
            key: key.to_owned(),
            value: format_number(value),
            message: format!("expected {allowed}"),
        }
    }

    pub(super) fn text(key: &str, value: &str, allowed: &str) -> Self {
        Self {
            key: key.to_owned(),
            value: value.to_owned(),
            message: format!("expected {allowed}"),
        }
    }
}

impl From<SectionError> for KeyError {
    fn from(e: SectionError) -> Self {
        Self {
            key: e.key,
            value: e.value.unwrap_or_default(),
            message: e.message,
        }
    }
}

impl From<ParamError> for KeyError {
    fn from(e: ParamError) -> Self {
        KeyError::new(config_key(e.name), e.value, e.allowed)
    }
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` = {}: {}", self.key, self.value, self.message)
    }
}

/// The config key of an engine parameter name where the two differ.
fn config_key(name: &str) -> &str {
    match name {
        "grid.conical.half_angle" => "grid.conical",
        "grid.update.half_angle" => "grid.update",
        "grid.decay.amount" => "grid.decay_amount",
        "grid.decay.interval" => "grid.decay_interval",
        "grid.origin.x" | "grid.origin.y" => "grid.origin",
        "controller.slowdown_repulsion" => "controller.slowdown_repulsion",
        "schedule.turret_steps_per_turn" => "turret.steps_per_turn",
        "schedule.turret_step_rate" => "turret.step_rate",
        "schedule.settle_time" => "turret.settle_time",
        "schedule.ranging_time" | "sensor.max_range" => "srf08.max_range",
        other => other,
    }
}

pub(super) fn format_number(v: f64) -> String {
    if v.is_finite() && v == v.trunc() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// An error in a configuration file: where, which key, which value, what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file name.
    pub file: String,
    /// 1-based line, if known.
    pub line: Option<u32>,
    /// 1-based column (in characters), if known.
    pub column: Option<u32>,
    /// The key path (empty for syntax and I/O errors).
    pub key: String,
    /// The value as written, if there is one.
    pub value: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.file)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        f.write_str(": ")?;
        match (&self.key.is_empty(), &self.value) {
            (false, Some(v)) => write!(f, "`{}` = {v}: {}", self.key, self.message),
            (false, None) => write!(f, "`{}`: {}", self.key, self.message),
            (true, _) => f.write_str(&self.message),
        }
    }
}

impl core::error::Error for ConfigError {}

impl From<ScenarioError> for ConfigError {
    /// A shared section's error, found by the scenario format's check.
    fn from(e: ScenarioError) -> Self {
        let to_u32 = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        // The scenario's unknown-key message names the key; ours shows it already.
        let message = match e.kind {
            ScenarioErrorKind::UnknownKey { .. } => match e.message.split_once("; ") {
                Some((_, rest)) => format!("unknown key; {rest}"),
                None => String::from("unknown key"),
            },
            _ => e.message,
        };
        Self {
            file: e.file,
            line: e.line.map(to_u32),
            column: e.column.map(to_u32),
            key: if e.kind == ScenarioErrorKind::Syntax {
                String::new()
            } else {
                e.key
            },
            value: e.value,
            message,
        }
    }
}

/// The text of a file, for locating keys.
pub(super) struct Doc<'a> {
    pub(super) text: &'a str,
    pub(super) file: &'a str,
}

impl Doc<'_> {
    fn line_col(&self, offset: usize) -> (u32, u32) {
        let before = self.text.get(..offset).unwrap_or(self.text);
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        let to_u32 = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        (to_u32(line), to_u32(col))
    }

    fn raw(&self, span: core::ops::Range<usize>) -> String {
        let s = self.text.get(span).unwrap_or("").trim();
        let first = s.lines().next().unwrap_or("");
        if first.chars().count() > 60 {
            let cut: String = first.chars().take(57).collect();
            format!("{cut}...")
        } else {
            first.to_owned()
        }
    }

    pub(super) fn serde_error(&self, e: &toml::de::Error) -> ConfigError {
        let span = e.span();
        let (line, column) = match span.clone() {
            Some(s) => {
                let (l, c) = self.line_col(s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        let (key, value) = match (span, DeTable::parse(self.text)) {
            (Some(s), Ok(tree)) => match key_at(tree.get_ref(), "", s.start) {
                Some((k, vspan)) => (k, vspan.map(|v| self.raw(v))),
                None => (String::new(), None),
            },
            _ => (String::new(), None),
        };
        ConfigError {
            file: self.file.to_owned(),
            line,
            column,
            key,
            value,
            message: e.message().trim().to_owned(),
        }
    }

    pub(super) fn key_error(&self, mut e: KeyError) -> ConfigError {
        let tree = DeTable::parse(self.text).ok();
        let mut located = tree.as_ref().and_then(|t| find_key(t.get_ref(), &e.key));
        let shared_section = e
            .key
            .split_once('.')
            .is_some_and(|(section, _)| shared::SHARED_SECTIONS.contains(&section));
        if located.is_none() {
            // A value checked in radians that the file wrote in degrees. In a shared section
            // the error names the key written, as a scenario's does.
            let deg = format!("{}_deg", e.key);
            if let Some(span) = tree.as_ref().and_then(|t| find_key(t.get_ref(), &deg)) {
                located = Some(span);
                if shared_section {
                    e.key = deg;
                    e.message.push_str(" (after conversion from degrees)");
                }
            }
        }
        let (line, column, value) = match located {
            Some(span) => {
                let (l, c) = self.line_col(span.start);
                (Some(l), Some(c), Some(self.raw(span)))
            }
            None => (None, None, Some(e.value.clone())),
        };
        // Report the value as written when the key is in the file, else the value used.
        ConfigError {
            file: self.file.to_owned(),
            line,
            column,
            key: e.key,
            value: value
                .filter(|v| !v.is_empty())
                .or(Some(e.value).filter(|v| !v.is_empty())),
            message: e.message,
        }
    }
}

/// The span of the value at dotted `path` (with `[i]` indexes), if written.
fn find_key(table: &DeTable<'_>, path: &str) -> Option<core::ops::Range<usize>> {
    let (head, rest) = match path.find('.') {
        Some(i) => (&path[..i], Some(&path[i + 1..])),
        None => (path, None),
    };
    let (name, index) = match head.find('[') {
        Some(i) => (
            &head[..i],
            head[i + 1..].trim_end_matches(']').parse::<usize>().ok(),
        ),
        None => (head, None),
    };
    let (_, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
    let v: &Spanned<DeValue<'_>> = match index {
        Some(i) => match v.get_ref() {
            DeValue::Array(a) => a.get(i)?,
            _ => return None,
        },
        None => v,
    };
    match (rest, v.get_ref()) {
        (None, _) => Some(v.span()),
        (Some(r), DeValue::Table(t)) => find_key(t, r),
        _ => None,
    }
}

/// The deepest key whose key or value span contains `offset`: its path and value span.
fn key_at(
    table: &DeTable<'_>,
    prefix: &str,
    offset: usize,
) -> Option<(String, Option<core::ops::Range<usize>>)> {
    for (k, v) in table.iter() {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        if let DeValue::Table(t) = v.get_ref()
            && let Some(found) = key_at(t, &path, offset)
        {
            return Some(found);
        }
        if k.span().contains(&offset) {
            return Some((path, None));
        }
        if v.span().contains(&offset) {
            if let DeValue::Array(a) = v.get_ref() {
                for (i, item) in a.iter().enumerate() {
                    if item.span().contains(&offset) {
                        return Some((format!("{path}[{i}]"), Some(item.span())));
                    }
                }
            }
            if !matches!(v.get_ref(), DeValue::Table(_)) {
                return Some((path, Some(v.span())));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::tests::err;

    #[test]
    fn value_errors_name_file_line_key_and_value() {
        let e = err("[drive]\ntrack_width = 0.2\nwheel_radius = -0.03\n");
        assert_eq!(e.key, "drive.wheel_radius");
        assert_eq!(e.value.as_deref(), Some("-0.03"));
        assert_eq!((e.line, e.column), (Some(3), Some(16)));
        assert_eq!(
            e.to_string(),
            "robot.toml:3:16: `drive.wheel_radius` = -0.03: expected a finite number > 0"
        );
    }

    #[test]
    fn unknown_keys_are_located() {
        let e = err("[turret]\nstep_rate = 500\nstepp_rate = 3\n");
        assert_eq!(e.line, Some(3));
        assert_eq!(e.key, "turret.stepp_rate");
        assert!(e.message.contains("unknown field `stepp_rate`"), "{e}");
    }

    #[test]
    fn wrong_types_are_located() {
        let e = err("[srf08]\nmax_gain = \"high\"\n");
        assert_eq!(e.key, "srf08.max_gain");
        assert_eq!(e.value.as_deref(), Some("\"high\""));
        assert_eq!(e.line, Some(2));
    }

    #[test]
    fn pin_values_name_their_index() {
        let e = err("[turret]\npins = [17, -1, 27, 22]\n");
        assert_eq!(e.key, "turret.pins[1]");
        assert_eq!(e.value.as_deref(), Some("-1"));
        assert_eq!((e.line, e.column), (Some(2), Some(13)));
    }

    #[test]
    fn engine_validation_errors_keep_their_key() {
        let e = err("[vff]\nwindow = 32\n");
        assert_eq!(
            (e.key.as_str(), e.value.as_deref()),
            ("vff.window", Some("32"))
        );
        let e = err("[loop]\nmax_sensor_faults = 0\n");
        assert_eq!(e.key, "loop.max_sensor_faults");
        let e = err("[controller]\nv_max = 0\n");
        assert_eq!(e.key, "controller.v_max");
        let e = err("[grid]\ndecay_amount = 2\n");
        assert_eq!(e.key, "grid.decay_interval");
    }

    #[test]
    fn syntax_errors_have_a_position() {
        let e = err("[drive\nwheel_radius = 1\n");
        assert_eq!(e.line, Some(1));
        assert!(e.key.is_empty());
    }
}
