//! ROS `map_server` maps: the YAML metadata and the PGM image (parsing and writing only).
//!
//! The core does no I/O: the caller reads `map.yaml` and the image it names (relative to the
//! YAML file's folder) and hands over the text and the bytes.
//!
//! ```
//! use vff_core::rosmap::{MapYaml, OccupancyMap, parse_pgm};
//! let yaml = MapYaml::parse("image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n").unwrap();
//! // A 2 x 1 image: black (occupied) then white (free).
//! let pgm = parse_pgm(b"P5\n2 1\n255\n\x00\xfe").unwrap();
//! let map = OccupancyMap::from_ros(&yaml, &pgm).unwrap();
//! let world = map.to_world(false).unwrap();
//! assert_eq!(world.len(), 1);
//! ```
//!
//! # The YAML subset
//! [`MapYaml::parse`] reads the flat YAML that map_saver writes: one `key: value` per line,
//! `#` comments (at the start of a line or after whitespace, outside quotes), bare, `'single'`
//! or `"double"` quoted scalars, and flow lists `[a, b, c]`; `---` / `...` document markers
//! and `%` directives are skipped. Keys:
//! - `image` (required): the image file name.
//! - `resolution` (required): metres per pixel, > 0.
//! - `origin` (required): `[x, y, yaw]` of the lower-left pixel's corner, m and rad.
//! - `negate`: `0`/`1` or `true`/`false`; default 0.
//! - `occupied_thresh`, `free_thresh`: in `[0, 1]`, free <= occupied; defaults 0.65 and
//!   0.196 (map_saver's). (nav2 requires these three keys; this parser defaults them.)
//! - `mode`: `trinary` (default), `scale` or `raw`.
//!
//! Unknown keys are ignored, together with any indented block under them, so files with
//! extra metadata still load. A missing required key, a repeated key, or a bad value is an
//! error naming the key, the line (1-based) and the offending text.
//!
//! # Pixels to cells
//! As in `nav2_map_server`: with `p = (maxval - value) / maxval` (or `value / maxval` if
//! `negate`), *trinary* gives occupied (100) if `p > occupied_thresh`, free (0) if
//! `p < free_thresh`, else unknown (-1); *scale* is the same but maps the values in between
//! linearly to `rint(100 (p - free) / (occupied - free))`; *raw* takes
//! `round(255 value / maxval)` as the cell value if it is in `0..=100`, else unknown (and
//! ignores `negate`). The image's top row is the map's highest y: [`OccupancyMap`] row 0 is
//! the image's bottom row.

use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;

use crate::math::{Pose2, Vec2};
use crate::world::{World, WorldError};

/// PGM images.
mod pgm;
/// The map's YAML file.
mod yaml;

pub use pgm::{Pgm, parse_pgm};
pub use yaml::{MapMode, MapYaml};
use yaml::{bad, is_plain_safe, quote_yaml};

/// The largest image accepted, in pixels (2^26, e.g. 8192 x 8192).
pub const MAX_PGM_PIXELS: usize = 1 << 26;

/// Default `occupied_thresh` (map_saver's).
pub const DEFAULT_OCCUPIED_THRESH: f64 = 0.65;
/// Default `free_thresh` (map_saver's).
pub const DEFAULT_FREE_THRESH: f64 = 0.196;

/// ROS OccupancyGrid value of a free cell.
pub const FREE: i8 = 0;
/// ROS OccupancyGrid value of an occupied cell.
pub const OCCUPIED: i8 = 100;
/// ROS OccupancyGrid value of an unknown cell.
pub const UNKNOWN: i8 = -1;

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// What is wrong with a PGM image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PgmProblem {
    /// The file does not start with `P5` (binary) or `P2` (ASCII).
    BadMagic,
    /// The header ended before `field` (`"width"`, `"height"`, `"maxval"`).
    UnexpectedEnd {
        /// The header field that was expected.
        field: &'static str,
    },
    /// `field` is not a decimal integer (or overflows).
    BadNumber {
        /// The header field (or `"sample"` in a P2 raster).
        field: &'static str,
    },
    /// A header token runs straight into the next byte without whitespace.
    MissingWhitespace {
        /// The token after which whitespace was expected.
        after: &'static str,
    },
    /// `width` or `height` is 0.
    ZeroSize {
        /// The header field.
        field: &'static str,
    },
    /// `maxval` is 0 or above 65535.
    BadMaxval {
        /// The value read.
        value: u64,
    },
    /// `width * height` exceeds [`MAX_PGM_PIXELS`].
    TooLarge {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
    },
    /// The raster ends before `width * height` samples.
    Truncated {
        /// Samples needed.
        expected: usize,
        /// Samples present.
        found: usize,
    },
    /// A sample exceeds `maxval`.
    SampleAboveMaxval {
        /// The sample.
        value: u32,
        /// The header's maxval.
        maxval: u16,
    },
}

