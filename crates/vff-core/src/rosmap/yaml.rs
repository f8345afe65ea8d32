//! The map's YAML file (`map.yaml`): the subset of YAML that `map_server` writes.

use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

use super::*;

/// How image pixels become cell values (`mode` in the YAML).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MapMode {
    /// Occupied / free / unknown by the two thresholds.
    #[default]
    Trinary,
    /// Like trinary, with values between the thresholds mapped linearly to 0..=100.
    Scale,
    /// The pixel value is the cell value (0..=100, anything else unknown).
    Raw,
}

impl MapMode {
    /// The YAML spelling: `trinary`, `scale` or `raw`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Trinary => "trinary",
            Self::Scale => "scale",
            Self::Raw => "raw",
        }
    }
}

/// The metadata of a ROS map (`map.yaml`).
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// Image file name, relative to the YAML file's folder unless absolute.
    pub image: String,
    /// Cell size, m per pixel.
    pub resolution: f64,
    /// Pose of the lower-left pixel's corner: x, y (m) and yaw (rad).
    pub origin: Pose2,
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy probability above which a cell is occupied, in `[0, 1]`.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free, in `[0, 1]`.
    pub free_thresh: f64,
    /// How pixels map to cell values.
    pub mode: MapMode,
}

/// A parsed YAML value of the supported subset.
enum YValue {
    Scalar(String),
    List(Vec<String>),
}

/// Remove a comment: `#` at the start or after whitespace, outside quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut prev_ws = true;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) => {
                if c == q {
                    quote = None;
                }
            }
            None => {
                if c == '#' && prev_ws {
                    return line.get(..i).unwrap_or(line);
                }
                if (c == '"' || c == '\'') && prev_ws {
                    quote = Some(c);
                }
            }
        }
        prev_ws = c == ' ' || c == '\t';
    }
    line
}

/// Parse one scalar (bare, single- or double-quoted). `Err` carries a reason.
fn parse_scalar(s: &str) -> Result<String, &'static str> {
    let s = s.trim();
    if let Some(rest) = s.strip_prefix('"') {
        let mut out = String::new();
        let mut chars = rest.chars();
        loop {
            match chars.next() {
                None => return Err("unterminated double-quoted string"),
                Some('"') => break,
                Some('\\') => match chars.next() {
                    Some('\\') => out.push('\\'),
                    Some('"') => out.push('"'),
                    Some('/') => out.push('/'),
                    Some('n') => out.push('\n'),
                    Some('t') => out.push('\t'),
                    Some('r') => out.push('\r'),
                    Some('0') => out.push('\0'),
                    Some('x') => {
                        let hex: String = chars.by_ref().take(2).collect();
                        let code = u8::from_str_radix(&hex, 16).map_err(|_| "bad \\x escape")?;
                        out.push(char::from(code));
                    }
                    _ => return Err("unsupported escape in double-quoted string"),
                },
                Some(c) => out.push(c),
            }
        }
        if !chars.as_str().trim().is_empty() {
            return Err("text after a quoted string");
        }
        Ok(out)
    } else if let Some(rest) = s.strip_prefix('\'') {
        let mut out = String::new();
        let mut chars = rest.chars().peekable();
        loop {
            match chars.next() {
                None => return Err("unterminated single-quoted string"),
                Some('\'') => {
                    if chars.peek() == Some(&'\'') {
                        let _ = chars.next();
                        out.push('\'');
                    } else {
                        break;
                    }
                }
                Some(c) => out.push(c),
            }
        }
        let tail: String = chars.collect();
        if !tail.trim().is_empty() {
            return Err("text after a quoted string");
        }
        Ok(out)
    } else {
        Ok(String::from(s))
    }
}

/// Split a flow list's inside at commas outside quotes.
fn split_flow(inner: &str) -> Result<Vec<String>, &'static str> {
    let mut items = Vec::new();
    let mut quote: Option<char> = None;
    let mut start = 0;
    for (i, c) in inner.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '"' | '\'' => quote = Some(c),
                '[' | ']' | '{' | '}' => return Err("nested collections are not supported"),
                ',' => {
                    items.push(parse_scalar(inner.get(start..i).unwrap_or(""))?);
                    start = i + 1;
                }
                _ => {}
            },
        }
    }
    let last = inner.get(start..).unwrap_or("");
    if !last.trim().is_empty() || !items.is_empty() {
        items.push(parse_scalar(last)?);
    }
    Ok(items)
}

fn parse_value(s: &str) -> Result<YValue, &'static str> {
    let s = s.trim();
    if let Some(rest) = s.strip_prefix('[') {
        let inner = rest
            .strip_suffix(']')
            .ok_or("flow list without a closing `]`")?;
        Ok(YValue::List(split_flow(inner)?))
    } else if s.starts_with('{') {
        Err("flow mappings are not supported")
    } else {
        Ok(YValue::Scalar(parse_scalar(s)?))
    }
}

