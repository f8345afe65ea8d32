//! `--set` overrides: [`Scenario::set_override`] and the key paths it takes.

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use serde::Deserialize;
use toml::de::DeValue;

use super::check::{Checker, join_key};
use super::keys::{Field, OBSTACLE, TOP, Ty, suggest};
use super::location::{LineIndex, Loc};
use super::{Scenario, ScenarioError, ScenarioErrorKind};

#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// Split `world.obstacles[2].radius` into segments.
fn split_path(path: &str) -> Option<Vec<Seg>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() {
            return None;
        }
        out.push(Seg::Key(name.to_owned()));
        while !rest.is_empty() {
            let close = rest.find(']')?;
            let idx: usize = rest.get(1..close)?.parse().ok()?;
            out.push(Seg::Index(idx));
            rest = &rest[close + 1..];
        }
    }
    Some(out)
}

/// Set the value at `segs` inside `v` (creating missing tables) to `value`.
fn set_in(v: &mut toml::Value, segs: &[Seg], value: toml::Value) -> Result<(), String> {
    let Some((first, rest)) = segs.split_first() else {
        *v = value;
        return Ok(());
    };
    match first {
        Seg::Key(k) => {
            let toml::Value::Table(t) = v else {
                return Err(format!("cannot set `{k}`: its parent is not a table"));
            };
            if rest.is_empty() {
                let _ = t.insert(k.clone(), value);
                return Ok(());
            }
            let next = t
                .entry(k.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            set_in(next, rest, value)
        }
        Seg::Index(i) => {
            let toml::Value::Array(a) = v else {
                return Err("the list does not exist (no entries yet)".to_owned());
            };
            let len = a.len();
            let Some(item) = a.get_mut(*i) else {
                return Err(format!(
                    "index {i} is out of range: the list has {len} entries"
                ));
            };
            set_in(item, rest, value)
        }
    }
}

impl Scenario {
    /// Set the key `dotted_key` (e.g. `controller.k1` or `world.obstacles[0].radius`) to
    /// `value_text`, parsed as a TOML value (a bare word is taken as a string where the key
    /// takes a string, so `sim.mode=continuous` works). The key is checked against the
    /// schema (with a suggestion for typos) and the value's type against the key's; range
    /// errors show up in [`Scenario::to_setup`], located at the override (`--set`).
    pub fn set_override(
        &mut self,
        dotted_key: &str,
        value_text: &str,
    ) -> Result<(), ScenarioError> {
        let value_col = dotted_key.chars().count() + 2;
        let err =
            |column: usize, kind: ScenarioErrorKind, message: String, value: Option<String>| {
                ScenarioError {
                    file: "--set".to_owned(),
                    line: Some(1),
                    column: Some(column),
                    key: dotted_key.to_owned(),
                    value,
                    message,
                    kind,
                }
            };
        let segs = split_path(dotted_key).ok_or_else(|| {
            err(
                1,
                ScenarioErrorKind::Syntax,
                format!("`{dotted_key}` is not a key path like `controller.k1` or `world.obstacles[0].radius`"),
                None,
            )
        })?;
        // Walk the schema.
        let mut fields: &[Field] = TOP;
        let mut ty: Option<Ty> = None;
        let mut walked = String::new();
        let mut column = 1;
        for seg in &segs {
            match seg {
                Seg::Key(k) => {
                    if let Some(Ty::Obstacles | Ty::Shapes) = ty {
                        return Err(err(
                            column,
                            ScenarioErrorKind::Syntax,
                            format!("`{walked}` is a list: index it, e.g. `{walked}[0].{k}`"),
                            None,
                        ));
                    }
                    let full = join_key(&walked, k);
                    let Some(fd) = fields.iter().find(|fd| fd.key == k) else {
                        let suggestion = suggest(k, fields.iter().map(|fd| fd.key));
                        let message = match &suggestion {
                            Some(s) => format!("unknown key `{full}`; did you mean `{s}`?"),
                            None => format!("unknown key `{full}`"),
                        };
                        return Err(err(
                            column,
                            ScenarioErrorKind::UnknownKey { suggestion },
                            message,
                            None,
                        ));
                    };
                    if let Some(t) = ty
                        && !matches!(t, Ty::Table(_))
                    {
                        return Err(err(
                            column,
                            ScenarioErrorKind::UnknownKey { suggestion: None },
                            format!("unknown key `{full}`: `{walked}` has no keys"),
                            None,
                        ));
                    }
                    ty = Some(fd.ty);
                    if let Ty::Table(sub) = fd.ty {
                        fields = sub;
                    }
                    column += k.chars().count() + 1;
                    walked = full;
                }
                Seg::Index(i) => {
                    if !matches!(ty, Some(Ty::Obstacles | Ty::Shapes)) {
                        return Err(err(
                            column,
                            ScenarioErrorKind::Syntax,
                            format!("`{walked}` is not a list of obstacles or shapes"),
                            None,
                        ));
                    }
                    ty = Some(Ty::Table(OBSTACLE));
                    fields = OBSTACLE;
                    walked = format!("{walked}[{i}]");
                    column += format!("[{i}]").len();
                }
            }
        }
        let ty = ty.unwrap_or(Ty::Table(TOP));
        // Parse the value; a bare word for a string key is a string.
        let quoted;
        let text = match DeValue::parse(value_text) {
            Ok(_) => value_text,
            Err(_) if matches!(ty, Ty::Str | Ty::Choice(_)) => {
                quoted = toml::Value::String(value_text.to_owned()).to_string();
                quoted.as_str()
            }
            Err(e) => {
                let off = e.span().map_or(0, |s| s.start);
                return Err(err(
                    value_col + value_text.get(..off).map_or(0, |s| s.chars().count()),
                    ScenarioErrorKind::Syntax,
                    format!("`{value_text}` is not a TOML value: {}", e.message().trim()),
                    Some(value_text.to_owned()),
                ));
            }
        };
        let tree = DeValue::parse(text).map_err(|e| {
            err(
                value_col,
                ScenarioErrorKind::Syntax,
                format!("`{value_text}` is not a TOML value: {}", e.message().trim()),
                Some(value_text.to_owned()),
            )
        })?;
        let mut checker = Checker {
            text,
            lines: LineIndex::new(text),
            file: "--set",
            locs: Vec::new(),
        };
        if let Err(mut e) = checker.value(dotted_key, &tree, ty) {
            e.line = Some(1);
            e.column = Some(value_col + e.column.map_or(0, |c| c.saturating_sub(1)));
            return Err(e);
        }
        let value =
            toml::Value::deserialize(toml::de::ValueDeserializer::parse(text).map_err(|e| {
                err(
                    value_col,
                    ScenarioErrorKind::Syntax,
                    e.message().trim().to_owned(),
                    Some(value_text.to_owned()),
                )
            })?)
            .map_err(|e| {
                err(
                    value_col,
                    ScenarioErrorKind::WrongType,
                    e.message().trim().to_owned(),
                    Some(value_text.to_owned()),
                )
            })?;
        // Put it into the scenario's TOML tree and read the scenario back.
        let root = toml::Table::try_from(&*self).map_err(|e| {
            err(
                1,
                ScenarioErrorKind::Invalid,
                format!("cannot apply the override: {e}"),
                None,
            )
        })?;
        let invalid = |m: String| {
            err(
                value_col,
                ScenarioErrorKind::Invalid,
                m,
                Some(value_text.to_owned()),
            )
        };
        let mut root = toml::Value::Table(root);
        set_in(&mut root, &segs, value).map_err(invalid)?;
        let mut next =
            Scenario::deserialize(root).map_err(|e| invalid(e.message().trim().to_owned()))?;
        let mut origin = core::mem::take(&mut self.origin);
        origin.forget(dotted_key);
        for l in checker.locs {
            origin.locs.push(Loc {
                file: "--set".to_owned(),
                line: 1,
                column: value_col + l.column - 1,
                ..l
            });
        }
        next.origin = origin;
        *self = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{MIN, parse};
    use super::super::{ConicalSetting, SimModeName};
    use super::*;

    #[test]
    fn override_sets_a_value_and_keeps_the_rest() {
        let mut s = Scenario::builtin("paper-fig2b").unwrap().unwrap();
        s.set_override("controller.k1", "3").unwrap();
        s.set_override("sim.mode", "continuous").unwrap();
        s.set_override("world.obstacles[0].shapes[0].radius", "0.05")
            .unwrap();
        assert_eq!(s.controller.k1, Some(3.0));
        assert_eq!(s.controller.k2, Some(5.0));
        assert_eq!(s.sim.mode, Some(SimModeName::Continuous));
        let shapes = s.world.obstacles[0].shapes.as_ref().unwrap();
        assert_eq!(shapes[0].radius, Some(0.05));
        assert_eq!(s.to_setup().unwrap().navigator.controller.k1, 3.0);
    }

    #[test]
    fn override_of_a_new_section_creates_it() {
        let mut s = parse(MIN).unwrap();
        s.set_override("grid.conical", "true").unwrap();
        assert_eq!(s.grid.conical, Some(ConicalSetting::Enabled(true)));
    }

    #[test]
    fn override_with_a_typo_suggests_the_key() {
        let mut s = parse(MIN).unwrap();
        let e = s.set_override("controller.k3", "7").unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set:1:12: unknown key `controller.k3`; did you mean `k2`?"
        );
        let e = s.set_override("controler.k1", "7").unwrap_err();
        assert_eq!(
            e.kind,
            ScenarioErrorKind::UnknownKey {
                suggestion: Some("controller".into())
            }
        );
    }

    #[test]
    fn override_with_a_wrong_type_is_rejected_at_the_value() {
        let mut s = parse(MIN).unwrap();
        let e = s.set_override("controller.k1", "[1, 2]").unwrap_err();
        assert_eq!(e.file, "--set");
        assert_eq!(e.column, Some(15));
        assert!(
            e.to_string().contains("expected a number, got an array"),
            "{e}"
        );
        let e = s.set_override("vff.force_source", "grd").unwrap_err();
        assert!(e.to_string().contains("did you mean \"grid\""), "{e}");
        let e = s
            .set_override("world.obstacles[3].radius", "1")
            .unwrap_err();
        assert!(e.to_string().contains("list does not exist"), "{e}");
    }

    #[test]
    fn override_with_a_bad_value_is_located_at_the_override() {
        let mut s = parse("[target]\nposition = [2.0, 0.0]\n[controller]\nk1 = 1\n").unwrap();
        s.set_override("controller.k1", "-3").unwrap();
        let e = s.to_setup().unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set:1:15: controller.k1 = -3: expected a finite number >= 0"
        );
    }
}