/// An error reading or converting a ROS map.
#[derive(Debug, Clone, PartialEq)]
pub enum MapError {
    /// Line `line` (1-based) of the YAML is not in the supported subset.
    Syntax {
        /// Line number, 1-based.
        line: usize,
        /// What is wrong.
        reason: &'static str,
        /// The line's text.
        text: String,
    },
    /// A required key is absent.
    MissingKey {
        /// The key.
        key: &'static str,
    },
    /// A key appears twice.
    DuplicateKey {
        /// The key.
        key: &'static str,
        /// Line of the second occurrence, 1-based.
        line: usize,
    },
    /// A key's value is malformed or out of range.
    BadValue {
        /// The key.
        key: &'static str,
        /// Line number (1-based), if the value came from YAML text.
        line: Option<usize>,
        /// The offending value, as written.
        value: String,
        /// What is expected.
        expected: &'static str,
    },
    /// The PGM image is malformed at byte `offset`.
    Pgm {
        /// Byte offset from the start of the image.
        offset: usize,
        /// What is wrong.
        problem: PgmProblem,
    },
    /// A [`Pgm`]'s sample count does not match its size.
    ImageSize {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Number of samples held.
        samples: usize,
    },
}

impl fmt::Display for PgmProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadMagic => write!(f, "not a PGM image (expected `P5` or `P2`)"),
            Self::UnexpectedEnd { field } => write!(f, "header ends before {field}"),
            Self::BadNumber { field } => write!(f, "{field} is not a decimal integer"),
            Self::MissingWhitespace { after } => write!(f, "no whitespace after {after}"),
            Self::ZeroSize { field } => write!(f, "{field} is 0"),
            Self::BadMaxval { value } => write!(f, "maxval {value} is not in 1..=65535"),
            Self::TooLarge { width, height } => write!(
                f,
                "{width} x {height} pixels is too large (at most {MAX_PGM_PIXELS})"
            ),
            Self::Truncated { expected, found } => {
                write!(f, "raster truncated: {found} of {expected} samples")
            }
            Self::SampleAboveMaxval { value, maxval } => {
                write!(f, "sample {value} exceeds maxval {maxval}")
            }
        }
    }
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Syntax { line, reason, text } => {
                write!(f, "map yaml line {line}: {reason}: `{text}`")
            }
            Self::MissingKey { key } => write!(f, "map yaml: missing required key `{key}`"),
            Self::DuplicateKey { key, line } => {
                write!(f, "map yaml line {line}: key `{key}` given twice")
            }
            Self::BadValue {
                key,
                line,
                value,
                expected,
            } => match line {
                Some(l) => write!(
                    f,
                    "map yaml line {l}: bad value `{value}` for `{key}`: expected {expected}"
                ),
                None => write!(
                    f,
                    "map: bad value `{value}` for `{key}`: expected {expected}"
                ),
            },
            Self::Pgm { offset, problem } => write!(f, "pgm image, byte {offset}: {problem}"),
            Self::ImageSize {
                width,
                height,
                samples,
            } => write!(
                f,
                "image of {width} x {height} pixels holds {samples} samples"
            ),
        }
    }
}

impl core::error::Error for MapError {}

// ---------------------------------------------------------------------------------------------
// Occupancy map
// ---------------------------------------------------------------------------------------------

