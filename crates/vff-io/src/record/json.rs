//! JSON text helpers: messages are written by hand into a reused buffer, so there is no
//! allocation per message once the buffer has grown.

use alloc::vec::Vec;
use std::io::Write;

use vff_core::math::{Vec2, sin_cos};

use super::{LINE_THICKNESS, LINE_Z};

/// Appending text to the JSON byte buffer.
pub(super) trait PushStr {
    /// Append `text`'s bytes.
    fn push_str(&mut self, text: &str);
}

impl PushStr for Vec<u8> {
    fn push_str(&mut self, text: &str) {
        self.extend_from_slice(text.as_bytes());
    }
}

/// A finite number in its shortest round-trip form (full `f64` precision); `null` for NaN
/// and infinities, which JSON cannot carry.
pub(super) fn num(s: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        s.push_str(zmij::Buffer::new().format_finite(v));
    } else {
        s.push_str("null");
    }
}

/// A number rounded to 1e-6 (micrometres, microradians), as a plain decimal without
/// trailing zeros: shorter and much faster than [`num`]. Used for everything that is only
/// drawn; `/robot/pose` and `/tf` keep full precision. Magnitudes beyond 2^53 * 1e-6 fall
/// back to [`num`].
pub(super) fn fix(s: &mut Vec<u8>, v: f64) {
    let scaled = v * 1e6;
    if scaled.is_nan() || scaled.abs() >= 9.0e15 {
        num(s, v);
        return;
    }
    // Round half away from zero. Below 2^53 the fraction of a float is exact, so this is
    // `round` without its cost.
    let whole = scaled as i64;
    let frac = scaled - whole as f64;
    let n = if frac >= 0.5 {
        whole + 1
    } else if frac <= -0.5 {
        whole - 1
    } else {
        whole
    };
    // Digits from the right: at most 10 integer digits (|v| < 9e9), the point, 6 decimals
    // and the sign.
    let mut out = [0u8; 24];
    let mut i = out.len();
    let mut put = |byte: u8| {
        i -= 1;
        if let Some(slot) = out.get_mut(i) {
            *slot = byte;
        }
    };
    let u = n.unsigned_abs();
    let mut decimals = u % 1_000_000;
    let mut integer = u / 1_000_000;
    if decimals != 0 {
        let mut count = 6;
        while decimals % 10 == 0 {
            decimals /= 10;
            count -= 1;
        }
        for _ in 0..count {
            put(b'0' + (decimals % 10) as u8);
            decimals /= 10;
        }
        put(b'.');
    }
    loop {
        put(b'0' + (integer % 10) as u8);
        integer /= 10;
        if integer == 0 {
            break;
        }
    }
    if n < 0 {
        put(b'-');
    }
    s.extend_from_slice(out.get(i..).unwrap_or(&[]));
}

/// An unsigned integer.
pub(super) fn int(s: &mut Vec<u8>, mut v: u64) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    while let Some(d) = i.checked_sub(1).and_then(|j| buf.get_mut(j)) {
        *d = b'0' + (v % 10) as u8;
        i -= 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    s.extend_from_slice(buf.get(i..).unwrap_or(&[]));
}

/// A JSON string literal.
pub(super) fn string(s: &mut Vec<u8>, text: &str) {
    s.push(b'"');
    for c in text.chars() {
        match c {
            '"' => s.push_str("\\\""),
            '\\' => s.push_str("\\\\"),
            '\n' => s.push_str("\\n"),
            '\r' => s.push_str("\\r"),
            '\t' => s.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(s, "\\u{:04x}", c as u32);
            }
            c => {
                let mut utf8 = [0u8; 4];
                s.push_str(c.encode_utf8(&mut utf8));
            }
        }
    }
    s.push(b'"');
}

/// `{"sec": .., "nsec": ..}` of `ns` nanoseconds.
pub(super) fn time(s: &mut Vec<u8>, ns: u64) {
    s.push_str("{\"sec\":");
    int(s, ns / 1_000_000_000);
    s.push_str(",\"nsec\":");
    int(s, ns % 1_000_000_000);
    s.push(b'}');
}

/// How numbers are written: [`num`] (exact) or [`fix`] (1e-6).
type Num = fn(&mut Vec<u8>, f64);

pub(super) fn vec3(s: &mut Vec<u8>, n: Num, x: f64, y: f64, z: f64) {
    s.push_str("{\"x\":");
    n(s, x);
    s.push_str(",\"y\":");
    n(s, y);
    s.push_str(",\"z\":");
    n(s, z);
    s.push(b'}');
}

