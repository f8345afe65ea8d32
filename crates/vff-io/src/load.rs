//! Reading scenarios: from files or the built-ins, with `--set` overrides and the ROS map a
//! scenario's `world.map` names.
//!
//! **The map path rule** lives here once, in [`MapContext::map_dir`]: `world.map` as the
//! scenario file wrote it is resolved relative to that file's folder; a map given (or
//! changed) by a `--set world.map=...` override, or named by a built-in scenario, is resolved
//! relative to the current directory. `builtin:NAME` names a map built into vff (see
//! [`crate::rosmap::BUILTIN_MAPS`]). The `vff` command, the Python module and `vff-robot
//! --sim` all load through [`load_file`], [`load_builtin`] or [`MapContext::load_map`].

use core::fmt;
use std::collections::HashMap;
use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use vff_core::rosmap::OccupancyMap;
use vff_core::scenario::{Scenario, ScenarioError};
use vff_core::sim::Setup;

use crate::rosmap::{MapFiles, MapLoadError, load_map_reference};

/// Why a scenario could not be loaded. Every variant names the input it concerns.
#[derive(Debug)]
pub enum LoadError {
    /// An invalid scenario (or `--set` override), located in its file.
    Scenario(Box<ScenarioError>),
    /// The ROS map named by `world.map` could not be loaded.
    Map {
        /// The scenario file (or `--builtin NAME`) that names the map.
        scenario: String,
        /// What went wrong, naming the map file.
        error: MapLoadError,
    },
    /// The scenario file could not be read.
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// The scenario file was read but is not a text file vff takes: larger than
    /// [`MAX_SCENARIO_BYTES`], or not UTF-8 (`message` says where).
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, e.g. `3:5: not UTF-8 text (invalid byte 0xff)`.
        message: String,
    },
    /// No built-in scenario has this name.
    UnknownBuiltin {
        /// The name asked for.
        name: String,
    },
}

impl LoadError {
    /// True when the error is the operating system's (a file that cannot be read), false
    /// when the input itself is wrong (bad scenario, bad map content, unknown name).
    pub fn is_io(&self) -> bool {
        match self {
            Self::Read { .. } => true,
            Self::Map { error, .. } => matches!(error, MapLoadError::Io { .. }),
            Self::Scenario(_) | Self::BadFile { .. } | Self::UnknownBuiltin { .. } => false,
        }
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Map { scenario, error } => {
                write!(f, "{error} (the map named by world.map in {scenario})")
            }
            Self::Read { path, source } => write!(f, "cannot read `{}`: {source}", path.display()),
            Self::BadFile { path, message } => write!(f, "{}:{message}", path.display()),
            Self::UnknownBuiltin { name } => {
                let names: Vec<&str> = vff_core::scenario::builtin_names().collect();
                write!(
                    f,
                    "no built-in scenario `{name}`; the built-ins are: {}",
                    names.join(", ")
                )
            }
        }
    }
}

impl core::error::Error for LoadError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Scenario(e) => Some(e.as_ref()),
            Self::Map { error, .. } => Some(error),
            Self::Read { source, .. } => Some(source),
            Self::BadFile { .. } | Self::UnknownBuiltin { .. } => None,
        }
    }
}

impl From<ScenarioError> for LoadError {
    fn from(e: ScenarioError) -> Self {
        Self::Scenario(Box::new(e))
    }
}

/// Where a scenario's `world.map` is resolved from: the folder of the file it was read from
/// and the map as that file wrote it. This is the one place the map path rule is written.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MapContext {
    /// The folder of the scenario file (empty for a built-in or a text with no file).
    pub base: PathBuf,
    /// `world.map` as the file wrote it, before any override.
    pub file_map: Option<String>,
}

impl MapContext {
    /// The context of `scenario` as just parsed from a file in folder `base`.
    pub fn of_file(scenario: &Scenario, base: &Path) -> Self {
        Self {
            base: base.to_path_buf(),
            file_map: scenario.world.map.clone(),
        }
    }