/// The known keys, in the order `to_yaml` writes them.
const KEYS: [&str; 7] = [
    "image",
    "mode",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
];

pub(super) fn bad(
    key: &'static str,
    line: Option<usize>,
    value: &str,
    expected: &'static str,
) -> MapError {
    MapError::BadValue {
        key,
        line,
        value: String::from(value),
        expected,
    }
}

fn scalar_of<'a>(
    key: &'static str,
    line: usize,
    raw: &str,
    v: &'a YValue,
    expected: &'static str,
) -> Result<&'a str, MapError> {
    match v {
        YValue::Scalar(s) => Ok(s),
        YValue::List(_) => Err(bad(key, Some(line), raw, expected)),
    }
}

fn number_of(key: &'static str, line: usize, raw: &str, s: &str) -> Result<f64, MapError> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(bad(key, Some(line), raw, "a finite number")),
    }
}

impl MapYaml {
    /// Parse the text of a `map.yaml`. See the [module documentation](super) for the subset
    /// and the keys.
    pub fn parse(text: &str) -> Result<Self, MapError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // (line, raw value text, parsed value) per known key.
        let mut found: [Option<(usize, String, YValue)>; 7] = Default::default();
        // Whether the last top-level key was unknown (its indented block is skipped).
        let mut in_unknown_block = false;
        for (i, raw_line) in text.split('\n').enumerate() {
            let line_no = i + 1;
            let raw_line = raw_line.strip_suffix('\r').unwrap_or(raw_line);
            let line = strip_comment(raw_line).trim_end();
            if line.trim().is_empty() {
                continue;
            }
            let syntax = |reason: &'static str| MapError::Syntax {
                line: line_no,
                reason,
                text: String::from(raw_line),
            };
            let indented = line.starts_with(' ') || line.starts_with('\t');
            if indented || line.starts_with("- ") || line == "-" {
                if in_unknown_block {
                    continue;
                }
                return Err(syntax(
                    "indented or block content is not supported (write lists as [a, b, c])",
                ));
            }
            if line == "---" || line == "..." || line.starts_with("--- ") || line.starts_with('%') {
                in_unknown_block = false;
                continue;
            }
            let (key_text, rest) =
                split_key(line).ok_or_else(|| syntax("expected `key: value`"))?;
            let key_name = parse_scalar(key_text).map_err(syntax)?;
            let Some(k) = KEYS.iter().position(|&k| k == key_name) else {
                in_unknown_block = true;
                continue;
            };
            in_unknown_block = false;
            let key = KEYS[k];
            let raw_value = rest.trim();
            if raw_value.is_empty() {
                return Err(bad(
                    key,
                    Some(line_no),
                    raw_value,
                    "a value on the same line",
                ));
            }
            let value = parse_value(raw_value).map_err(syntax)?;
            if found[k].is_some() {
                return Err(MapError::DuplicateKey { key, line: line_no });
            }
            found[k] = Some((line_no, String::from(raw_value), value));
        }

        let take = |k: usize| found[k].as_ref();
        let required = |k: usize| take(k).ok_or(MapError::MissingKey { key: KEYS[k] });

        let (line, raw, v) = required(0)?;
        let image = String::from(scalar_of("image", *line, raw, v, "a file name")?);
        if image.is_empty() {
            return Err(bad("image", Some(*line), raw, "a non-empty file name"));
        }

        let mode = match take(1) {
            None => MapMode::Trinary,
            Some((line, raw, v)) => {
                match scalar_of("mode", *line, raw, v, "trinary, scale or raw")? {
                    "trinary" => MapMode::Trinary,
                    "scale" => MapMode::Scale,
                    "raw" => MapMode::Raw,
                    _ => return Err(bad("mode", Some(*line), raw, "trinary, scale or raw")),
                }
            }
        };

        let (line, raw, v) = required(2)?;
        let s = scalar_of("resolution", *line, raw, v, "a number > 0 (m/pixel)")?;
        let resolution = number_of("resolution", *line, raw, s)?;
        if resolution <= 0.0 {
            return Err(bad(
                "resolution",
                Some(*line),
                raw,
                "a number > 0 (m/pixel)",
            ));
        }

        let (line, raw, v) = required(3)?;
        let origin = match v {
            YValue::List(items) if items.len() == 3 => {
                let mut xyz = [0.0; 3];
                for (slot, item) in xyz.iter_mut().zip(items) {
                    *slot = match item.trim().parse::<f64>() {
                        Ok(x) if x.is_finite() => x,
                        _ => {
                            return Err(bad(
                                "origin",
                                Some(*line),
                                raw,
                                "[x, y, yaw] of finite numbers",
                            ));
                        }
                    };
                }
                Pose2::new(xyz[0], xyz[1], xyz[2])
            }
            _ => {
                return Err(bad(
                    "origin",
                    Some(*line),
                    raw,
                    "[x, y, yaw] of finite numbers",
                ));
            }
        };

        let negate = match take(4) {
            None => false,
            Some((line, raw, v)) => {
                let expected = "0, 1, true or false";
                match scalar_of("negate", *line, raw, v, expected)? {
                    "0" => false,
                    "1" => true,
                    s if s.eq_ignore_ascii_case("false") => false,
                    s if s.eq_ignore_ascii_case("true") => true,
                    _ => return Err(bad("negate", Some(*line), raw, expected)),
                }
            }
        };

        let thresh = |k: usize, default: f64| -> Result<(f64, Option<usize>, String), MapError> {
            match take(k) {
                None => Ok((default, None, String::new())),
                Some((line, raw, v)) => {
                    let expected = "a number in [0, 1]";
                    let s = scalar_of(KEYS[k], *line, raw, v, expected)?;
                    let x = number_of(KEYS[k], *line, raw, s)?;
                    if !(0.0..=1.0).contains(&x) {
                        return Err(bad(KEYS[k], Some(*line), raw, expected));
                    }
                    Ok((x, Some(*line), raw.clone()))
                }
            }
        };
        let (occupied_thresh, _, _) = thresh(5, DEFAULT_OCCUPIED_THRESH)?;
        let (free_thresh, free_line, free_raw) = thresh(6, DEFAULT_FREE_THRESH)?;
        if free_thresh > occupied_thresh {
            let value = if free_raw.is_empty() {
                format!("{free_thresh}")
            } else {
                free_raw
            };
            return Err(MapError::BadValue {
                key: "free_thresh",
                line: free_line,
                value,
                expected: "a number <= occupied_thresh",
            });
        }

        Ok(Self {
            image,
            resolution,
            origin,
            negate,
            occupied_thresh,
            free_thresh,
            mode,
        })
    }

    /// Check the values (for a `MapYaml` built in code); errors carry no line.
    pub fn validate(&self) -> Result<(), MapError> {
        if self.image.is_empty() {
            return Err(bad("image", None, "", "a non-empty file name"));
        }
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(bad(
                "resolution",
                None,
                &format!("{}", self.resolution),
                "a number > 0 (m/pixel)",
            ));
        }
        if !self.origin.is_finite() {
            let o = self.origin;
            return Err(bad(
                "origin",
                None,
                &format!("[{}, {}, {}]", o.x, o.y, o.theta),
                "[x, y, yaw] of finite numbers",
            ));
        }
        for (key, x) in [
            ("occupied_thresh", self.occupied_thresh),
            ("free_thresh", self.free_thresh),
        ] {
            if !(0.0..=1.0).contains(&x) {
                return Err(bad(key, None, &format!("{x}"), "a number in [0, 1]"));
            }
        }
        if self.free_thresh > self.occupied_thresh {
            return Err(bad(
                "free_thresh",
                None,
                &format!("{}", self.free_thresh),
                "a number <= occupied_thresh",
            ));
        }
        Ok(())
    }
}