/// What a cell is, for planning and for writing images.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellClass {
    /// Free space.
    Free,
    /// An obstacle.
    Occupied,
    /// Not known.
    Unknown,
}

/// An occupancy grid with ROS OccupancyGrid cell values: -1 unknown, 0..=100 the occupancy
/// probability in percent (0 free, 100 occupied).
///
/// Cell `(ix, iy)` is column `ix` from the left and row `iy` **from the bottom** (row 0 has
/// the lowest y; the image's top row is the last row), stored at `iy * width + ix`. The grid
/// frame's origin is the lower-left corner of cell (0, 0), at `origin` (x, y in m) rotated by
/// `origin.theta` (yaw, rad).
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyMap {
    width: usize,
    height: usize,
    resolution: f64,
    origin: Pose2,
    occupied_thresh: f64,
    free_thresh: f64,
    data: Vec<i8>,
}

impl OccupancyMap {
    /// A `width` x `height` map of `resolution` m cells, all unknown, with the default
    /// thresholds. Errors name `"resolution"`, `"origin"` or `"size"`.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: Pose2,
    ) -> Result<Self, MapError> {
        let yaml = MapYaml {
            image: String::from("-"),
            resolution,
            origin,
            negate: false,
            occupied_thresh: DEFAULT_OCCUPIED_THRESH,
            free_thresh: DEFAULT_FREE_THRESH,
            mode: MapMode::Trinary,
        };
        yaml.validate()?;
        let cells = width
            .checked_mul(height)
            .filter(|&n| n <= MAX_PGM_PIXELS)
            .ok_or_else(|| {
                bad(
                    "size",
                    None,
                    &format!("{width} x {height}"),
                    "at most 2^26 cells",
                )
            })?;
        Ok(Self {
            width,
            height,
            resolution,
            origin,
            occupied_thresh: DEFAULT_OCCUPIED_THRESH,
            free_thresh: DEFAULT_FREE_THRESH,
            data: alloc::vec![UNKNOWN; cells],
        })
    }

    /// Convert a ROS map (its YAML and its image) as `nav2_map_server` does; see the
    /// [module documentation](self).
    pub fn from_ros(yaml: &MapYaml, pgm: &Pgm) -> Result<Self, MapError> {
        yaml.validate()?;
        let (w, h) = (pgm.width, pgm.height);
        if w.checked_mul(h) != Some(pgm.data.len()) || pgm.maxval == 0 {
            return Err(MapError::ImageSize {
                width: w,
                height: h,
                samples: pgm.data.len(),
            });
        }
        let maxval = f64::from(pgm.maxval);
        let (occ_t, free_t) = (yaml.occupied_thresh, yaml.free_thresh);
        let convert = |value: u16| -> i8 {
            let v = f64::from(value);
            let p = if yaml.negate {
                v / maxval
            } else {
                (maxval - v) / maxval
            };
            match yaml.mode {
                MapMode::Trinary | MapMode::Scale if p > occ_t => OCCUPIED,
                MapMode::Trinary | MapMode::Scale if p < free_t => FREE,
                MapMode::Trinary => UNKNOWN,
                MapMode::Scale => {
                    let span = occ_t - free_t;
                    if span > 0.0 {
                        libm::rint((p - free_t) / span * 100.0).clamp(0.0, 100.0) as i8
                    } else {
                        UNKNOWN
                    }
                }
                MapMode::Raw => {
                    let percent = libm::round(v / maxval * 255.0);
                    if (0.0..=100.0).contains(&percent) {
                        percent as i8
                    } else {
                        UNKNOWN
                    }
                }
            }
        };
        let mut data = alloc::vec![UNKNOWN; w * h];
        // `max(1)`: a zero-width image has no rows to convert (and chunks of 0 are invalid).
        for (row, line) in pgm.data.chunks_exact(w.max(1)).enumerate() {
            let iy = h - 1 - row;
            let out = data.get_mut(iy * w..(iy + 1) * w).unwrap_or(&mut []);
            for (cell, &value) in out.iter_mut().zip(line) {
                *cell = convert(value);
            }
        }
        Ok(Self {
            width: w,
            height: h,
            resolution: yaml.resolution,
            origin: yaml.origin,
            occupied_thresh: occ_t,
            free_thresh: free_t,
            data,
        })
    }

    /// Width, cells.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, cells.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Cell size, m.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Pose of the lower-left corner of cell (0, 0): x, y (m), yaw (rad).
    pub fn origin(&self) -> Pose2 {
        self.origin
    }

    /// The occupied threshold (probability, used by [`Self::class`] and the writers).
    pub fn occupied_thresh(&self) -> f64 {
        self.occupied_thresh
    }

    /// The free threshold (probability, used by [`Self::class`] and the writers).
    pub fn free_thresh(&self) -> f64 {
        self.free_thresh
    }

    /// All cell values, row 0 (lowest y) first.
    pub fn data(&self) -> &[i8] {
        &self.data
    }

    /// The value of cell `(ix, iy)`, if inside the map.
    pub fn value(&self, ix: usize, iy: usize) -> Option<i8> {
        if ix < self.width && iy < self.height {
            self.data.get(iy * self.width + ix).copied()
        } else {
            None
        }
    }

    /// Set cell `(ix, iy)` to `value` (-1 or 0..=100). Returns `false`, changing nothing, if
    /// the cell is outside the map or the value is invalid.
    pub fn set(&mut self, ix: usize, iy: usize, value: i8) -> bool {
        if ix >= self.width || iy >= self.height || !(-1..=100).contains(&value) {
            return false;
        }
        match self.data.get_mut(iy * self.width + ix) {
            Some(c) => {
                *c = value;
                true
            }
            None => false,
        }
    }

    /// The class of cell `(ix, iy)`, if inside the map: as map_saver writes it, a value
    /// `<= rint(100 free_thresh)` is free, `>= rint(100 occupied_thresh)` occupied, anything
    /// else (and -1) unknown.
    pub fn class(&self, ix: usize, iy: usize) -> Option<CellClass> {
        self.value(ix, iy).map(|v| self.classify(v))
    }

    fn classify(&self, v: i8) -> CellClass {
        let free = libm::rint(self.free_thresh * 100.0);
        let occ = libm::rint(self.occupied_thresh * 100.0);
        let x = f64::from(v);
        if !(0..=100).contains(&v) {
            CellClass::Unknown
        } else if x <= free {
            CellClass::Free
        } else if x >= occ {
            CellClass::Occupied
        } else {
            CellClass::Unknown
        }
    }

    /// The world position (m) of the centre of cell `(ix, iy)`, if inside the map.
    pub fn cell_center(&self, ix: usize, iy: usize) -> Option<Vec2> {
        if ix < self.width && iy < self.height {
            let local = Vec2::new(
                (ix as f64 + 0.5) * self.resolution,
                (iy as f64 + 0.5) * self.resolution,
            );
            Some(self.origin.to_world(local))
        } else {
            None
        }
    }

    /// The map as a binary PGM (P5, maxval 255) in map_saver's trinary style: occupied 0,
    /// free 254, unknown 205, top row first.
    pub fn to_pgm(&self) -> Vec<u8> {
        let header = format!(
            "P5\n# CREATOR: vff rosmap {} m/pix\n{} {}\n255\n",
            self.resolution, self.width, self.height
        );
        let mut out = Vec::with_capacity(header.len() + self.data.len());
        out.extend_from_slice(header.as_bytes());
        for iy in (0..self.height).rev() {
            let row = self
                .data
                .get(iy * self.width..(iy + 1) * self.width)
                .unwrap_or(&[]);
            out.extend(row.iter().map(|&v| match self.classify(v) {
                CellClass::Occupied => 0u8,
                CellClass::Free => 254,
                CellClass::Unknown => 205,
            }));
        }
        out
    }

    /// The map's YAML for an image named `image_name` (quoted if needed), trinary mode, with
    /// the map's thresholds. Numbers are written so that they parse back to the same bits.
    pub fn to_yaml(&self, image_name: &str) -> String {
        let image = if is_plain_safe(image_name) {
            String::from(image_name)
        } else {
            quote_yaml(image_name)
        };
        let o = self.origin;
        format!(
            "image: {image}\nmode: trinary\nresolution: {}\norigin: [{}, {}, {}]\nnegate: 0\n\
             occupied_thresh: {}\nfree_thresh: {}\n",
            self.resolution, o.x, o.y, o.theta, self.occupied_thresh, self.free_thresh
        )
    }

    /// A world of boxes for the occupied cells (and the unknown ones if
    /// `unknown_is_obstacle`), merged as [`World::from_occupancy`] does.
    pub fn to_world(&self, unknown_is_obstacle: bool) -> Result<World, WorldError> {
        World::from_occupancy(
            self.width,
            self.height,
            self.resolution,
            self.origin,
            |ix, iy| match self.class(ix, iy) {
                Some(CellClass::Occupied) => true,
                Some(CellClass::Unknown) => unknown_is_obstacle,
                _ => false,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    /// The TurtleBot3 world map files, shipped in the repository's `data/` folder and
    /// compiled into the test (the core reads no files).
    fn turtlebot3() -> (String, Vec<u8>) {
        (
            include_str!("../../../../data/maps/turtlebot3_world/map.yaml").into(),
            include_bytes!("../../../../data/maps/turtlebot3_world/map.pgm").to_vec(),
        )
    }

    const YAML: &str = "image: map.pgm\nresolution: 0.05\norigin: [-10.0, -10.0, 0.0]\n";

    #[test]
    fn turtlebot3_map_loads_with_the_right_size_and_cells() {
        let (yaml_text, pgm_bytes) = turtlebot3();
        let yaml = MapYaml::parse(&yaml_text).unwrap();
        assert_eq!(yaml.image, "map.pgm");
        assert_eq!(yaml.resolution, 0.05);
        assert_eq!(yaml.origin, Pose2::new(-10.0, -10.0, 0.0));
        assert_eq!((yaml.occupied_thresh, yaml.free_thresh), (0.65, 0.196));
        let pgm = parse_pgm(&pgm_bytes).unwrap();
        assert_eq!((pgm.width, pgm.height, pgm.maxval), (384, 384, 255));
        let map = OccupancyMap::from_ros(&yaml, &pgm).unwrap();
        // Image pixel (184, 132) is black, (185, 132) white: map row 383 - 132 = 251.
        assert_eq!(pgm.get(184, 132), Some(0));
        assert_eq!(map.class(184, 251), Some(CellClass::Occupied));
        assert_eq!(map.class(185, 251), Some(CellClass::Free));
        // The image's top-left corner (map row 383) is outside the arena: unknown.
        assert_eq!(map.class(0, 383), Some(CellClass::Unknown));
        // The robot's usual start (-2, -0.5) is in cell (160, 190), free; the centre pillar
        // (0, 0) is unscanned inside: unknown.
        assert_eq!(map.class(160, 190), Some(CellClass::Free));
        assert_eq!(map.class(200, 200), Some(CellClass::Unknown));
        let c = map.cell_center(160, 190).unwrap();
        assert!((c - Vec2::new(-1.975, -0.475)).norm() < 1e-9);
        // Counts of the three pixel values in the file.
        let count = |k| map.data().iter().filter(|&&v| map.classify(v) == k).count();
        assert_eq!(count(CellClass::Occupied), 795);
        assert_eq!(count(CellClass::Free), 7939);
    }

    #[test]
    fn turtlebot3_world_ray_hits_the_arena_wall() {
        let (yaml_text, pgm_bytes) = turtlebot3();
        let yaml = MapYaml::parse(&yaml_text).unwrap();
        let map = OccupancyMap::from_ros(&yaml, &parse_pgm(&pgm_bytes).unwrap()).unwrap();
        let world = map.to_world(false).unwrap();
        // Row merging keeps the count well below the 795 occupied pixels.
        assert!(world.len() > 50 && world.len() < 795, "{}", world.len());
        // From the centre of cell (160, 190), near the robot's usual start (-2, -0.5), the
        // first occupied pixels along the grid axes (counted in the image) are cells
        // (252, 190), (160, 231), (147, 190) and (160, 168): their near edges are 4.575 m
        // (+x), 2.025 m (+y), 0.625 m (-x) and 1.075 m (-y) away.
        let o = map.cell_center(160, 190).unwrap();
        let expect = [(0.0, 4.575), (90.0, 2.025), (180.0, 0.625), (270.0, 1.075)];
        for (deg, d) in expect {
            let r = world.ray_cast(o, f64::to_radians(deg), 10.0, 0.0).unwrap();
            assert!((r - d).abs() < 1e-9, "{deg} deg: {r} vs {d}");
        }
        assert!(!world.collides(o, 0.1, 0.0));
    }

    #[test]
    fn synthetic_map_round_trips_bit_exact() {
        let mut map = OccupancyMap::new(7, 5, 0.025, Pose2::new(-1.5, 2.25, 0.3)).unwrap();
        for iy in 0..5 {
            for ix in 0..7 {
                let v = match (ix * 3 + iy * 5) % 3 {
                    0 => FREE,
                    1 => OCCUPIED,
                    _ => UNKNOWN,
                };
                assert!(map.set(ix, iy, v));
            }
        }
        let pgm = map.to_pgm();
        let yaml = map.to_yaml("my map.pgm");
        let yaml2 = MapYaml::parse(&yaml).unwrap();
        assert_eq!(yaml2.image, "my map.pgm");
        let back = OccupancyMap::from_ros(&yaml2, &parse_pgm(&pgm).unwrap()).unwrap();
        assert_eq!(back, map);
        assert_eq!(back.to_pgm(), pgm);
        assert_eq!(back.to_yaml("my map.pgm"), yaml);
        // Row 0 is the image's bottom row.
        let p = parse_pgm(&pgm).unwrap();
        let expect = |v: i8| match v {
            FREE => 254,
            OCCUPIED => 0,
            _ => 205,
        };
        assert_eq!(p.get(0, 4), Some(expect(map.value(0, 0).unwrap())));
        assert_eq!(p.get(6, 0), Some(expect(map.value(6, 4).unwrap())));
    }

    #[test]
    fn yaml_accepts_comments_quotes_booleans_and_unknown_keys() {
        let text = "# saved by hand\n---\nimage: 'a #1.pgm'   # the image\nresolution: 0.1\n\
                    origin: [ 1.5, -2, 0.25 ]\nnegate: true\nmode: scale\nextra:\n  nested: 1\n\
                    \"free_thresh\": 0.2\n";
        let y = MapYaml::parse(text).unwrap();
        assert_eq!(y.image, "a #1.pgm");
        assert_eq!(y.resolution, 0.1);
        assert_eq!(y.origin, Pose2::new(1.5, -2.0, 0.25));
        assert!(y.negate);
        assert_eq!(y.mode, MapMode::Scale);
        assert_eq!(y.free_thresh, 0.2);
        assert_eq!(y.occupied_thresh, DEFAULT_OCCUPIED_THRESH);
    }

    #[test]
    fn yaml_missing_key_is_named() {
        let e = MapYaml::parse("image: m.pgm\norigin: [0, 0, 0]\n").unwrap_err();
        assert_eq!(e, MapError::MissingKey { key: "resolution" });
        let e = MapYaml::parse("resolution: 1\norigin: [0, 0, 0]\n").unwrap_err();
        assert_eq!(e, MapError::MissingKey { key: "image" });
    }

    #[test]
    fn yaml_bad_origin_names_key_line_and_value() {
        let text = "image: m.pgm\nresolution: 0.05\norigin: [1.0, 2.0]\n";
        let e = MapYaml::parse(text).unwrap_err();
        assert_eq!(
            e,
            MapError::BadValue {
                key: "origin",
                line: Some(3),
                value: String::from("[1.0, 2.0]"),
                expected: "[x, y, yaw] of finite numbers",
            }
        );
        let s = format!("{e}");
        assert!(
            s.contains("line 3") && s.contains("origin") && s.contains("[1.0, 2.0]"),
            "{s}"
        );
        let e = MapYaml::parse("image: m\nresolution: 1\norigin: [a, 0, 0]\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::BadValue {
                key: "origin",
                line: Some(3),
                ..
            }
        ));
        let e = MapYaml::parse("image: m\nresolution: 1\norigin: 0\n").unwrap_err();
        assert!(matches!(e, MapError::BadValue { key: "origin", .. }));
    }

    #[test]
    fn yaml_bad_values_are_errors() {
        let base = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n";
        let with = |extra: &str| MapYaml::parse(&format!("{base}{extra}")).unwrap_err();
        assert!(matches!(
            with("negate: 2\n"),
            MapError::BadValue {
                key: "negate",
                line: Some(4),
                ..
            }
        ));
        assert!(matches!(
            with("mode: fuzzy\n"),
            MapError::BadValue { key: "mode", .. }
        ));
        assert!(matches!(
            with("occupied_thresh: 1.5\n"),
            MapError::BadValue {
                key: "occupied_thresh",
                ..
            }
        ));
        assert!(matches!(
            with("free_thresh: 0.9\n"),
            MapError::BadValue {
                key: "free_thresh",
                ..
            }
        ));
        assert!(matches!(
            with("resolution: 0.1\n"),
            MapError::DuplicateKey {
                key: "resolution",
                line: 4
            }
        ));
        assert!(matches!(with("image\n"), MapError::Syntax { line: 4, .. }));
        let e = MapYaml::parse("image: m\nresolution: -1\norigin: [0, 0, 0]\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::BadValue {
                key: "resolution",
                line: Some(2),
                ..
            }
        ));
        let e = MapYaml::parse("image: m\nresolution: .inf\norigin: [0, 0, 0]\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::BadValue {
                key: "resolution",
                ..
            }
        ));
        let e = MapYaml::parse("image: \"m\nresolution: 1\norigin: [0, 0, 0]\n").unwrap_err();
        assert!(matches!(e, MapError::Syntax { line: 1, .. }));
    }

    #[test]
    fn pgm_bad_magic_is_rejected() {
        let e = parse_pgm(b"P6\n1 1\n255\n\x00\x00\x00").unwrap_err();
        assert_eq!(
            e,
            MapError::Pgm {
                offset: 0,
                problem: PgmProblem::BadMagic
            }
        );
        assert!(matches!(
            parse_pgm(b""),
            Err(MapError::Pgm { offset: 0, .. })
        ));
    }

    #[test]
    fn pgm_truncated_data_reports_counts_and_offset() {
        let e = parse_pgm(b"P5\n3 2\n255\n\x01\x02\x03\x04").unwrap_err();
        assert_eq!(
            e,
            MapError::Pgm {
                offset: 15,
                problem: PgmProblem::Truncated {
                    expected: 6,
                    found: 4
                }
            }
        );
        let e = parse_pgm(b"P2\n2 2\n9\n1 2 3").unwrap_err();
        assert!(matches!(
            e,
            MapError::Pgm {
                problem: PgmProblem::Truncated {
                    expected: 4,
                    found: 3
                },
                ..
            }
        ));
        let e = parse_pgm(b"P5\n3 2\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::Pgm {
                offset: 7,
                problem: PgmProblem::UnexpectedEnd { field: "maxval" }
            }
        ));
    }

    #[test]
    fn pgm_comments_anywhere_in_the_header_are_skipped() {
        let img = b"P5 # magic\n# a whole line\n2 # width\n#x\n 1\n# before maxval\n255\n\x07\x08";
        let p = parse_pgm(img).unwrap();
        assert_eq!((p.width, p.height, p.maxval), (2, 1, 255));
        assert_eq!(p.data, vec![7, 8]);
    }

    #[test]
    fn pgm_maxval_65535_reads_two_byte_big_endian_samples() {
        let p = parse_pgm(b"P5\n2 1\n65535\n\x12\x34\xff\xff").unwrap();
        assert_eq!(p.maxval, 65535);
        assert_eq!(p.data, vec![0x1234, 0xffff]);
        let e = parse_pgm(b"P5\n1 1\n65536\n\x00\x00").unwrap_err();
        assert!(matches!(
            e,
            MapError::Pgm {
                offset: 7,
                problem: PgmProblem::BadMaxval { value: 65536 }
            }
        ));
        // A sample above maxval is caught with its offset.
        let e = parse_pgm(b"P5\n2 1\n1000\n\x00\x01\x03\xe9").unwrap_err();
        assert_eq!(
            e,
            MapError::Pgm {
                offset: 14,
                problem: PgmProblem::SampleAboveMaxval {
                    value: 1001,
                    maxval: 1000
                }
            }
        );
    }

    #[test]
    fn pgm_ascii_p2_parses_with_comments() {
        let p = parse_pgm(b"P2\n3 1\n# c\n15\n0 7 # mid\n15\n").unwrap();
        assert_eq!(p.data, vec![0, 7, 15]);
        assert_eq!(p.maxval, 15);
    }

    #[test]
    fn pgm_absurd_sizes_are_rejected_before_allocating() {
        let e = parse_pgm(b"P5\n100000 100000\n255\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::Pgm {
                offset: 3,
                problem: PgmProblem::TooLarge { .. }
            }
        ));
        let e = parse_pgm(b"P5\n0 1\n255\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::Pgm {
                problem: PgmProblem::ZeroSize { field: "width" },
                ..
            }
        ));
        let e = parse_pgm(b"P5\n99999999999999999999999 1\n255\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::Pgm {
                offset: 3,
                problem: PgmProblem::BadNumber { field: "width" }
            }
        ));
        let e = parse_pgm(b"P5\n2x 1\n255\n").unwrap_err();
        assert!(matches!(
            e,
            MapError::Pgm {
                offset: 4,
                problem: PgmProblem::MissingWhitespace { after: "width" }
            }
        ));
    }

    #[test]
    fn negate_scale_and_raw_modes_follow_map_server() {
        // Samples 0 (black), 100, 128, 255 (white), one row.
        let pgm = parse_pgm(b"P5\n4 1\n255\n\x00\x64\x80\xff").unwrap();
        let yaml = |mode, negate| MapYaml {
            mode,
            negate,
            ..MapYaml::parse(YAML).unwrap()
        };
        let row = |y: &MapYaml| OccupancyMap::from_ros(y, &pgm).unwrap().data().to_vec();
        // Trinary: p = 1, 0.608, 0.498, 0 -> occupied, unknown, unknown, free.
        assert_eq!(row(&yaml(MapMode::Trinary, false)), vec![100, -1, -1, 0]);
        // Negated: p = 0, 0.392, 0.502, 1.
        assert_eq!(row(&yaml(MapMode::Trinary, true)), vec![0, -1, -1, 100]);
        // Scale: between the thresholds, rint(100 (p - 0.196) / 0.454).
        // p(100) = 155/255 = 0.6078 -> 90.7 -> 91; p(128) = 127/255 = 0.4980 -> 66.5 -> 67.
        assert_eq!(row(&yaml(MapMode::Scale, false)), vec![100, 91, 67, 0]);
        // Raw: the sample itself if <= 100.
        assert_eq!(row(&yaml(MapMode::Raw, false)), vec![0, 100, -1, -1]);
    }

    #[test]
    fn occupancy_map_rejects_bad_parameters() {
        let e = OccupancyMap::new(2, 2, 0.0, Pose2::default()).unwrap_err();
        assert!(matches!(
            e,
            MapError::BadValue {
                key: "resolution",
                line: None,
                ..
            }
        ));
        let e = OccupancyMap::new(usize::MAX, 2, 0.1, Pose2::default()).unwrap_err();
        assert!(matches!(e, MapError::BadValue { key: "size", .. }));
        let mut m = OccupancyMap::new(2, 2, 0.1, Pose2::default()).unwrap();
        assert!(!m.set(2, 0, 0));
        assert!(!m.set(0, 0, 101));
        assert!(m.set(1, 1, 50));
        assert_eq!(m.class(1, 1), Some(CellClass::Unknown));
        let bad_pgm = Pgm {
            width: 2,
            height: 2,
            maxval: 255,
            data: vec![0; 3],
        };
        let e = OccupancyMap::from_ros(&MapYaml::parse(YAML).unwrap(), &bad_pgm).unwrap_err();
        assert!(matches!(e, MapError::ImageSize { samples: 3, .. }));
    }
}