    /// The folder a relative `map` is resolved in: the scenario file's folder when `map` is
    /// what the file wrote, else the current directory (an override, a built-in scenario).
    pub fn map_dir(&self, map: &str) -> &Path {
        if self.file_map.as_deref() == Some(map) {
            &self.base
        } else {
            Path::new("")
        }
    }

    /// The map `world.map` names as a path that works from any directory: absolute when it
    /// is a relative file name, unchanged when absolute or `builtin:NAME`; `None` without a
    /// map.
    pub fn portable_map(&self, scenario: &Scenario) -> Option<String> {
        let m = scenario.world.map.as_deref()?;
        if m.starts_with(crate::rosmap::BUILTIN_MAP_PREFIX) || Path::new(m).is_absolute() {
            return Some(m.to_owned());
        }
        let joined = self.map_dir(m).join(m);
        Some(
            std::path::absolute(&joined)
                .unwrap_or(joined)
                .display()
                .to_string(),
        )
    }

    /// Load the map `scenario.world.map` names (none: `Ok(None)`), with the files read (none
    /// for a built-in map). `label` names the scenario in the error.
    pub fn load_map(
        &self,
        scenario: &Scenario,
        label: &str,
    ) -> Result<Option<(OccupancyMap, Option<MapFiles>)>, LoadError> {
        let Some(m) = scenario.world.map.as_deref() else {
            return Ok(None);
        };
        load_map_reference(m, self.map_dir(m))
            .map(Some)
            .map_err(|error| LoadError::Map {
                scenario: label.to_owned(),
                error,
            })
    }

    /// Load the map (if any) and build the simulation setup of `scenario`.
    pub fn setup(&self, scenario: &Scenario, label: &str) -> Result<Setup, LoadError> {
        let map = self.load_map(scenario, label)?;
        Ok(scenario.to_setup_with_map(map.as_ref().map(|(m, _)| m))?)
    }
}

/// Where a scenario came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A scenario file, as named on the command line.
    File(PathBuf),
    /// A built-in scenario.
    Builtin(String),
}

impl Source {
    /// How messages name the source: the path as given, or `--builtin NAME`.
    pub fn label(&self) -> String {
        match self {
            Self::File(p) => p.display().to_string(),
            Self::Builtin(n) => format!("--builtin {n}"),
        }
    }
}

/// A scenario ready to run: parsed, overridden, its map loaded and its setup built.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The scenario's name: its `name` key, else the file's stem or the built-in's name.
    pub name: String,
    /// Where it came from.
    pub source: Source,
    /// The scenario (overrides applied).
    pub scenario: Scenario,
    /// The ROS map `world.map` names, loaded.
    pub map: Option<OccupancyMap>,
    /// The simulation setup.
    pub setup: Setup,
    /// Every file read for it (scenario, map YAML, map image), so outputs never overwrite
    /// them.
    pub inputs: Vec<PathBuf>,
}

/// Parse a `--set` argument `key.path=value` into its key and value text.
pub fn parse_override(arg: &str) -> Result<(String, String), String> {
    match arg.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_owned(), v.to_owned())),
        _ => Err(format!(
            "`{arg}` is not KEY=VALUE (e.g. controller.k1=5 or sim.mode=continuous)"
        )),
    }
}

/// The largest scenario file read, bytes (64 MiB: a million-point polygon is ~30 MB).
pub const MAX_SCENARIO_BYTES: u64 = 64 << 20;

/// Read at most `limit` bytes of the file at `path`: a larger file (or an endless one such
/// as `/dev/zero`) is an error of kind [`io::ErrorKind::FileTooLarge`] after `limit + 1`
/// bytes, instead of a read until memory runs out. `what` names the file in that error
/// (`"a scenario file"`).
pub fn read_limited(path: &Path, limit: u64, what: &str) -> io::Result<Vec<u8>> {
    let mut f = fs::File::open(path)?;
    let mut buf = Vec::new();
    if let Ok(m) = f.metadata()
        && m.is_file()
    {
        buf.reserve(usize::try_from(m.len().min(limit)).unwrap_or(0));
    }
    let _ = (&mut f)
        .take(limit.saturating_add(1))
        .read_to_end(&mut buf)?;
    if buf.len() as u64 > limit {
        return Err(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("larger than {limit} bytes, the most {what} may be"),
        ));
    }
    Ok(buf)
}

