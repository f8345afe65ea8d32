//! Loading ROS `map_server` maps from disk: `map.yaml` and the PGM image it names.
//!
//! The parsing lives in [`vff_core::rosmap`], which does no I/O; this module reads the
//! files. The YAML's `image` is resolved relative to the YAML file's folder (as
//! `map_server` does) unless it is absolute. Every error names the file it concerns.
//!
//! ```no_run
//! use std::path::Path;
//! let map = vff_io::rosmap::load_ros_map(Path::new("maps/room/map.yaml")).unwrap();
//! println!("{} x {} cells of {} m", map.width(), map.height(), map.resolution());
//! ```

use core::fmt;
use std::io;
use std::path::{Path, PathBuf};

use vff_core::rosmap::{MapError, MapYaml, OccupancyMap, parse_pgm};

/// Why a ROS map could not be loaded.
#[derive(Debug)]
pub enum MapLoadError {
    /// A file could not be read.
    Io {
        /// The file (the YAML or the image).
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// A file was read but its content is invalid (bad YAML key, bad PGM, not UTF-8, ...).
    Format {
        /// The file whose content is wrong.
        path: PathBuf,
        /// What is wrong, as a message (the parser's own text, with line or byte offset).
        message: String,
    },
}

impl MapLoadError {
    /// The file the error concerns.
    pub fn path(&self) -> &Path {
        match self {
            Self::Io { path, .. } | Self::Format { path, .. } => path,
        }
    }