/// The quaternion of a rotation by `yaw` (rad) about z.
pub(super) fn quat_yaw(s: &mut Vec<u8>, n: Num, yaw: f64) {
    let (sn, cs) = sin_cos(0.5 * yaw);
    s.push_str("{\"x\":0,\"y\":0,\"z\":");
    n(s, sn);
    s.push_str(",\"w\":");
    n(s, cs);
    s.push(b'}');
}

pub(super) fn pose(s: &mut Vec<u8>, n: Num, x: f64, y: f64, z: f64, yaw: f64) {
    s.push_str("{\"position\":");
    vec3(s, n, x, y, z);
    s.push_str(",\"orientation\":");
    quat_yaw(s, n, yaw);
    s.push(b'}');
}

pub(super) fn color(s: &mut Vec<u8>, c: [f64; 4]) {
    let [r, g, b, a] = c;
    s.push_str("{\"r\":");
    fix(s, r);
    s.push_str(",\"g\":");
    fix(s, g);
    s.push_str(",\"b\":");
    fix(s, b);
    s.push_str(",\"a\":");
    fix(s, a);
    s.push(b'}');
}

/// An arrow from `(x, y)` along `yaw`, `length` m long in all.
pub(super) fn arrow(s: &mut Vec<u8>, x: f64, y: f64, yaw: f64, length: f64, c: [f64; 4]) {
    let head = (0.25 * length).min(0.08);
    s.push_str("{\"pose\":");
    pose(s, fix, x, y, 0.05, yaw);
    s.push_str(",\"shaft_length\":");
    fix(s, length - head);
    s.push_str(",\"shaft_diameter\":0.02,\"head_length\":");
    fix(s, head);
    s.push_str(",\"head_diameter\":0.05,\"color\":");
    color(s, c);
    s.push(b'}');
}

/// The opening fields of a `SceneEntity` up to (and including the comma before) `metadata`.
pub(super) fn entity_head(s: &mut Vec<u8>, ns: u64, frame: &str, id: &str, frame_locked: bool) {
    s.push_str("{\"timestamp\":");
    time(s, ns);
    s.push_str(",\"frame_id\":");
    string(s, frame);
    s.push_str(",\"id\":");
    string(s, id);
    s.push_str(",\"lifetime\":{\"sec\":0,\"nsec\":0},\"frame_locked\":");
    s.push_str(if frame_locked { "true" } else { "false" });
    s.push(b',');
}

pub(super) fn empty_lists(s: &mut Vec<u8>, names: &[&str]) {
    for (i, n) in names.iter().enumerate() {
        if i > 0 {
            s.push(b',');
        }
        let _ = write!(s, "\"{n}\":[]");
    }
}

/// The items of `shapes` that `f` writes (it returns `false` for a shape it skips), comma
/// separated.
pub(super) fn list<T>(s: &mut Vec<u8>, items: &[T], mut f: impl FnMut(&mut Vec<u8>, &T) -> bool) {
    let mut first = true;
    for it in items {
        let mark = s.len();
        if !first {
            s.push(b',');
        }
        if f(s, it) {
            first = false;
        } else {
            s.truncate(mark);
        }
    }
}

pub(super) fn line(s: &mut Vec<u8>, kind: u8, d: Vec2, points: &[Vec2], c: [f64; 4]) {
    let _ = write!(s, "{{\"type\":{kind},\"pose\":");
    pose(s, fix, d.x, d.y, LINE_Z, 0.0);
    s.push_str(",\"thickness\":");
    fix(s, LINE_THICKNESS);
    s.push_str(",\"scale_invariant\":false,\"points\":[");
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            s.push(b',');
        }
        vec3(s, fix, p.x, p.y, 0.0);
    }
    s.push_str("],\"color\":");
    color(s, c);
    s.push_str(",\"colors\":[],\"indices\":[]}");
}

pub(super) const BASE64: &[u8; 64] =
    b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 (with `=` padding) of `data`, appended to `s`.