/// Where the UTF-8 error `e` in `bytes` is, as `line:column` (1-based, the column in
/// characters), and the offending byte, e.g. `3:5: not UTF-8 text (invalid byte 0xff)`.
pub fn utf8_error_text(bytes: &[u8], e: &core::str::Utf8Error) -> String {
    let valid = &bytes[..e.valid_up_to()];
    // The prefix is valid UTF-8 by definition of `valid_up_to`.
    let text = core::str::from_utf8(valid).unwrap_or("");
    let line = text.matches('\n').count() + 1;
    let start = text.rfind('\n').map_or(0, |i| i + 1);
    let column = text[start..].chars().count() + 1;
    match bytes.get(e.valid_up_to()) {
        Some(b) => format!("{line}:{column}: not UTF-8 text (invalid byte 0x{b:02x})"),
        None => format!("{line}:{column}: not UTF-8 text"),
    }
}

/// As [`read_limited`], for a format whose files start with one of `magics` (all of the
/// same length): when the first bytes are none of them, only those bytes are read and
/// returned, for the format's parser to reject with its own message, so an endless file
/// that is not of the format (`/dev/zero` as a PGM image) costs a few bytes, not `limit`.
pub fn read_limited_with_magic(
    path: &Path,
    limit: u64,
    what: &str,
    magics: &[&[u8]],
) -> io::Result<Vec<u8>> {
    let n = magics.first().map_or(0, |m| m.len()) as u64;
    let mut f = fs::File::open(path)?;
    let mut buf = Vec::new();
    let _ = (&mut f).take(n.min(limit)).read_to_end(&mut buf)?;
    if !magics.contains(&buf.as_slice()) {
        return Ok(buf);
    }
    let _ = (&mut f)
        .take(limit.saturating_sub(n).saturating_add(1))
        .read_to_end(&mut buf)?;
    if buf.len() as u64 > limit {
        return Err(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("larger than {limit} bytes, the most {what} may be"),
        ));
    }
    Ok(buf)
}

/// Read a scenario file's text; a file that is not UTF-8 or too large is bad input, not an
/// I/O error.
pub fn read_scenario_text(path: &Path) -> Result<String, LoadError> {
    let bytes = read_limited(path, MAX_SCENARIO_BYTES, "a scenario file").map_err(|e| {
        if e.kind() == io::ErrorKind::FileTooLarge {
            LoadError::BadFile {
                path: path.to_path_buf(),
                message: format!(" {e}"),
            }
        } else {
            LoadError::Read {
                path: path.to_path_buf(),
                source: e,
            }
        }
    })?;
    String::from_utf8(bytes).map_err(|e| LoadError::BadFile {
        path: path.to_path_buf(),
        message: utf8_error_text(e.as_bytes(), &e.utf8_error()),
    })
}

/// Load the scenario file at `path` and apply `overrides` in order.
pub fn load_file(path: &Path, overrides: &[(String, String)]) -> Result<Loaded, LoadError> {
    let text = read_scenario_text(path)?;
    let label = path.display().to_string();
    let scenario = Scenario::from_toml_str(&text, &label)?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".to_owned());
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    finish(
        scenario,
        stem,
        Source::File(path.to_path_buf()),
        &base,
        overrides,
        vec![path.to_path_buf()],
    )
}

/// Load the built-in scenario `name` and apply `overrides` in order.
pub fn load_builtin(name: &str, overrides: &[(String, String)]) -> Result<Loaded, LoadError> {
    let scenario = match Scenario::builtin(name) {
        Some(s) => s?,
        None => {
            return Err(LoadError::UnknownBuiltin {
                name: name.to_owned(),
            });
        }
    };
    finish(
        scenario,
        name.to_owned(),
        Source::Builtin(name.to_owned()),
        Path::new(""),
        overrides,
        Vec::new(),
    )
}