/// Split `key: value` at the first `:` that ends the key (followed by whitespace or the end
/// of the line), outside quotes.
fn split_key(line: &str) -> Option<(&str, &str)> {
    let mut quote: Option<char> = None;
    let bytes = line.as_bytes();
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => {
                if (c == '"' || c == '\'') && i == 0 {
                    quote = Some(c);
                } else if c == ':' {
                    let next = bytes.get(i + 1).copied();
                    if matches!(next, None | Some(b' ') | Some(b'\t')) {
                        let key = line.get(..i)?.trim();
                        if key.is_empty() {
                            return None;
                        }
                        return Some((key, line.get(i + 1..)?));
                    }
                }
            }
        }
    }
    None
}

/// Whether `s` can be written as a bare YAML scalar and read back as the same string (by
/// this parser and by real YAML parsers).
pub(super) fn is_plain_safe(s: &str) -> bool {
    let Some(first) = s.chars().next() else {
        return false;
    };
    let typed = s.parse::<f64>().is_ok()
        || ["true", "false", "null", "yes", "no", "on", "off", "~"]
            .iter()
            .any(|w| s.eq_ignore_ascii_case(w));
    (first.is_ascii_alphanumeric() || first == '.' || first == '/' || first == '_')
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-' | '/' | '+'))
        && !typed
}

/// `s` as a double-quoted YAML scalar.
pub(super) fn quote_yaml(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\x{:02x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}
