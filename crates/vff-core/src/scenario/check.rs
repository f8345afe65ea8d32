//! The check of a spanned TOML tree against the schema, and [`parse_checked`].

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::keys::{Field, OBSTACLE, TOP, Ty, suggest};
use super::location::{LineIndex, Loc, raw_text};
use super::{Scenario, ScenarioError, ScenarioErrorKind};

fn type_name(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a datetime",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

pub(super) fn join_key(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_owned()
    } else {
        format!("{parent}.{key}")
    }
}

/// Checks a spanned TOML tree against the schema and records where every key was written.
pub(super) struct Checker<'a> {
    pub(super) text: &'a str,
    pub(super) lines: LineIndex<'a>,
    pub(super) file: &'a str,
    pub(super) locs: Vec<Loc>,
}

impl Checker<'_> {
    fn error(
        &self,
        offset: usize,
        key: &str,
        value: Option<String>,
        kind: ScenarioErrorKind,
        message: String,
    ) -> ScenarioError {
        let (line, column) = self.lines.line_col(offset);
        ScenarioError {
            file: self.file.to_owned(),
            line: Some(line),
            column: Some(column),
            key: key.to_owned(),
            value,
            message,
            kind,
        }
    }

    /// Remember where `path` was written; `leaf` values keep their text for messages.
    fn record(&mut self, path: &str, span: core::ops::Range<usize>, leaf: bool) {
        let (line, column) = self.lines.line_col(span.start);
        self.locs.push(Loc {
            path: path.to_owned(),
            file: self.file.to_owned(),
            line,
            column,
            raw: if leaf {
                raw_text(self.text, span)
            } else {
                String::new()
            },
        });
    }

    fn table(
        &mut self,
        path: &str,
        table: &DeTable<'_>,
        fields: &[Field],
    ) -> Result<(), ScenarioError> {
        // Check in the order written, so the first problem in the file is reported.
        let mut entries: Vec<_> = table.iter().collect();
        entries.sort_by_key(|(k, _)| k.span().start);
        for (k, v) in entries {
            let key: &str = k.get_ref();
            let full = join_key(path, key);
            let Some(field) = fields.iter().find(|fd| fd.key == key) else {
                let suggestion = suggest(key, fields.iter().map(|fd| fd.key));
                let what = if path.is_empty() && matches!(v.get_ref(), DeValue::Table(_)) {
                    format!("unknown section `[{full}]`")
                } else {
                    format!("unknown key `{full}`")
                };
                let message = match &suggestion {
                    Some(s) => format!("{what}; did you mean `{s}`?"),
                    None => {
                        let known: Vec<&str> = fields.iter().map(|fd| fd.key).collect();
                        format!("{what}; known keys here: {}", known.join(", "))
                    }
                };
                return Err(self.error(
                    k.span().start,
                    &full,
                    None,
                    ScenarioErrorKind::UnknownKey { suggestion },
                    message,
                ));
            };
            self.value(&full, v, field.ty)?;
        }
        Ok(())
    }

    fn wrong_type(&self, path: &str, v: &Spanned<DeValue<'_>>, ty: Ty) -> ScenarioError {
        self.error(
            v.span().start,
            path,
            Some(raw_text(self.text, v.span())),
            ScenarioErrorKind::WrongType,
            format!("expected {}, got {}", ty.expected(), type_name(v.get_ref())),
        )
    }

    fn numbers(v: &Spanned<DeValue<'_>>, n: usize) -> bool {
        match v.get_ref() {
            DeValue::Array(a) if a.len() == n => a
                .iter()
                .all(|x| matches!(x.get_ref(), DeValue::Integer(_) | DeValue::Float(_))),
            _ => false,
        }
    }

    pub(super) fn value(
        &mut self,
        path: &str,
        v: &Spanned<DeValue<'_>>,
        ty: Ty,
    ) -> Result<(), ScenarioError> {
        let ok = match (ty, v.get_ref()) {
            (Ty::Num, DeValue::Integer(_) | DeValue::Float(_))
            | (Ty::Int, DeValue::Integer(_))
            | (Ty::Bool, DeValue::Boolean(_))
            | (Ty::Str, DeValue::String(_))
            | (Ty::NumOrBool, DeValue::Integer(_) | DeValue::Float(_) | DeValue::Boolean(_)) => {
                true
            }
            (Ty::Choice(options), DeValue::String(s)) => {
                if !options.contains(&s.as_ref()) {
                    let hint = match suggest(s, options.iter().copied()) {
                        Some(c) => format!("; did you mean \"{c}\"?"),
                        None => String::new(),
                    };
                    return Err(self.error(
                        v.span().start,
                        path,
                        Some(raw_text(self.text, v.span())),
                        ScenarioErrorKind::Invalid,
                        format!("expected {}{hint}", ty.expected()),
                    ));
                }
                true
            }
            (Ty::Vec2, _) => Self::numbers(v, 2),
            (Ty::Pose, _) => Self::numbers(v, 3),
            (Ty::Points, DeValue::Array(a)) => {
                for (i, p) in a.iter().enumerate() {
                    self.value(&format!("{path}[{i}]"), p, Ty::Vec2)?;
                }
                true
            }
            (Ty::Table(fields), DeValue::Table(t)) => {
                self.record(path, v.span(), false);
                return self.table(path, t, fields);
            }
            (Ty::Obstacles | Ty::Shapes, DeValue::Array(a)) => {
                self.record(path, v.span(), false);
                for (i, item) in a.iter().enumerate() {
                    let p = format!("{path}[{i}]");
                    match item.get_ref() {
                        DeValue::Table(t) => {
                            self.record(&p, item.span(), false);
                            self.table(&p, t, OBSTACLE)?;
                        }
                        _ => return Err(self.wrong_type(&p, item, Ty::Table(OBSTACLE))),
                    }
                }
                return Ok(());
            }
            _ => false,
        };
        if !ok {
            return Err(self.wrong_type(path, v, ty));
        }
        self.record(path, v.span(), true);
        Ok(())
    }
}