fn finish(
    mut scenario: Scenario,
    fallback_name: String,
    source: Source,
    base: &Path,
    overrides: &[(String, String)],
    mut inputs: Vec<PathBuf>,
) -> Result<Loaded, LoadError> {
    let context = MapContext::of_file(&scenario, base);
    for (key, value) in overrides {
        scenario.set_override(key, value)?;
    }
    let map = match context.load_map(&scenario, &source.label())? {
        None => None,
        Some((map, files)) => {
            if let Some(files) = files {
                inputs.push(files.yaml);
                inputs.push(files.image);
            }
            Some(map)
        }
    };
    let setup = scenario.to_setup_with_map(map.as_ref())?;
    let name = match scenario.name.as_deref() {
        Some(n) if !n.trim().is_empty() => n.trim().to_owned(),
        _ => fallback_name,
    };
    Ok(Loaded {
        name,
        source,
        scenario,
        map,
        setup,
        inputs,
    })
}

/// `name`, or `name-2`, `name-3`, ... if already used (counted in `used`): the file names of
/// a batch's logs (`vff run --record-all`, Python's `run_many(record_dir=...)`).
pub fn unique_name(used: &mut HashMap<String, usize>, name: &str) -> String {
    let count = used.entry(name.to_owned()).or_insert(0);
    *count += 1;
    if *count == 1 {
        return name.to_owned();
    }
    let mut k = *count;
    loop {
        let candidate = format!("{name}-{k}");
        if !used.contains_key(&candidate) {
            let _ = used.insert(candidate.clone(), 1);
            return candidate;
        }
        k += 1;
    }
}