    fn format(path: &Path, e: &MapError) -> Self {
        Self::Format {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

impl fmt::Display for MapLoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => {
                write!(f, "cannot read `{}`: {source}", path.display())
            }
            Self::Format { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl core::error::Error for MapLoadError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Format { .. } => None,
        }
    }
}

/// The image file a map YAML at `yaml_path` names as `image`: `image` itself if absolute,
/// else `image` relative to the YAML file's folder.
pub fn resolve_image_path(yaml_path: &Path, image: &str) -> PathBuf {
    let image = Path::new(image);
    if image.is_absolute() {
        return image.to_path_buf();
    }
    match yaml_path.parent() {
        Some(dir) => dir.join(image),
        None => image.to_path_buf(),
    }
}

/// The files a loaded map came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapFiles {
    /// The `map.yaml`.
    pub yaml: PathBuf,
    /// The PGM image it names.
    pub image: PathBuf,
}

/// The largest map YAML read, bytes (1 MiB: the format has eight short keys).
pub const MAX_YAML_BYTES: u64 = 1 << 20;

/// The largest map image read, bytes: [`vff_core::rosmap::MAX_PGM_PIXELS`] samples of up to
/// six bytes each (ASCII `P2`, `65535 `), plus 1 MiB of header and comments.
pub const MAX_PGM_BYTES: u64 = vff_core::rosmap::MAX_PGM_PIXELS as u64 * 6 + (1 << 20);

/// Read a map file with a size limit; too large is a format error naming the file.
fn read_map_file(path: &Path, limit: u64, what: &str) -> Result<Vec<u8>, MapLoadError> {
    crate::load::read_limited(path, limit, what).map_err(|source| map_read_error(path, source))
}

/// A failed read of a map file: too large is a format error naming the file.
fn map_read_error(path: &Path, source: io::Error) -> MapLoadError {
    if source.kind() == io::ErrorKind::FileTooLarge {
        MapLoadError::Format {
            path: path.to_path_buf(),
            message: source.to_string(),
        }
    } else {
        MapLoadError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Read the map YAML at `yaml_path` and the PGM image it names, and convert them as
/// `nav2_map_server` does (see [`vff_core::rosmap`]).
pub fn load_ros_map(yaml_path: &Path) -> Result<OccupancyMap, MapLoadError> {
    load_ros_map_with_files(yaml_path).map(|(map, _)| map)
}

/// As [`load_ros_map`], also returning the paths of the two files read.
pub fn load_ros_map_with_files(yaml_path: &Path) -> Result<(OccupancyMap, MapFiles), MapLoadError> {
    let bytes = read_map_file(yaml_path, MAX_YAML_BYTES, "a map YAML file")?;
    let text = String::from_utf8(bytes).map_err(|e| MapLoadError::Format {
        path: yaml_path.to_path_buf(),
        message: format!(
            "line {}",
            crate::load::utf8_error_text(e.as_bytes(), &e.utf8_error()).replacen(
                ':',
                ", column ",
                1
            )
        ),
    })?;
    let yaml = MapYaml::parse(&text).map_err(|e| MapLoadError::format(yaml_path, &e))?;
    let image_path = resolve_image_path(yaml_path, &yaml.image);
    let image = crate::load::read_limited_with_magic(
        &image_path,
        MAX_PGM_BYTES,
        "a map image",
        &[b"P5", b"P2"],
    )
    .map_err(|source| map_read_error(&image_path, source))?;
    let pgm = parse_pgm(&image).map_err(|e| MapLoadError::format(&image_path, &e))?;
    let map =
        OccupancyMap::from_ros(&yaml, &pgm).map_err(|e| MapLoadError::format(yaml_path, &e))?;
    Ok((
        map,
        MapFiles {
            yaml: yaml_path.to_path_buf(),
            image: image_path,
        },
    ))
}

/// How a scenario's `world.map` names a map built into vff: `builtin:NAME`.
pub const BUILTIN_MAP_PREFIX: &str = "builtin:";

/// The maps built into vff, as `(name, map.yaml text, PGM bytes)`: the TurtleBot3 world
/// (`data/maps/turtlebot3_world`, Apache-2.0, see its SOURCE.md), the world of the `tb3`
/// benchmark suite.
pub const BUILTIN_MAPS: &[(&str, &str, &[u8])] = &[(
    "turtlebot3_world",
    include_str!("../../../data/maps/turtlebot3_world/map.yaml"),
    include_bytes!("../../../data/maps/turtlebot3_world/map.pgm"),
)];

/// The built-in map `name` (without the `builtin:` prefix), parsed; `None` if there is none
/// of that name.
pub fn builtin_map(name: &str) -> Option<Result<OccupancyMap, MapLoadError>> {
    let (_, yaml, pgm) = BUILTIN_MAPS.iter().find(|(n, _, _)| *n == name)?;
    let label = PathBuf::from(format!("{BUILTIN_MAP_PREFIX}{name}"));
    Some(
        MapYaml::parse(yaml)
            .and_then(|y| parse_pgm(pgm).and_then(|p| OccupancyMap::from_ros(&y, &p)))
            .map_err(|e| MapLoadError::format(&label, &e)),
    )
}

/// Load the map a scenario's `world.map` names: `builtin:NAME` for a map built into vff,
/// otherwise the path of a `map.yaml`, relative to `dir` unless absolute. Returns the map
/// and the files read (none for a built-in map).
pub fn load_map_reference(
    reference: &str,
    dir: &Path,
) -> Result<(OccupancyMap, Option<MapFiles>), MapLoadError> {
    if let Some(name) = reference.strip_prefix(BUILTIN_MAP_PREFIX) {
        return match builtin_map(name) {
            Some(r) => r.map(|m| (m, None)),
            None => Err(MapLoadError::Format {
                path: PathBuf::from(reference),
                message: format!(
                    "no built-in map `{name}`; the built-in maps are: {}",
                    BUILTIN_MAPS
                        .iter()
                        .map(|(n, _, _)| format!("{BUILTIN_MAP_PREFIX}{n}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }),
        };
    }
    let path = dir.join(reference);
    load_ros_map_with_files(&path).map(|(m, f)| (m, Some(f)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn image_is_resolved_relative_to_the_yaml_folder() {
        assert_eq!(
            resolve_image_path(Path::new("maps/room/map.yaml"), "map.pgm"),
            PathBuf::from("maps/room/map.pgm")
        );
        assert_eq!(
            resolve_image_path(Path::new("map.yaml"), "img/m.pgm"),
            PathBuf::from("img/m.pgm")
        );
    }

    #[test]
    fn absolute_image_path_is_kept() {
        assert_eq!(
            resolve_image_path(Path::new("maps/map.yaml"), "/data/m.pgm"),
            PathBuf::from("/data/m.pgm")
        );
    }

    #[test]
    fn loads_a_map_from_its_folder() {
        let dir = tempfile::tempdir().unwrap();
        let yaml = write(
            dir.path(),
            "m.yaml",
            b"image: m.pgm\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\n",
        );
        // 3 x 2: top row black, white, white; bottom row white, white, black.
        let _ = write(
            dir.path(),
            "m.pgm",
            b"P5\n3 2\n255\n\x00\xfe\xfe\xfe\xfe\x00",
        );
        let (map, files) = load_ros_map_with_files(&yaml).unwrap();
        assert_eq!((map.width(), map.height()), (3, 2));
        assert_eq!(map.resolution(), 0.5);
        assert_eq!(map.origin().x, 1.0);
        // Row 0 is the image's bottom row.
        assert_eq!(map.value(2, 0), Some(100));
        assert_eq!(map.value(0, 1), Some(100));
        assert_eq!(map.value(0, 0), Some(0));
        assert_eq!(files.image, dir.path().join("m.pgm"));
    }

    #[test]
    fn missing_image_is_an_io_error_naming_the_image() {
        let dir = tempfile::tempdir().unwrap();
        let yaml = write(
            dir.path(),
            "m.yaml",
            b"image: gone.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n",
        );
        let e = load_ros_map(&yaml).unwrap_err();
        assert!(matches!(e, MapLoadError::Io { .. }));
        assert_eq!(e.path(), dir.path().join("gone.pgm"));
        assert!(e.to_string().contains("gone.pgm"), "{e}");
    }

    #[test]
    fn bad_yaml_is_a_format_error_naming_the_yaml_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let yaml = write(
            dir.path(),
            "m.yaml",
            b"image: m.pgm\nresolution: fine\norigin: [0, 0, 0]\n",
        );
        let e = load_ros_map(&yaml).unwrap_err();
        assert!(matches!(e, MapLoadError::Format { .. }));
        let msg = e.to_string();
        assert!(msg.contains("m.yaml") && msg.contains("line 2"), "{msg}");
    }

    #[test]
    fn bad_pgm_is_a_format_error_naming_the_image() {
        let dir = tempfile::tempdir().unwrap();
        let yaml = write(
            dir.path(),
            "m.yaml",
            b"image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n",
        );
        let _ = write(dir.path(), "m.pgm", b"P6\n1 1\n255\n\x00");
        let e = load_ros_map(&yaml).unwrap_err();
        assert_eq!(e.path(), dir.path().join("m.pgm"));
        assert!(matches!(e, MapLoadError::Format { .. }));
    }

    #[test]
    fn the_builtin_turtlebot3_map_loads_and_unknown_names_list_the_builtins() {
        let (map, files) = load_map_reference("builtin:turtlebot3_world", Path::new("x")).unwrap();
        assert!(files.is_none());
        assert_eq!(
            (map.width(), map.height(), map.resolution()),
            (384, 384, 0.05)
        );
        let e = load_map_reference("builtin:nowhere", Path::new("")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("builtin:turtlebot3_world") && msg.contains("nowhere"),
            "{msg}"
        );
    }

    #[test]
    fn a_map_path_is_relative_to_the_given_folder() {
        let dir = tempfile::tempdir().unwrap();
        let _ = write(
            dir.path(),
            "m.yaml",
            b"image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n",
        );
        let _ = write(dir.path(), "m.pgm", b"P5\n1 1\n255\n\x00");
        let (map, files) = load_map_reference("m.yaml", dir.path()).unwrap();
        assert_eq!(map.width(), 1);
        assert_eq!(files.unwrap().yaml, dir.path().join("m.yaml"));
    }
}