/// Parse `text` as TOML, check it against the schema and deserialize it.
pub(super) fn parse_checked(text: &str, file: &str) -> Result<(Scenario, Vec<Loc>), ScenarioError> {
    let syntax = |e: toml::de::Error, text: &str| {
        let (line, column) = match e.span() {
            Some(s) => {
                let (l, c) = LineIndex::new(text).line_col(s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        ScenarioError {
            file: file.to_owned(),
            line,
            column,
            key: String::new(),
            value: None,
            message: e.message().trim().to_owned(),
            kind: ScenarioErrorKind::Syntax,
        }
    };
    let tree = DeTable::parse(text).map_err(|e| syntax(e, text))?;
    let mut checker = Checker {
        text,
        lines: LineIndex::new(text),
        file,
        locs: Vec::new(),
    };
    checker.table("", tree.get_ref(), TOP)?;
    let lines = checker.lines;
    let locs = checker.locs;
    let scenario: Scenario = toml::from_str(text).map_err(|e| {
        // The schema check passed, so this is a value the schema lets through but serde
        // cannot hold (an integer beyond 64 bits, a missing `kind`): locate it by its span.
        let mut err = syntax(e.clone(), text);
        err.kind = ScenarioErrorKind::Invalid;
        if let Some(span) = e.span()
            && let (line, col) = lines.line_col(span.start)
            && let Some(l) = locs
                .iter()
                .filter(|l| (l.line, l.column) == (line, col))
                .max_by_key(|l| l.path.len())
        {
            err.key = l.path.clone();
            err.value = Some(l.raw.clone());
        }
        err
    })?;
    Ok((scenario, locs))
}

#[cfg(test)]
mod tests {
    use alloc::string::ToString;

    use super::super::test_support::parse;
    use super::*;

    #[test]
    fn unknown_key_error_carries_the_suggestion() {
        let e = parse("[sim]\nt_mx = 3\n").unwrap_err();
        assert_eq!(
            e.kind,
            ScenarioErrorKind::UnknownKey {
                suggestion: Some("t_max".into())
            }
        );
        assert_eq!(
            e.to_string(),
            "t.toml:2:1: unknown key `sim.t_mx`; did you mean `t_max`?"
        );
    }
}