pub(super) fn base64(s: &mut Vec<u8>, data: &[u8]) {
    let sym = |n: u32, shift: u32| BASE64.get(((n >> shift) & 63) as usize).copied();
    let start = s.len();
    s.resize(start + data.len().div_ceil(3) * 4, b'=');
    let Some(out) = s.get_mut(start..) else {
        return;
    };
    let mut quads = out.chunks_exact_mut(4);
    let mut triples = data.chunks_exact(3);
    // Triples first: zip stops on them without taking the quad the remainder needs.
    for (triple, quad) in (&mut triples).zip(&mut quads) {
        if let ([q0, q1, q2, q3], &[b0, b1, b2]) = (quad, triple) {
            let n = (u32::from(b0) << 16) | (u32::from(b1) << 8) | u32::from(b2);
            *q0 = sym(n, 18).unwrap_or(b'=');
            *q1 = sym(n, 12).unwrap_or(b'=');
            *q2 = sym(n, 6).unwrap_or(b'=');
            *q3 = sym(n, 0).unwrap_or(b'=');
        }
    }
    // One or two bytes left: two or three symbols, the rest stays padding.
    let rest = triples.remainder();
    if let (Some(quad), Some(&b0)) = (quads.next(), rest.first()) {
        let b1 = rest.get(1).copied();
        let n = (u32::from(b0) << 16) | (u32::from(b1.unwrap_or(0)) << 8);
        if let [q0, q1, q2, _] = quad {
            *q0 = sym(n, 18).unwrap_or(b'=');
            *q1 = sym(n, 12).unwrap_or(b'=');
            if b1.is_some() {
                *q2 = sym(n, 6).unwrap_or(b'=');
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::encode::nanos;
    use crate::record::tests::decode_base64;
    use serde_json::Value;

    #[test]
    fn base64_matches_the_rfc_4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = Vec::new();
            base64(&mut s, raw.as_bytes());
            assert_eq!(s, enc.as_bytes());
        }
        let all: Vec<u8> = (0..=255).collect();
        let mut s = Vec::new();
        base64(&mut s, &all);
        assert_eq!(decode_base64(core::str::from_utf8(&s).unwrap()), all);
    }

    #[test]
    fn json_text_helpers_escape_and_keep_numbers_valid() {
        let mut s = Vec::new();
        string(
            &mut s,
            "a \"quote\", a \\ and a\nnew line\u{1}, \u{e9}\u{1F600}",
        );
        let back: Value = serde_json::from_slice(&s).unwrap();
        assert_eq!(
            back,
            "a \"quote\", a \\ and a\nnew line\u{1}, \u{e9}\u{1F600}"
        );
        for v in [
            0.0,
            -0.0,
            1.0,
            -2.5,
            1e-300,
            3e20,
            0.1,
            f64::MIN_POSITIVE,
            1e-5,
        ] {
            let mut s = Vec::new();
            num(&mut s, v);
            let back: f64 = serde_json::from_slice(&s).unwrap();
            assert!((back - v).abs() <= 1e-15 * v.abs(), "{v} -> {s:?}");
            assert!(s.len() < 30, "{s:?}");
        }
        let mut s = Vec::new();
        num(&mut s, f64::INFINITY);
        assert_eq!(s, b"null");
        let mut s = Vec::new();
        time(&mut s, nanos(12.5));
        assert_eq!(s, b"{\"sec\":12,\"nsec\":500000000}");
        assert_eq!(nanos(-1.0), 0);
        assert_eq!(nanos(f64::NAN), 0);
    }

    #[test]
    fn fixed_numbers_round_to_a_micrometre_and_drop_trailing_zeros() {
        let text = |v: f64| {
            let mut s = Vec::new();
            fix(&mut s, v);
            String::from_utf8(s).unwrap()
        };
        assert_eq!(text(0.0), "0");
        assert_eq!(text(-0.0), "0");
        assert_eq!(text(1.0), "1");
        assert_eq!(text(-2.5), "-2.5");
        assert_eq!(text(0.1), "0.1");
        assert_eq!(text(0.0000004), "0");
        assert_eq!(text(-0.0000006), "-0.000001");
        assert_eq!(text(1.234_567_89), "1.234568");
        assert_eq!(text(0.05), "0.05");
        assert_eq!(text(-123.000_450), "-123.00045");
        assert_eq!(text(6.01), "6.01");
        assert_eq!(text(1e9), "1000000000");
        // Beyond 2^53 micrometres: exact form, still valid JSON.
        let big: f64 = serde_json::from_str(&text(1e20)).unwrap();
        assert_eq!(big, 1e20);
        assert_eq!(text(f64::NAN), "null");
        let mut s = Vec::new();
        int(&mut s, 0);
        s.push(b' ');
        int(&mut s, u64::MAX);
        assert_eq!(s, b"0 18446744073709551615");
    }
}