/// A name made safe to use as a file name: anything but ASCII letters, digits, `-`, `_` and
/// `.` becomes `_`; a leading `.` too (no hidden files, no `..`).
pub fn file_safe_name(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.starts_with('.') {
        s.replace_range(..1, "_");
    }
    if s.is_empty() {
        s.push_str("scenario");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_are_limited_and_a_wrong_magic_stops_after_it() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f");
        fs::write(&p, b"P5 0123456789").unwrap();
        assert_eq!(read_limited(&p, 13, "x").unwrap().len(), 13);
        let e = read_limited(&p, 12, "a test file").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::FileTooLarge);
        assert!(e.to_string().contains("the most a test file may be"), "{e}");
        assert_eq!(
            read_limited_with_magic(&p, 13, "x", &[b"P5"])
                .unwrap()
                .len(),
            13
        );
        let e = read_limited_with_magic(&p, 12, "x", &[b"P2", b"P5"]).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::FileTooLarge);
        if Path::new("/dev/zero").exists() {
            // Endless: stopped at the limit, or at once when the magic is wrong.
            let zero = Path::new("/dev/zero");
            let e = read_limited(zero, 1 << 20, "x").unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::FileTooLarge);
            let head = read_limited_with_magic(zero, 1 << 40, "x", &[b"P2", b"P5"]).unwrap();
            assert_eq!(head, [0, 0]);
        }
    }

    #[test]
    fn override_splits_at_the_first_equals_sign() {
        assert_eq!(
            parse_override("world.map=a=b.yaml"),
            Ok(("world.map".to_owned(), "a=b.yaml".to_owned()))
        );
    }

    #[test]
    fn override_without_equals_sign_is_rejected() {
        assert!(parse_override("controller.k1").is_err());
        assert!(parse_override("=3").is_err());
    }

    #[test]
    fn repeated_names_get_a_suffix() {
        let mut used = std::collections::HashMap::new();
        assert_eq!(unique_name(&mut used, "a"), "a");
        assert_eq!(unique_name(&mut used, "a"), "a-2");
        assert_eq!(unique_name(&mut used, "a"), "a-3");
        assert_eq!(unique_name(&mut used, "a-2"), "a-2-2");
    }

    #[test]
    fn file_safe_name_replaces_separators_and_leading_dot() {
        assert_eq!(file_safe_name("paper-fig2b"), "paper-fig2b");
        assert_eq!(file_safe_name("../etc/x y"), "_._etc_x_y");
        assert_eq!(file_safe_name(""), "scenario");
    }

    #[test]
    fn builtin_takes_its_name_and_applies_overrides() {
        let o = vec![("controller.k1".to_owned(), "3".to_owned())];
        let l = load_builtin("paper-fig1", &o).unwrap();
        assert_eq!(l.name, "paper-fig1");
        assert_eq!(l.setup.navigator.controller.k1, 3.0);
        assert!(l.inputs.is_empty());
    }

    #[test]
    fn unknown_builtin_is_bad_usage_listing_the_names() {
        let e = load_builtin("paper-fig9", &[]).unwrap_err();
        assert!(!e.is_io());
        assert!(e.to_string().contains("paper-fig2b"));
    }

    #[test]
    fn missing_file_is_an_io_error_naming_it() {
        let e = load_file(Path::new("/nonexistent/dir/s.toml"), &[]).unwrap_err();
        assert!(e.is_io());
        assert!(e.to_string().contains("/nonexistent/dir/s.toml"));
    }

    #[test]
    fn file_without_name_key_is_named_by_its_stem() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("my-run.toml");
        fs::write(
            &p,
            "[target]\nposition = [1.0, 0.0]\n[sensor]\nkind = \"ideal\"\n",
        )
        .unwrap();
        let l = load_file(&p, &[]).unwrap();
        assert_eq!(l.name, "my-run");
        assert_eq!(l.inputs, vec![p]);
    }

    #[test]
    fn map_in_a_file_is_resolved_relative_to_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("maps");
        fs::create_dir(&sub).unwrap();
        fs::write(
            sub.join("m.yaml"),
            "image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n",
        )
        .unwrap();
        // 4 x 4, all free but one occupied pixel at the top-right.
        let mut pgm = b"P5\n4 4\n255\n".to_vec();
        let mut px = [254u8; 16];
        px[3] = 0;
        pgm.extend_from_slice(&px);
        fs::write(sub.join("m.pgm"), &pgm).unwrap();
        let p = dir.path().join("s.toml");
        fs::write(
            &p,
            "[robot]\nstart = [0.5, 0.5, 0.0]\nradius = 0.1\n[target]\nposition = [1.0, 0.5]\n\
             [sensor]\nkind = \"ideal\"\n[world]\nmap = \"maps/m.yaml\"\n",
        )
        .unwrap();
        let l = load_file(&p, &[]).unwrap();
        assert!(l.map.is_some());
        assert_eq!(l.setup.world.len(), 1);
        assert_eq!(l.inputs.len(), 3);
    }

    #[test]
    fn the_map_path_rule_resolves_the_files_map_beside_it_and_an_override_from_the_cwd() {
        let sc = Scenario::from_toml_str(
            "[target]\nposition = [1.0, 0.0]\n[world]\nmap = \"maps/m.yaml\"\n",
            "s.toml",
        )
        .unwrap();
        let ctx = MapContext::of_file(&sc, Path::new("/data/runs"));
        assert_eq!(ctx.map_dir("maps/m.yaml"), Path::new("/data/runs"));
        assert_eq!(ctx.map_dir("other.yaml"), Path::new(""));
        assert_eq!(
            ctx.portable_map(&sc).as_deref(),
            Some("/data/runs/maps/m.yaml")
        );
        let mut moved = sc.clone();
        moved
            .set_override("world.map", "\"builtin:turtlebot3_world\"")
            .unwrap();
        assert_eq!(
            ctx.portable_map(&moved).as_deref(),
            Some("builtin:turtlebot3_world")
        );
        moved.set_override("world.map", "\"o.yaml\"").unwrap();
        let cwd = std::env::current_dir().unwrap();
        assert_eq!(
            ctx.portable_map(&moved),
            Some(cwd.join("o.yaml").display().to_string())
        );
        let none = Scenario::from_toml_str("[target]\nposition = [1.0, 0.0]\n", "t").unwrap();
        assert_eq!(MapContext::default().portable_map(&none), None);
        assert!(
            MapContext::default()
                .load_map(&none, "t")
                .unwrap()
                .is_none()
        );
    }
}
