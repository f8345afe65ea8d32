//! Where each key of a scenario was written: [`Origin`] and the line index of a text.

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

/// Where one key's value was written.
#[derive(Debug, Clone)]
pub(super) struct Loc {
    /// Key path, e.g. `controller.k1` or `world.obstacles[0]`.
    pub(super) path: String,
    /// File name (or `--set` for an override).
    pub(super) file: String,
    /// 1-based line.
    pub(super) line: usize,
    /// 1-based column (characters).
    pub(super) column: usize,
    /// The value's text as written.
    pub(super) raw: String,
}

/// The positions of a scenario's keys. Always compares equal: it is not part of the data.
#[derive(Debug, Clone, Default)]
pub(super) struct Origin {
    pub(super) file: String,
    pub(super) locs: Vec<Loc>,
}

impl PartialEq for Origin {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Origin {
    pub(super) fn exact(&self, path: &str) -> Option<&Loc> {
        self.locs.iter().find(|l| l.path == path)
    }

    /// The location of `path`, or of its nearest written ancestor (then without the raw text).
    pub(super) fn lookup(&self, path: &str) -> (Option<&Loc>, bool) {
        if let Some(l) = self.exact(path) {
            return (Some(l), true);
        }
        let mut p = path;
        while let Some(cut) = p.rfind(['.', '[']) {
            p = &p[..cut];
            if let Some(l) = self.exact(p) {
                return (Some(l), false);
            }
        }
        (None, false)
    }

    /// Forget `path` and everything under it.
    pub(super) fn forget(&mut self, path: &str) {
        self.locs.retain(|l| {
            !(l.path == path
                || (l.path.starts_with(path)
                    && matches!(l.path.as_bytes().get(path.len()), Some(b'.' | b'['))))
        });
    }
}

/// The line starts of a text, built once, so that the line and column of each of the
/// checker's many offsets costs a binary search instead of a scan from the start of the
/// file (which made `vff check` quadratic in the number of values).
pub(super) struct LineIndex<'a> {
    text: &'a str,
    /// Byte offset where each line starts (the first is 0).
    starts: Vec<usize>,
    /// The last position asked for: `(byte offset, its line's start, its column)`. Offsets
    /// come mostly in increasing order, so a column on a long line (a 1e6-point polygon
    /// written on one line) is counted on from there, not from the line's start.
    last: core::cell::Cell<(usize, usize, usize)>,
}

impl<'a> LineIndex<'a> {
    pub(super) fn new(text: &'a str) -> Self {
        let mut starts = Vec::with_capacity(text.len() / 32 + 1);
        starts.push(0);
        starts.extend(
            text.bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i + 1),
        );
        Self {
            text,
            starts,
            last: core::cell::Cell::new((0, 0, 1)),
        }
    }

    /// 1-based line and column (in characters) of byte `offset`.
    pub(super) fn line_col(&self, offset: usize) -> (usize, usize) {
        let text = self.text;
        let mut off = offset.min(text.len());
        while !text.is_char_boundary(off) {
            off -= 1;
        }
        // The line: the last start at or before `off`.
        let line = self.starts.partition_point(|&s| s <= off);
        let start = self.starts[line - 1];
        let (last_off, last_start, last_col) = self.last.get();
        let column = if last_start == start && last_off <= off {
            last_col + text[last_off..off].chars().count()
        } else {
            text[start..off].chars().count() + 1
        };
        self.last.set((off, start, column));
        (line, column)
    }
}

/// The value text in `span`, shortened to one line of at most 60 characters.
pub(super) fn raw_text(text: &str, span: core::ops::Range<usize>) -> String {
    let s = text.get(span).unwrap_or("").trim();
    let first = s.lines().next().unwrap_or("");
    if first.chars().count() > 60 || first.len() < s.len() {
        let short: String = first.chars().take(57).collect();
        format!("{short}...")
    } else {
        first.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_characters_from_one() {
        let line_col = |text, off| LineIndex::new(text).line_col(off);
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("é = 1", 4), (1, 4));
    }

    #[test]
    fn one_line_index_answers_every_offset_in_any_order() {
        let text = "a = 1\nbé = [1, 2, 3]\n\n# ü\nc = \"ß\" ";
        let naive = |off: usize| {
            let mut off = off.min(text.len());
            while !text.is_char_boundary(off) {
                off -= 1;
            }
            let before = &text[..off];
            let start = before.rfind('\n').map_or(0, |i| i + 1);
            (
                before.matches('\n').count() + 1,
                before[start..].chars().count() + 1,
            )
        };
        let index = LineIndex::new(text);
        let n = text.len() + 2;
        // Forwards, backwards and jumping about, all from the same index.
        let order = (0..n)
            .chain((0..n).rev())
            .chain((0..n).map(|i| (i * 7) % n));
        for off in order {
            assert_eq!(index.line_col(off), naive(off), "offset {off}");
        }
    }
}
