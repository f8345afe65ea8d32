//! PGM images (P2 and P5, 8 and 16 bits), as `map_server` reads them.

use alloc::vec::Vec;

use super::*;

/// A greyscale image as read from a PGM file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pgm {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// The largest sample value (white), 1..=65535.
    pub maxval: u16,
    /// Samples, row-major, **top row first** (file order): `data[row * width + col]`.
    pub data: Vec<u16>,
}

impl Pgm {
    /// The sample at column `col`, row `row` (row 0 = top), if inside the image.
    pub fn get(&self, col: usize, row: usize) -> Option<u16> {
        if col < self.width && row < self.height {
            self.data.get(row * self.width + col).copied()
        } else {
            None
        }
    }
}

fn pgm_err(offset: usize, problem: PgmProblem) -> MapError {
    MapError::Pgm { offset, problem }
}

fn is_pgm_ws(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

/// Skip whitespace and `#` comments (to the end of their line) from `pos`.
fn skip_ws_comments(bytes: &[u8], mut pos: usize) -> usize {
    while let Some(&b) = bytes.get(pos) {
        if is_pgm_ws(b) {
            pos += 1;
        } else if b == b'#' {
            while let Some(&c) = bytes.get(pos) {
                pos += 1;
                if c == b'\n' || c == b'\r' {
                    break;
                }
            }
        } else {
            break;
        }
    }
    pos
}

/// Read a decimal integer at `pos` (after skipping whitespace and comments); returns the
/// value, the offset where it starts and the offset just past it.
fn read_uint(
    bytes: &[u8],
    pos: usize,
    field: &'static str,
) -> Result<(u64, usize, usize), MapError> {
    let start = skip_ws_comments(bytes, pos);
    if start >= bytes.len() {
        return Err(pgm_err(start, PgmProblem::UnexpectedEnd { field }));
    }
    let mut end = start;
    let mut value: u64 = 0;
    while let Some(&b) = bytes.get(end) {
        if !b.is_ascii_digit() {
            break;
        }
        value = value
            .checked_mul(10)
            .and_then(|v| v.checked_add(u64::from(b - b'0')))
            .ok_or_else(|| pgm_err(start, PgmProblem::BadNumber { field }))?;
        end += 1;
    }
    if end == start {
        return Err(pgm_err(start, PgmProblem::BadNumber { field }));
    }
    Ok((value, start, end))
}

/// Require whitespace or a comment (or the end of the data) at `pos`.
fn expect_separator(bytes: &[u8], pos: usize, after: &'static str) -> Result<(), MapError> {
    match bytes.get(pos) {
        Some(&b) if !is_pgm_ws(b) && b != b'#' => {
            Err(pgm_err(pos, PgmProblem::MissingWhitespace { after }))
        }
        _ => Ok(()),
    }
}

/// Parse a PGM image: `P5` (binary; 1 byte per sample, or 2 bytes big-endian when
/// `maxval > 255`) or `P2` (ASCII decimal samples). `#` comments may appear anywhere in the
/// header (and between P2 samples). Bytes after the last sample are ignored. Errors give the
/// byte offset and the problem; images above [`MAX_PGM_PIXELS`] are rejected before any
/// allocation.
pub fn parse_pgm(bytes: &[u8]) -> Result<Pgm, MapError> {
    let binary = match bytes.get(..2) {
        Some(b"P5") => true,
        Some(b"P2") => false,
        _ => return Err(pgm_err(0, PgmProblem::BadMagic)),
    };
    expect_separator(bytes, 2, "magic number")?;
    let (w, w_at, pos) = read_uint(bytes, 2, "width")?;
    expect_separator(bytes, pos, "width")?;
    let (h, h_at, pos) = read_uint(bytes, pos, "height")?;
    expect_separator(bytes, pos, "height")?;
    let (maxval, m_at, pos) = read_uint(bytes, pos, "maxval")?;
    if w == 0 {
        return Err(pgm_err(w_at, PgmProblem::ZeroSize { field: "width" }));
    }
    if h == 0 {
        return Err(pgm_err(h_at, PgmProblem::ZeroSize { field: "height" }));
    }
    let maxval16 = match u16::try_from(maxval) {
        Ok(m) if m > 0 => m,
        _ => return Err(pgm_err(m_at, PgmProblem::BadMaxval { value: maxval })),
    };
    let (width, height) = match (usize::try_from(w), usize::try_from(h)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => {
            return Err(pgm_err(
                w_at,
                PgmProblem::TooLarge {
                    width: usize::MAX,
                    height: usize::MAX,
                },
            ));
        }
    };
    let pixels = width
        .checked_mul(height)
        .filter(|&n| n <= MAX_PGM_PIXELS)
        .ok_or_else(|| pgm_err(w_at, PgmProblem::TooLarge { width, height }))?;

    let mut data = Vec::new();
    if binary {
        // Exactly one whitespace byte separates maxval from the raster.
        match bytes.get(pos) {
            Some(&b) if is_pgm_ws(b) => {}
            _ => {
                return Err(pgm_err(
                    pos,
                    PgmProblem::MissingWhitespace { after: "maxval" },
                ));
            }
        }
        let start = pos + 1;
        let bpp = if maxval16 > 255 { 2 } else { 1 };
        let raster = bytes.get(start..).unwrap_or(&[]);
        let found = raster.len() / bpp;
        if found < pixels {
            return Err(pgm_err(
                start + found * bpp,
                PgmProblem::Truncated {
                    expected: pixels,
                    found,
                },
            ));
        }
        data.reserve_exact(pixels);
        for (i, chunk) in raster.chunks_exact(bpp).take(pixels).enumerate() {
            let value = match chunk {
                [hi, lo] => u16::from_be_bytes([*hi, *lo]),
                [b] => u16::from(*b),
                _ => 0,
            };
            if value > maxval16 {
                return Err(pgm_err(
                    start + i * bpp,
                    PgmProblem::SampleAboveMaxval {
                        value: u32::from(value),
                        maxval: maxval16,
                    },
                ));
            }
            data.push(value);
        }
    } else {
        expect_separator(bytes, pos, "maxval")?;
        // A P2 sample takes at least 2 bytes (digit + separator), bounding the allocation.
        data.reserve(pixels.min(bytes.len() / 2 + 1));
        let mut p = pos;
        for i in 0..pixels {
            let at = skip_ws_comments(bytes, p);
            if at >= bytes.len() {
                return Err(pgm_err(
                    at,
                    PgmProblem::Truncated {
                        expected: pixels,
                        found: i,
                    },
                ));
            }
            let (value, start, end) = read_uint(bytes, at, "sample")?;
            if i + 1 < pixels {
                expect_separator(bytes, end, "sample")?;
            }
            let value16 = u16::try_from(value).ok().filter(|&v| v <= maxval16);
            let Some(v) = value16 else {
                return Err(pgm_err(
                    start,
                    PgmProblem::SampleAboveMaxval {
                        value: u32::try_from(value).unwrap_or(u32::MAX),
                        maxval: maxval16,
                    },
                ));
            };
            data.push(v);
            p = end;
        }
    }
    Ok(Pgm {
        width,
        height,
        maxval: maxval16,
        data,
    })
}
